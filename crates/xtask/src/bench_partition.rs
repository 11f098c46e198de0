//! The partition cases: the paper's Table 1 (tets after splitting per region count, both cut
//! rules, beside the paper's figures) and partition time per data set and rank count.

use crate::bench::{tessera, Case};
use crate::bench_cases::{attempt, data_set, DataSet};
use anyhow::{bail, Context, Result};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::Path;

/// `tessera.partition/1`.
#[derive(Deserialize)]
struct Report {
    schema: String,
    rows: Vec<Row>,
}

#[derive(Deserialize)]
struct Row {
    regions: usize,
    tets: u64,
    straddling_fraction: f64,
    max_over_mean: f64,
    seconds: Seconds,
}

#[derive(Deserialize)]
struct Seconds {
    centroids: f64,
    select: f64,
    clip: f64,
    exchange: f64,
}

impl Seconds {
    fn total(&self) -> f64 {
        self.centroids + self.select + self.clip + self.exchange
    }
}

/// The cut rules, as `--cut` names them.
pub const CUTS: [&str; 2] = ["median", "fewest-crossings"];

/// The region counts of Table 1.
pub const REGIONS: [usize; 7] = [1, 2, 4, 8, 16, 32, 64];

/// Parse the JSON document in `stdout` (anything before its first `{` is ignored).
pub fn json_doc<T: serde::de::DeserializeOwned>(stdout: &str, what: &str) -> Result<T> {
    let at = stdout
        .find('{')
        .with_context(|| format!("{what}: no JSON in the output: {stdout:?}"))?;
    serde_json::from_str(&stdout[at..]).with_context(|| format!("{what}: unexpected JSON"))
}

fn partition(
    root: &Path,
    np: usize,
    d: &DataSet,
    regions: &[usize],
    cut: &str,
) -> Result<Vec<Row>> {
    let list = regions
        .iter()
        .map(|r| r.to_string())
        .collect::<Vec<_>>()
        .join(",");
    let mut args = vec!["partition".to_string()];
    args.extend(d.args());
    args.extend([
        "--regions".into(),
        list,
        "--cut".into(),
        cut.into(),
        "--json".into(),
    ]);
    let argv: Vec<&str> = args.iter().map(String::as_str).collect();
    let r: Report = json_doc(&tessera(root, np, &argv)?, "tessera partition")?;
    if r.schema != "tessera.partition/1" {
        bail!(
            "tessera partition: schema {:?}, expected tessera.partition/1",
            r.schema
        );
    }
    if r.rows.len() != regions.len() {
        bail!(
            "tessera partition: {} rows for {} region counts",
            r.rows.len(),
            regions.len()
        );
    }
    Ok(r.rows)
}

/// The paper's Table 1, by row name and region count.
pub fn paper_table(root: &Path) -> Result<BTreeMap<String, BTreeMap<usize, f64>>> {
    let path = root.join("../shared/paper-table-1.csv");
    let text = std::fs::read_to_string(&path).with_context(|| format!("{}", path.display()))?;
    let mut lines = text
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty());
    let header: Vec<usize> = lines
        .next()
        .with_context(|| format!("{}: no header", path.display()))?
        .split(',')
        .skip(1)
        .map(|h| h.trim().parse())
        .collect::<Result<_, _>>()
        .with_context(|| format!("{}: line 1: bad region count", path.display()))?;
    let mut out = BTreeMap::new();
    for (i, line) in lines.enumerate() {
        let mut f = line.split(',');
        let name = f.next().unwrap_or_default().trim().to_string();
        let mut row = BTreeMap::new();
        for (&regions, v) in header.iter().zip(f) {
            if !v.trim().is_empty() {
                let v: f64 = v.trim().parse().with_context(|| {
                    format!("{}: data line {}: bad value {v:?}", path.display(), i + 1)
                })?;
                row.insert(regions, v);
            }
        }
        out.insert(name, row);
    }
    Ok(out)
}

/// Table 1 cells: one case per data set, cut rule and region count, the paper's figure beside.
pub fn table1(root: &Path, quick: bool, out: &mut Vec<Case>) {
    let paper = paper_table(root).unwrap_or_default();
    let (labels, regions): (&[&'static str], &[usize]) = if quick {
        (&["heated-disk"], &[1, 2, 4])
    } else {
        (
            &["heated-disk", "blunt-fin", "oxygen-post", "synthetic:100"],
            &REGIONS,
        )
    };
    for &label in labels {
        let d = data_set(root, label);
        for cut in CUTS {
            let name = format!("table1 {label} cut={cut}");
            attempt(out, "table1", &name, || {
                let rows = partition(root, 1, &d, regions, cut)?;
                Ok(rows
                    .iter()
                    .map(|r| {
                        let c = Case::from_runs(
                            format!("table1 {label} cut={cut} regions={}", r.regions),
                            "tets",
                            vec![r.tets as f64],
                        )
                        .param("data", label)
                        .param("cut", cut)
                        .param("regions", r.regions)
                        .param("straddling_fraction", r.straddling_fraction)
                        .param("max_over_mean", r.max_over_mean);
                        let reference = d
                            .paper_row
                            .and_then(|row| paper.get(row))
                            .and_then(|row| row.get(&r.regions));
                        match reference {
                            Some(&v) => c.with_reference(v, "paper Table 1"),
                            None => c,
                        }
                    })
                    .collect())
            });
        }
    }
}

/// ParaView 5.11's RedistributeDataSet with "Split cells" on this machine (issue 4), seconds.
fn paraview_partition_s(label: &str, ranks: usize) -> Option<f64> {
    match (label, ranks) {
        ("synthetic:60", 2) => Some(2.3),
        ("synthetic:60", 4) => Some(2.5),
        ("synthetic:100", 2) => Some(10.3),
        ("synthetic:100", 4) => Some(11.8),
        _ => None,
    }
}

/// The rank counts of the partition-time cases.
const RANKS: [usize; 3] = [1, 2, 4];

/// What the ParaView partitions measured in this run are called as a reference.
const PV_HERE: &str = "ParaView RedistributeDataSet measured in this run";

/// The name of ParaView's partition case beside Tessera's case `stem`.
fn paraview_name(stem: &str) -> String {
    format!("{stem} ParaView RedistributeDataSet")
}

/// ParaView's RedistributeDataSet (split cells, P pieces) of `label` on `p` ranks, named
/// `name`. Its data set goes in the parameter `mesh`, not `data`: the partition plot draws
/// every case with `data` and `ranks` as Tessera's.
fn paraview_case(
    root: &Path,
    label: &'static str,
    p: usize,
    runs: usize,
    name: &str,
) -> Result<Vec<Case>> {
    let d = data_set(root, label);
    let Some(r) = crate::bench_paraview::partition(root, &d, p, runs)? else {
        bail!("pvbatch vanished during the run");
    };
    let mut c = Case::from_runs(name, "s", r.seconds)
        .param("mesh", label)
        .param("ranks", p)
        .param("backend", "paraview")
        .param("boundary_mode", "Split cells");
    if let Some(n) = r.cells_in {
        c = c.param("cells_in", n);
    }
    if let Some(n) = r.cells_out {
        c = c.param("cells_out", n);
    }
    if let Some(v) = crate::bench_paraview::version() {
        c = c.param("paraview", v);
    }
    Ok(vec![c])
}

/// Put each measured ParaView partition beside Tessera's case of the same data set and rank
/// count (an `also` reference; the quoted figures stay the reference).
fn attach_paraview(out: &mut [Case]) {
    let pv: Vec<(String, f64, Option<f64>)> = out
        .iter()
        .filter(|c| c.error.is_none() && c.param_str("backend") == Some("paraview"))
        .map(|c| (c.name.clone(), c.median, c.param_f64("cells_out")))
        .collect();
    for c in out.iter_mut() {
        let name = paraview_name(&c.name);
        if let Some((_, s, cells)) = pv.iter().find(|(n, _, _)| *n == name) {
            let mut x = c.clone().with_also(*s, PV_HERE);
            if let Some(n) = cells {
                x = x.param("paraview_tets", *n);
            }
            *c = x;
        }
    }
}

/// Partition time (centroids to clipped, exchanged pieces) for P = 1, 2, 4 ranks cutting P
/// regions: one launch per P, the partition repeated (the first a warm-up). Where ParaView is
/// installed (and not in `--quick`, nor with `TESSERA_BENCH_PARAVIEW=0`) its RedistributeDataSet
/// of the same data set on the same ranks is measured too and set beside.
pub fn partition_time(root: &Path, quick: bool, out: &mut Vec<Case>) {
    let (labels, runs): (&[&'static str], usize) = if quick {
        (&["synthetic:8"], 2)
    } else {
        (
            &[
                "heated-disk",
                "blunt-fin",
                "oxygen-post",
                "synthetic:60",
                "synthetic:100",
            ],
            5,
        )
    };
    for &label in labels {
        let d = data_set(root, label);
        for p in RANKS {
            let name = format!("partition {label} P={p}");
            attempt(out, "partition_time", &name, || {
                let rows = partition(root, p, &d, &vec![p; runs + 1], "median")?;
                let secs = rows[1..].iter().map(|r| r.seconds.total()).collect();
                let c = Case::from_runs(name.clone(), "s", secs)
                    .param("data", label)
                    .param("ranks", p)
                    .param("tets", rows[0].tets);
                Ok(vec![match paraview_partition_s(label, p) {
                    Some(v) => c.with_reference(v, "ParaView 5.11 RedistributeDataSet (issue 4)"),
                    None => c,
                }])
            });
        }
    }
    if quick || !crate::bench_paraview::side_by_side() {
        return;
    }
    for &label in labels {
        for p in RANKS {
            let name = paraview_name(&format!("partition {label} P={p}"));
            attempt(out, "partition_time", &name, || {
                paraview_case(root, label, p, runs, &name)
            });
        }
    }
    attach_paraview(out);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paraview_partitions_are_set_beside_the_same_data_and_ranks() {
        let t = |name: &str, s: f64| Case::from_runs(name, "s", vec![s]);
        let mut out = vec![
            t("partition m P=2", 0.25).with_reference(2.3, "quoted"),
            t("partition m P=4", 0.5),
            t(&paraview_name("partition m P=2"), 2.0)
                .param("backend", "paraview")
                .param("cells_out", 123u64),
        ];
        attach_paraview(&mut out);
        assert_eq!(out[0].reference.as_ref().map(|r| r.value), Some(2.3));
        assert_eq!(out[0].also.len(), 1);
        assert_eq!(
            (out[0].also[0].value, out[0].also[0].source.as_str()),
            (2.0, PV_HERE)
        );
        assert_eq!(out[0].param_f64("paraview_tets"), Some(123.0));
        assert!(out[1].also.is_empty() && out[2].also.is_empty());
    }
}
