//! The browser control panel of a running wall: an HTTP server (tiny_http) that serves one page,
//! a WebSocket server (tungstenite) that carries the page's commands and the job's state and
//! status, and the queue through which the display loop takes the commands, without blocking,
//! once per frame.
//!
//! The panel knows nothing of rendering: it speaks the plain types of [`msg`]; the `tools` crate
//! converts them. Security: it binds 127.0.0.1 unless told otherwise; a random token (in the
//! printed URL) is required by every HTTP request and by the WebSocket; WebSocket upgrades must
//! come from the page's own Origin; every message is parsed and validated here, and a bad one
//! gets an `error` reply while the job keeps running.
//!
//! The page's WebSocket listens on a second port of the same address (the page learns it from
//! the document it is served): tiny_http's upgraded stream can neither time out nor be split, so
//! the socket that pushes status each frame while waiting for commands is a plain `TcpStream`.

mod http_srv;
mod hub;
pub mod msg;
mod page;
mod token;
mod ws;

pub use msg::{
    Axis, CameraOp, ClientMsg, ColorPoint, ColorSpace, Command, Hello, MsgError, OpacityNode,
    ServerMsg, Status, TfFormat, TfSpec,
};

use hub::Hub;
use std::net::{SocketAddr, TcpListener, ToSocketAddrs};
use std::sync::{mpsc, Arc};
use std::thread::JoinHandle;

/// The default address: loopback, a free port.
pub const DEFAULT_ADDR: &str = "127.0.0.1:0";

/// Errors starting the panel.
#[derive(Debug, thiserror::Error)]
pub enum PanelError {
    #[error("--panel-addr {addr:?}: {msg}")]
    Addr { addr: String, msg: String },
    #[error("panel: cannot listen on {addr}: {source}")]
    Bind {
        addr: String,
        source: std::io::Error,
    },
    #[error("panel: no random source for the token: {0}")]
    Token(std::io::Error),
    #[error("panel: {0}")]
    Server(String),
}

/// A file the page downloads; the display loop produces it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Export {
    /// The transfer function as Tessera TOML.
    TfToml,
    /// The transfer function as a ParaView preset JSON.
    TfJson,
    /// The whole wall, stitched, as PNG.
    Screenshot,
    /// The current camera as Tessera TOML (`--camera FILE.toml`).
    CameraToml,
    /// The current camera as a ParaView camera file (ParaView's "Load Camera" reads it).
    CameraPvcc,
}

/// Where the display loop answers an [`Export`]: the file's bytes or an error message.
#[derive(Debug)]
pub struct ExportReply(mpsc::SyncSender<Result<Vec<u8>, String>>);

impl ExportReply {
    pub fn send(self, r: Result<Vec<u8>, String>) {
        // The page may have given up waiting; nothing to do then.
        let _ = self.0.send(r);
    }
}

/// Where the display loop answers a command: to the page that sent it.
#[derive(Debug)]
pub struct Reply {
    hub: Arc<Hub>,
    client: u64,
    id: Option<u64>,
}

impl Reply {
    /// The command took effect; `frame` is the first frame that shows it.
    pub fn applied(&self, frame: u64) {
        self.hub.send_to(
            self.client,
            ServerMsg::Applied { id: self.id, frame }.to_json(),
        );
    }

    /// The command was refused.
    pub fn error(&self, message: impl Into<String>) {
        self.hub.send_to(
            self.client,
            ServerMsg::Error {
                id: self.id,
                message: message.into(),
            }
            .to_json(),
        );
    }
}

/// What the display loop takes from the panel.
#[derive(Debug)]
pub enum Event {
    /// A validated command from a page.
    Command { command: Command, reply: Reply },
    /// A download the page asked for.
    Export { what: Export, reply: ExportReply },
}

/// A running panel; dropping it stops the servers.
pub struct Panel {
    hub: Arc<Hub>,
    events: mpsc::Receiver<Event>,
    http: Arc<tiny_http::Server>,
    http_addr: SocketAddr,
    ws_addr: SocketAddr,
    threads: Vec<JoinHandle<()>>,
}

impl std::fmt::Debug for Panel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Panel")
            .field("http_addr", &self.http_addr)
            .field("ws_addr", &self.ws_addr)
            .finish()
    }
}

fn resolve(addr: &str) -> Result<SocketAddr, PanelError> {
    let bad = |msg: String| PanelError::Addr {
        addr: addr.to_string(),
        msg,
    };
    let mut it = addr
        .to_socket_addrs()
        .map_err(|e| bad(format!("expected ADDR:PORT ({e})")))?;
    it.next().ok_or_else(|| bad("names no address".into()))
}

fn bind(addr: SocketAddr) -> Result<TcpListener, PanelError> {
    TcpListener::bind(addr).map_err(|source| PanelError::Bind {
        addr: addr.to_string(),
        source,
    })
}

impl Panel {
    /// Starts the servers on `addr` (`ADDR:PORT`; [`DEFAULT_ADDR`] when `None`) with the facts
    /// every page gets on connecting.
    pub fn start(addr: Option<&str>, hello: Hello) -> Result<Panel, PanelError> {
        let want = resolve(addr.unwrap_or(DEFAULT_ADDR))?;
        let token = token::new_token().map_err(PanelError::Token)?;
        let http_listener = bind(want)?;
        let http_addr = http_listener
            .local_addr()
            .map_err(|e| PanelError::Server(e.to_string()))?;
        let ws_listener = bind(SocketAddr::new(want.ip(), 0))?;
        let ws_addr = ws_listener
            .local_addr()
            .map_err(|e| PanelError::Server(e.to_string()))?;
        let (tx, events) = mpsc::channel();
        let hub = Arc::new(Hub::new(
            token,
            ServerMsg::Hello(hello).to_json(),
            tx,
            http_addr,
        ));
        let http = tiny_http::Server::from_listener(http_listener, None)
            .map_err(|e| PanelError::Server(e.to_string()))?;
        let http = Arc::new(http);
        let threads = [
            http_srv::spawn(Arc::clone(&http), Arc::clone(&hub), ws_addr.port()),
            ws::spawn(ws_listener, Arc::clone(&hub)),
        ];
        let threads = threads
            .into_iter()
            .collect::<std::io::Result<Vec<_>>>()
            .map_err(|e| {
                hub.stop();
                http.unblock();
                PanelError::Server(format!("cannot start a server thread: {e}"))
            })?;
        Ok(Panel {
            hub,
            events,
            http,
            http_addr,
            ws_addr,
            threads,
        })
    }

    /// `http://ADDR:PORT/?token=TOKEN`.
    pub fn url(&self) -> String {
        format!("http://{}/?token={}", self.http_addr, self.hub.token())
    }

    pub fn token(&self) -> &str {
        self.hub.token()
    }

    /// The page's address.
    pub fn http_addr(&self) -> SocketAddr {
        self.http_addr
    }

    /// The WebSocket's address.
    pub fn ws_addr(&self) -> SocketAddr {
        self.ws_addr
    }

    /// Every event that arrived since the last call, without blocking.
    pub fn poll(&self) -> Vec<Event> {
        self.events.try_iter().collect()
    }

    /// Publishes the current transfer function to every page (and to pages connecting later).
    pub fn set_state(&self, tf: TfSpec) {
        self.hub.set_state(ServerMsg::State { tf }.to_json());
    }

    /// Pushes one frame's status to every page (a page that is behind sees only the latest).
    pub fn push_status(&self, s: Status) {
        self.hub.set_status(ServerMsg::Status(s).to_json());
    }

    /// Pages connected now.
    pub fn clients(&self) -> usize {
        self.hub.clients()
    }
}

impl Drop for Panel {
    fn drop(&mut self) {
        self.hub.stop();
        // Pending downloads get their answer (a closed channel) now.
        self.events.try_iter().for_each(drop);
        self.http.unblock();
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}
