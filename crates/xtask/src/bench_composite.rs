//! The compositing cases: time and bytes per frame for each ordered strategy, rank count,
//! image size, active share and lz4 off or on, from `composite_bench` under mpirun, beside the
//! byte bounds and a time bound from the memory-copy bandwidth of all ranks measured in the
//! same launch (`compositor::bench::time_bound_s`: the blend traffic plus one copy of every
//! byte that must leave its rank).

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
    lz4: bool,
    runs_s: Vec<f64>,
    blend_s: f64,
    compress_s: f64,
    bytes_sent: u64,
    all_but_one: f64,
    bswap_collect: f64,
    copy_all_bytes_per_s: f64,
    time_bound_s: f64,
    /// Time in the communicator (transfers and waiting), slowest rank.
    #[serde(default)]
    comm_s: f64,
    /// One message between two ranks, bytes received per second.
    #[serde(default)]
    transfer_bytes_per_s: f64,
    /// Single-core kernel rates (read plus write bytes per second), beside a copy.
    #[serde(default)]
    kernel_bytes_per_s: Kernels,
}

/// `compositor::kernels::KernelRates` as the bench prints it.
#[derive(Deserialize, Default)]
struct Kernels {
    copy: f64,
    blend: f64,
    input: f64,
    encode: f64,
    write_final: f64,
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
            "0,1".to_string(),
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
fn cases(l: &Line) -> Vec<Case> {
    // lz4 cases are separate series ("radixk+lz4") in tables and plots.
    let strategy = format!("{}{}", l.strategy, if l.lz4 { "+lz4" } else { "" });
    let what = format!(
        "composite {strategy} P={} {}x{} active={}%",
        l.p,
        l.w,
        l.h,
        (l.share * 100.0).round()
    );
    let tag = |c: Case| {
        c.param("strategy", strategy.clone())
            .param("lz4", l.lz4)
            .param("ranks", l.p)
            .param("size", format!("{}x{}", l.w, l.h))
            .param("share", l.share)
            .param("blend_s", l.blend_s)
            .param("compress_s", l.compress_s)
            .param("copy_all_bytes_per_s", l.copy_all_bytes_per_s)
            .param("comm_s", l.comm_s)
            .param("transfer_bytes_per_s", l.transfer_bytes_per_s)
            .param("kernel_copy_bytes_per_s", l.kernel_bytes_per_s.copy)
            .param("kernel_blend_bytes_per_s", l.kernel_bytes_per_s.blend)
            .param("kernel_input_bytes_per_s", l.kernel_bytes_per_s.input)
            .param("kernel_encode_bytes_per_s", l.kernel_bytes_per_s.encode)
            .param("kernel_final_bytes_per_s", l.kernel_bytes_per_s.write_final)
    };
    let time = tag(Case::from_runs(
        format!("{what} time"),
        "s",
        l.runs_s.clone(),
    ))
    .with_reference(
        l.time_bound_s,
        "memory traffic bound 5(P-1)Nb*share/(copy B/s of all ranks at once)",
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
/// 10%, 50% and 100% active, lz4 off and on.
pub fn composite(root: &Path, quick: bool, out: &mut Vec<Case>) {
    let (ranks, sizes, shares, frames): (&[usize], &[(usize, usize)], &str, usize) = if quick {
        (&[2], &[(64, 64)], "0.5,1", 3)
    } else {
        (&[2, 4, 8, 16], &[(800, 800), (1920, 1080)], "0.1,0.5,1", 6)
    };
    for &p in ranks {
        for &(w, h) in sizes {
            let name = format!("composite P={p} {w}x{h}");
            attempt(out, "composite", &name, || {
                let lines = launch(root, p, w, h, shares, frames)?;
                if lines.is_empty() {
                    bail!("composite_bench printed no results");
                }
                Ok(lines.iter().flat_map(cases).collect())
            });
        }
    }
}
