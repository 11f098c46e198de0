//! The message-passing seam: one small communicator trait, implemented over MPI (rsmpi) and
//! over in-process thread ranks for fast unit tests.
//!
//! All byte buffers are opaque; callers encode their own data. Every operation returns
//! `Result` so that a failed peer becomes an error instead of a hang.

pub mod mpi_comm;
pub mod phase;
pub mod threads;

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

/// Reduction operators for `allreduce_*`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ReduceOp {
    Sum,
    Min,
    Max,
}

/// One message of a batched exchange: `(peer rank, tag, bytes)`.
pub type Outgoing<'a> = (usize, u32, &'a [u8]);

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
    /// Receive the next message from `src` with `tag` (messages between a pair with one tag
    /// arrive in the order sent).
    fn recv(&self, src: usize, tag: u32) -> Result<Vec<u8>>;
    /// Send to `dest` and receive from `src` at once (MPI_Sendrecv).
    fn sendrecv(
        &self,
        dest: usize,
        send_tag: u32,
        data: &[u8],
        src: usize,
        recv_tag: u32,
    ) -> Result<Vec<u8>>;
    /// Post all `sends` and all receives `(src, tag)` at once and wait for all of them
    /// (non-blocking underneath). Returns the received buffers in the order of `recvs`.
    fn exchange(&self, sends: &[Outgoing<'_>], recvs: &[(usize, u32)]) -> Result<Vec<Vec<u8>>>;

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
