//! compositor crate: see ARCHITECTURE.md.
