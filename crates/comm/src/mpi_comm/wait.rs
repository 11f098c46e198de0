//! How a rank waits for MPI: blocking calls, or polling with short sleeps on an oversubscribed
//! host, so that a rank waiting for others gives its core to the ranks still working.
//!
//! Open MPI's blocking calls busy-poll (with `mpi_yield_when_idle` they call `sched_yield`
//! between polls, which the Linux scheduler barely honours). When a host runs more ranks than
//! it has cores, a waiting rank then takes time from a rank that still renders. [`WaitPolicy`]
//! decides once per process: [`WaitPolicy::Sleep`] when `OMPI_COMM_WORLD_LOCAL_SIZE` (the ranks
//! on this host) exceeds the cores this process may use, else [`WaitPolicy::Block`]. The
//! environment variable [`WAIT_ENV`] overrides it: `sleep`, `block`, or `auto`.
//!
//! Sleeping waits test a non-blocking request (or probe) a few times, then sleep between tests,
//! [`FIRST_SLEEP`] at first and half as long again after each sleep, up to [`MAX_SLEEP`]. They
//! apply to waiting for a message to arrive, for sends to complete and for collectives that
//! move at most [`SLEEP_MAX_BYTES`]; receiving a matched message and larger collectives block,
//! since Open MPI's shared-memory pipeline moves a large message only while both sides poll.

use std::time::Duration;

use mpi::request::{Request, Scope};

/// The environment variable that overrides the automatic choice: `sleep`, `block` or `auto`.
pub const WAIT_ENV: &str = "TESSERA_MPI_WAIT";
/// Tests before the first sleep.
const SPINS: u32 = 8;
/// The first sleep of a wait.
pub const FIRST_SLEEP: Duration = Duration::from_micros(20);
/// The longest sleep between two tests.
pub const MAX_SLEEP: Duration = Duration::from_millis(1);
/// Collectives that move more bytes than this (in all) block even under
/// [`WaitPolicy::Sleep`]: they are transfers under way, not waits.
pub const SLEEP_MAX_BYTES: u64 = 64 << 10;

/// How this process waits for MPI operations to complete.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WaitPolicy {
    /// MPI's own blocking calls.
    Block,
    /// Non-blocking calls tested between short sleeps.
    Sleep,
}

impl WaitPolicy {
    /// The policy for this process: [`WAIT_ENV`] if set to `sleep` or `block`, else the
    /// automatic choice from the host's rank and core counts.
    pub fn from_env() -> WaitPolicy {
        let local = std::env::var("OMPI_COMM_WORLD_LOCAL_SIZE")
            .ok()
            .and_then(|v| v.trim().parse::<usize>().ok());
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        let forced = std::env::var(WAIT_ENV).ok();
        WaitPolicy::choose(forced.as_deref(), local, cores)
    }

    /// The policy for an override `forced`, `local_ranks` ranks on this host and `cores` cores.
    /// An unknown override counts as `auto`.
    pub fn choose(forced: Option<&str>, local_ranks: Option<usize>, cores: usize) -> WaitPolicy {
        match forced.map(str::trim) {
            Some("sleep") => WaitPolicy::Sleep,
            Some("block") => WaitPolicy::Block,
            _ if local_ranks.is_some_and(|n| n > cores) => WaitPolicy::Sleep,
            _ => WaitPolicy::Block,
        }
    }
}

/// The pauses of one sleeping wait.
pub(super) struct Backoff {
    spins: u32,
    next: Duration,
}

impl Backoff {
    pub(super) fn new() -> Backoff {
        Backoff {
            spins: 0,
            next: FIRST_SLEEP,
        }
    }

    /// Pause before the next test: nothing for the first few, then a growing sleep.
    pub(super) fn pause(&mut self) {
        if self.spins < SPINS {
            self.spins += 1;
            std::hint::spin_loop();
            return;
        }
        std::thread::sleep(self.next);
        self.next = (self.next + self.next / 2).min(MAX_SLEEP);
    }

    /// The sleep that the next pause after the spins would take (for tests).
    #[cfg(test)]
    fn next_sleep(&self) -> Duration {
        self.next
    }
}

/// Wait for `request` to complete: MPI_Wait under [`WaitPolicy::Block`], else MPI_Test
/// between sleeps.
pub(super) fn finish<'a, D: ?Sized, S: Scope<'a>>(policy: WaitPolicy, request: Request<'a, D, S>) {
    if policy == WaitPolicy::Block {
        request.wait_without_status();
        return;
    }
    let mut backoff = Backoff::new();
    let mut request = request;
    loop {
        match request.test() {
            Ok(_) => return,
            Err(pending) => {
                request = pending;
                backoff.pause();
            }
        }
    }
}

/// Call `poll` until it returns `Some`, sleeping between calls as a sleeping wait does.
pub(super) fn poll<T>(mut poll: impl FnMut() -> Option<T>) -> T {
    let mut backoff = Backoff::new();
    loop {
        if let Some(v) = poll() {
            return v;
        }
        backoff.pause();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn choice_follows_ranks_per_core_and_override() {
        use WaitPolicy::{Block, Sleep};
        assert_eq!(WaitPolicy::choose(None, Some(4), 2), Sleep);
        assert_eq!(WaitPolicy::choose(None, Some(2), 2), Block);
        assert_eq!(WaitPolicy::choose(None, Some(1), 16), Block);
        // A singleton (no mpirun) has no local size.
        assert_eq!(WaitPolicy::choose(None, None, 1), Block);
        assert_eq!(WaitPolicy::choose(Some("sleep"), Some(1), 16), Sleep);
        assert_eq!(WaitPolicy::choose(Some(" block\n"), Some(16), 2), Block);
        assert_eq!(WaitPolicy::choose(Some("auto"), Some(3), 2), Sleep);
        assert_eq!(WaitPolicy::choose(Some("bogus"), Some(2), 2), Block);
    }

    #[test]
    fn backoff_grows_by_half_to_the_cap() {
        let mut b = Backoff::new();
        for _ in 0..SPINS {
            b.pause();
            assert_eq!(b.next_sleep(), FIRST_SLEEP);
        }
        b.pause();
        assert_eq!(b.next_sleep(), Duration::from_micros(30));
        b.pause();
        assert_eq!(b.next_sleep(), Duration::from_micros(45));
        // 20 µs · 1.5^k reaches 1 ms after 10 sleeps; then it stays there.
        for _ in 0..9 {
            b.pause();
        }
        assert_eq!(b.next_sleep(), MAX_SLEEP);
        b.pause();
        assert_eq!(b.next_sleep(), MAX_SLEEP);
    }

    #[test]
    fn poll_returns_the_first_value() {
        let mut calls = 0;
        let got = poll(|| {
            calls += 1;
            (calls == 12).then_some(calls * 10)
        });
        assert_eq!((got, calls), (120, 12));
    }
}
