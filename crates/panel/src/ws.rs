//! The WebSocket side (tungstenite on a `TcpStream`): the upgrade needs the token in its URL and
//! the page's own Origin; then one thread per page alternates between reading its commands
//! (short read timeouts) and writing what the job queued for it.

use crate::hub::Hub;
use crate::msg::{parse_client, ServerMsg, MAX_MESSAGE};
use crate::token::query_value;
use crate::{Event, Reply};
use std::io::ErrorKind;
use std::net::{IpAddr, TcpListener, TcpStream};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;
use tungstenite::handshake::server::{ErrorResponse, Request, Response};
use tungstenite::protocol::WebSocketConfig;
use tungstenite::{Message, WebSocket};

/// How long a page's thread waits for a command before it looks at its outbox.
const TICK: Duration = Duration::from_millis(15);
/// The time a client gets to complete the upgrade, and to take each write.
const HANDSHAKE_WAIT: Duration = Duration::from_secs(5);

fn refuse(code: u16, why: &str) -> ErrorResponse {
    let mut r = ErrorResponse::new(Some(why.to_string()));
    *r.status_mut() = tungstenite::http::StatusCode::from_u16(code)
        .unwrap_or(tungstenite::http::StatusCode::FORBIDDEN);
    r
}

/// The host part of a `Host` header or an authority (`h:port`, `[v6]:port`, `h`).
fn host_of(authority: &str) -> &str {
    match authority.rsplit_once(':') {
        Some((h, p)) if p.bytes().all(|b| b.is_ascii_digit()) && !h.is_empty() => h,
        _ => authority,
    }
}

/// Whether an upgrade with `origin` and `host` headers comes from the page this panel serves:
/// `http://H:PORT` with PORT the page's port and H the address the panel is bound to (or
/// `localhost` for loopback; for an unspecified bind address, the host the request names).
pub fn origin_ok(origin: Option<&str>, host: Option<&str>, bound: IpAddr, page_port: u16) -> bool {
    let Some(rest) = origin.and_then(|o| o.strip_prefix("http://")) else {
        return false;
    };
    let Some((h, port)) = rest.rsplit_once(':') else {
        return false;
    };
    if port != page_port.to_string() {
        return false;
    }
    let ip_text = match bound {
        IpAddr::V6(v6) => format!("[{v6}]"),
        IpAddr::V4(v4) => v4.to_string(),
    };
    if bound.is_unspecified() {
        host.is_some_and(|hh| host_of(hh) == h)
    } else {
        h == ip_text || (bound.is_loopback() && h == "localhost")
    }
}

fn check_upgrade(hub: &Hub, req: &Request) -> Result<(), ErrorResponse> {
    let uri = req.uri().to_string();
    if !hub.token_ok(query_value(&uri, "token")) {
        return Err(refuse(
            403,
            "forbidden: the WebSocket needs the panel's token",
        ));
    }
    let header = |k: &str| req.headers().get(k).and_then(|v| v.to_str().ok());
    let addr = hub.http_addr;
    if !origin_ok(header("origin"), header("host"), addr.ip(), addr.port()) {
        return Err(refuse(403, "forbidden: WebSocket from another origin"));
    }
    Ok(())
}

fn would_block(e: &tungstenite::Error) -> bool {
    matches!(e, tungstenite::Error::Io(io) if matches!(io.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut))
}

/// One page's session until it closes, errs or the hub stops.
fn serve(hub: &Arc<Hub>, mut ws: WebSocket<TcpStream>, id: u64) {
    loop {
        if hub.stopped() {
            let _ = ws.close(None);
            let _ = ws.flush();
            return;
        }
        match ws.read() {
            Ok(Message::Text(t)) => match parse_client(t.as_str()) {
                Ok(m) => {
                    let reply = Reply {
                        hub: Arc::clone(hub),
                        client: id,
                        id: m.id,
                    };
                    if !hub.post(Event::Command {
                        command: m.command,
                        reply,
                    }) {
                        return;
                    }
                }
                Err((mid, e)) => hub.send_to(
                    id,
                    ServerMsg::Error {
                        id: mid,
                        message: e.to_string(),
                    }
                    .to_json(),
                ),
            },
            Ok(Message::Binary(_)) => hub.send_to(
                id,
                ServerMsg::Error {
                    id: None,
                    message: "malformed message: expected JSON text".into(),
                }
                .to_json(),
            ),
            Ok(Message::Close(_)) => {
                let _ = ws.flush();
                return;
            }
            Ok(_) => {}
            Err(e) if would_block(&e) => {}
            Err(_) => return,
        }
        for m in hub.take(id) {
            if ws.send(Message::text(m)).is_err() {
                return;
            }
        }
    }
}

fn session(hub: Arc<Hub>, stream: TcpStream) {
    let setup = stream
        .set_nonblocking(false)
        .and_then(|()| stream.set_read_timeout(Some(HANDSHAKE_WAIT)))
        .and_then(|()| stream.set_write_timeout(Some(HANDSHAKE_WAIT)));
    if setup.is_err() {
        return;
    }
    let config = WebSocketConfig::default()
        .max_message_size(Some(MAX_MESSAGE))
        .max_frame_size(Some(MAX_MESSAGE));
    let callback = |req: &Request, resp: Response| {
        check_upgrade(&hub, req)?;
        Ok(resp)
    };
    let Ok(ws) = tungstenite::accept_hdr_with_config(stream, callback, Some(config)) else {
        return;
    };
    if ws.get_ref().set_read_timeout(Some(TICK)).is_err() {
        return;
    }
    let Some(id) = hub.connect() else {
        let mut ws = ws;
        let _ = ws.send(Message::text(
            ServerMsg::Error {
                id: None,
                message: "too many pages connected".into(),
            }
            .to_json(),
        ));
        let _ = ws.close(None);
        let _ = ws.flush();
        return;
    };
    serve(&hub, ws, id);
    hub.disconnect(id);
}

/// Accepts upgrades until the hub stops; each connection gets its own thread.
pub fn spawn(listener: TcpListener, hub: Arc<Hub>) -> std::io::Result<JoinHandle<()>> {
    listener.set_nonblocking(true)?;
    std::thread::Builder::new()
        .name("panel-ws".into())
        .spawn(move || {
            while !hub.stopped() {
                match listener.accept() {
                    Ok((stream, _)) => {
                        let h = Arc::clone(&hub);
                        // Out of threads: drop the connection; the page may retry.
                        let _ = std::thread::Builder::new()
                            .name("panel-page".into())
                            .spawn(move || session(h, stream));
                    }
                    Err(e) if e.kind() == ErrorKind::WouldBlock => {
                        std::thread::sleep(Duration::from_millis(20));
                    }
                    Err(_) => std::thread::sleep(Duration::from_millis(20)),
                }
            }
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn origin_rules() {
        let lo: IpAddr = "127.0.0.1".parse().unwrap();
        let h = Some("127.0.0.1:999");
        assert!(origin_ok(Some("http://127.0.0.1:8080"), h, lo, 8080));
        assert!(origin_ok(Some("http://localhost:8080"), h, lo, 8080));
        assert!(!origin_ok(Some("http://127.0.0.1:8081"), h, lo, 8080));
        assert!(!origin_ok(Some("http://evil.example:8080"), h, lo, 8080));
        assert!(!origin_ok(Some("https://127.0.0.1:8080"), h, lo, 8080));
        assert!(!origin_ok(None, h, lo, 8080));
        let lan: IpAddr = "10.1.2.3".parse().unwrap();
        assert!(origin_ok(Some("http://10.1.2.3:80"), h, lan, 80));
        assert!(!origin_ok(Some("http://localhost:80"), h, lan, 80));
        let any: IpAddr = "0.0.0.0".parse().unwrap();
        assert!(origin_ok(
            Some("http://wall.local:80"),
            Some("wall.local:81"),
            any,
            80
        ));
        assert!(!origin_ok(
            Some("http://evil.example:80"),
            Some("wall.local:81"),
            any,
            80
        ));
        let v6: IpAddr = "::1".parse().unwrap();
        assert!(origin_ok(Some("http://[::1]:80"), None, v6, 80));
    }
}
