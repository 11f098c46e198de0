//! Frame rate of the native CPU projected-tetrahedra backend on `synthetic:N` after a camera
//! reset: `cargo run --release -p renderer --example cpu_pt_bench -- [N] [SIZE] [FRAMES] [SCALE]
//! [BAND_ROWS]` (defaults 60, 800, 5, 1, 32). Prints each frame's timings and the median tets/s.

use geom::camera::Camera;
use renderer::cpu_pt::CpuPtBackend;
use renderer::transfer::default_unit_distance;
use renderer::{Backend, FrameView, OpaqueMesh, Piece, Scene, TransferFunction};
use std::time::Instant;

fn arg<T: std::str::FromStr>(i: usize, default: T) -> T {
    std::env::args()
        .nth(i)
        .and_then(|a| a.parse().ok())
        .unwrap_or(default)
}

/// CPU seconds (user + system) this process has used, from /proc (0 where unavailable).
fn cpu_seconds() -> f64 {
    let Ok(stat) = std::fs::read_to_string("/proc/self/stat") else {
        return 0.0;
    };
    // Fields after the parenthesised command name; utime and stime are fields 14 and 15.
    let rest = stat.rsplit_once(')').map_or("", |(_, r)| r);
    let f: Vec<&str> = rest.split_whitespace().collect();
    let field = |i: usize| f.get(i).and_then(|x| x.parse::<f64>().ok()).unwrap_or(0.0);
    (field(11) + field(12)) / 100.0
}

fn main() {
    let n: usize = arg(1, 60);
    let size: u32 = arg(2, 800);
    let frames: usize = arg(3, 5).max(1);
    let scale: f32 = arg(4, 1.0);
    let band_rows: usize = arg(5, 32);
    let t = Instant::now();
    let mesh = mesh::synthetic::synthetic(n);
    let Some(array) = mesh.point_arrays.first() else {
        eprintln!("error: synthetic:{n} has no point array");
        std::process::exit(1);
    };
    let piece = Piece {
        points: mesh.points.iter().map(|p| p.as_vec3().into()).collect(),
        scalars: (0..array.len())
            .map(|i| array.magnitude(i) as f32)
            .collect(),
        tets: mesh.tets.clone(),
    };
    let (lo, hi) = array.range(None).unwrap_or((0.0, 1.0));
    let mut tf = TransferFunction::default();
    tf.rescale(lo, hi);
    let bounds = mesh.bounds();
    let unit = default_unit_distance(bounds.diagonal(), mesh.source_cells) as f32;
    let tets = piece.tets.len();
    let scene = Scene {
        piece,
        opaque: OpaqueMesh::default(),
        tf,
        unit_distance: unit,
        volume: true,
        generation: 1,
    };
    println!(
        "synthetic:{n}: {tets} tets, built in {:.2} s; {size}x{size}, {} threads, scale {scale}",
        t.elapsed().as_secs_f64(),
        rayon::current_num_threads()
    );
    let mut cam = Camera::default();
    cam.reset(&bounds, 1.0);
    let view = FrameView::single(cam, size, size);
    let mut backend = CpuPtBackend::new();
    backend.set_band_rows(band_rows);
    if let Err(e) = backend.set_resolution_scale(scale) {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
    let mut times = Vec::new();
    for f in 0..frames {
        let t = Instant::now();
        let c = cpu_seconds();
        match backend.render(&scene, &view) {
            Ok((tiles, tm)) => {
                let s = t.elapsed().as_secs_f64();
                let cpu = cpu_seconds() - c;
                let lit = tiles[0].color.iter().filter(|c| c[3] > 0.0).count();
                let st = backend.last_stats();
                println!(
                    "frame {f}: {s:.3} s, cpu {cpu:.2} s (sort {:.3}, classify {:.3}, raster {:.3}); \
                     {lit} lit pixels, {} tets drawn, {:.1} M fragments",
                    tm.sort_s,
                    tm.classify_s,
                    tm.raster_s,
                    st.tets_drawn,
                    st.fragments as f64 / 1e6
                );
                times.push(s);
            }
            Err(e) => {
                eprintln!("error: {e}");
                std::process::exit(1);
            }
        }
    }
    times.sort_by(f64::total_cmp);
    let median = times[times.len() / 2];
    println!(
        "median {median:.3} s/frame, {:.2} M tets/s",
        tets as f64 / median / 1e6
    );
}
