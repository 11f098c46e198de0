//! `tessera view` and `tessera display` on a private Xvfb screen, driven by `--script`: what the
//! windows show equals the offscreen `tessera render` of the same camera within 2/255, and a
//! scripted `q` ends every rank with status 0. All tests share one Xvfb screen, one at a time.

use display::xvfb::Xvfb;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::{Mutex, OnceLock};
use std::time::{Duration, Instant};

const TESSERA: &str = "/work/main/target/debug/dstand";
/// A 2×2 wall of 160×90 tiles with 8-pixel mullions is 328×188: the screen fits it exactly.
const SCREEN: (u32, u32) = (328, 188);

/// The shared screen (DISPLAY set for every child) and the lock that keeps windows apart.
fn screen() -> (&'static Xvfb, std::sync::MutexGuard<'static, ()>) {
    static X: OnceLock<Xvfb> = OnceLock::new();
    static LOCK: Mutex<()> = Mutex::new(());
    let guard = LOCK.lock().unwrap_or_else(|p| p.into_inner());
    let x = X.get_or_init(|| {
        let x = Xvfb::start(SCREEN.0, SCREEN.1).expect("start Xvfb");
        // Set once, before any child starts, while holding the lock.
        std::env::set_var("DISPLAY", &x.display);
        x
    });
    (x, guard)
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("tessera-display-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

/// Runs `tessera ARGS` (no MPI launcher), killed after `secs`.
fn tessera(args: &[&str], secs: u32) -> std::process::Output {
    let out = Command::new("timeout")
        .args(["-k", "3", &secs.to_string(), TESSERA])
        .args(args)
        .output()
        .expect("run tessera");
    assert_ne!(out.status.code(), Some(124), "tessera {args:?} timed out after {secs} s");
    out
}

fn assert_ok(out: &std::process::Output, what: &str) {
    assert!(
        out.status.success(),
        "{what} failed ({})\nstdout:\n{}\nstderr:\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

fn load_rgb(p: &Path) -> (u32, u32, Vec<u8>) {
    let img = image::open(p).unwrap_or_else(|e| panic!("{}: {e}", p.display())).to_rgb8();
    (img.width(), img.height(), img.into_raw())
}

/// Max channel error between the screen region at (x0, y0) and an RGB image.
fn region_error(shot: &[u8], x0: u32, y0: u32, img: &(u32, u32, Vec<u8>)) -> u8 {
    let (w, h, px) = img;
    let mut err = 0u8;
    for y in 0..*h {
        for x in 0..*w {
            let s = (((y0 + y) * SCREEN.0 + x0 + x) * 3) as usize;
            let i = ((y * w + x) * 3) as usize;
            for c in 0..3 {
                err = err.max(shot[s + c].abs_diff(px[i + c]));
            }
        }
    }
    err
}

/// Screenshots until every (x, y, image) region matches within 2/255 or `limit` passes.
/// Returns the last errors.
fn wait_for_match(x: &Xvfb, regions: &[(u32, u32, (u32, u32, Vec<u8>))], limit: Duration) -> Vec<u8> {
    let t = Instant::now();
    loop {
        let errs: Vec<u8> = match x.screenshot() {
            Ok(shot) => regions.iter().map(|(x0, y0, img)| region_error(&shot, *x0, *y0, img)).collect(),
            Err(_) => vec![255; regions.len()],
        };
        if errs.iter().all(|&e| e <= 2) || t.elapsed() > limit {
            return errs;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
}

#[test]
fn view_scripted_drag_shows_render_azimuth_and_q_exits_0() {
    let (x, _g) = screen();
    let dir = tmp("view");
    // Reference tiles: a 20-pixel left drag is azimuth −10° (0.5°/px, ParaView's direction).
    for (az, sub) in [("-10", "az"), ("0", "base")] {
        let out = dir.join(sub);
        let o = tessera(&["render", "synthetic:8", "--size", "160x120", "--azimuth", az, "--out", out.to_str().unwrap_or("")], 60);
        assert_ok(&o, "tessera render");
    }
    let want = load_rgb(&dir.join("az/tile-0.png"));
    let base = load_rgb(&dir.join("base/tile-0.png"));
    let moved = want.2.iter().zip(&base.2).map(|(a, b)| a.abs_diff(*b)).max().unwrap_or(0);
    assert!(moved > 20, "azimuth −10° must change the picture (max diff {moved})");

    let script = dir.join("s.txt");
    std::fs::write(&script, "at 0 drag left 20 0\nat 3 key q\n").expect("script");
    let s = script.to_str().unwrap_or("");
    let child = std::thread::scope(|sc| {
        let run = sc.spawn(|| tessera(&["view", "synthetic:8", "--size", "160x120", "--script", s], 60));
        let errs = wait_for_match(x, &[(0, 0, want.clone())], Duration::from_secs(20));
        (run.join().expect("runner"), errs)
    });
    let (out, errs) = child;
    assert_ok(&out, "tessera view");
    assert!(errs[0] <= 2, "window vs render --azimuth -10: max channel error {}", errs[0]);
}

/// A 2×2 wall of 160×90 tiles with 8-pixel mullions, each window on the screen where its tile
/// sits in the wall (grid tiles would be fullscreen, all on the one Xvfb monitor).
fn wall_file(dir: &Path) -> PathBuf {
    let p = dir.join("wall.toml");
    let mut text = String::new();
    for (i, (x, y)) in ORIGINS.iter().enumerate() {
        text += &format!(
            "[[tile]]\nid = {i}\nviewport = [{x}, {y}, 160, 90]\ndisplay_rank = {i}\nwindow = [{x}, {y}, 160, 90]\n\n"
        );
    }
    std::fs::write(&p, text).expect("wall file");
    p
}

const ORIGINS: [(u32, u32); 4] = [(0, 0), (168, 0), (0, 98), (168, 98)];

#[test]
fn wall_2x2_on_4_ranks_matches_render_tiles_and_q_ends_every_rank() {
    let (x, _g) = screen();
    let dir = tmp("wall");
    let wall = wall_file(&dir);
    let w = wall.to_str().unwrap_or("");
    let refdir = dir.join("ref");
    let r = refdir.to_str().unwrap_or("");
    tests::mpirun_ok(4, TESSERA, &["render", "synthetic:8", "--wall", w, "--azimuth", "-10", "--out", r], Duration::from_secs(60));
    let regions: Vec<_> = (0..4)
        .map(|i| (ORIGINS[i].0, ORIGINS[i].1, load_rgb(&refdir.join(format!("tile-{i}.png")))))
        .collect();

    let script = dir.join("s.txt");
    std::fs::write(&script, "at 0 drag left 20 0\nat 0 key h\nat 4 key q\n").expect("script");
    let s = script.to_str().unwrap_or("");
    let (out, errs) = std::thread::scope(|sc| {
        let run = sc.spawn(|| {
            tests::mpirun(4, TESSERA, &["display", "synthetic:8", "--wall", w, "--script", s], Duration::from_secs(60))
        });
        let errs = wait_for_match(x, &regions, Duration::from_secs(30));
        (run.join().expect("runner"), errs)
    });
    assert_ok(&out, "mpirun -np 4 tessera display");
    for (i, e) in errs.iter().enumerate() {
        assert!(*e <= 2, "tile {i}: window vs render --azimuth -10: max channel error {e}");
    }
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains(" fps "), "h shows the status line: {err}");
}

#[test]
fn killing_one_rank_ends_every_rank_within_10_s() {
    let (_x, _g) = screen();
    let dir = tmp("kill");
    let wall = wall_file(&dir);
    let w = wall.to_str().unwrap_or("");
    let script = dir.join("long-script.txt");
    std::fs::write(&script, "at 120 key q\n").expect("script");
    let s = script.to_str().unwrap_or("");
    std::thread::scope(|sc| {
        let run = sc.spawn(|| {
            tests::mpirun(4, TESSERA, &["display", "synthetic:8", "--wall", w, "--script", s], Duration::from_secs(60))
        });
        // Wait for the ranks (their command line names this test's script), then kill one.
        let t = Instant::now();
        let victim = loop {
            let o = Command::new("pgrep").args(["-f", s]).output().expect("pgrep");
            let ranks: Vec<u32> = String::from_utf8_lossy(&o.stdout)
                .split_whitespace()
                .filter_map(|p| p.parse().ok())
                .filter(|p: &u32| {
                    let cmd = std::fs::read(format!("/proc/{p}/cmdline")).unwrap_or_default();
                    cmd.split(|&b| b == 0).next().is_some_and(|a0| a0 == TESSERA.as_bytes())
                })
                .collect();
            if ranks.len() == 4 {
                break ranks[2];
            }
            assert!(t.elapsed() < Duration::from_secs(30), "ranks did not start: {ranks:?}");
            std::thread::sleep(Duration::from_millis(200));
        };
        std::thread::sleep(Duration::from_secs(2)); // let the frame loop run
        let killed = Instant::now();
        let k = Command::new("kill").args(["-TERM", &victim.to_string()]).status().expect("kill");
        assert!(k.success());
        let out = run.join().expect("runner");
        assert!(!out.status.success(), "a killed rank is a failed job");
        let took = killed.elapsed();
        assert!(took < Duration::from_secs(10), "the job took {took:?} to end after the kill");
    });
}
