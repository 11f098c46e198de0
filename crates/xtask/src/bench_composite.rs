//! The compositing cases: time and bytes per frame for each ordered strategy, rank count,
//! image size and active share, from `composite_bench` under mpirun, beside the byte bounds
//! and a time bound from the memory-copy bandwidth measured in the same launch.

use crate::bench::Case;
use crate::bench_cases::attempt;
use anyhow::{bail, Context, Result};
use serde::Deserialize;
use std::path::Path;

/// One line of `composite_bench`.
#[derive(Deserialize)]
struct Line {
    strategy: String,
    p: usize,
    w: usize,
    h: usize,
    share: f64,
    runs_s: Vec<f64>,
    bytes_sent: u64,
    all_but_one: f64,
    bswap_collect: f64,
    copy_bytes_per_s: f64,
}

fn launch(
    root: &Path,
    p: usize,
    w: usize,
    h: usize,
    shares: &str,
    frames: usize,
) -> Result<Vec<Line>> {
    let bin = crate::bench::bin_dir(root).join("composite_bench");
    let out = crate::mpirun(p)
        .arg(&bin)
        .args([
            w.to_string(),
            h.to_string(),
            shares.to_string(),
            frames.to_string(),
        ])
        .output()
        .with_context(|| format!("cannot start {}", bin.display()))?;
    if !out.status.success() {
        bail!(
            "composite_bench {w} {h} {shares} {frames} on {p} ranks failed: {}",
            crate::bench::stderr_gist(&out.stderr)
        );
    }
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter(|l| l.starts_with('{'))
        .map(|l| {
            serde_json::from_str(l).with_context(|| format!("composite_bench: bad line {l:?}"))
        })
        .collect()
}

/// The cases of one line: composite time and bytes sent.
fn cases(l: &Line, cores: usize) -> Vec<Case> {
    let what = format!(
        "composite {} P={} {}x{} active={}%",
        l.strategy,
        l.p,
        l.w,
        l.h,
        (l.share * 100.0).round()
    );
    let tag = |c: Case| {
        c.param("strategy", l.strategy.clone())
            .param("ranks", l.p)
            .param("size", format!("{}x{}", l.w, l.h))
            .param("share", l.share)
    };
    // Blending (P−1) dense images into one: read two, write one per pixel, i.e. about the
    // traffic of copying 2·(P−1)·N·b bytes, on all cores at the measured copy bandwidth.
    let dense = l.all_but_one * l.share;
    let time_bound = 2.0 * dense / (l.copy_bytes_per_s * cores.min(l.p) as f64);
    let time = tag(Case::from_runs(
        format!("{what} time"),
        "s",
        l.runs_s.clone(),
    ))
    .with_reference(
        time_bound,
        "memory bandwidth bound 2(P-1)Nb*share/(copy B/s*cores)",
    );
    let bytes = tag(Case::from_runs(
        format!("{what} bytes"),
        "bytes",
        vec![l.bytes_sent as f64],
    ))
    .with_reference(l.bswap_collect * l.share, "(P-1)(1+1/P)Nb*share")
    .with_also(l.all_but_one * l.share, "(P-1)Nb*share");
    vec![time, bytes]
}

/// Compositing per strategy for P = 2, 4, 8 (oversubscribed here), 800×800 and 1920×1080,
/// 10%, 50% and 100% active.
pub fn composite(root: &Path, quick: bool, out: &mut Vec<Case>) {
    let cores = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    let (ranks, sizes, shares, frames): (&[usize], &[(usize, usize)], &str, usize) = if quick {
        (&[2], &[(64, 64)], "0.5,1", 3)
    } else {
        (&[2, 4, 8], &[(800, 800), (1920, 1080)], "0.1,0.5,1", 6)
    };
    for &p in ranks {
        for &(w, h) in sizes {
            let name = format!("composite P={p} {w}x{h}");
            attempt(out, "composite", &name, || {
                let lines = launch(root, p, w, h, shares, frames)?;
                if lines.is_empty() {
                    bail!("composite_bench printed no results");
                }
                Ok(lines.iter().flat_map(|l| cases(l, cores)).collect())
            });
        }
    }
}
