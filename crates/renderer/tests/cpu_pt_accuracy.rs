//! The native CPU projected-tetrahedra backend against the CPU reference: the accuracy cases
//! on `synthetic:30` at 128×128 against the reference's committed renders
//! (`tests/data/accuracy/`, made by `TESSERA_BLESS=1 cargo test -p renderer --test
//! reference_accuracy`), and small scenes rendered live by both (camera inside the mesh, near
//! plane crossing it, opaque geometry inside). Thresholds on the RGBA8 result: max channel error
//! 8/255 and PSNR ≥ 40 dB (the accuracy goal); a diff PNG is written on failure.

use geom::camera::Camera;
use geom::DVec3;
use renderer::cpu_pt::CpuPtBackend;
use renderer::imagecmp::{check, Rgba8Image, Thresholds};
use renderer::reference::cases::accuracy_cases;
use renderer::reference::scenes::{grid_piece, square_at_z, volume_scene};
use renderer::reference::ReferenceBackend;
use renderer::{Backend, FrameView, Scene, TransferFunction};
use std::path::PathBuf;

const TH: Thresholds = Thresholds { max: 8, mean: 1.0 };

fn rgba8(w: u32, h: u32, b: &mut dyn Backend, scene: &Scene, view: &FrameView) -> Rgba8Image {
    let (tiles, _) = b.render(scene, view).expect("renders");
    Rgba8Image::from_premultiplied(w, h, &tiles[0].color)
}

#[test]
fn synthetic_30_cases_match_the_reference() {
    let m = mesh::synthetic::synthetic(30);
    let arr = m
        .point_arrays
        .first()
        .expect("synthetic has a point scalar");
    let s: Vec<f64> = (0..arr.len()).map(|i| arr.magnitude(i)).collect();
    let cases = accuracy_cases("synthetic30", &m, &s, 128, 128).unwrap();
    assert_eq!(cases.len(), 4);
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/accuracy");
    let mut backend = CpuPtBackend::new();
    for c in &cases {
        let img = rgba8(128, 128, &mut backend, &c.scene, &c.view);
        // The committed files are the reference backend's (blessed by reference_accuracy only).
        let path = dir.join(format!("{}.png", c.name));
        let expected = Rgba8Image::read_png(&path).expect("committed reference");
        let st = check(&format!("cpu-pt-{}", c.name), &img, &expected, TH)
            .unwrap_or_else(|e| panic!("{}: {e}", c.name));
        eprintln!(
            "{}: max {} mean {:.3} psnr {:.1}",
            c.name, st.max, st.mean, st.psnr
        );
        assert!(st.psnr >= 40.0, "{}: PSNR {:.1} dB", c.name, st.psnr);
    }
}

fn compare_live(name: &str, scene: &Scene, view: &FrameView) {
    let (w, h) = (view.wall_width, view.wall_height);
    let want = rgba8(w, h, &mut ReferenceBackend::new(), scene, view);
    let got = rgba8(w, h, &mut CpuPtBackend::new(), scene, view);
    let st = check(&format!("cpu-pt-{name}"), &got, &want, TH).unwrap_or_else(|e| panic!("{e}"));
    eprintln!(
        "{name}: max {} mean {:.3} psnr {:.1}",
        st.max, st.mean, st.psnr
    );
    assert!(st.psnr >= 40.0, "{name}: PSNR {:.1} dB", st.psnr);
    let lit = got.data.chunks_exact(4).filter(|p| p[3] > 3).count();
    assert!(lit > 200, "{name}: {lit} pixels drawn");
}

fn blob_scene() -> Scene {
    let piece = grid_piece(6, [-1.0; 3], [1.0; 3], |p| {
        let r2 = p[0] * p[0] + p[1] * p[1] + p[2] * p[2];
        (-1.5 * r2).exp() + 0.2 * p[0]
    });
    let mut tf = TransferFunction::default();
    tf.rescale(-0.2, 1.2);
    volume_scene(piece, tf, 0.5)
}

fn camera(position: DVec3, focal: DVec3, angle: f64) -> Camera {
    Camera {
        position,
        focal_point: focal,
        view_up: DVec3::Y,
        view_angle: angle,
        ..Camera::default()
    }
}

#[test]
fn small_cube_matches_the_reference() {
    let cam = camera(DVec3::new(1.2, 1.6, 4.0), DVec3::ZERO, 35.0);
    let mut view = FrameView::single(cam, 96, 80);
    let s = blob_scene();
    view.near_far = Some(view.near_far(&s.bounds()));
    compare_live("cube", &s, &view);
}

#[test]
fn camera_inside_matches_the_reference() {
    let cam = camera(
        DVec3::new(0.1, 0.05, 0.3),
        DVec3::new(0.4, -0.2, -1.0),
        60.0,
    );
    let mut view = FrameView::single(cam, 64, 64);
    view.near_far = Some((0.01, 10.0));
    compare_live("inside", &blob_scene(), &view);
}

#[test]
fn near_plane_crossing_matches_the_reference() {
    let cam = camera(DVec3::new(0.3, 0.2, 2.5), DVec3::ZERO, 45.0);
    let mut view = FrameView::single(cam, 64, 64);
    view.near_far = Some((2.0, 8.0));
    compare_live("near", &blob_scene(), &view);
}

#[test]
fn opaque_inside_volume_matches_the_reference() {
    let mut s = blob_scene();
    s.opaque = square_at_z(0.1, [-0.5, -0.5], [0.6, 0.4], [0.9, 0.8, 0.3]);
    let cam = camera(DVec3::new(0.8, 0.9, 3.5), DVec3::ZERO, 40.0);
    let mut view = FrameView::single(cam, 80, 80);
    view.near_far = Some(view.near_far(&s.bounds()));
    compare_live("opaque", &s, &view);
}

#[test]
fn parallel_projection_matches_the_reference() {
    let mut cam = camera(DVec3::new(0.5, 1.0, 4.0), DVec3::ZERO, 30.0);
    cam.parallel = true;
    cam.parallel_scale = 1.4;
    let mut view = FrameView::single(cam, 64, 64);
    let s = blob_scene();
    view.near_far = Some(view.near_far(&s.bounds()));
    compare_live("parallel", &s, &view);
}
