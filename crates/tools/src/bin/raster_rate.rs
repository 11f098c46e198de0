//! Raw rates of the native CPU backend (`cpu-pt`) on one rank, without MPI: the real frame,
//! its setup rate (tets/s with the per-pixel body skipped) and fill rate (fragments/s with a
//! trivial body), measured on the same data and view in the same run, as JSON on stdout.
//!
//! `raster_rate [--mesh synthetic:60] [--size 800x800] [--frames 3] [--threads N] [--scalar]`

use anyhow::{bail, Context, Result};
use clap::Parser;
use geom::camera::Camera;
use renderer::cpu_pt::rates::{measure, RateOptions};
use renderer::cpu_pt::{CpuPtBackend, PixelBody, RasterMode};
use renderer::transfer::{default_unit_distance, TransferFunction};
use renderer::{Backend, FrameView, Piece, Scene};

#[derive(Parser)]
#[command(about = "Raw setup and fill rates of the cpu-pt backend on one rank")]
struct Args {
    /// Mesh source (`synthetic:N` or a file), read whole on this process.
    #[arg(long, default_value = "synthetic:60")]
    mesh: String,
    /// Image size WxH.
    #[arg(long, default_value = "800x800")]
    size: String,
    /// Timed frames per mode (after one warm-up frame each).
    #[arg(long, default_value_t = 3)]
    frames: usize,
    /// Rayon threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// Force the scalar pixel loop (no SIMD).
    #[arg(long)]
    scalar: bool,
    /// Rows per band (the unit of parallel work).
    #[arg(long)]
    band_rows: Option<usize>,
    /// Only render this many frames with the real body and print their timings (profiling).
    #[arg(long)]
    only_full: Option<usize>,
}

fn main() -> Result<()> {
    let a = Args::parse();
    let (w, h) = a
        .size
        .split_once('x')
        .and_then(|(w, h)| Some((w.parse::<u32>().ok()?, h.parse::<u32>().ok()?)))
        .filter(|(w, h)| *w > 0 && *h > 0 && *w <= 16384 && *h <= 16384)
        .with_context(|| format!("--size needs WxH, got {:?}", a.size))?;
    if a.frames == 0 {
        bail!("--frames must be at least 1");
    }
    if let Some(t) = a.threads {
        rayon::ThreadPoolBuilder::new()
            .num_threads(t.max(1))
            .build_global()
            .context("thread pool")?;
    }
    let src = mesh::read::MeshSource::parse(&a.mesh, None)?;
    let data = mesh::read::read(&src)?;
    let m = data.mesh;
    let arr = m
        .point_arrays
        .first()
        .with_context(|| format!("{}: no point array to render", a.mesh))?;
    let scalars: Vec<f64> = (0..arr.len()).map(|i| arr.magnitude(i)).collect();
    let range = scalars
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
            (lo.min(v), hi.max(v))
        });
    let mut tf = TransferFunction::preset("Cool to Warm")?;
    tf.rescale(range.0, range.1);
    let bounds = m.bounds();
    let scene = Scene {
        piece: Piece::from_mesh(&m, &scalars)?,
        opaque: Default::default(),
        tf,
        unit_distance: default_unit_distance(bounds.diagonal(), m.source_cells.max(1)) as f32,
        volume: true,
        generation: 1,
    };
    let mut cam = Camera::default();
    cam.reset(&bounds, w as f64 / h as f64);
    let mut view = FrameView::single(cam, w, h);
    view.near_far = Some(cam.clipping_range(&bounds));
    let mut backend = CpuPtBackend::new();
    if let Some(r) = a.band_rows {
        backend.set_band_rows(r);
    }
    if let Some(n) = a.only_full {
        backend.set_raster_mode(RasterMode {
            body: PixelBody::Full,
            simd: !a.scalar,
        });
        for _ in 0..n {
            let t = std::time::Instant::now();
            let (_, timings) = backend.render(&scene, &view)?;
            let s = backend.last_stats();
            println!(
                "frame {:.3} s: {timings:?}, {} tets drawn, {} fragments",
                t.elapsed().as_secs_f64(),
                s.tets_drawn,
                s.fragments
            );
        }
        return Ok(());
    }
    let opts = RateOptions {
        frames: a.frames,
        simd: !a.scalar,
    };
    let report = measure(&mut backend, &scene, &view, &opts)?;
    println!("{}", serde_json::to_string_pretty(&report)?);
    Ok(())
}
