//! What the server threads share: the token, the connected pages' outboxes, the latest state
//! and status, and the channel of events to the display loop.

use crate::Event;
use std::collections::HashMap;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{mpsc, Mutex, MutexGuard};

/// Most pages connected at once.
pub const MAX_CLIENTS: usize = 8;

/// One page's pending messages: ordered messages, and only the newest status.
#[derive(Default)]
pub struct Outbox {
    pub queue: Vec<String>,
    pub status: Option<String>,
}

pub struct Hub {
    token: String,
    hello: String,
    pub http_addr: SocketAddr,
    events: Mutex<mpsc::Sender<Event>>,
    state: Mutex<Option<String>>,
    clients: Mutex<HashMap<u64, Outbox>>,
    next_client: AtomicU64,
    stopped: AtomicBool,
}

impl std::fmt::Debug for Hub {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Hub").finish_non_exhaustive()
    }
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    // A panicking server thread leaves plain data behind; keep serving.
    m.lock().unwrap_or_else(|p| p.into_inner())
}

impl Hub {
    pub fn new(
        token: String,
        hello: String,
        events: mpsc::Sender<Event>,
        http_addr: SocketAddr,
    ) -> Hub {
        Hub {
            token,
            hello,
            http_addr,
            events: Mutex::new(events),
            state: Mutex::new(None),
            clients: Mutex::new(HashMap::new()),
            next_client: AtomicU64::new(1),
            stopped: AtomicBool::new(false),
        }
    }

    pub fn token(&self) -> &str {
        &self.token
    }

    /// Whether `given` is the token (compared in constant time).
    pub fn token_ok(&self, given: Option<&str>) -> bool {
        given.is_some_and(|g| crate::token::same(g, &self.token))
    }

    pub fn stop(&self) {
        self.stopped.store(true, Ordering::SeqCst);
    }

    pub fn stopped(&self) -> bool {
        self.stopped.load(Ordering::SeqCst)
    }

    /// Hands an event to the display loop; false once the loop is gone.
    pub fn post(&self, e: Event) -> bool {
        lock(&self.events).send(e).is_ok()
    }

    /// Registers a page: its id, with `hello` and the current state queued. `None` when
    /// [`MAX_CLIENTS`] pages are connected.
    pub fn connect(&self) -> Option<u64> {
        let mut clients = lock(&self.clients);
        if clients.len() >= MAX_CLIENTS {
            return None;
        }
        let id = self.next_client.fetch_add(1, Ordering::SeqCst);
        let mut out = Outbox::default();
        out.queue.push(self.hello.clone());
        if let Some(s) = lock(&self.state).clone() {
            out.queue.push(s);
        }
        clients.insert(id, out);
        Some(id)
    }

    pub fn disconnect(&self, id: u64) {
        lock(&self.clients).remove(&id);
    }

    pub fn clients(&self) -> usize {
        lock(&self.clients).len()
    }

    /// Takes what is waiting for page `id`: the ordered messages, then the newest status.
    pub fn take(&self, id: u64) -> Vec<String> {
        let mut clients = lock(&self.clients);
        let Some(out) = clients.get_mut(&id) else {
            return Vec::new();
        };
        let mut v = std::mem::take(&mut out.queue);
        v.extend(out.status.take());
        v
    }

    pub fn send_to(&self, id: u64, msg: String) {
        if let Some(out) = lock(&self.clients).get_mut(&id) {
            out.queue.push(msg);
        }
    }

    pub fn set_state(&self, msg: String) {
        *lock(&self.state) = Some(msg.clone());
        for out in lock(&self.clients).values_mut() {
            out.queue.push(msg.clone());
        }
    }

    pub fn set_status(&self, msg: String) {
        for out in lock(&self.clients).values_mut() {
            out.status = Some(msg.clone());
        }
    }
}
