//! legacy (to be written).
