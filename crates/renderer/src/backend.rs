//! The backend interface every renderer implements, and the data a frame is made of.

use geom::camera::Camera;
use geom::Rect;

/// A rank's piece, prepared for rendering once per partition (not per frame).
#[derive(Clone, Debug, Default)]
pub struct Piece {
    pub points: Vec<[f32; 3]>,
    /// One scalar per point.
    pub scalars: Vec<f32>,
    pub tets: Vec<[u32; 4]>,
}

/// Opaque triangles and lines, with a colour per vertex already resolved (RGB 0–1).
#[derive(Clone, Debug, Default)]
pub struct OpaqueMesh {
    pub points: Vec<[f32; 3]>,
    pub colors: Vec<[f32; 3]>,
    pub triangles: Vec<[u32; 3]>,
    pub lines: Vec<[u32; 2]>,
}

/// One camera and one wall: render `tiles` (sub-rectangles of the wall viewport) as parts of
/// one image of `wall_width × wall_height` pixels seen through `camera`.
#[derive(Clone, Debug)]
pub struct FrameView {
    pub camera: Camera,
    pub wall_width: u32,
    pub wall_height: u32,
    pub tiles: Vec<Rect>,
}

/// One rendered tile: premultiplied RGBA and depth for every pixel of `rect`, row-major from
/// the top left. `footprint` is the part of `rect` this piece can touch (None: nothing drawn).
#[derive(Clone, Debug)]
pub struct TileImage {
    pub rect: Rect,
    pub color: Vec<[f32; 4]>,
    /// Empty when the backend was asked for no depth.
    pub depth: Vec<f32>,
    pub footprint: Option<Rect>,
}

/// Seconds spent in each stage of a frame.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RenderTimings {
    pub sort_s: f64,
    pub classify_s: f64,
    pub raster_s: f64,
    pub readback_s: f64,
}

/// Errors a backend can return.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error("no Vulkan device: {0} (install the Debian package mesa-vulkan-drivers for lavapipe)")]
    NoDevice(String),
    #[error("Vulkan: {0}")]
    Vulkan(String),
    #[error("invalid scene: {0}")]
    Invalid(String),
}
