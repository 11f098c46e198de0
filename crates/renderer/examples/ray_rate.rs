//! cpu-ray against cpu-pt, back to back, on `synthetic:N` after a camera reset:
//! `cargo run --release -p renderer --example ray_rate -- [--mesh 60,100] [--size 800]
//! [--frames 5] [--threads 1,2] [--only pt|ray]`. Per mesh and thread count: the per-scene
//! topology build time of cpu-ray, the median frame time of each backend over `frames` frames
//! after a warm-up, their work counts, the ratio, and the largest and mean channel difference
//! between the two images (of 255).

use geom::camera::Camera;
use renderer::cpu_pt::CpuPtBackend;
use renderer::cpu_ray::CpuRayBackend;
use renderer::reference::scenes::color_diff;
use renderer::transfer::default_unit_distance;
use renderer::{Backend, FrameView, Piece, Scene, TileImage, TransferFunction};
use std::time::Instant;

struct Args {
    meshes: Vec<usize>,
    size: u32,
    frames: usize,
    threads: Vec<usize>,
    only: Option<String>,
}

fn list(v: &str) -> Vec<usize> {
    v.split(',').filter_map(|x| x.trim().parse().ok()).collect()
}

fn args() -> Result<Args, String> {
    let mut a = Args {
        meshes: vec![60, 100],
        size: 800,
        frames: 5,
        threads: vec![1, 2],
        only: None,
    };
    let mut it = std::env::args().skip(1);
    while let Some(k) = it.next() {
        let v = it.next().ok_or(format!("{k} needs a value"))?;
        match k.as_str() {
            "--mesh" => a.meshes = list(&v),
            "--size" => a.size = v.parse().map_err(|_| format!("--size {v}"))?,
            "--frames" => a.frames = v.parse().map_err(|_| format!("--frames {v}"))?,
            "--threads" => a.threads = list(&v),
            "--only" => a.only = Some(v),
            _ => return Err(format!("unknown option {k}")),
        }
    }
    if a.frames == 0 || a.size == 0 || a.meshes.is_empty() || a.threads.is_empty() {
        return Err("--frames, --size, --mesh and --threads must be non-empty and positive".into());
    }
    Ok(a)
}

fn scene_of(n: usize, size: u32) -> Result<(Scene, FrameView), String> {
    let m = mesh::synthetic::synthetic(n);
    let arr = m.point_arrays.first().ok_or("no point array")?;
    let s: Vec<f64> = (0..arr.len()).map(|i| arr.magnitude(i)).collect();
    let (lo, hi) = arr.range(None).unwrap_or((0.0, 1.0));
    let mut tf = TransferFunction::default();
    tf.rescale(lo, hi);
    let bounds = m.bounds();
    let scene = Scene {
        piece: Piece::from_mesh(&m, &s).map_err(|e| e.to_string())?,
        opaque: Default::default(),
        tf,
        unit_distance: default_unit_distance(bounds.diagonal(), m.source_cells) as f32,
        volume: true,
        generation: 1,
    };
    let mut cam = Camera::default();
    cam.reset(&bounds, 1.0);
    let mut view = FrameView::single(cam, size, size);
    view.near_far = Some(cam.clipping_range(&bounds));
    Ok((scene, view))
}

/// CPU seconds all threads of this process have run, from the scheduler's per-thread
/// nanosecond counters (0 where /proc is not there).
fn cpu_seconds() -> f64 {
    let Ok(dir) = std::fs::read_dir("/proc/self/task") else {
        return 0.0;
    };
    let ns: u64 = dir
        .flatten()
        .filter_map(|t| std::fs::read_to_string(t.path().join("schedstat")).ok())
        .filter_map(|s| s.split_whitespace().next()?.parse::<u64>().ok())
        .sum();
    ns as f64 * 1e-9
}

/// A backend's timing: median wall and CPU seconds per frame.
struct Timed {
    wall: f64,
    cpu: f64,
    img: TileImage,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Median wall and CPU seconds of `frames` frames after a warm-up, the last frame's image.
fn time(b: &mut dyn Backend, s: &Scene, v: &FrameView, frames: usize) -> Result<Timed, String> {
    let mut img = b.render(s, v).map_err(|e| e.to_string())?.0.remove(0);
    let (mut wall, mut cpu) = (Vec::new(), Vec::new());
    for _ in 0..frames {
        let (t, c) = (Instant::now(), cpu_seconds());
        img = b.render(s, v).map_err(|e| e.to_string())?.0.remove(0);
        wall.push(t.elapsed().as_secs_f64());
        cpu.push(cpu_seconds() - c);
    }
    Ok(Timed {
        wall: median(wall),
        cpu: median(cpu),
        img,
    })
}

fn main() {
    if let Err(e) = run() {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}

fn run() -> Result<(), String> {
    let a = args()?;
    for &n in &a.meshes {
        let (scene, view) = scene_of(n, a.size)?;
        let tets = scene.piece.tets.len();
        for &threads in &a.threads {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads.max(1))
                .build()
                .map_err(|e| e.to_string())?;
            pool.install(|| -> Result<(), String> {
                let want = |k: &str| a.only.as_deref().is_none_or(|o| o == k);
                let mut pt = CpuPtBackend::new();
                let mut ray = CpuRayBackend::new();
                let pt_run = if want("pt") {
                    Some(time(&mut pt, &scene, &view, a.frames)?)
                } else {
                    None
                };
                let ray_run = if want("ray") {
                    // The first frame builds the topology: time it alone.
                    let t = Instant::now();
                    ray.render(&scene, &view).map_err(|e| e.to_string())?;
                    let first = t.elapsed().as_secs_f64();
                    println!(
                        "synthetic:{n} ({tets} tets) {threads} thr: cpu-ray build {:.3} s \
                         ({} B/tet), first frame {first:.3} s",
                        ray.last_build_seconds(),
                        renderer::cpu_ray::topology::Topology::bytes_per_tet()
                    );
                    Some(time(&mut ray, &scene, &view, a.frames)?)
                } else {
                    None
                };
                if let Some(t) = &pt_run {
                    let s = pt.last_stats();
                    println!(
                        "synthetic:{n} {threads} thr: cpu-pt  {:.3} s/frame ({:.3} s CPU), \
                         {:.2} M tets/s, {} fragments",
                        t.wall,
                        t.cpu,
                        tets as f64 / t.wall / 1e6,
                        s.fragments
                    );
                }
                if let Some(t) = &ray_run {
                    let s = ray.last_stats();
                    println!(
                        "synthetic:{n} {threads} thr: cpu-ray {:.3} s/frame ({:.3} s CPU), \
                         {:.2} M tets/s, {} fragments, {} steps, {} entries, {} rays at the \
                         step limit",
                        t.wall,
                        t.cpu,
                        tets as f64 / t.wall / 1e6,
                        s.fragments,
                        s.steps,
                        s.entries,
                        s.limited_rays
                    );
                }
                if let (Some(p), Some(r)) = (&pt_run, &ray_run) {
                    let (m, mean) = color_diff(&p.img.color, &r.img.color);
                    println!(
                        "synthetic:{n} {threads} thr: cpu-ray/cpu-pt wall {:.3} CPU {:.3}; \
                         image diff max {:.2}/255 mean {:.4}/255",
                        r.wall / p.wall,
                        r.cpu / p.cpu,
                        m * 255.0,
                        mean * 255.0
                    );
                }
                Ok(())
            })?;
        }
    }
    Ok(())
}
