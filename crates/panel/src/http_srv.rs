//! The HTTP side (tiny_http): `GET /` serves the page; `GET /tf.toml`, `/tf.json`,
//! `/camera.toml`, `/camera.pvcc` and `/screenshot.png` ask the display loop for a download. Every request needs `?token=`;
//! anything else is refused (403 without the token, 404 for other paths, 405 for other methods).

use crate::hub::Hub;
use crate::token::query_value;
use crate::{Event, Export, ExportReply};
use std::sync::{mpsc, Arc};
use std::thread::JoinHandle;
use std::time::Duration;
use tiny_http::{Header, Method, Request, Response};

/// How long a download waits for the display loop (a frame, or a screenshot's gather).
const EXPORT_WAIT: Duration = Duration::from_secs(20);

fn header(k: &str, v: &str) -> Option<Header> {
    Header::from_bytes(k.as_bytes(), v.as_bytes()).ok()
}

fn respond(req: Request, code: u16, content_type: &str, body: Vec<u8>, extra: Option<Header>) {
    let mut r = Response::from_data(body).with_status_code(code);
    for h in [
        header("Content-Type", content_type),
        header("Cache-Control", "no-store"),
        header("Referrer-Policy", "no-referrer"),
        header("X-Content-Type-Options", "nosniff"),
        header("X-Frame-Options", "DENY"),
        extra,
    ]
    .into_iter()
    .flatten()
    {
        r.add_header(h);
    }
    // A client that hung up: nothing to do.
    let _ = req.respond(r);
}

fn text(req: Request, code: u16, msg: &str) {
    respond(
        req,
        code,
        "text/plain; charset=utf-8",
        msg.as_bytes().to_vec(),
        None,
    );
}

fn export(hub: &Hub, req: Request, what: Export, file: &str, content_type: &str) {
    let (tx, rx) = mpsc::sync_channel(1);
    if !hub.post(Event::Export {
        what,
        reply: ExportReply(tx),
    }) {
        return text(req, 503, "the job has ended");
    }
    // Wait in slices, so that a panel being dropped is not held up.
    let t = std::time::Instant::now();
    let answer = loop {
        match rx.recv_timeout(Duration::from_millis(100)) {
            Err(mpsc::RecvTimeoutError::Timeout) if t.elapsed() < EXPORT_WAIT && !hub.stopped() => {
            }
            other => break other.map_err(|_| ()),
        }
    };
    match answer {
        Ok(Ok(bytes)) => respond(
            req,
            200,
            content_type,
            bytes,
            header(
                "Content-Disposition",
                &format!("attachment; filename=\"{file}\""),
            ),
        ),
        Ok(Err(msg)) => text(req, 500, &msg),
        Err(_) => text(req, 503, "the job did not answer"),
    }
}

fn handle(hub: &Hub, req: Request, ws_port: u16) {
    let url = req.url().to_string();
    if !hub.token_ok(query_value(&url, "token")) {
        return text(
            req,
            403,
            "forbidden: this page needs the token of the printed URL",
        );
    }
    if *req.method() != Method::Get {
        return text(req, 405, "only GET");
    }
    let path = url.split('?').next().unwrap_or("");
    match path {
        "/" | "/index.html" => {
            let body = crate::page::document(ws_port);
            respond(
                req,
                200,
                "text/html; charset=utf-8",
                body.into_bytes(),
                None,
            )
        }
        "/tf.toml" => export(
            hub,
            req,
            Export::TfToml,
            "transfer.toml",
            "application/toml",
        ),
        "/tf.json" => export(
            hub,
            req,
            Export::TfJson,
            "transfer.json",
            "application/json",
        ),
        "/camera.toml" => export(
            hub,
            req,
            Export::CameraToml,
            "camera.toml",
            "application/toml",
        ),
        "/camera.pvcc" => export(
            hub,
            req,
            Export::CameraPvcc,
            "camera.pvcc",
            "application/xml",
        ),
        "/screenshot.png" => export(hub, req, Export::Screenshot, "wall.png", "image/png"),
        _ => text(req, 404, "not found"),
    }
}

/// Serves until the hub stops (the server is unblocked then).
pub fn spawn(
    server: Arc<tiny_http::Server>,
    hub: Arc<Hub>,
    ws_port: u16,
) -> std::io::Result<JoinHandle<()>> {
    std::thread::Builder::new()
        .name("panel-http".into())
        .spawn(move || {
            while !hub.stopped() {
                match server.recv_timeout(Duration::from_millis(200)) {
                    Ok(Some(req)) => handle(&hub, req, ws_port),
                    Ok(None) => {}
                    Err(_) => break,
                }
            }
        })
}
