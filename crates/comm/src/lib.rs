//! The message-passing seam: one small communicator trait, implemented over MPI (rsmpi) and
//! over in-process thread ranks for fast unit tests.
//!
//! All byte buffers are opaque; callers encode their own data. Every operation returns
//! `Result` so that a failed peer becomes an error instead of a hang.
//!
//! - [`threads::run`] starts `n` in-process ranks (threads), each with a [`threads::ThreadComm`];
//! - [`mpi_comm::MpiComm::init`] initialises MPI and hands back the world communicator;
//! - [`phase::agree`] is the collective end-of-phase check, [`phase::install_panic_abort`] the
//!   panic hook that ends a whole MPI job;
//! - [`selftest`] holds the test bodies that both implementations must pass;
//! - [`Communicator::exchange_lent`] returns [`Received`] messages that may stay in the
//!   transport's memory (the MPI implementation lends same-host peers' large messages in place
//!   from their shared segments; see [`mpi_comm`]);
//! - [`Communicator::exchange_written`] and [`Communicator::send_written`] send messages that
//!   the caller writes in place (a [`Writer`] fills each message's bytes where the transport
//!   sends it from: for the MPI implementation, a block of the shared segment).
//!
//! # Tags
//!
//! User tags are `0..=MAX_USER_TAG` (below 2^31, so they fit MPI's `int` tags; Open MPI's
//! `MPI_TAG_UB` is 2^31 − 1). Tags from [`RESERVED_TAG_BASE`] up are reserved for the
//! collectives that the thread communicator builds over point-to-point messages; passing one
//! to `send`, `recv`, `sendrecv` or `exchange` is an [`CommError::Invalid`] error.
//!
//! # Argument checks
//!
//! Bad ranks, reserved tags, colours or keys that MPI cannot represent, and all-to-all-v with the
//! wrong number of buffers are detected locally, before anything is sent, and returned as errors;
//! when every rank passes the same bad argument, every rank gets the same error.

pub mod mpi_comm;
pub mod phase;
mod received;
pub mod selftest;
pub mod threads;

pub use received::{Lent, Received};

use thiserror::Error;

/// What went wrong in a communication.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum CommError {
    /// Another rank failed (panicked or returned early); this rank gives up cleanly.
    #[error("rank {0} failed")]
    PeerFailed(usize),
    /// A rank number outside `0..size`.
    #[error("rank {rank} out of range for a communicator of size {size}")]
    BadRank { rank: usize, size: usize },
    /// Argument shapes that do not match the communicator (e.g. all-to-all-v with the wrong count).
    #[error("invalid argument: {0}")]
    Invalid(String),
    /// An error reported by the MPI library.
    #[error("MPI: {0}")]
    Mpi(String),
    /// No message arrived within the communicator's deadline.
    #[error("timed out waiting for rank {0}")]
    Timeout(usize),
}

pub type Result<T> = std::result::Result<T, CommError>;

/// The largest tag a caller may use (2^31 − 1).
pub const MAX_USER_TAG: u32 = RESERVED_TAG_BASE - 1;
/// The first tag reserved for the communicators' own collectives (2^31).
pub const RESERVED_TAG_BASE: u32 = 1 << 31;
/// The largest colour or key accepted by `split` (MPI takes them as non-negative `int`s).
pub const MAX_SPLIT_VALUE: usize = i32::MAX as usize;

/// `Ok` when `rank` names a rank of a communicator of `size` ranks.
pub fn check_rank(rank: usize, size: usize) -> Result<()> {
    if rank < size {
        Ok(())
    } else {
        Err(CommError::BadRank { rank, size })
    }
}

/// `Ok` when `tag` is a user tag (not reserved).
pub fn check_user_tag(tag: u32) -> Result<()> {
    if tag <= MAX_USER_TAG {
        Ok(())
    } else {
        Err(CommError::Invalid(format!(
            "tag {tag} is reserved (user tags are 0..={MAX_USER_TAG})"
        )))
    }
}

/// `Ok` when `split`'s `color` and `key` are representable for MPI (at most 2^31 − 1).
pub fn check_split_args(color: Option<u32>, key: usize) -> Result<()> {
    if let Some(c) = color {
        if c as usize > MAX_SPLIT_VALUE {
            return Err(CommError::Invalid(format!(
                "split colour {c} exceeds {MAX_SPLIT_VALUE}"
            )));
        }
    }
    if key > MAX_SPLIT_VALUE {
        return Err(CommError::Invalid(format!(
            "split key {key} exceeds {MAX_SPLIT_VALUE}"
        )));
    }
    Ok(())
}

/// `Ok` when all-to-all-v got one buffer per rank.
pub fn check_alltoallv_len(buffers: usize, size: usize) -> Result<()> {
    if buffers == size {
        Ok(())
    } else {
        Err(CommError::Invalid(format!(
            "all-to-all-v needs one buffer per rank: got {buffers} for {size} ranks"
        )))
    }
}

/// Check every destination and tag of an `exchange` before anything is posted.
pub fn check_exchange(sends: &[Outgoing<'_>], recvs: &[(usize, u32)], size: usize) -> Result<()> {
    for &(dest, tag, _) in sends {
        check_rank(dest, size)?;
        check_user_tag(tag)?;
    }
    for &(src, tag) in recvs {
        check_rank(src, size)?;
        check_user_tag(tag)?;
    }
    Ok(())
}

/// Reduction operators for `allreduce_*`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ReduceOp {
    Sum,
    Min,
    Max,
}

/// One message of a batched exchange: `(peer rank, tag, bytes)`.
pub type Outgoing<'a> = (usize, u32, &'a [u8]);

/// Fills a message of a known length in place: called once with exactly that many bytes
/// (whose prior contents are unspecified), and must write all of them.
pub type Writer<'a> = &'a mut dyn FnMut(&mut [u8]);

/// One message of [`Communicator::exchange_written`]: `(peer rank, tag, length, writer)`.
pub type Written<'a> = (usize, u32, usize, Writer<'a>);

/// A buffer of `len` bytes filled by `write` (for transports that keep messages in their own
/// buffers).
pub fn written_vec(len: usize, write: Writer<'_>) -> Vec<u8> {
    let mut v = vec![0u8; len];
    write(&mut v);
    v
}

/// A communicator: a group of ranks that can exchange byte buffers.
///
/// Collective operations must be called by every rank of the communicator in the same order.
/// The trait is object safe: `split` hands back `Box<dyn Communicator>`.
pub trait Communicator: Send + Sync {
    /// This rank, in `0..size()`.
    fn rank(&self) -> usize;
    /// The number of ranks.
    fn size(&self) -> usize;

    /// Wait until every rank has arrived.
    fn barrier(&self) -> Result<()>;

    /// Send `data` to `dest` with `tag`. Never blocks on the receiver posting first
    /// (buffered or non-blocking underneath), so a ring of sends followed by receives is safe.
    fn send(&self, dest: usize, tag: u32, data: &[u8]) -> Result<()>;
    /// [`Communicator::send`] of a buffer the caller gives up, so that an implementation can
    /// keep it until the send completes instead of copying it (both implementations here do).
    fn send_vec(&self, dest: usize, tag: u32, data: Vec<u8>) -> Result<()> {
        self.send(dest, tag, &data)
    }
    /// Receive the next message from `src` with `tag` (messages between a pair with one tag
    /// arrive in the order sent).
    fn recv(&self, src: usize, tag: u32) -> Result<Vec<u8>>;
    /// Send to `dest` and receive from `src` at once (MPI_Sendrecv): one [`exchange`] of one
    /// send and one receive.
    ///
    /// [`exchange`]: Communicator::exchange
    fn sendrecv(
        &self,
        dest: usize,
        send_tag: u32,
        data: &[u8],
        src: usize,
        recv_tag: u32,
    ) -> Result<Vec<u8>> {
        let mut got = self.exchange(&[(dest, send_tag, data)], &[(src, recv_tag)])?;
        got.pop()
            .ok_or_else(|| CommError::Invalid("sendrecv received nothing".into()))
    }
    /// Post all `sends` and all receives `(src, tag)` at once and wait for all of them
    /// (non-blocking underneath). Returns the received buffers in the order of `recvs`.
    fn exchange(&self, sends: &[Outgoing<'_>], recvs: &[(usize, u32)]) -> Result<Vec<Vec<u8>>>;
    /// [`Communicator::exchange`] whose received messages may stay in the transport's memory
    /// (a same-host peer's shared segment) instead of being copied out; each such message is
    /// given back to its sender when its [`Received`] is dropped. The default copies nothing
    /// either: it wraps `exchange`'s buffers.
    fn exchange_lent(
        &self,
        sends: &[Outgoing<'_>],
        recvs: &[(usize, u32)],
    ) -> Result<Vec<Received>> {
        Ok(self
            .exchange(sends, recvs)?
            .into_iter()
            .map(Received::from)
            .collect())
    }

    /// [`Communicator::exchange_lent`] of messages that each sender writes in place: each
    /// [`Written`]'s writer fills its message's bytes where the transport sends them from (a
    /// block of this rank's shared segment for a large message to a same-host peer, so the
    /// message is written once and never copied). The default writes each into a new buffer.
    fn exchange_written(
        &self,
        sends: &mut [Written<'_>],
        recvs: &[(usize, u32)],
    ) -> Result<Vec<Received>> {
        let bufs: Vec<(usize, u32, Vec<u8>)> = sends
            .iter_mut()
            .map(|(dest, tag, len, write)| (*dest, *tag, written_vec(*len, &mut **write)))
            .collect();
        let out: Vec<Outgoing<'_>> = bufs.iter().map(|(d, t, b)| (*d, *t, &b[..])).collect();
        self.exchange_lent(&out, recvs)
    }
    /// [`Communicator::send`] of a message of `len` bytes that `write` fills in place (see
    /// [`Communicator::exchange_written`]).
    fn send_written(&self, dest: usize, tag: u32, len: usize, write: Writer<'_>) -> Result<()> {
        self.send_vec(dest, tag, written_vec(len, write))
    }

    /// Broadcast `data` from `root`; on other ranks `data` is replaced.
    fn broadcast(&self, root: usize, data: &mut Vec<u8>) -> Result<()>;
    /// Gather buffers of any size at `root`: `Some(all, in rank order)` there, `None` elsewhere.
    fn gather(&self, root: usize, data: &[u8]) -> Result<Option<Vec<Vec<u8>>>>;
    /// Gather buffers of any size on every rank, in rank order.
    fn allgather(&self, data: &[u8]) -> Result<Vec<Vec<u8>>>;
    /// All-to-all of variable sizes: `sends[r]` goes to rank r; returns what each rank sent here.
    fn alltoallv(&self, sends: &[Vec<u8>]) -> Result<Vec<Vec<u8>>>;
    /// Element-wise reduction over all ranks, in place.
    fn allreduce_u64(&self, values: &mut [u64], op: ReduceOp) -> Result<()>;
    /// Element-wise reduction over all ranks, in place.
    fn allreduce_f64(&self, values: &mut [f64], op: ReduceOp) -> Result<()>;

    /// Split into sub-communicators by `color` (ranks with `None` get `None`), ordered by
    /// `(key, rank)` inside each, as MPI_Comm_split does. Collective.
    fn split(&self, color: Option<u32>, key: usize) -> Result<Option<Box<dyn Communicator>>>;

    /// Abort the whole job with `code` (MPI_Abort); for thread ranks, fail every rank.
    fn abort(&self, code: i32) -> !;
}
