//! ParaView side by side: runs the pvbatch scripts of `bench/paraview/` (projected tetrahedra
//! whole frames, RedistributeDataSet partition) under `xvfb-run mpirun -np P pvbatch` where
//! ParaView is installed, on the same meshes Tessera reads (written to `.vtu` by `tessera`),
//! drawing the scene `tessera render` draws by default (see [`Scene`]).
//!
//! Every function returns `Ok(None)` when `pvbatch` or `xvfb-run` is missing, so the suite
//! falls back to the figures quoted in the issues.

use crate::bench_cases::DataSet;
use anyhow::{bail, Context, Result};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Seconds one pvbatch launch may take before it is killed: 5× the slowest seen (synthetic:100
/// takes 10–15 s a frame, about 120 s a launch with its warm-up).
const TIMEOUT_S: u64 = 600;
/// The X server's arguments, one string as `xvfb-run -s` takes them: the screen holds the
/// largest view the suite asks for (the 1920×1080 wall viewport).
const XVFB_SERVER_ARGS: &str = concat!("-screen 0 ", "2048x2048x24");

/// One `PVBENCH {json}` line of a script.
#[derive(Debug, Deserialize, PartialEq)]
pub struct Report {
    pub kind: String,
    pub ranks: usize,
    /// Every timed run, seconds (the warm-up left out).
    pub seconds: Vec<f64>,
    /// render.py: cells of the `.vtu` (all tetrahedra, checked by the script).
    #[serde(default)]
    pub cells: Option<u64>,
    /// render.py: the volume mapper's VTK class on rank 0.
    #[serde(default)]
    pub mapper: Option<String>,
    /// render.py: the warm-up frame (reading, redistribution, first sort).
    #[serde(default)]
    pub warmup_s: Option<f64>,
    /// render.py: the opacity unit distance ParaView used.
    #[serde(default)]
    pub unit_distance: Option<f64>,
    /// partition.py: cells before and after RedistributeDataSet (split cells counted once per
    /// piece).
    #[serde(default)]
    pub cells_in: Option<u64>,
    #[serde(default)]
    pub cells_out: Option<u64>,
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

/// What `tessera render` draws for a data set without options, spelled out for ParaView:
/// the scalar (the first point array; a vector's magnitude), its global range (the "Cool to
/// Warm" preset and the linear opacity ramp span it), the opacity unit distance (the bounds'
/// diagonal over the cube root of the input's cells before tetrahedralization, which the
/// `.vtu` of tets no longer tells ParaView), and the tets ParaView must find.
#[derive(Clone, Debug, PartialEq)]
pub struct Scene {
    pub array: String,
    pub range: (f64, f64),
    pub unit_distance: f64,
    pub tets: u64,
}

/// `tessera.info/1`, the fields [`Scene`] needs.
#[derive(Deserialize)]
struct Info {
    cells: BTreeMap<String, u64>,
    tets: u64,
    arrays: Vec<ArrayInfo>,
    bounds: [[f64; 3]; 2],
}

#[derive(Deserialize)]
struct ArrayInfo {
    name: String,
    association: String,
    range: Option<[f64; 2]>,
}

/// The [`Scene`] of a `tessera info --json` document about `what`.
pub fn scene_from_info(json: &str, what: &str) -> Result<Scene> {
    let i: Info = crate::bench_partition::json_doc(json, "tessera info")?;
    // Tessera renders the first point array, else the first cell array averaged to the
    // points; ParaView would colour a cell array by cells, another scene.
    let a = i
        .arrays
        .iter()
        .find(|a| a.association == "point")
        .with_context(|| format!("{what}: no point array to render in ParaView"))?;
    if i.arrays.first().map(|f| f.name.as_str()) != Some(a.name.as_str()) {
        bail!(
            "{what}: Tessera renders the cell array {:?}, ParaView would need it on points",
            i.arrays[0].name
        );
    }
    let [lo, hi] = i.bounds;
    let diagonal = lo
        .iter()
        .zip(&hi)
        .map(|(l, h)| (h - l) * (h - l))
        .sum::<f64>()
        .sqrt();
    let source_cells = i.cells.values().sum::<u64>().max(1);
    let range = match a.range {
        Some([l, h]) if l.is_finite() && h.is_finite() && l <= h => (l, h),
        _ => (0.0, 1.0),
    };
    Ok(Scene {
        array: a.name.clone(),
        range,
        unit_distance: renderer::transfer::default_unit_distance(diagonal, source_cells),
        tets: i.tets,
    })
}

/// The [`Scene`] of data set `d`, from `tessera info`.
pub fn scene(root: &Path, d: &DataSet) -> Result<Scene> {
    let mut args: Vec<String> = vec!["info".into()];
    args.extend(d.args());
    args.push("--json".into());
    let argv: Vec<&str> = args.iter().map(String::as_str).collect();
    scene_from_info(&crate::bench::tessera(root, 1, &argv)?, d.label)
}

/// The `.vtu` ParaView reads for data set `d`: `synthetic:N` is generated (raw, uncompressed)
/// and other formats converted by `tessera` (with the PLOT3D solution, if any) into
/// `bench/tmp/paraview/`, once (written under a temporary name, then renamed, so a run that
/// was cut short leaves nothing to reuse); a `.vtu` is used as it is.
pub fn vtu_for(root: &Path, d: &DataSet) -> Result<PathBuf> {
    let mesh = d.mesh.as_str();
    let synthetic = mesh.strip_prefix("synthetic:");
    if mesh.ends_with(".vtu") && synthetic.is_none() {
        return Ok(PathBuf::from(mesh));
    }
    let dir = root.join("bench/tmp/paraview");
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let stem = match synthetic {
        Some(n) => format!("synthetic-{n}"),
        None => {
            let s = Path::new(mesh)
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .with_context(|| format!("{mesh}: no file name"))?;
            match d.q.as_deref().and_then(|q| Path::new(q).file_stem()) {
                Some(q) => format!("{s}-{}", q.to_string_lossy()),
                None => s,
            }
        }
    };
    let out = dir.join(format!("{stem}.vtu"));
    if !out.is_file() {
        let partial = dir.join(format!("{stem}-partial.vtu"));
        let path = partial.display().to_string();
        let mut args: Vec<String> = match synthetic {
            Some(_) => vec!["generate".into(), mesh.into(), "--out".into(), path],
            None => {
                let mut a = vec!["convert".to_string()];
                a.extend(d.args());
                a.push(path);
                a
            }
        };
        args.extend(["--encoding", "raw", "--compress", "none"].map(String::from));
        let argv: Vec<&str> = args.iter().map(String::as_str).collect();
        crate::bench::tessera(root, 1, &argv)?;
        std::fs::rename(&partial, &out)
            .with_context(|| format!("cannot rename {} to {}", partial.display(), out.display()))?;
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
    let mut out = cmd
        .output()
        .context("cannot start xvfb-run mpirun pvbatch")?;
    if out.status.code() == Some(124) {
        // Killed by `timeout`: ParaView's ordered-compositing redistribution has hung now and
        // then here (synthetic:100 on 4 ranks, every rank waiting in MPI); once more.
        eprintln!("bench: pvbatch {script} on {np} ranks hung for {TIMEOUT_S} s; trying once more");
        out = cmd
            .output()
            .context("cannot start xvfb-run mpirun pvbatch")?;
    }
    let stdout = String::from_utf8_lossy(&out.stdout);
    if !out.status.success() {
        let stderr = String::from_utf8_lossy(&out.stderr);
        // The scripts' own one-line errors first; otherwise what the run printed.
        let why = stderr
            .lines()
            .find_map(|l| l.trim().strip_prefix("PVBENCH-ERROR "))
            .map_or_else(|| crate::bench::stderr_gist(&out.stderr), str::to_string);
        if out.status.code() == Some(124) {
            bail!("pvbatch {script} on {np} ranks did not finish within {TIMEOUT_S} s, twice, and was killed: {why}");
        }
        bail!(
            "pvbatch {script} on {np} ranks failed ({}): {why}",
            out.status
        );
    }
    let r = parse_report(&stdout)?;
    if r.ranks != np {
        bail!("pvbatch {script} on {np} ranks ran on {} ranks", r.ranks);
    }
    Ok(Some(r))
}

/// Files that replace render.py's defaults: a camera (`.pvcc`; the view then does not turn)
/// and a transfer function (a ParaView preset JSON with opacity points).
#[derive(Clone, Copy, Debug, Default)]
pub struct ViewFiles<'a> {
    pub camera: Option<&'a Path>,
    pub tf: Option<&'a Path>,
}

/// ParaView's whole frames of `scene` (data set `d`) at `width`×`height` on `np` ranks:
/// projected tetrahedra after a camera reset, `frames` frames (the first a warm-up), the camera
/// turning 360/frames degrees of azimuth before each, as `tessera render --frames` does; the
/// last frame is written to `png`; `views` may replace the camera and the transfer function. The script checks the mapper and the tet count. None where
/// pvbatch is absent.
#[allow(clippy::too_many_arguments)]
pub fn render(
    root: &Path,
    d: &DataSet,
    scene: &Scene,
    np: usize,
    (width, height): (u32, u32),
    frames: usize,
    png: &Path,
    views: ViewFiles<'_>,
) -> Result<Option<Report>> {
    if !available() {
        return Ok(None);
    }
    let vtu = vtu_for(root, d)?;
    let mut args = vec![
        vtu.display().to_string(),
        format!("{width}x{height}"),
        frames.to_string(),
        format!("array={}", scene.array),
        format!("range={:e},{:e}", scene.range.0, scene.range.1),
        format!("unit={:e}", scene.unit_distance),
        format!("tets={}", scene.tets),
        format!("png={}", png.display()),
    ];
    if let Some(c) = views.camera {
        args.push(format!("camera={}", c.display()));
    }
    if let Some(t) = views.tf {
        args.push(format!("tf={}", t.display()));
    }
    pvbatch(root, "render.py", np, &args)
}

/// ParaView's RedistributeDataSet ("Split cells", one partition per rank) of data set `d` on
/// `np` ranks, `runs` timed runs after a warm-up. None where pvbatch is absent.
pub fn partition(root: &Path, d: &DataSet, np: usize, runs: usize) -> Result<Option<Report>> {
    if !available() {
        return Ok(None);
    }
    let vtu = vtu_for(root, d)?;
    let args = [vtu.display().to_string(), runs.to_string()];
    pvbatch(root, "partition.py", np, &args)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Timed runs after the warm-up, as for the suite's figures.
    const RUNS: usize = 5;

    #[test]
    fn report_line_is_found_among_other_output() {
        let out = "noise\nPVBENCH {\"schema\": \"tessera.paraview/1\", \"kind\": \"render\", \
                   \"ranks\": 2, \"seconds\": [1.5, 2.0], \"median_s\": 1.75, \"cells\": 320, \
                   \"mapper\": \"vtkOpenGLProjectedTetrahedraMapper\"}\nbye\n";
        let r = parse_report(out).unwrap();
        assert_eq!(
            r,
            Report {
                kind: "render".into(),
                ranks: 2,
                seconds: vec![1.5, 2.0],
                cells: Some(320),
                mapper: Some("vtkOpenGLProjectedTetrahedraMapper".into()),
                warmup_s: None,
                unit_distance: None,
                cells_in: None,
                cells_out: None,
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

    /// An info document as `tessera info --json` writes it (heated-disk-like: hexes, a scalar
    /// then a vector).
    fn info(arrays: &str) -> String {
        format!(
            "{{\"schema\": \"tessera.info/1\", \"mesh\": \"m\", \"format\": \"exodus\", \
             \"points\": 9, \"cells\": {{\"HEXAHEDRON\": 20, \"WEDGE\": 7}}, \"tets\": 141, \
             \"arrays\": [{arrays}], \"bounds\": [[1, 2, 3], [4, 6, 15]], \
             \"degenerate_tets\": 0, \"inverted_tets\": 0}}"
        )
    }

    #[test]
    fn the_scene_is_tesseras_default() {
        let doc = info(
            "{\"name\": \"Temp\", \"association\": \"point\", \"components\": 1, \
             \"range\": [293.0, 913.5]}, {\"name\": \"V\", \"association\": \"point\", \
             \"components\": 3, \"range\": [0.0, 22.0]}",
        );
        let s = scene_from_info(&doc, "m").unwrap();
        // Bounds 3 × 4 × 12: diagonal 13; 27 input cells: cube root 3.
        assert_eq!(s.array, "Temp");
        assert_eq!(s.range, (293.0, 913.5));
        assert!(
            (s.unit_distance - 13.0 / 3.0).abs() < 1e-12,
            "{}",
            s.unit_distance
        );
        assert_eq!(s.tets, 141);
    }

    #[test]
    fn a_scene_of_cell_data_or_no_range_is_handled() {
        let cell_first = info(
            "{\"name\": \"id\", \"association\": \"cell\", \"components\": 1, \
             \"range\": [0, 5]}, {\"name\": \"T\", \"association\": \"point\", \
             \"components\": 1, \"range\": [0, 1]}",
        );
        let e = scene_from_info(&cell_first, "m").unwrap_err();
        assert!(e.to_string().contains("cell array \"id\""), "{e}");
        let none = info("");
        assert!(scene_from_info(&none, "m").is_err());
        let nan = info(
            "{\"name\": \"T\", \"association\": \"point\", \"components\": 1, \"range\": null}",
        );
        assert_eq!(scene_from_info(&nan, "m").unwrap().range, (0.0, 1.0));
    }

    /// The whole chain on a small mesh: `cargo test -p xtask -- --ignored --nocapture
    /// pvbatch_end_to_end` (needs ParaView and a release `tessera`). With
    /// `TESSERA_PV_MESHES=synthetic:60,blunt-fin` it measures those data sets on 1, 2 and 4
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
            let d = crate::bench_cases::data_set(&root, mesh.to_string().leak());
            let s = scene(&root, &d).unwrap();
            for np in [1, 2, 4] {
                let png = root.join(format!("bench/tmp/paraview/e2e-P{np}.png"));
                let r = render(
                    &root,
                    &d,
                    &s,
                    np,
                    (256, 256),
                    RUNS + 1,
                    &png,
                    ViewFiles::default(),
                )
                .unwrap()
                .unwrap();
                let p = partition(&root, &d, np, RUNS).unwrap().unwrap();
                assert_eq!((r.seconds.len(), p.seconds.len()), (RUNS, RUNS));
                assert_eq!(r.cells, Some(s.tets));
                assert_eq!(p.cells_in, Some(s.tets));
                assert!(png.is_file());
                eprintln!("{mesh} P={np} render {r:?} partition {p:?}");
            }
        }
    }

    #[test]
    fn a_vtu_is_read_as_it_is() {
        let d = DataSet {
            label: "x",
            paper_row: None,
            mesh: "/data/mesh.vtu".into(),
            q: None,
        };
        let p = vtu_for(Path::new("/nowhere"), &d).unwrap();
        assert_eq!(p, PathBuf::from("/data/mesh.vtu"));
    }
}
