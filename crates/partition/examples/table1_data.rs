//! Table 1 rows for a mesh read from a file (or `synthetic:N`), both cut rules, beside the
//! paper's figures when a row name is given, with the growth per kd-tree level.
//!
//! `cargo run --release -p partition --example table1_data -- MESH [--q Q] [--row NAME]`
//! where NAME is a row of `../shared/paper-table-1.csv` (heated-disk, blunt-fin, ...).

use comm::threads;
use partition::{table_row, CutRule};
use std::path::PathBuf;

fn paper_row(name: &str) -> Option<Vec<f64>> {
    let text = std::fs::read_to_string("../shared/paper-table-1.csv").ok()?;
    let line = text.lines().find(|l| l.split(',').next() == Some(name))?;
    Some(
        line.split(',')
            .skip(1)
            .map(|v| v.trim().parse().unwrap_or(f64::NAN))
            .collect(),
    )
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let path = args
        .first()
        .ok_or("usage: table1_data MESH [--q Q] [--row NAME]")?;
    let flag = |f: &str| {
        args.iter()
            .position(|a| a == f)
            .and_then(|i| args.get(i + 1))
            .cloned()
    };
    let src = mesh::read::MeshSource::parse(path, flag("--q").map(PathBuf::from))?;
    let mesh = mesh::read::read(&src)?.mesh;
    let paper = flag("--row").and_then(|r| paper_row(&r));
    let regions = [1, 2, 4, 8, 16, 32, 64];
    for rule in [CutRule::Median, CutRule::FewestCrossings] {
        let mut rows = threads::run(1, |c| table_row(c, &mesh, &regions, rule));
        let rows = rows
            .pop()
            .ok_or("no result")?
            .map_err(|_| "the partition panicked")??;
        println!("{rule:?}: regions tets ratio growth/level straddling max/mean seconds");
        let mut prev: Option<u64> = None;
        for (i, row) in rows.iter().enumerate() {
            let growth = prev.map_or(0.0, |p| (row.tets as f64 / p as f64 - 1.0) * 100.0);
            prev = Some(row.tets);
            let ratio = paper
                .as_ref()
                .and_then(|p| p.get(i))
                .map_or(f64::NAN, |&p| row.tets as f64 / p);
            let s = row.seconds;
            println!(
                "{:4} {:>10} {:7.4} {:6.2}% {:8.5} {:6.3} {:.3}",
                row.regions,
                row.tets,
                ratio,
                growth,
                row.straddling_fraction,
                row.max_over_mean,
                s.centroids + s.select + s.clip + s.exchange
            );
        }
    }
    Ok(())
}
