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

/// The environment variable that sets each rank's worker threads: `auto` (the default), a
/// positive count, `share` (the host's cores divided among its ranks) or `cores` (every core,
/// for every rank).
pub const THREADS_ENV: &str = "TESSERA_THREADS";

/// The environment variable that says what to do with the MPI launcher's CPU binding: `auto`
/// (the default) widens a rank's affinity to every core of the host when the binding leaves
/// cores idle (Open MPI binds each rank to one core when it starts two ranks or fewer, so one
/// rank on a 2-core host rendered on half of it); `keep` leaves the binding as it is.
pub const BIND_ENV: &str = "TESSERA_BIND";

/// How many worker threads each rank runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Threads {
    /// [`Threads::Cores`] while the host has at least as many cores as ranks, else
    /// [`Threads::Share`] (one thread each: the ranks alone already fill the cores). Measured
    /// on this 2-core machine with whole frames under mpirun: at P = 2 every core per rank
    /// took no longer frames and less CPU time than one thread each (heated disk median
    /// frames 0.12–0.25 s against 0.14–0.29 s, task-clock 1.3–1.4 s against 1.5–1.7 s per
    /// run); at P = 4 two threads per rank gained nothing over one.
    Auto,
    /// The host's cores divided among its ranks, at least one each.
    Share,
    /// One thread per core in every rank: a rank that still renders uses the cores of the
    /// ranks that finished (their MPI waits sleep instead of spinning).
    Cores,
    /// Exactly this many.
    Count(usize),
}

impl Threads {
    /// Parse a [`THREADS_ENV`] value.
    pub fn parse(s: &str) -> Result<Threads> {
        match s.trim() {
            "auto" => Ok(Threads::Auto),
            "share" => Ok(Threads::Share),
            "cores" => Ok(Threads::Cores),
            n => match n.parse::<usize>() {
                Ok(n) if n > 0 => Ok(Threads::Count(n)),
                _ => anyhow::bail!(
                    "{THREADS_ENV} must be `auto`, `share`, `cores` or a positive thread count, got {s:?}"
                ),
            },
        }
    }

    /// [`THREADS_ENV`]'s choice, [`Threads::Auto`] when it is not set.
    pub fn from_env() -> Result<Threads> {
        match std::env::var(THREADS_ENV) {
            Ok(v) => Threads::parse(&v),
            Err(_) => Ok(Threads::Auto),
        }
    }

    /// Threads for one of `local_ranks` ranks on a host of `cores` cores.
    pub fn per_rank(self, local_ranks: usize, cores: usize) -> usize {
        match self {
            Threads::Auto if local_ranks <= cores => cores.max(1),
            Threads::Auto | Threads::Share => (cores / local_ranks.max(1)).max(1),
            Threads::Cores => cores.max(1),
            Threads::Count(n) => n,
        }
    }
}

/// Initialise MPI (a singleton without mpirun) and make a panic abort the whole job. Each
/// rank's thread pool gets [`Threads::from_env`]'s size. When the ranks of this host run more
/// threads in all than it has cores, MPI waits sleep (comm's `TESSERA_MPI_WAIT=sleep`, unless
/// that is set) so that a waiting rank leaves its core to one still rendering.
pub fn start_mpi() -> Result<MpiComm> {
    // A bad setting is reported once, collectively, after MPI started; every rank stops.
    let threads = Threads::from_env();
    let local = crate::launch::env_local_size();
    let keep = match std::env::var(BIND_ENV).as_deref() {
        Ok("keep") => Ok(true),
        Ok("auto") | Err(_) => Ok(false),
        Ok(v) => Err(anyhow::anyhow!(
            "{BIND_ENV} must be `auto` or `keep`, got {v:?}"
        )),
    };
    let mut cores = host_cores();
    if widens(
        local,
        cores,
        online_cores(),
        keep.as_ref().is_ok_and(|k| !k),
    ) {
        widen_affinity();
        cores = host_cores();
    }
    let per_rank = threads.as_ref().map_or(1, |t| t.per_rank(local, cores));
    if local > 1
        && local * per_rank > cores
        && std::env::var_os(comm::mpi_comm::wait::WAIT_ENV).is_none()
    {
        // Before MPI starts, while this process has no other thread reading its environment.
        std::env::set_var(comm::mpi_comm::wait::WAIT_ENV, "sleep");
    }
    let comm = MpiComm::init().map_err(|e| anyhow::anyhow!("cannot start MPI: {e}"))?;
    comm::phase::install_panic_abort(comm.rank());
    phase(&comm, keep)?;
    phase(&comm, threads)?;
    // An already-built global pool (a second call in one process) keeps its size.
    let _ = rayon::ThreadPoolBuilder::new()
        .num_threads(per_rank)
        .build_global();
    Ok(comm)
}

/// The cores this process may use (its affinity mask).
fn host_cores() -> usize {
    std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
}

/// The host's online cores (whatever this process is bound to).
fn online_cores() -> usize {
    // SAFETY: sysconf reads a system constant.
    let n = unsafe { libc::sysconf(libc::_SC_NPROCESSORS_ONLN) };
    usize::try_from(n).unwrap_or(1).max(1)
}

/// Whether the `local` ranks of this host, bound to `mask` cores each of its `online`, leave
/// cores idle that widening (when `allowed`) would give them.
fn widens(local: usize, mask: usize, online: usize, allowed: bool) -> bool {
    allowed && mask < online && local.max(1) * mask < online
}

/// Lets this process (and the threads it starts from now on) run on every core the kernel
/// allows it (the container's cpuset still applies); on failure the binding stays.
fn widen_affinity() {
    // SAFETY: a zeroed cpu_set_t is a valid empty set; CPU_SET stays within its size, and
    // sched_setaffinity only reads the set.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        for cpu in 0..libc::CPU_SETSIZE as usize {
            libc::CPU_SET(cpu, &mut set);
        }
        let _ = libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set);
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_binding_that_leaves_cores_idle_is_widened() {
        // One rank bound to 1 of 2 cores (Open MPI's default for -np 1 and 2): widened.
        assert!(widens(1, 1, 2, true));
        // Two ranks bound to a core each fill the host: kept.
        assert!(!widens(2, 1, 2, true));
        // Two ranks on one socket each of a 64-core host: widened; unbound: nothing to do.
        assert!(widens(2, 16, 64, true));
        assert!(!widens(1, 64, 64, true));
        // TESSERA_BIND=keep.
        assert!(!widens(1, 1, 2, false));
    }

    #[test]
    fn threads_per_rank_for_each_choice() {
        let auto = Threads::parse("auto").unwrap();
        assert_eq!(auto, Threads::Auto);
        // 2 cores: every core for 1 or 2 ranks, one thread each beyond.
        let per = |t: Threads, ranks| t.per_rank(ranks, 2);
        assert_eq!([1, 2, 3, 4, 5].map(|n| per(auto, n)), [2, 2, 1, 1, 1]);
        // 16 cores: the share rounds down, never below one.
        assert_eq!(
            [1, 3, 16, 40].map(|n| Threads::Share.per_rank(n, 16)),
            [16, 5, 1, 1]
        );
        assert_eq!(Threads::parse(" cores ").unwrap().per_rank(4, 16), 16);
        assert_eq!(Threads::parse("3").unwrap().per_rank(4, 16), 3);
        for bad in ["0", "-1", "two", ""] {
            let e = Threads::parse(bad).unwrap_err().to_string();
            assert!(
                e.contains(THREADS_ENV) && e.contains(&format!("{bad:?}")),
                "{e}"
            );
        }
    }
}
