//! `tessera wall check | rankfile | preview` on the example walls. The preview references are
//! made by `tessera wall preview walls/NAME.toml --out crates/tools/tests/fixtures/wall-preview/NAME.png`;
//! a preview matches when its mean channel error is under 1/255 and no more than 0.5% of the
//! channels differ by more than 32/255 (font rasterisation may move an edge pixel). A diff
//! image is written beside the test output on failure.

use std::path::PathBuf;

mod common;
use common::run;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn wall(name: &str) -> String {
    root()
        .join("walls")
        .join(format!("{name}.toml"))
        .to_string_lossy()
        .into_owned()
}

#[test]
fn check_prints_the_layout() {
    let (ok, out, err) = run(&["wall", "check", &wall("desktop-2x2")]);
    assert!(ok, "{err}");
    assert!(
        out.starts_with("wall viewport 1296x736 px, 4 tile(s), needs at least 4 MPI rank(s)"),
        "{out}"
    );
    let row3 = out
        .lines()
        .find(|l| l.trim_start().starts_with("3 "))
        .expect("row of tile 3");
    let cols: Vec<&str> = row3.split_whitespace().collect();
    assert_eq!(&cols[..6], ["3", "656", "376", "640", "360", "3"], "{row3}");
    // The sketch shows the four tiles in reading order.
    let sketch: Vec<&str> = out
        .lines()
        .filter(|l| !l.is_empty() && l.chars().all(|c| "0123 ".contains(c)))
        .collect();
    assert!(
        sketch
            .first()
            .is_some_and(|l| l.starts_with('0') && l.trim_end().ends_with('1')),
        "{out}"
    );
    assert!(
        sketch
            .last()
            .is_some_and(|l| l.starts_with('2') && l.trim_end().ends_with('3')),
        "{out}"
    );
}

#[test]
fn check_reports_bad_files_in_one_line() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"));
    let bad = dir.join("bad-wall.toml");
    std::fs::write(&bad, "[grid]\ncolumns = 2\nrows = 1\nsize = 3\n").unwrap();
    let (ok, _, err) = run(&["wall", "check", &bad.to_string_lossy()]);
    assert!(!ok);
    let lines: Vec<&str> = err.lines().collect();
    assert_eq!(lines.len(), 1, "{err}");
    assert!(
        lines[0].starts_with("error: ")
            && lines[0].contains("bad-wall.toml:4:")
            && lines[0].contains("size"),
        "{err}"
    );
}

#[test]
fn rankfile_places_display_ranks_on_their_hosts() {
    let (ok, out, err) = run(&["wall", "rankfile", &wall("powerwall-4x3"), "--ranks", "14"]);
    assert!(ok, "{err}");
    let lines: Vec<&str> = out.lines().filter(|l| l.starts_with("rank ")).collect();
    assert_eq!(lines.len(), 14);
    assert_eq!(lines[0], "rank 0=wall01 slot=0");
    assert_eq!(lines[11], "rank 11=wall12 slot=0");
    // Render-only ranks go round robin over the hosts, on their next free slot.
    assert_eq!(lines[12], "rank 12=wall01 slot=1");
    assert_eq!(lines[13], "rank 13=wall02 slot=1");
    let (ok, _, err) = run(&["wall", "rankfile", &wall("powerwall-4x3"), "--ranks", "8"]);
    assert!(!ok && err.contains("only 8 MPI ranks"), "{err}");
}

#[test]
fn previews_match_references() {
    let out_dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("wall-preview");
    std::fs::create_dir_all(&out_dir).unwrap();
    for name in ["single", "desktop-2x2", "powerwall-4x3", "irregular"] {
        let out = out_dir.join(format!("{name}.png"));
        let (ok, _, err) = run(&[
            "wall",
            "preview",
            &wall(name),
            "--out",
            &out.to_string_lossy(),
        ]);
        assert!(ok, "{err}");
        let got = image::open(&out).unwrap().to_rgba8();
        let want = image::open(root().join(format!(
            "crates/tools/tests/fixtures/wall-preview/{name}.png"
        )))
        .unwrap()
        .to_rgba8();
        assert_eq!(got.dimensions(), want.dimensions(), "{name}");
        let (mut sum, mut big) = (0u64, 0usize);
        let mut diff = image::RgbaImage::new(got.width(), got.height());
        for ((a, b), d) in got.pixels().zip(want.pixels()).zip(diff.pixels_mut()) {
            let m = (0..4).map(|k| a.0[k].abs_diff(b.0[k])).max().unwrap_or(0);
            for k in 0..4 {
                let e = a.0[k].abs_diff(b.0[k]);
                sum += e as u64;
                big += (e > 32) as usize;
            }
            *d = image::Rgba([m, m, m, 255]);
        }
        let n = (got.width() * got.height() * 4) as f64;
        let (mean, share) = (sum as f64 / n, big as f64 / n);
        if mean >= 1.0 || share > 0.005 {
            let p = out_dir.join(format!("{name}.diff.png"));
            diff.save(&p).unwrap();
            panic!("{name}: preview differs from its reference (mean {mean:.3}/255, {:.3}% over 32/255); diff in {}", share * 100.0, p.display());
        }
    }
}
