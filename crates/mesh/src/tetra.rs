//! tetra (to be written).
