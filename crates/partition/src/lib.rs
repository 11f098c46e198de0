//! partition crate: see ARCHITECTURE.md.
