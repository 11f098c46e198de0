//! Table 1 of the paper for the synthetic data set (`mesh::synthetic`, N³ hexes × 5 tets, or with
//! a JITTER argument this crate's jittered grid with that jitter), split into 1, 2, 4, … 64
//! regions on one process, beside the paper's figures.
//!
//! `cargo run --release -p partition --example table1 -- [N] [median|fewest-crossings] [JITTER]`
//! (defaults 100, median). The paper's row is for N = 100.
//!
//! `... --example table1 -- N RULE --ranks P` instead times the whole distributed
//! [`partition`] on P thread ranks, each starting with a z-slab of `synthetic:N`.

use comm::threads;
use partition::fixtures::jittered_grid;
use partition::{partition, table_row, CutRule, PartitionOptions};
use std::time::Instant;

/// The paper's Table 1 row "synthetic", for 1, 2, 4, …, 64 regions.
const PAPER: [u64; 7] = [
    5000000, 5250564, 5509581, 5771703, 6298454, 6860217, 7454184,
];

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let n: usize = args.first().map_or(Ok(100), |a| a.parse())?;
    let rule: CutRule = args.get(1).map_or(Ok(CutRule::Median), |a| a.parse())?;
    if args.get(2).map(String::as_str) == Some("--ranks") {
        let p: usize = args.get(3).map_or(Ok(2), |a| a.parse())?;
        return time_partition(n, rule, p);
    }
    let jitter: Option<f64> = args.get(2).map(|a| a.parse()).transpose()?;
    let t = Instant::now();
    let mesh = match jitter {
        Some(j) => jittered_grid([n; 3], j, 1),
        None => mesh::synthetic::synthetic(n),
    };
    println!(
        "synthetic {n}^3, jitter {jitter:?}, {} tets, generated in {:.2} s, rule {rule:?}",
        mesh.tets.len(),
        t.elapsed().as_secs_f64()
    );
    let regions = [1, 2, 4, 8, 16, 32, 64];
    let mut rows = threads::run(1, |c| table_row(c, &mesh, &regions, rule));
    let rows = rows
        .pop()
        .ok_or("no result")?
        .map_err(|_| "the partition panicked")??;
    println!("regions        tets   paper  ratio  growth/level  straddling  max/mean  centroids  select    clip  exchange (s)");
    let mut prev: Option<u64> = None;
    for (row, paper) in rows.iter().zip(PAPER) {
        let growth = prev.map_or(0.0, |p| (row.tets as f64 / p as f64 - 1.0) * 100.0);
        prev = Some(row.tets);
        let ratio = if n == 100 {
            row.tets as f64 / paper as f64
        } else {
            f64::NAN
        };
        let s = row.seconds;
        println!(
            "{:7} {:>11} {:>7.0}k {:6.3} {:12.1}% {:10.4} {:9.3} {:10.3} {:7.3} {:7.3} {:9.3}",
            row.regions,
            row.tets,
            paper as f64 / 1000.0,
            ratio,
            growth,
            row.straddling_fraction,
            row.max_over_mean,
            s.centroids,
            s.select,
            s.clip,
            s.exchange
        );
    }
    Ok(())
}

/// Times [`partition`] of `synthetic:n` on `p` thread ranks (median of three runs).
fn time_partition(n: usize, rule: CutRule, p: usize) -> Result<(), Box<dyn std::error::Error>> {
    let mut walls = Vec::new();
    for _ in 0..3 {
        let results = threads::run(p, |c| {
            let share = mesh::synthetic::synthetic_share(n, c.rank(), p);
            let t = Instant::now();
            let out = partition(c, share, Default::default(), &PartitionOptions { rule });
            out.map(|o| (t.elapsed().as_secs_f64(), o.stats))
        });
        let mut wall: f64 = 0.0;
        for r in results {
            let (s, stats) = r.map_err(|_| "a rank panicked")??;
            wall = wall.max(s);
            if walls.is_empty() {
                println!(
                    "rank: cells assigned {}, tets out {}, phases {:?}",
                    stats.cells_assigned, stats.tets_out, stats.seconds
                );
            }
        }
        walls.push(wall);
    }
    walls.sort_by(f64::total_cmp);
    println!(
        "partition of synthetic:{n} ({} tets) on {p} thread ranks: median {:.3} s of {walls:?}",
        5 * n * n * n,
        walls[1]
    );
    Ok(())
}
