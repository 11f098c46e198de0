//! display crate: see ARCHITECTURE.md.
