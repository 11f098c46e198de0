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

/// A window's place on the screen, what it should show, and how many rows at its top the
/// status line may cover (not compared).
struct Region {
    x0: u32,
    y0: u32,
    img: Rgb,
    skip_rows: u32,
}

/// Max channel error between the screen region at (x0, y0) and an RGB image, below its
/// first `skip_rows` rows.
fn region_error(shot: &[u8], r: &Region) -> u8 {
    let (x0, y0) = (r.x0, r.y0);
    let (w, h, px) = &r.img;
    let mut err = 0u8;
    for y in r.skip_rows..*h {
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

/// The height of the status line's band in a `w`×`h` window (the display crate's layout).
fn status_band_h(w: u32, h: u32) -> u32 {
    let mut o = display::StatusOverlay::default();
    o.set_text(Some("frame 1".into()));
    o.area(w, h).expect("status font").map_or(0, |a| a.h)
}

/// Screenshots until every region matches within 2/255 or `limit` passes.
/// Returns the last errors.
fn wait_for_match(x: &Xvfb, regions: &[Region], limit: Duration) -> Vec<u8> {
    let t = Instant::now();
    loop {
        let errs: Vec<u8> = match x.screenshot() {
            Ok(shot) => regions.iter().map(|r| region_error(&shot, r)).collect(),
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
    let want = render_view(&dir, "az", "-10");
    let base = render_view(&dir, "base", "0");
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
        let region = Region {
            x0: 0,
            y0: 0,
            img: want.clone(),
            skip_rows: 0,
        };
        let errs = wait_for_match(&x, &[region], Duration::from_secs(20));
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

/// Renders synthetic:8 at 160×120 seen from `azimuth` degrees into `dir/sub/tile-0.png`.
fn render_view(dir: &Path, sub: &str, azimuth: &str) -> Rgb {
    let out = dir.join(sub);
    let o = tessera(
        &[
            "render",
            "synthetic:8",
            "--size",
            "160x120",
            "--azimuth",
            azimuth,
            "--out",
            out.to_str().unwrap_or(""),
        ],
        60,
    );
    assert_ok(&o, "tessera render");
    load_rgb(&out.join("tile-0.png"))
}

/// Runs `tessera view synthetic:8 --size 160x120` with `script` while `watch` looks at the
/// screen; returns the view's output and what `watch` returned.
fn view_while<T: Send>(
    x: &Xvfb,
    dir: &Path,
    script: &str,
    watch: impl FnOnce(&Xvfb) -> T + Send,
) -> (std::process::Output, T) {
    let path = dir.join("s.txt");
    std::fs::write(&path, script).expect("script");
    let s = path.to_str().unwrap_or("");
    std::thread::scope(|sc| {
        let run = sc.spawn(|| {
            tessera(
                &["view", "synthetic:8", "--size", "160x120", "--script", s],
                60,
            )
        });
        let seen = watch(x);
        (run.join().expect("runner"), seen)
    })
}

#[test]
fn a_drag_shows_reduced_detail_then_full_quality_within_half_a_second() {
    let (x, _g) = screen();
    let dir = tmp("lod");
    let base = render_view(&dir, "base", "0");
    let full = render_view(&dir, "az", "-10");
    let region = |img: &Rgb| Region {
        x0: 0,
        y0: 0,
        img: img.clone(),
        skip_rows: 0,
    };
    let (base_r, full_r) = (region(&base), region(&full));
    // One drag at t = 2 s, the button held until 2.5 s; screenshots from the start, as fast as
    // `import` goes.
    let script = "at 2 press left\nat 2 drag left 20 0\nat 2.5 release left\nat 8 key q\n";
    let (out, seen) = view_while(&x, &dir, script, |x| {
        let t = Instant::now();
        let (mut seen_base, mut moved, mut reduced, mut done) = (false, None, false, None);
        while t.elapsed() < Duration::from_secs(7) && done.is_none() {
            let Ok(shot) = x.screenshot() else { continue };
            let now = t.elapsed();
            if region_error(&shot, &base_r) <= 2 {
                seen_base = true;
            } else if seen_base && moved.is_none() {
                moved = Some(now);
            }
            if moved.is_some() {
                if region_error(&shot, &full_r) <= 2 {
                    done = Some(now);
                } else {
                    reduced = true;
                }
            }
        }
        (moved, reduced, done)
    });
    assert_ok(&out, "tessera view");
    let (Some(moved), Some(done)) = (seen.0, seen.2) else {
        panic!("the drag never reached full quality: {seen:?}");
    };
    assert!(seen.1, "no reduced-detail frame was seen while interacting");
    // Reduced while the button is down (0.5 s), full quality from the frame after the release:
    // plus a frame and a screenshot's latency.
    let took = done.saturating_sub(moved);
    eprintln!("full quality {took:?} after the first moved frame");
    assert!(
        took < Duration::from_millis(1200),
        "full quality {took:?} after the first moved frame"
    );
}

/// The `detail reduced|full: frame N started at S s, presented at T s` lines of a run:
/// (reduced, T).
fn detail_lines(stderr: &str) -> Vec<(bool, f64)> {
    stderr
        .lines()
        .filter_map(|l| {
            let (level, rest) = l.trim().strip_prefix("detail ")?.split_once(": frame ")?;
            let (_, at) = rest.split_once(", presented at ")?;
            let t: f64 = at.strip_suffix(" s")?.parse().ok()?;
            Some((level == "reduced", t))
        })
        .collect()
}

#[test]
fn the_release_gives_full_quality_at_once_and_a_drag_without_press_holds_briefly() {
    let (_x, _g) = screen();
    let dir = tmp("release");
    let script = dir.join("s.txt");
    std::fs::write(
        &script,
        "at 0 key h\nat 1 press left\nat 1 drag left 20 0\nat 2 release left\n\
         at 3 drag left 20 0\nat 4.5 key q\n",
    )
    .expect("script");
    let s = script.to_str().unwrap_or("");
    let out = tessera(
        &["view", "synthetic:8", "--size", "160x120", "--script", s],
        60,
    );
    assert_ok(&out, "tessera view");
    let stderr = String::from_utf8_lossy(&out.stderr);
    let lines = detail_lines(&stderr);
    // The first frame, then each gesture: its first reduced frame and the full one after it.
    let levels: Vec<bool> = lines.iter().map(|l| l.0).collect();
    assert_eq!(levels, [false, true, false, true, false], "{stderr}");
    let (pressed, released) = (lines[1].1, lines[2].1);
    assert!(pressed >= 1.0, "reduced before the press: {lines:?}");
    // Reduced while the button stays down without moving (the old fixed hold gave full quality
    // at 1.5 s), full from the frame after the release (frames here take milliseconds).
    assert!(
        (2.0..2.4).contains(&released),
        "full quality at {released} s after a release at 2 s"
    );
    // A drag without a press: reduced for the short hold, then full.
    let hold = display::controller::INTERACTION_HOLD_S;
    let (moved, full) = (lines[3].1, lines[4].1);
    assert!(moved >= 3.0, "{lines:?}");
    assert!(
        full >= 3.0 + hold && full < 3.0 + hold + 0.4,
        "full quality at {full} s after a drag at 3 s (hold {hold} s)"
    );
}

#[test]
fn key_h_draws_the_status_line_in_the_window() {
    let (x, _g) = screen();
    let dir = tmp("status");
    let base = render_view(&dir, "base", "0");
    let band = status_band_h(160, 120);
    let below = Region {
        x0: 0,
        y0: 0,
        img: base.clone(),
        skip_rows: band,
    };
    // Text pixels: much lighter on the screen than in the picture, in the band's rows.
    let text_pixels = |shot: &[u8]| {
        (0..band * 160)
            .filter(|&i| {
                let (sx, sy) = (i % 160, i / 160);
                let s = ((sy * SCREEN.0 + sx) * 3) as usize;
                let p = (i * 3) as usize;
                (0..3).all(|c| shot[s + c] > base.2[p + c].saturating_add(60))
            })
            .count()
    };
    let (out, seen) = view_while(&x, &dir, "at 0 key h\nat 6 key q\n", |x| {
        let t = Instant::now();
        let mut last = (255u8, 0usize);
        while t.elapsed() < Duration::from_secs(5) {
            if let Ok(shot) = x.screenshot() {
                last = (region_error(&shot, &below), text_pixels(&shot));
                if last.0 <= 2 && last.1 > 30 {
                    break;
                }
            }
        }
        last
    });
    assert_ok(&out, "tessera view");
    assert!(
        seen.0 <= 2,
        "below the status line: max channel error {}",
        seen.0
    );
    assert!(seen.1 > 30, "{} text pixels in the status band", seen.1);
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
    // The controller (tile 0) shows the status line (key h) over its top rows.
    let band = status_band_h(160, 90);
    let regions: Vec<Region> = (0..4)
        .map(|i| Region {
            x0: ORIGINS[i].0,
            y0: ORIGINS[i].1,
            img: load_rgb(&refdir.join(format!("tile-{i}.png"))),
            skip_rows: if i == 0 { band } else { 0 },
        })
        .collect();

    let script = dir.join("s.txt");
    std::fs::write(&script, "at 0 drag left 20 0\nat 0 key h\nat 4 key q\n").expect("script");
    let s = script.to_str().unwrap_or("");
    let (shown, stats) = (dir.join("shown"), dir.join("shown.json"));
    let (sh, st) = (shown.to_str().unwrap_or(""), stats.to_str().unwrap_or(""));
    let (out, errs) = std::thread::scope(|sc| {
        let run = sc.spawn(|| {
            tests::mpirun(
                4,
                TESSERA,
                &[
                    "display",
                    "synthetic:8",
                    "--wall",
                    w,
                    "--script",
                    s,
                    "--out",
                    sh,
                    "--stats",
                    st,
                ],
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
    // --out: the last full-quality frame (the dragged view), as `render` writes it; --stats:
    // every frame shown, on every rank.
    for i in 0..4 {
        let name = format!("tile-{i}.png");
        let e = max_error(
            &load_rgb(&shown.join(&name)),
            &load_rgb(&refdir.join(&name)),
        );
        assert!(e <= 2, "{name} written at the end vs render: max error {e}");
    }
    let e = max_error(
        &load_rgb(&shown.join("wall.png")),
        &load_rgb(&refdir.join("wall.png")),
    );
    assert!(
        e <= 2,
        "wall.png written at the end vs render: max error {e}"
    );
    let stats: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&stats).expect("--stats file")).unwrap();
    assert_eq!(stats["schema"], "tessera.stats/1");
    let frames = stats["frames"].as_array().expect("frames");
    assert!(frames.len() >= 2, "{} frames in 4 s", frames.len());
    assert!(frames
        .iter()
        .all(|f| f["per_rank"].as_array().map(Vec::len) == Some(4)));
}

/// The largest channel difference of two images of one size.
fn max_error(a: &Rgb, b: &Rgb) -> u8 {
    assert_eq!((a.0, a.1), (b.0, b.1), "image sizes");
    a.2.iter()
        .zip(&b.2)
        .map(|(x, y)| x.abs_diff(*y))
        .max()
        .unwrap_or(0)
}

/// Options `view` and `display` answer without a window: `--backend help` lists the backends;
/// `--frames` (a `render` option) is refused with one line.
#[test]
fn backend_help_and_frames_without_a_window() {
    for sub in ["view", "display"] {
        let o = tessera(&[sub, "synthetic:4", "--backend", "help"], 30);
        assert_ok(&o, "--backend help");
        let text = String::from_utf8_lossy(&o.stdout);
        assert!(text.contains("cpu-ray") && text.contains("auto"), "{text}");
        let o = tessera(&[sub, "synthetic:4", "--frames", "3"], 30);
        assert!(!o.status.success());
        let err = String::from_utf8_lossy(&o.stderr);
        let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
        assert_eq!(lines.len(), 1, "{err}");
        assert!(
            lines[0].starts_with("error: --frames is for `tessera render`"),
            "{err}"
        );
    }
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
            let ranks = ranks_running(s);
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
        let left = ranks_running(s);
        assert!(left.is_empty(), "ranks still running: {left:?}");
    });
}

/// The pids of `tessera` processes whose command line names `script` (this test's ranks).
fn ranks_running(script: &str) -> Vec<u32> {
    let o = Command::new("pgrep")
        .args(["-f", script])
        .output()
        .expect("pgrep");
    String::from_utf8_lossy(&o.stdout)
        .split_whitespace()
        .filter_map(|p| p.parse().ok())
        .filter(|p: &u32| {
            let cmd = std::fs::read(format!("/proc/{p}/cmdline")).unwrap_or_default();
            cmd.split(|&b| b == 0)
                .next()
                .is_some_and(|a0| a0 == TESSERA.as_bytes())
        })
        .collect()
}

#[test]
fn losing_the_x_server_ends_view_without_a_hang() {
    let (_x, _g) = screen(); // one window test at a time
    let own = Xvfb::start(160, 120).expect("start a second Xvfb");
    let own_display = own.display.clone();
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
    if let Some(st) = child.try_wait().expect("wait") {
        let mut err = String::new();
        if let Some(mut e) = child.stderr.take() {
            let _ = std::io::Read::read_to_string(&mut e, &mut err);
        }
        panic!("view ended ({st}) before the X server went away:\n{err}");
    }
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
    let mut err = String::new();
    if let Some(mut e) = child.stderr.take() {
        std::io::Read::read_to_string(&mut e, &mut err).expect("read stderr");
    }
    // The ordinary error path (status 1, one line), not Xlib's exit or a timeout.
    assert_eq!(status.code(), Some(1), "view: {status}\n{err}");
    assert_one_lost_connection_line(&err, &own_display);
}

/// The lines of `stderr` outside mpirun's boxed notices, less Xlib's complaint about requests
/// queued on a connection it already knows is dead ("Xlib: request N length L would exceed
/// buffer size."): that one only says the process went on a moment after the loss (seen once in
/// a loaded CI run, never in isolation), and less the warning mpirun's event library prints when
/// it tears down a socket that a killed rank already closed ("[warn] Epoll MOD(1) on fd N failed.
/// ...: Bad file descriptor", seen once in CI). Xlib's own exit message, which the
/// lost-connection path replaces, is still caught.
fn own_lines(stderr: &str) -> Vec<&str> {
    let mut in_box = false;
    stderr
        .lines()
        .filter(|l| {
            if l.starts_with("-----") {
                in_box = !in_box;
                return false;
            }
            let dead_queue =
                l.starts_with("Xlib: request ") && l.ends_with("would exceed buffer size.");
            let mpirun_teardown =
                l.starts_with("[warn] Epoll ") && l.ends_with("Bad file descriptor");
            !in_box && !l.trim().is_empty() && !dead_queue && !mpirun_teardown
        })
        .collect()
}

/// `stderr` is one `error:` line that names the lost X display, and nothing from Xlib.
fn assert_one_lost_connection_line(stderr: &str, display: &str) {
    let want = format!("error: lost the connection to the X server {display}");
    assert_eq!(own_lines(stderr), [want.as_str()], "stderr:\n{stderr}");
}

/// Under mpirun: nothing from Xlib, and the only line (if rank 0 printed it before mpirun
/// ended the job on another rank's exit status) names the lost X display.
fn assert_lost_connection_under_mpirun(stderr: &str, display: &str) {
    let want = format!("error: lost the connection to the X server {display}");
    let own = own_lines(stderr);
    assert!(
        own.len() <= 1 && own.iter().all(|l| *l == want),
        "stderr:\n{stderr}"
    );
}

#[test]
fn losing_the_x_server_ends_a_2_rank_display_within_10_s() {
    let (_x, _g) = screen(); // one window test at a time
    let own = Xvfb::start(SCREEN.0, SCREEN.1).expect("start a second Xvfb");
    let own_display = own.display.clone();
    let dir = tmp("lost-x-2");
    let p = dir.join("wall.toml");
    let mut text = String::new();
    for (i, (x, y)) in ORIGINS[..2].iter().enumerate() {
        text += &format!(
            "[[tile]]\nid = {i}\nviewport = [{x}, {y}, 160, 90]\ndisplay_rank = {i}\nwindow = [{x}, {y}, 160, 90]\n\n"
        );
    }
    std::fs::write(&p, text).expect("wall file");
    let script = dir.join("s.txt");
    std::fs::write(&script, "at 120 key q\n").expect("script");
    let (w, s) = (p.to_str().unwrap_or(""), script.to_str().unwrap_or(""));
    // Children inherit DISPLAY; the lock above keeps other tests from seeing this one.
    std::env::set_var("DISPLAY", &own_display);
    std::thread::scope(|sc| {
        let run = sc.spawn(|| {
            let args = ["display", "synthetic:8", "--wall", w, "--script", s];
            tests::mpirun(2, TESSERA, &args, Duration::from_secs(60))
        });
        let t = Instant::now();
        while window_id(&own, "tessera — tile 1").is_none() {
            assert!(t.elapsed() < Duration::from_secs(30), "no window appeared");
            std::thread::sleep(Duration::from_millis(200));
        }
        std::thread::sleep(Duration::from_secs(1));
        let killed = Instant::now();
        drop(own);
        let out = run.join().expect("runner");
        let took = killed.elapsed();
        assert!(
            took < Duration::from_secs(10),
            "the job took {took:?} to end"
        );
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{}\n{err}", out.status);
        assert_lost_connection_under_mpirun(&err, &own_display);
    });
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
        assert_lost_connection_under_mpirun(&String::from_utf8_lossy(&out.stderr), &x.display);
    });
}
