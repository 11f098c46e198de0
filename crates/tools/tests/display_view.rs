//! `tessera view` and `tessera display` on a private Xvfb screen, driven by `--script`: what the
//! windows show equals the offscreen `tessera render` of the same camera within 2/255, and a
//! scripted `q` ends every rank with status 0. Each test starts its own Xvfb (`-displayfd`); they
//! run one at a time.

use display::xvfb::Xvfb;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Mutex;
use std::time::{Duration, Instant};

const TESSERA: &str = env!("CARGO_BIN_EXE_tessera");
/// A 2×2 wall of 160×90 tiles with 8-pixel mullions is 328×188: the screen fits it exactly.
const SCREEN: (u32, u32) = (328, 188);

/// A fresh Xvfb screen for one test, with DISPLAY pointing at it, and the lock that runs these
/// tests one at a time (their windows and DISPLAY would collide). Xvfb stops when dropped.
fn screen() -> (Xvfb, std::sync::MutexGuard<'static, ()>) {
    static LOCK: Mutex<()> = Mutex::new(());
    let guard = LOCK.lock().unwrap_or_else(|p| p.into_inner());
    let x = Xvfb::start(SCREEN.0, SCREEN.1).expect("start Xvfb");
    // Children (tessera, mpirun) inherit it; only one test runs at a time.
    std::env::set_var("DISPLAY", &x.display);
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
    assert_ne!(
        out.status.code(),
        Some(124),
        "tessera {args:?} timed out after {secs} s"
    );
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

/// An RGB8 image: width, height, rows top first.
type Rgb = (u32, u32, Vec<u8>);

fn load_rgb(p: &Path) -> Rgb {
    let img = image::open(p)
        .unwrap_or_else(|e| panic!("{}: {e}", p.display()))
        .to_rgb8();
    (img.width(), img.height(), img.into_raw())
}

/// Max channel error between the screen region at (x0, y0) and an RGB image.
fn region_error(shot: &[u8], x0: u32, y0: u32, img: &Rgb) -> u8 {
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
fn wait_for_match(x: &Xvfb, regions: &[(u32, u32, Rgb)], limit: Duration) -> Vec<u8> {
    let t = Instant::now();
    loop {
        let errs: Vec<u8> = match x.screenshot() {
            Ok(shot) => regions
                .iter()
                .map(|(x0, y0, img)| region_error(&shot, *x0, *y0, img))
                .collect(),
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
        let o = tessera(
            &[
                "render",
                "synthetic:8",
                "--size",
                "160x120",
                "--azimuth",
                az,
                "--out",
                out.to_str().unwrap_or(""),
            ],
            60,
        );
        assert_ok(&o, "tessera render");
    }
    let want = load_rgb(&dir.join("az/tile-0.png"));
    let base = load_rgb(&dir.join("base/tile-0.png"));
    let moved = want
        .2
        .iter()
        .zip(&base.2)
        .map(|(a, b)| a.abs_diff(*b))
        .max()
        .unwrap_or(0);
    assert!(
        moved > 20,
        "azimuth −10° must change the picture (max diff {moved})"
    );

    let script = dir.join("s.txt");
    std::fs::write(&script, "at 0 drag left 20 0\nat 3 key q\n").expect("script");
    let s = script.to_str().unwrap_or("");
    let child = std::thread::scope(|sc| {
        let run = sc.spawn(|| {
            tessera(
                &["view", "synthetic:8", "--size", "160x120", "--script", s],
                60,
            )
        });
        let errs = wait_for_match(&x, &[(0, 0, want.clone())], Duration::from_secs(20));
        (run.join().expect("runner"), errs)
    });
    let (out, errs) = child;
    assert_ok(&out, "tessera view");
    assert!(
        errs[0] <= 2,
        "window vs render --azimuth -10: max channel error {}",
        errs[0]
    );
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
    tests::mpirun_ok(
        4,
        TESSERA,
        &[
            "render",
            "synthetic:8",
            "--wall",
            w,
            "--azimuth",
            "-10",
            "--out",
            r,
        ],
        Duration::from_secs(60),
    );
    let regions: Vec<_> = (0..4)
        .map(|i| {
            (
                ORIGINS[i].0,
                ORIGINS[i].1,
                load_rgb(&refdir.join(format!("tile-{i}.png"))),
            )
        })
        .collect();

    let script = dir.join("s.txt");
    std::fs::write(&script, "at 0 drag left 20 0\nat 0 key h\nat 4 key q\n").expect("script");
    let s = script.to_str().unwrap_or("");
    let (out, errs) = std::thread::scope(|sc| {
        let run = sc.spawn(|| {
            tests::mpirun(
                4,
                TESSERA,
                &["display", "synthetic:8", "--wall", w, "--script", s],
                Duration::from_secs(60),
            )
        });
        let errs = wait_for_match(&x, &regions, Duration::from_secs(30));
        (run.join().expect("runner"), errs)
    });
    assert_ok(&out, "mpirun -np 4 tessera display");
    for (i, e) in errs.iter().enumerate() {
        assert!(
            *e <= 2,
            "tile {i}: window vs render --azimuth -10: max channel error {e}"
        );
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
            tests::mpirun(
                4,
                TESSERA,
                &["display", "synthetic:8", "--wall", w, "--script", s],
                Duration::from_secs(60),
            )
        });
        // Wait for the ranks (their command line names this test's script), then kill one.
        let t = Instant::now();
        let victim = loop {
            let o = Command::new("pgrep")
                .args(["-f", s])
                .output()
                .expect("pgrep");
            let ranks: Vec<u32> = String::from_utf8_lossy(&o.stdout)
                .split_whitespace()
                .filter_map(|p| p.parse().ok())
                .filter(|p: &u32| {
                    let cmd = std::fs::read(format!("/proc/{p}/cmdline")).unwrap_or_default();
                    cmd.split(|&b| b == 0)
                        .next()
                        .is_some_and(|a0| a0 == TESSERA.as_bytes())
                })
                .collect();
            if ranks.len() == 4 {
                break ranks[2];
            }
            assert!(
                t.elapsed() < Duration::from_secs(30),
                "ranks did not start: {ranks:?}"
            );
            std::thread::sleep(Duration::from_millis(200));
        };
        std::thread::sleep(Duration::from_secs(2)); // let the frame loop run
        let killed = Instant::now();
        let k = Command::new("kill")
            .args(["-TERM", &victim.to_string()])
            .status()
            .expect("kill");
        assert!(k.success());
        let out = run.join().expect("runner");
        assert!(!out.status.success(), "a killed rank is a failed job");
        let took = killed.elapsed();
        assert!(
            took < Duration::from_secs(10),
            "the job took {took:?} to end after the kill"
        );
    });
}

#[test]
fn losing_the_x_server_ends_view_without_a_hang() {
    let (_x, _g) = screen(); // one window test at a time
    let own = Xvfb::start(160, 120).expect("start a second Xvfb");
    let dir = tmp("lost-x");
    let script = dir.join("s.txt");
    std::fs::write(&script, "at 120 key q\n").expect("script");
    let mut child = Command::new("timeout")
        .args([
            "-k",
            "3",
            "60",
            TESSERA,
            "view",
            "synthetic:8",
            "--size",
            "160x120",
            "--script",
        ])
        .arg(&script)
        .env("DISPLAY", &own.display)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("run tessera view");
    std::thread::sleep(Duration::from_secs(3));
    assert!(
        child.try_wait().expect("wait").is_none(),
        "view ended before the X server went away"
    );
    let t = Instant::now();
    drop(own);
    let status = loop {
        if let Some(s) = child.try_wait().expect("wait") {
            break s;
        }
        assert!(
            t.elapsed() < Duration::from_secs(10),
            "view still running 10 s after its X server died"
        );
        std::thread::sleep(Duration::from_millis(100));
    };
    assert_ne!(status.code(), Some(124), "view hung until the timeout");
}

/// The X id of the window titled `title`, from `xwininfo -root -tree`.
fn window_id(x: &Xvfb, title: &str) -> Option<String> {
    let o = Command::new("xwininfo")
        .args(["-display", &x.display, "-root", "-tree"])
        .output()
        .ok()?;
    let text = String::from_utf8_lossy(&o.stdout).into_owned();
    let quoted = format!("\"{title}\"");
    text.lines()
        .find(|l| l.contains(&quoted))
        .and_then(|l| l.split_whitespace().next().map(str::to_owned))
}

#[test]
fn a_wall_rank_losing_its_x_connection_ends_the_job_within_10_s() {
    let (x, _g) = screen();
    let dir = tmp("xkill");
    let wall = wall_file(&dir);
    let w = wall.to_str().unwrap_or("");
    let script = dir.join("s.txt");
    std::fs::write(&script, "at 120 key q\n").expect("script");
    let s = script.to_str().unwrap_or("");
    std::thread::scope(|sc| {
        let run = sc.spawn(|| {
            let args = ["display", "synthetic:8", "--wall", w, "--script", s];
            tests::mpirun(4, TESSERA, &args, Duration::from_secs(60))
        });
        let t = Instant::now();
        let id = loop {
            if let Some(id) = window_id(&x, "tessera — tile 3") {
                break id;
            }
            assert!(
                t.elapsed() < Duration::from_secs(30),
                "tile 3's window did not appear"
            );
            std::thread::sleep(Duration::from_millis(200));
        };
        std::thread::sleep(Duration::from_secs(1));
        let killed = Instant::now();
        let k = Command::new("xkill")
            .args(["-display", &x.display, "-id", &id])
            .output()
            .expect("xkill");
        assert!(k.status.success(), "{}", String::from_utf8_lossy(&k.stderr));
        let out = run.join().expect("runner");
        let took = killed.elapsed();
        assert!(
            took < Duration::from_secs(10),
            "the job took {took:?} to end"
        );
        assert!(
            !out.status.success(),
            "a rank that lost its display fails the job"
        );
    });
}
