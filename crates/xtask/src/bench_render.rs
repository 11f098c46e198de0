//! The rendering cases: frames/s and tets/s per data set and rank count at one tile, and on a
//! 2×2 wall, with ParaView's quoted figures as references; and the per-frame breakdown. Where
//! ParaView is installed (not in `--quick`, nor with `TESSERA_BENCH_PARAVIEW=0`), ParaView
//! renders the same scene beside every case (the wall as one view of its whole viewport), and
//! the last frames of the two are compared.

use crate::bench::{tessera, Case};
use crate::bench_cases::{attempt, data_set, DataSet};
use anyhow::{bail, Context, Result};
use serde::Deserialize;
use std::path::Path;

/// `tessera.stats/1`.
#[derive(Deserialize)]
struct Stats {
    schema: String,
    tets_in: u64,
    tets_partitioned: u64,
    partition_s: f64,
    frames: Vec<Frame>,
    backend: String,
}

#[derive(Deserialize)]
struct Frame {
    render_s: f64,
    composite_s: f64,
    frame_s: f64,
    bytes_sent: u64,
    /// The backend's stage timings of the slowest rank (`RenderTimings`), where the stats
    /// carry them.
    #[serde(default)]
    timings: Option<Timings>,
}

/// `renderer::RenderTimings`.
#[derive(Deserialize, Clone, Copy)]
struct Timings {
    sort_s: f64,
    classify_s: f64,
    raster_s: f64,
    readback_s: f64,
}

/// ParaView 5.11 (projected tetrahedra on llvmpipe) seconds per 800×800 frame on this machine
/// (issue 5).
fn paraview_frame_s(label: &str, ranks: usize) -> Option<(f64, f64)> {
    let tets = match label {
        "synthetic:60" => 1.08e6,
        "synthetic:100" => 5.0e6,
        _ => return None,
    };
    let s = match (label, ranks) {
        ("synthetic:60", 1) => 3.43,
        ("synthetic:60", 2) => 1.55,
        ("synthetic:60", 4) => 1.49,
        ("synthetic:100", 1) => 12.1,
        ("synthetic:100", 2) => 6.2,
        ("synthetic:100", 4) => 6.1,
        _ => return None,
    };
    Some((s, tets))
}

const PV: &str = "ParaView 5.11 (issue 5)";

/// What the ParaView cases measured in this run are called as a reference.
const PV_HERE: &str = "ParaView measured in this run";

/// Where Tessera's render launch `tag` writes its last frame (`--out`).
fn tessera_png(root: &Path, tag: &str) -> std::path::PathBuf {
    root.join(format!("bench/tmp/render-out-{tag}/wall.png"))
}

/// Where ParaView's render beside launch `tag` writes its last frame.
fn paraview_png(root: &Path, tag: &str) -> std::path::PathBuf {
    root.join(format!("bench/tmp/paraview/render-{tag}.png"))
}

/// Mean and max channel difference (RGB, 1/255 units) between two PNGs of the same size.
fn rgb_difference(a: &Path, b: &Path) -> Result<(f64, u8)> {
    use renderer::imagecmp::Rgba8Image;
    let (a, b) = (Rgba8Image::read_png(a)?, Rgba8Image::read_png(b)?);
    if (a.width, a.height) != (b.width, b.height) {
        bail!(
            "images of {}x{} and {}x{}",
            a.width,
            a.height,
            b.width,
            b.height
        );
    }
    let (mut sum, mut max, mut n) = (0u64, 0u8, 0u64);
    for (p, q) in a.data.chunks_exact(4).zip(b.data.chunks_exact(4)) {
        for (x, y) in p[..3].iter().zip(&q[..3]) {
            let d = x.abs_diff(*y);
            sum += u64::from(d);
            max = max.max(d);
            n += 1;
        }
    }
    Ok((sum as f64 / n.max(1) as f64, max))
}

/// One ParaView render case: the scene Tessera drew for data set `d` in launch `tag`, on `p`
/// ranks at `size`, named `name`; `source` is what Tessera's cases call it as a reference.
/// The last frames of both are compared (the camera is the same), as a check of the scene.
#[allow(clippy::too_many_arguments)]
fn paraview_case(
    root: &Path,
    d: &DataSet,
    scene: &crate::bench_paraview::Scene,
    p: usize,
    size: (u32, u32),
    frames: usize,
    tag: &str,
    (name, source): (&str, &str),
) -> Result<Vec<Case>> {
    let png = paraview_png(root, tag);
    let _ = std::fs::remove_file(&png);
    let Some(r) = crate::bench_paraview::render(
        root,
        d,
        scene,
        p,
        size,
        frames,
        &png,
        crate::bench_paraview::ViewFiles::default(),
    )?
    else {
        bail!("pvbatch vanished during the run");
    };
    let tets = r.cells.unwrap_or(scene.tets) as f64;
    let median = Case::from_runs("", "s", r.seconds.clone()).median;
    let mut c = Case::from_runs(name, "s", r.seconds)
        .param("data", d.label)
        .param("ranks", p)
        .param("backend", "paraview")
        .param("size", format!("{}x{}", size.0, size.1))
        .param("reference_name", source)
        .param("tets_in", tets)
        .param("tets_per_s", tets / median)
        .param("array", scene.array.clone())
        .param("range", vec![scene.range.0, scene.range.1])
        .param(
            "unit_distance",
            r.unit_distance.unwrap_or(scene.unit_distance),
        )
        .param("mapper", r.mapper.unwrap_or_default())
        .param("warmup_s", r.warmup_s.unwrap_or(f64::NAN));
    if let Some(v) = crate::bench_paraview::version() {
        c = c.param("paraview", v);
    }
    match rgb_difference(&tessera_png(root, tag), &png) {
        Ok((mean, max)) => {
            c = c
                .param("last_frame_vs_tessera_mean", mean)
                .param("last_frame_vs_tessera_max", max);
        }
        Err(e) => c = c.param("last_frame_vs_tessera", format!("not compared: {e:#}")),
    }
    Ok(vec![c])
}

/// Put each measured ParaView frame time beside Tessera's frame time and tets/s of the same
/// data set, view and rank count (as `also` references, named by the ParaView case).
fn attach_paraview(out: &mut [Case]) {
    let pv: Vec<(String, f64, String)> = out
        .iter()
        .filter(|c| c.error.is_none() && c.name.ends_with(" ParaView frame"))
        .map(|c| {
            (
                c.name.trim_end_matches(" ParaView frame").to_string(),
                c.median,
                c.param_str("reference_name").unwrap_or(PV_HERE).to_string(),
            )
        })
        .collect();
    for (stem, pv_s, source) in pv {
        let tets = out
            .iter()
            .find(|c| c.name == format!("{stem} frame"))
            .and_then(|c| c.param_f64("tets_in"));
        for c in out.iter_mut() {
            if c.name == format!("{stem} frame") {
                *c = c.clone().with_also(pv_s, source.clone());
            } else if c.name == format!("{stem} frames/s") {
                *c = c.clone().with_also(1.0 / pv_s, source.clone());
            } else if let (true, Some(t)) = (c.name == format!("{stem} tets/s"), tets) {
                *c = c.clone().with_also(t / pv_s, source.clone());
            }
        }
    }
}

/// `WxH` as numbers.
fn parse_size(s: &str) -> Result<(u32, u32)> {
    let (w, h) = s.split_once('x').with_context(|| format!("size {s:?}"))?;
    Ok((w.parse()?, h.parse()?))
}

/// ParaView's frame of `d` on `p` ranks at one `size` tile, named beside Tessera's.
fn paraview_view_case(
    root: &Path,
    d: &DataSet,
    scene: &Result<crate::bench_paraview::Scene>,
    p: usize,
    (size, frames): (&str, usize),
    out: &mut Vec<Case>,
) {
    let name = format!("render {} {size} P={p} ParaView frame", d.label);
    attempt(out, "render", &name, || {
        let s = scene.as_ref().map_err(|e| anyhow::anyhow!("{e:#}"))?;
        let tag = render_tag(d, p);
        paraview_case(
            root,
            d,
            s,
            p,
            parse_size(size)?,
            frames,
            &tag,
            (&name, PV_HERE),
        )
    });
}

/// ParaView's frame of the 2×2 wall of `wall` tiles: the whole wall viewport as one view.
fn paraview_wall_case(
    root: &Path,
    d: &DataSet,
    scene: &Result<crate::bench_paraview::Scene>,
    (frames, wall): (usize, (u32, u32)),
    out: &mut Vec<Case>,
) {
    let whole = (2 * wall.0, 2 * wall.1);
    let name = format!(
        "render {} {} P={WALL_RANKS} ParaView frame",
        d.label,
        wall_view(wall)
    );
    let source = format!(
        "{PV_HERE}, the whole {}x{} wall viewport as one view (pvbatch drives no tiled wall)",
        whole.0, whole.1
    );
    attempt(out, "render", &name, || {
        let s = scene.as_ref().map_err(|e| anyhow::anyhow!("{e:#}"))?;
        paraview_case(
            root,
            d,
            s,
            WALL_RANKS,
            whole,
            frames,
            "wall",
            (&name, &source),
        )
    });
}

/// The ranks of the 2×2 wall case (display ranks 0..3).
const WALL_RANKS: usize = 4;

/// The view name of the 2×2 wall of `w × h` tiles.
fn wall_view((w, h): (u32, u32)) -> String {
    format!("wall 2x2 {w}x{h}")
}

/// The tag of the render launch of `d` on `p` ranks at one tile.
fn render_tag(d: &DataSet, p: usize) -> String {
    format!("{}-P{p}", d.label.replace(':', ""))
}

/// One `tessera render` launch; returns the stats with the warm-up frame dropped.
fn render_once(
    root: &Path,
    np: usize,
    d: &DataSet,
    view: &[String],
    frames: usize,
    tag: &str,
) -> Result<Stats> {
    let stats = root.join(format!("bench/tmp/render-{tag}.json"));
    // The last frame, written after the timed ones, for the comparison with ParaView's; a
    // stale one from an earlier run must not stand in for it.
    let png = tessera_png(root, tag);
    let out_dir = png.parent().context("frame path without a folder")?;
    let _ = std::fs::remove_dir_all(out_dir);
    let mut args = vec!["render".to_string()];
    args.extend(d.args());
    args.extend(view.iter().cloned());
    args.extend([
        "--frames".into(),
        frames.to_string(),
        "--stats".into(),
        stats.display().to_string(),
        "--out".into(),
        out_dir.display().to_string(),
    ]);
    let argv: Vec<&str> = args.iter().map(String::as_str).collect();
    tessera(root, np, &argv)?;
    let text = std::fs::read_to_string(&stats)
        .with_context(|| format!("tessera render wrote no {}", stats.display()))?;
    let mut s: Stats = serde_json::from_str(&text)
        .with_context(|| format!("{}: not tessera.stats/1", stats.display()))?;
    if s.schema != "tessera.stats/1" {
        bail!(
            "{}: schema {:?}, expected tessera.stats/1",
            stats.display(),
            s.schema
        );
    }
    if s.frames.len() != frames {
        bail!(
            "{}: {} frames, asked for {frames}",
            stats.display(),
            s.frames.len()
        );
    }
    s.frames.remove(0);
    Ok(s)
}

/// The native CPU backends `auto` chooses between on a node without a GPU.
const CPU_BACKENDS: [&str; 2] = ["cpu-pt", "cpu-ray"];

/// Frame time and tets/s of a launch with an explicitly chosen backend, named `stem …`.
fn backend_cases(stem: &str, s: &Stats) -> Vec<Case> {
    let frame_s: Vec<f64> = s.frames.iter().map(|f| f.frame_s).collect();
    let tets = s.tets_in as f64;
    let tag = |c: Case| {
        c.param("backend", s.backend.clone())
            .param("tets_in", s.tets_in)
            .kind("render_breakdown")
    };
    vec![
        tag(Case::from_runs(
            format!("{stem} frame"),
            "s",
            frame_s.clone(),
        )),
        tag(Case::from_runs(
            format!("{stem} tets/s"),
            "tets/s",
            frame_s.iter().map(|t| tets / t).collect(),
        )),
    ]
}

/// The cases of one render launch.
fn render_cases(label: &str, what: &str, p: usize, s: &Stats) -> Vec<Case> {
    let name = |q: &str| format!("render {label} {what} P={p} {q}");
    let col = |f: fn(&Frame) -> f64| s.frames.iter().map(f).collect::<Vec<f64>>();
    let tets = s.tets_in as f64;
    let tag = |c: Case| {
        c.param("data", label)
            .param("view", what)
            .param("ranks", p)
            .param("backend", s.backend.clone())
            .param("tets_in", s.tets_in)
            .param("tets_partitioned", s.tets_partitioned)
            .param("partition_s", s.partition_s)
    };
    let mut frame = tag(Case::from_runs(name("frame"), "s", col(|f| f.frame_s)));
    let mut rate = tag(Case::from_runs(
        name("tets/s"),
        "tets/s",
        col(|f| f.frame_s).iter().map(|t| tets / t).collect(),
    ));
    let fps = tag(Case::from_runs(
        name("frames/s"),
        "frames/s",
        col(|f| f.frame_s).iter().map(|t| 1.0 / t).collect(),
    ));
    if what == "800x800" {
        // ParaView's figures are for whole 800×800 frames.
        if let Some((pv_s, pv_tets)) = paraview_frame_s(label, p) {
            frame = frame.with_reference(pv_s, PV);
            rate = rate.with_reference(pv_tets / pv_s, PV);
        }
    }
    let breakdown = [
        ("render", col(|f| f.render_s), "s"),
        ("composite", col(|f| f.composite_s), "s"),
        ("bytes sent", col(|f| f.bytes_sent as f64), "bytes"),
    ]
    .into_iter()
    .map(|(q, runs, unit)| tag(Case::from_runs(name(q), unit, runs)).kind("render_breakdown"));
    let stages: Option<Vec<Timings>> = s.frames.iter().map(|f| f.timings).collect();
    let stages = stages.into_iter().flat_map(|t| {
        let col = |f: fn(&Timings) -> f64| t.iter().map(f).collect::<Vec<f64>>();
        [
            ("sort", col(|t| t.sort_s)),
            ("classify", col(|t| t.classify_s)),
            ("raster", col(|t| t.raster_s)),
            ("readback", col(|t| t.readback_s)),
        ]
    });
    let stages =
        stages.map(|(q, runs)| tag(Case::from_runs(name(q), "s", runs)).kind("render_breakdown"));
    [frame, rate, fps]
        .into_iter()
        .chain(breakdown)
        .chain(stages)
        .collect()
}

/// `raster_rate`'s report (the fields the suite shows).
#[derive(Deserialize)]
struct RateReport {
    tets: u64,
    threads: usize,
    simd: bool,
    full: BodyRun,
    trivial: BodyRun,
    skip: BodyRun,
    // None (JSON null) where a rate is not measurable: its time difference was lost in the
    // machine's noise (e.g. the trivial body's frame no slower than the skipped one).
    setup_tets_per_s: Option<f64>,
    fill_fragments_per_s: Option<f64>,
    raw_frame_s: Option<f64>,
    ratio_to_raw: Option<f64>,
}

#[derive(Deserialize)]
struct BodyRun {
    frame_s: f64,
    tets_drawn: u64,
    fragments: u64,
}

/// Runs the raw-rate binary `bin` with `args` and reads its JSON report from stdout.
fn run_report<T: serde::de::DeserializeOwned>(bin: &Path, args: &[String]) -> Result<T> {
    let out = std::process::Command::new(bin)
        .args(args)
        .output()
        .with_context(|| format!("cannot run {}", bin.display()))?;
    if !out.status.success() {
        bail!(
            "{} failed: {}",
            bin.display(),
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    serde_json::from_slice(&out.stdout)
        .with_context(|| format!("{}: unexpected output", bin.display()))
}

/// One backend's raw-rate cases, each named "raw BACKEND LABEL SIZE QUANTITY" and tagged by
/// `tag`: its three measured frames (real, fixed costs only, trivial body) and four derived
/// figures (quantity, unit, value), of which those lost in the machine's noise (None or not
/// finite) are left out with a line on stderr.
fn raw_cases(
    prefix: &str,
    tag: impl Fn(Case) -> Case,
    frames: [(&str, f64); 3],
    rates: [(&str, &str, Option<f64>); 4],
) -> Vec<Case> {
    let one =
        |q: &str, unit: &str, v: f64| tag(Case::from_runs(format!("{prefix} {q}"), unit, vec![v]));
    let mut cases: Vec<Case> = frames.iter().map(|&(q, v)| one(q, "s", v)).collect();
    for (q, unit, v) in rates {
        match v.filter(|v| v.is_finite()) {
            Some(v) => cases.push(one(q, unit, v)),
            None => eprintln!("bench: {prefix} {q}: not measurable in this run"),
        }
    }
    cases
}

/// The cpu-pt backend's raw rates on one process (all cores): its real frame, setup rate
/// (per-pixel body skipped) and fill rate (trivial body), in one run of `raster_rate`.
fn raw_rates(root: &Path, label: &str, size: &str, frames: usize) -> Result<Vec<Case>> {
    let bin = crate::bench::bin_dir(root).join("raster_rate");
    let args = [
        "--mesh",
        label,
        "--size",
        size,
        "--frames",
        &frames.to_string(),
    ];
    let r: RateReport = run_report(&bin, &args.map(String::from))?;
    let tag = |c: Case| {
        c.param("data", label)
            .param("view", size)
            .param("backend", "cpu-pt")
            .param("threads", r.threads)
            .param("simd", r.simd)
            .param("tets", r.tets)
            .param("tets_drawn", r.full.tets_drawn)
            .param("fragments", r.full.fragments)
            .param("trivial_fragments", r.trivial.fragments)
            .kind("render_breakdown")
    };
    Ok(raw_cases(
        &format!("raw cpu-pt {label} {size}"),
        tag,
        [
            ("real frame", r.full.frame_s),
            ("frame, body skipped", r.skip.frame_s),
            ("frame, trivial body", r.trivial.frame_s),
        ],
        [
            ("setup rate", "tets/s", r.setup_tets_per_s),
            ("fill rate", "fragments/s", r.fill_fragments_per_s),
            ("frame the raw rates predict", "s", r.raw_frame_s),
            ("real / raw", "ratio", r.ratio_to_raw),
        ],
    ))
}

/// `ray_rate --raw`'s report (`renderer::cpu_ray::rates::RateReport`, the fields shown).
#[derive(Deserialize)]
struct RayRateReport {
    tets: u64,
    threads: usize,
    simd: bool,
    full: RayBodyRun,
    trivial: RayBodyRun,
    skip: RayBodyRun,
    // None (JSON null) where not measurable in the machine's noise, as in `RateReport`.
    walk_steps_per_s: Option<f64>,
    full_steps_per_s: Option<f64>,
    raw_frame_s: Option<f64>,
    ratio_to_raw: Option<f64>,
}

#[derive(Deserialize)]
struct RayBodyRun {
    frame_s: f64,
    steps: u64,
    fragments: u64,
    entries: u64,
}

/// The cpu-ray backend's raw rates on one process (all cores), in one run of the renderer's
/// `ray_rate` example (built here unless `TESSERA_BENCH_BIN_DIR` names the binaries): its real
/// frame, the frame without a walk (per-frame setup) and with a trivial body (walk rate in
/// steps/s), the frame those predict and the ratio.
fn raw_ray_rates(root: &Path, label: &str, size: &str, frames: usize) -> Result<Vec<Case>> {
    let n = label
        .strip_prefix("synthetic:")
        .with_context(|| format!("raw cpu-ray rates need synthetic:N, not {label}"))?;
    if std::env::var_os("TESSERA_BENCH_BIN_DIR").is_none() {
        crate::run(std::process::Command::new("cargo").current_dir(root).args([
            "build",
            "--release",
            "--quiet",
            "-p",
            "renderer",
            "--example",
            "ray_rate",
        ]))?;
    }
    let bin = crate::bench::bin_dir(root).join("examples/ray_rate");
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let (frames, threads) = (frames.max(1).to_string(), threads.to_string());
    let args = [
        "--raw",
        "--mesh",
        n,
        "--size",
        size,
        "--frames",
        &frames,
        "--threads",
        &threads,
    ];
    let r: RayRateReport = run_report(&bin, &args.map(String::from))?;
    let tag = |c: Case| {
        c.param("data", label)
            .param("view", size)
            .param("backend", "cpu-ray")
            .param("threads", r.threads)
            .param("simd", r.simd)
            .param("tets", r.tets)
            .param("steps", r.full.steps)
            .param("fragments", r.full.fragments)
            .param("entries", r.full.entries)
            .param("trivial_steps", r.trivial.steps)
            .kind("render_breakdown")
    };
    Ok(raw_cases(
        &format!("raw cpu-ray {label} {size}"),
        tag,
        [
            ("real frame", r.full.frame_s),
            ("frame, no walk", r.skip.frame_s),
            ("frame, trivial body", r.trivial.frame_s),
        ],
        [
            ("walk rate", "steps/s", r.walk_steps_per_s),
            ("real walk rate", "steps/s", r.full_steps_per_s),
            ("frame the raw rates predict", "s", r.raw_frame_s),
            ("real / raw", "ratio", r.ratio_to_raw),
        ],
    ))
}

/// Write a 2×2 wall of `w × h` tiles (display ranks 0..3, so it needs 4 ranks or more).
fn wall_toml(root: &Path, w: u32, h: u32) -> Result<String> {
    let text = format!(
        "# 2x2 wall for the benchmark suite (written by cargo xtask bench).\n[wall]\ntile_size = [{w}, {h}]\nmullion = [0, 0]\n\n[grid]\ncolumns = 2\nrows = 2\n"
    );
    let path = root.join(format!("bench/tmp/wall-2x2-{w}x{h}.toml"));
    std::fs::write(&path, text).with_context(|| format!("{}", path.display()))?;
    Ok(path.display().to_string())
}

/// Rendering rate per data set and rank count, one 800×800 tile and a 2×2 wall of 960×540.
pub fn render(root: &Path, quick: bool, out: &mut Vec<Case>) {
    let (labels, size, frames, wall): (&[&'static str], &str, usize, (u32, u32)) = if quick {
        (&["synthetic:8"], "128x128", 3, (96, 54))
    } else {
        (
            &["synthetic:60", "synthetic:100", "blunt-fin", "heated-disk"],
            "800x800",
            6,
            (960, 540),
        )
    };
    let ranks: &[usize] = if quick { &[1, 2] } else { &[1, 2, 4] };
    // ParaView side by side (never in --quick: its frames take minutes), each of its cases
    // right after Tessera's of the same view and ranks, so that the machine's drift over the
    // section (10-15% within an hour seen here) stays out of their ratio.
    let paraview = !quick && crate::bench_paraview::side_by_side();
    for &label in labels {
        let d = data_set(root, label);
        let scene = paraview.then(|| crate::bench_paraview::scene(root, &d));
        for &p in ranks {
            let name = format!("render {label} {size} P={p}");
            let mut picked = None;
            attempt(out, "render", &name, || {
                let view = vec!["--size".into(), size.to_string()];
                let s = render_once(root, p, &d, &view, frames, &render_tag(&d, p))?;
                picked = Some(s.backend.clone());
                Ok(render_cases(label, size, p, &s))
            });
            // The native CPU backend `auto` did not pick, beside it on the synthetic meshes.
            let other = picked
                .as_deref()
                .and_then(|b| CPU_BACKENDS.iter().find(|c| **c != b));
            if let (true, Some(&other)) = (label.starts_with("synthetic:"), other) {
                let name = format!("render {label} {size} P={p} {other}");
                attempt(out, "render_breakdown", &name, || {
                    let view = vec![
                        "--size".into(),
                        size.to_string(),
                        "--backend".into(),
                        other.to_string(),
                    ];
                    let tag = format!("{}-{other}", render_tag(&d, p));
                    let s = render_once(root, p, &d, &view, frames, &tag)?;
                    Ok(backend_cases(&name, &s))
                });
            }
            if let Some(scene) = &scene {
                paraview_view_case(root, &d, scene, p, (size, frames), out);
            }
        }
    }
    let label = labels[0];
    let d = data_set(root, label);
    let what = wall_view(wall);
    let name = format!("render {label} {what} P={WALL_RANKS}");
    attempt(out, "render", &name, || {
        let view = vec!["--wall".into(), wall_toml(root, wall.0, wall.1)?];
        let s = render_once(root, WALL_RANKS, &d, &view, frames, "wall")?;
        Ok(render_cases(label, &what, WALL_RANKS, &s))
    });
    if paraview {
        let scene = crate::bench_paraview::scene(root, &d);
        paraview_wall_case(root, &d, &scene, (frames, wall), out);
        attach_paraview(out);
    }
    for &label in labels.iter().filter(|l| l.starts_with("synthetic:")) {
        let name = format!("raw cpu-pt {label} {size}");
        attempt(out, "render_breakdown", &name, || {
            raw_rates(root, label, size, frames / 2)
        });
        let name = format!("raw cpu-ray {label} {size}");
        attempt(out, "render_breakdown", &name, || {
            raw_ray_rates(root, label, size, frames / 2)
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn case(name: &str, median: f64) -> Case {
        Case::from_runs(name, "s", vec![median])
    }

    #[test]
    fn paraview_frames_are_set_beside_the_same_view_and_ranks() {
        let stem = "render m 800x800 P=2";
        let mut out = vec![
            case(&format!("{stem} frame"), 0.5).param("tets_in", 1.0e6),
            case(&format!("{stem} tets/s"), 2.0e6),
            case(&format!("{stem} frames/s"), 2.0),
            case("render m 800x800 P=4 frame", 0.4),
            case(&format!("{stem} ParaView frame"), 2.0).param("reference_name", "R"),
        ];
        attach_paraview(&mut out);
        let also = |i: usize| {
            out[i]
                .also
                .iter()
                .map(|r| (r.value, r.source.clone()))
                .collect::<Vec<_>>()
        };
        assert_eq!(also(0), vec![(2.0, "R".to_string())]);
        assert_eq!(also(1), vec![(5.0e5, "R".to_string())]);
        assert_eq!(also(2), vec![(0.5, "R".to_string())]);
        assert!(also(3).is_empty());
        assert!(also(4).is_empty());
    }

    #[test]
    fn frames_are_compared_on_rgb_only() {
        use renderer::imagecmp::Rgba8Image;
        let dir = std::env::temp_dir().join(format!("xtask-rgb-{}", std::process::id()));
        let (a, b) = (dir.join("a.png"), dir.join("b.png"));
        let img = |data: Vec<u8>| Rgba8Image {
            width: 2,
            height: 1,
            data,
        };
        img(vec![10, 20, 30, 0, 1, 2, 3, 255])
            .write_png(&a)
            .unwrap();
        img(vec![13, 20, 25, 255, 1, 2, 3, 255])
            .write_png(&b)
            .unwrap();
        // Channel differences 3, 0, 5 and 0, 0, 0; the alpha channels are left out.
        let (mean, max) = rgb_difference(&a, &b).unwrap();
        assert_eq!((mean, max), (8.0 / 6.0, 5));
        img(vec![0; 8]).write_png(&a).unwrap();
        Rgba8Image {
            width: 1,
            height: 2,
            data: vec![0; 8],
        }
        .write_png(&b)
        .unwrap();
        assert!(rgb_difference(&a, &b).is_err());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
