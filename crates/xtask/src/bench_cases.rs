//! The suite's cases beyond the memory-copy baseline: the data sets, the per-kind modules in
//! order, and the rule for failures (full suite: the error text becomes a case; `--quick`:
//! the run stops at the end with a non-zero status).

use crate::bench::Case;
use anyhow::Result;
use std::path::{Path, PathBuf};

/// One input of the suite: its label, the paper's Table 1 row name, and how `tessera` reads it.
pub struct DataSet {
    pub label: &'static str,
    /// The row of ../shared/paper-table-1.csv, if the paper has one.
    pub paper_row: Option<&'static str>,
    /// The mesh argument (a path or synthetic:N).
    pub mesh: String,
    /// A PLOT3D solution file.
    pub q: Option<String>,
}

impl DataSet {
    /// `MESH [--q Q]`, as `tessera` arguments.
    pub fn args(&self) -> Vec<String> {
        let mut a = vec![self.mesh.clone()];
        if let Some(q) = &self.q {
            a.push("--q".into());
            a.push(q.clone());
        }
        a
    }

    /// The files the data set is read from (empty for synthetic meshes).
    pub fn files(&self) -> Vec<PathBuf> {
        if self.mesh.starts_with("synthetic:") {
            return Vec::new();
        }
        std::iter::once(&self.mesh)
            .chain(self.q.as_ref())
            .map(PathBuf::from)
            .collect()
    }
}

/// The folder of the real data sets, next to the checkout.
pub fn data_dir(root: &Path) -> PathBuf {
    root.join("../shared/data")
}

/// A real data set by label: "heated-disk", "blunt-fin", "oxygen-post"; or `synthetic:N`.
pub fn data_set(root: &Path, label: &'static str) -> DataSet {
    let d = data_dir(root);
    let p = |f: &str| d.join(f).display().to_string();
    match label {
        "heated-disk" => DataSet {
            label,
            paper_row: Some("heated-disk"),
            mesh: p("heated-disk/disk_out_ref.ex2"),
            q: None,
        },
        "blunt-fin" => DataSet {
            label,
            paper_row: Some("blunt-fin"),
            mesh: p("blunt-fin/bluntfinxyz.bin"),
            q: Some(p("blunt-fin/bluntfinq.bin")),
        },
        "oxygen-post" => DataSet {
            label,
            paper_row: Some("oxygen-post"),
            mesh: p("oxygen-post/postxyz.bin"),
            q: Some(p("oxygen-post/postq.bin")),
        },
        synthetic => DataSet {
            label,
            paper_row: (synthetic == "synthetic:100").then_some("synthetic"),
            mesh: synthetic.into(),
            q: None,
        },
    }
}

/// Run one measurement; a failure becomes an error case of `kind` named `name`.
pub fn attempt(out: &mut Vec<Case>, kind: &str, name: &str, f: impl FnOnce() -> Result<Vec<Case>>) {
    eprintln!("bench: {name}");
    match f() {
        Ok(cases) => {
            out.extend(
                cases
                    .into_iter()
                    .map(|c| if c.kind.is_empty() { c.kind(kind) } else { c }),
            )
        }
        Err(e) => {
            eprintln!("bench: {name}: {e:#}");
            out.push(Case::failed(name, "", format!("{e:#}")).kind(kind));
        }
    }
}

/// The section kinds `--only` accepts, in the suite's order (`render` includes its breakdown).
pub const KINDS: [&str; 7] = [
    "table1",
    "partition_time",
    "render",
    "accuracy",
    "composite",
    "display",
    "read",
];

/// Every case of the suite, in order; `memcpy_gbs` is the memory-copy baseline of this run;
/// a non-empty `only` keeps just those kinds.
pub fn all(root: &Path, quick: bool, memcpy_gbs: f64, only: &[String]) -> Result<Vec<Case>> {
    std::fs::create_dir_all(root.join("bench/tmp"))?;
    let wanted = |k: &str| only.is_empty() || only.iter().any(|o| o == k);
    let mut out = Vec::new();
    for kind in KINDS.into_iter().filter(|k| wanted(k)) {
        match kind {
            "table1" => crate::bench_partition::table1(root, quick, &mut out),
            "partition_time" => crate::bench_partition::partition_time(root, quick, &mut out),
            "render" => crate::bench_render::render(root, quick, &mut out),
            "accuracy" => crate::bench_accuracy::accuracy(root, quick, &mut out),
            "composite" => crate::bench_composite::composite(root, quick, &mut out),
            "display" => crate::bench_display::display(root, quick, &mut out),
            _ => crate::bench_read::read(root, quick, memcpy_gbs, &mut out),
        }
    }
    Ok(out)
}
