//! The CPU reference against committed PNGs (64×64), and its speed on ~50k tets.
//!
//! Remake the references with
//! `TESSERA_BLESS=1 cargo test -p renderer --test reference_images`.
//! Thresholds: max channel error 2/255, mean 0.05/255 (floating-point differences between
//! machines only). On failure the actual and a diff image go to `$TESSERA_DIFF_DIR`.

use geom::camera::Camera;
use geom::{Aabb, DVec3};
use renderer::imagecmp::{check_reference, Rgba8Image, Thresholds};
use renderer::isosurface::piece_isosurface_colored;
use renderer::reference::scenes::{grid_piece, volume_scene};
use renderer::reference::ReferenceBackend;
use renderer::{Backend, FrameView, Scene, TransferFunction};
use std::path::PathBuf;

const TH: Thresholds = Thresholds { max: 2, mean: 0.05 };

fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

/// A smooth blob over a 6³ grid (1296 tets): s = exp(−4|p − c|²), Cool to Warm rescaled to
/// its range, unit distance 0.25, with the isosurface s = 0.6 inside.
fn blob_scene() -> Scene {
    let piece = grid_piece(6, [-1.0; 3], [1.0; 3], |p| {
        let d2 = (p[0] - 0.2).powi(2) + p[1].powi(2) + (p[2] + 0.1).powi(2);
        (-2.0 * d2).exp()
    });
    let (lo, hi) = piece
        .scalars
        .iter()
        .fold((f32::MAX, f32::MIN), |(a, b), &s| (a.min(s), b.max(s)));
    let mut tf = TransferFunction::preset("Cool to Warm").unwrap();
    tf.rescale(f64::from(lo), f64::from(hi));
    let mut scene = volume_scene(piece, tf, 0.25);
    scene.opaque = piece_isosurface_colored(&scene.piece, 0.6, &scene.tf);
    assert!(!scene.opaque.triangles.is_empty());
    scene
}

fn reset_view(w: u32, h: u32, az: f64, el: f64) -> FrameView {
    let b = Aabb::new(DVec3::splat(-1.0), DVec3::splat(1.0));
    let mut cam = Camera::default();
    cam.reset(&b, f64::from(w) / f64::from(h));
    cam.azimuth(az);
    cam.elevation(el);
    let mut v = FrameView::single(cam, w, h);
    v.near_far = Some(cam.clipping_range(&b));
    v
}

#[test]
fn blob_with_isosurface_matches_committed_png() {
    let scene = blob_scene();
    let view = reset_view(64, 64, 35.0, 20.0);
    let (tiles, _) = ReferenceBackend::new().render(&scene, &view).unwrap();
    let img = Rgba8Image::over_background(64, 64, &tiles[0].color, [0.0; 3]);
    let st =
        check_reference(&img, &data("reference-blob-64.png"), TH).unwrap_or_else(|e| panic!("{e}"));
    assert!(st.max <= TH.max);
    // the isosurface is opaque and in view: some pixels are fully opaque
    assert!(tiles[0].color.iter().filter(|p| p[3] >= 0.999).count() > 100);
    assert!(tiles[0].depth.iter().any(|&d| d < 1.0));
}

#[test]
fn volume_only_parallel_matches_committed_png() {
    let mut scene = blob_scene();
    scene.opaque = Default::default();
    scene.tf = TransferFunction::preset("viridis").unwrap();
    let (lo, hi) = (0.0, 1.0);
    scene.tf.rescale(lo, hi);
    let mut view = reset_view(64, 48, -60.0, 10.0);
    view.camera.parallel = true;
    let (tiles, _) = ReferenceBackend::new().render(&scene, &view).unwrap();
    let img = Rgba8Image::over_background(64, 48, &tiles[0].color, [0.1, 0.1, 0.1]);
    check_reference(&img, &data("reference-blob-parallel-64x48.png"), TH)
        .unwrap_or_else(|e| panic!("{e}"));
}

#[test]
fn fifty_thousand_tets_at_128_within_seconds() {
    // 20³ cubes = 48 000 tets
    let piece = grid_piece(20, [-1.0; 3], [1.0; 3], |p| {
        (p[0] * 2.0).sin() * (p[1] * 3.0).cos() + p[2]
    });
    assert_eq!(piece.tets.len(), 48_000);
    let mut tf = TransferFunction::preset("inferno").unwrap();
    tf.rescale(-2.0, 2.0);
    let scene = volume_scene(piece, tf, 0.2);
    let view = reset_view(128, 128, 20.0, 30.0);
    let t = std::time::Instant::now();
    let (tiles, timings) = ReferenceBackend::new().render(&scene, &view).unwrap();
    let secs = t.elapsed().as_secs_f64();
    eprintln!("48k tets at 128×128: {secs:.2} s ({timings:?})");
    assert!(tiles[0].color.iter().filter(|p| p[3] > 0.5).count() > 3000);
    assert!(secs < 30.0, "{secs} s");
}
