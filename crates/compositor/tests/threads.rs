//! Every strategy and mode against the serial reference on thread ranks, P = 1..=33.

use compositor::check::{
    edge_cases, odd_size_cases, run_cases, strategy_cases, Case, Report, Shape,
};

fn run_all(p: usize, cases: &[Case]) -> Report {
    let reps = comm::threads::run_ok(p, |c| run_cases(c, cases));
    let mut total = Report::default();
    for (rank, r) in reps.into_iter().enumerate() {
        let r = r.unwrap_or_else(|e| panic!("p={p} rank {rank}: {e}"));
        assert_eq!(r.cases, cases.len());
        total.failures.extend(r.failures);
        for (m, e) in total.max_error.iter_mut().zip(r.max_error) {
            *m = m.max(e);
        }
    }
    assert!(
        total.failures.is_empty(),
        "p={p}: {} failures:\n{}",
        total.failures.len(),
        total.failures.join("\n")
    );
    total
}

#[test]
fn strategies_small_p() {
    for p in 1..=8 {
        let cases = [
            strategy_cases(
                p,
                11 + p as u64,
                Shape {
                    max_side: 64,
                    max_grid: 4,
                },
            ),
            edge_cases(p, 5 + p as u64),
        ]
        .concat();
        let r = run_all(p, &cases);
        eprintln!("p={p}: {} cases, max error {:?}", cases.len(), r.max_error);
    }
}

#[test]
fn strategies_large_p() {
    for p in 9..=33 {
        let shape = Shape {
            max_side: 12,
            max_grid: if p % 4 == 0 { 4 } else { 2 },
        };
        let mut cases = strategy_cases(p, 101 + p as u64, shape);
        if p % 8 == 1 {
            cases.extend(edge_cases(p, 77 + p as u64));
        }
        run_all(p, &cases);
    }
}

#[test]
fn odd_sizes() {
    for p in [3, 7] {
        for (w, h) in [(1, 1), (509, 503), (997, 1)] {
            run_all(p, &odd_size_cases(p, w, h, 9));
        }
    }
}
