//! Distributed Floyd–Rivest selection over keys spread across the ranks of a communicator.
//!
//! Many selections (one per kd-tree region of a level) run in lockstep, so each round costs one
//! `allgather` (every rank's share of each selection's sample, or all its candidates once few
//! are left) and one `allreduce` of five class counts per selection, whatever the number of
//! regions. The candidates never move; each rank keeps the local indices of its own.

use crate::select::{classify, locate, pivot_ranks, sample_size, select_ranks, Selected, SplitMix};
use crate::select::{EQ_U, EQ_V};
use comm::{CommError, Communicator, ReduceOp};

/// At most this many candidates (over all ranks) are gathered and selected serially.
const GATHER: u64 = 2048;

/// One distributed selection: this rank's candidates and the wanted global rank.
#[derive(Debug)]
pub(crate) struct DistSel {
    cand: Vec<u32>,
    n: u64,
    k: u64,
    less_off: u64,
    pub(crate) result: Option<Selected>,
    /// Comparisons this rank made classifying its own candidates.
    pub(crate) cmps_local: u64,
    /// Comparisons of the serial steps every rank repeats alike (pivots from the gathered
    /// sample, the final gathered candidates): counted once for the whole selection.
    pub(crate) cmps_shared: u64,
}

impl DistSel {
    /// Select global rank `k` (0-based, `k < n`) among `n` candidates of which `cand` are here.
    pub(crate) fn new(cand: Vec<u32>, n: u64, k: u64) -> Self {
        DistSel {
            cand,
            n,
            k,
            less_off: 0,
            result: None,
            cmps_local: 0,
            cmps_shared: 0,
        }
    }
}

fn put(buf: &mut Vec<u8>, x: u64) {
    buf.extend_from_slice(&x.to_le_bytes());
}

/// Reads little-endian `u64`s from a received buffer.
struct Words<'a>(&'a [u8]);

impl Words<'_> {
    fn next(&mut self) -> Result<u64, CommError> {
        let (head, rest) = self
            .0
            .split_first_chunk::<8>()
            .ok_or_else(|| CommError::Invalid("short selection message".into()))?;
        self.0 = rest;
        Ok(u64::from_le_bytes(*head))
    }
}

/// Runs every selection in `sels` to its end; `key(i, cell)` is the key of local candidate
/// `cell` in selection `i`. Collective: all ranks pass the same selections (same `n`, `k`).
pub(crate) fn select_all(
    comm: &dyn Communicator,
    sels: &mut [DistSel],
    key: &dyn Fn(usize, u32) -> u64,
) -> Result<(), CommError> {
    let mut round = 0u64;
    loop {
        let active: Vec<usize> = (0..sels.len())
            .filter(|&i| sels[i].result.is_none())
            .collect();
        if active.is_empty() {
            return Ok(());
        }
        let mut rng = SplitMix(((comm.rank() as u64) << 32) ^ round.wrapping_mul(0x2545_F491));
        let mut buf = Vec::new();
        for &i in &active {
            let s = &sels[i];
            if s.n <= GATHER {
                put(&mut buf, s.cand.len() as u64);
                for &c in &s.cand {
                    put(&mut buf, key(i, c));
                }
            } else if s.cand.is_empty() {
                put(&mut buf, 0);
            } else {
                let total = sample_size(s.n) as u64;
                let m = (total * s.cand.len() as u64).div_ceil(s.n).max(1);
                put(&mut buf, m);
                for _ in 0..m {
                    put(&mut buf, key(i, s.cand[rng.below(s.cand.len())]));
                }
            }
        }
        let all = comm.allgather(&buf)?;
        let mut readers: Vec<Words<'_>> = all.iter().map(|b| Words(b)).collect();
        let mut pivots = Vec::new();
        for &i in &active {
            let mut gathered = Vec::new();
            for r in readers.iter_mut() {
                let count = r.next()?;
                if count > r.0.len() as u64 / 8 {
                    return Err(CommError::Invalid("selection message too short".into()));
                }
                for _ in 0..count {
                    gathered.push(r.next()?);
                }
            }
            let s = &mut sels[i];
            if s.n <= GATHER {
                if gathered.len() as u64 != s.n || s.k >= s.n {
                    return Err(CommError::Invalid(format!(
                        "selection expected {} candidates, ranks hold {}",
                        s.n,
                        gathered.len()
                    )));
                }
                // The same generator on every rank: the same answer everywhere.
                let mut shared_rng = SplitMix(round);
                let k = [s.k as usize];
                let got = select_ranks(gathered, &k, &mut s.cmps_shared, &mut shared_rng)[0];
                s.result = Some(Selected {
                    less: s.less_off + got.less,
                    ..got
                });
            } else {
                let (lo, hi) = pivot_ranks(gathered.len(), s.n, s.k);
                let mut shared_rng = SplitMix(round);
                let got = select_ranks(gathered, &[lo, hi], &mut s.cmps_shared, &mut shared_rng);
                pivots.push((i, got[0].key, got[1].key));
            }
        }
        if !pivots.is_empty() {
            let mut counts = vec![0u64; 5 * pivots.len()];
            let mut labels = Vec::with_capacity(pivots.len());
            for (j, &(i, u, v)) in pivots.iter().enumerate() {
                let s = &mut sels[i];
                let low_first = 2 * s.k >= s.n;
                let cmps = &mut s.cmps_local;
                let l: Vec<u8> = s
                    .cand
                    .iter()
                    .map(|&c| {
                        let class = classify(key(i, c), u, v, low_first, cmps);
                        counts[5 * j + usize::from(class)] += 1;
                        class
                    })
                    .collect();
                labels.push(l);
            }
            comm.allreduce_u64(&mut counts, ReduceOp::Sum)?;
            for (j, (&(i, u, v), l)) in pivots.iter().zip(labels).enumerate() {
                let c: [u64; 5] = [
                    counts[5 * j],
                    counts[5 * j + 1],
                    counts[5 * j + 2],
                    counts[5 * j + 3],
                    counts[5 * j + 4],
                ];
                let s = &mut sels[i];
                let (class, before) = locate(&c, s.k);
                if class == EQ_U || class == EQ_V {
                    s.result = Some(Selected {
                        key: if class == EQ_U { u } else { v },
                        less: s.less_off + before,
                        equal: c[usize::from(class)],
                    });
                } else {
                    s.less_off += before;
                    s.k -= before;
                    s.n = c[usize::from(class)];
                    s.cand = s
                        .cand
                        .iter()
                        .zip(&l)
                        .filter(|(_, &lab)| lab == class)
                        .map(|(&x, _)| x)
                        .collect();
                }
            }
        }
        round += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use comm::threads;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The median of `keys` spread in blocks over `p` thread ranks: the answer and the
    /// comparisons of the whole selection (every rank's own plus the shared ones once).
    fn distributed_median(keys: &[u64], p: usize) -> (Selected, u64) {
        let n = keys.len();
        let got = threads::run(p, |c| {
            let (lo, hi) = (n * c.rank() / p, n * (c.rank() + 1) / p);
            let cand = (lo as u32..hi as u32).collect();
            let mut sels = vec![DistSel::new(cand, n as u64, n as u64 / 2)];
            select_all(c, &mut sels, &|_, i| keys[i as usize]).map(|()| {
                let s = &sels[0];
                (s.result, s.cmps_local, s.cmps_shared)
            })
        });
        let got: Vec<_> = got
            .into_iter()
            .map(|r| r.expect("no panic").expect("selection"))
            .collect();
        assert!(got.iter().all(|g| g.0 == got[0].0 && g.2 == got[0].2));
        let local: u64 = got.iter().map(|g| g.1).sum();
        (got[0].0.expect("a result"), local + got[0].2)
    }

    #[test]
    fn distributed_median_comparisons_at_most_1_6_n() {
        let n = 1usize << 20;
        let mut rng = ChaCha8Rng::seed_from_u64(21);
        let random: Vec<u64> = (0..n).map(|_| rng.gen()).collect();
        let sorted: Vec<u64> = (0..n as u64).collect();
        let equal = vec![7u64; n];
        for (name, keys) in [
            ("random", &random),
            ("sorted", &sorted),
            ("all-equal", &equal),
        ] {
            let mut s = keys.clone();
            s.sort_unstable();
            let key = s[n / 2];
            let less = s.partition_point(|&x| x < key) as u64;
            let equal = s.partition_point(|&x| x <= key) as u64 - less;
            for p in [1, 3] {
                let (got, cmps) = distributed_median(keys, p);
                assert_eq!(got, Selected { key, less, equal }, "{name}, P = {p}");
                let ratio = cmps as f64 / n as f64;
                eprintln!("{name}, P = {p}: {ratio:.3} n comparisons");
                assert!(ratio <= 1.6, "{name}, P = {p}: {ratio:.3} n comparisons");
            }
        }
    }
}
