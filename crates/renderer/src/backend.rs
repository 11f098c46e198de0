//! The backend interface every renderer implements, and the data a frame is made of.

use crate::scene::Scene;
use geom::camera::Camera;
use geom::{Aabb, Rect};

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

impl Piece {
    /// A piece from a tet mesh and one scalar per point (e.g. an array's values or magnitudes),
    /// converted to `f32`. Errors when the counts disagree or a tet indexes a missing point.
    pub fn from_mesh(mesh: &mesh::TetMesh, point_scalars: &[f64]) -> Result<Piece, RenderError> {
        let np = mesh.points.len();
        if point_scalars.len() != np {
            return Err(RenderError::Invalid(format!(
                "{} point scalars for {np} points",
                point_scalars.len()
            )));
        }
        if let Some(i) = mesh
            .tets
            .iter()
            .position(|t| t.iter().any(|&v| v as usize >= np))
        {
            return Err(RenderError::Invalid(format!(
                "tet {i} indexes a point beyond {np}"
            )));
        }
        Ok(Piece {
            points: mesh.points.iter().map(|p| p.as_vec3().to_array()).collect(),
            scalars: point_scalars.iter().map(|&s| s as f32).collect(),
            tets: mesh.tets.clone(),
        })
    }

    /// A piece rendering one scalar per tet (a cell array) as a constant through each tet:
    /// every tet gets its own four points carrying its scalar (4 points per tet).
    pub fn from_mesh_cell_scalars(
        mesh: &mesh::TetMesh,
        cell_scalars: &[f64],
    ) -> Result<Piece, RenderError> {
        let np = mesh.points.len();
        if cell_scalars.len() != mesh.tets.len() {
            return Err(RenderError::Invalid(format!(
                "{} cell scalars for {} tets",
                cell_scalars.len(),
                mesh.tets.len()
            )));
        }
        let mut piece = Piece::default();
        for (i, (t, &s)) in mesh.tets.iter().zip(cell_scalars).enumerate() {
            if t.iter().any(|&v| v as usize >= np) {
                return Err(RenderError::Invalid(format!(
                    "tet {i} indexes a point beyond {np}"
                )));
            }
            let base = piece.points.len() as u32;
            for &v in t {
                piece
                    .points
                    .push(mesh.points[v as usize].as_vec3().to_array());
                piece.scalars.push(s as f32);
            }
            piece.tets.push([base, base + 1, base + 2, base + 3]);
        }
        Ok(piece)
    }
}

impl OpaqueMesh {
    /// Opaque geometry from a surface: its own colours if it has them, else its scalars through
    /// the colour map of `tf`, else `default_color`. Errors when an array's length or an index
    /// does not match the points.
    pub fn from_surface(
        surface: &mesh::Surface,
        tf: &crate::transfer::TransferFunction,
        default_color: [f32; 3],
    ) -> Result<OpaqueMesh, RenderError> {
        let np = surface.points.len();
        let colors: Vec<[f32; 3]> = match (&surface.colors, &surface.scalars) {
            (Some(c), _) if c.len() == np => c.clone(),
            (Some(c), _) => {
                return Err(RenderError::Invalid(format!(
                    "surface has {} colours for {np} points",
                    c.len()
                )))
            }
            (None, Some(s)) if s.len() == np => s
                .iter()
                .map(|&v| tf.color_at(v).map(|c| c as f32))
                .collect(),
            (None, Some(s)) => {
                return Err(RenderError::Invalid(format!(
                    "surface has {} scalars for {np} points",
                    s.len()
                )))
            }
            (None, None) => vec![default_color; np],
        };
        if let Some(i) = surface
            .triangles
            .iter()
            .position(|t| t.iter().any(|&v| v as usize >= np))
        {
            return Err(RenderError::Invalid(format!(
                "surface triangle {i} indexes a point beyond {np}"
            )));
        }
        if let Some(i) = surface
            .lines
            .iter()
            .position(|t| t.iter().any(|&v| v as usize >= np))
        {
            return Err(RenderError::Invalid(format!(
                "surface line {i} indexes a point beyond {np}"
            )));
        }
        Ok(OpaqueMesh {
            points: surface
                .points
                .iter()
                .map(|p| p.as_vec3().to_array())
                .collect(),
            colors,
            triangles: surface.triangles.clone(),
            lines: surface.lines.clone(),
        })
    }

    /// Appends `other`, renumbering its indices.
    pub fn append(&mut self, other: &OpaqueMesh) {
        let base = self.points.len() as u32;
        self.points.extend_from_slice(&other.points);
        self.colors.extend_from_slice(&other.colors);
        self.triangles
            .extend(other.triangles.iter().map(|t| t.map(|v| v + base)));
        self.lines
            .extend(other.lines.iter().map(|l| l.map(|v| v + base)));
    }
}

/// One camera and one wall: render `tiles` (sub-rectangles of the wall viewport) as parts of
/// one image of `wall_width × wall_height` pixels seen through `camera`.
#[derive(Clone, Debug)]
pub struct FrameView {
    pub camera: Camera,
    pub wall_width: u32,
    pub wall_height: u32,
    pub tiles: Vec<Rect>,
    /// Near and far clipping distances along the view direction, the same on every rank so
    /// that depths compare across ranks; `None`: the backend uses
    /// [`FrameView::near_far`]'s fallback (the camera's clipping range of the scene's own
    /// bounds). Set it from `camera.clipping_range(&global_bounds)`.
    pub near_far: Option<(f64, f64)>,
}

/// `scale` when it is a resolution scale a backend can render at (0 < scale ≤ 1), else an
/// error naming it.
pub fn check_resolution_scale(scale: f32) -> Result<f32, RenderError> {
    if scale > 0.0 && scale <= 1.0 {
        Ok(scale)
    } else {
        Err(RenderError::Invalid(format!(
            "resolution scale {scale} must be in (0, 1]"
        )))
    }
}

impl FrameView {
    /// An error naming the first tile with a negative size or more than 2^28 pixels.
    pub fn check_tiles(&self) -> Result<(), RenderError> {
        match self
            .tiles
            .iter()
            .find(|t| t.w < 0 || t.h < 0 || t.w * t.h > 1 << 28)
        {
            Some(t) => Err(RenderError::Invalid(format!("tile {t:?} has a bad size"))),
            None => Ok(()),
        }
    }

    /// A view of one wall with the clipping range left to the backend.
    pub fn new(camera: Camera, wall_width: u32, wall_height: u32, tiles: Vec<Rect>) -> Self {
        FrameView {
            camera,
            wall_width,
            wall_height,
            tiles,
            near_far: None,
        }
    }

    /// The whole wall as its only tile.
    pub fn single(camera: Camera, width: u32, height: u32) -> Self {
        Self::new(
            camera,
            width,
            height,
            vec![Rect::new(0, 0, i64::from(width), i64::from(height))],
        )
    }

    /// The clipping range to use: `near_far` if set, else the camera's clipping range of
    /// `scene_bounds` (see [`Scene::bounds`]).
    pub fn near_far(&self, scene_bounds: &Aabb) -> (f64, f64) {
        self.near_far
            .unwrap_or_else(|| self.camera.clipping_range(scene_bounds))
    }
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
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RenderTimings {
    pub sort_s: f64,
    pub classify_s: f64,
    pub raster_s: f64,
    pub readback_s: f64,
}

/// A renderer of scenes. Every backend produces, for each tile of `view.tiles` in that order, a
/// [`TileImage`] of exactly the tile's size following the optical model of [`crate::scene`];
/// pixel (i, j) of a tile samples wall coordinates (x + i + ½, y + j + ½).
pub trait Backend {
    /// The name `--backend` selects it by.
    fn name(&self) -> &'static str;
    /// Level of detail: render at `scale` (0 < scale ≤ 1) of the full resolution and upscale.
    /// Returns whether this backend supports it (the default: it does not, and renders at full
    /// resolution).
    fn set_resolution_scale(&mut self, scale: f32) -> bool {
        let _ = scale;
        false
    }
    /// Renders every tile of `view`.
    fn render(
        &mut self,
        scene: &Scene,
        view: &FrameView,
    ) -> Result<(Vec<TileImage>, RenderTimings), RenderError>;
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

#[cfg(test)]
mod tests {
    use super::*;
    use geom::DVec3;

    fn tet_mesh() -> mesh::TetMesh {
        mesh::TetMesh {
            points: vec![DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::Z, DVec3::ONE],
            tets: vec![[0, 1, 2, 3], [1, 2, 3, 4]],
            ..Default::default()
        }
    }

    #[test]
    fn pieces_from_meshes() {
        let m = tet_mesh();
        let p = Piece::from_mesh(&m, &[0.0, 1.0, 2.0, 3.0, 4.0]).unwrap();
        assert_eq!(
            (p.points.len(), p.tets, p.scalars[4]),
            (5, m.tets.clone(), 4.0)
        );
        assert!(Piece::from_mesh(&m, &[0.0]).is_err());
        let c = Piece::from_mesh_cell_scalars(&m, &[7.0, 9.0]).unwrap();
        assert_eq!(c.points.len(), 8);
        assert_eq!(c.tets, vec![[0, 1, 2, 3], [4, 5, 6, 7]]);
        assert_eq!(c.scalars, vec![7.0, 7.0, 7.0, 7.0, 9.0, 9.0, 9.0, 9.0]);
        assert_eq!(c.points[4], [1.0, 0.0, 0.0]);
        let mut bad = m.clone();
        bad.tets[1][3] = 9;
        assert!(Piece::from_mesh_cell_scalars(&bad, &[1.0, 2.0]).is_err());
    }

    #[test]
    fn opaque_from_surface_and_append() {
        let tf = crate::transfer::TransferFunction::preset("grayscale").unwrap();
        let mut s = mesh::Surface {
            points: vec![DVec3::ZERO, DVec3::X, DVec3::Y],
            triangles: vec![[0, 1, 2]],
            scalars: Some(vec![0.0, 0.5, 1.0]),
            ..Default::default()
        };
        let o = OpaqueMesh::from_surface(&s, &tf, [1.0, 0.0, 0.0]).unwrap();
        assert_eq!(o.colors[1], [0.5, 0.5, 0.5]);
        s.colors = Some(vec![[0.0, 1.0, 0.0]; 3]);
        let o2 = OpaqueMesh::from_surface(&s, &tf, [1.0, 0.0, 0.0]).unwrap();
        assert_eq!(o2.colors[0], [0.0, 1.0, 0.0]);
        s.colors = None;
        s.scalars = None;
        let o3 = OpaqueMesh::from_surface(&s, &tf, [1.0, 0.0, 0.0]).unwrap();
        assert_eq!(o3.colors, vec![[1.0, 0.0, 0.0]; 3]);
        let mut all = o.clone();
        all.append(&o3);
        assert_eq!(all.triangles, vec![[0, 1, 2], [3, 4, 5]]);
        s.triangles.push([0, 1, 3]);
        assert!(OpaqueMesh::from_surface(&s, &tf, [1.0; 3]).is_err());
    }
}
