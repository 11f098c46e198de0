//! Small scenes with known answers, shared by the image tests of every backend.

use crate::backend::{Backend, FrameView, OpaqueMesh, Piece};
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

/// Where the ray o + t·d is inside the box [lo, hi]³: (t_in, t_out), or None.
pub fn box_chord(o: DVec3, d: DVec3, lo: f64, hi: f64) -> Option<(f64, f64)> {
    let (mut t0, mut t1) = (f64::NEG_INFINITY, f64::INFINITY);
    for a in 0..3 {
        let (p, q) = ((lo - o[a]) / d[a], (hi - o[a]) / d[a]);
        t0 = t0.max(p.min(q));
        t1 = t1.min(p.max(q));
    }
    (t0 < t1).then_some((t0, t1))
}

/// Rays lying in tet faces, for any backend: the Kuhn-split cube [−1, 1]³ (4³ cubes, constant
/// opacity 0.6, unit distance 0.8, scalar 0.5 + 0.1·x shown as grey) at 49×49, seen from
/// distance 5 down ±z, +x, −y and from (3, 3, 3) — in parallel projection the planes x = y etc.
/// contain the view direction, in perspective the eye lies on grid planes. Each such ray must be
/// counted by exactly one of the two tets sharing the face: every pixel's α against
/// 1 − exp(−ℓ·0.6/0.8), ℓ the ray's length in the cube, within `tol[0]`, and its premultiplied
/// grey (linear along the ray) in closed form within `tol[1]`; a NaN fails; rays within 1e−4 of
/// the cube's outer faces are left out. Doubling a tet or dropping one errs by more than 1e−2.
/// Returns the failures as text (empty: all right).
pub fn face_aligned_failures(b: &mut dyn Backend, parallel: bool, tol: [f64; 2]) -> Vec<String> {
    let (o, u) = (0.6, 0.8f32);
    let piece = grid_piece(4, [-1.0; 3], [1.0; 3], |p| 0.5 + 0.1 * p[0]);
    let s = volume_scene(piece, gray_tf(&[(0.0, o), (1.0, o)]), u);
    let (w, h) = (49u32, 49u32);
    let tau = o / f64::from(u);
    let mut fails = Vec::new();
    for eye in [
        DVec3::new(0.0, 0.0, 5.0),
        DVec3::new(0.0, 0.0, -5.0),
        DVec3::new(5.0, 0.0, 0.0),
        DVec3::new(0.0, -5.0, 0.0),
        DVec3::new(3.0, 3.0, 3.0),
    ] {
        let cam = Camera {
            position: eye,
            focal_point: DVec3::ZERO,
            view_up: if eye.x == 0.0 && eye.z == 0.0 {
                DVec3::Z
            } else {
                DVec3::Y
            },
            view_angle: 40.0,
            parallel,
            parallel_scale: 1.3,
        };
        let img = match b.render(&s, &FrameView::single(cam, w, h)) {
            Ok((mut tiles, _)) if !tiles.is_empty() => tiles.remove(0),
            Ok(_) => {
                fails.push(format!("eye {eye}: no tile"));
                continue;
            }
            Err(e) => {
                fails.push(format!("eye {eye}: {}: {e}", b.name()));
                continue;
            }
        };
        let (mut bad, mut in_cube) = (Vec::new(), 0);
        for j in 0..h {
            for i in 0..w {
                let (e, d) = cam.wall_ray(w, h, f64::from(i) + 0.5, f64::from(j) + 0.5);
                let graze = box_chord(e, d, -1.0 - 1e-4, 1.0 + 1e-4).is_some()
                    != box_chord(e, d, -1.0 + 1e-4, 1.0 - 1e-4).is_some();
                if graze {
                    continue;
                }
                // Grey = c0 + c1·t from the entry: C = c0·α + c1·(1 − e^(−τL)(1 + τL))/τ.
                let want = box_chord(e, d, -1.0, 1.0).map_or([0.0; 2], |(a, b)| {
                    in_cube += 1;
                    let (t0, len) = (a.max(0.0), b - a.max(0.0));
                    let ext = (-tau * len).exp();
                    let (c0, c1) = (0.5 + 0.1 * (e.x + d.x * t0), 0.1 * d.x);
                    let alpha = 1.0 - ext;
                    [
                        alpha,
                        c0 * alpha + c1 * (1.0 - ext * (1.0 + tau * len)) / tau,
                    ]
                });
                let px = img.color[(j * w + i) as usize];
                let got = [f64::from(px[3]), f64::from(px[0])];
                if (0..2).any(|k| got[k].is_nan() || (got[k] - want[k]).abs() > tol[k]) {
                    bad.push(format!("({i},{j}) {got:?} vs {want:?}"));
                }
            }
        }
        if in_cube <= 600 {
            fails.push(format!("eye {eye}: the cube covers only {in_cube} pixels"));
        }
        if !bad.is_empty() {
            fails.push(format!(
                "eye {eye} parallel {parallel}: {} pixels wrong, e.g. {}",
                bad.len(),
                bad[..bad.len().min(3)].join(", ")
            ));
        }
    }
    fails
}
