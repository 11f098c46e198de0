//! The panel's servers over real sockets: the token on every HTTP request and on the
//! WebSocket, the Origin check, malformed and invalid messages answered with an error while the
//! session (and the job) go on, commands and downloads reaching the display loop's side.

use panel::{Command, Event, Export, Hello, Panel, ServerMsg, Status};
use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::time::{Duration, Instant};
use tungstenite::client::IntoClientRequest;
use tungstenite::{Message, WebSocket};

fn hello() -> Hello {
    Hello {
        presets: vec!["Cool to Warm".into(), "Jet".into()],
        data_range: [0.0, 2.0],
        histogram: vec![3, 1, 4, 1],
        ranks: 1,
        tiles: 1,
        wall: [160, 120],
    }
}

fn start() -> Panel {
    Panel::start(None, hello()).expect("start the panel")
}

/// One raw HTTP/1.1 request; the whole response text.
fn raw(addr: SocketAddr, request: &str) -> String {
    let mut s = TcpStream::connect(addr).expect("connect");
    s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    s.write_all(request.as_bytes()).expect("write");
    let mut out = Vec::new();
    let _ = s.read_to_end(&mut out);
    String::from_utf8_lossy(&out).into_owned()
}

fn get(addr: SocketAddr, path: &str) -> String {
    raw(
        addr,
        &format!("GET {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n"),
    )
}

fn status_code(resp: &str) -> u16 {
    resp.split_whitespace()
        .nth(1)
        .and_then(|c| c.parse().ok())
        .unwrap_or(0)
}

/// A WebSocket upgrade written by hand, so that the headers are exactly the test's: the status
/// line of the answer.
fn upgrade(p: &Panel, query: &str, origin: Option<&str>) -> String {
    let addr = p.ws_addr();
    let origin = origin.map_or(String::new(), |o| format!("Origin: {o}\r\n"));
    let mut s = TcpStream::connect(addr).expect("connect");
    s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    let req = format!(
        "GET /{query} HTTP/1.1\r\nHost: {addr}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n\
         Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n{origin}\r\n"
    );
    s.write_all(req.as_bytes()).expect("write");
    let mut out = Vec::new();
    let mut byte = [0u8; 1];
    while !out.ends_with(b"\r\n") && s.read(&mut byte).unwrap_or(0) == 1 {
        out.push(byte[0]);
    }
    String::from_utf8_lossy(&out).trim().to_string()
}

fn page_origin(p: &Panel) -> String {
    format!("http://{}", p.http_addr())
}

fn connect(p: &Panel) -> WebSocket<TcpStream> {
    let url = format!("ws://{}/?token={}", p.ws_addr(), p.token());
    let mut req = url.into_client_request().unwrap();
    req.headers_mut()
        .insert("Origin", page_origin(p).parse().unwrap());
    let stream = TcpStream::connect(p.ws_addr()).unwrap();
    stream
        .set_read_timeout(Some(Duration::from_secs(10)))
        .unwrap();
    let (ws, resp) = tungstenite::client(req, stream).expect("upgrade with token and origin");
    assert_eq!(resp.status().as_u16(), 101);
    ws
}

fn next_msg(ws: &mut WebSocket<TcpStream>) -> serde_json::Value {
    loop {
        match ws.read().expect("a message from the panel") {
            Message::Text(t) => return serde_json::from_str(t.as_str()).unwrap(),
            _ => continue,
        }
    }
}

/// Waits for the first message of `kind`, skipping others.
fn wait_for(ws: &mut WebSocket<TcpStream>, kind: &str) -> serde_json::Value {
    loop {
        let m = next_msg(ws);
        if m["type"] == kind {
            return m;
        }
    }
}

fn poll_until(p: &Panel, limit: Duration) -> Vec<Event> {
    let t = Instant::now();
    loop {
        let e = p.poll();
        if !e.is_empty() || t.elapsed() > limit {
            return e;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

#[test]
fn http_needs_the_token() {
    let p = start();
    let a = p.http_addr();
    assert!(p.url().starts_with(&format!("http://{a}/?token=")));
    assert!(a.ip().is_loopback(), "default address is loopback: {a}");
    assert_eq!(status_code(&get(a, "/")), 403);
    assert_eq!(status_code(&get(a, "/?token=")), 403);
    assert_eq!(status_code(&get(a, "/?token=0123456789abcdef")), 403);
    for path in [
        "/tf.toml",
        "/tf.json",
        "/camera.toml",
        "/camera.pvcc",
        "/screenshot.png",
    ] {
        assert_eq!(
            status_code(&get(a, &format!("{path}?token={}x", p.token()))),
            403,
            "{path}"
        );
    }
    let ok = get(a, &format!("/?token={}", p.token()));
    assert_eq!(status_code(&ok), 200, "{ok}");
    assert!(ok.contains(&format!("window.TESSERA_WS_PORT = {};", p.ws_addr().port())));
    assert!(ok
        .to_ascii_lowercase()
        .contains("referrer-policy: no-referrer"));
    assert_eq!(
        status_code(&get(a, &format!("/nope?token={}", p.token()))),
        404
    );
    let post = raw(
        a,
        &format!(
            "POST /?token={} HTTP/1.1\r\nHost: {a}\r\nContent-Length: 0\r\nConnection: close\r\n\r\n",
            p.token()
        ),
    );
    assert_eq!(status_code(&post), 405);
    // Nothing of this reached the display loop.
    assert!(p.poll().is_empty());
}

#[test]
fn websocket_needs_the_token_and_the_pages_origin() {
    let p = start();
    let good = page_origin(&p);
    let tok = format!("?token={}", p.token());
    assert!(upgrade(&p, "", Some(&good)).contains(" 403"), "no token");
    assert!(
        upgrade(&p, "?token=ffff", Some(&good)).contains(" 403"),
        "wrong token"
    );
    assert!(upgrade(&p, &tok, None).contains(" 403"), "no Origin");
    assert!(
        upgrade(&p, &tok, Some("http://evil.example")).contains(" 403"),
        "other origin"
    );
    let other_port = format!("http://127.0.0.1:{}", p.http_addr().port() ^ 1);
    assert!(
        upgrade(&p, &tok, Some(&other_port)).contains(" 403"),
        "other port"
    );
    assert_eq!(p.clients(), 0, "refused upgrades leave no session");
    assert!(upgrade(&p, &tok, Some(&good)).contains(" 101"), "the page");
}

#[test]
fn bad_messages_get_errors_and_the_session_goes_on() {
    let p = start();
    let mut ws = connect(&p);
    let h = next_msg(&mut ws);
    assert_eq!(h["type"], "hello");
    assert_eq!(h["histogram"], serde_json::json!([3, 1, 4, 1]));

    let bad: [(&str, Option<u64>, &str); 5] = [
        ("{not json", None, "malformed"),
        (r#"{"type":"launch","id":2}"#, Some(2), "malformed"),
        (
            r#"{"type":"range","min":5,"max":1,"id":3}"#,
            Some(3),
            "min < max",
        ),
        (
            r#"{"type":"set_tf","id":4,"tf":{"color_space":"RGB","colors":[{"x":0,"r":2,"g":0,"b":0}],"opacity":[{"x":0,"opacity":1}],"range":[0,1]}}"#,
            Some(4),
            "colour point 0: r",
        ),
        (
            r#"{"type":"camera","op":{"dolly":{"factor":-1}},"id":5}"#,
            Some(5),
            "dolly",
        ),
    ];
    for (text, id, what) in bad {
        ws.send(Message::text(text)).unwrap();
        let e = wait_for(&mut ws, "error");
        assert_eq!(e["id"].as_u64(), id, "{text}");
        let m = e["message"].as_str().unwrap_or("");
        assert!(m.contains(what), "{text}: {m}");
    }
    ws.send(Message::binary(vec![1u8, 2, 3])).unwrap();
    assert!(wait_for(&mut ws, "error")["message"]
        .as_str()
        .unwrap()
        .contains("JSON text"));
    assert!(p.poll().is_empty(), "refused messages never reach the job");

    // Still alive: a good command arrives, its reply comes back, status is pushed.
    ws.send(Message::text(r#"{"type":"lod","on":false,"id":9}"#))
        .unwrap();
    let mut ev = poll_until(&p, Duration::from_secs(5));
    assert_eq!(ev.len(), 1);
    match ev.pop() {
        Some(Event::Command { command, reply }) => {
            assert_eq!(command, Command::Lod { on: false });
            reply.applied(17);
        }
        other => panic!("expected the lod command, got {other:?}"),
    }
    let a = wait_for(&mut ws, "applied");
    assert_eq!((a["id"].as_u64(), a["frame"].as_u64()), (Some(9), Some(17)));
    p.push_status(Status {
        frame: 18,
        lod: "full".into(),
        lod_enabled: false,
        frame_ms: 5.0,
        fps: 200.0,
        tets_per_s: 1e6,
        ranks: 1,
        tiles: 1,
    });
    let s = wait_for(&mut ws, "status");
    assert_eq!(s["frame"].as_u64(), Some(18));
    assert_eq!(s["lod"], "full");
    assert_eq!(p.clients(), 1);
}

#[test]
fn state_reaches_every_page_and_downloads_come_from_the_loop() {
    let p = start();
    let tf = panel::TfSpec {
        name: "x".into(),
        color_space: panel::ColorSpace::Hsv,
        colors: vec![panel::ColorPoint {
            x: 0.0,
            r: 1.0,
            g: 0.5,
            b: 0.0,
            midpoint: 0.5,
            sharpness: 0.0,
        }],
        opacity: vec![panel::OpacityNode {
            x: 1.0,
            opacity: 0.25,
            midpoint: 0.5,
            sharpness: 0.0,
        }],
        range: [0.0, 1.0],
    };
    p.set_state(tf.clone());
    // A page connecting later gets hello and then the current state.
    let mut ws = connect(&p);
    assert_eq!(next_msg(&mut ws)["type"], "hello");
    let st: ServerMsg = serde_json::from_value(next_msg(&mut ws)).unwrap();
    assert_eq!(st, ServerMsg::State { tf });

    let addr = p.http_addr();
    let path = format!("/tf.toml?token={}", p.token());
    let got = std::thread::scope(|s| {
        let h = s.spawn(|| get(addr, &path));
        let mut ev = poll_until(&p, Duration::from_secs(10));
        match ev.pop() {
            Some(Event::Export { what, reply }) => {
                assert_eq!(what, Export::TfToml);
                reply.send(Ok(b"name = \"x\"\n".to_vec()));
            }
            other => panic!("expected an export, got {other:?}"),
        }
        h.join().unwrap()
    });
    assert_eq!(status_code(&got), 200, "{got}");
    assert!(got.contains("attachment; filename=\"transfer.toml\""));
    assert!(got.ends_with("name = \"x\"\n"));
    // The camera downloads reach the loop as their own exports, under their own names.
    for (path, want, file) in [
        ("/camera.toml", Export::CameraToml, "camera.toml"),
        ("/camera.pvcc", Export::CameraPvcc, "camera.pvcc"),
    ] {
        let path = format!("{path}?token={}", p.token());
        let got = std::thread::scope(|s| {
            let h = s.spawn(|| get(addr, &path));
            match poll_until(&p, Duration::from_secs(10)).pop() {
                Some(Event::Export { what, reply }) => {
                    assert_eq!(what, want);
                    reply.send(Ok(b"<camera/>".to_vec()));
                }
                other => panic!("expected an export, got {other:?}"),
            }
            h.join().unwrap()
        });
        assert_eq!(status_code(&got), 200, "{got}");
        assert!(
            got.contains(&format!("attachment; filename=\"{file}\"")),
            "{got}"
        );
    }
}

#[test]
fn a_named_address_and_bad_addresses() {
    let p = Panel::start(Some("127.0.0.1:0"), hello()).unwrap();
    assert!(p.http_addr().port() != 0 && p.ws_addr().port() != 0);
    assert_ne!(p.http_addr().port(), p.ws_addr().port());
    let e = Panel::start(Some("no-port"), hello())
        .unwrap_err()
        .to_string();
    assert!(e.contains("--panel-addr \"no-port\""), "{e}");
    let taken = p.http_addr().to_string();
    let e = Panel::start(Some(&taken), hello()).unwrap_err().to_string();
    assert!(e.contains("cannot listen"), "{e}");
}

#[test]
fn dropping_the_panel_answers_a_waiting_download_at_once() {
    let p = start();
    let addr = p.http_addr();
    let path = format!("/screenshot.png?token={}", p.token());
    let t = Instant::now();
    let got = std::thread::scope(|s| {
        let h = s.spawn(|| get(addr, &path));
        // The request reaches the loop's side, which never answers: the job ends instead.
        let ev = poll_until(&p, Duration::from_secs(10));
        assert!(matches!(
            ev.as_slice(),
            [Event::Export {
                what: Export::Screenshot,
                ..
            }]
        ));
        drop(ev);
        drop(p);
        h.join().unwrap()
    });
    assert_eq!(status_code(&got), 503, "{got}");
    assert!(t.elapsed() < Duration::from_secs(5), "{:?}", t.elapsed());
}
