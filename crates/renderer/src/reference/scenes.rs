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

/// Colour `rgb` and opacity `o` everywhere, over scalars 0..1.
pub fn constant_tf(rgb: [f64; 3], o: f64) -> TransferFunction {
    TransferFunction {
        name: "constant".into(),
        color: ColorMap::from_points(ColorSpace::Rgb, &[(0.0, rgb), (1.0, rgb)]),
        opacity: PiecewiseFunction::from_points(&[(0.0, o), (1.0, o)]),
    }
}

/// A perspective camera at `position` looking at `focal` with view angle `angle`, +y up.
pub fn look(position: DVec3, focal: DVec3, angle: f64) -> Camera {
    Camera {
        position,
        focal_point: focal,
        view_up: DVec3::Y,
        view_angle: angle,
        ..Camera::default()
    }
}

/// The first tile of `b`'s render, or a failure line.
fn first_tile(
    b: &mut dyn Backend,
    s: &Scene,
    v: &FrameView,
) -> Result<crate::backend::TileImage, String> {
    match b.render(s, v) {
        Ok((mut t, _)) if !t.is_empty() => Ok(t.remove(0)),
        Ok(_) => Err(format!("{}: no tile", b.name())),
        Err(e) => Err(format!("{}: {e}", b.name())),
    }
}

/// The single unit tet seen down −z in parallel projection, scalar z, opacity O(s) = s, unit
/// distance 0.25, at 64×64: a ray at (x, y) crosses ℓ = 1 − x − y with the scalar going from ℓ
/// to 0, so α = 1 − exp(−ℓ·(ℓ/2)/u) and the green channel 0.5·α (within 2e−4, rays within
/// 0.02 of the silhouette left out); nothing outside; a footprint narrower than the image.
pub fn single_tet_failures(b: &mut dyn Backend) -> Vec<String> {
    let mut piece = unit_tet(0.0);
    piece.scalars[3] = 1.0;
    let mut tf = constant_tf([1.0, 0.5, 0.25], 1.0);
    tf.opacity = PiecewiseFunction::from_points(&[(0.0, 0.0), (1.0, 1.0)]);
    let unit = 0.25;
    let s = volume_scene(piece, tf, unit as f32);
    let cam = top_view(0.5, 0.5, 0.6);
    let (w, h) = (64u32, 64u32);
    let img = match first_tile(b, &s, &FrameView::single(cam, w, h)) {
        Ok(i) => i,
        Err(e) => return vec![e],
    };
    let mut fails = Vec::new();
    let mut checked = 0;
    for j in 0..h {
        for i in 0..w {
            let (o, _) = cam.wall_ray(w, h, f64::from(i) + 0.5, f64::from(j) + 0.5);
            let ell = 1.0 - o.x - o.y;
            if o.x < 0.02 || o.y < 0.02 || ell < 0.02 {
                continue;
            }
            let px = img.color[(j * w + i) as usize];
            let alpha = 1.0 - (-ell * (ell / 2.0) / unit).exp();
            let bad = (f64::from(px[3]) - alpha).abs() >= 2e-4
                || (f64::from(px[1]) - 0.5 * alpha).abs() >= 2e-4;
            if bad {
                fails.push(format!("({i},{j}) {px:?} vs α {alpha}"));
            }
            checked += 1;
        }
    }
    if checked <= 500 {
        fails.push(format!("only {checked} pixels checked"));
    }
    if img.color[(5 * w + 60) as usize] != [0.0; 4] {
        fails.push("colour outside the silhouette".into());
    }
    match img.footprint {
        Some(fp) if fp.w < 64 && fp.h < 64 && fp.w > 30 => {}
        fp => fails.push(format!("footprint {fp:?}")),
    }
    fails
}

/// A named camera with an optional clipping range.
pub type NamedView = (&'static str, Camera, Option<(f64, f64)>);

/// The homogeneous-cube views: outside, the near plane cutting the cube, the camera inside.
pub fn homogeneous_cube_views() -> [NamedView; 3] {
    [
        (
            "outside",
            look(DVec3::new(1.5, 2.0, 5.0), DVec3::ZERO, 40.0),
            None,
        ),
        (
            "near plane",
            look(DVec3::new(0.3, 0.2, 3.0), DVec3::ZERO, 50.0),
            Some((2.5, 10.0)),
        ),
        (
            "inside",
            look(
                DVec3::new(0.13, -0.21, 0.37),
                DVec3::new(0.5, 0.3, -1.0),
                70.0,
            ),
            Some((0.05, 10.0)),
        ),
    ]
}

/// Beer–Lambert through the Kuhn-split cube [−1, 1]³ (4³ cubes, opacity 0.6, unit 0.8, colour
/// (0.2, 0.6, 1)) at 48×40 through `cam`: α and blue 1 − exp(−0.75·ℓ) within 5e−4 for the
/// chord ℓ beyond the near plane, depth 1 everywhere, more than 100 pixels hit.
pub fn homogeneous_cube_failures(
    b: &mut dyn Backend,
    cam: Camera,
    near_far: Option<(f64, f64)>,
) -> Vec<String> {
    let piece = grid_piece(4, [-1.0; 3], [1.0; 3], |p| 0.5 + 0.1 * p[0]);
    let (o, unit) = (0.6, 0.8f32);
    let s = volume_scene(piece, constant_tf([0.2, 0.6, 1.0], o), unit);
    let (w, h) = (48u32, 40u32);
    let mut v = FrameView::single(cam, w, h);
    v.near_far = near_far;
    let (near, _) = v.near_far(&s.bounds());
    let img = match first_tile(b, &s, &v) {
        Ok(i) => i,
        Err(e) => return vec![e],
    };
    let dir = cam.direction();
    let (mut fails, mut hit) = (Vec::new(), 0);
    for j in 0..h {
        for i in 0..w {
            let (eye, d) = cam.wall_ray(w, h, f64::from(i) + 0.5, f64::from(j) + 0.5);
            let k = (j * w + i) as usize;
            let px = img.color[k];
            let t_near = near / d.dot(dir);
            let want = match box_chord(eye, d, -1.0, 1.0) {
                Some((a, b)) if b > t_near => {
                    hit += 1;
                    1.0 - (-(b - a.max(t_near)) * o / f64::from(unit)).exp()
                }
                _ => 0.0,
            };
            let bad = (f64::from(px[3]) - want).abs() >= 5e-4
                || (f64::from(px[2]) - want).abs() >= 5e-4
                || img.depth[k] != 1.0;
            if bad {
                fails.push(format!("({i},{j}) {px:?} vs {want}"));
            }
        }
    }
    if hit <= 100 {
        fails.push(format!("only {hit} pixels hit"));
    }
    fails
}

/// The 8 corners and 12 triangles of the white cube [−c, c]³.
pub fn opaque_cube(c: f32) -> OpaqueMesh {
    let mut m = OpaqueMesh::default();
    for k in 0..8 {
        let b = |bit: usize| if k & bit == 0 { -c } else { c };
        m.points.push([b(1), b(2), b(4)]);
        m.colors.push([1.0; 3]);
    }
    // Two triangles per face (corner index bits: 1 = x, 2 = y, 4 = z).
    for (axis, side) in [(1, 0), (1, 1), (2, 0), (2, 1), (4, 0), (4, 1)] {
        let others: Vec<u32> = [1u32, 2, 4].into_iter().filter(|&a| a != axis).collect();
        let base = if side == 1 { axis } else { 0 };
        let q = [0, others[0], others[0] | others[1], others[1]].map(|x| x | base);
        m.triangles.push([q[0], q[1], q[2]]);
        m.triangles.push([q[0], q[2], q[3]]);
    }
    m
}

/// An opaque white cube [−0.3, 0.3]³ inside a translucent red cube [−1, 1]³ (opacity 0.5,
/// unit 1) at 40×40: in front of the white cube the volume's segment is cut at its surface
/// and the shaded surface shows through (1 − α); red and green within 1e−3, a depth < 1 on
/// the cube, rays grazing its silhouette left out, more than 50 pixels on it.
pub fn opaque_cube_failures(b: &mut dyn Backend) -> Vec<String> {
    let piece = grid_piece(3, [-1.0; 3], [1.0; 3], |_| 0.5);
    let (o, unit) = (0.5, 1.0f32);
    let mut s = volume_scene(piece, constant_tf([1.0, 0.0, 0.0], o), unit);
    let c = 0.3f64;
    s.opaque = opaque_cube(c as f32);
    let cam = look(DVec3::new(0.4, 0.3, 4.0), DVec3::ZERO, 40.0);
    let (w, h) = (40u32, 40u32);
    let img = match first_tile(b, &s, &FrameView::single(cam, w, h)) {
        Ok(i) => i,
        Err(e) => return vec![e],
    };
    let (mut fails, mut on_cube) = (Vec::new(), 0);
    for j in 0..h {
        for i in 0..w {
            let (eye, d) = cam.wall_ray(w, h, f64::from(i) + 0.5, f64::from(j) + 0.5);
            let k = (j * w + i) as usize;
            let px = img.color[k];
            let Some((a, back)) = box_chord(eye, d, -1.0, 1.0) else {
                if px[3] >= 1e-5 {
                    fails.push(format!("({i},{j}) {px:?} outside"));
                }
                continue;
            };
            if box_chord(eye, d, -c - 0.02, c + 0.02).is_some()
                != box_chord(eye, d, -c + 0.02, c - 0.02).is_some()
            {
                continue;
            }
            let (stop, surf) = match box_chord(eye, d, -c, c) {
                Some((t, _)) => {
                    let p = eye + d * t;
                    let n = if (p.x.abs() - c).abs() < 1e-9 {
                        DVec3::X
                    } else if (p.y.abs() - c).abs() < 1e-9 {
                        DVec3::Y
                    } else {
                        DVec3::Z
                    };
                    (t, Some(crate::scene::shade([1.0; 3], -n.dot(d) as f32)))
                }
                None => (back, None),
            };
            let alpha = 1.0 - (-(stop - a) * o / f64::from(unit)).exp();
            let (r, g) = match surf {
                Some(rgb) => {
                    on_cube += 1;
                    if img.depth[k] >= 1.0 {
                        fails.push(format!("({i},{j}) no depth on the cube"));
                    }
                    let left = 1.0 - alpha;
                    (alpha + left * f64::from(rgb[0]), left * f64::from(rgb[1]))
                }
                None => (alpha, 0.0),
            };
            if (f64::from(px[0]) - r).abs() >= 1e-3 || (f64::from(px[1]) - g).abs() >= 1e-3 {
                fails.push(format!("({i},{j}) {px:?} vs r {r} g {g}"));
            }
        }
    }
    if on_cube <= 50 {
        fails.push(format!("only {on_cube} pixels on the cube"));
    }
    fails
}

/// A smooth scalar on the Kuhn-split cube [−1, 1]³ (5³ cubes), the default transfer function
/// over 0..1, unit distance 0.7.
pub fn smooth_scene() -> Scene {
    let piece = grid_piece(5, [-1.0; 3], [1.0; 3], |p| {
        0.5 + 0.4 * (2.0 * p[0]).sin() * (1.5 * p[1] + 0.3).cos() + 0.1 * p[2]
    });
    volume_scene(piece, TransferFunction::default(), 0.7)
}

/// Largest and mean absolute channel difference of two images.
pub fn color_diff(a: &[[f32; 4]], b: &[[f32; 4]]) -> (f32, f32) {
    let mut m = 0.0f32;
    let mut sum = 0.0f64;
    for (x, y) in a.iter().zip(b) {
        for k in 0..4 {
            let d = (x[k] - y[k]).abs();
            m = m.max(d);
            sum += f64::from(d);
        }
    }
    (m, (sum / (4 * a.len().max(1)) as f64) as f32)
}

/// [`smooth_scene`] at 90×70 as four tiles of one wall rendered together, stitched, against
/// the whole wall at once, at resolution `scale`: max channel error ≤ 2/255, mean < 0.1/255,
/// more than 1000 pixels lit.
pub fn tile_stitch_failures(b: &mut dyn Backend, scale: f32) -> Vec<String> {
    let s = smooth_scene();
    let cam = look(DVec3::new(1.0, 1.5, 4.5), DVec3::ZERO, 30.0);
    let (w, h) = (90u32, 70u32);
    if !b.set_resolution_scale(scale) && scale != 1.0 {
        return vec![format!("{}: no resolution scale {scale}", b.name())];
    }
    let mut whole = FrameView::single(cam, w, h);
    whole.near_far = Some(whole.near_far(&s.bounds()));
    let full = match first_tile(b, &s, &whole) {
        Ok(i) => i,
        Err(e) => return vec![e],
    };
    let tiles = vec![
        geom::Rect::new(0, 0, 37, 29),
        geom::Rect::new(37, 0, 53, 29),
        geom::Rect::new(0, 29, 37, 41),
        geom::Rect::new(37, 29, 53, 41),
    ];
    let mut tiled = whole.clone();
    tiled.tiles = tiles.clone();
    let parts = match b.render(&s, &tiled) {
        Ok((p, _)) if p.len() == tiles.len() => p,
        Ok((p, _)) => return vec![format!("{} tiles for 4", p.len())],
        Err(e) => return vec![e.to_string()],
    };
    let mut stitched = vec![[0.0f32; 4]; (w * h) as usize];
    let mut fails = Vec::new();
    for (t, img) in tiles.iter().zip(&parts) {
        if img.rect != *t || img.color.len() != (t.w * t.h) as usize {
            fails.push(format!("tile {t:?}: got {:?}", img.rect));
            continue;
        }
        for j in 0..t.h {
            for i in 0..t.w {
                stitched[((t.y + j) * i64::from(w) + t.x + i) as usize] =
                    img.color[(j * t.w + i) as usize];
            }
        }
    }
    let (m, mean) = color_diff(&stitched, &full.color);
    if m > 2.0 / 255.0 || mean >= 0.1 / 255.0 {
        fails.push(format!("stitched vs whole: max {m} mean {mean}"));
    }
    let lit = full.color.iter().filter(|c| c[3] > 0.05).count();
    if lit <= 1000 {
        fails.push(format!("only {lit} pixels lit"));
    }
    fails
}

/// The two halves of `piece` (tets split by their centroid's x against the mid-plane of the
/// points' x range) with a copy each of the points they use: the same volume as a
/// non-conforming piece, as two ranks' pieces would be concatenated.
pub fn split_halves(piece: &Piece) -> Piece {
    let xs = piece.points.iter().map(|p| p[0]);
    let (lo, hi) = xs.fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), x| {
        (a.min(x), b.max(x))
    });
    let mid = 0.5 * (lo + hi);
    let mut out = Piece::default();
    for side in [false, true] {
        let mut map = vec![u32::MAX; piece.points.len()];
        for t in &piece.tets {
            let cx: f32 = t.iter().map(|&v| piece.points[v as usize][0]).sum::<f32>() * 0.25;
            if (cx > mid) != side {
                continue;
            }
            let tet = t.map(|v| {
                let m = &mut map[v as usize];
                if *m == u32::MAX {
                    *m = out.points.len() as u32;
                    out.points.push(piece.points[v as usize]);
                    out.scalars.push(piece.scalars[v as usize]);
                }
                *m
            });
            out.tets.push(tet);
        }
    }
    out
}

/// A smooth blob (Gaussian plus a ramp in x) on the Kuhn-split cube [−1, 1]³ (6³ cubes), the
/// default transfer function over −0.2..1.2, unit distance 0.5.
pub fn blob_scene() -> Scene {
    let piece = grid_piece(6, [-1.0; 3], [1.0; 3], |p| {
        let r2 = p[0] * p[0] + p[1] * p[1] + p[2] * p[2];
        (-1.5 * r2).exp() + 0.2 * p[0]
    });
    let mut tf = TransferFunction::default();
    tf.rescale(-0.2, 1.2);
    volume_scene(piece, tf, 0.5)
}

/// Small scenes to compare live against the reference: [`blob_scene`] from outside, from
/// inside, cut by the near plane, with an opaque square inside, in parallel projection.
pub fn live_cases() -> Vec<(&'static str, Scene, FrameView)> {
    let s = blob_scene();
    let with_range = |cam: Camera, w: u32, h: u32, s: &Scene| {
        let mut v = FrameView::single(cam, w, h);
        v.near_far = Some(v.near_far(&s.bounds()));
        v
    };
    let cube = with_range(
        look(DVec3::new(1.2, 1.6, 4.0), DVec3::ZERO, 35.0),
        96,
        80,
        &s,
    );
    let inside = look(
        DVec3::new(0.1, 0.05, 0.3),
        DVec3::new(0.4, -0.2, -1.0),
        60.0,
    );
    let near = look(DVec3::new(0.3, 0.2, 2.5), DVec3::ZERO, 45.0);
    let mut opaque = s.clone();
    opaque.opaque = square_at_z(0.1, [-0.5, -0.5], [0.6, 0.4], [0.9, 0.8, 0.3]);
    let opaque_view = with_range(
        look(DVec3::new(0.8, 0.9, 3.5), DVec3::ZERO, 40.0),
        80,
        80,
        &opaque,
    );
    let mut par = look(DVec3::new(0.5, 1.0, 4.0), DVec3::ZERO, 30.0);
    par.parallel = true;
    par.parallel_scale = 1.4;
    let par_view = with_range(par, 64, 64, &s);
    vec![
        ("cube", s.clone(), cube),
        ("inside", s.clone(), view(inside, 64, 64, (0.01, 10.0))),
        ("near", s.clone(), view(near, 64, 64, (2.0, 8.0))),
        ("opaque", opaque, opaque_view),
        ("parallel", s, par_view),
    ]
}

/// The accuracy goal's four cases on `synthetic:30` at 128×128 rendered by `b` and compared
/// with the reference's committed renders (`tests/data/accuracy/`) by [`crate::imagecmp::check`]
/// under `th` (a diff PNG is written on failure, named `<label>-<case>`): per case its name and
/// statistics, or the first failure.
pub fn synthetic30_accuracy(
    b: &mut dyn Backend,
    label: &str,
    th: crate::imagecmp::Thresholds,
) -> Result<Vec<(String, crate::imagecmp::DiffStats)>, String> {
    use crate::imagecmp::{check, Rgba8Image};
    let m = mesh::synthetic::synthetic(30);
    let arr = m
        .point_arrays
        .first()
        .ok_or("synthetic has no point array")?;
    let s: Vec<f64> = (0..arr.len()).map(|i| arr.magnitude(i)).collect();
    let cases =
        super::cases::accuracy_cases("synthetic30", &m, &s, 128, 128).map_err(|e| e.to_string())?;
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/accuracy");
    let mut out = Vec::new();
    for c in &cases {
        let tile = first_tile(b, &c.scene, &c.view)?;
        let img = Rgba8Image::from_premultiplied(128, 128, &tile.color);
        let expected = Rgba8Image::read_png(&dir.join(format!("{}.png", c.name)))
            .map_err(|e| format!("{}: {e}", c.name))?;
        let st = check(&format!("{label}-{}", c.name), &img, &expected, th)
            .map_err(|e| format!("{}: {e}", c.name))?;
        out.push((c.name.clone(), st));
    }
    Ok(out)
}

/// [`live_cases`] rendered by `b` and by the reference, compared by
/// [`crate::imagecmp::check`] under `th` (a diff PNG named `<label>-<case>` on failure): per
/// case its name and statistics; a failure also when fewer than 200 pixels are drawn.
pub fn live_accuracy(
    b: &mut dyn Backend,
    label: &str,
    th: crate::imagecmp::Thresholds,
) -> Result<Vec<(String, crate::imagecmp::DiffStats)>, String> {
    use crate::imagecmp::{check, Rgba8Image};
    let mut out = Vec::new();
    for (name, scene, view) in live_cases() {
        let (w, h) = (view.wall_width, view.wall_height);
        let want = first_tile(&mut super::ReferenceBackend::new(), &scene, &view)?;
        let got = first_tile(b, &scene, &view)?;
        let want = Rgba8Image::from_premultiplied(w, h, &want.color);
        let got = Rgba8Image::from_premultiplied(w, h, &got.color);
        let st = check(&format!("{label}-{name}"), &got, &want, th)
            .map_err(|e| format!("{name}: {e}"))?;
        let lit = got.data.chunks_exact(4).filter(|p| p[3] > 3).count();
        if lit <= 200 {
            return Err(format!("{name}: only {lit} pixels drawn"));
        }
        out.push((name.to_string(), st));
    }
    Ok(out)
}
