//! Tetrahedral meshes with point and cell arrays, surfaces, their readers and writers,
//! tetrahedralization and the paper's synthetic generator.
//!
//! Coordinates are `f64`: clipping at kd-tree planes must conserve volume and scalar integrals
//! to about 1e-6 relative, and the readers must round-trip Float64 files exactly. The renderer
//! converts to `f32` when it uploads a piece.

pub mod exodus;
pub mod legacy;
pub mod plot3d;
pub mod read;
pub mod synthetic;
pub mod tetra;
mod types;
pub mod xml;

pub use types::*;
