//! `comm` under MPI: the self-test bodies at 1..=5 ranks (one launch each), a singleton run,
//! the bodies with the same-host transport off and with either way of waiting, and the failure
//! behaviour of a 3-rank job (a panic; a bad input).

use std::process::Command;
use std::time::{Duration, Instant};

use tests::{mpirun, mpirun_ok};

const COMM_CHECK: &str = env!("CARGO_BIN_EXE_comm_check");
const PANIC_CHECK: &str = env!("CARGO_BIN_EXE_panic_check");
const TIMEOUT: Duration = Duration::from_secs(60);

/// Every rank of an `np`-rank launch reports that all bodies passed.
fn comm_check(np: usize) {
    comm_check_with(np, &[]);
}

/// [`comm_check`] with environment settings `VAR=value` for every rank (through `env`).
fn comm_check_with(np: usize, vars: &[&str]) {
    let stdout = if vars.is_empty() {
        mpirun_ok(np, COMM_CHECK, &[], TIMEOUT)
    } else {
        let mut args = vars.to_vec();
        args.push(COMM_CHECK);
        mpirun_ok(np, "env", &args, TIMEOUT)
    };
    let bodies = comm::selftest::BODIES.len();
    for rank in 0..np {
        let line = format!("comm_check rank {rank} of {np}: all {bodies} bodies passed");
        assert!(
            stdout.lines().any(|l| l == line),
            "missing `{line}` in:\n{stdout}"
        );
    }
    for (name, _) in comm::selftest::BODIES {
        let line = format!("comm_check: {name} ok");
        assert!(stdout.lines().any(|l| l == line), "missing `{line}`");
    }
}

#[test]
fn comm_check_np1() {
    comm_check(1);
}

#[test]
fn comm_check_np2() {
    comm_check(2);
}

#[test]
fn comm_check_np3() {
    comm_check(3);
}

#[test]
fn comm_check_np4() {
    comm_check(4);
}

#[test]
fn comm_check_np5() {
    comm_check(5);
}

/// Large messages through Open MPI itself when the shared-memory transport is off.
#[test]
fn comm_check_np3_without_shared_memory() {
    comm_check_with(3, &["TESSERA_MPI_SHM=off"]);
}

/// Sleeping waits where they would not be chosen (two ranks, at least two cores), with and
/// without the shared-memory transport.
#[test]
fn comm_check_np2_sleeping_waits() {
    comm_check_with(2, &["TESSERA_MPI_WAIT=sleep"]);
    comm_check_with(2, &["TESSERA_MPI_WAIT=sleep", "TESSERA_MPI_SHM=off"]);
}

/// Blocking waits where sleeping ones may be chosen (five ranks on a small host).
#[test]
fn comm_check_np5_blocking_waits() {
    comm_check_with(5, &["TESSERA_MPI_WAIT=block"]);
}

/// Without `mpirun` the program is an MPI singleton of one rank.
#[test]
fn comm_check_singleton() {
    let out = Command::new("timeout")
        .args(["-k", "5", "60", COMM_CHECK])
        .output()
        .expect("run comm_check");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}\n{stdout}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    let line = format!(
        "comm_check rank 0 of 1: all {} bodies passed",
        comm::selftest::BODIES.len()
    );
    assert!(stdout.lines().any(|l| l == line), "{stdout}");
}

/// Rank 1 of 3 panics while the others wait in a barrier: the job ends non-zero within 10 s
/// and stderr carries the panic message with its rank.
#[test]
fn panic_aborts_the_job() {
    let start = Instant::now();
    let out = mpirun(3, PANIC_CHECK, &["panic"], Duration::from_secs(30));
    let elapsed = start.elapsed();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "exit status {}", out.status);
    assert!(elapsed < Duration::from_secs(10), "took {elapsed:?}");
    assert!(
        stderr.lines().any(|l| l.starts_with("rank 1: panic at ")
            && l.ends_with(": simulated panic in the middle of a phase")),
        "no panic message on stderr:\n{stderr}"
    );
}

/// Rank 2 of 3 meets a bad input: exactly one `error:` line (from rank 0), and every rank
/// exits with status 1.
#[test]
fn bad_input_prints_one_error_and_fails_every_rank() {
    let out = mpirun(3, PANIC_CHECK, &["bad-input"], Duration::from_secs(30));
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "exit status {}", out.status);
    let errors: Vec<&str> = stderr.lines().filter(|l| l.starts_with("error:")).collect();
    assert_eq!(
        errors,
        ["error: bad input: simulated.vtk line 3: expected POINTS, found POINTZ"],
        "stderr:\n{stderr}"
    );
    for rank in 0..3 {
        let line = format!("panic_check rank {rank}: exit status 1");
        assert!(
            stdout.lines().any(|l| l == line),
            "missing `{line}`:\n{stdout}"
        );
    }
}
