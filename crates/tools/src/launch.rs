//! How this process was started: its MPI rank from the launcher's environment (before MPI is
//! initialised), for commands that run on rank 0 only.

/// The rank the MPI launcher gave this process (Open MPI, MPICH/PMI, Slurm), 0 without one.
pub fn env_rank() -> usize {
    [
        "OMPI_COMM_WORLD_RANK",
        "PMI_RANK",
        "PMIX_RANK",
        "SLURM_PROCID",
    ]
    .iter()
    .find_map(|k| std::env::var(k).ok()?.parse().ok())
    .unwrap_or(0)
}
