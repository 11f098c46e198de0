//! MPI self-check of the `comm` crate: every `comm::selftest` body on the world communicator.
//!
//! Run under `mpirun -np N` (or alone, as a singleton). Prints one line per body on rank 0 and
//! `comm_check rank R of N: all K bodies passed` on every rank; a failed body prints its
//! message on stderr and aborts the job with status 2.

use std::process::ExitCode;

use comm::selftest::BODIES;
use comm::Communicator;

fn main() -> ExitCode {
    let Some(world) = tests::init_world() else {
        return ExitCode::FAILURE;
    };
    let (rank, size) = (world.rank(), world.size());
    for &(name, body) in BODIES {
        if let Err(e) = body(&world) {
            eprintln!("comm_check rank {rank} of {size}: {name} FAILED: {e}");
            world.abort(2);
        }
        if rank == 0 {
            println!("comm_check: {name} ok");
        }
    }
    println!(
        "comm_check rank {rank} of {size}: all {} bodies passed",
        BODIES.len()
    );
    drop(world);
    ExitCode::SUCCESS
}
