//! Collective end-of-phase error agreement: one `error:` line on rank 0, failure everywhere.
//!
//! Each phase of a command (read, partition, each frame) ends with [`agree`]: every rank passes
//! its local outcome, and either every rank gets its value back or every rank gets the same
//! [`PhaseError`], carrying the message of the lowest failing rank. The binary then calls
//! [`PhaseError::report`] (which prints `error: <message>` on rank 0 only) and exits with
//! [`EXIT_PHASE_ERROR`] on every rank.
//!
//! Panics are different: a rank that panics cannot take part in a collective, so
//! [`install_panic_abort`] installs a hook that prints the panic with its rank on stderr and
//! ends the whole MPI job at once with `MPI_Abort` (Open MPI then kills every rank, within
//! about a second), so no rank waits forever for the one that died.

use std::fmt::Display;
use std::io::Write as _;

use thiserror::Error;

use crate::{mpi_comm, CommError, Communicator, ReduceOp};

/// Exit status of every rank after a phase failed.
pub const EXIT_PHASE_ERROR: i32 = 1;
/// Exit status (the `MPI_Abort` error code) after a panic, as Rust uses for panics.
pub const EXIT_PANIC: i32 = 101;

/// The start of a [`PhaseError`]'s message when the check itself could not communicate.
const COMM_FAILED: &str = "communication failed during the error check: ";

/// A phase failed on at least one rank; every rank holds the same value.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[error("{message}")]
pub struct PhaseError {
    /// The lowest rank that failed.
    pub rank: usize,
    /// That rank's error message.
    pub message: String,
}

impl PhaseError {
    /// Print `error: <message>` on stderr if `rank` is 0; other ranks print nothing.
    pub fn report(&self, rank: usize) {
        if rank == 0 {
            let mut err = std::io::stderr().lock();
            let _ = writeln!(err, "error: {}", self.message);
            let _ = err.flush();
        }
    }

    fn from_comm(comm: &dyn Communicator, e: &CommError) -> PhaseError {
        PhaseError {
            rank: comm.rank(),
            message: format!("{COMM_FAILED}{e}"),
        }
    }

    /// Whether the check itself failed (a peer is gone): then the ranks did not all agree, and
    /// no further collective may be attempted.
    pub fn is_comm_failure(&self) -> bool {
        self.message.starts_with(COMM_FAILED)
    }
}

/// The collective end-of-phase check: `Ok(value)` on every rank if every rank's `local` is
/// `Ok`; otherwise `Err` on every rank, with the lowest failing rank's number and message.
/// Collective: every rank must call it, in the same order as its other collectives.
///
/// If the communicator itself fails during the check (a thread peer died), this rank's result
/// is an error naming that failure.
pub fn agree<T, E: Display>(comm: &dyn Communicator, local: Result<T, E>) -> Result<T, PhaseError> {
    let me = comm.rank();
    let mut lowest = [if local.is_err() { me as u64 } else { u64::MAX }];
    comm.allreduce_u64(&mut lowest, ReduceOp::Min)
        .map_err(|e| PhaseError::from_comm(comm, &e))?;
    let failed = usize::try_from(lowest[0]).ok().filter(|&r| r < comm.size());
    match (local, failed) {
        (Ok(value), None) => Ok(value),
        (local, Some(rank)) => {
            let mut message = match local {
                Err(e) if rank == me => format!("{e:#}").into_bytes(),
                _ => Vec::new(),
            };
            comm.broadcast(rank, &mut message)
                .map_err(|e| PhaseError::from_comm(comm, &e))?;
            Err(PhaseError {
                rank,
                message: String::from_utf8_lossy(&message).into_owned(),
            })
        }
        // Unreachable with a correct communicator: this rank failed but the minimum says none.
        (Err(e), None) => Err(PhaseError {
            rank: me,
            message: format!("{e:#}"),
        }),
    }
}

/// Install a panic hook for an MPI program: on a panic in any thread it prints
/// `rank <rank>: panic at <file:line>: <message>` on stderr and calls `MPI_Abort` with
/// [`EXIT_PANIC`], which ends every rank of the job (not just this one). Without MPI
/// initialised it exits the process with [`EXIT_PANIC`] instead.
///
/// Call it once, right after [`mpi_comm::MpiComm::init`], passing the world rank. Not for
/// thread-rank tests: the hook is process-wide and would end the test binary.
pub fn install_panic_abort(rank: usize) {
    std::panic::set_hook(Box::new(move |info| {
        let payload = info.payload();
        let message = payload
            .downcast_ref::<&str>()
            .map(|s| (*s).to_owned())
            .or_else(|| payload.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "(non-string panic payload)".to_owned());
        let location = info
            .location()
            .map(|l| format!("{}:{}", l.file(), l.line()))
            .unwrap_or_else(|| "unknown location".to_owned());
        {
            let mut err = std::io::stderr().lock();
            let _ = writeln!(err, "rank {rank}: panic at {location}: {message}");
            let _ = err.flush();
        }
        mpi_comm::abort_world(EXIT_PANIC)
    }));
}
