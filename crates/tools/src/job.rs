//! An MPI job: the world communicator, the panic hook, and collective phases whose errors
//! become one `error:` line on rank 0 and a non-zero exit on every rank.

use anyhow::Result;
use comm::mpi_comm::MpiComm;
use comm::phase::{agree, PhaseError};
use comm::Communicator;

/// An error every rank agreed on; `main` prints it on rank 0 only.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct Collective(pub PhaseError);

/// The world of this run.
pub struct Job {
    pub comm: MpiComm,
}

impl Job {
    /// Initialise MPI (a singleton without mpirun) and make a panic abort the whole job.
    pub fn start() -> Result<Job> {
        let comm = MpiComm::init().map_err(|e| anyhow::anyhow!("cannot start MPI: {e}"))?;
        comm::phase::install_panic_abort(comm.rank());
        Ok(Job { comm })
    }

    pub fn rank(&self) -> usize {
        self.comm.rank()
    }

    pub fn size(&self) -> usize {
        self.comm.size()
    }

    /// End a phase: every rank's `local` result is checked collectively; on any failure every
    /// rank returns the same [`Collective`] error.
    pub fn phase<T, E: std::fmt::Display>(&self, local: std::result::Result<T, E>) -> Result<T> {
        agree(&self.comm, local).map_err(|e| Collective(e).into())
    }
}
