//! Image tests of the native CPU projected-tetrahedra backend against values computed
//! independently (analytic Beer–Lambert along rays clipped by hand) and against itself (tiles
//! against the whole wall, reduced resolution against full).

use geom::camera::Camera;
use geom::{DVec3, Rect};
use renderer::cpu_pt::CpuPtBackend;
use renderer::reference::scenes::{box_chord, face_aligned_failures};
use renderer::scene::shade;
use renderer::transfer::{ColorMap, ColorSpace, PiecewiseFunction};
use renderer::{Backend, FrameView, OpaqueMesh, Piece, Scene, TileImage, TransferFunction};

/// A box [lo, hi]³ cut into n³ cubes of 6 tets each (Kuhn: conforming), scalar `f` per point.
fn cube_piece(n: usize, lo: f64, hi: f64, f: impl Fn(DVec3) -> f64) -> Piece {
    let m = n + 1;
    let h = (hi - lo) / n as f64;
    let mut piece = Piece::default();
    for k in 0..m {
        for j in 0..m {
            for i in 0..m {
                let p = DVec3::new(i as f64, j as f64, k as f64) * h + DVec3::splat(lo);
                piece.points.push(p.as_vec3().into());
                piece.scalars.push(f(p) as f32);
            }
        }
    }
    let id = |i: usize, j: usize, k: usize| ((k * m + j) * m + i) as u32;
    let perms = [
        [0, 1, 2],
        [0, 2, 1],
        [1, 0, 2],
        [1, 2, 0],
        [2, 0, 1],
        [2, 1, 0],
    ];
    for k in 0..n {
        for j in 0..n {
            for i in 0..n {
                for p in perms {
                    let mut c = [i, j, k];
                    let mut tet = [id(c[0], c[1], c[2]); 4];
                    for (s, &axis) in p.iter().enumerate() {
                        c[axis] += 1;
                        tet[s + 1] = id(c[0], c[1], c[2]);
                    }
                    piece.tets.push(tet);
                }
            }
        }
    }
    piece
}

/// Colour `rgb` everywhere, opacity `o` everywhere, over scalars 0..1.
fn constant_tf(rgb: [f64; 3], o: f64) -> TransferFunction {
    TransferFunction {
        name: "constant".into(),
        color: ColorMap::from_points(ColorSpace::Rgb, &[(0.0, rgb), (1.0, rgb)]),
        opacity: PiecewiseFunction::from_points(&[(0.0, o), (1.0, o)]),
    }
}

fn scene(piece: Piece, tf: TransferFunction, unit: f32) -> Scene {
    Scene {
        piece,
        opaque: OpaqueMesh::default(),
        tf,
        unit_distance: unit,
        volume: true,
        generation: 1,
    }
}

fn render(scene: &Scene, view: &FrameView) -> Vec<TileImage> {
    let mut b = CpuPtBackend::new();
    b.render(scene, view).expect("renders").0
}

fn look(position: DVec3, focal: DVec3, angle: f64) -> Camera {
    Camera {
        position,
        focal_point: focal,
        view_up: DVec3::Y,
        view_angle: angle,
        ..Camera::default()
    }
}

/// Single tet (0,0,0), (1,0,0), (0,1,0), (0,0,1) seen down −z in parallel projection; the
/// scalar is z, opacity O(s) = s, so a ray at (x, y) crosses ℓ = 1 − x − y with the scalar
/// going from ℓ to 0: α = 1 − exp(−ℓ·(ℓ/2)/u).
#[test]
fn single_tet_matches_beer_lambert() {
    let piece = Piece {
        points: vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
        ],
        scalars: vec![0.0, 0.0, 0.0, 1.0],
        tets: vec![[0, 1, 2, 3]],
    };
    let mut tf = constant_tf([1.0, 0.5, 0.25], 1.0);
    tf.opacity = PiecewiseFunction::from_points(&[(0.0, 0.0), (1.0, 1.0)]);
    let unit = 0.25f32;
    let s = scene(piece, tf, unit);
    let mut cam = look(DVec3::new(0.5, 0.5, 5.0), DVec3::new(0.5, 0.5, 0.0), 30.0);
    cam.parallel = true;
    cam.parallel_scale = 0.6;
    let (w, h) = (64u32, 64u32);
    let view = FrameView::single(cam, w, h);
    let img = &render(&s, &view)[0];
    let mut checked = 0;
    for j in 0..h {
        for i in 0..w {
            let (o, _) = cam.wall_ray(w, h, i as f64 + 0.5, j as f64 + 0.5);
            let ell = 1.0 - o.x - o.y;
            let px = img.color[(j * w + i) as usize];
            if o.x < 0.02 || o.y < 0.02 || ell < 0.02 {
                continue; // near the silhouette
            }
            let alpha = 1.0 - (-ell * (ell / 2.0) / unit as f64).exp();
            assert!(
                (px[3] as f64 - alpha).abs() < 2e-4,
                "({i},{j}) {px:?} vs {alpha}"
            );
            assert!((px[1] as f64 - 0.5 * alpha).abs() < 2e-4);
            checked += 1;
        }
    }
    assert!(checked > 500, "{checked}");
    // Outside the silhouette: nothing.
    assert_eq!(img.color[(5 * w + 60) as usize], [0.0; 4]);
    let fp = img.footprint.expect("footprint");
    assert!(fp.w < 64 && fp.h < 64 && fp.w > 30, "{fp:?}");
}

/// Beer–Lambert through a homogeneous cube of tets, perspective, for a camera outside, one
/// whose near plane cuts the cube, and one inside the cube.
fn check_homogeneous_cube(cam: Camera, near_far: Option<(f64, f64)>) {
    let piece = cube_piece(4, -1.0, 1.0, |p| 0.5 + 0.1 * p.x);
    let (o, unit) = (0.6, 0.8f32);
    let s = scene(piece, constant_tf([0.2, 0.6, 1.0], o), unit);
    let (w, h) = (48u32, 40u32);
    let mut view = FrameView::single(cam, w, h);
    view.near_far = near_far;
    let (near, _) = view.near_far(&s.bounds());
    let img = &render(&s, &view)[0];
    let dir = cam.direction();
    let mut hit = 0;
    for j in 0..h {
        for i in 0..w {
            let (eye, d) = cam.wall_ray(w, h, i as f64 + 0.5, j as f64 + 0.5);
            let px = img.color[(j * w + i) as usize];
            let t_near = near / d.dot(dir);
            let want = match box_chord(eye, d, -1.0, 1.0) {
                Some((a, b)) if b > t_near => {
                    hit += 1;
                    1.0 - (-(b - a.max(t_near)) * o / unit as f64).exp()
                }
                _ => 0.0,
            };
            assert!(
                (px[3] as f64 - want).abs() < 5e-4,
                "({i},{j}) {px:?} vs {want}"
            );
            assert!((px[2] as f64 - want).abs() < 5e-4);
            assert_eq!(img.depth[(j * w + i) as usize], 1.0);
        }
    }
    assert!(hit > 100, "{hit}");
}

#[test]
fn homogeneous_cube_outside() {
    check_homogeneous_cube(look(DVec3::new(1.5, 2.0, 5.0), DVec3::ZERO, 40.0), None);
}

#[test]
fn mesh_crossing_the_near_plane() {
    let cam = look(DVec3::new(0.3, 0.2, 3.0), DVec3::ZERO, 50.0);
    check_homogeneous_cube(cam, Some((2.5, 10.0)));
}

#[test]
fn camera_inside_the_mesh() {
    let cam = look(
        DVec3::new(0.13, -0.21, 0.37),
        DVec3::new(0.5, 0.3, -1.0),
        70.0,
    );
    check_homogeneous_cube(cam, Some((0.05, 10.0)));
}

/// An opaque white cube [−0.3, 0.3]³ inside the translucent cube: in front of it the volume's
/// segment is cut at the surface, and the shaded surface shows through (1 − α).
#[test]
fn opaque_cube_inside_translucent_volume() {
    let piece = cube_piece(3, -1.0, 1.0, |_| 0.5);
    let (o, unit) = (0.5, 1.0f32);
    let mut s = scene(piece, constant_tf([1.0, 0.0, 0.0], o), unit);
    let c = 0.3f32;
    let mut opaque = OpaqueMesh::default();
    for k in 0..8 {
        let b = |bit: usize| if k & bit == 0 { -c } else { c };
        opaque.points.push([b(1), b(2), b(4)]);
        opaque.colors.push([1.0, 1.0, 1.0]);
    }
    // Two triangles per face of the cube (corner index bits: 1 = x, 2 = y, 4 = z).
    for (axis, side) in [(1, 0), (1, 1), (2, 0), (2, 1), (4, 0), (4, 1)] {
        let others: Vec<u32> = [1u32, 2, 4].into_iter().filter(|&a| a != axis).collect();
        let base = if side == 1 { axis } else { 0 };
        let q = [0, others[0], others[0] | others[1], others[1]].map(|x| x | base);
        opaque.triangles.push([q[0], q[1], q[2]]);
        opaque.triangles.push([q[0], q[2], q[3]]);
    }
    s.opaque = opaque;
    let cam = look(DVec3::new(0.4, 0.3, 4.0), DVec3::ZERO, 40.0);
    let (w, h) = (40u32, 40u32);
    let view = FrameView::single(cam, w, h);
    let img = &render(&s, &view)[0];
    let mut on_cube = 0;
    for j in 0..h {
        for i in 0..w {
            let (eye, d) = cam.wall_ray(w, h, i as f64 + 0.5, j as f64 + 0.5);
            let px = img.color[(j * w + i) as usize];
            let Some((a, b)) = box_chord(eye, d, -1.0, 1.0) else {
                assert!(px[3] < 1e-5, "({i},{j}) {px:?}");
                continue;
            };
            let (stop, surf) = match box_chord(eye, d, -c as f64, c as f64) {
                Some((t, _)) => {
                    // The face hit: the axis whose slab entry is t.
                    let p = eye + d * t;
                    let n = if (p.x.abs() - c as f64).abs() < 1e-9 {
                        DVec3::X
                    } else if (p.y.abs() - c as f64).abs() < 1e-9 {
                        DVec3::Y
                    } else {
                        DVec3::Z
                    };
                    (t, Some(shade([1.0; 3], -n.dot(d) as f32)))
                }
                None => (b, None),
            };
            // Skip rays that graze the opaque cube's silhouette.
            let (outer, inner) = (c as f64 + 0.02, c as f64 - 0.02);
            if box_chord(eye, d, -outer, outer).is_some()
                != box_chord(eye, d, -inner, inner).is_some()
            {
                continue;
            }
            let alpha = 1.0 - (-(stop - a) * o / unit as f64).exp();
            let (r, g) = match surf {
                Some(rgb) => {
                    on_cube += 1;
                    assert!(img.depth[(j * w + i) as usize] < 1.0);
                    (
                        alpha + (1.0 - alpha) * rgb[0] as f64,
                        (1.0 - alpha) * rgb[1] as f64,
                    )
                }
                None => (alpha, 0.0),
            };
            assert!((px[0] as f64 - r).abs() < 1e-3, "({i},{j}) {px:?} vs {r}");
            assert!((px[1] as f64 - g).abs() < 1e-3, "({i},{j}) {px:?} vs {g}");
        }
    }
    assert!(on_cube > 50, "{on_cube}");
}

fn smooth_scene() -> Scene {
    let piece = cube_piece(5, -1.0, 1.0, |p| {
        0.5 + 0.4 * (2.0 * p.x).sin() * (1.5 * p.y + 0.3).cos() + 0.1 * p.z
    });
    scene(piece, TransferFunction::default(), 0.7)
}

fn max_diff(a: &[[f32; 4]], b: &[[f32; 4]]) -> (f32, f32) {
    let mut m = 0.0f32;
    let mut sum = 0.0f64;
    for (x, y) in a.iter().zip(b) {
        for k in 0..4 {
            let d = (x[k] - y[k]).abs();
            m = m.max(d);
            sum += d as f64;
        }
    }
    (m, (sum / (4 * a.len().max(1)) as f64) as f32)
}

/// The tiles of a wall rendered together, stitched, equal the whole wall rendered at once.
fn check_tiles_stitch(scale: f32) {
    let s = smooth_scene();
    let cam = look(DVec3::new(1.0, 1.5, 4.5), DVec3::ZERO, 30.0);
    let (w, h) = (90u32, 70u32);
    let mut b = CpuPtBackend::new();
    b.set_resolution_scale(scale).unwrap();
    let mut whole = FrameView::single(cam, w, h);
    whole.near_far = Some(whole.near_far(&s.bounds()));
    let full = &b.render(&s, &whole).unwrap().0[0];
    let tiles = vec![
        Rect::new(0, 0, 37, 29),
        Rect::new(37, 0, 53, 29),
        Rect::new(0, 29, 37, 41),
        Rect::new(37, 29, 53, 41),
    ];
    let mut tiled = whole.clone();
    tiled.tiles = tiles.clone();
    let parts = b.render(&s, &tiled).unwrap().0;
    let mut stitched = vec![[0.0f32; 4]; (w * h) as usize];
    for (t, img) in tiles.iter().zip(&parts) {
        assert_eq!(img.rect, *t);
        for j in 0..t.h {
            for i in 0..t.w {
                stitched[((t.y + j) * w as i64 + t.x + i) as usize] =
                    img.color[(j * t.w + i) as usize];
            }
        }
    }
    let (m, mean) = max_diff(&stitched, &full.color);
    assert!(
        m <= 2.0 / 255.0 && mean < 0.1 / 255.0,
        "max {m} mean {mean}"
    );
    let lit = full.color.iter().filter(|c| c[3] > 0.05).count();
    assert!(lit > 1000, "{lit}");
}

#[test]
fn tiles_stitch_to_the_whole_wall() {
    check_tiles_stitch(1.0);
}

#[test]
fn tiles_stitch_at_half_resolution() {
    check_tiles_stitch(0.5);
}

/// Half resolution is close to full resolution on a smooth volume.
#[test]
fn half_resolution_approximates_full() {
    let s = smooth_scene();
    let cam = look(DVec3::new(1.0, 1.5, 4.5), DVec3::ZERO, 30.0);
    let view = FrameView::single(cam, 96, 96);
    let mut b = CpuPtBackend::new();
    let full = b.render(&s, &view).unwrap().0.remove(0);
    b.set_resolution_scale(0.5).unwrap();
    let half = b.render(&s, &view).unwrap().0.remove(0);
    let (_, mean) = max_diff(&full.color, &half.color);
    assert!(mean < 0.01, "mean {mean}");
    assert!(b.set_resolution_scale(0.0).is_err());
    assert!(b.set_resolution_scale(1.5).is_err());
}

/// The frame budget halves the scale down to ¼ when frames are too slow and restores it.
#[test]
fn frame_budget_picks_the_resolution() {
    let s = smooth_scene();
    let cam = look(DVec3::new(1.0, 1.5, 4.5), DVec3::ZERO, 30.0);
    let view = FrameView::single(cam, 32, 32);
    let mut b = CpuPtBackend::new();
    b.set_frame_budget(Some(1e-12));
    let mut scales = Vec::new();
    for _ in 0..3 {
        let tiles = b.render(&s, &view).unwrap().0;
        assert_eq!(tiles[0].color.len(), 32 * 32);
        scales.push(b.resolution_scale());
    }
    assert_eq!(scales, [0.5, 0.25, 0.25]);
    b.set_frame_budget(Some(1e9));
    b.render(&s, &view).unwrap();
    b.render(&s, &view).unwrap();
    assert_eq!(b.resolution_scale(), 1.0);
}

#[test]
fn empty_piece_renders_nothing() {
    let s = scene(Piece::default(), TransferFunction::default(), 1.0);
    let cam = look(DVec3::new(0.0, 0.0, 5.0), DVec3::ZERO, 30.0);
    let img = &render(&s, &FrameView::single(cam, 17, 9))[0];
    assert_eq!(img.color.len(), 17 * 9);
    assert!(img.color.iter().all(|c| *c == [0.0; 4]));
    assert!(img.depth.iter().all(|d| *d == 1.0));
    assert_eq!(img.footprint, None);
}

#[test]
fn camera_looking_away_renders_nothing() {
    let s = smooth_scene();
    let cam = look(DVec3::new(0.0, 0.0, 5.0), DVec3::new(0.0, 0.0, 10.0), 30.0);
    let mut view = FrameView::single(cam, 32, 32);
    view.near_far = Some((0.1, 20.0));
    let img = &render(&s, &view)[0];
    assert!(img.color.iter().all(|c| *c == [0.0; 4]));
    assert_eq!(img.footprint, None);
}

#[test]
fn bad_input_is_an_error() {
    let mut s = smooth_scene();
    s.piece.tets.push([0, 1, 2, 999_999]);
    let cam = look(DVec3::new(0.0, 0.0, 5.0), DVec3::ZERO, 30.0);
    let mut b = CpuPtBackend::new();
    assert!(b.render(&s, &FrameView::single(cam, 8, 8)).is_err());
}

/// Rays lying in tet faces ([`face_aligned_failures`]): cpu-pt's edge-on faces give each such
/// sample to exactly one of the two tets sharing the face (α to 5e−4, the grey to 2e−3).
fn check_face_aligned_views(parallel: bool) {
    let fails = face_aligned_failures(&mut CpuPtBackend::new(), parallel, [5e-4, 2e-3]);
    assert!(fails.is_empty(), "{}", fails.join("\n"));
}

#[test]
fn rays_in_tet_faces_parallel() {
    check_face_aligned_views(true);
}

#[test]
fn rays_in_tet_faces_perspective() {
    check_face_aligned_views(false);
}
