//! Throughput of the Vulkan backend (ignored by default; run in release):
//! `cargo test --release -p renderer --test vulkan_bench -- --ignored --nocapture`
//! (`TESSERA_BENCH_N` sets synthetic:N, default 60 = 1.08 M tets; 800×800, camera reset).
//! Prints the per-stage medians of 3 frames with the real shader and with a constant-colour
//! shader (the device's raw setup/fill rate on the same triangles).

use geom::camera::Camera;
use renderer::transfer::default_unit_distance;
use renderer::vulkan::VulkanBackend;
use renderer::{Backend, FrameView, OpaqueMesh, Piece, RenderTimings, Scene, TransferFunction};
use std::time::Instant;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

#[test]
#[ignore = "benchmark: run in release with --ignored"]
fn vulkan_tets_per_second() {
    let n = std::env::var("TESSERA_BENCH_N")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(60);
    let m = mesh::synthetic::synthetic(n);
    let a = &m.point_arrays[0];
    let piece = Piece {
        points: m.points.iter().map(|p| p.as_vec3().into()).collect(),
        scalars: (0..m.points.len()).map(|i| a.magnitude(i) as f32).collect(),
        tets: m.tets.clone(),
    };
    let (lo, hi) = a.range(None).expect("scalars");
    let mut tf = TransferFunction::default();
    tf.rescale(lo, hi);
    let mut s = Scene {
        piece,
        opaque: OpaqueMesh::default(),
        tf,
        unit_distance: 1.0,
        volume: true,
        generation: 1,
    };
    s.unit_distance = default_unit_distance(s.bounds().diagonal(), m.source_cells) as f32;
    let mut cam = Camera::default();
    cam.reset(&s.bounds(), 1.0);
    let v = FrameView::single(cam, 800, 800);
    let mut vk = VulkanBackend::new().expect("a Vulkan device");
    let tets = s.piece.tets.len() as f64;
    println!(
        "device: {}; synthetic:{n}, {tets} tets, 800x800",
        vk.device_name()
    );
    for trivial in [false, true] {
        vk.trivial_shader = trivial;
        vk.render(&s, &v).expect("warm-up frame");
        let (mut frame, mut st) = (Vec::new(), Vec::new());
        for _ in 0..3 {
            let t0 = Instant::now();
            let (_, t) = vk.render(&s, &v).expect("frame");
            frame.push(t0.elapsed().as_secs_f64());
            st.push(t);
        }
        let pick = |f: fn(&RenderTimings) -> f64| median(st.iter().map(f).collect());
        let (sort, class, raster, read) = (
            pick(|t| t.sort_s),
            pick(|t| t.classify_s),
            pick(|t| t.raster_s),
            pick(|t| t.readback_s),
        );
        let f = median(frame);
        println!(
            "{}: frame {f:.3} s = {:.2} M tets/s; sort {sort:.3} classify {class:.3} raster {raster:.3} \
             ({:.2} M tets/s, {:.2} M triangles/s incl. empty 4th) readback {read:.3}",
            if trivial { "trivial shader" } else { "real shader" },
            tets / f / 1e6,
            tets / raster / 1e6,
            4.0 * tets / raster / 1e6,
        );
    }
}
