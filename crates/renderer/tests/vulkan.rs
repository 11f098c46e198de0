//! Image tests of the Vulkan backend (lavapipe here) against the CPU reference integrator and
//! against itself (tiles against the whole wall), at ≤ 128×128: thresholds max ≤ 8/255 and
//! PSNR ≥ 40 dB on the RGBA8 images unless stated; failures leave actual and diff PNGs in
//! `$TESSERA_DIFF_DIR`. `VK_SORT=power` runs them with the power-distance sort instead of the
//! default centroid sort.

use geom::camera::Camera;
use geom::{Aabb, Rect};
use renderer::imagecmp::{check, compare, Rgba8Image, Thresholds};
use renderer::reference::scenes::face_aligned_failures;
use renderer::reference::ReferenceBackend;
use renderer::transfer::{default_unit_distance, ColorMap, ColorSpace, PiecewiseFunction};
use renderer::vulkan::VulkanBackend;
use renderer::{Backend, FrameView, OpaqueMesh, Piece, Scene, TileImage, TransferFunction};

fn vulkan() -> VulkanBackend {
    let mut v = VulkanBackend::new()
        .expect("a Vulkan device (lavapipe: apt-get install mesa-vulkan-drivers)");
    if std::env::var("VK_SORT").is_ok_and(|s| s == "power") {
        v.sort_key = renderer::vulkan::SortKey::Power;
    }
    v
}

fn piece_of(mesh: &mesh::TetMesh) -> Piece {
    let a = &mesh.point_arrays[0];
    Piece {
        points: mesh.points.iter().map(|p| p.as_vec3().into()).collect(),
        scalars: (0..mesh.points.len())
            .map(|i| a.magnitude(i) as f32)
            .collect(),
        tets: mesh.tets.clone(),
    }
}

fn range(p: &Piece) -> (f64, f64) {
    let lo = p.scalars.iter().fold(f32::INFINITY, |a, &b| a.min(b));
    let hi = p.scalars.iter().fold(f32::NEG_INFINITY, |a, &b| a.max(b));
    (f64::from(lo), f64::from(hi))
}

fn scene(piece: Piece, opaque: OpaqueMesh, mut tf: TransferFunction, cells: u64) -> Scene {
    let (lo, hi) = range(&piece);
    tf.rescale(lo, hi);
    let mut s = Scene {
        piece,
        opaque,
        tf,
        unit_distance: 1.0,
        volume: true,
        generation: 1,
    };
    s.unit_distance = default_unit_distance(s.bounds().diagonal(), cells) as f32;
    s
}

fn synthetic(n: usize, tf: TransferFunction) -> Scene {
    let m = mesh::synthetic::synthetic(n);
    scene(piece_of(&m), OpaqueMesh::default(), tf, m.source_cells)
}

fn camera(bounds: &Aabb, azimuth: f64, elevation: f64, parallel: bool) -> Camera {
    let mut c = Camera {
        parallel,
        ..Camera::default()
    };
    c.reset(bounds, 1.0);
    c.azimuth(azimuth);
    c.elevation(elevation);
    c.orthogonalize_view_up();
    c
}

fn render(b: &mut dyn Backend, s: &Scene, v: &FrameView) -> Vec<TileImage> {
    b.render(s, v)
        .unwrap_or_else(|e| panic!("{}: {e}", b.name()))
        .0
}

fn rgba8(t: &TileImage) -> Rgba8Image {
    Rgba8Image::from_premultiplied(t.rect.w as u32, t.rect.h as u32, &t.color)
}

/// Renders with both backends and checks the usual thresholds; returns both images.
fn against_reference(name: &str, s: &Scene, v: &FrameView) -> (TileImage, TileImage) {
    let got = render(&mut vulkan(), s, v).remove(0);
    let want = render(&mut ReferenceBackend::new(), s, v).remove(0);
    let th = Thresholds { max: 8, mean: 1.0 };
    let st = check(name, &rgba8(&got), &rgba8(&want), th).unwrap_or_else(|e| panic!("{e}"));
    assert!(
        st.psnr >= 40.0,
        "{name}: PSNR {:.1} dB < 40 ({st:?})",
        st.psnr
    );
    eprintln!(
        "{name}: max {}/255, mean {:.3}/255, PSNR {:.1} dB",
        st.max, st.mean, st.psnr
    );
    (got, want)
}

fn coverage(t: &TileImage) -> usize {
    t.color.iter().filter(|p| p[3] > 0.002).count()
}

/// Both images cover about the same pixels, at least `min`.
fn same_coverage(got: &TileImage, want: &TileImage, min: usize) {
    let (g, w) = (coverage(got), coverage(want));
    assert!(
        g >= min && g.abs_diff(w) <= w / 50 + 2,
        "coverage {g} vs reference {w}"
    );
}

fn one_tet() -> Scene {
    let piece = Piece {
        points: vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.1, 0.0],
            [0.2, 1.0, 0.1],
            [0.3, 0.3, 0.9],
        ],
        scalars: vec![0.0, 1.0, 0.3, 0.7],
        tets: vec![[0, 1, 2, 3]],
    };
    let mut s = scene(piece, OpaqueMesh::default(), TransferFunction::default(), 1);
    s.unit_distance = 0.4;
    s
}

#[test]
fn single_tet_matches_reference_perspective_and_parallel() {
    let s = one_tet();
    for (i, (az, el, par)) in [(0.0, 0.0, false), (35.0, 25.0, false), (120.0, -40.0, true)]
        .into_iter()
        .enumerate()
    {
        let v = FrameView::single(camera(&s.bounds(), az, el, par), 96, 96);
        let (got, _) = against_reference(&format!("vk-single-tet-{i}"), &s, &v);
        assert!(
            coverage(&got) > 500,
            "the tet covers a good part of the image"
        );
    }
}

/// Colour ramp black→white, opacity a narrow peak at 0.62 of the range.
fn sharp_tf() -> TransferFunction {
    TransferFunction {
        name: "sharp".into(),
        color: ColorMap::from_points(
            ColorSpace::Rgb,
            &[(0.0, [1.0, 0.2, 0.0]), (1.0, [0.1, 0.4, 1.0])],
        ),
        opacity: PiecewiseFunction::from_points(&[
            (0.0, 0.0),
            (0.57, 0.0),
            (0.62, 1.0),
            (0.67, 0.0),
            (1.0, 0.0),
        ]),
    }
}

#[test]
fn small_grid_matches_reference_smooth_sharp_and_opaque_tfs() {
    let near_opaque = TransferFunction {
        opacity: PiecewiseFunction::from_points(&[(0.0, 0.6), (1.0, 1.0)]),
        ..TransferFunction::default()
    };
    for (name, tf) in [
        ("smooth", TransferFunction::default()),
        ("sharp", sharp_tf()),
        ("opaque", near_opaque),
    ] {
        let s = synthetic(5, tf);
        let v = FrameView::single(camera(&s.bounds(), 30.0, 20.0, false), 128, 128);
        let (got, want) = against_reference(&format!("vk-grid-{name}"), &s, &v);
        same_coverage(&got, &want, 300);
    }
}

/// An axis-aligned box as 12 triangles with one colour.
fn opaque_box(lo: [f32; 3], hi: [f32; 3], color: [f32; 3]) -> OpaqueMesh {
    let mut m = OpaqueMesh::default();
    for i in 0..8 {
        m.points.push([
            if i & 1 == 0 { lo[0] } else { hi[0] },
            if i & 2 == 0 { lo[1] } else { hi[1] },
            if i & 4 == 0 { lo[2] } else { hi[2] },
        ]);
        m.colors.push(color);
    }
    let quads = [
        [0, 1, 3, 2],
        [4, 5, 7, 6],
        [0, 1, 5, 4],
        [2, 3, 7, 6],
        [0, 2, 6, 4],
        [1, 3, 7, 5],
    ];
    for q in quads {
        m.triangles.push([q[0], q[1], q[2]]);
        m.triangles.push([q[0], q[2], q[3]]);
    }
    m
}

#[test]
fn opaque_cube_inside_translucent_volume_matches_reference() {
    let mut s = synthetic(5, TransferFunction::default());
    let b = s.bounds();
    let (c, h) = (b.center().as_vec3(), (b.size() * 0.2).as_vec3());
    s.opaque = opaque_box((c - h).into(), (c + h).into(), [0.9, 0.8, 0.2]);
    let v = FrameView::single(camera(&b, 40.0, 30.0, false), 128, 128);
    let (got, want) = against_reference("vk-opaque-cube", &s, &v);
    // The cube is hit in the middle; its depth agrees with the reference.
    let mid = 64 * 128 + 64;
    assert!(got.depth[mid] < 1.0);
    assert!(
        (got.depth[mid] - want.depth[mid]).abs() < 1e-4,
        "{} vs {}",
        got.depth[mid],
        want.depth[mid]
    );
    // The volume in front of the cube still shows: not the bare shaded cube colour.
    let bare = renderer::scene::shade([0.9, 0.8, 0.2], 1.0);
    assert!((got.color[mid][2] - bare[2]).abs() > 0.02);
}

#[test]
fn tiles_stitched_equal_the_whole_wall() {
    let mut s = synthetic(5, sharp_tf());
    let b = s.bounds();
    let (c, h) = (b.center().as_vec3(), (b.size() * 0.15).as_vec3());
    s.opaque = opaque_box((c - h).into(), (c + h).into(), [0.3, 0.9, 0.5]);
    let (w, hgt) = (120u32, 90u32);
    let cam = camera(&b, 20.0, 10.0, false);
    let whole = FrameView::single(cam, w, hgt);
    let tiles = vec![
        Rect::new(0, 0, 47, 40),
        Rect::new(47, 0, 73, 40),
        Rect::new(0, 40, 47, 50),
        Rect::new(47, 40, 73, 50),
    ];
    let tiled = FrameView::new(cam, w, hgt, tiles.clone());
    let mut vk = vulkan();
    let one = render(&mut vk, &s, &whole).remove(0);
    let parts = render(&mut vk, &s, &tiled);
    let mut stitched = vec![[0f32; 4]; (w * hgt) as usize];
    for (t, img) in tiles.iter().zip(&parts) {
        assert_eq!(img.rect, *t);
        for y in 0..t.h {
            for x in 0..t.w {
                stitched[((t.y + y) * i64::from(w) + t.x + x) as usize] =
                    img.color[(y * t.w + x) as usize];
            }
        }
    }
    let st = compare(
        &Rgba8Image::from_premultiplied(w, hgt, &stitched),
        &rgba8(&one),
    )
    .expect("same size");
    assert!(st.max <= 2 && st.mean < 0.1, "{st:?}");
    assert!(coverage(&one) > 300, "{}", coverage(&one));
}

#[test]
fn empty_piece_and_camera_looking_away_render_empty_images() {
    let mut vk = vulkan();
    let empty = Scene {
        piece: Piece::default(),
        opaque: OpaqueMesh::default(),
        tf: TransferFunction::default(),
        unit_distance: 1.0,
        volume: true,
        generation: 7,
    };
    let v = FrameView::single(Camera::default(), 64, 48);
    let img = render(&mut vk, &empty, &v).remove(0);
    assert_eq!(img.footprint, None);
    assert_eq!(img.color.len(), 64 * 48);
    assert!(img.color.iter().all(|p| *p == [0.0; 4]) && img.depth.iter().all(|&d| d == 1.0));

    let s = synthetic(3, TransferFunction::default());
    let mut cam = camera(&s.bounds(), 0.0, 0.0, false);
    cam.focal_point = cam.position * 2.0 - cam.focal_point; // turn around
    let v = FrameView::single(cam, 64, 48);
    let img = render(&mut vk, &s, &v).remove(0);
    assert_eq!(img.footprint, None);
    assert!(img.color.iter().all(|p| *p == [0.0; 4]));
    // Then the same backend still renders the scene when looking at it.
    let v = FrameView::single(camera(&s.bounds(), 0.0, 0.0, false), 64, 48);
    let img = render(&mut vk, &s, &v).remove(0);
    assert!(img.footprint.is_some() && coverage(&img) > 500);
}

#[test]
fn camera_inside_the_mesh_matches_reference() {
    let s = synthetic(5, TransferFunction::default());
    let b = s.bounds();
    let mut cam = camera(&b, 30.0, 15.0, false);
    cam.position = b.center() + (cam.position - b.center()).normalize() * b.diagonal() * 0.2;
    let v = FrameView::single(cam, 96, 96);
    let (got, _) = against_reference("vk-camera-inside", &s, &v);
    assert!(
        coverage(&got) > 96 * 96 * 9 / 10,
        "the volume surrounds the eye"
    );
}

#[test]
fn mesh_crossing_the_near_plane_matches_reference() {
    let s = synthetic(5, sharp_tf());
    let b = s.bounds();
    let cam = camera(&b, 25.0, 35.0, false);
    let mut v = FrameView::single(cam, 96, 96);
    // Near plane through the middle of the mesh.
    let d = (b.center() - cam.position).length();
    v.near_far = Some((d, d + b.diagonal()));
    let (got, want) = against_reference("vk-near-plane", &s, &v);
    same_coverage(&got, &want, 300);
    // Nothing of the near half remains: the image differs from the unclipped one.
    let full = render(&mut vulkan(), &s, &FrameView::single(cam, 96, 96)).remove(0);
    let st = compare(&rgba8(&got), &rgba8(&full)).expect("same size");
    assert!(st.max > 20, "{st:?}");
}

#[test]
fn footprint_is_the_projected_piece_inside_the_tile() {
    let s = synthetic(3, TransferFunction::default());
    let mut cam = camera(&s.bounds(), 0.0, 0.0, false);
    cam.dolly(0.5); // the mesh covers the middle of the view
    let tiles = vec![Rect::new(0, 0, 64, 64), Rect::new(64, 0, 64, 64)];
    let v = FrameView::new(cam, 128, 64, tiles);
    let imgs = render(&mut vulkan(), &s, &v);
    for img in &imgs {
        let fp = img.footprint.expect("the mesh is in both halves");
        assert!(img.rect.contains_rect(&fp));
        // Every drawn pixel lies inside the footprint.
        for (i, p) in img.color.iter().enumerate() {
            let (x, y) = (
                img.rect.x + (i as i64 % img.rect.w),
                img.rect.y + (i as i64 / img.rect.w),
            );
            if p[3] > 0.0 {
                assert!(
                    fp.contains_rect(&Rect::new(x, y, 1, 1)),
                    "pixel ({x}, {y}) outside {fp:?}"
                );
            }
        }
        assert!(
            fp.area() < img.rect.area(),
            "the footprint is tighter than the tile"
        );
    }
}

/// Tolerance of [`face_aligned_failures`] on Vulkan (measured on lavapipe's RGBA32F target:
/// alpha within 2e−6, constant opacity being integrated in closed form; grey within 5.3e−4 in
/// perspective, from the bilinear ψ table of the colour integral). The margin is for devices
/// that get an RGBA16F target (half an ulp near 0.8 is 2.4e−4, rounded at each of the ≈ 10
/// tets blended along a ray). A ray dropping or doubling a tet errs by > 1e−2.
const FACE_ALIGNED_TOL: [f64; 2] = [2e-3, 2e-3];

#[test]
fn rays_in_tet_faces_parallel() {
    let f = face_aligned_failures(&mut vulkan(), true, FACE_ALIGNED_TOL);
    assert!(f.is_empty(), "{}", f.join("\n"));
}

#[test]
fn rays_in_tet_faces_perspective() {
    let f = face_aligned_failures(&mut vulkan(), false, FACE_ALIGNED_TOL);
    assert!(f.is_empty(), "{}", f.join("\n"));
}
