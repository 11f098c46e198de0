//! The reading cases: the reader itself (`read_rate`, in process: parsing plus
//! tetrahedralization, no process start) on generated synthetic .vtu files (raw and zlib) and
//! on the real files, in MB/s of file read and in tets/s, beside a memory copy and flate2's
//! decompression rate (measured on the raw file), both in this run. Where `read_rate` is not
//! built, `tessera info` is timed instead (process start, read and info together) and the
//! case says so in its `timed` parameter.

use crate::bench::{bin_dir, tessera, time_runs, Case};
use crate::bench_cases::{attempt, data_set, DataSet};
use anyhow::{bail, Context, Result};
use serde::Deserialize;
use std::io::{Read, Write};
use std::path::Path;
use std::process::Command;

/// flate2's zlib decompression rate on `data`, in MB/s of compressed input.
fn flate2_mbs(data: &[u8], runs: usize) -> Result<Case> {
    let mut enc = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::default());
    enc.write_all(data)?;
    let z = enc.finish()?;
    let mut buf = Vec::with_capacity(data.len());
    let secs = time_runs(runs, || {
        buf.clear();
        flate2::read::ZlibDecoder::new(z.as_slice()).read_to_end(&mut buf)?;
        std::hint::black_box(&buf);
        Ok(())
    })?;
    Ok(Case::from_runs(
        format!("flate2 zlib decompression ({} MB in)", z.len() / 1_000_000),
        "MB/s",
        secs.iter().map(|s| z.len() as f64 / s / 1e6).collect(),
    ))
}

/// One timed read of `read_rate`'s report.
#[derive(Deserialize)]
struct Times {
    parse_s: f64,
    tetra_s: f64,
}

/// `read_rate`'s report (`tessera.read_rate/1`).
#[derive(Deserialize)]
struct Report {
    tets: u64,
    runs: Vec<Times>,
}

/// Seconds per read (file to tets) and the tet count, from `read_rate` in process, or from
/// timing `tessera info` where `read_rate` is not built; the flag says which.
fn reader_seconds(root: &Path, d: &DataSet, runs: usize) -> Result<(Vec<f64>, u64, bool)> {
    let bin = bin_dir(root).join("read_rate");
    if bin.is_file() {
        let out = Command::new(&bin)
            .args(d.args())
            .args(["--runs", &runs.to_string()])
            .output()
            .with_context(|| format!("cannot start {}", bin.display()))?;
        if !out.status.success() {
            bail!(
                "read_rate {} failed: {}",
                d.mesh,
                crate::bench::stderr_gist(&out.stderr)
            );
        }
        let r: Report = serde_json::from_slice(&out.stdout).context("read_rate's report")?;
        let secs = r.runs.iter().map(|t| t.parse_s + t.tetra_s).collect();
        return Ok((secs, r.tets, true));
    }
    let mut args = vec!["info".to_string(), "--json".to_string()];
    args.extend(d.args());
    let argv: Vec<&str> = args.iter().map(String::as_str).collect();
    let mut tets = 0;
    let secs = time_runs(runs, || {
        let out = tessera(root, 1, &argv)?;
        let v: serde_json::Value = serde_json::from_str(&out).context("tessera info --json")?;
        tets = v["tets"].as_u64().unwrap_or(0);
        Ok(())
    })?;
    Ok((secs, tets, false))
}

/// MB/s and tets/s of reading `d`: two cases, MB/s beside the memory copy `copy` and flate2's
/// decompression `flate` (MB/s, this run).
fn read_rate(
    root: &Path,
    name: &str,
    d: &DataSet,
    runs: usize,
    (copy, flate): (f64, Option<f64>),
) -> Result<Vec<Case>> {
    let bytes: u64 = d
        .files()
        .iter()
        .map(|f| std::fs::metadata(f).map(|m| m.len()))
        .sum::<std::io::Result<u64>>()
        .with_context(|| format!("{name}: cannot stat its files"))?;
    let (secs, tets, in_process) = reader_seconds(root, d, runs)?;
    let timed = if in_process {
        "reader in process (parse + tetrahedralize)"
    } else {
        "tessera info, process start included"
    };
    let mbs = Case::from_runs(
        format!("read {name}"),
        "MB/s",
        secs.iter().map(|s| bytes as f64 / s / 1e6).collect(),
    )
    .with_reference(copy, "memory copy (this run)")
    .param("bytes", bytes)
    .param("tets", tets)
    .param("timed", timed);
    let mbs = match flate {
        Some(v) => mbs.with_also(v, "flate2 decompression (this run)"),
        None => mbs,
    };
    let tps = Case::from_runs(
        format!("read {name} tets/s"),
        "tets/s",
        secs.iter().map(|s| tets as f64 / s).collect(),
    )
    .param("bytes", bytes)
    .param("tets", tets)
    .param("timed", timed);
    Ok(vec![mbs, tps])
}

/// Reading speed: synthetic .vtu raw and zlib, then the real files.
pub fn read(root: &Path, quick: bool, memcpy_gbs: f64, out: &mut Vec<Case>) {
    let (synthetic, runs) = if quick {
        ("synthetic:8", 2)
    } else {
        ("synthetic:100", 5)
    };
    let tmp = root.join("bench/tmp");
    let copy = memcpy_gbs * 1000.0;
    let mut flate: Option<f64> = None;
    for (enc, comp) in [("raw", "none"), ("raw", "zlib")] {
        let file = tmp.join(format!("{}-{enc}-{comp}.vtu", synthetic.replace(':', "")));
        let name = format!("{synthetic} .vtu {enc} {comp}");
        attempt(out, "read", &name, || {
            let path = file.display().to_string();
            tessera(
                root,
                1,
                &[
                    "generate",
                    synthetic,
                    "--out",
                    &path,
                    "--encoding",
                    enc,
                    "--compress",
                    comp,
                ],
            )?;
            let d = DataSet {
                label: "generated",
                paper_row: None,
                mesh: path,
                q: None,
            };
            let mut cases = Vec::new();
            if comp == "none" {
                let raw = std::fs::read(&file).with_context(|| format!("{}", file.display()))?;
                let cap = raw.len().min(256 << 20);
                let f = flate2_mbs(&raw[..cap], runs)?.kind("read");
                flate = Some(f.median);
                cases.push(f);
            }
            cases.extend(read_rate(root, &name, &d, runs, (copy, flate))?);
            Ok(cases)
        });
    }
    let labels: &[&'static str] = if quick {
        &["heated-disk"]
    } else {
        &["heated-disk", "blunt-fin", "oxygen-post"]
    };
    for &label in labels {
        let d = data_set(root, label);
        let name = label.to_string();
        attempt(out, "read", &name, || {
            read_rate(root, &name, &d, runs, (copy, flate))
        });
    }
}
