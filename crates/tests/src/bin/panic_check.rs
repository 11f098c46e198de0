//! Failure behaviour of an MPI job: `panic_check panic` or `panic_check bad-input`.
//!
//! - `panic`: after one all-reduce, rank 1 panics while the other ranks wait in a barrier; the
//!   panic hook must print the message and end the whole job (MPI_Abort).
//! - `bad-input`: in a simulated read phase rank 2 (the last rank if fewer) meets a bad input;
//!   the end-of-phase check must print one `error:` line (rank 0) and every rank exits with
//!   status 1, printing `panic_check rank R: exit status 1` on stdout first.

use std::process::ExitCode;

use comm::mpi_comm::MpiComm;
use comm::phase::{agree, install_panic_abort, EXIT_PHASE_ERROR};
use comm::{Communicator, ReduceOp};

/// The message of the simulated bad input.
const BAD_INPUT: &str = "bad input: simulated.vtk line 3: expected POINTS, found POINTZ";
/// The message of the simulated panic.
const PANIC: &str = "simulated panic in the middle of a phase";

fn main() -> ExitCode {
    let mode = std::env::args().nth(1).unwrap_or_default();
    if mode != "panic" && mode != "bad-input" {
        eprintln!("error: usage: panic_check panic|bad-input");
        return ExitCode::FAILURE;
    }
    let world = match MpiComm::init() {
        Ok(w) => w,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::FAILURE;
        }
    };
    install_panic_abort(world.rank());
    let code = if mode == "panic" {
        panic_mid_phase(&world)
    } else {
        bad_input(&world)
    };
    drop(world);
    ExitCode::from(code)
}

fn panic_mid_phase(world: &MpiComm) -> u8 {
    let mut v = [1u64];
    if let Err(e) = world.allreduce_u64(&mut v, ReduceOp::Sum) {
        eprintln!("error: {e}");
        return 1;
    }
    if world.rank() == 1 {
        panic!("{PANIC}");
    }
    // The other ranks wait here for rank 1, which never comes: only the abort ends them.
    match world.barrier() {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("error: {e}");
            1
        }
    }
}

fn bad_input(world: &MpiComm) -> u8 {
    let rank = world.rank();
    let culprit = 2.min(world.size() - 1);
    let read: Result<usize, String> = if rank == culprit {
        Err(BAD_INPUT.to_owned())
    } else {
        Ok(rank * 100)
    };
    match agree(world, read) {
        Ok(_) => 0,
        Err(e) => {
            e.report(rank);
            println!("panic_check rank {rank}: exit status {EXIT_PHASE_ERROR}");
            u8::try_from(EXIT_PHASE_ERROR).unwrap_or(1)
        }
    }
}
