//! How this process was started: its MPI rank and the ranks on its host, from the launcher's
//! environment (before MPI is initialised).

/// The first of the launchers' variables `keys` that is set to a number.
fn env_number(keys: &[&str]) -> Option<usize> {
    keys.iter()
        .find_map(|k| std::env::var(k).ok()?.parse().ok())
}

/// The rank the MPI launcher gave this process (Open MPI, MPICH/PMI, Slurm), 0 without one.
pub fn env_rank() -> usize {
    env_number(&[
        "OMPI_COMM_WORLD_RANK",
        "PMI_RANK",
        "PMIX_RANK",
        "SLURM_PROCID",
    ])
    .unwrap_or(0)
}

/// How many ranks the launcher started in all (Open MPI, MPICH/PMI, Slurm); 1 without one.
pub fn env_world_size() -> usize {
    env_number(&["OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "SLURM_NTASKS"])
        .filter(|&n| n > 0)
        .unwrap_or(1)
}

/// How many ranks of this job the launcher put on this host (Open MPI, MPICH/PMI, Slurm); 1
/// without a launcher.
pub fn env_local_size() -> usize {
    env_number(&[
        "OMPI_COMM_WORLD_LOCAL_SIZE",
        "MPI_LOCALNRANKS",
        "SLURM_NTASKS_PER_NODE",
    ])
    .filter(|&n| n > 0)
    .unwrap_or(1)
}
