//! Collective end-of-phase error agreement: one `error:` line on rank 0, failure everywhere.
