//! The MPI world of a run and collective phases: a phase's error on any rank becomes one
//! [`Collective`] error on every rank, printed once, on rank 0, before any rank returns.

use anyhow::Result;
use comm::mpi_comm::MpiComm;
use comm::phase::{agree, PhaseError};
use comm::Communicator;

/// An error every rank agreed on, already printed on rank 0 (`main` prints nothing more).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct Collective(pub PhaseError);

/// Initialise MPI (a singleton without mpirun) and make a panic abort the whole job. Each
/// rank's thread pool gets its share of the host's cores (cores / ranks on this host), so
/// several ranks on one node do not oversubscribe it.
pub fn start_mpi() -> Result<MpiComm> {
    let comm = MpiComm::init().map_err(|e| anyhow::anyhow!("cannot start MPI: {e}"))?;
    comm::phase::install_panic_abort(comm.rank());
    let threads = threads_per_rank(crate::launch::env_local_size());
    // An already-built global pool (a second call in one process) keeps its size.
    let _ = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build_global();
    Ok(comm)
}

/// This host's cores divided among its `local_ranks` ranks, at least one each.
pub fn threads_per_rank(local_ranks: usize) -> usize {
    let cores = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    (cores / local_ranks.max(1)).max(1)
}

/// End a phase: every rank's `local` result is checked collectively; on any failure rank 0
/// prints the one `error:` line and every rank returns the same [`Collective`] error. The ranks
/// wait for each other after the line is out: a rank that exited first would let mpirun kill
/// rank 0 before it printed.
pub fn phase<T, E: std::fmt::Display>(
    comm: &dyn Communicator,
    local: std::result::Result<T, E>,
) -> Result<T> {
    agree(comm, local).map_err(|e| {
        e.report(comm.rank());
        if !e.is_comm_failure() {
            let _ = comm.barrier();
        }
        Collective(e).into()
    })
}
