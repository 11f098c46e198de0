//! The browser panel end to end: `tessera view --panel` on a private Xvfb screen, driven by
//! headless Chromium (Playwright's `playwright-core` with Debian's chromium, the script in
//! crates/panel/e2e/). After the page drags an opacity node, loads a preset, and loads its saved
//! transfer function back, the window must show what `tessera render --tf SAVED` renders
//! offscreen (max channel error ≤ 2/255); the downloaded wall screenshot must too. A diff PNG is
//! written on failure. A second test drives a 2-rank wall (the controller on rank 1) over the
//! WebSocket directly: a changed transfer function reaches every rank in the same frame.

use display::xvfb::Xvfb;
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

const TESSERA: &str = env!("CARGO_BIN_EXE_tessera");
const SIZE: (u32, u32) = (160, 120);
const MESH: &str = "synthetic:12";

fn e2e_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../panel/e2e")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("tessera-panel-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

/// Kills a child on drop (SIGTERM first, so that `timeout` passes it on to its command).
struct Reap(Child);

impl Drop for Reap {
    fn drop(&mut self) {
        let _ = Command::new("kill")
            .args(["-TERM", &self.0.id().to_string()])
            .status();
        let t = Instant::now();
        while t.elapsed() < Duration::from_secs(5) {
            if let Ok(Some(_)) = self.0.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// The lines a child writes on `out`, through a channel (so that reads can time out).
fn lines(out: impl std::io::Read + Send + 'static) -> mpsc::Receiver<String> {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for l in BufReader::new(out).lines().map_while(Result::ok) {
            if tx.send(l).is_err() {
                break;
            }
        }
    });
    rx
}

/// `tessera render MESH --size 160x120 [--tf FILE] [--camera FILE] --out DIR`: the tile as
/// RGB8.
fn render(dir: &Path, tf: Option<&str>, camera: Option<&str>) -> Vec<u8> {
    let mut args = vec!["render", MESH, "--size", "160x120"];
    if let Some(f) = tf {
        args.extend(["--tf", f]);
    }
    if let Some(c) = camera {
        args.extend(["--camera", c]);
    }
    let out = Command::new("timeout")
        .args(["-k", "3", "60", TESSERA])
        .args(&args)
        .args(["--out", dir.to_str().unwrap_or("")])
        .output()
        .expect("run tessera render");
    assert!(
        out.status.success(),
        "tessera {args:?} failed ({}): {}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    rgb(&dir.join("tile-0.png"))
}

fn rgb(p: &Path) -> Vec<u8> {
    let img = image::open(p)
        .unwrap_or_else(|e| panic!("{}: {e}", p.display()))
        .to_rgb8();
    assert_eq!((img.width(), img.height()), SIZE, "{}", p.display());
    img.into_raw()
}

fn max_err(a: &[u8], b: &[u8]) -> u8 {
    a.iter()
        .zip(b)
        .map(|(x, y)| x.abs_diff(*y))
        .max()
        .unwrap_or(255)
}

/// Screenshots until the screen equals `want` within 2/255 or 20 s pass; on failure writes the
/// screen and a diff (×8) beside `name` and panics.
fn expect_screen(x: &Xvfb, want: &[u8], dir: &Path, name: &str) -> Vec<u8> {
    let t = Instant::now();
    let mut last = Vec::new();
    while t.elapsed() < Duration::from_secs(20) {
        if let Ok(shot) = x.screenshot() {
            if max_err(&shot, want) <= 2 {
                return shot;
            }
            last = shot;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    let save = |file: &str, px: Vec<u8>| {
        let p = dir.join(file);
        if let Some(img) = image::RgbImage::from_raw(SIZE.0, SIZE.1, px) {
            let _ = img.save(&p);
        }
        p
    };
    let err = max_err(&last, want);
    let diff: Vec<u8> = last
        .iter()
        .zip(want)
        .map(|(a, b)| a.abs_diff(*b).saturating_mul(8))
        .collect();
    let d = save(&format!("diff-{name}.png"), diff);
    save(&format!("screen-{name}.png"), last);
    panic!(
        "{name}: the window differs from `tessera render --tf` by {err}/255 (diff: {})",
        d.display()
    );
}

#[test]
fn panel_drag_preset_and_saved_tf_match_render_offscreen() {
    let e2e = e2e_dir();
    assert!(
        e2e.join("node_modules/playwright-core").is_dir(),
        "{} has no node_modules/playwright-core: run `cargo xtask setup` (it runs `npm ci` there)",
        e2e.display()
    );
    let x = Xvfb::start(SIZE.0, SIZE.1).expect("start Xvfb");
    let dir = tmp("e2e");
    let base = render(&dir.join("base"), None, None);

    let mut view = Command::new("timeout")
        .args(["-k", "3", "150", TESSERA, "view", MESH, "--size", "160x120"])
        .arg("--panel")
        .env("DISPLAY", &x.display)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("start tessera view");
    let view_out = lines(view.stdout.take().expect("stdout"));
    let mut view = Reap(view);
    let first = view_out
        .recv_timeout(Duration::from_secs(60))
        .expect("tessera view prints the panel's URL");
    let url = first
        .strip_prefix("panel: ")
        .unwrap_or_else(|| panic!("first line {first:?} is not `panel: URL`"))
        .to_string();
    assert!(
        url.starts_with("http://127.0.0.1:") && url.contains("/?token="),
        "{url}"
    );

    let mut node = Command::new("node")
        .arg(e2e.join("panel_e2e.mjs"))
        .args([url.as_str(), dir.to_str().unwrap_or("")])
        .env("PLAYWRIGHT_SKIP_BROWSER_DOWNLOAD", "1")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("run node (apt-get install nodejs, or cargo xtask setup)");
    let script = lines(node.stdout.take().expect("stdout"));
    let mut to_script = node.stdin.take().expect("stdin");
    let _node = Reap(node);

    let mut dragged: Option<Vec<u8>> = None;
    let mut dragged_tf = String::new();
    let mut cameras = 0;
    let mut last_ref = base.clone();
    let t = Instant::now();
    loop {
        let left = Duration::from_secs(120).saturating_sub(t.elapsed());
        let line = script
            .recv_timeout(left)
            .unwrap_or_else(|_| panic!("the panel script stopped answering"));
        let mut words = line.splitn(3, ' ');
        match (words.next(), words.next(), words.next()) {
            (Some("STEP"), Some(step), file) => {
                let file = file.unwrap_or("").trim();
                let out = dir.join(format!("ref-{step}"));
                let want = match step {
                    "reload" => dragged.clone().expect("reload after drag"),
                    // The camera saved from the panel, over the reloaded function of the drag.
                    "camera" => render(&out, Some(dragged_tf.as_str()), Some(file)),
                    _ => render(&out, Some(file), None),
                };
                if step == "drag" {
                    let moved = max_err(&want, &base);
                    assert!(moved > 20, "the drag must change the picture ({moved})");
                    dragged = Some(want.clone());
                    dragged_tf = file.to_string();
                }
                if step == "camera" {
                    let turned = max_err(&want, dragged.as_deref().unwrap_or(&base));
                    assert!(turned > 20, "the camera must change the picture ({turned})");
                    cameras += 1;
                }
                expect_screen(&x, &want, &dir, step);
                last_ref = want;
                writeln!(to_script, "next").expect("answer the script");
            }
            (Some("SHOT"), Some(file), _) => {
                let e = max_err(&rgb(Path::new(file)), &last_ref);
                assert!(e <= 2, "the downloaded wall screenshot differs by {e}/255");
            }
            (Some("DONE"), ..) => break,
            (Some("FAIL"), ..) => panic!("panel script: {line}"),
            _ => eprintln!("script: {line}"),
        }
    }
    assert!(dragged.is_some(), "the script skipped the drag");
    assert_eq!(cameras, 1, "the script skipped the camera step");
    // The job survived everything, including the invalid message.
    assert!(
        matches!(view.0.try_wait(), Ok(None)),
        "tessera view ended early"
    );
}

/// An HTTP GET on the panel: the body of a 200 answer.
fn http_get(addr: &str, path: &str) -> Vec<u8> {
    let mut s = std::net::TcpStream::connect(addr).expect("connect to the panel");
    s.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
    write!(
        s,
        "GET {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n"
    )
    .unwrap();
    let mut resp = Vec::new();
    std::io::Read::read_to_end(&mut s, &mut resp).expect("read the answer");
    let head_end = resp
        .windows(4)
        .position(|w| w == b"\r\n\r\n")
        .expect("an HTTP answer");
    let head = String::from_utf8_lossy(&resp[..head_end]).into_owned();
    assert!(head.starts_with("HTTP/1.1 200"), "GET {path}: {head}");
    resp[head_end + 4..].to_vec()
}

fn ws_next(ws: &mut tungstenite::WebSocket<std::net::TcpStream>, kind: &str) -> serde_json::Value {
    loop {
        if let tungstenite::Message::Text(t) = ws.read().expect("a message from the panel") {
            let v: serde_json::Value = serde_json::from_str(t.as_str()).expect("JSON");
            if v["type"] == kind {
                return v;
            }
        }
    }
}

#[test]
fn panel_change_reaches_every_rank_of_a_wall_in_one_frame() {
    use tungstenite::client::IntoClientRequest;
    let x = Xvfb::start(160, 60).expect("start Xvfb");
    let dir = tmp("wall");
    let wall = dir.join("wall.toml");
    std::fs::write(
        &wall,
        "[[tile]]\nid = 0\nviewport = [0, 0, 80, 60]\ndisplay_rank = 0\nwindow = [0, 0, 80, 60]\n\n\
         [[tile]]\nid = 1\nviewport = [80, 0, 80, 60]\ndisplay_rank = 1\nwindow = [80, 0, 80, 60]\n\
         controller = true\n",
    )
    .expect("wall file");
    let (w, d) = (wall.to_str().unwrap_or(""), dir.to_str().unwrap_or(""));
    // Each rank notes its pid and its stdout in DIR (exec keeps the pid).
    let rank_cmd = format!(
        "echo $$ > {d}/pid.$OMPI_COMM_WORLD_RANK; DISPLAY={} exec {TESSERA} display synthetic:8 \
         --wall {w} --panel > {d}/out.$OMPI_COMM_WORLD_RANK 2> {d}/err.$OMPI_COMM_WORLD_RANK",
        x.display
    );
    std::thread::scope(|sc| {
        let job = sc.spawn(|| tests::mpirun(2, "sh", &["-c", &rank_cmd], Duration::from_secs(90)));
        let stop = || {
            for r in 0..2 {
                if let Ok(pid) = std::fs::read_to_string(dir.join(format!("pid.{r}"))) {
                    let _ = Command::new("kill").args(["-TERM", pid.trim()]).status();
                }
            }
        };
        struct Stop<F: Fn()>(F);
        impl<F: Fn()> Drop for Stop<F> {
            fn drop(&mut self) {
                (self.0)()
            }
        }
        let _stop = Stop(stop);

        // The controller is rank 1: its stdout has the URL; rank 0 prints none.
        let t = Instant::now();
        let url = loop {
            let text = std::fs::read_to_string(dir.join("out.1")).unwrap_or_default();
            if let Some(u) = text.lines().find_map(|l| l.strip_prefix("panel: ")) {
                break u.to_string();
            }
            if t.elapsed() > Duration::from_secs(60) {
                let err = |r: usize| std::fs::read_to_string(dir.join(format!("err.{r}")));
                panic!("no panel URL from rank 1: {:?} {:?}", err(0), err(1));
            }
            std::thread::sleep(Duration::from_millis(100));
        };
        let rank0 = std::fs::read_to_string(dir.join("out.0")).unwrap_or_default();
        assert!(
            !rank0.contains("panel:"),
            "only the controller serves: {rank0}"
        );
        let rest = url.strip_prefix("http://").expect("http URL");
        let (addr, query) = rest.split_once('/').expect("URL path");
        let token = query.strip_prefix("?token=").expect("token");
        let page = String::from_utf8(http_get(addr, &format!("/{query}"))).unwrap();
        let port = page
            .split("window.TESSERA_WS_PORT = ")
            .nth(1)
            .and_then(|r| r.split(';').next())
            .expect("the WebSocket port in the page");
        let host = addr.rsplit_once(':').map_or(addr, |(h, _)| h);
        let mut req = format!("ws://{host}:{port}/?token={token}")
            .into_client_request()
            .unwrap();
        req.headers_mut()
            .insert("Origin", format!("http://{addr}").parse().unwrap());
        let stream = std::net::TcpStream::connect(format!("{host}:{port}")).unwrap();
        stream
            .set_read_timeout(Some(Duration::from_secs(30)))
            .unwrap();
        let (mut ws, _) = tungstenite::client(req, stream).expect("WebSocket upgrade");
        let hello = ws_next(&mut ws, "hello");
        assert_eq!(
            (hello["ranks"].as_u64(), hello["tiles"].as_u64()),
            (Some(2), Some(2))
        );
        let hist: u64 = hello["histogram"]
            .as_array()
            .expect("histogram")
            .iter()
            .filter_map(|v| v.as_u64())
            .sum();
        assert!(hist >= 9 * 9 * 9, "every point is counted: {hist}");
        let mut tf = ws_next(&mut ws, "state")["tf"].clone();
        let last = tf["opacity"].as_array().map_or(0, |a| a.len()) - 1;
        tf["opacity"][last]["opacity"] = 0.3.into();
        tf["color_space"] = "HSV".into();
        let msg = serde_json::json!({"type": "set_tf", "tf": tf, "id": 1});
        ws.send(tungstenite::Message::text(msg.to_string()))
            .unwrap();
        let applied = ws_next(&mut ws, "applied");
        assert_eq!(applied["id"].as_u64(), Some(1), "{applied}");
        let f = applied["frame"].as_u64().expect("frame");
        loop {
            let s = ws_next(&mut ws, "status");
            if s["frame"].as_u64().unwrap_or(0) > f && s["lod"] == "full" {
                break;
            }
        }
        let saved = dir.join("saved.toml");
        std::fs::write(&saved, http_get(addr, &format!("/tf.toml?token={token}"))).unwrap();
        let shot = dir.join("shot.png");
        std::fs::write(
            &shot,
            http_get(addr, &format!("/screenshot.png?token={token}")),
        )
        .unwrap();
        drop(_stop);
        let _ = job.join();

        let refdir = dir.join("ref");
        let (s, r) = (saved.to_str().unwrap_or(""), refdir.to_str().unwrap_or(""));
        tests::mpirun_ok(
            2,
            TESSERA,
            &["render", "synthetic:8", "--wall", w, "--tf", s, "--out", r],
            Duration::from_secs(60),
        );
        let load = |p: &Path| image::open(p).expect("PNG").to_rgb8().into_raw();
        let (want, got) = (load(&refdir.join("wall.png")), load(&shot));
        assert_eq!(want.len(), got.len(), "wall sizes");
        let e = max_err(&want, &got);
        assert!(
            e <= 2,
            "the panel's wall screenshot differs from render --tf by {e}/255"
        );
        let base = dir.join("base");
        let b = base.to_str().unwrap_or("");
        tests::mpirun_ok(
            2,
            TESSERA,
            &["render", "synthetic:8", "--wall", w, "--out", b],
            Duration::from_secs(60),
        );
        let moved = max_err(&load(&base.join("wall.png")), &got);
        assert!(moved > 20, "the change must show ({moved})");
    });
}
