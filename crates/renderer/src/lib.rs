//! Rendering of a rank's piece: transfer functions, projected tetrahedra and opaque surfaces,
//! on interchangeable backends (Vulkan, native CPU, CPU reference ray integrator).
//!
//! Conventions: images are premultiplied RGBA in linear `f32`, rows top-down (wall
//! coordinates, y down); depth is window depth in 0..1 (1 = far plane, also "no surface").
//! Extinction along a segment is τ(s) = O(s)/u with u the opacity unit distance; the exact
//! optical model is documented in [`scene`].

pub mod backend;
pub mod cpu_pt;
pub mod cpu_ray;
pub mod imagecmp;
pub mod isosurface;
pub mod presets;
pub mod rates;
pub mod reference;
pub mod scene;
pub mod transfer;
pub mod vulkan;

pub use backend::*;
pub use scene::Scene;
pub use transfer::TransferFunction;
