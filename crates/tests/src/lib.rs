//! Shared helpers for the cross-crate and `mpirun` integration tests.
//!
//! Self-checking MPI test programs live in `src/bin/`; the tests in `tests/` launch each with
//! [`mpirun`] for several rank counts, always under a timeout.

use std::process::{Command, Output, Stdio};
use std::time::Duration;

/// Environment for Open MPI on one host, as root: shared memory and loopback only, quiet; and
/// hwloc's GL probe off (it opens the X display at start-up, and a job then dies with that
/// display when another test's Xvfb goes away).
pub const MPI_ENV: [(&str, &str); 9] = [
    ("OMPI_ALLOW_RUN_AS_ROOT", "1"),
    ("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1"),
    ("OMPI_MCA_rmaps_base_oversubscribe", "1"),
    ("OMPI_MCA_btl", "self,vader,tcp"),
    ("OMPI_MCA_btl_tcp_if_include", "lo"),
    ("OMPI_MCA_oob_tcp_if_include", "lo"),
    ("OMPI_MCA_btl_vader_single_copy_mechanism", "none"),
    ("OMPI_MCA_mpi_yield_when_idle", "1"),
    ("HWLOC_COMPONENTS", "-gl"),
];

/// Run `program args...` under `mpirun -np np` (oversubscribed, allowed as root), killed after
/// `timeout`. Returns the finished process's output; a timeout is reported as a panic naming
/// the command, so a hang never eats CI's budget.
pub fn mpirun(np: usize, program: &str, args: &[&str], timeout: Duration) -> Output {
    let secs = timeout.as_secs().max(1).to_string();
    let mut cmd = Command::new("timeout");
    cmd.args(["-k", "5", &secs, "mpirun", "-np", &np.to_string()])
        .args(["--oversubscribe", "--bind-to", "none"])
        .arg(program)
        .args(args)
        .envs(MPI_ENV)
        .stdin(Stdio::null());
    let started = std::time::Instant::now();
    let out = cmd
        .output()
        .unwrap_or_else(|e| panic!("cannot start mpirun: {e}"));
    // 124/137 are `timeout`'s codes, but a job whose rank was killed also exits 137: only a
    // run that lasted the whole limit timed out.
    let limit_reached = started.elapsed() >= Duration::from_secs(timeout.as_secs().max(1));
    if matches!(out.status.code(), Some(124) | Some(137)) && limit_reached {
        panic!(
            "mpirun -np {np} {program} {args:?} timed out after {secs} s\nstdout:\n{}\nstderr:\n{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
    }
    out
}

/// Like [`mpirun`] but asserts success, printing both streams on failure.
pub fn mpirun_ok(np: usize, program: &str, args: &[&str], timeout: Duration) -> String {
    let out = mpirun(np, program, args, timeout);
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "mpirun -np {np} {program} {args:?} failed ({})\nstdout:\n{stdout}\nstderr:\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    stdout
}

/// Start MPI for a self-checking program and make a panic abort the whole job; `None` (after
/// printing the error) when MPI cannot start.
pub fn init_world() -> Option<comm::mpi_comm::MpiComm> {
    match comm::mpi_comm::MpiComm::init() {
        Ok(w) => {
            comm::phase::install_panic_abort(comm::Communicator::rank(&w));
            Some(w)
        }
        Err(e) => {
            eprintln!("error: {e}");
            None
        }
    }
}
