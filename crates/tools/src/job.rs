//! The MPI world of a run and collective phases: a phase's error on any rank becomes one
//! [`Collective`] error on every rank, which `main` prints once, on rank 0.

use anyhow::Result;
use comm::mpi_comm::MpiComm;
use comm::phase::{agree, PhaseError};
use comm::Communicator;

/// An error every rank agreed on; `main` prints it on rank 0 only.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct Collective(pub PhaseError);

/// Initialise MPI (a singleton without mpirun) and make a panic abort the whole job.
pub fn start_mpi() -> Result<MpiComm> {
    let comm = MpiComm::init().map_err(|e| anyhow::anyhow!("cannot start MPI: {e}"))?;
    comm::phase::install_panic_abort(comm.rank());
    Ok(comm)
}

/// End a phase: every rank's `local` result is checked collectively; on any failure every
/// rank returns the same [`Collective`] error.
pub fn phase<T, E: std::fmt::Display>(
    comm: &dyn Communicator,
    local: std::result::Result<T, E>,
) -> Result<T> {
    agree(comm, local).map_err(|e| Collective(e).into())
}
