//! Opaque lines: the `cpu-pt` backend against the CPU reference (the same covered samples,
//! exactly; colour and depth within float rounding) and against Vulkan on lavapipe (the same
//! strict-line rule rasterized independently: a stated share of line pixels may differ), in
//! scenes of a wireframe box around a translucent volume, a line through an opaque square and
//! a line crossing the near plane; lines that draw nothing leave the image unchanged.

use geom::camera::Camera;
use geom::{DVec3, Rect};
use renderer::cpu_pt::CpuPtBackend;
use renderer::imagecmp::{check, Rgba8Image, Thresholds};
use renderer::reference::scenes::{gray_tf, grid_piece, square_at_z};
use renderer::reference::ReferenceBackend;
use renderer::vulkan::VulkanBackend;
use renderer::{Backend, FrameView, OpaqueMesh, RenderError, Scene, TileImage};

const N: u32 = 96;

fn render(b: &mut dyn Backend, s: &Scene, v: &FrameView) -> TileImage {
    b.render(s, v)
        .unwrap_or_else(|e| panic!("{}: {e}", b.name()))
        .0
        .remove(0)
}

fn rgba8(t: &TileImage) -> Rgba8Image {
    Rgba8Image::from_premultiplied(t.rect.w as u32, t.rect.h as u32, &t.color)
}

fn look(position: DVec3, angle: f64) -> Camera {
    Camera {
        position,
        focal_point: DVec3::ZERO,
        view_up: DVec3::Y,
        view_angle: angle,
        ..Camera::default()
    }
}

fn add_line(o: &mut OpaqueMesh, a: [f32; 3], b: [f32; 3], ca: [f32; 3], cb: [f32; 3]) {
    let k = o.points.len() as u32;
    o.points.extend([a, b]);
    o.colors.extend([ca, cb]);
    o.lines.push([k, k + 1]);
}

/// The twelve edges of the box ±c, each corner coloured by its sign bits (x red, y green,
/// z blue, so colours interpolate along the edges).
fn wire_box(c: f32) -> OpaqueMesh {
    let mut o = OpaqueMesh::default();
    for k in 0..8u32 {
        let b = |bit: u32| if k & bit == 0 { -c } else { c };
        o.points.push([b(1), b(2), b(4)]);
        o.colors
            .push([1, 2, 4].map(|bit| if k & bit == 0 { 0.2 } else { 1.0 }));
    }
    for a in 0..8u32 {
        for bit in [1, 2, 4] {
            if a & bit == 0 {
                o.lines.push([a, a | bit]);
            }
        }
    }
    o
}

/// A translucent volume [−1, 1]³ (scalar rising with x + y + z), the wire box ±1.2 around it,
/// an opaque white square at z = 0 over ±0.5 with a line through it, and a line through the
/// volume's inside (the volume in front of it is cut at its depth).
fn box_scene() -> Scene {
    let piece = grid_piece(4, [-1.0; 3], [1.0; 3], |p| (p[0] + p[1] + p[2] + 3.0) / 6.0);
    let mut opaque = wire_box(1.2);
    opaque.append(&square_at_z(0.0, [-0.5, -0.5], [0.5, 0.5], [1.0, 1.0, 1.0]));
    add_line(
        &mut opaque,
        [-0.8, 0.1, -0.6],
        [0.8, -0.2, 0.6],
        [1.0, 0.5, 0.0],
        [0.0, 0.5, 1.0],
    );
    add_line(
        &mut opaque,
        [-0.9, 0.7, -0.9],
        [0.9, 0.8, 0.9],
        [0.0, 1.0, 0.0],
        [1.0, 0.0, 1.0],
    );
    Scene {
        piece,
        opaque,
        tf: gray_tf(&[(0.0, 0.0), (1.0, 0.6)]),
        unit_distance: 1.5,
        volume: true,
        generation: 1,
    }
}

fn box_view() -> FrameView {
    FrameView::single(look(DVec3::new(1.1, 0.8, 4.2), 40.0), N, N)
}

/// A camera near z = 2 looking at the origin (near plane 0.1) and a line from behind the eye to
/// the far side of the volume, which crosses the near plane; a second line lies wholly behind
/// the eye.
fn near_scene() -> (Scene, FrameView) {
    let mut s = box_scene();
    add_line(
        &mut s.opaque,
        [0.25, -0.1, 3.0],
        [-0.5, 0.3, -1.0],
        [1.0, 1.0, 0.0],
        [0.0, 1.0, 1.0],
    );
    add_line(
        &mut s.opaque,
        [0.0, 0.0, 2.5],
        [0.3, 0.3, 3.0],
        [1.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
    );
    s.generation = 2;
    // Off the axis: with the eye in a plane of tet faces (x = y here) cpu-pt's volume errs.
    let mut v = FrameView::single(look(DVec3::new(0.13, 0.07, 2.0), 60.0), N, N);
    v.near_far = Some((0.1, 10.0));
    (s, v)
}

fn without_lines(s: &Scene) -> Scene {
    let mut t = s.clone();
    t.opaque.lines.clear();
    t.generation += 100;
    t
}

/// The pixels where the lines change the image (colour, opacity or depth).
fn line_mask(with: &TileImage, without: &TileImage) -> Vec<bool> {
    with.color
        .iter()
        .zip(&without.color)
        .zip(with.depth.iter().zip(&without.depth))
        .map(|((a, b), (da, db))| {
            (0..4).any(|k| (a[k] - b[k]).abs() > 1e-5) || (da - db).abs() > 1e-6
        })
        .collect()
}

/// cpu-pt against the reference: the same line pixels (up to `slack` where a line pierces a
/// triangle: the two compare depths in different precisions; none differ in these scenes), colour within 1/255 on them,
/// depth within 1e-5, and the usual volume thresholds on the whole image.
fn check_against_reference(name: &str, s: &Scene, v: &FrameView, slack: usize) -> usize {
    let cpu = render(&mut CpuPtBackend::new(), s, v);
    let refr = render(&mut ReferenceBackend::new(), s, v);
    let plain = without_lines(s);
    let m_cpu = line_mask(&cpu, &render(&mut CpuPtBackend::new(), &plain, v));
    let m_ref = line_mask(&refr, &render(&mut ReferenceBackend::new(), &plain, v));
    let differ: Vec<usize> = (0..m_cpu.len()).filter(|&i| m_cpu[i] != m_ref[i]).collect();
    let drawn = m_cpu.iter().filter(|&&m| m).count();
    assert!(
        differ.len() <= slack,
        "{name}: {} line pixels differ: {differ:?}",
        differ.len()
    );
    let mut worst = (0.0f32, 0.0f32);
    for i in (0..m_cpu.len()).filter(|&i| m_cpu[i] && m_ref[i]) {
        let e = (0..4).fold(0.0f32, |e, k| {
            e.max((cpu.color[i][k] - refr.color[i][k]).abs())
        });
        worst = (
            worst.0.max(e),
            worst.1.max((cpu.depth[i] - refr.depth[i]).abs()),
        );
    }
    assert!(worst.1 <= 1e-5, "{name}: line depth differs by {}", worst.1);
    let st = check(
        name,
        &rgba8(&cpu),
        &rgba8(&refr),
        Thresholds { max: 8, mean: 1.0 },
    )
    .unwrap_or_else(|e| panic!("{e}"));
    eprintln!(
        "{name}: {drawn} line pixels, {} differ; on lines max colour error {:.2}/255, \
         depth {:.1e}; whole image max {}/255 mean {:.3}/255 PSNR {:.1} dB",
        differ.len(),
        worst.0 * 255.0,
        worst.1,
        st.max,
        st.mean,
        st.psnr
    );
    assert!(
        worst.0 <= 1.0 / 255.0,
        "{name}: line colour error {}",
        worst.0
    );
    assert!(st.psnr >= 40.0, "{name}: PSNR {:.1}", st.psnr);
    drawn
}

#[test]
fn wire_box_around_volume_matches_reference() {
    let drawn = check_against_reference("lines-box", &box_scene(), &box_view(), 1);
    // Twelve edges of about 40–60 pixels each, less the hidden parts of two lines.
    assert!(drawn > 400, "{drawn}");
}

#[test]
fn line_crossing_the_near_plane_matches_reference() {
    let (s, v) = near_scene();
    let drawn = check_against_reference("lines-near", &s, &v, 1);
    // The near part of the crossing line sweeps far across the image.
    assert!(drawn > 100, "{drawn}");
}

#[test]
fn parallel_projection_matches_reference() {
    let mut v = box_view();
    v.camera.parallel = true;
    v.camera.parallel_scale = 1.6;
    check_against_reference("lines-parallel", &box_scene(), &v, 1);
}

/// The volume in front of a line is cut at the line: the pixel is the volume's segment from
/// the box face to the line composited over the line's colour.
#[test]
fn volume_is_cut_at_the_line() {
    let piece = grid_piece(1, [-1.0; 3], [1.0; 3], |_| 0.5);
    let mut opaque = OpaqueMesh::default();
    // A horizontal white line at z = 0.2 across the view (parallel camera at z = 5).
    add_line(
        &mut opaque,
        [-0.9, 0.01, 0.2],
        [0.9, 0.01, 0.2],
        [1.0; 3],
        [1.0; 3],
    );
    let (o, unit) = (0.5, 1.0);
    let s = Scene {
        piece,
        opaque,
        tf: gray_tf(&[(0.0, o), (1.0, o)]),
        unit_distance: unit as f32,
        volume: true,
        generation: 1,
    };
    // Slightly tilted: rays exactly along the tets' diagonal faces make cpu-pt's volume err.
    let mut cam = renderer::reference::scenes::top_view(0.0, 0.0, 1.0);
    cam.focal_point = DVec3::new(0.004, 0.003, 0.0);
    let n = 32u32;
    let v = renderer::reference::scenes::view(cam, n, n, (1.0, 10.0));
    // Constant scalar 0.5 (gray 0.5): α = 1 − exp(−ℓ·o/u) over the length ℓ in the volume.
    let alpha = |j: u32, i: u32, z_stop: f64| {
        let (_, d) = cam.wall_ray(n, n, f64::from(i) + 0.5, f64::from(j) + 0.5);
        1.0 - (-(1.0 - z_stop) / d.z.abs() * o / unit).exp()
    };
    for b in [
        &mut CpuPtBackend::new() as &mut dyn Backend,
        &mut ReferenceBackend::new(),
    ] {
        let img = render(b, &s, &v);
        for i in 2..30 {
            // Row 15 (pixel centre y = 1/32) holds the line, row 5 none.
            let px = img.color[(15 * n + i) as usize];
            let a = alpha(15, i, 0.2);
            let want = a * 0.5 + (1.0 - a);
            let name = b.name();
            assert!(
                (f64::from(px[0]) - want).abs() < 1e-3,
                "{name} {i}: {px:?} vs {want}"
            );
            assert!((px[3] - 1.0).abs() < 1e-6, "{name} {i}: {px:?}");
            let off = img.color[(5 * n + i) as usize];
            let a = alpha(5, i, -1.0);
            assert!(
                (f64::from(off[3]) - a).abs() < 1e-3,
                "{name} {i}: {off:?} vs {a}"
            );
        }
    }
}

#[test]
fn lines_that_draw_nothing_change_nothing() {
    let s = box_scene();
    let mut empty = without_lines(&s);
    // A zero-length line, one behind the eye and one beyond the far plane.
    add_line(&mut empty.opaque, [0.1; 3], [0.1; 3], [1.0; 3], [1.0; 3]);
    add_line(
        &mut empty.opaque,
        [1.1, 0.8, 5.0],
        [1.5, 1.0, 6.0],
        [1.0; 3],
        [1.0; 3],
    );
    add_line(
        &mut empty.opaque,
        [-30.0, -20.0, -60.0],
        [-31.0, -20.0, -60.0],
        [1.0; 3],
        [1.0; 3],
    );
    let mut v = box_view();
    v.near_far = Some((1.0, 20.0));
    let plain = without_lines(&s);
    for b in [
        &mut CpuPtBackend::new() as &mut dyn Backend,
        &mut ReferenceBackend::new(),
    ] {
        let a = render(b, &empty, &v);
        let z = render(b, &plain, &v);
        assert_eq!(a.color, z.color, "{}", b.name());
        assert_eq!(a.depth, z.depth, "{}", b.name());
    }
    // Only lines, no volume or triangles: an empty piece with lines still draws them.
    let mut only = s.clone();
    only.piece = Default::default();
    only.opaque = wire_box(1.2);
    only.volume = false;
    let img = render(&mut CpuPtBackend::new(), &only, &v);
    let n = img.color.iter().filter(|p| p[3] == 1.0).count();
    assert!(n > 300, "{n}");
}

/// Four uneven tiles rendered at once, in bands of 5 rows, equal the whole wall bit for bit,
/// at full and at half resolution (lines drawn on the coarse grid, upsampled).
#[test]
fn tiles_with_lines_stitch_exactly() {
    let s = box_scene();
    let h = N as i64 / 2;
    let tiles = vec![
        Rect::new(0, 0, h + 3, h),
        Rect::new(h + 3, 0, h - 3, h),
        Rect::new(0, h, h - 7, h),
        Rect::new(h - 7, h, h + 7, h),
    ];
    let v = FrameView::new(box_view().camera, N, N, tiles.clone());
    for scale in [1.0, 0.5] {
        let mut b = CpuPtBackend::new();
        b.set_resolution_scale(scale).expect("a valid scale");
        let whole = render(&mut b, &s, &box_view());
        b.set_band_rows(5);
        let parts = b.render(&s, &v).expect("renders").0;
        for (t, p) in tiles.iter().zip(&parts) {
            for j in 0..t.h {
                for i in 0..t.w {
                    let k = ((t.y + j) * N as i64 + t.x + i) as usize;
                    let (got, want) = (p.color[(j * t.w + i) as usize], whole.color[k]);
                    assert_eq!(got, want, "scale {scale} {t:?} {i} {j}");
                }
            }
        }
        // The lines show at both scales.
        let plain = render(&mut b, &without_lines(&s), &box_view());
        let changed = line_mask(&whole, &plain).iter().filter(|&&m| m).count();
        assert!(changed > 300, "scale {scale}: {changed}");
    }
}

fn vulkan() -> Option<VulkanBackend> {
    match VulkanBackend::new() {
        Ok(v) => Some(v),
        Err(RenderError::NoDevice(e)) => {
            eprintln!("SKIPPED: no Vulkan device ({e})");
            None
        }
        Err(e) => panic!("Vulkan: {e}"),
    }
}

/// cpu-pt against Vulkan (lavapipe) on the opaque geometry alone and on the whole scene.
/// Thresholds: at most 1% of the line pixels (plus 3) are drawn by one backend only (tie
/// rounding between the independent rasterizers), colours on pixels both draw within 2/255,
/// and the whole image of the volume scene within max 8/255 mean 1/255 outside those pixels.
#[test]
fn lines_match_vulkan() {
    let Some(mut vk) = vulkan() else { return };
    for (name, s, v) in [
        ("box", box_scene(), box_view()),
        ("near", near_scene().0, near_scene().1),
    ] {
        let mut opaque_only = s.clone();
        opaque_only.volume = false;
        let a = render(&mut CpuPtBackend::new(), &opaque_only, &v);
        let b = render(&mut vk, &opaque_only, &v);
        let mut plain = without_lines(&opaque_only);
        plain.generation += 1;
        let pa = render(&mut CpuPtBackend::new(), &plain, &v);
        let ma = line_mask(&a, &pa);
        let mb: Vec<bool> = line_mask(&b, &render(&mut vk, &plain, &v));
        let drawn = ma.iter().filter(|&&m| m).count();
        let only_one = (0..ma.len()).filter(|&i| ma[i] != mb[i]).count();
        let mut worst = 0.0f32;
        for i in (0..ma.len()).filter(|&i| ma[i] && mb[i]) {
            worst = (0..4).fold(worst, |e, k| e.max((a.color[i][k] - b.color[i][k]).abs()));
        }
        // The whole scene with the volume, on the pixels both agree are lines or not.
        let full_a = render(&mut CpuPtBackend::new(), &s, &v);
        let full_b = render(&mut vk, &s, &v);
        let (mut max, mut sum) = (0.0f32, 0.0f64);
        for i in (0..ma.len()).filter(|&i| ma[i] == mb[i]) {
            for k in 0..4 {
                let e = (full_a.color[i][k] - full_b.color[i][k]).abs();
                max = max.max(e);
                sum += f64::from(e);
            }
        }
        let mean = sum / (4 * ma.len()) as f64;
        eprintln!(
            "lines-vulkan-{name}: {drawn} line pixels, {only_one} drawn by one backend only, \
             max colour error {:.2}/255 on both; whole scene max {:.2}/255 mean {:.3}/255",
            worst * 255.0,
            max * 255.0,
            mean * 255.0
        );
        assert!(drawn > 100, "{name}: {drawn}");
        assert!(only_one <= drawn / 100 + 3, "{name}: {only_one} of {drawn}");
        assert!(worst <= 2.0 / 255.0, "{name}: {}", worst * 255.0);
        assert!(
            max <= 8.0 / 255.0 && mean <= 1.0 / 255.0,
            "{name}: {max} {mean}"
        );
    }
}

/// Random single lines in a parallel view (32×32): the samples cpu-pt covers against those
/// lavapipe covers. Threshold: at most 0.5% of the covered samples differ (measured here: 7 of
/// 3841; they are ties on an edge, decided by rounding in different arithmetic).
#[test]
fn random_lines_cover_what_lavapipe_covers() {
    let Some(mut vk) = vulkan() else { return };
    let n = 32u32;
    let v = renderer::reference::scenes::view(
        renderer::reference::scenes::top_view(0.0, 0.0, 1.0),
        n,
        n,
        (1.0, 10.0),
    );
    let mut seed = 7u64;
    let mut rnd = move || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    let (mut covered, mut differ) = (0usize, 0usize);
    for it in 0..300u64 {
        // Endpoints in pixels, every third line on half pixels (ties on edges and caps).
        let mut p: [f64; 4] = std::array::from_fn(|_| 4.0 + rnd() * 24.0);
        if it % 3 == 0 {
            p = p.map(|x| (x * 2.0).round() / 2.0);
        }
        let world = |x: f64, y: f64| {
            [
                (x / f64::from(n) * 2.0 - 1.0) as f32,
                (1.0 - y / f64::from(n) * 2.0) as f32,
                0.0,
            ]
        };
        let mut opaque = OpaqueMesh::default();
        add_line(
            &mut opaque,
            world(p[0], p[1]),
            world(p[2], p[3]),
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
        );
        let s = Scene {
            piece: Default::default(),
            opaque,
            tf: gray_tf(&[(0.0, 0.0), (1.0, 1.0)]),
            unit_distance: 1.0,
            volume: false,
            generation: it + 1,
        };
        let a = render(&mut CpuPtBackend::new(), &s, &v);
        let b = render(&mut vk, &s, &v);
        covered += a.color.iter().filter(|c| c[3] > 0.0).count();
        differ += (0..a.color.len())
            .filter(|&k| (a.color[k][3] > 0.0) != (b.color[k][3] > 0.0))
            .count();
    }
    eprintln!("random lines: {covered} samples covered by cpu-pt, {differ} differ from lavapipe");
    assert!(covered > 3000, "{covered}");
    assert!(differ * 200 <= covered, "{differ} of {covered}");
}
