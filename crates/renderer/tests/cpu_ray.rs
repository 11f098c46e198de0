//! Image tests of the native CPU ray-walking backend (`cpu-ray`): the cases cpu-pt's tests
//! run (analytic Beer–Lambert along rays clipped by hand, tiles against the whole wall, the
//! accuracy cases and small live scenes against the CPU reference, rays in tet faces), and
//! cpu-ray against cpu-pt on meshes that stress the walk (a non-conforming piece, a
//! degenerate tet).

use geom::DVec3;
use renderer::cpu_pt::CpuPtBackend;
use renderer::cpu_ray::CpuRayBackend;
use renderer::imagecmp::{check, Rgba8Image, Thresholds};
use renderer::reference::scenes::{
    color_diff, face_aligned_failures, homogeneous_cube_failures, homogeneous_cube_views,
    live_cases, look, opaque_cube_failures, single_tet_failures, smooth_scene, split_halves,
    synthetic30_accuracy, tile_stitch_failures, volume_scene,
};
use renderer::reference::ReferenceBackend;
use renderer::{Backend, FrameView, Piece, Scene, TransferFunction};

/// The accuracy thresholds on the RGBA8 result (and PSNR ≥ 40 dB, checked apart).
const TH: Thresholds = Thresholds { max: 8, mean: 1.0 };

fn assert_none(fails: Vec<String>) {
    assert!(fails.is_empty(), "{}", fails.join("\n"));
}

#[test]
fn single_tet_matches_beer_lambert() {
    assert_none(single_tet_failures(&mut CpuRayBackend::new()));
}

#[test]
fn homogeneous_cube_outside_cut_by_near_plane_and_from_inside() {
    for (name, cam, near_far) in homogeneous_cube_views() {
        let fails = homogeneous_cube_failures(&mut CpuRayBackend::new(), cam, near_far);
        assert!(fails.is_empty(), "{name}: {}", fails.join("\n"));
    }
}

#[test]
fn opaque_cube_inside_translucent_volume() {
    assert_none(opaque_cube_failures(&mut CpuRayBackend::new()));
}

#[test]
fn tiles_stitch_to_the_whole_wall() {
    assert_none(tile_stitch_failures(&mut CpuRayBackend::new(), 1.0));
    assert_none(tile_stitch_failures(&mut CpuRayBackend::new(), 0.5));
}

/// Half resolution is close to full resolution on a smooth volume; bad scales are refused.
#[test]
fn half_resolution_approximates_full() {
    let s = smooth_scene();
    let cam = look(DVec3::new(1.0, 1.5, 4.5), DVec3::ZERO, 30.0);
    let view = FrameView::single(cam, 96, 96);
    let mut b = CpuRayBackend::new();
    let full = b.render(&s, &view).unwrap().0.remove(0);
    b.set_resolution_scale(0.5).unwrap();
    let half = b.render(&s, &view).unwrap().0.remove(0);
    let (_, mean) = color_diff(&full.color, &half.color);
    assert!(mean < 0.01, "mean {mean}");
    assert!(b.set_resolution_scale(0.0).is_err());
    assert!(b.set_resolution_scale(1.5).is_err());
}

#[test]
fn empty_piece_and_camera_looking_away_render_nothing() {
    let s = volume_scene(Piece::default(), TransferFunction::default(), 1.0);
    let cam = look(DVec3::new(0.0, 0.0, 5.0), DVec3::ZERO, 30.0);
    let mut b = CpuRayBackend::new();
    let img = b
        .render(&s, &FrameView::single(cam, 17, 9))
        .unwrap()
        .0
        .remove(0);
    assert_eq!(img.color.len(), 17 * 9);
    assert!(img.color.iter().all(|c| *c == [0.0; 4]));
    assert!(img.depth.iter().all(|d| *d == 1.0));
    assert_eq!(img.footprint, None);
    let away = look(DVec3::new(0.0, 0.0, 5.0), DVec3::new(0.0, 0.0, 10.0), 30.0);
    let mut view = FrameView::single(away, 32, 32);
    view.near_far = Some((0.1, 20.0));
    let img = b.render(&smooth_scene(), &view).unwrap().0.remove(0);
    assert!(img.color.iter().all(|c| *c == [0.0; 4]));
    assert_eq!(img.footprint, None);
    assert_eq!(b.last_stats().entries, 0);
}

/// Volume off: only the opaque geometry (triangles and a line), the same as cpu-pt's.
#[test]
fn volume_off_draws_only_the_opaque_geometry() {
    let mut s = smooth_scene();
    s.opaque = renderer::reference::scenes::opaque_cube(0.4);
    s.opaque.points.extend([[-0.9, -0.8, 0.6], [0.9, 0.7, 0.6]]);
    s.opaque.colors.extend([[0.0, 1.0, 0.0]; 2]);
    s.opaque.lines.push([8, 9]);
    s.volume = false;
    let cam = look(DVec3::new(1.0, 1.5, 4.5), DVec3::ZERO, 30.0);
    let view = FrameView::single(cam, 40, 40);
    let ray = CpuRayBackend::new().render(&s, &view).unwrap().0.remove(0);
    let pt = CpuPtBackend::new().render(&s, &view).unwrap().0.remove(0);
    assert_eq!(ray.color, pt.color);
    assert_eq!(ray.depth, pt.depth);
    assert!(ray.color.iter().filter(|c| c[3] == 1.0).count() > 100);
}

#[test]
fn bad_input_is_an_error() {
    let mut s = smooth_scene();
    s.piece.tets.push([0, 1, 2, 999_999]);
    let cam = look(DVec3::new(0.0, 0.0, 5.0), DVec3::ZERO, 30.0);
    let mut b = CpuRayBackend::new();
    assert!(b.render(&s, &FrameView::single(cam, 8, 8)).is_err());
}

#[test]
fn rays_in_tet_faces_parallel() {
    assert_none(face_aligned_failures(
        &mut CpuRayBackend::new(),
        true,
        [5e-4, 2e-3],
    ));
}

#[test]
fn rays_in_tet_faces_perspective() {
    assert_none(face_aligned_failures(
        &mut CpuRayBackend::new(),
        false,
        [5e-4, 2e-3],
    ));
}

#[test]
fn synthetic_30_cases_match_the_reference() {
    let stats = synthetic30_accuracy(&mut CpuRayBackend::new(), "cpu-ray", TH)
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(stats.len(), 4);
    for (name, st) in stats {
        eprintln!(
            "{name}: max {} mean {:.3} psnr {:.1}",
            st.max, st.mean, st.psnr
        );
        assert!(st.psnr >= 40.0, "{name}: PSNR {:.1} dB", st.psnr);
    }
}

fn rgba8(b: &mut dyn Backend, scene: &Scene, view: &FrameView) -> Rgba8Image {
    let (tiles, _) = b.render(scene, view).expect("renders");
    Rgba8Image::from_premultiplied(view.wall_width, view.wall_height, &tiles[0].color)
}

/// `got` against `want` within the accuracy thresholds, PSNR ≥ 40 dB, more than 200 pixels
/// drawn.
fn assert_close(name: &str, got: &Rgba8Image, want: &Rgba8Image) {
    let st = check(name, got, want, TH).unwrap_or_else(|e| panic!("{name}: {e}"));
    eprintln!(
        "{name}: max {} mean {:.3} psnr {:.1}",
        st.max, st.mean, st.psnr
    );
    assert!(st.psnr >= 40.0, "{name}: PSNR {:.1} dB", st.psnr);
    let lit = got.data.chunks_exact(4).filter(|p| p[3] > 3).count();
    assert!(lit > 200, "{name}: {lit} pixels drawn");
}

#[test]
fn live_scenes_match_the_reference() {
    for (name, scene, view) in live_cases() {
        let want = rgba8(&mut ReferenceBackend::new(), &scene, &view);
        let got = rgba8(&mut CpuRayBackend::new(), &scene, &view);
        assert_close(&format!("cpu-ray-{name}"), &got, &want);
    }
}

/// Parallel projection with the near plane cutting the volume: entries at the near plane.
#[test]
fn parallel_near_plane_cut_matches_the_reference() {
    let (_, scene, _) = live_cases().remove(0);
    let mut cam = look(DVec3::new(0.5, 1.0, 4.0), DVec3::ZERO, 30.0);
    cam.parallel = true;
    cam.parallel_scale = 1.4;
    let mut view = FrameView::single(cam, 64, 64);
    view.near_far = Some((4.1, 8.0));
    let want = rgba8(&mut ReferenceBackend::new(), &scene, &view);
    let mut b = CpuRayBackend::new();
    let got = rgba8(&mut b, &scene, &view);
    assert_close("cpu-ray-parallel-near", &got, &want);
}

/// synthetic:20 with the default look, a camera after a reset turned by 30° and 20°.
fn synthetic20(piece: Piece) -> (Scene, FrameView) {
    let m = mesh::synthetic::synthetic(20);
    let mut tf = TransferFunction::default();
    let (lo, hi) = piece
        .scalars
        .iter()
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), &s| {
            (a.min(s), b.max(s))
        });
    tf.rescale(f64::from(lo), f64::from(hi));
    let bounds = m.bounds();
    let unit = renderer::transfer::default_unit_distance(bounds.diagonal(), m.source_cells);
    let mut cam = geom::camera::Camera::default();
    cam.reset(&bounds, 1.0);
    cam.azimuth(30.0);
    cam.elevation(20.0);
    let mut view = FrameView::single(cam, 96, 96);
    view.near_far = Some(cam.clipping_range(&bounds));
    (volume_scene(piece, tf, unit as f32), view)
}

fn synthetic20_piece() -> Piece {
    let m = mesh::synthetic::synthetic(20);
    let arr = m.point_arrays.first().expect("a point array");
    let s: Vec<f64> = (0..arr.len()).map(|i| arr.magnitude(i)).collect();
    Piece::from_mesh(&m, &s).expect("piece")
}

/// Two halves of synthetic:20 without shared vertices (every face on the cut is a boundary
/// face of both halves): the ray leaves one half and re-enters the other, and cpu-ray's image
/// agrees with cpu-pt's on the original mesh; the walk's entries exceed the conforming mesh's.
#[test]
fn non_conforming_halves_match_cpu_pt() {
    let whole = synthetic20_piece();
    let (s, view) = synthetic20(whole.clone());
    let want = rgba8(&mut CpuPtBackend::new(), &s, &view);
    let mut b = CpuRayBackend::new();
    let got_whole = rgba8(&mut b, &s, &view);
    let conforming_entries = b.last_stats().entries;
    assert_close("cpu-ray-synthetic20", &got_whole, &want);
    let mut split = s.clone();
    split.piece = split_halves(&whole);
    split.generation += 1;
    assert_eq!(split.piece.tets.len(), whole.tets.len());
    assert!(split.piece.points.len() > whole.points.len());
    let got = rgba8(&mut b, &split, &view);
    assert!(b.last_stats().entries > conforming_entries);
    assert_close("cpu-ray-synthetic20-halves", &got, &want);
}

/// Degenerate tets added to synthetic:20 (a flat one on a face of a tet, through a new point
/// at the face's centroid, and one with a repeated vertex) are left out, and the image still
/// matches cpu-pt's.
#[test]
fn degenerate_tet_matches_cpu_pt() {
    let mut piece = synthetic20_piece();
    let t = piece.tets[100];
    let c: [f32; 3] =
        std::array::from_fn(|k| (0..3).map(|v| piece.points[t[v] as usize][k]).sum::<f32>() / 3.0);
    let sc = (0..3).map(|v| piece.scalars[t[v] as usize]).sum::<f32>() / 3.0;
    piece.points.push(c);
    piece.scalars.push(sc);
    let new = piece.points.len() as u32 - 1;
    piece.tets.push([t[0], t[1], t[2], new]);
    piece.tets.push([t[0], t[1], t[2], t[2]]);
    let topo =
        renderer::cpu_ray::topology::Topology::build(&piece.points, &piece.scalars, &piece.tets);
    assert_eq!(topo.degenerate, 2);
    let (s, view) = synthetic20(piece);
    let want = rgba8(&mut CpuPtBackend::new(), &s, &view);
    let got = rgba8(&mut CpuRayBackend::new(), &s, &view);
    assert_close("cpu-ray-synthetic20-degenerate", &got, &want);
}

/// Renders `view` with the AVX2 walk and with the scalar one (bands of one row) and asserts
/// the same colours, depths and work counts; returns the counts.
fn assert_simd_matches_scalar(s: &Scene, view: &FrameView) -> renderer::cpu_ray::RayStats {
    let mut a = CpuRayBackend::new();
    let mut b = CpuRayBackend::new();
    b.set_simd(false);
    b.set_band_rows(1);
    let (ia, ib) = (a.render(s, view).unwrap().0, b.render(s, view).unwrap().0);
    assert_eq!(ia.len(), ib.len());
    for (x, y) in ia.iter().zip(&ib) {
        assert_eq!(x.color, y.color);
        assert_eq!(x.depth, y.depth);
    }
    assert_eq!(a.last_stats(), b.last_stats());
    a.last_stats()
}

/// The AVX2 walk (eight rays per vector: exits, segments, compositing) gives the scalar
/// walk's image bit for bit: with several tiles, on two non-conforming halves (rays leave
/// the mesh and re-enter it), and where rays hit the step limit.
#[test]
fn simd_and_scalar_walks_agree_bit_for_bit() {
    let (s, mut view) = synthetic20(synthetic20_piece());
    view.tiles = vec![
        geom::Rect::new(0, 0, 96, 50),
        geom::Rect::new(0, 50, 96, 46),
    ];
    let st = assert_simd_matches_scalar(&s, &view);
    assert!(st.fragments > 5000, "{st:?}");
    let mut split = s.clone();
    split.piece = split_halves(&s.piece);
    let halves = assert_simd_matches_scalar(&split, &view);
    assert!(halves.entries > st.entries, "{halves:?} {st:?}");
    // The unit tet twice (as in `bad_topology_hits_the_step_limit_or_draws_once`): rays
    // bounce between the copies until the step limit.
    use renderer::reference::scenes::{gray_tf, unit_tet};
    let mut cam = look(
        DVec3::new(0.25, 0.25, -5.0),
        DVec3::new(0.25, 0.25, 0.0),
        20.0,
    );
    cam.view_up = DVec3::Y;
    let mut p = unit_tet(0.5);
    p.points.push([0.0, 0.0, -1.0]);
    p.scalars.push(0.5);
    p.tets = vec![[0, 1, 2, 3], [0, 1, 2, 3], [0, 1, 2, 4]];
    let twice = volume_scene(p, gray_tf(&[(0.0, 0.8), (1.0, 0.8)]), 1.0);
    let lim = assert_simd_matches_scalar(&twice, &FrameView::single(cam, 16, 16));
    assert!(lim.limited_rays > 10, "{lim:?}");
}

/// Every sample of a convex mesh seen from outside is entered, and no ray hits the step limit.
#[test]
fn stats_count_entries_fragments_and_no_limited_rays() {
    let (s, view) = synthetic20(synthetic20_piece());
    let mut b = CpuRayBackend::new();
    let img = b.render(&s, &view).unwrap().0.remove(0);
    let st = b.last_stats();
    let lit = img.color.iter().filter(|c| c[3] > 0.0).count() as u64;
    assert!(st.entries >= lit, "{st:?} {lit}");
    assert!(st.fragments >= lit && st.steps >= st.fragments, "{st:?}");
    assert_eq!(st.limited_rays, 0);
    assert!(b.last_build_seconds() > 0.0);
}

/// A tet given twice (every face of one matched with the other's, planes not opposite) makes
/// the walk bounce between the copies: the step limit ends those rays, they are counted, and
/// the image stays finite. A tet given three times (no face matched) draws once, not thrice.
#[test]
fn bad_topology_hits_the_step_limit_or_draws_once() {
    use renderer::reference::scenes::{gray_tf, unit_tet};
    let tf = gray_tf(&[(0.0, 0.8), (1.0, 0.8)]);
    let mut cam = look(
        DVec3::new(0.25, 0.25, -5.0),
        DVec3::new(0.25, 0.25, 0.0),
        20.0,
    );
    cam.view_up = DVec3::Y;
    let view = FrameView::single(cam, 16, 16);
    // The unit tet twice, and below it (through its face z = 0) a tet the rays enter first.
    let mut p = unit_tet(0.5);
    p.points.push([0.0, 0.0, -1.0]);
    p.scalars.push(0.5);
    p.tets = vec![[0, 1, 2, 3], [0, 1, 2, 3], [0, 1, 2, 4]];
    let s = volume_scene(p, tf.clone(), 1.0);
    let mut b = CpuRayBackend::new();
    let img = b.render(&s, &view).unwrap().0.remove(0);
    assert!(b.last_stats().limited_rays > 10, "{:?}", b.last_stats());
    assert!(img.color.iter().all(|c| c.iter().all(|x| x.is_finite())));
    let once = volume_scene(unit_tet(0.5), tf.clone(), 1.0);
    let want = b.render(&once, &view).unwrap().0.remove(0);
    let mut thrice = once.clone();
    thrice.piece.tets = vec![[0, 1, 2, 3]; 3];
    thrice.generation += 1;
    let got = b.render(&thrice, &view).unwrap().0.remove(0);
    assert_eq!(got.color, want.color);
    assert!(want.color.iter().filter(|c| c[3] > 0.1).count() > 20);
}

/// Boundary faces far smaller than a sample, far from the grid's origin (as clipping at a
/// piece's split plane leaves them): every ray through the top of a 1.8-pixel cube cut into
/// 16³ cells (faces of 0.11 pixels) near the wall's bottom right corner enters it. (The
/// shoelace area of such a face in absolute grid coordinates came out 0 or with the wrong
/// sign, and those rays entered nothing.)
#[test]
fn rays_enter_tiny_boundary_faces_far_from_the_grid_origin() {
    use renderer::reference::scenes::{constant_tf, grid_piece, top_view, view};
    // One world unit per pixel: pixel (i, j) is centred on x = i + ½ − 400, y = 400 − j − ½.
    let (lo, hi, depth) = (199.85f32, 201.65f32, 0.7f32);
    let piece = grid_piece(16, [lo, -hi, 0.0], [hi, -lo, depth], |_| 0.5);
    let (opacity, unit) = (0.8, 0.5);
    let scene = volume_scene(piece, constant_tf([1.0, 0.5, 0.25], opacity), unit);
    let mut v = view(top_view(0.0, 0.0, 400.0), 800, 800, (1.0, 10.0));
    let tile = geom::Rect::new(596, 596, 10, 10);
    v.tiles = vec![tile];
    let img = CpuRayBackend::new().render(&scene, &v).unwrap().0.remove(0);
    let want = 1.0 - (-(opacity as f32) * depth / unit).exp();
    let mut inside = 0;
    for j in 0..10 {
        for i in 0..10 {
            let (x, y) = (
                (596 + i) as f32 + 0.5 - 400.0,
                400.0 - (596 + j) as f32 - 0.5,
            );
            let margin = [x - lo, hi - x, -y - lo, hi + y]
                .into_iter()
                .fold(f32::INFINITY, f32::min);
            let a = img.color[j * 10 + i][3];
            if margin > 0.05 {
                inside += 1;
                assert!(
                    (a - want).abs() < 1e-4,
                    "sample ({i}, {j}): alpha {a}, want {want}"
                );
            } else if margin < -0.05 {
                assert_eq!(a, 0.0, "sample ({i}, {j}) outside the cube");
            }
        }
    }
    assert_eq!(inside, 4);
}

/// A piece seen small in a corner of a large wall: only the box of its entry polygons is
/// banded (not the wall), the image is empty outside it and the footprint is the box of the
/// pixels drawn; the same image as the whole tile rendered by cpu-pt.
#[test]
fn only_the_box_of_the_piece_is_banded() {
    use renderer::reference::scenes::{constant_tf, grid_piece, top_view, view};
    // One world unit per pixel on a 400×300 wall, pixel (i, j) centred on x = i + ½ − 300,
    // y = 149.5 − j: the cube covers pixels x 300.2..309.8 and y 40.2..49.8 (samples 300..309
    // by 40..49).
    let piece = grid_piece(3, [0.2, 100.2, 0.0], [9.8, 109.8, 1.0], |p| p[0] / 20.0);
    let scene = volume_scene(piece, constant_tf([0.2, 0.6, 1.0], 0.7), 2.0);
    let v = view(top_view(-100.0, 0.0, 150.0), 400, 300, (1.0, 10.0));
    let mut b = CpuRayBackend::new();
    let img = b.render(&scene, &v).unwrap().0.remove(0);
    let st = b.last_stats();
    // The polygons' boxes reach one sample past the cube on no side (margins 0.2 and 0.3).
    assert_eq!(st.samples, 10 * 10, "{st:?}");
    let lit: Vec<usize> = (0..img.color.len())
        .filter(|&k| img.color[k][3] > 0.0)
        .collect();
    assert_eq!(lit.len(), 100);
    assert!(lit
        .iter()
        .all(|&k| (300..310).contains(&(k % 400)) && (40..50).contains(&(k / 400))));
    assert!(img.depth.iter().all(|&d| d == 1.0));
    assert_eq!(img.footprint, Some(geom::Rect::new(300, 40, 10, 10)));
    let pt = CpuPtBackend::new().render(&scene, &v).unwrap().0.remove(0);
    let (max, _) = color_diff(&img.color, &pt.color);
    assert!(max < 1e-3, "max {max}");
}

/// The band buffers kept across frames leave nothing behind: one backend rendering a
/// sequence of scenes, walls and tilings (more and fewer bands than before, with and without
/// volume and opaque geometry) gives each frame bit for bit what a fresh backend gives.
#[test]
fn pooled_buffers_across_frames_match_fresh_backends() {
    let mut cases = live_cases();
    let (cube, cube_view) = {
        let mut s = smooth_scene();
        s.opaque = renderer::reference::scenes::opaque_cube(0.3);
        let cam = look(DVec3::new(0.4, 0.3, 4.0), DVec3::ZERO, 40.0);
        (s, FrameView::single(cam, 70, 50))
    };
    cases.push(("cube", cube, cube_view));
    let mut frames = Vec::new();
    for (name, s, v) in &cases {
        frames.push((*name, s, v.clone()));
        // The same wall as 2×2 tiles of unequal sizes.
        let (w, h) = (i64::from(v.wall_width), i64::from(v.wall_height));
        let mut tiled = v.clone();
        let (a, b) = (w / 3, h / 2 + 1);
        tiled.tiles = vec![
            geom::Rect::new(0, 0, a, b),
            geom::Rect::new(a, 0, w - a, b),
            geom::Rect::new(0, b, a, h - b),
            geom::Rect::new(a, b, w - a, h - b),
        ];
        frames.push((*name, s, tiled));
    }
    let order: Vec<usize> = (0..frames.len()).chain((0..frames.len()).rev()).collect();
    let mut pooled = CpuRayBackend::new();
    pooled.set_band_rows(7);
    let bits = |c: &[[f32; 4]]| {
        c.iter()
            .flat_map(|p| p.map(f32::to_bits))
            .collect::<Vec<_>>()
    };
    for k in order {
        let (name, s, v) = &frames[k];
        let got = pooled.render(s, v).unwrap().0;
        let mut fresh = CpuRayBackend::new();
        fresh.set_band_rows(7);
        let want = fresh.render(s, v).unwrap().0;
        assert_eq!(got.len(), v.tiles.len());
        for (t, (g, w)) in got.iter().zip(&want).enumerate() {
            assert_eq!(g.rect, w.rect, "{name} frame {k} tile {t}");
            assert!(
                bits(&g.color) == bits(&w.color),
                "{name} frame {k} tile {t}: colour"
            );
            let db = |d: &[f32]| d.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert!(
                db(&g.depth) == db(&w.depth),
                "{name} frame {k} tile {t}: depth"
            );
            assert_eq!(g.footprint, w.footprint, "{name} frame {k} tile {t}");
        }
    }
}

/// A reduced frame's stand-in and the full piece taking turns reuse their topologies; a
/// changed scene of the same sizes is rebuilt (and replaces the stale one); images are those
/// of fresh backends.
#[test]
fn stand_in_and_full_piece_keep_their_topologies() {
    let (full, view) = synthetic20(synthetic20_piece());
    let half = Scene {
        piece: split_halves(&full.piece),
        generation: full.generation ^ (1 << 40),
        ..full.clone()
    };
    let mut b = CpuRayBackend::new();
    let mut images = Vec::new();
    for s in [&full, &half, &full, &half] {
        images.push(b.render(s, &view).unwrap().0.remove(0).color);
    }
    assert_eq!(b.topology_builds(), 2);
    let fresh = |s: &Scene| {
        CpuRayBackend::new()
            .render(s, &view)
            .unwrap()
            .0
            .remove(0)
            .color
    };
    assert!(images[2] == fresh(&full) && images[3] == fresh(&half));
    let changed = Scene {
        generation: full.generation + 1,
        ..full.clone()
    };
    b.render(&changed, &view).unwrap();
    b.render(&half, &view).unwrap();
    assert_eq!(b.topology_builds(), 3);
    // Only the changed scene and the stand-in are kept: the old generation is built again.
    b.render(&full, &view).unwrap();
    assert_eq!(b.topology_builds(), 4);
}
