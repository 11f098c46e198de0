//! `cargo xtask`: set-up of the machine, the demo, the whole test suite and the benchmarks.

mod bench;
mod bench_accuracy;
mod bench_cases;
mod bench_composite;
mod bench_display;
mod bench_paraview;
mod bench_partition;
mod bench_read;
mod bench_render;
mod plots;
mod setup;

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use std::path::{Path, PathBuf};
use std::process::Command;

#[derive(Parser)]
#[command(name = "cargo xtask", about = "Tessera's developer tasks")]
struct Cli {
    #[command(subcommand)]
    task: Task,
}

#[derive(Subcommand)]
enum Task {
    /// Install what is missing, build in release mode, run `tessera demo` on 4 MPI ranks.
    Demo {
        /// Where the tiles go.
        #[arg(long, default_value = "out/demo")]
        out: PathBuf,
    },
    /// Install what is missing, then run fmt, clippy, the unit and the mpirun integration tests.
    Test,
    /// Run the benchmark suite, write bench/results/*.json and regenerate BENCHMARKS.md.
    Bench {
        /// The smoke-test variant (under a minute; fails on errors only).
        #[arg(long)]
        quick: bool,
        /// Run only these sections (comma-separated kinds: table1, partition_time, render,
        /// composite, read, accuracy, display); results go to bench/tmp/only-KINDS.json and
        /// bench/results is left alone.
        #[arg(long, value_delimiter = ',')]
        only: Vec<String>,
        /// With --only: replace those sections' cases in bench/results/full.json and regenerate
        /// BENCHMARKS.md and the plots from the merged results.
        #[arg(long, requires = "only")]
        merge: bool,
        /// Merge these finished partial results (bench/tmp/only-*.json, e.g. from a run in
        /// another worktree) into bench/results/full.json the same way, regenerate BENCHMARKS.md
        /// and the plots, and run nothing.
        #[arg(long, value_delimiter = ',', conflicts_with_all = ["quick", "only", "merge"])]
        merge_file: Vec<std::path::PathBuf>,
    },
    /// Only install the Debian packages the project needs.
    Setup,
}

fn main() -> Result<()> {
    let cli = Cli::parse();
    let root = workspace_root();
    std::env::set_current_dir(&root).with_context(|| format!("cannot enter {}", root.display()))?;
    match cli.task {
        Task::Setup => setup::ensure_packages(),
        Task::Demo { out } => {
            setup::ensure_packages()?;
            run(Command::new("cargo").args(["build", "--release", "--quiet", "-p", "tools"]))?;
            let mut cmd = mpirun(4);
            cmd.arg(root.join("target/release/tessera"))
                .arg("demo")
                .arg("--out")
                .arg(&out);
            run(&mut cmd)
        }
        Task::Test => {
            setup::ensure_packages()?;
            test()
        }
        Task::Bench { merge_file, .. } if !merge_file.is_empty() => {
            bench::merge_files(&root, &merge_file)
        }
        Task::Bench {
            quick, only, merge, ..
        } => bench::run_suite(&root, quick, &only, merge),
    }
}

/// The workspace root: the parent of `crates/xtask`.
fn workspace_root() -> PathBuf {
    let here = Path::new(env!("CARGO_MANIFEST_DIR"));
    here.ancestors().nth(2).unwrap_or(here).to_path_buf()
}

fn test() -> Result<()> {
    run(Command::new("cargo").args(["fmt", "--all", "--check"]))?;
    run(Command::new("cargo").args([
        "clippy",
        "--quiet",
        "--workspace",
        "--all-targets",
        "--",
        "-D",
        "warnings",
    ]))?;
    // The release binary is what the benchmark smoke test and the end-to-end tests launch.
    run(Command::new("cargo").args(["build", "--release", "--quiet", "-p", "tools"]))?;
    if Command::new("cargo")
        .args(["nextest", "--version"])
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false)
    {
        run(Command::new("cargo").args(["nextest", "run", "--workspace", "--no-fail-fast"]))?;
    } else {
        run(Command::new("cargo").args(["test", "--workspace", "--no-fail-fast"]))?;
    }
    bench::run_suite(&workspace_root(), true, &[], false)
}

/// `mpirun -np n` with the settings a single host needs (root allowed, oversubscription,
/// loopback only).
pub fn mpirun(n: usize) -> Command {
    let mut cmd = Command::new("mpirun");
    cmd.args([
        "-np",
        &n.to_string(),
        "--oversubscribe",
        "--bind-to",
        "none",
    ]);
    for (k, v) in MPI_ENV {
        cmd.env(k, v);
    }
    cmd
}

/// Environment for Open MPI on one host, as root (the same as `tests::MPI_ENV`: hwloc's GL
/// probe is off, or a job dies with an X display that goes away).
pub const MPI_ENV: [(&str, &str); 9] = [
    ("OMPI_ALLOW_RUN_AS_ROOT", "1"),
    ("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1"),
    ("OMPI_MCA_rmaps_base_oversubscribe", "1"),
    ("OMPI_MCA_btl", "self,vader,tcp"),
    ("OMPI_MCA_btl_tcp_if_include", "lo"),
    ("OMPI_MCA_oob_tcp_if_include", "lo"),
    ("OMPI_MCA_btl_vader_single_copy_mechanism", "none"),
    ("OMPI_MCA_mpi_yield_when_idle", "1"),
    ("HWLOC_COMPONENTS", "-gl"),
];

/// Run a command, failing with its command line if it does not succeed.
pub fn run(cmd: &mut Command) -> Result<()> {
    let status = cmd
        .status()
        .with_context(|| format!("cannot start {cmd:?}"))?;
    if !status.success() {
        bail!("{cmd:?} failed: {status}");
    }
    Ok(())
}
