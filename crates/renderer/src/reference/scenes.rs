//! Small scenes with known answers, shared by the image tests of every backend.

use crate::backend::{FrameView, OpaqueMesh, Piece};
use crate::scene::Scene;
use crate::transfer::{ColorMap, ColorSpace, PiecewiseFunction, TransferFunction};
use geom::camera::Camera;
use geom::DVec3;

/// The six tets of the Kuhn (Freudenthal) split of a cube, as corner indices (bit 0 = x,
/// bit 1 = y, bit 2 = z); conforming across neighbouring cubes of a grid.
pub const KUHN: [[u32; 4]; 6] = [
    [0, 1, 3, 7],
    [0, 1, 5, 7],
    [0, 2, 3, 7],
    [0, 2, 6, 7],
    [0, 4, 5, 7],
    [0, 4, 6, 7],
];

/// A box `lo..hi` cut into n³ cubes of 6 tets each (6n³ tets, (n + 1)³ points), with the
/// scalar `f` at each point.
pub fn grid_piece(n: usize, lo: [f32; 3], hi: [f32; 3], f: impl Fn([f32; 3]) -> f32) -> Piece {
    let n = n.max(1);
    let m = n + 1;
    let mut points = Vec::with_capacity(m * m * m);
    for k in 0..m {
        for j in 0..m {
            for i in 0..m {
                let t = [i, j, k].map(|v| v as f32 / n as f32);
                points.push([0, 1, 2].map(|a| lo[a] + (hi[a] - lo[a]) * t[a]));
            }
        }
    }
    let id = |i: usize, j: usize, k: usize| ((k * m + j) * m + i) as u32;
    let mut tets = Vec::with_capacity(6 * n * n * n);
    for k in 0..n {
        for j in 0..n {
            for i in 0..n {
                let corner = |c: u32| {
                    id(
                        i + (c & 1) as usize,
                        j + ((c >> 1) & 1) as usize,
                        k + ((c >> 2) & 1) as usize,
                    )
                };
                for t in KUHN {
                    tets.push(t.map(corner));
                }
            }
        }
    }
    let scalars = points.iter().map(|&p| f(p)).collect();
    Piece {
        points,
        scalars,
        tets,
    }
}

/// The unit tet (0,0,0), (1,0,0), (0,1,0), (0,0,1) with scalar `s` everywhere.
pub fn unit_tet(s: f32) -> Piece {
    Piece {
        points: vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
        ],
        scalars: vec![s; 4],
        tets: vec![[0, 1, 2, 3]],
    }
}

/// An axis-aligned square at height z over `lo..hi` in x and y, two triangles, one colour.
pub fn square_at_z(z: f32, lo: [f32; 2], hi: [f32; 2], color: [f32; 3]) -> OpaqueMesh {
    OpaqueMesh {
        points: vec![
            [lo[0], lo[1], z],
            [hi[0], lo[1], z],
            [hi[0], hi[1], z],
            [lo[0], hi[1], z],
        ],
        colors: vec![color; 4],
        triangles: vec![[0, 1, 2], [0, 2, 3]],
        lines: Vec::new(),
    }
}

/// Grayscale colour (RGB) with the given opacity nodes, over 0..1.
pub fn gray_tf(opacity: &[(f64, f64)]) -> TransferFunction {
    TransferFunction {
        name: "gray".into(),
        color: ColorMap::from_points(ColorSpace::Rgb, &[(0.0, [0.0; 3]), (1.0, [1.0; 3])]),
        opacity: PiecewiseFunction::from_points(opacity),
    }
}

/// A scene of a piece alone.
pub fn volume_scene(piece: Piece, tf: TransferFunction, unit_distance: f32) -> Scene {
    Scene {
        piece,
        opaque: OpaqueMesh::default(),
        tf,
        unit_distance,
        volume: true,
        generation: 0,
    }
}

/// A parallel camera looking down −z at `(cx, cy)` from z = 5 with half-height `scale`.
pub fn top_view(cx: f64, cy: f64, scale: f64) -> Camera {
    Camera {
        position: DVec3::new(cx, cy, 5.0),
        focal_point: DVec3::new(cx, cy, 0.0),
        view_up: DVec3::Y,
        parallel: true,
        parallel_scale: scale,
        ..Camera::default()
    }
}

/// A single-tile view of `camera` with an explicit clipping range.
pub fn view(camera: Camera, w: u32, h: u32, near_far: (f64, f64)) -> FrameView {
    let mut v = FrameView::single(camera, w, h);
    v.near_far = Some(near_far);
    v
}

/// The accuracy goal's three transfer functions over `lo..hi`, by name: "smooth" (Cool to Warm
/// with the default linear ramp), "sharp" (Viridis with an opacity peak of height 1 and width
/// 10% of the range at 30%, zero elsewhere), and "opaque" (Black-Body with opacity rising from
/// 0 to 1 over the first 20% of the range and 1 above; near-opaque with small unit distances).
pub fn accuracy_tfs(lo: f64, hi: f64) -> [(&'static str, TransferFunction); 3] {
    let at = |f: f64| lo + (hi - lo) * f;
    let mut smooth = TransferFunction::default();
    smooth.rescale(lo, hi);
    let mut sharp = crate::presets::by_name("viridis").unwrap_or_default();
    sharp.rescale(lo, hi);
    sharp.opacity = PiecewiseFunction::from_points(&[
        (lo, 0.0),
        (at(0.25), 0.0),
        (at(0.3), 1.0),
        (at(0.35), 0.0),
        (hi, 0.0),
    ]);
    let mut opaque = crate::presets::by_name("Black-Body Radiation").unwrap_or_default();
    opaque.rescale(lo, hi);
    opaque.opacity = PiecewiseFunction::from_points(&[(lo, 0.0), (at(0.2), 1.0), (hi, 1.0)]);
    [("smooth", smooth), ("sharp", sharp), ("opaque", opaque)]
}
