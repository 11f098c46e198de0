//! panel crate: see ARCHITECTURE.md.
