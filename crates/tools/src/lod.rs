//! The coarse stand-in a rank renders while the user interacts: its piece resampled onto a
//! regular grid inside its kd-tree box, every grid cell cut into six tetrahedra.
//!
//! A grid node takes the scalar interpolated (barycentrically) in the piece's tetrahedron that
//! holds it, so a field linear over the piece is reproduced exactly at the nodes. Nodes that
//! no tetrahedron holds have no data, and the grid tetrahedra touching them are dropped, so
//! holes and concave borders stay empty. The grid spans the piece's bounds clipped to the box:
//! the stand-in never leaves the rank's box, and the compositor's visibility order still holds.

use geom::{Aabb, DVec3};
// Each cell's six tetrahedra (Freudenthal/Kuhn, by corner number x + 2y + 4z): neighbouring
// cells cut their shared faces the same way, so the tetrahedra form a conforming mesh.
use renderer::reference::scenes::KUHN as CELL_TETS;
use renderer::Piece;

/// About how many tetrahedra a rank's stand-in has.
pub const INTERACTIVE_TETS: usize = 12_000;

/// Barycentric tolerance for a node on a tetrahedron's face or edge.
const INSIDE_EPS: f64 = 1e-7;

/// A regular grid of `cells[a]` cells along axis `a` from `origin` with cell size `step`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Grid {
    pub origin: DVec3,
    pub step: DVec3,
    pub cells: [usize; 3],
}

impl Grid {
    /// The grid over `bounds` with about `target_tets / 6` cells, as cubic as the extents
    /// allow; `None` for an empty or flat box or a target under one cell.
    pub fn over(bounds: Aabb, target_tets: usize) -> Option<Grid> {
        let e = bounds.size();
        let volume = e.x * e.y * e.z;
        let cells = target_tets / CELL_TETS.len();
        if bounds.is_empty() || !(volume > 0.0 && volume.is_finite()) || cells == 0 {
            return None;
        }
        let h = (volume / cells as f64).cbrt();
        let n = |ext: f64| ((ext / h).round() as usize).clamp(1, cells);
        let cells = [n(e.x), n(e.y), n(e.z)];
        let step = DVec3::new(
            e.x / cells[0] as f64,
            e.y / cells[1] as f64,
            e.z / cells[2] as f64,
        );
        Some(Grid {
            origin: bounds.min,
            step,
            cells,
        })
    }

    fn nodes(&self) -> [usize; 3] {
        [self.cells[0] + 1, self.cells[1] + 1, self.cells[2] + 1]
    }

    fn index(&self, i: [usize; 3]) -> usize {
        let n = self.nodes();
        i[0] + n[0] * (i[1] + n[1] * i[2])
    }

    fn node(&self, i: [usize; 3]) -> DVec3 {
        self.origin + DVec3::new(i[0] as f64, i[1] as f64, i[2] as f64) * self.step
    }

    /// The nodes whose coordinate along `axis` lies in `[lo, hi]` (with a little slack).
    fn span(&self, axis: usize, lo: f64, hi: f64) -> std::ops::Range<usize> {
        let (o, s, n) = (self.origin[axis], self.step[axis], self.cells[axis]);
        let a = ((lo - o) / s - 1e-6).ceil().max(0.0);
        let b = ((hi - o) / s + 1e-6).floor().min(n as f64);
        if b < a {
            return 0..0;
        }
        a as usize..b as usize + 1
    }
}

/// The barycentric coordinates of `p` in the tetrahedron `v`, or `None` when it is degenerate.
fn barycentric(v: [DVec3; 4], p: DVec3) -> Option<[f64; 4]> {
    let (a, b, c) = (v[1] - v[0], v[2] - v[0], v[3] - v[0]);
    let det = a.dot(b.cross(c));
    let scale = a.length() * b.length() * c.length();
    if !det.is_finite() || det.abs() <= 1e-12 * scale {
        return None;
    }
    let d = p - v[0];
    let l1 = d.dot(b.cross(c)) / det;
    let l2 = a.dot(d.cross(c)) / det;
    let l3 = a.dot(b.cross(d)) / det;
    Some([1.0 - l1 - l2 - l3, l1, l2, l3])
}

/// Every grid node's scalar: interpolated in the first piece tetrahedron holding it.
fn node_values(piece: &Piece, grid: &Grid) -> Vec<Option<f32>> {
    let n = grid.nodes();
    let mut values = vec![None; n[0] * n[1] * n[2]];
    let np = piece.points.len();
    for t in &piece.tets {
        if t.iter()
            .any(|&i| i as usize >= np || i as usize >= piece.scalars.len())
        {
            continue;
        }
        let v = t.map(|i| {
            let p = piece.points[i as usize];
            DVec3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]))
        });
        let lo = v[0].min(v[1]).min(v[2]).min(v[3]);
        let hi = v[0].max(v[1]).max(v[2]).max(v[3]);
        for k in grid.span(2, lo.z, hi.z) {
            for j in grid.span(1, lo.y, hi.y) {
                for i in grid.span(0, lo.x, hi.x) {
                    let at = grid.index([i, j, k]);
                    if values[at].is_some() {
                        continue;
                    }
                    let Some(l) = barycentric(v, grid.node([i, j, k])) else {
                        continue;
                    };
                    if l.iter().all(|&x| x >= -INSIDE_EPS) {
                        let s: f64 = (0..4)
                            .map(|c| l[c] * f64::from(piece.scalars[t[c] as usize]))
                            .sum();
                        values[at] = Some(s as f32);
                    }
                }
            }
        }
    }
    values
}

/// The stand-in for `piece` inside `kd_box`: about `target_tets` tetrahedra (fewer where
/// nodes have no data). Empty when the piece is empty or flat.
pub fn coarse_piece(piece: &Piece, kd_box: Aabb, target_tets: usize) -> Piece {
    let pb = Aabb::from_points(
        piece
            .points
            .iter()
            .map(|p| DVec3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]))),
    );
    let bounds = Aabb::new(pb.min.max(kd_box.min), pb.max.min(kd_box.max));
    let Some(grid) = Grid::over(bounds, target_tets) else {
        return Piece::default();
    };
    let values = node_values(piece, &grid);
    let mut out = Piece::default();
    let mut slot = vec![u32::MAX; values.len()];
    for (k, j, i) in iter3(grid.nodes()) {
        let at = grid.index([i, j, k]);
        if let Some(s) = values[at] {
            slot[at] = out.points.len() as u32;
            let p = grid.node([i, j, k]);
            out.points.push([p.x as f32, p.y as f32, p.z as f32]);
            out.scalars.push(s);
        }
    }
    for (k, j, i) in iter3(grid.cells) {
        let corner = |c: u32| {
            let c = c as usize;
            slot[grid.index([i + (c & 1), j + ((c >> 1) & 1), k + (c >> 2)])]
        };
        for tet in CELL_TETS {
            let ids = tet.map(corner);
            if ids.iter().all(|&s| s != u32::MAX) {
                out.tets.push(ids);
            }
        }
    }
    out
}

/// `(k, j, i)` over `0..n[2] × 0..n[1] × 0..n[0]`, `i` fastest.
fn iter3(n: [usize; 3]) -> impl Iterator<Item = (usize, usize, usize)> {
    (0..n[2]).flat_map(move |k| (0..n[1]).flat_map(move |j| (0..n[0]).map(move |i| (k, j, i))))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A box of `n` cells per axis of size `h` from `origin`, Freudenthal-cut (a test mesh).
    fn block(origin: DVec3, n: usize, h: f64, f: impl Fn(DVec3) -> f32) -> Piece {
        let g = Grid {
            origin,
            step: DVec3::splat(h),
            cells: [n; 3],
        };
        let mut p = Piece::default();
        for (k, j, i) in iter3(g.nodes()) {
            let x = g.node([i, j, k]);
            p.points.push([x.x as f32, x.y as f32, x.z as f32]);
            p.scalars.push(f(x));
        }
        for (k, j, i) in iter3(g.cells) {
            for tet in CELL_TETS {
                p.tets.push(tet.map(|c| {
                    let c = c as usize;
                    g.index([i + (c & 1), j + ((c >> 1) & 1), k + (c >> 2)]) as u32
                }));
            }
        }
        p
    }

    fn at(p: &Piece, i: u32) -> DVec3 {
        let q = p.points[i as usize];
        DVec3::new(f64::from(q[0]), f64::from(q[1]), f64::from(q[2]))
    }

    fn unit() -> Aabb {
        Aabb::new(DVec3::ZERO, DVec3::ONE)
    }

    #[test]
    fn a_linear_field_is_reproduced_exactly_at_the_nodes() {
        let f = |p: DVec3| (2.0 * p.x + 3.0 * p.y - p.z + 1.0) as f32;
        let fine = block(DVec3::ZERO, 7, 1.0 / 7.0, f);
        // 6 · 4³ tets: a 4×4×4 grid, whose nodes mostly fall inside fine tets.
        let c = coarse_piece(&fine, unit(), 6 * 64);
        assert_eq!(c.points.len(), 125);
        assert_eq!(c.tets.len(), 6 * 64);
        for (i, &s) in c.scalars.iter().enumerate() {
            let want = f(at(&c, i as u32));
            assert!((s - want).abs() < 1e-5, "node {i}: {s} vs {want}");
        }
    }

    #[test]
    fn a_node_on_a_fine_point_takes_that_points_scalar() {
        // Scalars that no plane fits; coarse nodes every second fine node.
        let f = |p: DVec3| ((p.x * 17.0).sin() * (p.y * 5.0).cos() + p.z * p.z) as f32;
        let fine = block(DVec3::ZERO, 6, 1.0 / 6.0, f);
        let c = coarse_piece(&fine, unit(), 6 * 27);
        assert_eq!(c.points.len(), 64);
        for (i, &s) in c.scalars.iter().enumerate() {
            let p = at(&c, i as u32);
            let fine_i = (0..fine.points.len())
                .find(|&j| at(&fine, j as u32).distance(p) < 1e-6)
                .expect("a fine point at every coarse node");
            assert!((s - fine.scalars[fine_i]).abs() < 1e-6, "node {i} at {p}");
        }
    }

    #[test]
    fn the_stand_in_stays_inside_the_box_and_drops_cells_without_data() {
        // Two unit cubes with a gap of one unit between them, the box cutting the second.
        let mut p = block(DVec3::ZERO, 4, 0.25, |q| q.x as f32);
        let far = block(DVec3::new(2.0, 0.0, 0.0), 4, 0.25, |q| q.x as f32);
        let off = p.points.len() as u32;
        p.points.extend(&far.points);
        p.scalars.extend(&far.scalars);
        p.tets.extend(far.tets.iter().map(|t| t.map(|i| i + off)));
        let kd = Aabb::new(DVec3::new(-1.0, -1.0, -1.0), DVec3::new(2.5, 0.5, 2.0));
        let c = coarse_piece(&p, kd, 3000);
        assert!(!c.tets.is_empty() && c.tets.len() <= 3000);
        for q in &c.points {
            let q = DVec3::new(f64::from(q[0]), f64::from(q[1]), f64::from(q[2]));
            assert!(kd.contains(q, 1e-6), "{q} outside the box");
        }
        for t in &c.tets {
            let centre = t.iter().map(|&i| at(&c, i)).sum::<DVec3>() / 4.0;
            assert!(
                !(centre.x > 1.0 && centre.x < 2.0),
                "a tet at {centre} in the gap"
            );
        }
        // Both sides of the gap are there.
        assert!(c.points.iter().any(|q| q[0] < 1.0) && c.points.iter().any(|q| q[0] > 2.0));
    }

    #[test]
    fn empty_or_flat_pieces_give_an_empty_stand_in() {
        assert!(coarse_piece(&Piece::default(), unit(), 1000)
            .tets
            .is_empty());
        let flat = Piece {
            points: vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 1.0, 0.0]],
            scalars: vec![0.0; 4],
            tets: vec![[0, 1, 2, 3]],
        };
        assert!(coarse_piece(&flat, unit(), 1000).tets.is_empty());
        assert_eq!(Grid::over(unit(), 5), None);
    }
}
