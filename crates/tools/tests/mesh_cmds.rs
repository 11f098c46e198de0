//! `tessera info`, `generate` and `convert` through the binary: counts and ranges in the
//! tessera.info/1 JSON, round trips through every .vtu encoding, and one-line errors.

use std::path::PathBuf;

mod common;
use common::run;

fn data(rel: &str) -> String {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data")
        .join(rel)
        .to_string_lossy()
        .into_owned()
}

fn info(args: &[&str]) -> serde_json::Value {
    let mut a = vec!["info"];
    a.extend_from_slice(args);
    a.push("--json");
    let (ok, out, err) = run(&a);
    assert!(ok, "{err}");
    serde_json::from_str(&out).expect("info JSON")
}

#[test]
fn info_json_of_real_files() {
    let v = info(&[
        &data("blunt-fin/bluntfinxyz.bin"),
        "--q",
        &data("blunt-fin/bluntfinq.bin"),
    ]);
    assert_eq!(v["schema"], "tessera.info/1");
    assert_eq!(v["tets"], 187_395);
    assert_eq!(v["points"], 40 * 32 * 32);
    assert_eq!(v["cells"]["HEXAHEDRON"], 39 * 31 * 31);
    assert_eq!(v["degenerate_tets"], 77);
    let density = v["arrays"]
        .as_array()
        .unwrap()
        .iter()
        .find(|a| a["name"] == "Density")
        .expect("Density");
    let r = density["range"].as_array().unwrap();
    assert!(
        (r[0].as_f64().unwrap() - 0.1926).abs() < 1e-4
            && (r[1].as_f64().unwrap() - 4.9775).abs() < 1e-4,
        "{r:?}"
    );
    let d = info(&[&data("heated-disk/disk_out_ref.ex2")]);
    assert_eq!(d["tets"], 44_832);
    assert_eq!(d["points"], 8_499);
    let o = info(&[&data("oxygen-post/post.vtk")]);
    assert_eq!(o["tets"], 8_750);
}

#[test]
fn generate_and_convert_round_trip() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("mesh-cmds");
    std::fs::create_dir_all(&dir).unwrap();
    let want = info(&["synthetic:6"]);
    assert_eq!(want["tets"], 6 * 6 * 6 * 5);
    for enc in ["raw", "base64", "binary", "ascii"] {
        for comp in ["none", "zlib", "lz4"] {
            let out = dir
                .join(format!("s6-{enc}-{comp}.vtu"))
                .to_string_lossy()
                .into_owned();
            let (ok, _, err) = run(&[
                "generate",
                "synthetic:6",
                "--out",
                &out,
                "--encoding",
                enc,
                "--compress",
                comp,
            ]);
            assert!(ok, "{enc}/{comp}: {err}");
            let got = info(&[&out]);
            assert_eq!(got["tets"], want["tets"], "{enc}/{comp}");
            assert_eq!(got["points"], want["points"], "{enc}/{comp}");
            assert_eq!(got["bounds"], want["bounds"], "{enc}/{comp}");
            assert_eq!(
                got["arrays"][0]["range"], want["arrays"][0]["range"],
                "{enc}/{comp}"
            );
        }
    }
    let vtu = dir.join("post.vtu").to_string_lossy().into_owned();
    let (ok, _, err) = run(&["convert", &data("oxygen-post/post.vtk"), &vtu]);
    assert!(ok, "{err}");
    assert_eq!(info(&[&vtu])["tets"], 8_750);
}

#[test]
fn bad_files_give_one_error_line() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("mesh-cmds-bad");
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("broken.vtk");
    std::fs::write(&bad, "# vtk DataFile Version 3.0\nbroken\nASCII\nDATASET UNSTRUCTURED_GRID\nPOINTS 99999999 float\n1 2 3\n").unwrap();
    let b = bad.to_string_lossy().into_owned();
    for args in [
        vec!["info", b.as_str()],
        vec!["info", "/no/such/file.vtu"],
        vec!["info", "synthetic:0"],
        vec!["generate", "/tmp/x.vtk", "--out", "/tmp/y.vtu"],
    ] {
        let (ok, _, err) = run(&args);
        assert!(!ok, "{args:?}");
        assert_eq!(err.lines().count(), 1, "{args:?}: {err}");
        assert!(err.starts_with("error: "), "{args:?}: {err}");
    }
    let (_, _, err) = run(&["info", &b]);
    assert!(err.contains("broken.vtk"), "{err}");
}

/// The text summary marks an array with one value everywhere (oxygen post's Density), which
/// the volume shows as nothing under the default opacity ramp; a varying one is not marked.
#[test]
fn info_marks_a_constant_array() {
    let (xyz, q) = (
        data("oxygen-post/postxyz.bin"),
        data("oxygen-post/postq.bin"),
    );
    let (ok, out, err) = run(&["info", &xyz, "--q", &q]);
    assert!(ok, "{err}");
    let line = |name: &str| {
        out.lines()
            .find(|l| l.starts_with(&format!("array    {name} ")))
            .unwrap_or_else(|| panic!("no {name} line in:\n{out}"))
            .to_string()
    };
    assert!(line("Density").ends_with("1 .. 1 (constant)"), "{out}");
    assert!(!line("Pressure").contains("constant"), "{out}");
}
