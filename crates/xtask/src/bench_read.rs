//! The reading cases: `tessera info` on generated .vtu files (raw and zlib) and on the real
//! files, in MB/s of file read, beside a memory copy and flate2's decompression rate, both
//! measured in this run.

use crate::bench::{tessera, time_runs, Case};
use crate::bench_cases::{attempt, data_set, DataSet};
use anyhow::{Context, Result};
use std::io::{Read, Write};
use std::path::Path;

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

/// Time `tessera info` on `d`; MB/s of the files read.
fn read_rate(root: &Path, name: &str, d: &DataSet, runs: usize) -> Result<Case> {
    let bytes: u64 = d
        .files()
        .iter()
        .map(|f| std::fs::metadata(f).map(|m| m.len()))
        .sum::<std::io::Result<u64>>()
        .with_context(|| format!("{name}: cannot stat its files"))?;
    let mut args = vec!["info".to_string()];
    args.extend(d.args());
    let argv: Vec<&str> = args.iter().map(String::as_str).collect();
    let secs = time_runs(runs, || tessera(root, 1, &argv).map(drop))?;
    Ok(Case::from_runs(
        format!("read {name}"),
        "MB/s",
        secs.iter().map(|s| bytes as f64 / s / 1e6).collect(),
    )
    .param("bytes", bytes))
}

/// Reading speed: synthetic .vtu raw and zlib, then the real files.
pub fn read(root: &Path, quick: bool, memcpy_gbs: f64, out: &mut Vec<Case>) {
    let (synthetic, runs) = if quick {
        ("synthetic:8", 2)
    } else {
        ("synthetic:100", 5)
    };
    let tmp = root.join("bench/tmp");
    let copy = (memcpy_gbs * 1000.0, "memory copy (this run)");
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
            let mut c = read_rate(root, &name, &d, runs)?.with_reference(copy.0, copy.1);
            if let (Some(v), "zlib") = (flate, comp) {
                c = c.with_also(v, "flate2 decompression (this run)");
            }
            cases.push(c);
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
            Ok(vec![
                read_rate(root, &name, &d, runs)?.with_reference(copy.0, copy.1)
            ])
        });
    }
}
