//! Faults and refusals: an error on one rank is an error on every rank, never a hang.

use comm::{CommError, Communicator, Outgoing, ReduceOp, Result};
use compositor::check::{random_case, Shape};
use compositor::{composite, CompositeError, MultiTile, SingleImage};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

/// Delegates to a real communicator; on `bad_rank`, point-to-point calls fail after `budget`.
struct Faulty<'a> {
    inner: &'a dyn Communicator,
    bad_rank: usize,
    budget: AtomicUsize,
}

impl Faulty<'_> {
    fn tick(&self) -> Result<()> {
        if self.inner.rank() == self.bad_rank && self.budget.fetch_sub(1, Ordering::SeqCst) == 0 {
            return Err(CommError::Mpi("injected fault".into()));
        }
        Ok(())
    }
}

impl Communicator for Faulty<'_> {
    fn rank(&self) -> usize {
        self.inner.rank()
    }
    fn size(&self) -> usize {
        self.inner.size()
    }
    fn barrier(&self) -> Result<()> {
        self.inner.barrier()
    }
    fn send(&self, dest: usize, tag: u32, data: &[u8]) -> Result<()> {
        self.tick()?;
        self.inner.send(dest, tag, data)
    }
    fn recv(&self, src: usize, tag: u32) -> Result<Vec<u8>> {
        self.tick()?;
        self.inner.recv(src, tag)
    }
    fn sendrecv(&self, dest: usize, st: u32, data: &[u8], src: usize, rt: u32) -> Result<Vec<u8>> {
        self.tick()?;
        self.inner.sendrecv(dest, st, data, src, rt)
    }
    fn exchange(&self, sends: &[Outgoing<'_>], recvs: &[(usize, u32)]) -> Result<Vec<Vec<u8>>> {
        self.tick()?;
        self.inner.exchange(sends, recvs)
    }
    fn broadcast(&self, root: usize, data: &mut Vec<u8>) -> Result<()> {
        self.inner.broadcast(root, data)
    }
    fn gather(&self, root: usize, data: &[u8]) -> Result<Option<Vec<Vec<u8>>>> {
        self.inner.gather(root, data)
    }
    fn allgather(&self, data: &[u8]) -> Result<Vec<Vec<u8>>> {
        self.inner.allgather(data)
    }
    fn alltoallv(&self, sends: &[Vec<u8>]) -> Result<Vec<Vec<u8>>> {
        self.inner.alltoallv(sends)
    }
    fn allreduce_u64(&self, v: &mut [u64], op: ReduceOp) -> Result<()> {
        self.inner.allreduce_u64(v, op)
    }
    fn allreduce_f64(&self, v: &mut [f64], op: ReduceOp) -> Result<()> {
        self.inner.allreduce_f64(v, op)
    }
    fn split(&self, color: Option<u32>, key: usize) -> Result<Option<Box<dyn Communicator>>> {
        self.inner.split(color, key)
    }
    fn abort(&self, code: i32) -> ! {
        self.inner.abort(code)
    }
}

#[test]
fn comm_fault_mid_frame_fails_every_rank() {
    let p = 5;
    for (m, s) in [
        (MultiTile::Sequential, SingleImage::Bswap),
        (MultiTile::Reduce, SingleImage::RadixK),
        (MultiTile::Direct, SingleImage::Auto),
    ] {
        let mut case = random_case(
            p,
            3,
            m,
            s,
            false,
            Shape {
                max_side: 16,
                max_grid: 2,
            },
        );
        // Everyone covers every tile, so the faulty rank is needed by its peers.
        for fp in &mut case.footprints {
            for (f, t) in fp.iter_mut().zip(&case.tiles) {
                *f = Some(t.rect);
            }
        }
        for budget in [0usize, 1] {
            let start = Instant::now();
            let outs = comm::threads::run_with_timeout(p, Duration::from_secs(20), |c| {
                let f = Faulty {
                    inner: c,
                    bad_rank: 2,
                    budget: AtomicUsize::new(budget),
                };
                composite(&f, &case.tiles, case.contributions(c.rank()), &case.opts).map(|_| ())
            });
            let errs: Vec<CompositeError> = outs
                .into_iter()
                .map(|o| o.expect("no panic").expect_err("every rank fails"))
                .collect();
            assert!(
                matches!(errs[2], CompositeError::Comm(CommError::Mpi(_))),
                "{:?}",
                errs[2]
            );
            assert!(
                start.elapsed() < Duration::from_secs(15),
                "{m:?}: took {:?}",
                start.elapsed()
            );
        }
    }
}

#[test]
fn invalid_input_fails_every_rank_alike() {
    let p = 3;
    let mut case = random_case(
        p,
        8,
        MultiTile::Sequential,
        SingleImage::Bswap,
        true,
        Shape {
            max_side: 8,
            max_grid: 1,
        },
    );
    case.footprints[1][0] = Some(case.tiles[0].rect);
    let errs = comm::threads::run_ok(p, |c| {
        let mut mine = case.contributions(c.rank());
        if c.rank() == 1 {
            mine[0].image.depth = None; // z mode needs depth
        }
        composite(c, &case.tiles, mine, &case.opts)
            .map(|_| ())
            .expect_err("invalid")
    });
    for e in errs {
        assert!(
            matches!(&e, CompositeError::Invalid { rank: 1, msg } if msg.contains("depth")),
            "{e:?}"
        );
    }
}

#[test]
fn ordered_over_refused_on_every_rank() {
    let p = 4;
    let case = random_case(
        p,
        2,
        MultiTile::Reduce,
        SingleImage::TreeBalanced,
        false,
        Shape {
            max_side: 8,
            max_grid: 2,
        },
    );
    let errs = comm::threads::run_ok(p, |c| {
        composite(c, &case.tiles, case.contributions(c.rank()), &case.opts)
            .map(|_| ())
            .expect_err("refused")
    });
    assert!(errs
        .iter()
        .all(|e| *e == CompositeError::OrderUnsupported("tree-balanced")));
}
