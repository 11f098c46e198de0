//! The compositor under MPI: `compositor_check` at 1..=7 ranks, one launch per rank count,
//! each looping over every strategy, mode and edge case; and at 4 ranks with the same-host
//! transport off and with blocking waits.

use std::time::Duration;

use tests::mpirun_ok;

const CHECK: &str = env!("CARGO_BIN_EXE_compositor_check");
const TIMEOUT: Duration = Duration::from_secs(120);

fn check(np: usize) {
    check_with(np, &[]);
}

/// [`check`] with environment settings `VAR=value` for every rank (through `env`).
fn check_with(np: usize, vars: &[&str]) {
    let stdout = if vars.is_empty() {
        mpirun_ok(np, CHECK, &[], TIMEOUT)
    } else {
        let mut args = vars.to_vec();
        args.push(CHECK);
        mpirun_ok(np, "env", &args, TIMEOUT)
    };
    for rank in 0..np {
        let prefix = format!("compositor_check rank {rank} of {np}: ");
        let line = stdout.lines().find(|l| l.starts_with(&prefix));
        assert!(
            line.is_some_and(|l| l.contains(" cases passed")),
            "rank {rank}: no pass line in:\n{stdout}"
        );
    }
}

#[test]
fn compositor_check_np1() {
    check(1);
}

#[test]
fn compositor_check_np2() {
    check(2);
}

#[test]
fn compositor_check_np3() {
    check(3);
}

#[test]
fn compositor_check_np4() {
    check(4);
}

#[test]
fn compositor_check_np5() {
    check(5);
}

#[test]
fn compositor_check_np6() {
    check(6);
}

#[test]
fn compositor_check_np7() {
    check(7);
}

/// Every image through Open MPI itself (the same-host shared-memory transport off), and with
/// blocking waits where sleeping ones may be chosen: the results do not depend on the
/// transport or on how ranks wait.
#[test]
fn compositor_check_np4_plain_mpi_and_blocking_waits() {
    check_with(4, &["TESSERA_MPI_SHM=off"]);
    check_with(4, &["TESSERA_MPI_WAIT=block"]);
}
