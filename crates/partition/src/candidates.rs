//! Candidate cut planes and their exact costs: the tets a plane's clipping adds and the
//! centroids below it, summed over ranks.
//!
//! A plane's cost is piecewise constant between the corner coordinates of the cells near it,
//! with its own (lower) values at those coordinates, where corners lie on the plane (a split
//! 1 + 1 adds one tet, 1 + 2 two). So besides planes spread evenly over a window, every rank
//! proposes its own cheapest planes there: at each distinct corner coordinate and midway
//! between neighbouring ones (where a window holds too many, at the coordinates most corners
//! share), ranked by the cost over its own cells. The union of all ranks' proposals is then
//! evaluated exactly over every rank's cells, so every rank agrees on the choice.

use crate::build::Cells;
use comm::{CommError, Communicator};
use geom::DVec3;

/// Planes each rank proposes per window.
const PROPOSALS: usize = 64;
/// Corner coordinates a window where every plane splits alike may hold to try them all.
const GAP_COORDS: usize = 1024;
/// Distinct corner coordinates in a window up to which every position is tried locally.
const EXACT_STOPS: usize = 2048;

/// Where to look for a plane along one axis of one region.
pub(crate) struct Ask<'a> {
    /// The region's local cells that may reach the window (centroid within
    /// [`Cells::reach`] of it).
    pub cells: &'a [u32],
    /// The region's local cells below the window that are not in `cells`.
    pub below_far: u64,
    /// All the region's local cells.
    pub n_local: usize,
    pub axis: usize,
    /// The closed range of positions to try.
    pub window: (f64, f64),
    /// Planes spread evenly over the window, ends included (at least 2 when > 0).
    pub even: usize,
    /// `(n, below)`: the region's cells over all ranks and the count wanted below, to prefer
    /// proposals whose local split is near it; `None` where every plane splits alike.
    pub split: Option<(u64, u64)>,
}

/// What a rank sends for an ask whose window held too many corner coordinates to send them all.
const OVERFLOW: u32 = u32::MAX;

/// Per ask, the sorted candidate planes: the even spread and every rank's proposals.
///
/// Where every plane splits alike (`split` is `None`, a gap between the two middle centroids),
/// the candidates do not depend on how the cells are spread over ranks, so the median's cut is
/// the same on any number of ranks: every corner coordinate in the window and the midpoints
/// between neighbouring ones when there are at most [`GAP_COORDS`] of them over all ranks,
/// none besides the even spread otherwise. Collective.
pub(crate) fn gather(
    comm: &dyn Communicator,
    cells: &dyn Cells,
    asks: &[Ask<'_>],
) -> Result<Vec<Vec<f64>>, CommError> {
    let reach = cells.reach();
    let mut bytes = Vec::new();
    for ask in asks {
        match propose(cells, ask, reach) {
            Some(mine) => {
                bytes.extend_from_slice(&(mine.len() as u32).to_le_bytes());
                for p in mine {
                    bytes.extend_from_slice(&p.to_le_bytes());
                }
            }
            None => bytes.extend_from_slice(&OVERFLOW.to_le_bytes()),
        }
    }
    let all = comm.allgather(&bytes)?;
    let mut proposed: Vec<Vec<f64>> = vec![Vec::new(); asks.len()];
    let mut overflow = vec![false; asks.len()];
    for (rank, b) in all.iter().enumerate() {
        let mut at = 0usize;
        let mut take = |len: usize| -> Result<&[u8], CommError> {
            let s = b.get(at..at + len).ok_or_else(|| {
                CommError::Invalid(format!("rank {rank} sent truncated cut proposals"))
            })?;
            at += len;
            Ok(s)
        };
        for ((list, over), ask) in proposed.iter_mut().zip(overflow.iter_mut()).zip(asks) {
            let count = take(4)?;
            let count = u32::from_le_bytes([count[0], count[1], count[2], count[3]]);
            if count == OVERFLOW {
                *over = true;
                continue;
            }
            let most = limit(ask);
            if count as usize > most {
                return Err(CommError::Invalid(format!(
                    "rank {rank} proposed {count} cut planes (at most {most})"
                )));
            }
            for _ in 0..count {
                let v = take(8)?;
                let mut a = [0u8; 8];
                a.copy_from_slice(v);
                list.push(f64::from_le_bytes(a));
            }
        }
    }
    let mut lists = Vec::with_capacity(asks.len());
    for ((mut list, over), ask) in proposed.into_iter().zip(overflow).zip(asks) {
        let (lo, hi) = ask.window;
        list.retain(|p| lo <= *p && *p <= hi);
        list.sort_unstable_by(f64::total_cmp);
        list.dedup();
        if ask.split.is_none() {
            if over || list.len() > GAP_COORDS {
                list.clear();
            }
            let mids: Vec<f64> = list
                .windows(2)
                .map(|w| w[0] + (w[1] - w[0]) * 0.5)
                .collect();
            list.extend(mids);
        }
        list.extend(even_planes(ask));
        list.sort_unstable_by(f64::total_cmp);
        list.dedup();
        lists.push(list);
    }
    Ok(lists)
}

/// The most planes a rank may propose for `ask`.
fn limit(ask: &Ask<'_>) -> usize {
    if ask.split.is_none() {
        GAP_COORDS
    } else {
        PROPOSALS
    }
}

fn even_planes(ask: &Ask<'_>) -> Vec<f64> {
    let (lo, hi) = ask.window;
    match ask.even {
        0 => Vec::new(),
        1 => vec![lo + (hi - lo) * 0.5],
        m => (0..m)
            .map(|i| lo + (hi - lo) * i as f64 / (m - 1) as f64)
            .collect(),
    }
}

/// This rank's cheapest planes in the ask's window, by the tets they add to its own cells
/// (those whose local split is nearest the wanted share first). Where every plane splits alike:
/// all its distinct corner coordinates there, or `None` if there are more than [`GAP_COORDS`].
fn propose(cells: &dyn Cells, ask: &Ask<'_>, reach: DVec3) -> Option<Vec<f64>> {
    let (lo, hi) = ask.window;
    let a = ask.axis;
    if lo.partial_cmp(&hi).is_none_or(|o| o.is_gt()) {
        return Some(Vec::new());
    }
    let mut xs: Vec<f64> = Vec::new();
    for &c in ask.cells {
        let x = cells.centroid(c)[a];
        if lo - reach[a] <= x && x <= hi + reach[a] {
            xs.extend(
                cells
                    .corners(c)
                    .iter()
                    .map(|p| p[a])
                    .filter(|v| lo <= *v && *v <= hi),
            );
        }
    }
    xs.sort_unstable_by(f64::total_cmp);
    // Distinct coordinates and how many corners lie on each.
    let mut runs: Vec<(f64, usize)> = Vec::new();
    for x in xs {
        match runs.last_mut() {
            Some((v, count)) if *v == x => *count += 1,
            _ => runs.push((x, 1)),
        }
    }
    if ask.split.is_none() {
        return (runs.len() <= GAP_COORDS).then(|| runs.into_iter().map(|(x, _)| x).collect());
    }
    let planes = if runs.len() <= EXACT_STOPS {
        // Every value the cost takes: at each coordinate and between neighbouring ones.
        let mut planes = Vec::with_capacity(2 * runs.len());
        for (k, &(x, _)) in runs.iter().enumerate() {
            planes.push(x);
            if let Some(&(next, _)) = runs.get(k + 1) {
                planes.push(x + (next - x) * 0.5);
            }
        }
        planes
    } else {
        // Too many to try (an irregular mesh): the coordinates most corners share, where a
        // plane through a layer of vertices cuts least.
        runs.select_nth_unstable_by(EXACT_STOPS / 2, |a, b| b.1.cmp(&a.1));
        runs.truncate(EXACT_STOPS / 2);
        let mut planes: Vec<f64> = runs.into_iter().map(|(x, _)| x).collect();
        planes.sort_unstable_by(f64::total_cmp);
        planes
    };
    if planes.len() <= PROPOSALS {
        return Some(planes);
    }
    let (added, below) = evaluate(cells, ask.cells, a, &planes, reach);
    let n_local = ask.n_local as f64;
    let off = |i: usize| match ask.split {
        Some((n, want)) if n > 0 => {
            let below = (below[i] + ask.below_far) as f64;
            (below - want as f64 * n_local / n as f64).abs() / n_local.max(1.0)
        }
        _ => 0.0,
    };
    let mut order: Vec<usize> = (0..planes.len()).collect();
    let slack = crate::fewest::BALANCE_SLACK;
    order.sort_unstable_by(|&i, &j| {
        let key = |i: usize| (off(i) > slack, added[i]);
        key(i).cmp(&key(j)).then(off(i).total_cmp(&off(j)))
    });
    order.truncate(PROPOSALS);
    Some(order.into_iter().map(|i| planes[i]).collect())
}

/// For ascending `planes` along `axis`: the tets each adds to the `region` cells of this rank,
/// and the cells whose centroid lies below it.
pub(crate) fn evaluate(
    cells: &dyn Cells,
    region: &[u32],
    axis: usize,
    planes: &[f64],
    reach: DVec3,
) -> (Vec<u64>, Vec<u64>) {
    let m = planes.len();
    let (Some(&lo), Some(&hi)) = (planes.first(), planes.last()) else {
        return (Vec::new(), Vec::new());
    };
    let mut diff = vec![0i64; m + 1];
    let mut after = vec![0u64; m + 1];
    for &c in region {
        let x = cells.centroid(c)[axis];
        if lo - reach[axis] <= x && x <= hi + reach[axis] {
            let v = cells.corners(c).map(|p| p[axis]);
            // Only a cell reaching past a plane can be cut by it.
            let (vmin, vmax) = (
                v.into_iter().fold(f64::INFINITY, f64::min),
                v.into_iter().fold(f64::NEG_INFINITY, f64::max),
            );
            if vmax > lo && vmin < hi {
                added_tets(planes, v, &mut diff);
            }
        }
        // The centroid is below every plane from this index on.
        let first = if x < lo {
            0
        } else if x > hi {
            m
        } else {
            planes.partition_point(|&p| p <= x)
        };
        after[first] += 1;
    }
    let (mut run, mut acc) = (0i64, 0u64);
    let mut added = Vec::with_capacity(m);
    let mut below = Vec::with_capacity(m);
    for i in 0..m {
        run += diff[i];
        acc += after[i];
        added.push(run.max(0) as u64);
        below.push(acc);
    }
    (added, below)
}

/// Tets added by clipping a tet with `below` corners strictly below the plane and `above`
/// strictly above (the rest on it).
fn added_for(below: usize, above: usize) -> i64 {
    match (below, above) {
        (0, _) | (_, 0) => 0,
        (1, 3) | (3, 1) => 3,
        (2, 2) => 5,
        (1, 1) => 1,
        _ => 2, // (1, 2) or (2, 1): a tet and a pyramid's two
    }
}

/// Adds to the difference array `diff` (one longer than `planes`, which are ascending) the
/// tets each plane's clipping adds to a tet whose corners have coordinates `v` along the
/// planes' axis: 3 for a split 1 + 3, 5 for 2 + 2, and 1 or 2 where one or two corners lie
/// on the plane (1 + 1 or 1 + 2).
pub(crate) fn added_tets(planes: &[f64], mut v: [f64; 4], diff: &mut [i64]) {
    v.sort_unstable_by(f64::total_cmp);
    let lt = |t: f64| planes.partition_point(|&p| p < t);
    let le = |t: f64| planes.partition_point(|&p| p <= t);
    let mut add = |from: usize, to: usize, cost: i64| {
        if from < to && cost > 0 {
            diff[from] += cost;
            diff[to] -= cost;
        }
    };
    let mut k = 0;
    while k < 4 {
        // The run of corners equal to v[k]: planes there have them on the plane.
        let mut e = k;
        while e + 1 < 4 && v[e + 1] == v[k] {
            e += 1;
        }
        add(lt(v[k]), le(v[k]), added_for(k, 3 - e));
        // Planes strictly between this value and the next.
        if e + 1 < 4 {
            add(le(v[k]), lt(v[e + 1]), added_for(e + 1, 3 - e));
        }
        k = e + 1;
    }
}

#[cfg(test)]
mod tests {
    use super::added_tets;

    fn added(planes: &[f64], v: [f64; 4]) -> Vec<i64> {
        let mut diff = vec![0i64; planes.len() + 1];
        added_tets(planes, v, &mut diff);
        let mut run = 0;
        diff[..planes.len()]
            .iter()
            .map(|d| {
                run += d;
                run
            })
            .collect()
    }

    #[test]
    fn tets_added_by_each_plane() {
        // Corners at 0, 1, 2, 3 (given out of order): planes outside or on an end corner add
        // nothing, 1 + 3 splits 3, a plane on an inner corner 2 (a tet and a pyramid), 2 + 2 5.
        let planes = [-1.0, 0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5];
        assert_eq!(
            added(&planes, [2.0, 0.0, 3.0, 1.0]),
            [0, 0, 3, 2, 5, 2, 3, 0, 0]
        );
        // Two corners at 1: a plane there splits 1 + 1 (one more tet).
        let planes = [0.5, 1.0, 1.5];
        assert_eq!(added(&planes, [0.0, 1.0, 1.0, 2.0]), [3, 1, 3]);
        // Three corners at 0: 1 + 3 everywhere inside, nothing at the ends.
        let planes = [0.0, 0.5, 1.0];
        assert_eq!(added(&planes, [0.0, 0.0, 1.0, 0.0]), [0, 3, 0]);
    }
}
