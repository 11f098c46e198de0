//! plot3d (to be written).
