//! The `--cut fewest-crossings` rule: for each region, among axis planes on any of the three
//! axes whose split of the cells (by centroid) is within [`BALANCE_SLACK`] of the median's,
//! the one whose clipping adds the fewest tets.
//!
//! The cost of a plane is the tets its clipping adds (3 for a cell it splits 1 + 3, 5 for
//! 2 + 2): a plane near a layer of vertices splits most cells 1 + 3, one between layers 2 + 2,
//! for the same number of cells crossed. The median's own cut is a candidate too, so the rule
//! never adds more at a level than the median would.
//!
//! Passes over the region's cells, each followed by one `allreduce` for all regions of a level:
//! two centroid histograms per axis (the whole range, then the window found there) locate the
//! planes whose split is near the target; then, for [`CANDIDATES`] planes per axis spread over
//! that window, every rank sums the tets each plane adds and counts the centroids below it.
//! The counts are exact, so the balance constraint is checked exactly on the chosen plane.

use crate::build::Cells;
use comm::{CommError, Communicator, ReduceOp};
use geom::Aabb;

/// Centroid histogram bins per axis (pass one).
const BINS: usize = 1024;
/// Candidate planes per axis (pass two).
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
    let m = CANDIDATES;
    // Per region and axis: crossings at each candidate, then centroids below each.
    // Per axis: tets added at each candidate, then centroids below it; the last slot is the
    // tets the median's cut adds.
    let stride = 3 * 2 * m + 1;
    let mut hist = vec![0u64; stride * wants.len()];
    let mut planes = vec![[[0.0f64; CANDIDATES]; 3]; wants.len()];
    for (j, w) in wants.iter().enumerate() {
        for a in 0..3 {
            let (lo, hi) = windows[j][a];
            for (i, p) in planes[j][a].iter_mut().enumerate() {
                *p = lo + (hi - lo) * (i as f64 + 0.5) / m as f64;
            }
        }
        let h = &mut hist[stride * j..stride * (j + 1)];
        let mut cross_diff = vec![[0i64; CANDIDATES + 1]; 3];
        let mut below_hist = vec![[0u64; CANDIDATES + 1]; 3];
        let reach = cells.reach();
        for &c in w.cells {
            let x = cells.centroid(c);
            // Corners are read only for cells that may reach a candidate plane.
            let near =
                |a: usize, (lo, hi): (f64, f64)| lo - reach[a] <= x[a] && x[a] <= hi + reach[a];
            let median_near = w.median.is_some_and(|(a, p)| near(a, (p, p)));
            let any_near = (0..3).any(|a| near(a, windows[j][a]));
            let corners = (any_near || median_near).then(|| cells.corners(c));
            for a in 0..3 {
                let ps = &planes[j][a];
                if let Some(corners) = corners.filter(|_| near(a, windows[j][a])) {
                    added_tets(ps, corners.map(|p| p[a]), &mut cross_diff[a]);
                }
                // The centroid is below every plane after it.
                let (lo, hi) = windows[j][a];
                let after = if x[a] < lo {
                    0
                } else if x[a] > hi {
                    m
                } else {
                    ps.partition_point(|&p| p <= x[a])
                };
                below_hist[a][after] += 1;
            }
            if let (Some((a, p)), Some(corners), true) = (w.median, corners, median_near) {
                let mut v = corners.map(|q| q[a]);
                v.sort_unstable_by(f64::total_cmp);
                h[stride - 1] += match p {
                    p if p <= v[0] || p >= v[3] => 0,
                    p if p < v[1] || p > v[2] => 3,
                    _ => 5,
                };
            }
        }
        for a in 0..3 {
            let (mut run, mut acc) = (0i64, 0u64);
            for i in 0..m {
                run += cross_diff[a][i];
                acc += below_hist[a][i];
                h[(2 * a) * m + i] = run.max(0) as u64;
                h[(2 * a + 1) * m + i] = acc;
            }
        }
    }
    comm.allreduce_u64(&mut hist, ReduceOp::Sum)?;
    Ok(wants
        .iter()
        .enumerate()
        .map(|(j, w)| {
            if w.n == 0 {
                return None;
            }
            let h = &hist[stride * j..stride * (j + 1)];
            let slack = (BALANCE_SLACK * w.n as f64).max(1.0);
            let mut best: Option<(u64, u64, usize, usize)> = None;
            let mut closest: Option<(u64, usize, usize)> = None;
            for a in 0..3 {
                if w.cbox.max[a] <= w.cbox.min[a] {
                    continue;
                }
                for i in 0..m {
                    let (added, below) = (h[(2 * a) * m + i], h[(2 * a + 1) * m + i]);
                    let off = below.abs_diff(w.below);
                    if closest.is_none_or(|c| off < c.0) {
                        closest = Some((off, a, i));
                    }
                    if off as f64 <= slack && best.is_none_or(|b| (added, off) < (b.0, b.1)) {
                        best = Some((added, off, a, i));
                    }
                }
            }
            if w.median.is_some() && best.is_none_or(|b| h[stride - 1] <= b.0) {
                return Some(Choice::Median);
            }
            Some(match (best, closest) {
                (Some((_, _, a, i)), _) | (None, Some((_, a, i))) => {
                    Choice::Plane(a, planes[j][a][i])
                }
                // Every centroid is the same point: the split goes through it.
                (None, None) => Choice::Plane(0, w.cbox.min.x),
            })
        })
        .collect())
}

/// Adds to the difference array `diff` (one longer than `planes`, which are ascending) the
/// tets each plane's clipping adds to a tet whose corners have coordinates `v` along the
/// planes' axis: 3 for a plane strictly between its first two or last two corners (a 1 + 3
/// split), 5 between the middle two (2 + 2).
pub(crate) fn added_tets(planes: &[f64], mut v: [f64; 4], diff: &mut [i64]) {
    v.sort_unstable_by(f64::total_cmp);
    let after = |t: f64| planes.partition_point(|&p| p <= t);
    let from = |t: f64| planes.partition_point(|&p| p < t);
    for (lo, hi, added) in [(v[0], v[1], 3), (v[1], v[2], 5), (v[2], v[3], 3)] {
        let (i, j) = (after(lo), from(hi));
        if i < j {
            diff[i] += added;
            diff[j] -= added;
        }
    }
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
    use super::added_tets;

    #[test]
    fn tets_added_by_each_plane() {
        // Corners at 0, 1, 2, 3 (given out of order): planes outside add nothing, planes on a
        // corner nothing by this count, 1 + 3 splits 3 and the 2 + 2 split 5.
        let planes = [-1.0, 0.0, 0.5, 1.0, 1.5, 2.5, 3.0, 3.5];
        let mut diff = vec![0i64; planes.len() + 1];
        added_tets(&planes, [2.0, 0.0, 3.0, 1.0], &mut diff);
        let mut run = 0;
        let added: Vec<i64> = diff[..planes.len()]
            .iter()
            .map(|d| {
                run += d;
                run
            })
            .collect();
        assert_eq!(added, [0, 0, 3, 0, 5, 3, 0, 0]);
    }
}
