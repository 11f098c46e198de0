//! cpu-ray against cpu-pt, back to back, on `synthetic:N` after a camera reset:
//! `cargo run --release -p renderer --example ray_rate -- [--mesh 60,100] [--size 800]
//! [--frames 5] [--threads 1,2] [--only pt|ray] [--pieces 2,4]`. Per mesh and thread count:
//! the per-scene topology build time of cpu-ray, the median frame time of each backend over
//! `frames` frames after a warm-up, their work counts, the ratio, and the largest and mean
//! channel difference between the two images (of 255). With `--pieces`, also the mesh split
//! into P pieces as a kd-tree of the tets' centroids splits it (unclipped), each rendered by a
//! backend of its own as a rank would: the CPU time of all P per frame, beside one piece's.
//!
//! `--body full|trivial|skip` sets cpu-ray's walk body ([`renderer::cpu_ray::WalkBody`]):
//! `skip` leaves the per-frame fixed costs alone (entries, bands, output), per piece too.
//!
//! `--dump PATH` writes cpu-ray's last image per mesh and thread count to `PATH.N.THREADS`
//! (colour then depth, little-endian f32), to compare two builds bit for bit.
//!
//! `--raw` (a flag; with one mesh and the first thread count) prints cpu-ray's raw rates
//! instead ([`renderer::cpu_ray::rates`]) as JSON on stdout, for `cargo xtask bench`. `--size`
//! takes N or WxH.

use geom::camera::Camera;
use renderer::cpu_pt::CpuPtBackend;
use renderer::cpu_ray::{CpuRayBackend, WalkBody};
use renderer::reference::scenes::color_diff;
use renderer::transfer::default_unit_distance;
use renderer::{Backend, FrameView, Piece, Scene, TileImage, TransferFunction};
use std::time::Instant;

struct Args {
    meshes: Vec<usize>,
    size: (u32, u32),
    frames: usize,
    threads: Vec<usize>,
    only: Option<String>,
    pieces: Vec<usize>,
    raw: bool,
    body: WalkBody,
    dump: Option<String>,
}

fn list(v: &str) -> Vec<usize> {
    v.split(',').filter_map(|x| x.trim().parse().ok()).collect()
}

fn args() -> Result<Args, String> {
    let mut a = Args {
        meshes: vec![60, 100],
        size: (800, 800),
        frames: 5,
        threads: vec![1, 2],
        only: None,
        pieces: Vec::new(),
        raw: false,
        body: WalkBody::Full,
        dump: None,
    };
    let mut it = std::env::args().skip(1);
    while let Some(k) = it.next() {
        if k == "--raw" {
            a.raw = true;
            continue;
        }
        let v = it.next().ok_or(format!("{k} needs a value"))?;
        match k.as_str() {
            "--mesh" => a.meshes = list(&v),
            "--size" => {
                let (w, h) = v.split_once('x').unwrap_or((&v, &v));
                a.size = w
                    .parse()
                    .ok()
                    .zip(h.parse().ok())
                    .ok_or(format!("--size {v}: N or WxH"))?;
            }
            "--frames" => a.frames = v.parse().map_err(|_| format!("--frames {v}"))?,
            "--threads" => a.threads = list(&v),
            "--only" => a.only = Some(v),
            "--pieces" => a.pieces = list(&v),
            "--dump" => a.dump = Some(v),
            "--body" => {
                a.body = match v.as_str() {
                    "full" => WalkBody::Full,
                    "trivial" => WalkBody::Trivial,
                    "skip" => WalkBody::Skip,
                    _ => return Err(format!("--body {v}: full, trivial or skip")),
                }
            }
            _ => return Err(format!("unknown option {k}")),
        }
    }
    if a.frames == 0
        || a.size.0 == 0
        || a.size.1 == 0
        || a.meshes.is_empty()
        || a.threads.is_empty()
    {
        return Err("--frames, --size, --mesh and --threads must be non-empty and positive".into());
    }
    Ok(a)
}

fn scene_of(n: usize, (w, h): (u32, u32)) -> Result<(Scene, FrameView), String> {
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
    cam.reset(&bounds, f64::from(w) / f64::from(h));
    let mut view = FrameView::single(cam, w, h);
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

/// The tets of `piece` split into `p` pieces: recursive median cuts of the centroids across
/// their widest extent, in proportion for odd counts (every piece keeps all points).
fn split(piece: &Piece, p: usize) -> Vec<Piece> {
    let centroid = |t: &[u32; 4]| -> [f32; 3] {
        std::array::from_fn(|a| t.iter().map(|&v| piece.points[v as usize][a]).sum::<f32>() / 4.0)
    };
    let mut ids: Vec<(u32, [f32; 3])> = piece
        .tets
        .iter()
        .enumerate()
        .map(|(i, t)| (i as u32, centroid(t)))
        .collect();
    let mut out = Vec::new();
    cut(&mut ids, p.max(1), &mut |part| {
        out.push(Piece {
            points: piece.points.clone(),
            scalars: piece.scalars.clone(),
            tets: part.iter().map(|&(i, _)| piece.tets[i as usize]).collect(),
        })
    });
    out
}

fn cut(ids: &mut [(u32, [f32; 3])], p: usize, emit: &mut impl FnMut(&[(u32, [f32; 3])])) {
    if p <= 1 || ids.len() < 2 {
        emit(ids);
        return;
    }
    let ext = |a: usize| {
        let v = ids.iter().map(|x| x.1[a]);
        v.clone().fold(f32::NEG_INFINITY, f32::max) - v.fold(f32::INFINITY, f32::min)
    };
    let axis = (0..3)
        .max_by(|&a, &b| ext(a).total_cmp(&ext(b)))
        .unwrap_or(0);
    let left = p / 2;
    let k = ids.len() * left / p;
    ids.select_nth_unstable_by(k, |a, b| a.1[axis].total_cmp(&b.1[axis]));
    let (a, b) = ids.split_at_mut(k);
    cut(a, left, emit);
    cut(b, p - left, emit);
}

/// Each piece rendered by a cpu-ray backend of its own: the sum of their median CPU seconds
/// per frame, the largest median wall time, and the sums of fragments, steps and entries.
fn time_pieces(
    pieces: &[Piece],
    scene: &Scene,
    view: &FrameView,
    frames: usize,
    body: WalkBody,
) -> Result<(f64, f64, [u64; 3]), String> {
    let (mut cpu, mut wall, mut sum) = (0.0, 0.0f64, [0u64; 3]);
    for (k, p) in pieces.iter().enumerate() {
        let s = Scene {
            piece: p.clone(),
            generation: 100 + k as u64,
            ..scene.clone()
        };
        let mut b = CpuRayBackend::new();
        b.set_walk_body(body);
        let t = time(&mut b, &s, view, frames)?;
        cpu += t.cpu;
        wall = wall.max(t.wall);
        let st = b.last_stats();
        for (x, y) in sum.iter_mut().zip([st.fragments, st.steps, st.entries]) {
            *x += y;
        }
    }
    Ok((cpu, wall, sum))
}

/// Writes the image's colour then depth as little-endian f32 (for bit-for-bit A/B).
fn dump(img: &TileImage, path: &str) -> Result<(), String> {
    let floats = img.color.iter().flatten().chain(&img.depth);
    let bytes: Vec<u8> = floats.flat_map(|x| x.to_le_bytes()).collect();
    std::fs::write(path, bytes).map_err(|e| format!("{path}: {e}"))
}

fn main() {
    if let Err(e) = run() {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}

/// `--raw`: cpu-ray's raw rates on the first mesh with the first thread count, as JSON.
fn raw(a: &Args) -> Result<(), String> {
    use renderer::cpu_ray::rates::{measure, RateOptions};
    let (scene, view) = scene_of(a.meshes[0], a.size)?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(a.threads[0].max(1))
        .build()
        .map_err(|e| e.to_string())?;
    let opts = RateOptions {
        frames: a.frames,
        simd: true,
    };
    let r = pool.install(|| measure(&mut CpuRayBackend::new(), &scene, &view, &opts));
    let r = r.map_err(|e| e.to_string())?;
    println!("{}", serde_json::to_string(&r).map_err(|e| e.to_string())?);
    Ok(())
}

fn run() -> Result<(), String> {
    let a = args()?;
    if a.raw {
        return raw(&a);
    }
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
                ray.set_walk_body(a.body);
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
                if let (Some(t), Some(path)) = (&ray_run, &a.dump) {
                    dump(&t.img, &format!("{path}.{n}.{threads}"))?;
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
                for &np in a.pieces.iter().filter(|&&p| p > 1) {
                    let pieces = split(&scene.piece, np);
                    if want("ray") {
                        let (cpu, wall, [f, st, e]) =
                            time_pieces(&pieces, &scene, &view, a.frames, a.body)?;
                        println!(
                            "synthetic:{n} {threads} thr {np} pieces: cpu-ray {cpu:.3} s CPU \
                             per frame in all, slowest piece {wall:.3} s wall; {f} fragments, \
                             {st} steps, {e} entries"
                        );
                    }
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
