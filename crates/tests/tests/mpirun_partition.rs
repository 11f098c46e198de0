//! `partition` under MPI: the self-checking `partition_check` program, one launch per rank
//! count (1..=5), every case in a loop inside it.

use std::time::Duration;

use tests::mpirun_ok;

const PARTITION_CHECK: &str = env!("CARGO_BIN_EXE_partition_check");
const TIMEOUT: Duration = Duration::from_secs(120);
/// Cases in `partition_check` (its mesh cases plus the NaN error case).
const CASES: usize = 9;

fn partition_check(np: usize) {
    let stdout = mpirun_ok(np, PARTITION_CHECK, &[], TIMEOUT);
    for rank in 0..np {
        let line = format!("partition_check rank {rank} of {np}: all {CASES} cases passed");
        assert!(
            stdout.lines().any(|l| l == line),
            "missing `{line}` in:\n{stdout}"
        );
    }
}

#[test]
fn partition_check_np1() {
    partition_check(1);
}

#[test]
fn partition_check_np2() {
    partition_check(2);
}

#[test]
fn partition_check_np3() {
    partition_check(3);
}

#[test]
fn partition_check_np4() {
    partition_check(4);
}

#[test]
fn partition_check_np5() {
    partition_check(5);
}
