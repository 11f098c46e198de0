//! Vulkan backend: projected tetrahedra (Shirley–Tuchman) and an opaque pass on the Vulkan
//! graphics pipeline via `ash`, headless (offscreen targets, readback to the host).
//!
//! Per frame, once for all tiles (IceT's floating viewport): the tets are sorted back to
//! front by distance from the eye ([`sort`]) and classified into triangle fans with a thick
//! vertex ([`classify`]) on the CPU with rayon, into one persistent mapped vertex buffer drawn
//! with a fixed index pattern. Each tile then renders only the piece's footprint inside it with
//! its own off-axis projection: subpass 0 draws the opaque triangles (headlight Lambert plus
//! ambient) and lines with depth; subpass 1 draws the volume, each fragment recovering its
//! exact front and back points, cutting the segment at the opaque depth (an input attachment)
//! and the near plane, and integrating the optical model exactly for the piecewise-linear
//! transfer function ([`preint`]); premultiplied, blended back to front (ONE,
//! ONE_MINUS_SRC_ALPHA) into RGBA32F (RGBA16F where RGBA32F cannot blend).
//!
//! Front and back values reach the fragment with ordinary perspective-correct interpolation
//! (back ones weighted by w_front/w_back), not `noperspective`: lavapipe's clipper
//! mis-interpolates `noperspective` varyings on triangles it clips (camera inside the mesh).
//!
//! Performance on lavapipe (2 cores, synthetic:60 = 1.08 M tets, 800×800): sort 0.09 s,
//! classify 0.48 s, raster with a constant-colour shader 3.1 s (1.4 M triangles/s), with the
//! real shader 60 s — the per-fragment node walk through storage buffers dominates there;
//! on CPUs use a native backend, this one is for GPUs.

mod backend;
pub mod classify;
mod context;
mod pipelines;
pub mod preint;
pub mod sort;
mod targets;

pub use backend::VulkanBackend;
pub use context::hardware_gpu_present;
pub use sort::SortKey;
