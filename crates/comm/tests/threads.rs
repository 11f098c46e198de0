//! The thread communicator against the shared self-test bodies, and its failure behaviour.

use std::time::{Duration, Instant};

use comm::phase::{agree, PhaseError};
use comm::selftest::{self, Body};
use comm::threads::{run, run_ok, run_with_timeout};
use comm::{CommError, Communicator, ReduceOp};

/// Run `body` on 1..=33 thread ranks; panic naming every (rank count, rank) that failed.
fn all_sizes(name: &str, body: Body) {
    let mut failures = Vec::new();
    for n in 1..=33 {
        for (rank, out) in run(n, body).into_iter().enumerate() {
            match out {
                Ok(Ok(())) => {}
                Ok(Err(e)) => failures.push(format!("n={n} rank {rank}: {e}")),
                Err(_) => failures.push(format!("n={n} rank {rank}: panicked")),
            }
        }
    }
    assert!(
        failures.is_empty(),
        "{name} failed:\n{}",
        failures.join("\n")
    );
}

macro_rules! body_tests {
    ($($name:ident),* $(,)?) => {
        $(#[test]
        fn $name() {
            all_sizes(stringify!($name), selftest::$name);
        })*

        /// Every body of `selftest::BODIES` has a test above.
        #[test]
        fn every_body_is_tested() {
            let tested = [$(stringify!($name)),*];
            let listed: Vec<&str> = selftest::BODIES.iter().map(|(n, _)| *n).collect();
            assert_eq!(listed, tested);
        }
    };
}

body_tests!(
    ring_exchange,
    exchange_uneven,
    alltoallv_uneven,
    gather_allgather,
    broadcast,
    allreduce_u64,
    allreduce_f64,
    split_parity,
    split_thirds,
    sendrecv_shifts,
    lent_messages,
    written_messages,
    argument_errors,
);

#[test]
fn all_bodies_at_64_ranks() {
    let out = run_ok(64, |c| {
        selftest::run_all(c).map_err(|(n, e)| format!("{n}: {e}"))
    });
    for (rank, r) in out.into_iter().enumerate() {
        assert_eq!(r, Ok(selftest::BODIES.len()), "rank {rank}");
    }
}

/// Rank 1 panics after one collective while the others wait in the next; they must all get
/// `PeerFailed(1)` promptly.
#[test]
fn panicking_rank_fails_the_others_promptly() {
    let start = Instant::now();
    let out = run(5, |c: &dyn Communicator| {
        let mut v = [1u64];
        c.allreduce_u64(&mut v, ReduceOp::Sum)?;
        if c.rank() == 1 {
            panic!("rank 1 gives up");
        }
        c.barrier()?;
        let mut w = [2u64];
        c.allreduce_u64(&mut w, ReduceOp::Max)?;
        Ok::<u64, CommError>(v[0])
    });
    assert!(
        start.elapsed() < Duration::from_secs(3),
        "took {:?}",
        start.elapsed()
    );
    for (rank, r) in out.into_iter().enumerate() {
        match (rank, r) {
            (1, Err(payload)) => {
                assert_eq!(payload.downcast_ref::<&str>(), Some(&"rank 1 gives up"));
            }
            (_, Ok(Err(e))) => assert_eq!(e, CommError::PeerFailed(1), "rank {rank}"),
            (_, other) => panic!("rank {rank}: unexpected {:?}", other.map(|_| ())),
        }
    }
}

/// A rank that returns without taking part makes the ranks waiting for it fail.
#[test]
fn early_return_fails_waiters() {
    let out = run(4, |c: &dyn Communicator| {
        if c.rank() == 2 {
            return Ok(0);
        }
        // Rank 0 waits for rank 2 directly; 1 and 3 wait through the barrier.
        if c.rank() == 0 {
            c.recv(2, 5)?;
        }
        c.barrier()?;
        Ok::<usize, CommError>(1)
    });
    let results: Vec<_> = out.into_iter().map(|r| r.expect("no panics")).collect();
    assert_eq!(results[2], Ok(0));
    for rank in [0, 1, 3] {
        assert!(
            matches!(results[rank], Err(CommError::PeerFailed(_))),
            "rank {rank}: {:?}",
            results[rank]
        );
    }
    assert_eq!(results[0], Err(CommError::PeerFailed(2)));
}

#[test]
fn abort_fails_every_rank() {
    let out = run(3, |c: &dyn Communicator| {
        if c.rank() == 0 {
            c.abort(7);
        }
        c.barrier()
    });
    assert!(out[0].is_err(), "the aborting rank ends with a panic");
    for r in &out[1..] {
        assert_eq!(r.as_ref().ok(), Some(&Err(CommError::PeerFailed(0))));
    }
}

/// Every rank waits for a message nobody sends: the deadlock ends as `Timeout` (the ranks
/// that wait on a rank that already gave up see it as failed).
#[test]
fn deadlock_times_out() {
    let start = Instant::now();
    let out = run_with_timeout(3, Duration::from_millis(200), |c: &dyn Communicator| {
        c.recv((c.rank() + 1) % 3, 9)
    });
    assert!(start.elapsed() < Duration::from_secs(3));
    let mut timeouts = 0;
    for (rank, r) in out.into_iter().enumerate() {
        let peer = (rank + 1) % 3;
        match r.expect("no panics") {
            Err(CommError::Timeout(p)) if p == peer => timeouts += 1,
            Err(CommError::PeerFailed(p)) if p == peer => {}
            other => panic!("rank {rank}: {other:?}"),
        }
    }
    assert!(timeouts >= 1);
}

#[test]
fn allreduce_length_mismatch_is_an_error_everywhere() {
    let out = run_ok(3, |c: &dyn Communicator| {
        let mut v = vec![1u64; 1 + c.rank() % 2];
        c.allreduce_u64(&mut v, ReduceOp::Sum)
    });
    for r in out {
        assert!(matches!(r, Err(CommError::Invalid(_))), "{r:?}");
    }
}

#[test]
fn thread_allreduce_f64_is_bit_identical_on_every_rank() {
    let out = run_ok(7, |c: &dyn Communicator| {
        let mut v = [0.1 * (c.rank() as f64 + 1.0)];
        c.allreduce_f64(&mut v, ReduceOp::Sum)
            .map(|()| v[0].to_bits())
    });
    let want = (1..=7).fold(0.0f64, |a, k| a + 0.1 * k as f64).to_bits();
    assert!(out.iter().all(|r| *r == Ok(want)), "{out:?}");
}

#[test]
fn agree_reports_lowest_failing_rank_everywhere() {
    let out = run_ok(6, |c: &dyn Communicator| {
        let local: Result<usize, String> = match c.rank() {
            2 => Err("bad input: mesh.vtk line 12".into()),
            4 => Err("rank 4 also failed".into()),
            r => Ok(r),
        };
        agree(c, local)
    });
    let want = PhaseError {
        rank: 2,
        message: "bad input: mesh.vtk line 12".into(),
    };
    assert!(out.iter().all(|r| *r == Err(want.clone())), "{out:?}");
}

#[test]
fn agree_passes_values_when_all_succeed() {
    let out = run_ok(4, |c: &dyn Communicator| {
        agree(c, Ok::<_, String>(c.rank() * 10))
    });
    assert_eq!(out, vec![Ok(0), Ok(10), Ok(20), Ok(30)]);
}

#[test]
fn split_sub_communicators_are_independent() {
    // Two splits of the same world at once: messages of one never reach the other.
    let out = run_ok(6, |c: &dyn Communicator| -> Result<(u64, u64), CommError> {
        let a = c
            .split(Some((c.rank() % 2) as u32), 0)?
            .expect("colour given");
        let b = c
            .split(Some((c.rank() / 3) as u32), 0)?
            .expect("colour given");
        let mut x = [c.rank() as u64];
        let mut y = [c.rank() as u64];
        b.allreduce_u64(&mut y, ReduceOp::Sum)?;
        a.allreduce_u64(&mut x, ReduceOp::Sum)?;
        Ok((x[0], y[0]))
    });
    let want = [(6, 3), (9, 3), (6, 3), (9, 12), (6, 12), (9, 12)];
    for (rank, r) in out.into_iter().enumerate() {
        assert_eq!(r, Ok(want[rank]), "rank {rank}");
    }
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(24))]

    /// Random message matrices (lengths 0..40, some pairs silent) through `exchange` and
    /// `alltoallv`: every rank receives exactly what was addressed to it.
    #[test]
    fn random_matrices_arrive_intact(n in 1usize..10, seed in 0u64..u64::MAX) {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        // lens[s][d]: None = no message from s to d in the exchange.
        let lens: Vec<Vec<Option<usize>>> = (0..n)
            .map(|_| (0..n).map(|_| rng.gen_bool(0.7).then(|| rng.gen_range(0..40))).collect())
            .collect();
        let lens = &lens;
        let out = run_ok(n, move |c: &dyn Communicator| -> Result<(), String> {
            let r = c.rank();
            let bufs: Vec<(usize, Vec<u8>)> = (0..n)
                .filter_map(|d| lens[r][d].map(|l| (d, selftest::pattern(r, d, 9, l))))
                .collect();
            let sends: Vec<_> = bufs.iter().map(|(d, b)| (*d, 2, b.as_slice())).collect();
            let recvs: Vec<(usize, u32)> =
                (0..n).filter(|&s| lens[s][r].is_some()).map(|s| (s, 2)).collect();
            let got = c.exchange(&sends, &recvs).map_err(|e| e.to_string())?;
            for (&(s, _), g) in recvs.iter().zip(&got) {
                let want = selftest::pattern(s, r, 9, lens[s][r].unwrap_or(0));
                if *g != want {
                    return Err(format!("exchange {s}->{r}"));
                }
            }
            let all: Vec<Vec<u8>> = (0..n)
                .map(|d| selftest::pattern(r, d, 10, lens[r][d].unwrap_or(0)))
                .collect();
            let got = c.alltoallv(&all).map_err(|e| e.to_string())?;
            for (s, g) in got.iter().enumerate() {
                if *g != selftest::pattern(s, r, 10, lens[s][r].unwrap_or(0)) {
                    return Err(format!("alltoallv {s}->{r}"));
                }
            }
            Ok(())
        });
        for (rank, r) in out.into_iter().enumerate() {
            proptest::prop_assert_eq!(r, Ok(()), "rank {}", rank);
        }
    }
}
