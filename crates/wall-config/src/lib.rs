//! wall-config crate: see ARCHITECTURE.md.
