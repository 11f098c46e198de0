//! The accuracy goal's cases, built the same way for every backend and mesh: a smooth, a
//! sharp-peaked and a near-opaque transfer function, and the smooth one with an opaque
//! isosurface inside, seen after ParaView's reset camera turned by azimuth 30°, elevation 20°.
//!
//! The reference's renders of these cases on `synthetic:30` at 128×128 are committed under
//! `crates/renderer/tests/data/accuracy/` (premultiplied RGBA8 PNGs; remade with
//! `TESSERA_BLESS=1 cargo test -p renderer --test reference_accuracy`), so that backends are
//! checked against them without running the reference.

use super::scenes::accuracy_tfs;
use crate::backend::{FrameView, OpaqueMesh, Piece, RenderError};
use crate::isosurface::piece_isosurface_colored;
use crate::scene::Scene;
use crate::transfer::default_unit_distance;
use geom::camera::Camera;

/// One case: a name (`<mesh>-<tf>`), the scene and the view.
#[derive(Clone, Debug)]
pub struct AccuracyCase {
    pub name: String,
    pub scene: Scene,
    pub view: FrameView,
}

/// Where in the scalar range the isosurface lies.
pub const ISO_FRACTION: f64 = 0.6;

/// The four cases of `mesh` with one scalar per point, at `w × h` pixels: `smooth`, `sharp`,
/// `opaque` and `iso` (smooth with the isosurface at [`ISO_FRACTION`] of the range, coloured by
/// the colour map). Unit distance: ParaView's default on `mesh.source_cells` (the tet count
/// when that is 0).
pub fn accuracy_cases(
    mesh_name: &str,
    mesh: &mesh::TetMesh,
    point_scalars: &[f64],
    w: u32,
    h: u32,
) -> Result<Vec<AccuracyCase>, RenderError> {
    let piece = Piece::from_mesh(mesh, point_scalars)?;
    let (lo, hi) = point_scalars
        .iter()
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    if lo > hi {
        return Err(RenderError::Invalid(format!(
            "{mesh_name}: no finite scalar"
        )));
    }
    let bounds = mesh.bounds();
    let cells = if mesh.source_cells > 0 {
        mesh.source_cells
    } else {
        mesh.tets.len() as u64
    };
    let unit = default_unit_distance(bounds.diagonal(), cells) as f32;
    let mut cam = Camera::default();
    cam.reset(&bounds, f64::from(w) / f64::from(h.max(1)));
    cam.azimuth(30.0);
    cam.elevation(20.0);
    let mut view = FrameView::single(cam, w, h);
    view.near_far = Some(cam.clipping_range(&bounds));
    let mut out = Vec::new();
    for (tf_name, tf) in accuracy_tfs(lo, hi) {
        let smooth = tf_name == "smooth";
        let scene = Scene {
            piece: piece.clone(),
            opaque: OpaqueMesh::default(),
            tf,
            unit_distance: unit,
            volume: true,
            generation: 0,
        };
        if smooth {
            let mut iso = scene.clone();
            iso.opaque = piece_isosurface_colored(&piece, lo + ISO_FRACTION * (hi - lo), &iso.tf);
            out.push(AccuracyCase {
                name: format!("{mesh_name}-iso"),
                scene: iso,
                view: view.clone(),
            });
        }
        out.push(AccuracyCase {
            name: format!("{mesh_name}-{tf_name}"),
            scene,
            view: view.clone(),
        });
    }
    Ok(out)
}
