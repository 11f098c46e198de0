//! End-to-end pipeline tests under mpirun: the image from P ranks equals the one-rank image
//! (max 2/255, mean < 0.2/255) for every strategy, mode and wall, and the default backend
//! matches the CPU reference at 128x128 (max 8/255, PSNR >= 40 dB), one launch per P; and the
//! `tessera` binary's user-facing errors.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

const CHECK: &str = env!("CARGO_BIN_EXE_pipeline_check");
const TESSERA: &str = env!("CARGO_BIN_EXE_tessera");

fn data(rel: &str) -> String {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data")
        .join(rel);
    p.to_string_lossy().into_owned()
}

fn check(np: usize, args: &[&str]) {
    let out_dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("pipeline-check-{np}-{}", args.len()));
    let out_dir = out_dir.to_string_lossy().into_owned();
    let mut all = vec!["--check-out", &out_dir];
    all.extend_from_slice(args);
    let stdout = tests::mpirun_ok(np, CHECK, &all, Duration::from_secs(240));
    let line = stdout
        .lines()
        .find(|l| l.starts_with("pipeline_check on"))
        .unwrap_or_default();
    assert!(line.contains(", 0 failed"), "{stdout}");
    let passed: usize = line
        .split(": ")
        .nth(1)
        .and_then(|r| r.split(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or(0);
    assert!(passed >= 30, "too few cases ran: {line}");
}

#[test]
fn synthetic_p1_against_reference() {
    check(1, &[]);
}

#[test]
fn synthetic_p2() {
    check(2, &[]);
}

#[test]
fn synthetic_p3() {
    check(3, &[]);
}

#[test]
fn synthetic_p4_with_wall() {
    check(4, &[]);
}

#[test]
fn synthetic_p5_with_wall() {
    check(5, &[]);
}

#[test]
fn blunt_fin_p3() {
    let q = data("blunt-fin/bluntfinq.bin");
    check(
        3,
        &[
            &data("blunt-fin/bluntfinxyz.bin"),
            "--iso",
            "2.5",
            "--",
            "--q",
            &q,
            "--array",
            "Density",
        ],
    );
}

#[test]
fn heated_disk_p3() {
    check(
        3,
        &[
            &data("heated-disk/disk_out_ref.ex2"),
            "--iso",
            "600",
            "--",
            "--array",
            "Temp",
        ],
    );
}

fn tessera(args: &[&str]) -> (i32, String, String) {
    let out = Command::new("timeout")
        .arg("60")
        .arg(TESSERA)
        .args(args)
        .envs(tests::MPI_ENV)
        .output()
        .expect("run tessera");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into(),
        String::from_utf8_lossy(&out.stderr).into(),
    )
}

fn one_error_line(args: &[&str], needle: &str) {
    let (code, _, err) = tessera(args);
    assert_ne!(code, 0, "{args:?} must fail");
    let lines: Vec<&str> = err.lines().filter(|l| l.starts_with("error:")).collect();
    assert_eq!(lines.len(), 1, "{args:?}: one error line expected:\n{err}");
    assert!(
        lines[0].contains(needle),
        "{args:?}: {:?} lacks {needle:?}",
        lines[0]
    );
}

/// A fresh folder for one test's files.
fn fresh_dir(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// `tessera render ARGS --out DIR/NAME` as one process, which must succeed; its `wall.png`.
fn render_wall(dir: &Path, name: &str, args: &[&str]) -> image::RgbaImage {
    let out = dir.join(name);
    let o = out.to_string_lossy();
    let mut all = vec!["render"];
    all.extend(args);
    all.extend(["--out", &o]);
    let (code, _, err) = tessera(&all);
    assert_eq!(code, 0, "{all:?}: {err}");
    image::open(out.join("wall.png")).unwrap().to_rgba8()
}

#[test]
fn user_errors_are_one_line() {
    one_error_line(
        &["render", "/nonexistent/mesh.vtu", "--size", "16x16"],
        "/nonexistent/mesh.vtu",
    );
    one_error_line(
        &[
            "render",
            "synthetic:4",
            "--array",
            "nope",
            "--size",
            "16x16",
        ],
        "no array named \"nope\"",
    );
    one_error_line(
        &["render", "synthetic:4", "--mode", "z", "--size", "16x16"],
        "--mode z",
    );
    one_error_line(
        &[
            "render",
            "synthetic:4",
            "--wall",
            &format!(
                "{}/../../walls/desktop-2x2.toml",
                env!("CARGO_MANIFEST_DIR")
            ),
        ],
        "only 1 MPI rank",
    );
    one_error_line(&["render", "synthetic:4", "--size", "0x16"], "--size");
    one_error_line(
        &[
            "render",
            "synthetic:4",
            "--backend",
            "nope",
            "--size",
            "16x16",
        ],
        "unknown backend",
    );
}

/// A failure agreed by all ranks keeps its cause (the error's whole chain, on one line): a
/// transfer-function file that does not parse names the place, a missing one the reason.
/// Negative numbers reach the option's own check.
#[test]
fn collective_errors_keep_their_cause_on_one_line() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("pipeline-errors");
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad-tf.toml");
    std::fs::write(&bad, "a = 1\nx = ]\n").unwrap();
    let bad = bad.to_string_lossy();
    let o = dir.join("out");
    let o = o.to_string_lossy();
    let render = |extra: &[&str]| -> Vec<String> {
        let mut args = vec!["render", "synthetic:4", "--size", "16x16", "--out", &o];
        args.extend(extra);
        args.into_iter().map(String::from).collect()
    };
    let one = |extra: &[&str], needle: &str| {
        let args = render(extra);
        one_error_line(&args.iter().map(String::as_str).collect::<Vec<_>>(), needle);
    };
    one(&["--tf", &bad], "bad-tf.toml: line 2, column 5: ");
    // Nothing but that line (toml's own message spans several).
    let args = render(&["--tf", &bad]);
    let (_, _, err) = tessera(&args.iter().map(String::as_str).collect::<Vec<_>>());
    let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "one line expected:\n{err}");
    one(&["--tf", "/nonexistent/tf.toml"], "No such file");
    one(&["--unit-distance", "-1"], "must be positive");
    one(&["--zoom", "-1"], "--zoom must be positive");
}

/// A command line clap refuses is one `error:` line (a bad value's line names the values the
/// option takes), status 2, printed by the launcher's rank 0 alone; `--help` is clap's text,
/// status 0.
#[test]
fn refused_command_lines_are_one_line_from_rank_0() {
    let refused = |args: &[&str], needle: &str| {
        let (code, _, err) = tessera(args);
        let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
        assert_eq!(lines.len(), 1, "{args:?}: one line expected:\n{err}");
        assert!(
            lines[0].starts_with("error: ") && lines[0].contains(needle),
            "{args:?}: {:?} lacks {needle:?}",
            lines[0]
        );
        assert_eq!(code, 2, "{args:?}");
    };
    refused(&["render", "synthetic:4", "--bogus"], "'--bogus'");
    refused(
        &["render", "synthetic:4", "--mode", "q"],
        "[possible values: auto, over, z]",
    );
    refused(&["render"], "<MESH>");
    refused(&["render", "synthetic:4", "--frames", "x"], "--frames");
    let (code, out, _) = tessera(&["render", "--help"]);
    assert_eq!(code, 0);
    assert!(out.contains("Usage: tessera render"), "{out}");
    // Under mpirun: rank 0's line only (mpirun adds its own report of the exit status).
    let o = tests::mpirun(
        3,
        TESSERA,
        &["render", "synthetic:4", "--mode", "q"],
        Duration::from_secs(60),
    );
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    let errors = err.lines().filter(|l| l.starts_with("error:")).count();
    assert_eq!(errors, 1, "one error line from three ranks:\n{err}");
    assert!(!err.contains("Usage:") && !err.contains("tip:"), "{err}");
}

/// Under mpirun a single-process command runs once, and its failure is every rank's: one error
/// line, a failed job.
#[test]
fn single_process_commands_under_mpirun_run_once() {
    let t = Duration::from_secs(60);
    let out = tests::mpirun_ok(3, TESSERA, &["info", "synthetic:3", "--json"], t);
    let info: serde_json::Value = serde_json::from_str(&out).expect("one JSON document");
    assert_eq!(info["tets"], 135);
    let o = tests::mpirun(3, TESSERA, &["info", "/nonexistent/m.vtu"], t);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    let errors: Vec<&str> = err.lines().filter(|l| l.starts_with("error:")).collect();
    assert_eq!(errors.len(), 1, "{err}");
    assert!(errors[0].contains("/nonexistent/m.vtu"), "{err}");
}

/// `--background` wins over the wall file's background, black included; without it the wall
/// file's colour is the background.
#[test]
fn background_option_overrides_the_wall_file() {
    let dir = fresh_dir("background");
    let wall = dir.join("wall.toml");
    std::fs::write(
        &wall,
        "[wall]\ntile_size = [32, 32]\nmullion = [0, 0]\nbackground = [0.0, 0.5, 1.0]\n\n[grid]\ncolumns = 1\nrows = 1\n",
    )
    .unwrap();
    let w = wall.to_string_lossy();
    let corner = |extra: &[&str], name: &str| -> [u8; 4] {
        let mut args = vec!["synthetic:4", "--wall", &w];
        args.extend(extra);
        render_wall(&dir, name, &args).get_pixel(0, 0).0
    };
    assert_eq!(corner(&[], "wall-bg"), [0, 128, 255, 255]);
    assert_eq!(corner(&["--background", "0,0,0"], "black"), [0, 0, 0, 255]);
    assert_eq!(corner(&["--background", "1,0,0"], "red"), [255, 0, 0, 255]);
}

/// ParaView's default unit distance is the volume's: a `--surface` that reaches far beyond the
/// mesh changes the reset camera but not the opacity (the same image as the unit distance of
/// the volume alone given explicitly, under one camera).
#[test]
fn default_unit_distance_is_the_volumes_own() {
    let dir = fresh_dir("unit-distance");
    // A triangle far off to one side (out of the view below): the union of the bounds grows
    // from the unit cube's diagonal √3 to about 100.
    let far = dir.join("far.vtk");
    std::fs::write(
        &far,
        "# vtk DataFile Version 3.0\nfar\nASCII\nDATASET POLYDATA\nPOINTS 3 float\n100 0 0 100 1 0 100 0 1\nPOLYGONS 1 4\n3 0 1 2\n",
    )
    .unwrap();
    let camera = dir.join("camera.toml");
    std::fs::write(
        &camera,
        "position = [0.5, 0.5, 3.5]\nfocal_point = [0.5, 0.5, 0.5]\nview_up = [0.0, 1.0, 0.0]\n",
    )
    .unwrap();
    let (c, f) = (camera.to_string_lossy(), far.to_string_lossy());
    let render = |extra: &[&str], name: &str| -> Vec<u8> {
        let mut args = vec![
            "synthetic:6",
            "--size",
            "48x48",
            "--camera",
            &c,
            "--surface",
            &f,
        ];
        args.extend(extra);
        render_wall(&dir, name, &args).into_raw()
    };
    // synthetic:6 is the unit cube in 6³ hexahedra: √3 / ∛216.
    let u = (3.0f64.sqrt() / 6.0).to_string();
    let default = render(&[], "default");
    assert_eq!(default, render(&["--unit-distance", &u], "volume-u"));
    assert_ne!(default, render(&["--unit-distance", "16"], "union-u"));
}

/// A `--tf` TOML file's own `range` places its nodes, as `--range` would (a preset, or a file
/// without one, is rescaled to the data range); `--range` wins over the file's.
#[test]
fn a_transfer_function_files_range_is_kept() {
    let dir = fresh_dir("tf-range");
    let nodes = "color_space = \"RGB\"\ncolor = [[0.0, 0, 0, 1], [1.0, 1, 0.5, 0]]\n";
    let (plain, ranged) = (dir.join("plain.toml"), dir.join("ranged.toml"));
    std::fs::write(&plain, nodes).unwrap();
    std::fs::write(&ranged, format!("{nodes}range = [0.2, 0.5]\n")).unwrap();
    let render = |extra: &[&str], name: &str| -> Vec<u8> {
        let mut args = vec!["synthetic:6", "--size", "48x48"];
        args.extend(extra);
        render_wall(&dir, name, &args).into_raw()
    };
    let (p, r) = (plain.to_string_lossy(), ranged.to_string_lossy());
    let own = render(&["--tf", &r], "own");
    assert_eq!(own, render(&["--tf", &p, "--range", "0.2,0.5"], "given"));
    assert_ne!(own, render(&["--tf", &p], "data"));
    assert_eq!(
        render(&["--tf", &r, "--range", "0.1,0.9"], "wins"),
        render(&["--tf", &p, "--range", "0.1,0.9"], "plain-wins")
    );
}

#[test]
fn out_folder_keeps_foreign_files() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("foreign-out");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("wall.png"), b"user data").unwrap();
    let d = dir.to_string_lossy().into_owned();
    one_error_line(
        &["render", "synthetic:4", "--size", "16x16", "--out", &d],
        "not written by tessera",
    );
    assert_eq!(std::fs::read(dir.join("wall.png")).unwrap(), b"user data");
    // Tessera's own outputs are replaced on the next run.
    std::fs::remove_file(dir.join("wall.png")).unwrap();
    for _ in 0..2 {
        let (code, _, err) = tessera(&["render", "synthetic:4", "--size", "16x16", "--out", &d]);
        assert_eq!(code, 0, "{err}");
    }
    let img = image::open(dir.join("wall.png")).unwrap();
    assert_eq!((img.width(), img.height()), (16, 16));
}

#[test]
fn saved_partition_renders_like_the_mesh() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("saved-partition");
    let _ = std::fs::remove_dir_all(&dir);
    let d = |n: &str| dir.join(n).to_string_lossy().into_owned();
    let t = Duration::from_secs(120);
    let saved = d("parts");
    let out = tests::mpirun_ok(
        3,
        TESSERA,
        &[
            "partition",
            "synthetic:10",
            "--regions",
            "1,3",
            "--json",
            "--write",
            &saved,
        ],
        t,
    );
    let rows: serde_json::Value = serde_json::from_str(&out).expect("partition JSON");
    assert_eq!(rows["schema"], "tessera.partition/1");
    assert_eq!(rows["rows"][0]["tets"], 5000);
    for n in [
        "partition.json",
        "partition.pvtu",
        "piece-0.vtu",
        "piece-1.vtu",
        "piece-2.vtu",
    ] {
        assert!(dir.join("parts").join(n).is_file(), "{n} missing");
    }
    // The image and `--stats`' counts: tets_in is the input's (5000 tets), whatever was read.
    let render = |np: usize, mesh: &str, out: &str| {
        let stats = format!("{out}.json");
        tests::mpirun_ok(
            np,
            TESSERA,
            &[
                "render",
                mesh,
                "--size",
                "96x96",
                "--isosurface",
                "0.5",
                "--out",
                out,
                "--stats",
                &stats,
            ],
            t,
        );
        let stats: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&stats).expect("stats")).unwrap();
        assert_eq!(stats["tets_in"], 5000, "{mesh} on {np} ranks");
        let wall = image::open(PathBuf::from(out).join("wall.png"))
            .expect("wall.png")
            .to_rgba8()
            .into_raw();
        (wall, stats["tets_partitioned"].as_u64().unwrap())
    };
    let (want, clipped) = render(3, "synthetic:10", &d("orig"));
    assert!(clipped > 5000, "the 3 pieces hold clipped tets: {clipped}");
    // The saved pieces are `partition`'s (its median cut), as its 3-region row counts them.
    let saved_tets = rows["rows"][1]["tets"].as_u64().expect("3-region row");
    for (np, mesh, out) in [
        (3, saved.clone(), d("same")),
        (2, format!("{saved}/partition.pvtu"), d("other")),
    ] {
        let (got, parted) = render(np, &mesh, &out);
        if np == 3 {
            assert_eq!(parted, saved_tets, "the saved pieces as they were");
        }
        let max = got
            .iter()
            .zip(&want)
            .map(|(a, b)| a.abs_diff(*b))
            .max()
            .unwrap_or(0);
        assert!(
            max <= 2,
            "{np} ranks from {mesh}: max channel error {max}/255"
        );
    }
}

/// The ranks' pieces follow `--cut`: by default the fewest-crossings kd-tree, with `--cut
/// median` the paper's; the tets after clipping match `tessera partition`'s figures for the
/// same rule and 3 regions exactly.
#[test]
fn render_pieces_follow_the_cut_rule() {
    let mesh = data("heated-disk/disk_out_ref.ex2");
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("pipeline-cut");
    let partitioned = |rule: Option<&str>| -> u64 {
        let stats = dir.join(format!("stats-{}.json", rule.unwrap_or("default")));
        let (s, o) = (stats.to_string_lossy(), dir.join("out"));
        let o = o.to_string_lossy();
        let mut args = vec![&mesh as &str, "--size", "48x48", "--stats", &s, "--out", &o];
        if let Some(r) = rule {
            args.extend(["--cut", r]);
        }
        tests::mpirun_ok(
            3,
            TESSERA,
            &["render"].iter().chain(&args).copied().collect::<Vec<_>>(),
            Duration::from_secs(60),
        );
        let text = std::fs::read_to_string(&stats).expect("stats JSON");
        let v: serde_json::Value = serde_json::from_str(&text).expect("parse stats");
        v["tets_partitioned"].as_u64().expect("tets_partitioned")
    };
    let table = |rule: &str| -> u64 {
        let out = tests::mpirun_ok(
            1,
            TESSERA,
            &[
                "partition",
                &mesh,
                "--regions",
                "3",
                "--cut",
                rule,
                "--json",
            ],
            Duration::from_secs(60),
        );
        let v: serde_json::Value = serde_json::from_str(&out).expect("partition JSON");
        v["rows"][0]["tets"].as_u64().expect("tets")
    };
    let (fewest, median) = (table("fewest-crossings"), table("median"));
    // Heated disk, 3 regions: 44832 (no cell clipped) and 61492 tets when this was written.
    assert!(
        fewest < median,
        "fewest-crossings {fewest} vs median {median}"
    );
    assert_eq!(partitioned(None), fewest);
    assert_eq!(partitioned(Some("median")), median);
    assert_eq!(partitioned(Some("fewest-crossings")), fewest);
}

/// Open MPI binds a lone rank to one core; `TESSERA_BIND=auto` (the default) widens it to the
/// host's cores and sizes the worker pool to them, `keep` leaves one core and one thread.
#[test]
fn a_rank_bound_to_one_core_widens_unless_told_to_keep() {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("pipeline-bind");
    std::fs::create_dir_all(&dir).expect("dir");
    let threads = |bind: &str| -> u64 {
        let stats = dir.join(format!("stats-{bind}.json"));
        let out = Command::new("timeout")
            .args(["-k", "5", "60", "mpirun", "-np", "1", "--bind-to", "core"])
            .args(["-x", &format!("TESSERA_BIND={bind}")])
            .arg(TESSERA)
            .args(["render", "synthetic:6", "--size", "32x32", "--stats"])
            .arg(&stats)
            .envs(tests::MPI_ENV)
            .output()
            .expect("run mpirun");
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&stats).expect("stats")).expect("JSON");
        v["threads"].as_u64().expect("threads")
    };
    assert_eq!(threads("keep"), 1);
    assert_eq!(threads("auto"), cores as u64);
    let (code, err) = {
        let out = Command::new("timeout")
            .args(["60", TESSERA, "render", "synthetic:4", "--size", "16x16"])
            .env("TESSERA_BIND", "loose")
            .envs(tests::MPI_ENV)
            .output()
            .expect("run tessera");
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    assert_ne!(code, Some(0));
    let lines: Vec<&str> = err.lines().filter(|l| l.starts_with("error:")).collect();
    assert_eq!(lines.len(), 1, "{err}");
    assert!(
        lines[0].contains("TESSERA_BIND") && lines[0].contains("\"loose\""),
        "{err}"
    );
}

/// A rendered scalar that is the same at every point (oxygen post's Density, the first point
/// array of its Q file) gets one warning line naming it and the other arrays, once however
/// many ranks run; an array that varies, or a `--range`, gets none.
#[test]
fn a_constant_scalar_is_warned_about_once() {
    let (xyz, q) = (
        data("oxygen-post/postxyz.bin"),
        data("oxygen-post/postq.bin"),
    );
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("pipeline-constant");
    let o = dir.join("out");
    let o = o.to_string_lossy();
    let warnings = |extra: &[&str]| -> Vec<String> {
        let mut args = vec!["render", &xyz, "--q", &q, "--size", "16x16", "--out", &o];
        args.extend(extra);
        let out = tests::mpirun(2, TESSERA, &args, Duration::from_secs(60));
        let err = String::from_utf8_lossy(&out.stderr).into_owned();
        assert!(out.status.success(), "{args:?} failed:\n{err}");
        err.lines()
            .filter(|l| l.starts_with("warning:"))
            .map(str::to_string)
            .collect()
    };
    let w = warnings(&[]);
    assert_eq!(w.len(), 1, "one warning expected: {w:?}");
    assert!(
        w[0].contains("array \"Density\" is 1 at every point")
            && w[0].contains("VelocityMagnitude"),
        "{w:?}"
    );
    assert!(warnings(&["--array", "VelocityMagnitude"]).is_empty());
    assert!(warnings(&["--range", "0,2"]).is_empty());
}

#[test]
fn a_paraview_camera_file_renders_as_its_toml() {
    // The camera file ParaView 5.11 wrote (geom's test data), and the same camera in TOML.
    let pvcc =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../geom/tests/data/paraview-5.11.pvcc");
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("pipeline-pvcc");
    std::fs::create_dir_all(&dir).unwrap();
    let toml = dir.join("view.toml");
    std::fs::write(
        &toml,
        "position = [3.5, -2.25, 7.125]\nfocal_point = [0.5, 0.25, -0.75]\n\
         view_up = [0.0, 0.96, 0.28]\nview_angle = 22.5\nparallel_scale = 1.75\n",
    )
    .unwrap();
    let render = |cam: &PathBuf, out: &str| -> image::RgbaImage {
        let o = dir.join(out);
        let (c, o) = (cam.to_string_lossy(), o.to_string_lossy());
        let args = [
            "render",
            "synthetic:6",
            "--size",
            "64x48",
            "--camera",
            &c,
            "--out",
            &o,
        ];
        let (code, _, err) = tessera(&args);
        assert_eq!(code, 0, "{args:?}: {err}");
        image::open(dir.join(out).join("wall.png"))
            .unwrap()
            .to_rgba8()
    };
    let (a, b) = (render(&pvcc, "pvcc"), render(&toml, "toml"));
    assert_eq!(
        a.as_raw(),
        b.as_raw(),
        "the .pvcc and the TOML camera differ"
    );
    let lit = a
        .pixels()
        .filter(|p| p.0[..3].iter().any(|&c| c > 16))
        .count();
    assert!(lit > 20, "the camera sees the mesh: {lit} lit pixels");
    // A broken ParaView file: one line naming the file and the place.
    let bad = dir.join("bad.pvcc");
    let text = std::fs::read_to_string(&pvcc)
        .unwrap()
        .replace("value=\"22.5\"", "value=\"wide\"");
    std::fs::write(&bad, text).unwrap();
    let b = bad.to_string_lossy();
    one_error_line(
        &["render", "synthetic:6", "--size", "16x16", "--camera", &b],
        "bad.pvcc: ParaView camera (.pvcc): line 28, column 7: <Element> value=\"wide\" is not a number",
    );
}

#[test]
fn a_saved_camera_renders_the_written_frame_again() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("pipeline-save-camera");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let p = |n: &str| dir.join(n).to_string_lossy().into_owned();
    // After these moves, three frames turning 120° each: the third is written, its camera
    // saved; a render with that camera file must give the same picture.
    let render = |out: &str, extra: &[&str]| {
        let o = p(out);
        let mut args = vec!["render", "synthetic:6", "--size", "48x40", "--out", &o];
        args.extend(extra);
        let (code, _, err) = tessera(&args);
        assert_eq!(code, 0, "{args:?}: {err}");
        image::open(dir.join(out).join("wall.png"))
            .unwrap()
            .to_rgba8()
    };
    let moves = ["--azimuth", "25", "--elevation", "35", "--dolly", "1.3"];
    let (toml, pvcc) = (p("cam.toml"), p("cam.pvcc"));
    let mut written = Vec::new();
    for (saved, out) in [(&toml, "moved-toml"), (&pvcc, "moved-pvcc")] {
        let mut extra = moves.to_vec();
        extra.extend(["--frames", "3", "--save-camera", saved]);
        written.push(render(out, &extra));
    }
    assert_eq!(written[0].as_raw(), written[1].as_raw());
    let text = std::fs::read_to_string(&pvcc).unwrap();
    assert!(
        text.starts_with("<?xml") && text.contains("<PVCameraConfiguration"),
        "{text}"
    );
    assert!(std::fs::read_to_string(&toml)
        .unwrap()
        .contains("focal_point"));
    for (saved, out) in [(&toml, "again-toml"), (&pvcc, "again-pvcc")] {
        let again = render(out, &["--camera", saved]);
        assert_eq!(
            again.as_raw(),
            written[0].as_raw(),
            "{saved} renders another picture"
        );
    }
    // Not the first frame's camera: the written frame differs from a one-frame render.
    assert_ne!(render("first", &moves).as_raw(), written[0].as_raw());
    one_error_line(
        &[
            "render",
            "synthetic:4",
            "--size",
            "16x16",
            "--save-camera",
            "/nonexistent/c.pvcc",
        ],
        "--save-camera: cannot write /nonexistent/c.pvcc",
    );
    one_error_line(
        &["view", "synthetic:4", "--save-camera", &p("view.toml")],
        "--save-camera is for `tessera render`",
    );
}
