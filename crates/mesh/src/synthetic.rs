//! synthetic (to be written).
