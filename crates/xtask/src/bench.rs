//! The benchmark suite: runs fixed cases, writes `bench/results/<suite>.json` and regenerates
//! `BENCHMARKS.md` from every results file.
//!
//! Every figure is the median of at least 5 timed runs after a warm-up run, with min and max.
//! Ratios are taken against baselines measured in the same run (a memory copy, and per case
//! whatever the case names), never against figures from another run.

use anyhow::{bail, Context, Result};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

/// The schema tag of a results file.
pub const SCHEMA: &str = "tessera.bench/1";

/// One results file: a suite's cases, measured on one machine in one run.
#[derive(Serialize, Deserialize)]
pub struct SuiteResult {
    pub schema: String,
    pub suite: String,
    pub quick: bool,
    pub machine: Machine,
    /// Seconds since the Unix epoch when the run started.
    pub started_unix: u64,
    pub cases: Vec<Case>,
}

/// The machine a suite ran on.
#[derive(Serialize, Deserialize)]
pub struct Machine {
    pub cores: usize,
    pub memory_gib: f64,
    pub cpu: String,
}

/// One measured figure with its spread.
#[derive(Serialize, Deserialize, Clone)]
pub struct Case {
    /// What was measured, e.g. "render synthetic:60 800x800 P=2".
    pub name: String,
    /// The quantity and its unit, e.g. "frame_s" or "tets".
    pub unit: String,
    pub runs: Vec<f64>,
    pub median: f64,
    pub min: f64,
    pub max: f64,
    /// A reference figure to set beside it (paper, ParaView, a bound), with where it is from.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reference: Option<Reference>,
}

/// A figure to compare with.
#[derive(Serialize, Deserialize, Clone)]
pub struct Reference {
    pub value: f64,
    pub source: String,
}

impl Case {
    /// A case from timed runs (warm-up already discarded by the caller).
    pub fn from_runs(name: impl Into<String>, unit: impl Into<String>, mut runs: Vec<f64>) -> Case {
        let mut sorted = runs.clone();
        sorted.sort_by(f64::total_cmp);
        let median = if sorted.is_empty() {
            f64::NAN
        } else if sorted.len() % 2 == 1 {
            sorted[sorted.len() / 2]
        } else {
            0.5 * (sorted[sorted.len() / 2 - 1] + sorted[sorted.len() / 2])
        };
        runs.shrink_to_fit();
        Case {
            name: name.into(),
            unit: unit.into(),
            median,
            min: sorted.first().copied().unwrap_or(f64::NAN),
            max: sorted.last().copied().unwrap_or(f64::NAN),
            runs,
            reference: None,
        }
    }

    pub fn with_reference(mut self, value: f64, source: impl Into<String>) -> Case {
        self.reference = Some(Reference {
            value,
            source: source.into(),
        });
        self
    }
}

fn machine() -> Machine {
    let cpuinfo = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    let cpu = cpuinfo
        .lines()
        .find_map(|l| {
            l.strip_prefix("model name")
                .and_then(|r| r.split(':').nth(1))
        })
        .unwrap_or("unknown")
        .trim()
        .to_string();
    let meminfo = std::fs::read_to_string("/proc/meminfo").unwrap_or_default();
    let kib: f64 = meminfo
        .lines()
        .find_map(|l| l.strip_prefix("MemTotal:"))
        .and_then(|r| r.split_whitespace().next())
        .and_then(|v| v.parse().ok())
        .unwrap_or(0.0);
    Machine {
        cores: std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1),
        memory_gib: kib / (1024.0 * 1024.0),
        cpu,
    }
}

/// Time `f` once as a warm-up, then `n` times; returns seconds per run.
pub fn time_runs(n: usize, mut f: impl FnMut() -> Result<()>) -> Result<Vec<f64>> {
    f()?;
    let mut out = Vec::with_capacity(n);
    for _ in 0..n {
        let t = Instant::now();
        f()?;
        out.push(t.elapsed().as_secs_f64());
    }
    Ok(out)
}

/// Memory bandwidth of a plain copy, GB/s: the baseline the reading and blending figures
/// are divided by.
fn memcpy_case(quick: bool) -> Result<Case> {
    let n = if quick { 32 << 20 } else { 256 << 20 };
    let src = vec![1u8; n];
    let mut dst = vec![0u8; n];
    let runs = time_runs(5, || {
        dst.copy_from_slice(&src);
        std::hint::black_box(&mut dst);
        Ok(())
    })?;
    Ok(Case::from_runs(
        "memory copy",
        "GB/s",
        runs.iter().map(|s| n as f64 / s / 1e9).collect(),
    ))
}

/// Run `tessera ARGS` (release build) under mpirun on `np` ranks; returns stdout.
pub fn tessera(root: &Path, np: usize, args: &[&str]) -> Result<String> {
    let bin = root.join("target/release/tessera");
    let mut cmd = if np == 1 {
        Command::new(&bin)
    } else {
        crate::mpirun(np)
    };
    if np != 1 {
        cmd.arg(&bin);
    }
    let out = cmd
        .args(args)
        .output()
        .with_context(|| format!("cannot start {}", bin.display()))?;
    if !out.status.success() {
        bail!(
            "tessera {} on {np} ranks failed: {}",
            args.join(" "),
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    Ok(String::from_utf8_lossy(&out.stdout).into_owned())
}

/// Run the whole suite (or its quick variant), write the results and regenerate BENCHMARKS.md.
pub fn run_suite(root: &Path, quick: bool) -> Result<()> {
    let started_unix = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    let mut cases = vec![memcpy_case(quick)?];
    cases.extend(crate::bench_cases::all(root, quick)?);
    let suite = if quick { "quick" } else { "full" };
    let result = SuiteResult {
        schema: SCHEMA.into(),
        suite: suite.into(),
        quick,
        machine: machine(),
        started_unix,
        cases,
    };
    let dir = root.join("bench/results");
    std::fs::create_dir_all(&dir)?;
    let path = dir.join(format!("{suite}.json"));
    std::fs::write(&path, serde_json::to_string_pretty(&result)?)?;
    if !quick {
        write_markdown(root)?;
    }
    eprintln!("bench: {} cases -> {}", result.cases.len(), path.display());
    Ok(())
}

/// Regenerate BENCHMARKS.md from the full suite's results.
fn write_markdown(root: &Path) -> Result<()> {
    let path: PathBuf = root.join("bench/results/full.json");
    let r: SuiteResult = serde_json::from_str(&std::fs::read_to_string(&path)?)
        .with_context(|| format!("{}: not a {SCHEMA} file", path.display()))?;
    let mut md = String::new();
    md.push_str("# Benchmarks\n\nGenerated by `cargo xtask bench` from `bench/results/full.json`; do not edit by hand.\n\n");
    md.push_str(&format!(
        "Machine: {} cores, {:.1} GiB, {}. Each figure: median of the timed runs after a warm-up, with min and max.\n\n",
        r.machine.cores, r.machine.memory_gib, r.machine.cpu
    ));
    md.push_str("| case | unit | median | min | max | runs | reference | ratio |\n|---|---|---|---|---|---|---|---|\n");
    for c in &r.cases {
        let (rf, ratio) = match &c.reference {
            Some(rf) => (
                format!("{} ({})", fmt(rf.value), rf.source),
                format!("{:.2}", c.median / rf.value),
            ),
            None => ("".into(), "".into()),
        };
        md.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} |\n",
            c.name,
            c.unit,
            fmt(c.median),
            fmt(c.min),
            fmt(c.max),
            c.runs.len(),
            rf,
            ratio
        ));
    }
    std::fs::write(root.join("BENCHMARKS.md"), md)?;
    Ok(())
}

fn fmt(v: f64) -> String {
    if v.abs() >= 1000.0 {
        format!("{v:.0}")
    } else if v.abs() >= 1.0 {
        format!("{v:.3}")
    } else {
        format!("{v:.4}")
    }
}
