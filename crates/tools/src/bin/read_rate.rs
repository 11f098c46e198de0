//! `read_rate MESH [--q FILE] [--runs N]`: times the mesh reader itself, in this process, for
//! the benchmark suite's reading cases: one warm-up read, then N timed reads (default 5), each
//! split into parsing (file to cells), tetrahedralization and the `info` summary. Prints one
//! JSON document (`tessera.read_rate/1`) with the input's size in bytes and every run.

use anyhow::{bail, Context, Result};
use mesh::read::{read_share_timed, MeshSource, ReadTimes};
use serde::Serialize;
use std::path::PathBuf;

#[derive(Serialize)]
struct Report {
    schema: &'static str,
    mesh: String,
    format: mesh::read::Format,
    /// Bytes of the files read (the mesh file and the `--q` file; 0 for `synthetic:N`).
    bytes: u64,
    points: u64,
    tets: u64,
    /// Threads of the rayon pool the reader ran on.
    threads: usize,
    warmup: ReadTimes,
    runs: Vec<ReadTimes>,
}

struct Args {
    mesh: String,
    q: Option<PathBuf>,
    runs: usize,
}

fn args() -> Result<Args> {
    let mut it = std::env::args().skip(1);
    let (mut mesh, mut q, mut runs) = (None, None, 5usize);
    while let Some(a) = it.next() {
        match a.as_str() {
            "--q" => q = Some(PathBuf::from(it.next().context("--q needs a file")?)),
            "--runs" => {
                runs = it
                    .next()
                    .and_then(|n| n.parse().ok())
                    .filter(|&n| n >= 1)
                    .context("--runs needs a count of at least 1")?
            }
            _ if a.starts_with("--") => bail!("unknown option {a}"),
            _ if mesh.is_none() => mesh = Some(a),
            _ => bail!("one MESH only (got {a})"),
        }
    }
    let mesh = mesh.context("usage: read_rate MESH [--q FILE] [--runs N]")?;
    Ok(Args { mesh, q, runs })
}

fn main() -> Result<()> {
    let a = args()?;
    let src = MeshSource::parse(&a.mesh, a.q.clone())?;
    let bytes = match &src {
        MeshSource::Synthetic(_) => 0,
        MeshSource::File { path, q, .. } => std::iter::once(path)
            .chain(q.as_ref())
            .map(|f| std::fs::metadata(f).map(|m| m.len()))
            .sum::<std::io::Result<u64>>()
            .with_context(|| format!("{}: cannot stat", a.mesh))?,
    };
    let (loaded, warmup) = read_share_timed(&src, 0, 1)?;
    let info = loaded.info;
    drop(loaded.mesh);
    let mut runs = Vec::with_capacity(a.runs);
    for _ in 0..a.runs {
        let (l, t) = read_share_timed(&src, 0, 1)?;
        if l.info.tets != info.tets {
            bail!("{}: tet count changed between reads", a.mesh);
        }
        runs.push(t);
    }
    let report = Report {
        schema: "tessera.read_rate/1",
        mesh: a.mesh,
        format: info.format,
        bytes,
        points: info.points,
        tets: info.tets,
        threads: rayon::current_num_threads(),
        warmup,
        runs,
    };
    println!("{}", serde_json::to_string_pretty(&report)?);
    Ok(())
}
