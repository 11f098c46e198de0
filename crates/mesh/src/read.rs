//! read (to be written).
