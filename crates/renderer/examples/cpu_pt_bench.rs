//! Frame rate of the native CPU projected-tetrahedra backend after a camera reset (the
//! `tessera render` defaults: first point array, "Cool to Warm", default unit distance):
//! `cargo run --release -p renderer --example cpu_pt_bench -- [MESH] [SIZE] [FRAMES] [SCALE]
//! [BAND_ROWS] [BODY]` (defaults 60, 800, 5, 1, 32, full; BODY full, trivial or skip: the raw
//! fill and setup rates' bodies, wrong images on purpose). MESH is N for `synthetic:N`, or a mesh path, a
//! PLOT3D pair written `XYZ+Q`. Prints each frame's timings, fragments and CPU ns per fragment,
//! and the median tets/s.

use geom::camera::Camera;
use renderer::cpu_pt::{CpuPtBackend, PixelBody, RasterMode};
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

/// FNV-1a over the colour bits: equal hashes for bit-identical images (A/B checks).
fn image_hash(color: &[[f32; 4]]) -> u64 {
    let bits = color.iter().flat_map(|p| p.map(f32::to_bits));
    bits.fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

fn fail(msg: impl std::fmt::Display) -> ! {
    eprintln!("error: {msg}");
    std::process::exit(1);
}

/// The mesh of the first argument: `synthetic:N` for a number, else a file (`XYZ+Q` for PLOT3D).
fn load(spec: &str) -> mesh::TetMesh {
    let spec = match spec.parse::<usize>() {
        Ok(n) => format!("synthetic:{n}"),
        Err(_) => spec.to_string(),
    };
    let (path, q) = match spec.split_once('+') {
        Some((p, q)) => (p, Some(std::path::PathBuf::from(q))),
        None => (spec.as_str(), None),
    };
    let src = mesh::read::MeshSource::parse(path, q).unwrap_or_else(|e| fail(e));
    mesh::read::read(&src).unwrap_or_else(|e| fail(e)).mesh
}

fn main() {
    let spec: String = arg(1, "60".to_string());
    let size: u32 = arg(2, 800);
    let frames: usize = arg(3, 5).max(1);
    let scale: f32 = arg(4, 1.0);
    let band_rows: usize = arg(5, 32);
    let body = match std::env::args().nth(6).as_deref() {
        None | Some("full") => PixelBody::Full,
        Some("trivial") => PixelBody::Trivial,
        Some("skip") => PixelBody::Skip,
        Some(b) => fail(format!("BODY is full, trivial or skip, not {b:?}")),
    };
    let t = Instant::now();
    let mesh = load(&spec);
    let Some(array) = mesh.point_arrays.first() else {
        fail(format!("{spec} has no point array"));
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
    let unit = default_unit_distance(bounds.diagonal(), mesh.source_cells.max(1)) as f32;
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
        "{spec}: {tets} tets, read in {:.2} s; {size}x{size}, {} threads, scale {scale}",
        t.elapsed().as_secs_f64(),
        rayon::current_num_threads()
    );
    let mut cam = Camera::default();
    cam.reset(&bounds, 1.0);
    let view = FrameView::single(cam, size, size);
    let mut backend = CpuPtBackend::new();
    backend.set_band_rows(band_rows);
    backend.set_raster_mode(RasterMode {
        body,
        ..RasterMode::default()
    });
    if let Err(e) = backend.set_resolution_scale(scale) {
        fail(e);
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
                if f == 0 {
                    println!("image hash {:016x}", image_hash(&tiles[0].color));
                }
                let st = backend.last_stats();
                println!(
                    "frame {f}: {s:.3} s, cpu {cpu:.2} s (sort {:.3}, classify {:.3}, raster {:.3}); \
                     {lit} lit pixels, {} tets drawn, {:.2} M fragments, {:.1} cpu ns/fragment",
                    tm.sort_s,
                    tm.classify_s,
                    tm.raster_s,
                    st.tets_drawn,
                    st.fragments as f64 / 1e6,
                    cpu * 1e9 / st.fragments.max(1) as f64
                );
                times.push(s);
            }
            Err(e) => fail(e),
        }
    }
    times.sort_by(f64::total_cmp);
    let median = times[times.len() / 2];
    println!(
        "median {median:.3} s/frame, {:.2} M tets/s",
        tets as f64 / median / 1e6
    );
}
