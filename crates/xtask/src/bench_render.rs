//! The rendering cases: frames/s and tets/s per data set and rank count at one tile, and on a
//! 2×2 wall, with ParaView's figures as references; and the per-frame breakdown.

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
    let mut args = vec!["render".to_string()];
    args.extend(d.args());
    args.extend(view.iter().cloned());
    args.extend([
        "--frames".into(),
        frames.to_string(),
        "--stats".into(),
        stats.display().to_string(),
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
    [frame, rate, fps].into_iter().chain(breakdown).collect()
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
    for &label in labels {
        let d = data_set(root, label);
        for &p in ranks {
            let name = format!("render {label} {size} P={p}");
            attempt(out, "render", &name, || {
                let view = vec!["--size".into(), size.to_string()];
                let s = render_once(
                    root,
                    p,
                    &d,
                    &view,
                    frames,
                    &format!("{}-P{p}", d.label.replace(':', "")),
                )?;
                Ok(render_cases(label, size, p, &s))
            });
        }
    }
    let label = labels[0];
    let d = data_set(root, label);
    let wp = 4;
    let what = format!("wall 2x2 {}x{}", wall.0, wall.1);
    let name = format!("render {label} {what} P={wp}");
    attempt(out, "render", &name, || {
        let view = vec!["--wall".into(), wall_toml(root, wall.0, wall.1)?];
        let s = render_once(root, wp, &d, &view, frames, "wall")?;
        Ok(render_cases(label, &what, wp, &s))
    });
}
