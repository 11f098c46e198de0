//! Image tests of the native CPU projected-tetrahedra backend against values computed
//! independently (analytic Beer–Lambert along rays clipped by hand) and against itself (tiles
//! against the whole wall, reduced resolution against full): the bodies shared with the other
//! backends' tests are in `renderer::reference::scenes`.

use geom::DVec3;
use renderer::cpu_pt::CpuPtBackend;
use renderer::reference::scenes::{
    color_diff, face_aligned_failures, homogeneous_cube_failures, homogeneous_cube_views, look,
    opaque_cube_failures, single_tet_failures, smooth_scene, tile_stitch_failures, volume_scene,
};
use renderer::{Backend, FrameView, Piece, TransferFunction};

fn assert_none(fails: Vec<String>) {
    assert!(fails.is_empty(), "{}", fails.join("\n"));
}

/// A single tet seen down −z in parallel projection: α = 1 − exp(−ℓ·(ℓ/2)/u) per ray.
#[test]
fn single_tet_matches_beer_lambert() {
    assert_none(single_tet_failures(&mut CpuPtBackend::new()));
}

/// Beer–Lambert through a homogeneous cube of tets, perspective: a camera outside, one whose
/// near plane cuts the cube, and one inside it.
#[test]
fn homogeneous_cube_outside_cut_by_near_plane_and_from_inside() {
    for (name, cam, near_far) in homogeneous_cube_views() {
        let fails = homogeneous_cube_failures(&mut CpuPtBackend::new(), cam, near_far);
        assert!(fails.is_empty(), "{name}: {}", fails.join("\n"));
    }
}

/// An opaque white cube inside a translucent one: the volume's segment is cut at the surface.
#[test]
fn opaque_cube_inside_translucent_volume() {
    assert_none(opaque_cube_failures(&mut CpuPtBackend::new()));
}

#[test]
fn tiles_stitch_to_the_whole_wall() {
    assert_none(tile_stitch_failures(&mut CpuPtBackend::new(), 1.0));
}

#[test]
fn tiles_stitch_at_half_resolution() {
    assert_none(tile_stitch_failures(&mut CpuPtBackend::new(), 0.5));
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
    let (_, mean) = color_diff(&full.color, &half.color);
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
    let s = volume_scene(Piece::default(), TransferFunction::default(), 1.0);
    let cam = look(DVec3::new(0.0, 0.0, 5.0), DVec3::ZERO, 30.0);
    let img = CpuPtBackend::new()
        .render(&s, &FrameView::single(cam, 17, 9))
        .unwrap()
        .0
        .remove(0);
    assert_eq!(img.color.len(), 17 * 9);
    assert!(img.color.iter().all(|c| *c == [0.0; 4]));
    assert!(img.depth.iter().all(|d| *d == 1.0));
    assert_eq!(img.footprint, None);
}

#[test]
fn camera_looking_away_renders_nothing() {
    let cam = look(DVec3::new(0.0, 0.0, 5.0), DVec3::new(0.0, 0.0, 10.0), 30.0);
    let mut view = FrameView::single(cam, 32, 32);
    view.near_far = Some((0.1, 20.0));
    let img = CpuPtBackend::new()
        .render(&smooth_scene(), &view)
        .unwrap()
        .0
        .remove(0);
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
#[test]
fn rays_in_tet_faces_parallel() {
    assert_none(face_aligned_failures(
        &mut CpuPtBackend::new(),
        true,
        [5e-4, 2e-3],
    ));
}

#[test]
fn rays_in_tet_faces_perspective() {
    assert_none(face_aligned_failures(
        &mut CpuPtBackend::new(),
        false,
        [5e-4, 2e-3],
    ));
}
