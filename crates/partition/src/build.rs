//! Distributed recursive coordinate bisection: builds the kd-tree level by level while the
//! centroids stay on the ranks that hold them.
//!
//! Each region is cut across the longest axis of its cells' centroid bounds so that the lower
//! side gets ⌊n·⌊k/2⌋/k⌋ of its n cells (k = leaves below it), which gives every leaf ⌊N/P⌋ or
//! ⌈N/P⌉ cells and one convex box for any P. The cut goes through the gap between the largest
//! centroid coordinate below and the smallest above; every plane there splits the cells alike,
//! so the one whose clipping adds the fewest tets is taken, among planes spread over the gap and
//! at and between the corner coordinates inside it (a plane through a layer of vertices may cut
//! nothing, one through the middle of a slab splits its cells 2 + 2). When the split
//! rank falls inside a run of equal coordinates the cut lies on that value and the equal cells
//! are divided by global cell index (a second selection over their ids), so the count split
//! stays exact.

use crate::candidates::{self, evaluate, Ask};
use crate::dselect::{select_all, DistSel};
use crate::fewest::{fewest_crossing_cuts, Choice, Want};
use crate::select::{f64_key, key_f64};
use crate::tree::{split_box, KdTree, Node};
use crate::CutRule;
use comm::{CommError, Communicator, ReduceOp};
use geom::{Aabb, DVec3};

/// Per-cell geometry the builder reads.
pub(crate) trait Cells {
    /// Number of local cells.
    fn len(&self) -> usize;
    /// Centroid of local cell `c`.
    fn centroid(&self, c: u32) -> DVec3;
    /// Corners of local cell `c` (for placing cuts where clipping adds the fewest tets).
    fn corners(&self, c: u32) -> [DVec3; 4];
    /// The largest distance from any cell's centroid to its corners along each axis, over all
    /// ranks: a cell whose centroid is farther than that from a plane cannot straddle it.
    fn reach(&self) -> DVec3;
}

/// The tree and the leaf each local cell's centroid fell into.
#[derive(Debug)]
pub(crate) struct Built {
    pub tree: KdTree,
    pub leaf_of_cell: Vec<u32>,
}

struct Region {
    node: usize,
    parts: usize,
    first_leaf: usize,
    cells: Vec<u32>,
    bx: Aabb,
}

/// A region's cut: axis, target count below, and (when found) the selected split.
struct Cut {
    axis: usize,
    n: u64,
    below: u64,
    /// Cells with key < `key` go below, `> key` above; equal ones below iff id < `id_limit`.
    key: u64,
    id_limit: u64,
    /// For the fewest-crossings rule: the plane, with cells split by centroid < plane.
    plane: Option<f64>,
    /// The region's centroid bounds over all ranks.
    cbox: Aabb,
}

/// Builds a kd-tree of `parts` leaves over the cells of every rank. `gid_base` is this rank's
/// first global cell index. Collective.
pub(crate) fn build(
    comm: &dyn Communicator,
    cells: &dyn Cells,
    gid_base: u64,
    root: Aabb,
    parts: usize,
    rule: CutRule,
) -> Result<Built, CommError> {
    let n_local = cells.len();
    let mut nodes = vec![Node::Leaf(0)];
    let mut leaf_of_cell = vec![0u32; n_local];
    let mut todo = vec![Region {
        node: 0,
        parts: parts.max(1),
        first_leaf: 0,
        cells: (0..n_local as u32).collect(),
        bx: root,
    }];
    while !todo.is_empty() {
        let mut active = Vec::new();
        for r in todo.drain(..) {
            if r.parts == 1 {
                nodes[r.node] = Node::Leaf(r.first_leaf);
                for &c in &r.cells {
                    leaf_of_cell[c as usize] = r.first_leaf as u32;
                }
            } else {
                active.push(r);
            }
        }
        if active.is_empty() {
            break;
        }
        let mut cuts = region_cuts(comm, cells, &active)?;
        match rule {
            CutRule::Median => median_cuts(comm, cells, gid_base, &active, &mut cuts)?,
            CutRule::FewestCrossings => {
                median_cuts(comm, cells, gid_base, &active, &mut cuts)?;
                let wants: Vec<Want<'_>> = active
                    .iter()
                    .zip(&cuts)
                    .map(|(r, c)| Want {
                        cells: &r.cells,
                        cbox: c.cbox,
                        n: c.n,
                        below: c.below,
                        median: (c.below > 0 && c.below < c.n).then(|| (c.axis, key_f64(c.key))),
                    })
                    .collect();
                let chosen = fewest_crossing_cuts(comm, cells, &wants)?;
                for (cut, choice) in cuts.iter_mut().zip(chosen) {
                    if let Some(Choice::Plane(axis, plane)) = choice {
                        cut.axis = axis;
                        cut.plane = Some(plane);
                    }
                }
            }
        }
        // Split every region's cells and find the gap around each cut.
        let mut halves = Vec::with_capacity(active.len());
        let mut gaps = Vec::with_capacity(2 * active.len());
        for (r, cut) in active.iter_mut().zip(&cuts) {
            let (mut lo_max, mut hi_min) = (f64::NEG_INFINITY, f64::INFINITY);
            let mut lower = Vec::new();
            let mut upper = Vec::new();
            // The region's list is freed as its halves are made.
            for c in std::mem::take(&mut r.cells) {
                let x = cells.centroid(c)[cut.axis];
                if goes_below(cut, x, gid_base + u64::from(c)) {
                    lo_max = lo_max.max(x);
                    lower.push(c);
                } else {
                    hi_min = hi_min.min(x);
                    upper.push(c);
                }
            }
            gaps.extend([lo_max, -hi_min]);
            halves.push((lower, upper));
        }
        comm.allreduce_f64(&mut gaps, ReduceOp::Max)?;
        let in_gap = planes_in_gaps(comm, cells, &cuts, &halves, &gaps)?;
        for (j, ((r, cut), (lower, upper))) in active.into_iter().zip(&cuts).zip(halves).enumerate()
        {
            let (a, b) = (gaps[2 * j], -gaps[2 * j + 1]);
            let value = cut
                .plane
                .or(in_gap[j])
                .unwrap_or_else(|| gap_plane(a, b, &r.bx, cut.axis));
            let (lo, hi) = (r.bx.min[cut.axis], r.bx.max[cut.axis]);
            let value = if lo <= hi { value.clamp(lo, hi) } else { value };
            let (lb, ub) = split_box(&r.bx, cut.axis, value);
            let left = nodes.len();
            nodes.push(Node::Leaf(0));
            nodes.push(Node::Leaf(0));
            nodes[r.node] = Node::Split {
                axis: cut.axis,
                value,
                left,
                right: left + 1,
            };
            let kl = r.parts / 2;
            todo.push(Region {
                node: left,
                parts: kl,
                first_leaf: r.first_leaf,
                cells: lower,
                bx: lb,
            });
            todo.push(Region {
                node: left + 1,
                parts: r.parts - kl,
                first_leaf: r.first_leaf + kl,
                cells: upper,
                bx: ub,
            });
        }
    }
    let tree = KdTree::from_nodes(nodes, root)
        .ok_or_else(|| CommError::Invalid("kd-tree construction produced no tree".into()))?;
    Ok(Built { tree, leaf_of_cell })
}

/// Whether a cell with centroid coordinate `x` and global id `gid` goes below `cut`.
fn goes_below(cut: &Cut, x: f64, gid: u64) -> bool {
    if let Some(p) = cut.plane {
        return x < p;
    }
    if cut.below == 0 {
        return false;
    }
    let k = f64_key(x);
    k < cut.key || (k == cut.key && gid < cut.id_limit)
}

/// Planes tried across each gap between the two middle centroids, ends included, besides the
/// ranks' proposals at corner coordinates there.
const GAP_CANDIDATES: usize = 33;

/// For every count-split cut whose two middle centroids differ (`a < b`), the plane in
/// `[a, b]` whose clipping adds the fewest tets (any of them splits the cells alike); the
/// middle wins ties. `None` where there is no gap. Collective.
fn planes_in_gaps(
    comm: &dyn Communicator,
    cells: &dyn Cells,
    cuts: &[Cut],
    halves: &[(Vec<u32>, Vec<u32>)],
    gaps: &[f64],
) -> Result<Vec<Option<f64>>, CommError> {
    let gap = |j: usize| (gaps[2 * j], -gaps[2 * j + 1]);
    let open = |j: usize| {
        let (a, b) = gap(j);
        cuts[j].plane.is_none() && a.is_finite() && b.is_finite() && a < b
    };
    // The cells that may reach a gap, on either side of it.
    let reach = cells.reach();
    let near: Vec<Vec<u32>> = (0..cuts.len())
        .map(|j| {
            if !open(j) {
                return Vec::new();
            }
            let (a, b) = gap(j);
            let axis = cuts[j].axis;
            let (lower, upper) = &halves[j];
            lower
                .iter()
                .chain(upper)
                .copied()
                .filter(|&c| {
                    let x = cells.centroid(c)[axis];
                    a - reach[axis] <= x && x <= b + reach[axis]
                })
                .collect()
        })
        .collect();
    let asks: Vec<Ask<'_>> = (0..cuts.len())
        .map(|j| Ask {
            cells: &near[j],
            below_far: 0,
            n_local: near[j].len(),
            axis: cuts[j].axis,
            window: gap(j),
            even: if open(j) { GAP_CANDIDATES } else { 0 },
            split: None,
        })
        .collect();
    let planes = candidates::gather(comm, cells, &asks)?;
    let mut added = Vec::new();
    for (j, ps) in planes.iter().enumerate() {
        added.extend(evaluate(cells, &near[j], cuts[j].axis, ps, reach).0);
    }
    comm.allreduce_u64(&mut added, ReduceOp::Sum)?;
    let mut at = 0;
    Ok(planes
        .iter()
        .enumerate()
        .map(|(j, ps)| {
            let h = &added[at..at + ps.len()];
            at += ps.len();
            let (a, b) = gap(j);
            let mid = a + (b - a) * 0.5;
            (open(j) && !ps.is_empty()).then(|| {
                let best = (0..ps.len())
                    .min_by(|&x, &y| {
                        h[x].cmp(&h[y])
                            .then((ps[x] - mid).abs().total_cmp(&(ps[y] - mid).abs()))
                    })
                    .unwrap_or(0);
                ps[best]
            })
        })
        .collect())
}

/// The plane in the gap between `a` (largest coordinate below) and `b` (smallest above).
fn gap_plane(a: f64, b: f64, bx: &Aabb, axis: usize) -> f64 {
    match (a.is_finite(), b.is_finite()) {
        (true, true) if a < b => a + (b - a) * 0.5,
        (true, _) => a,
        (false, true) => b,
        (false, false) => {
            if bx.is_empty() {
                0.0
            } else {
                bx.center()[axis]
            }
        }
    }
}

/// Global centroid bounds and counts of the regions: the axis and target split of each.
fn region_cuts(
    comm: &dyn Communicator,
    cells: &dyn Cells,
    active: &[Region],
) -> Result<Vec<Cut>, CommError> {
    let mut bounds = Vec::with_capacity(6 * active.len());
    let mut counts = Vec::with_capacity(active.len());
    for r in active {
        let b = Aabb::from_points(r.cells.iter().map(|&c| cells.centroid(c)));
        bounds.extend([b.min.x, b.min.y, b.min.z, -b.max.x, -b.max.y, -b.max.z]);
        counts.push(r.cells.len() as u64);
    }
    comm.allreduce_f64(&mut bounds, ReduceOp::Min)?;
    comm.allreduce_u64(&mut counts, ReduceOp::Sum)?;
    Ok(active
        .iter()
        .enumerate()
        .map(|(j, r)| {
            let f = &bounds[6 * j..6 * j + 6];
            let b = Aabb::new(
                DVec3::new(f[0], f[1], f[2]),
                DVec3::new(-f[3], -f[4], -f[5]),
            );
            let n = counts[j];
            let axis = if n == 0 {
                r.bx.longest_axis()
            } else {
                b.longest_axis()
            };
            let kl = (r.parts / 2) as u128;
            let below = (u128::from(n) * kl / r.parts as u128) as u64;
            Cut {
                axis,
                n,
                below,
                key: 0,
                id_limit: 0,
                plane: None,
                cbox: b,
            }
        })
        .collect())
}

/// The paper's rule: the exact count split at the median (stage A on coordinates, stage B on
/// the ids of a run of equal coordinates).
fn median_cuts(
    comm: &dyn Communicator,
    cells: &dyn Cells,
    gid_base: u64,
    active: &[Region],
    cuts: &mut [Cut],
) -> Result<(), CommError> {
    let wanted: Vec<usize> = (0..cuts.len())
        .filter(|&j| cuts[j].below > 0 && cuts[j].below < cuts[j].n)
        .collect();
    let mut sels: Vec<DistSel> = wanted
        .iter()
        .map(|&j| DistSel::new(active[j].cells.clone(), cuts[j].n, cuts[j].below - 1))
        .collect();
    let axes: Vec<usize> = wanted.iter().map(|&j| cuts[j].axis).collect();
    select_all(comm, &mut sels, &|i, c| f64_key(cells.centroid(c)[axes[i]]))?;
    let mut ties = Vec::new();
    for (&j, s) in wanted.iter().zip(&sels) {
        let got = s
            .result
            .ok_or_else(|| CommError::Invalid("selection did not finish".into()))?;
        let cut = &mut cuts[j];
        cut.key = got.key;
        cut.id_limit = u64::MAX;
        let take = cut.below - got.less;
        if take < got.equal {
            ties.push((j, take, got.equal));
        }
    }
    for c in cuts.iter_mut().filter(|c| c.below == c.n) {
        c.key = u64::MAX;
        c.id_limit = u64::MAX;
    }
    // Stage B: the equal run is divided by global id.
    let mut sels: Vec<DistSel> = ties
        .iter()
        .map(|&(j, take, equal)| {
            let cut = &cuts[j];
            let run: Vec<u32> = active[j]
                .cells
                .iter()
                .copied()
                .filter(|&c| f64_key(cells.centroid(c)[cut.axis]) == cut.key)
                .collect();
            DistSel::new(run, equal, take)
        })
        .collect();
    select_all(comm, &mut sels, &|_, c| gid_base + u64::from(c))?;
    for (&(j, _, _), s) in ties.iter().zip(&sels) {
        let got = s
            .result
            .ok_or_else(|| CommError::Invalid("id selection did not finish".into()))?;
        cuts[j].id_limit = got.key;
    }
    Ok(())
}
