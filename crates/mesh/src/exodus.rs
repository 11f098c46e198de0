//! exodus (to be written).
