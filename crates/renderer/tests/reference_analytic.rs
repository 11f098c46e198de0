//! The CPU reference against closed-form answers: a single tet, a conforming cube of tets in
//! parallel and perspective views, an opaque square inside a volume, a camera inside the mesh,
//! a camera looking away, an empty piece, and tile-by-tile rendering against the whole wall.

use geom::camera::Camera;
use geom::{DVec3, Rect};
use renderer::reference::scenes::{
    face_aligned_failures, gray_tf, grid_piece, square_at_z, top_view, unit_tet, view, volume_scene,
};
use renderer::reference::ReferenceBackend;
use renderer::{Backend, FrameView, Piece, Scene, TileImage};

fn render(scene: &Scene, v: &FrameView) -> Vec<TileImage> {
    ReferenceBackend::new().render(scene, v).expect("render").0
}

/// World (x, y) of the centre of pixel (i, j) for [`top_view`] at (cx, cy) with `scale`, on a
/// square image of `n` pixels.
fn pixel_xy(cx: f64, cy: f64, scale: f64, n: u32, i: u32, j: u32) -> (f64, f64) {
    let f = |k: u32| -1.0 + 2.0 * (f64::from(k) + 0.5) / f64::from(n);
    (cx + scale * f(i), cy - scale * f(j))
}

#[test]
fn single_tet_constant_scalar() {
    // constant scalar 0.6: colour 0.6 (gray), opacity 0.6·… ramp → O = 0.6; u = 0.5 → τ = 1.2
    let scene = volume_scene(unit_tet(0.6), gray_tf(&[(0.0, 0.0), (1.0, 1.0)]), 0.5);
    let n = 48;
    let img = &render(&scene, &view(top_view(0.5, 0.5, 0.75), n, n, (1.0, 10.0)))[0];
    let mut inside = 0;
    for j in 0..n {
        for i in 0..n {
            let (x, y) = pixel_xy(0.5, 0.5, 0.75, n, i, j);
            let thick = if x >= 0.0 && y >= 0.0 && x + y <= 1.0 {
                1.0 - x - y
            } else {
                0.0
            };
            inside += usize::from(thick > 0.0);
            let a = 1.0 - (-1.2 * thick).exp();
            let px = img.color[(j * n + i) as usize];
            assert!(
                (f64::from(px[3]) - a).abs() < 1e-5,
                "pixel {i},{j}: α {} vs {a}",
                px[3]
            );
            assert!(
                (f64::from(px[0]) - 0.6 * a).abs() < 1e-5,
                "pixel {i},{j}: r {}",
                px[0]
            );
            assert_eq!(img.depth[(j * n + i) as usize], 1.0);
        }
    }
    // the triangle covers (1/2)/(1.5²) of the view
    assert!(
        (inside as f64 / f64::from(n * n) - 0.5 / 2.25).abs() < 0.03,
        "{inside}"
    );
    let fp = img.footprint.expect("footprint");
    assert!(fp.w > 0 && fp.w < 40 && fp.x > 0, "{fp:?}");
}

#[test]
fn cube_of_tets_parallel_is_seamless() {
    // s = x through a 5³ grid (750 tets); looking down z every ray crosses thickness 1 at
    // constant s = x: α = 1 − exp(−O(x)/u), C = x·α (gray colour map, ramp opacity)
    let piece = grid_piece(5, [0.0; 3], [1.0; 3], |p| p[0]);
    assert_eq!(piece.tets.len(), 750);
    let scene = volume_scene(piece, gray_tf(&[(0.0, 0.0), (1.0, 1.0)]), 0.5);
    let n = 40;
    let img = &render(&scene, &view(top_view(0.5, 0.5, 0.6), n, n, (1.0, 10.0)))[0];
    for j in 0..n {
        for i in 0..n {
            let (x, y) = pixel_xy(0.5, 0.5, 0.6, n, i, j);
            let inside = (0.0..=1.0).contains(&x) && (0.0..=1.0).contains(&y);
            let a = if inside { 1.0 - (-x / 0.5).exp() } else { 0.0 };
            let px = img.color[(j * n + i) as usize];
            assert!(
                (f64::from(px[3]) - a).abs() < 1e-4,
                "pixel {i},{j} (x {x}): α {} vs {a}",
                px[3]
            );
            let c = if inside { x * a } else { 0.0 };
            assert!(
                (f64::from(px[1]) - c).abs() < 1e-4,
                "pixel {i},{j}: g {} vs {c}",
                px[1]
            );
        }
    }
}

/// Simpson's rule with `n` (even) intervals.
fn simpson(f: impl Fn(f64) -> f64, a: f64, b: f64, n: usize) -> f64 {
    let h = (b - a) / n as f64;
    let mut s = f(a) + f(b);
    for k in 1..n {
        s += f(a + h * k as f64) * if k % 2 == 1 { 4.0 } else { 2.0 };
    }
    s * h / 3.0
}

#[test]
fn cube_of_tets_perspective_varying_scalar() {
    // s = z, O(s) = s, c(s) = s, u = 1; a perspective ray with cos θ to the z axis crossing the
    // cube from z = 1 to 0: T(z) = exp(−(1 − z²)/(2 cos θ)), C = ∫₀¹ z² T(z) dz / cos θ,
    // α = 1 − exp(−1/(2 cos θ)).
    let piece = grid_piece(4, [0.0; 3], [1.0; 3], |p| p[2]);
    let scene = volume_scene(piece, gray_tf(&[(0.0, 0.0), (1.0, 1.0)]), 1.0);
    let cam = Camera {
        position: DVec3::new(0.5, 0.5, 4.0),
        focal_point: DVec3::new(0.5, 0.5, 0.0),
        ..Camera::default()
    };
    let n = 33;
    let img = &render(&scene, &view(cam, n, n, (0.5, 10.0)))[0];
    let t = 15f64.to_radians().tan();
    let mut checked = 0;
    for j in 0..n {
        for i in 0..n {
            let u = -1.0 + 2.0 * (f64::from(i) + 0.5) / f64::from(n);
            let v = 1.0 - 2.0 * (f64::from(j) + 0.5) / f64::from(n);
            let d = DVec3::new(u * t, v * t, -1.0);
            // entry at z = 1 (distance 3 along −z), exit at z = 0 (distance 4)
            let (top, bottom) = (
                DVec3::new(0.5, 0.5, 4.0) + d * 3.0,
                DVec3::new(0.5, 0.5, 4.0) + d * 4.0,
            );
            let inside = |p: DVec3| (0.0..=1.0).contains(&p.x) && (0.0..=1.0).contains(&p.y);
            if !(inside(top) && inside(bottom)) {
                continue;
            }
            let cos = 1.0 / d.length();
            let a = 1.0 - (-0.5 / cos).exp();
            let c = simpson(
                |z| z * z * (-(1.0 - z * z) / (2.0 * cos)).exp(),
                0.0,
                1.0,
                2000,
            ) / cos;
            let px = img.color[(j * n + i) as usize];
            assert!(
                (f64::from(px[3]) - a).abs() < 1e-4,
                "pixel {i},{j}: α {} vs {a}",
                px[3]
            );
            assert!(
                (f64::from(px[2]) - c).abs() < 1e-4,
                "pixel {i},{j}: b {} vs {c}",
                px[2]
            );
            checked += 1;
        }
    }
    // the bottom face spans 0.5/(4·tan 15°) of the half-view: 15 × 15 pixels
    assert_eq!(checked, 225);
}

#[test]
fn opaque_square_inside_volume_cuts_the_ray() {
    // constant s = 0.5 (O = 0.5, gray 0.5), u = 1 → τ = 0.5; white square at z = 0.5 facing the
    // camera: C = 0.5·α_v + (1 − α_v)·(0.2 + 0.8), α_v = 1 − exp(−0.5·0.5); depth at distance 4.5
    let piece = grid_piece(2, [0.0; 3], [1.0; 3], |_| 0.5);
    let mut scene = volume_scene(piece, gray_tf(&[(0.0, 0.0), (1.0, 1.0)]), 1.0);
    scene.opaque = square_at_z(0.5, [0.25, 0.25], [0.75, 0.75], [1.0; 3]);
    let n = 32;
    let img = &render(&scene, &view(top_view(0.5, 0.5, 0.5), n, n, (1.0, 10.0)))[0];
    let av = 1.0 - (-0.25f64).exp();
    let ac = 1.0 - (-0.5f64).exp();
    for j in 0..n {
        for i in 0..n {
            let (x, y) = pixel_xy(0.5, 0.5, 0.5, n, i, j);
            let k = (j * n + i) as usize;
            let px = img.color[k];
            if (0.25..=0.75).contains(&x) && (0.25..=0.75).contains(&y) {
                assert!((px[3] - 1.0).abs() < 1e-6);
                assert!(
                    (f64::from(px[0]) - (0.5 * av + (1.0 - av))).abs() < 1e-5,
                    "{px:?}"
                );
                // parallel depth: (d − near)/(far − near)
                assert!((f64::from(img.depth[k]) - 3.5 / 9.0).abs() < 1e-6);
            } else {
                assert!((f64::from(px[3]) - ac).abs() < 1e-5, "{i},{j} {px:?}");
                assert_eq!(img.depth[k], 1.0);
            }
        }
    }
}

#[test]
fn camera_inside_the_mesh_integrates_from_near() {
    // eye at the centre of a 2-wide cube looking down −z; the central ray (odd image) runs from
    // the near plane to z = −1: α = 1 − exp(−τ(1 − near))
    let piece = grid_piece(3, [-1.0; 3], [1.0; 3], |_| 0.8);
    let scene = volume_scene(piece, gray_tf(&[(0.0, 0.0), (1.0, 1.0)]), 2.0);
    let cam = Camera {
        position: DVec3::ZERO,
        focal_point: DVec3::new(0.0, 0.0, -1.0),
        ..Camera::default()
    };
    let n = 33;
    let img = &render(&scene, &view(cam, n, n, (0.1, 10.0)))[0];
    let a = 1.0 - (-(0.8 / 2.0) * 0.9f64).exp();
    let px = img.color[(16 * n + 16) as usize];
    assert!((f64::from(px[3]) - a).abs() < 1e-5, "{px:?} vs {a}");
    // every pixel sees the volume (the cube surrounds the eye)
    assert!(img.color.iter().all(|p| p[3] > 0.1));
    assert_eq!(img.footprint, Some(Rect::new(0, 0, 33, 33)));
}

#[test]
fn camera_looking_away_and_empty_piece_render_nothing() {
    let piece = grid_piece(2, [0.0; 3], [1.0; 3], |p| p[0]);
    let scene = volume_scene(piece, gray_tf(&[(0.0, 1.0), (1.0, 1.0)]), 1.0);
    let away = Camera {
        position: DVec3::new(0.5, 0.5, 3.0),
        focal_point: DVec3::new(0.5, 0.5, 6.0),
        ..Camera::default()
    };
    let img = &render(&scene, &view(away, 16, 16, (0.1, 10.0)))[0];
    assert!(img.color.iter().all(|p| *p == [0.0; 4]));
    assert_eq!(img.footprint, None);
    let empty = volume_scene(Piece::default(), gray_tf(&[(0.0, 1.0), (1.0, 1.0)]), 1.0);
    let v = FrameView::single(top_view(0.0, 0.0, 1.0), 7, 5);
    let img = &render(&empty, &v)[0];
    assert_eq!((img.color.len(), img.depth.len()), (35, 35));
    assert!(img.color.iter().all(|p| *p == [0.0; 4]) && img.depth.iter().all(|&d| d == 1.0));
    assert_eq!(img.footprint, None);
}

#[test]
fn tiles_stitch_to_the_whole_wall() {
    let piece = grid_piece(4, [0.0; 3], [1.0; 3], |p| (p[0] * 3.0).sin() * p[1] + p[2]);
    let mut tf = renderer::TransferFunction::preset("viridis").unwrap();
    tf.rescale(-0.5, 2.0);
    let mut scene = volume_scene(piece, tf, 0.3);
    scene.opaque = square_at_z(0.4, [0.1, 0.2], [0.8, 0.7], [0.9, 0.5, 0.2]);
    let mut cam = Camera::default();
    cam.reset(&geom::Aabb::new(DVec3::ZERO, DVec3::ONE), 61.0 / 37.0);
    cam.azimuth(30.0);
    cam.elevation(25.0);
    let (w, h) = (61u32, 37u32);
    let nf = cam.clipping_range(&geom::Aabb::new(DVec3::ZERO, DVec3::ONE));
    let whole = &render(&scene, &view(cam, w, h, nf))[0];
    let tiles = vec![
        Rect::new(0, 0, 30, 20),
        Rect::new(30, 0, 31, 20),
        Rect::new(0, 20, 30, 17),
        Rect::new(30, 20, 31, 17),
    ];
    let mut v = FrameView::new(cam, w, h, tiles.clone());
    v.near_far = Some(nf);
    let parts = render(&scene, &v);
    assert_eq!(parts.len(), 4);
    let mut covered = 0;
    for (img, r) in parts.iter().zip(&tiles) {
        assert_eq!(img.rect, *r);
        for j in 0..r.h {
            for i in 0..r.w {
                let a = img.color[(j * r.w + i) as usize];
                let k = ((r.y + j) * i64::from(w) + r.x + i) as usize;
                let b = whole.color[k];
                for c in 0..4 {
                    assert!((a[c] - b[c]).abs() <= 1e-6, "tile {r:?} pixel {i},{j}");
                }
                assert_eq!(img.depth[(j * r.w + i) as usize], whole.depth[k]);
                covered += usize::from(b[3] > 0.0);
            }
        }
    }
    assert!(covered > 600, "{covered}");
}

/// Rays lying in tet faces ([`face_aligned_failures`]): α exact to 1e−6, the grey to 5e−5 (the
/// reference's convergence).
#[test]
fn rays_in_tet_faces_count_once() {
    let mut fails = Vec::new();
    for parallel in [true, false] {
        fails.extend(face_aligned_failures(
            &mut ReferenceBackend::new(),
            parallel,
            [1e-6, 5e-5],
        ));
    }
    assert!(fails.is_empty(), "{}", fails.join("\n"));
}
