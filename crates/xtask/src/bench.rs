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

/// An f64 that may be JSON null (NaN or infinity when written).
fn nan_f64<'de, D: serde::Deserializer<'de>>(d: D) -> std::result::Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// A list of f64 that may hold JSON nulls.
fn nan_seq<'de, D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Vec<f64>, D::Error> {
    let v = Vec::<Option<f64>>::deserialize(d)?;
    Ok(v.into_iter().map(|x| x.unwrap_or(f64::NAN)).collect())
}

/// One measured figure with its spread.
#[derive(Serialize, Deserialize, Clone)]
pub struct Case {
    /// What was measured, e.g. "render synthetic:60 800x800 P=2".
    pub name: String,
    /// The quantity and its unit, e.g. "frame_s" or "tets".
    pub unit: String,
    /// Figures that are not numbers (a failed case's NaN) are written as JSON null and read
    /// back as NaN.
    #[serde(deserialize_with = "nan_seq")]
    pub runs: Vec<f64>,
    #[serde(deserialize_with = "nan_f64")]
    pub median: f64,
    #[serde(deserialize_with = "nan_f64")]
    pub min: f64,
    #[serde(deserialize_with = "nan_f64")]
    pub max: f64,
    /// A reference figure to set beside it (paper, ParaView, a bound), with where it is from.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reference: Option<Reference>,
    /// Further figures to compare with (e.g. a second bound).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub also: Vec<Reference>,
    /// The suite's section: "baseline", "table1", "partition_time", "render", "composite", "read".
    #[serde(default)]
    pub kind: String,
    /// The case's parameters (data set, ranks, regions, ...), for plots and tables.
    #[serde(default, skip_serializing_if = "serde_json::Map::is_empty")]
    pub params: serde_json::Map<String, serde_json::Value>,
    /// Why the case has no figures: its command failed (full suite only; `--quick` stops).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

/// A figure to compare with.
#[derive(Serialize, Deserialize, Clone)]
pub struct Reference {
    pub value: f64,
    pub source: String,
}

/// The median of `sorted` (ascending): the middle value, or the mean of the two middle ones;
/// NaN for none.
fn median_of_sorted(sorted: &[f64]) -> f64 {
    let n = sorted.len();
    if n == 0 {
        f64::NAN
    } else if n % 2 == 1 {
        sorted[n / 2]
    } else {
        0.5 * (sorted[n / 2 - 1] + sorted[n / 2])
    }
}

/// The median of `runs`, as a case reports it.
pub fn median(runs: &[f64]) -> f64 {
    let mut sorted = runs.to_vec();
    sorted.sort_by(f64::total_cmp);
    median_of_sorted(&sorted)
}

impl Case {
    /// A case from timed runs (warm-up already discarded by the caller).
    pub fn from_runs(name: impl Into<String>, unit: impl Into<String>, mut runs: Vec<f64>) -> Case {
        let mut sorted = runs.clone();
        sorted.sort_by(f64::total_cmp);
        let median = median_of_sorted(&sorted);
        runs.shrink_to_fit();
        Case {
            name: name.into(),
            unit: unit.into(),
            median,
            min: sorted.first().copied().unwrap_or(f64::NAN),
            max: sorted.last().copied().unwrap_or(f64::NAN),
            runs,
            reference: None,
            also: Vec::new(),
            kind: String::new(),
            params: serde_json::Map::new(),
            error: None,
        }
    }

    /// A case whose measurement failed with `error`.
    pub fn failed(name: impl Into<String>, unit: impl Into<String>, error: String) -> Case {
        Case {
            error: Some(error),
            ..Case::from_runs(name, unit, Vec::new())
        }
    }

    /// Put the case in section `kind`.
    pub fn kind(mut self, kind: &str) -> Case {
        self.kind = kind.into();
        self
    }

    /// Set parameter `key`.
    pub fn param(mut self, key: &str, value: impl Into<serde_json::Value>) -> Case {
        self.params.insert(key.into(), value.into());
        self
    }

    /// The string parameter `key`, if set.
    pub fn param_str(&self, key: &str) -> Option<&str> {
        self.params.get(key).and_then(|v| v.as_str())
    }

    /// The numeric parameter `key`, if set.
    pub fn param_f64(&self, key: &str) -> Option<f64> {
        self.params.get(key).and_then(|v| v.as_f64())
    }

    /// Add a further figure to compare with.
    pub fn with_also(mut self, value: f64, source: impl Into<String>) -> Case {
        self.also.push(Reference {
            value,
            source: source.into(),
        });
        self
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

/// Where the binaries the suite launches are: `$TESSERA_BENCH_BIN_DIR` if set (to bench
/// another build; nothing is built then), else `target/release`.
pub fn bin_dir(root: &Path) -> PathBuf {
    std::env::var_os("TESSERA_BENCH_BIN_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| root.join("target/release"))
}

/// Run `tessera ARGS` (release build) under mpirun on `np` ranks; returns stdout.
pub fn tessera(root: &Path, np: usize, args: &[&str]) -> Result<String> {
    let bin = bin_dir(root).join("tessera");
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
            stderr_gist(&out.stderr)
        );
    }
    Ok(String::from_utf8_lossy(&out.stdout).into_owned())
}

/// The most of a failure's message that BENCHMARKS.md shows in a table cell.
const ERROR_CELL_MAX: usize = 300;

/// A failure's message for a table cell: terminal colour codes removed, whitespace runs as one
/// space, `|` as `/`, cut to [`ERROR_CELL_MAX`] characters (the whole message stays in the
/// results file).
fn error_cell(e: &str) -> String {
    let mut plain = String::with_capacity(e.len());
    let mut chars = e.chars().peekable();
    while let Some(c) = chars.next() {
        if c == '\u{1b}' && chars.peek() == Some(&'[') {
            // CSI: parameters up to a final byte in @..~.
            chars.next();
            for f in chars.by_ref() {
                if ('@'..='~').contains(&f) {
                    break;
                }
            }
            continue;
        }
        plain.push(if c == '|' { '/' } else { c });
    }
    let plain = plain.split_whitespace().collect::<Vec<_>>().join(" ");
    match plain.char_indices().nth(ERROR_CELL_MAX) {
        Some((at, _)) => format!("{}…", &plain[..at]),
        None => plain,
    }
}

/// A failed command's stderr without mpirun's boxed boilerplate.
pub fn stderr_gist(stderr: &[u8]) -> String {
    let text = String::from_utf8_lossy(stderr);
    let lines: Vec<&str> = text
        .lines()
        .take_while(|l| !l.starts_with("-----"))
        .filter(|l| !l.trim().is_empty())
        .collect();
    lines.join("\n")
}

/// Build the release binaries the suite launches.
fn build_release() -> Result<()> {
    crate::run(Command::new("cargo").args([
        "build",
        "--release",
        "--quiet",
        "-p",
        "tools",
        "-p",
        "tests",
        "--bin",
        "tessera",
        "--bin",
        "composite_bench",
        "--bin",
        "read_rate",
        "--bin",
        "raster_rate",
    ]))
}

/// Run the whole suite (or its quick variant), write the results and regenerate BENCHMARKS.md.
/// `--quick` fails when any case failed; the full suite records failures and goes on.
/// A non-empty `only` runs just those section kinds and writes bench/tmp/only-KINDS.json instead;
/// `merge` then puts them into bench/results/full.json in place of the old ones.
pub fn run_suite(root: &Path, quick: bool, only: &[String], merge: bool) -> Result<()> {
    for k in only {
        if !crate::bench_cases::KINDS.contains(&k.as_str()) {
            bail!(
                "--only {k}: no such section (one of {})",
                crate::bench_cases::KINDS.join(", ")
            );
        }
    }
    if std::env::var_os("TESSERA_BENCH_BIN_DIR").is_none() {
        build_release()?;
    }
    let started_unix = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    let t0 = Instant::now();
    let memcpy = memcpy_case(quick)?.kind("baseline");
    let mut cases = vec![memcpy.clone()];
    cases.extend(crate::bench_cases::all(root, quick, memcpy.median, only)?);
    let partial = !only.is_empty();
    // Partial runs are named by their sections, so two of them at once do not clobber.
    let suite = match (partial, quick) {
        (true, _) => format!("only-{}", only.join("-")),
        (false, true) => "quick".to_string(),
        (false, false) => "full".to_string(),
    };
    let plots = if partial {
        root.join(format!("bench/tmp/{suite}-plots"))
    } else if quick {
        root.join("bench/tmp/quick-plots")
    } else {
        root.join("bench/plots")
    };
    let plotted = crate::plots::draw_all(root, &cases, &plots);
    let result = SuiteResult {
        schema: SCHEMA.into(),
        suite: suite.clone(),
        quick,
        machine: machine(),
        started_unix,
        cases,
    };
    let dir = root.join(if partial {
        "bench/tmp"
    } else {
        "bench/results"
    });
    std::fs::create_dir_all(&dir)?;
    let path = dir.join(format!("{suite}.json"));
    write_whole(&path, serde_json::to_string_pretty(&result)?.as_bytes())?;
    if merge && !quick {
        merge_into_full(root, &result.cases)?;
        crate::plots::draw_all(root, &load_full(root)?.cases, &root.join("bench/plots"))?;
    }
    if !quick && (!partial || merge) {
        write_markdown(root)?;
    }
    let failed: Vec<&Case> = result.cases.iter().filter(|c| c.error.is_some()).collect();
    eprintln!(
        "bench: {} cases ({} failed) in {:.0} s -> {}",
        result.cases.len(),
        failed.len(),
        t0.elapsed().as_secs_f64(),
        path.display()
    );
    if let Err(e) = plotted {
        if quick {
            return Err(e.context("drawing the plots"));
        }
        eprintln!("bench: plots: {e:#}");
    }
    if quick && !failed.is_empty() {
        let list: Vec<String> = failed
            .iter()
            .map(|c| format!("{}: {}", c.name, c.error.as_deref().unwrap_or("")))
            .collect();
        bail!(
            "{} benchmark case(s) failed:\n{}",
            failed.len(),
            list.join("\n")
        );
    }
    Ok(())
}

/// The sections of BENCHMARKS.md: kind, title, what it shows, plots.
const SECTIONS: [(&str, &str, &str, &[&str]); 9] = [
    ("baseline", "Baselines", "Measured in the same run; other figures are divided by these.", &[]),
    ("table1", "Table 1: tets after kd-tree splitting", "Tets summed over regions for each region count and cut rule, beside the paper's Table 1; ratio = Tessera / paper.", &["table1.png"]),
    ("partition_time", "Partition time (Figure 10)", "Centroids to clipped, exchanged pieces, P ranks cutting P regions; reference: ParaView 5.11 RedistributeDataSet with split cells on this machine; ratio below 1 is faster.", &["partition_time.png"]),
    ("render", "Rendering rate (Figures 11 and 12)", "Whole frames after a warm-up frame, the camera turning; reference: ParaView 5.11 projected tetrahedra on llvmpipe on this machine; for tets/s a ratio above 1 is faster.", &["render_rate.png"]),
    ("render_breakdown", "Renderer breakdown", "Per-frame render (slowest rank) and composite times and bytes sent, from `tessera render --stats`.", &[]),
    ("accuracy", "Accuracy against the CPU reference", "800x800 RGBA8 images of the default backend against `--backend reference` (one ray per pixel, integrated to convergence), per data set and transfer function; goal: PSNR at least 40 dB and max channel error at most 8/255. The `ParaView P=1` and `P=3` rows are ParaView 5.11's projected tetrahedra (pvbatch, on 1 and 3 ranks) of each look without an isosurface: the same transfer function (as a ParaView preset JSON) and unit distance, through the reference's own camera (saved by `tessera render --save-camera` as a `.pvcc`, loaded by ParaView's reader), against the same reference, RGB over black; diff PNGs in `bench/tmp/accuracy/`.", &[]),
    ("composite", "Compositing", "`composite_bench` under mpirun, over mode, RGBA32F; bytes beside (P-1)(1+1/P)Nb (and (P-1)Nb) times the active share; time beside the memory-traffic bound 5(P-1)Nb*share / (copy bandwidth of all ranks copying at once): the blend traffic 3(P-1)Nb plus one copy of the (P-1)Nb bytes that must leave their ranks; `+lz4` series on noisy (rendered-like) images, where lz4 never pays on one host.", &["composite.png"]),
    ("display", "Interactive display", "`tessera display` under Xvfb on a 2x2 wall of 640x360 tiles, 4 ranks, a scripted drag with level of detail on; goals: at least 10 frames/s while interacting, and full quality within 0.5 s of the release (measured).", &[]),
    ("read", "Reading", "The reader in process (`read_rate`: parse + tetrahedralize, no process start), MB/s of file and tets/s; each MB/s beside the memory copy and flate2's zlib decompression, both measured in this run.", &[]),
];

/// The full suite's committed results.
fn load_full(root: &Path) -> Result<SuiteResult> {
    let path: PathBuf = root.join("bench/results/full.json");
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("cannot read {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{}: not a {SCHEMA} file", path.display()))
}

/// Merges finished partial results (`--merge-file`) into bench/results/full.json, each in
/// turn as `--merge` would, then regenerates BENCHMARKS.md and the plots.
pub fn merge_files(root: &Path, files: &[PathBuf]) -> Result<()> {
    for f in files {
        let text =
            std::fs::read_to_string(f).with_context(|| format!("cannot read {}", f.display()))?;
        let r: SuiteResult = serde_json::from_str(&text)
            .with_context(|| format!("{}: not a {SCHEMA} file", f.display()))?;
        if r.quick {
            bail!("{}: a --quick run; only full runs are merged", f.display());
        }
        merge_into_full(root, &r.cases)?;
        eprintln!("bench: merged {} cases from {}", r.cases.len(), f.display());
    }
    crate::plots::draw_all(root, &load_full(root)?.cases, &root.join("bench/plots"))?;
    write_markdown(root)
}

/// Replace, in bench/results/full.json, every case of the kinds in `fresh` (but the baseline)
/// by the fresh ones.
fn merge_into_full(root: &Path, fresh: &[Case]) -> Result<()> {
    let mut full = load_full(root)?;
    let fresh: Vec<&Case> = fresh.iter().filter(|c| c.kind != "baseline").collect();
    let kinds: Vec<&str> = fresh.iter().map(|c| c.kind.as_str()).collect();
    full.cases.retain(|c| !kinds.contains(&c.kind.as_str()));
    full.cases.extend(fresh.into_iter().cloned());
    let path = root.join("bench/results/full.json");
    write_whole(&path, serde_json::to_string_pretty(&full)?.as_bytes())?;
    Ok(())
}

/// Write `bytes` to `path` through a temporary file beside it and a rename, so that a reader
/// at the same time (another merge) or an interrupted run never finds a partly written file.
fn write_whole(path: &Path, bytes: &[u8]) -> Result<()> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".part");
    let tmp = PathBuf::from(tmp);
    std::fs::write(&tmp, bytes).with_context(|| format!("cannot write {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("cannot replace {}", path.display()))
}

/// Regenerate BENCHMARKS.md from the full suite's results.
fn write_markdown(root: &Path) -> Result<()> {
    let r = load_full(root)?;
    let mut md = String::new();
    md.push_str("# Benchmarks\n\nGenerated by `cargo xtask bench` from `bench/results/full.json`; do not edit by hand.\n\n");
    md.push_str(&format!(
        "Machine: {} cores, {:.1} GiB, {}. Each figure: median of the timed runs after a warm-up, with min and max.\n\n",
        r.machine.cores, r.machine.memory_gib, r.machine.cpu
    ));
    for (kind, title, about, plots) in SECTIONS {
        let cases: Vec<&Case> = r.cases.iter().filter(|c| c.kind == kind).collect();
        if cases.is_empty() {
            continue;
        }
        md.push_str(&format!("## {title}\n\n{about}\n\n"));
        for p in plots {
            md.push_str(&format!("![{p}](bench/plots/{p})\n\n"));
        }
        if kind == "table1" {
            md.push_str(&table1_grid(&cases));
        }
        md.push_str("| case | unit | median | min | max | runs | reference | ratio |\n|---|---|---|---|---|---|---|---|\n");
        for c in cases {
            if let Some(e) = &c.error {
                md.push_str(&format!(
                    "| {} | | error: {} | | | | | |\n",
                    c.name,
                    error_cell(e)
                ));
                continue;
            }
            let refs: Vec<&Reference> = c.reference.iter().chain(&c.also).collect();
            let rf: Vec<String> = refs
                .iter()
                .map(|rf| format!("{} ({})", fmt(rf.value), rf.source))
                .collect();
            let ratio: Vec<String> = refs
                .iter()
                .map(|rf| format!("{:.2}", c.median / rf.value))
                .collect();
            md.push_str(&format!(
                "| {} | {} | {} | {} | {} | {} | {} | {} |\n",
                c.name,
                c.unit,
                fmt(c.median),
                fmt(c.min),
                fmt(c.max),
                c.runs.len(),
                rf.join("; "),
                ratio.join("; ")
            ));
        }
        md.push('\n');
    }
    write_whole(&root.join("BENCHMARKS.md"), md.as_bytes())?;
    Ok(())
}

/// Table 1 as the paper lays it out: one row per data set and cut rule, "tets (ratio)" cells.
fn table1_grid(cases: &[&Case]) -> String {
    let mut rows: Vec<(String, Vec<(i64, String)>)> = Vec::new();
    for c in cases.iter().filter(|c| c.error.is_none()) {
        let (Some(d), Some(cut), Some(n)) = (
            c.param_str("data"),
            c.param_str("cut"),
            c.param_f64("regions"),
        ) else {
            continue;
        };
        let key = format!("{d} ({cut})");
        let cell = match &c.reference {
            Some(rf) => format!("{} ({:.3})", fmt(c.median), c.median / rf.value),
            None => fmt(c.median),
        };
        match rows.iter_mut().find(|r| r.0 == key) {
            Some(r) => r.1.push((n as i64, cell)),
            None => rows.push((key, vec![(n as i64, cell)])),
        }
    }
    let mut cols: Vec<i64> = rows.iter().flat_map(|r| r.1.iter().map(|c| c.0)).collect();
    cols.sort_unstable();
    cols.dedup();
    let mut md = format!(
        "| data set (cut) | {} |\n|---|{}\n",
        cols.iter()
            .map(|n| n.to_string())
            .collect::<Vec<_>>()
            .join(" | "),
        "---|".repeat(cols.len())
    );
    for (key, cells) in rows {
        let line: Vec<String> = cols
            .iter()
            .map(|n| {
                cells
                    .iter()
                    .find(|c| c.0 == *n)
                    .map(|c| c.1.clone())
                    .unwrap_or_default()
            })
            .collect();
        md.push_str(&format!("| {key} | {} |\n", line.join(" | ")));
    }
    md.push('\n');
    md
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

#[cfg(test)]
mod tests {
    #[test]
    fn error_cells_are_plain_short_and_one_line() {
        let e = "\u{1b}[31m( 3.1s) [pvbatch.0 ] ERR| a\n\nb \u{1b}[0m|c";
        assert_eq!(super::error_cell(e), "( 3.1s) [pvbatch.0 ] ERR/ a b /c");
        let long = "x".repeat(1000);
        let cell = super::error_cell(&long);
        assert_eq!(cell.chars().count(), super::ERROR_CELL_MAX + 1);
        assert!(cell.ends_with('…'));
    }

    use super::*;

    /// A failed case's NaN figures are written as null and read back as NaN (a merged run with
    /// a failed case must not make full.json unreadable).
    #[test]
    fn null_figures_read_back_as_nan() {
        let mut c = Case::from_runs("x", "s", vec![1.0, f64::NAN]);
        c.median = f64::NAN;
        let text = serde_json::to_string(&c).unwrap();
        assert!(text.contains("null"), "{text}");
        let back: Case = serde_json::from_str(&text).unwrap();
        assert!(back.median.is_nan() && back.runs[1].is_nan());
        assert_eq!(back.runs[0], 1.0);
        assert_eq!(back.name, "x");
    }
}
