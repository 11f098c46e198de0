//! The `--cut fewest-crossings` rule: for each region, among axis planes on any of the three
//! axes whose split of the cells (by centroid) is within [`BALANCE_SLACK`] of the median's,
//! the one that leaves the more loaded side lightest, counting the tets its clipping adds
//! (half on each side): fewer crossings win where they outweigh the imbalance they bring
//! ([`larger_share`]).
//!
//! The cost of a plane is the tets its clipping adds (3 for a cell it splits 1 + 3, 5 for
//! 2 + 2, 1 or 2 where corners lie on it): a plane through a layer of vertices may cut nothing,
//! one between layers splits its cells 2 + 2. The median's own cut is a candidate too, so the
//! rule never leaves a level's more loaded side heavier than the median would.
//!
//! Passes over the region's cells, each followed by one collective for all regions of a level:
//! two centroid histograms per axis (the whole range, then the window found there) locate the
//! planes whose split is near the target; then the candidates there ([`CANDIDATES`] spread
//! evenly, and every rank's cheapest planes at and between corner coordinates, see
//! [`crate::candidates`]) are gathered, and every rank sums the tets each adds and counts the
//! centroids below it. The counts are exact, so the balance constraint is checked exactly on
//! the chosen plane.

use crate::build::Cells;
use crate::candidates::{self, evaluate, Ask};
use comm::{CommError, Communicator, ReduceOp};
use geom::Aabb;

/// Centroid histogram bins per axis (pass one).
const BINS: usize = 1024;
/// Planes spread evenly over each axis's window (pass two), besides the ranks' proposals.
pub(crate) const CANDIDATES: usize = 192;
/// The split may move this fraction of the region's cells away from the median's.
pub(crate) const BALANCE_SLACK: f64 = 0.02;

/// One region to cut: its local cells, global centroid bounds and counts.
pub(crate) struct Want<'a> {
    pub cells: &'a [u32],
    pub cbox: Aabb,
    /// Cells over all ranks.
    pub n: u64,
    /// The median's count below the cut.
    pub below: u64,
    /// The median's cut `(axis, plane)`, a candidate too (exact split, no balance cost).
    pub median: Option<(usize, f64)>,
}

/// What a region is cut by.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Choice {
    /// The median's own cut crosses no more cells than any other candidate.
    Median,
    /// Cells with centroid `< plane` along `axis` go below.
    Plane(usize, f64),
}

/// The chosen cut of every region; `None` for a region without cells. Collective.
pub(crate) fn fewest_crossing_cuts(
    comm: &dyn Communicator,
    cells: &dyn Cells,
    wants: &[Want<'_>],
) -> Result<Vec<Option<Choice>>, CommError> {
    // The whole centroid range, then the window found there, histogrammed again.
    let mut windows: Vec<[(f64, f64); 3]> = wants
        .iter()
        .map(|w| [0, 1, 2].map(|a| (w.cbox.min[a], w.cbox.max[a])))
        .collect();
    for _ in 0..2 {
        windows = refine(comm, cells, wants, &windows)?;
    }
    // Per region and axis, the local cells that may reach the window (none on a flat axis),
    // and how many lie wholly below it.
    let reach = cells.reach();
    let mut near = Vec::with_capacity(3 * wants.len());
    for (w, win) in wants.iter().zip(&windows) {
        for (axis, &(lo, hi)) in win.iter().enumerate() {
            let (mut list, mut below_far) = (Vec::new(), 0u64);
            if w.cbox.max[axis] > w.cbox.min[axis] {
                for &c in w.cells {
                    let x = cells.centroid(c)[axis];
                    if x < lo - reach[axis] {
                        below_far += 1;
                    } else if x <= hi + reach[axis] {
                        list.push(c);
                    }
                }
            }
            near.push((list, below_far));
        }
    }
    let asks: Vec<Ask<'_>> = near
        .iter()
        .enumerate()
        .map(|(k, (list, below_far))| {
            let (w, axis) = (&wants[k / 3], k % 3);
            let flat = w.cbox.max[axis] <= w.cbox.min[axis];
            Ask {
                cells: list,
                below_far: *below_far,
                n_local: w.cells.len(),
                axis,
                window: windows[k / 3][axis],
                even: if flat { 0 } else { CANDIDATES },
                split: Some((w.n, w.below)),
            }
        })
        .collect();
    let planes = candidates::gather(comm, cells, &asks)?;
    // Per region and axis: tets added at each candidate, then centroids below it; per region
    // last, the tets the median's cut adds.
    let mut hist = Vec::new();
    for (j, w) in wants.iter().enumerate() {
        for axis in 0..3 {
            let k = 3 * j + axis;
            let (list, below_far) = &near[k];
            let (added, below) = evaluate(cells, list, axis, &planes[k], reach);
            hist.extend(added);
            hist.extend(below.into_iter().map(|b| b + below_far));
        }
        hist.push(match w.median {
            Some((axis, p)) => evaluate(cells, w.cells, axis, &[p], reach).0[0],
            None => 0,
        });
    }
    comm.allreduce_u64(&mut hist, ReduceOp::Sum)?;
    let mut at = 0usize;
    let mut chosen = Vec::with_capacity(wants.len());
    for (j, w) in wants.iter().enumerate() {
        let mut best: Option<(f64, u64, usize, f64)> = None;
        let mut closest: Option<(u64, usize, f64)> = None;
        let slack = (BALANCE_SLACK * w.n as f64).max(1.0);
        let load = |below: u64, added: u64| larger_share(w.n, w.below, below, added);
        for axis in 0..3 {
            let ps = &planes[3 * j + axis];
            let m = ps.len();
            let (added, below) = (&hist[at..at + m], &hist[at + m..at + 2 * m]);
            at += 2 * m;
            for (i, &p) in ps.iter().enumerate() {
                let off = below[i].abs_diff(w.below);
                if closest.is_none_or(|c| off < c.0) {
                    closest = Some((off, axis, p));
                }
                let cost = load(below[i], added[i]);
                let better = best.is_none_or(|b| (cost, off) < (b.0, b.1));
                if off as f64 <= slack && better {
                    best = Some((cost, off, axis, p));
                }
            }
        }
        let median_cost = load(w.below, hist[at]);
        at += 1;
        chosen.push(if w.n == 0 {
            None
        } else if w.median.is_some() && best.is_none_or(|b| median_cost <= b.0) {
            Some(Choice::Median)
        } else {
            Some(match (best, closest) {
                (Some((_, _, a, p)), _) | (None, Some((_, a, p))) => Choice::Plane(a, p),
                // Every centroid is the same point: the split goes through it.
                (None, None) => Choice::Plane(0, w.cbox.min.x),
            })
        });
    }
    Ok(chosen)
}

/// The load of the more loaded side of a cut, per unit of its share: the region's `n` tets,
/// `target` of them meant to go below, `below` going below and `added` more made by clipping
/// (half counted on each side). A plane that clips fewer tets wins only where that outweighs
/// the imbalance it brings; where the target is one-sided, the tets added alone.
fn larger_share(n: u64, target: u64, below: u64, added: u64) -> f64 {
    if target == 0 || target >= n {
        return added as f64;
    }
    let half = 0.5 * added as f64;
    let lower = (below as f64 + half) / target as f64;
    let upper = ((n - below.min(n)) as f64 + half) / (n - target) as f64;
    lower.max(upper)
}

/// Per region and axis, the part of `within` whose planes split within the slack, from a
/// centroid histogram over `within` (widened by one bin each side). Slot 0 counts centroids
/// below the range, slots `1..=BINS` its bins, the last slot those at or above its top.
fn refine(
    comm: &dyn Communicator,
    cells: &dyn Cells,
    wants: &[Want<'_>],
    within: &[[(f64, f64); 3]],
) -> Result<Vec<[(f64, f64); 3]>, CommError> {
    const SLOTS: usize = BINS + 2;
    let stride = 3 * SLOTS;
    let mut hist = vec![0u64; stride * wants.len()];
    for (j, w) in wants.iter().enumerate() {
        let h = &mut hist[stride * j..stride * (j + 1)];
        for &c in w.cells {
            let x = cells.centroid(c);
            for (a, &(lo, hi)) in within[j].iter().enumerate() {
                let slot = if x[a] < lo {
                    0
                } else if x[a] >= hi {
                    BINS + 1
                } else {
                    1 + ((((x[a] - lo) / (hi - lo)) * BINS as f64) as usize).min(BINS - 1)
                };
                h[a * SLOTS + slot] += 1;
            }
        }
    }
    comm.allreduce_u64(&mut hist, ReduceOp::Sum)?;
    Ok(wants
        .iter()
        .enumerate()
        .map(|(j, w)| {
            let h = &hist[stride * j..stride * (j + 1)];
            let slack = BALANCE_SLACK * w.n as f64;
            let mut out = [(0.0, 0.0); 3];
            for (a, o) in out.iter_mut().enumerate() {
                let (lo, hi) = within[j][a];
                // Edge e (0..=BINS) has (about) slots 0..=e below it.
                let below: Vec<u64> = h[a * SLOTS..a * SLOTS + BINS + 1]
                    .iter()
                    .scan(0u64, |acc, &x| {
                        *acc += x;
                        Some(*acc)
                    })
                    .collect();
                let near = |e: &usize| (below[*e] as f64 - w.below as f64).abs() <= slack;
                let (first, last) = match ((0..=BINS).find(near), (0..=BINS).rfind(near)) {
                    (Some(f), Some(l)) => (f, l),
                    // No edge within the slack: the bin that holds the target.
                    _ => {
                        let e = below.partition_point(|&b| b <= w.below).min(BINS);
                        (e.saturating_sub(1), e)
                    }
                };
                let (e0, e1) = (first.saturating_sub(1), (last + 1).min(BINS));
                let edge = |e: usize| lo + (hi - lo) * e as f64 / BINS as f64;
                *o = (edge(e0), edge(e1));
            }
            out
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::larger_share;

    #[test]
    fn fewer_crossings_win_only_where_they_outweigh_the_imbalance() {
        // 1000 tets, 500 meant to go below; the median's cut adds 100.
        let median = larger_share(1000, 500, 500, 100);
        assert_eq!(median, 1.1);
        // 10 tets off and no clipping: lighter.
        assert!(larger_share(1000, 500, 510, 0) < median);
        // 20 off for one tet fewer (synthetic grids): heavier.
        assert!(larger_share(1000, 500, 520, 99) > median);
        // A 1 : 2 split (3 regions) measures each side by its share.
        assert_eq!(larger_share(900, 300, 300, 0), 1.0);
        assert!((larger_share(900, 300, 330, 0) - 1.1).abs() < 1e-12);
        // A one-sided target counts the added tets alone.
        assert_eq!(larger_share(10, 0, 0, 7), 7.0);
    }
}
