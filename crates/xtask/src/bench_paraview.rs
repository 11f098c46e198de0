//! ParaView side by side: runs the pvbatch scripts of `bench/paraview/` (projected tetrahedra
//! whole frames, RedistributeDataSet partition) under `xvfb-run mpirun -np P pvbatch` where
//! ParaView is installed, on the same meshes Tessera reads (written to `.vtu` by `tessera`).
//!
//! Every function returns `Ok(None)` when `pvbatch` or `xvfb-run` is missing, so the suite
//! falls back to the figures quoted in the issues.
// The render and partition cases call these once the lead wires them in.

use anyhow::{bail, Context, Result};
use serde::Deserialize;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Timed runs after the warm-up, as for every figure of the suite.
pub const RUNS: usize = 5;
/// The image size of the render cases (DESIGN.md's default and the issues' figures).
pub const SIZE: u32 = 800;
/// Seconds one pvbatch launch may take before it is killed (synthetic:100 on one rank takes
/// about 12 s a frame).
const TIMEOUT_S: u64 = 900;
/// The X server's arguments, one string as `xvfb-run -s` takes them.
const XVFB_SERVER_ARGS: &str = concat!("-screen 0 ", "1024x1024x24");

/// One `PVBENCH {json}` line of a script.
#[derive(Debug, Deserialize, PartialEq)]
pub struct Report {
    pub kind: String,
    pub ranks: usize,
    /// Every timed run, seconds (the warm-up left out).
    pub seconds: Vec<f64>,
}

/// Whether a program is on PATH.
fn on_path(program: &str) -> bool {
    std::env::var_os("PATH")
        .is_some_and(|p| std::env::split_paths(&p).any(|d| d.join(program).is_file()))
}

/// Whether the suite runs ParaView beside Tessera: pvbatch is installed and
/// `TESSERA_BENCH_PARAVIEW` is not `0` (ParaView's frames add minutes to the full suite).
pub fn side_by_side() -> bool {
    std::env::var("TESSERA_BENCH_PARAVIEW").map_or(true, |v| v != "0") && available()
}

/// Whether the side-by-side runs can happen here (pvbatch and xvfb-run installed).
pub fn available() -> bool {
    on_path("pvbatch") && on_path("xvfb-run")
}

/// ParaView's version line ("paraview version 5.11.0"), if pvbatch is installed.
pub fn version() -> Option<String> {
    let out = Command::new("pvbatch").arg("--version").output().ok()?;
    let text = String::from_utf8_lossy(&out.stdout);
    text.lines()
        .map(str::trim)
        .find(|l| l.starts_with("paraview version"))
        .map(str::to_string)
}

/// The `PVBENCH` line of a script's output.
pub fn parse_report(stdout: &str) -> Result<Report> {
    let line = stdout
        .lines()
        .rev()
        .find_map(|l| l.trim().strip_prefix("PVBENCH "))
        .context("the pvbatch script printed no PVBENCH line")?;
    let r: Report = serde_json::from_str(line).context("a malformed PVBENCH line")?;
    if r.seconds.is_empty() || r.seconds.iter().any(|s| !s.is_finite() || *s < 0.0) {
        bail!("PVBENCH line without valid timings: {line}");
    }
    Ok(r)
}

/// The `.vtu` ParaView reads for `mesh`: `synthetic:N` is generated (raw, uncompressed) and
/// other formats converted by `tessera` into `bench/tmp/paraview/`, once; a `.vtu` is used as
/// it is.
pub fn vtu_for(root: &Path, mesh: &str) -> Result<PathBuf> {
    if mesh.ends_with(".vtu") && !mesh.starts_with("synthetic:") {
        return Ok(PathBuf::from(mesh));
    }
    let dir = root.join("bench/tmp/paraview");
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let stem = match mesh.strip_prefix("synthetic:") {
        Some(n) => format!("synthetic-{n}"),
        None => Path::new(mesh)
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .with_context(|| format!("{mesh}: no file name"))?,
    };
    let out = dir.join(format!("{stem}.vtu"));
    if !out.is_file() {
        let path = out.display().to_string();
        let verb = if mesh.starts_with("synthetic:") {
            vec!["generate", mesh, "--out", &path]
        } else {
            vec!["convert", mesh, &path]
        };
        let mut args = verb;
        args.extend(["--encoding", "raw", "--compress", "none"]);
        crate::bench::tessera(root, 1, &args)?;
    }
    Ok(out)
}

/// Runs `bench/paraview/<script>` with `args` on `np` ranks; None without ParaView.
fn pvbatch(root: &Path, script: &str, np: usize, args: &[String]) -> Result<Option<Report>> {
    if !available() {
        return Ok(None);
    }
    let dir = root.join("bench/paraview");
    let mut cmd = Command::new("timeout");
    cmd.current_dir(&dir)
        .args(["-k", "10", &TIMEOUT_S.to_string(), "xvfb-run", "-a", "-s"])
        .arg(XVFB_SERVER_ARGS)
        .args([
            "mpirun",
            "-np",
            &np.to_string(),
            "--oversubscribe",
            "--bind-to",
            "none",
        ])
        .args(["-x", "PV_DEBUG_SKIP_OPENGL_VERSION_CHECK"])
        .args(["pvbatch", script])
        .args(args)
        // Without it ParaView's OpenGL probe on each rank fails now and then under mpirun.
        .env("PV_DEBUG_SKIP_OPENGL_VERSION_CHECK", "1");
    for (k, v) in crate::MPI_ENV {
        cmd.env(k, v);
    }
    let out = cmd
        .output()
        .context("cannot start xvfb-run mpirun pvbatch")?;
    let stdout = String::from_utf8_lossy(&out.stdout);
    if !out.status.success() {
        bail!(
            "pvbatch {script} on {np} ranks failed ({}): {}",
            out.status,
            crate::bench::stderr_gist(&out.stderr)
        );
    }
    let r = parse_report(&stdout)?;
    if r.ranks != np {
        bail!("pvbatch {script} ran on {} ranks, asked for {np}", r.ranks);
    }
    Ok(Some(r))
}

/// ParaView's whole-frame seconds for `mesh` (a path or `synthetic:N`) at 800×800 on `np`
/// ranks: projected tetrahedra after a camera reset, [`RUNS`] frames after a warm-up, the
/// camera turning 360/RUNS degrees of azimuth before each. None where pvbatch is absent.
pub fn paraview_render_s(root: &Path, mesh: &str, np: usize) -> Result<Option<Vec<f64>>> {
    if !available() {
        return Ok(None);
    }
    let vtu = vtu_for(root, mesh)?;
    let args = [
        vtu.display().to_string(),
        SIZE.to_string(),
        RUNS.to_string(),
    ];
    Ok(pvbatch(root, "render.py", np, &args)?.map(|r| r.seconds))
}

/// ParaView's RedistributeDataSet ("Split cells", one partition per rank) seconds for `mesh`
/// on `np` ranks, [`RUNS`] runs after a warm-up. None where pvbatch is absent.
#[allow(dead_code)] // wired in by the partition-time section when it lands
pub fn paraview_partition_s(root: &Path, mesh: &str, np: usize) -> Result<Option<Vec<f64>>> {
    if !available() {
        return Ok(None);
    }
    let vtu = vtu_for(root, mesh)?;
    let args = [vtu.display().to_string(), RUNS.to_string()];
    Ok(pvbatch(root, "partition.py", np, &args)?.map(|r| r.seconds))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn report_line_is_found_among_other_output() {
        let out = "noise\nPVBENCH {\"schema\": \"tessera.paraview/1\", \"kind\": \"render\", \
                   \"ranks\": 2, \"seconds\": [1.5, 2.0], \"median_s\": 1.75}\nbye\n";
        let r = parse_report(out).unwrap();
        assert_eq!(
            r,
            Report {
                kind: "render".into(),
                ranks: 2,
                seconds: vec![1.5, 2.0]
            }
        );
    }

    #[test]
    fn missing_or_empty_reports_are_errors() {
        assert!(parse_report("no line here").is_err());
        let e = parse_report("PVBENCH {\"kind\": \"render\", \"ranks\": 1, \"seconds\": []}")
            .unwrap_err();
        assert!(e.to_string().contains("without valid timings"), "{e}");
    }

    /// The whole chain on a small mesh: `cargo test -p xtask -- --ignored --nocapture
    /// pvbatch_end_to_end` (needs ParaView and a release `tessera`). With
    /// `TESSERA_PV_MESHES=synthetic:60,synthetic:100` it measures those meshes on 1, 2 and 4
    /// ranks instead and prints every figure.
    #[test]
    #[ignore = "needs pvbatch and a release tessera; minutes"]
    fn pvbatch_end_to_end() {
        if !available() {
            eprintln!("pvbatch or xvfb-run missing: nothing to run");
            return;
        }
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let meshes = std::env::var("TESSERA_PV_MESHES").unwrap_or_else(|_| "synthetic:6".into());
        for mesh in meshes.split(',') {
            for np in [1, 2, 4] {
                let r = paraview_render_s(&root, mesh, np).unwrap().unwrap();
                let p = paraview_partition_s(&root, mesh, np).unwrap().unwrap();
                assert_eq!((r.len(), p.len()), (RUNS, RUNS));
                eprintln!("{mesh} P={np} render_s {r:?} partition_s {p:?}");
            }
        }
    }

    #[test]
    fn a_vtu_is_read_as_it_is() {
        let p = vtu_for(Path::new("/nowhere"), "/data/mesh.vtu").unwrap();
        assert_eq!(p, PathBuf::from("/data/mesh.vtu"));
    }
}
