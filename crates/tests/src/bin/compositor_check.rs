//! MPI self-check of the compositor: every strategy and mode, IceT's edge cases and (at 3 and
//! 7 ranks) the odd image sizes, each against the serial reference, in one launch.
//!
//! Prints `compositor_check rank R of N: K cases passed` on every rank when all pass; else
//! each mismatch on stderr, and every rank exits with status 1.

use std::process::ExitCode;

use comm::{Communicator, ReduceOp};
use compositor::check::{edge_cases, odd_size_cases, run_cases, strategy_cases, Shape};

fn main() -> ExitCode {
    let Some(world) = tests::init_world() else {
        return ExitCode::FAILURE;
    };
    let (rank, p) = (world.rank(), world.size());
    let mut cases = strategy_cases(
        p,
        1000 + p as u64,
        Shape {
            max_side: 64,
            max_grid: 4,
        },
    );
    cases.extend(edge_cases(p, 2000 + p as u64));
    if p == 3 || p == 7 {
        for (w, h) in [(1, 1), (509, 503), (997, 1)] {
            cases.extend(odd_size_cases(p, w, h, 3000 + p as u64));
        }
    }
    let report = match run_cases(&world, &cases) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("compositor_check rank {rank} of {p}: {e}");
            world.abort(2);
        }
    };
    for f in &report.failures {
        eprintln!("compositor_check: {f}");
    }
    let mut bad = [report.failures.len() as u64];
    if let Err(e) = world.allreduce_u64(&mut bad, ReduceOp::Sum) {
        eprintln!("compositor_check rank {rank} of {p}: {e}");
        world.abort(2);
    }
    let status = if bad[0] == 0 {
        println!(
            "compositor_check rank {rank} of {p}: {} cases passed (max error {:?})",
            report.cases, report.max_error
        );
        ExitCode::SUCCESS
    } else {
        println!(
            "compositor_check rank {rank} of {p}: {} failures over all ranks",
            bad[0]
        );
        ExitCode::FAILURE
    };
    drop(world);
    status
}
