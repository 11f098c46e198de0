//! Clipping of simplices (tets, triangles, segments) by axis planes, and routing them down the
//! kd-tree so that every piece lands in exactly one leaf box.
//!
//! A straddling tet goes down the tree as one convex polyhedron ([`poly`]): each plane cuts the
//! polyhedron, and only the piece that reaches a leaf is split into tets. One plane thus gives 1+3
//! or 3+3 tets, or 1+1 / 1+2 when vertices lie on the plane, and a cell cut by several planes
//! typically fewer than clipping the tets of each cut again. A triangle is cut 1+2 or 1+1, a
//! segment 1+1. A vertex counts as on the plane when it is within [`SNAP_REL`] of the piece's
//! extent across the plane, or within [`SNAP_F32`] of its own coordinates (what f32 can tell
//! apart), so no piece thinner than that appears. Vertices are never moved: the
//! pieces tile the input cell exactly (volume is conserved to rounding) and stick out of their box
//! by at most that tolerance. Faces are split by the minimum-vertex rule (a fan from the smallest
//! vertex, ordered by position, so each quad's diagonal goes through it), so neighbouring cells
//! split a shared face the same way. Every vertex carries its barycentric weights in the input
//! cell, so any point data is interpolated exactly as linear interpolation along the cut edges
//! gives it.

mod poly;

use crate::tree::{KdTree, Node};
use geom::DVec3;
use poly::{Poly, PolyClipper};

/// Relative tolerance for "on the plane": a fraction of a piece's extent across the plane.
pub const SNAP_REL: f64 = 1e-7;

/// Also on the plane: a vertex within this fraction of its own largest coordinate (eight f32
/// ulps). The renderers hold positions in f32, where a cut point that close to a vertex
/// collapses onto it and leaves a flat or inverted sliver; a plane through a mesh's vertices
/// (`fewest-crossings`) meets many vertices that float noise put just off it (a cylinder's
/// x = -4e-7 beside x = 0).
pub const SNAP_F32: f64 = 8.0 * f32::EPSILON as f64;

/// −1, 0 (on the plane) or +1 for vertex `v` against `p[axis] = value`, `tol` being the
/// piece's own tolerance ([`SNAP_REL`] of its extent).
#[inline]
fn side(v: &Vert, axis: usize, value: f64, tol: f64) -> i8 {
    let d = v.pos[axis] - value;
    let tol = tol.max(SNAP_F32 * v.pos.abs().max_element());
    if d < -tol {
        -1
    } else if d > tol {
        1
    } else {
        0
    }
}

/// A vertex of a piece: position, barycentric weights in the input cell, and an id that is
/// `< arity` for the input cell's own corners.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Vert {
    pub pos: DVec3,
    pub w: [f64; 4],
    pub id: u32,
}

impl Vert {
    /// The input cell's corner `i` at `pos`.
    pub fn corner(i: usize, pos: DVec3) -> Vert {
        let mut w = [0.0; 4];
        w[i] = 1.0;
        Vert {
            pos,
            w,
            id: i as u32,
        }
    }
}

/// Makes the cut vertices of one input cell, sharing each between the pieces that meet there.
#[derive(Debug, Default)]
pub(crate) struct Cutter {
    next: u32,
    node: usize,
    cache: Vec<(u32, u32, usize, Vert)>,
}

impl Cutter {
    fn reset(&mut self, arity: usize) {
        self.next = arity as u32;
        self.cache.clear();
    }

    /// The point on segment `a`–`b` where `p[axis] = value`, computed from the smaller end (by
    /// position) so that neighbouring cells get the same bits.
    fn cut(&mut self, a: &Vert, b: &Vert, axis: usize, value: f64) -> Vert {
        let (lo, hi) = if a.id < b.id {
            (a.id, b.id)
        } else {
            (b.id, a.id)
        };
        if let Some(c) = self
            .cache
            .iter()
            .find(|c| c.0 == lo && c.1 == hi && c.2 == self.node)
        {
            return c.3;
        }
        let (p, q) = if lex_less(a.pos, b.pos) {
            (a, b)
        } else {
            (b, a)
        };
        let (dp, dq) = (p.pos[axis] - value, q.pos[axis] - value);
        let t = dp / (dp - dq);
        let mut pos = p.pos + (q.pos - p.pos) * t;
        pos[axis] = value;
        let mut w = [0.0; 4];
        for (k, wk) in w.iter_mut().enumerate() {
            *wk = p.w[k] + (q.w[k] - p.w[k]) * t;
        }
        let v = Vert {
            pos,
            w,
            id: self.next,
        };
        self.next += 1;
        self.cache.push((lo, hi, self.node, v));
        v
    }
}

fn lex_less(a: DVec3, b: DVec3) -> bool {
    (a.x, a.y, a.z) < (b.x, b.y, b.z)
}

/// Which side of `p[axis] = value` each vertex is on: −1, 0 (on the plane) or +1.
fn sides(piece: &[Vert], axis: usize, value: f64) -> [i8; 4] {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for v in piece {
        lo = lo.min(v.pos[axis]);
        hi = hi.max(v.pos[axis]);
    }
    let tol = SNAP_REL * (hi - lo);
    let mut s = [0i8; 4];
    for (si, v) in s.iter_mut().zip(piece) {
        *si = side(v, axis, value, tol);
    }
    s
}

/// Which children a piece reaches: (lower, upper).
fn reaches(s: &[i8]) -> (bool, bool) {
    (s.iter().any(|&x| x < 0), s.iter().any(|&x| x > 0))
}

/// Output of one clip: the pieces (flattened, `arity` vertices each) below and above the plane.
#[derive(Debug, Default)]
pub(crate) struct Halves {
    pub lower: Vec<Vert>,
    pub upper: Vec<Vert>,
}

/// Clips `piece` (a triangle or a segment; tets go through [`poly`] as polyhedra) by
/// `p[axis] = value`, appending to `out`.
pub(crate) fn clip(piece: &[Vert], axis: usize, value: f64, cutter: &mut Cutter, out: &mut Halves) {
    debug_assert!(piece.len() < 4, "tets are clipped as polyhedra");
    let s = sides(piece, axis, value);
    let s = &s[..piece.len()];
    match reaches(s) {
        (_, false) => return out.lower.extend_from_slice(piece),
        (false, true) => return out.upper.extend_from_slice(piece),
        (true, true) => {}
    }
    let mut m: Vec<Vert> = Vec::with_capacity(3);
    let mut p: Vec<Vert> = Vec::with_capacity(3);
    let mut z: Vec<Vert> = Vec::with_capacity(2);
    for (v, &si) in piece.iter().zip(s) {
        match si {
            -1 => m.push(*v),
            1 => p.push(*v),
            _ => z.push(*v),
        }
    }
    let mut c = |a: &Vert, b: &Vert| cutter.cut(a, b, axis, value);
    match piece.len() {
        3 => clip_tri(&m, &p, &z, &mut c, out),
        _ => {
            let x = c(&m[0], &p[0]);
            out.lower.extend([m[0], x]);
            out.upper.extend([x, p[0]]);
        }
    }
}

fn clip_tri(
    m: &[Vert],
    p: &[Vert],
    z: &[Vert],
    c: &mut impl FnMut(&Vert, &Vert) -> Vert,
    out: &mut Halves,
) {
    match (m.len(), p.len()) {
        (1, 2) => {
            let x0 = c(&m[0], &p[0]);
            let x1 = c(&m[0], &p[1]);
            out.lower.extend([m[0], x0, x1]);
            quad([p[0], p[1], x1, x0], &mut out.upper);
        }
        (2, 1) => {
            let x0 = c(&m[0], &p[0]);
            let x1 = c(&m[1], &p[0]);
            out.upper.extend([p[0], x0, x1]);
            quad([m[0], m[1], x1, x0], &mut out.lower);
        }
        _ => {
            // (1, 1) with one vertex on the plane
            let x = c(&m[0], &p[0]);
            out.lower.extend([m[0], x, z[0]]);
            out.upper.extend([p[0], x, z[0]]);
        }
    }
}

/// Smaller of two vertices by position (then id), for the minimum-vertex rule.
fn vless(a: &Vert, b: &Vert) -> bool {
    lex_less(a.pos, b.pos) || (a.pos == b.pos && a.id < b.id)
}

/// Index of the smallest of `vs`.
fn argmin(vs: &[Vert]) -> usize {
    let mut best = 0;
    for i in 1..vs.len() {
        if vless(&vs[i], &vs[best]) {
            best = i;
        }
    }
    best
}

/// A quad `q0 q1 q2 q3` (cyclic) as two triangles split through its smallest vertex.
fn quad(q: [Vert; 4], out: &mut Vec<Vert>) {
    if argmin(&q).is_multiple_of(2) {
        out.extend([q[0], q[1], q[2], q[0], q[2], q[3]]);
    } else {
        out.extend([q[1], q[2], q[3], q[1], q[3], q[0]]);
    }
}

/// Signed volume ×6 of a tet.
fn vol6(v: &[Vert]) -> f64 {
    (v[1].pos - v[0].pos)
        .cross(v[2].pos - v[0].pos)
        .dot(v[3].pos - v[0].pos)
}

/// Routes cells down a kd-tree, clipping those that straddle cuts.
#[derive(Debug)]
pub(crate) struct Router<'t> {
    tree: &'t KdTree,
    cutter: Cutter,
    /// The cell being clipped as a polyhedron.
    poly: PolyClipper,
}

impl<'t> Router<'t> {
    pub(crate) fn new(tree: &'t KdTree) -> Self {
        Router {
            tree,
            cutter: Cutter::default(),
            poly: PolyClipper::default(),
        }
    }

    /// Routes the cell with `corners` (2, 3 or 4): calls `sink(leaf, piece)` for every piece
    /// (`corners.len()` vertices, oriented as the input cell). Returns whether it was clipped.
    pub(crate) fn route(
        &mut self,
        corners: &[DVec3],
        mut sink: impl FnMut(usize, &[Vert]),
    ) -> bool {
        let n = corners.len();
        let mut cell = [Vert::corner(0, DVec3::ZERO); 4];
        for (i, &p) in corners.iter().enumerate() {
            cell[i] = Vert::corner(i, p);
        }
        let cell = &cell[..n];
        // Fast path: walk while the whole cell stays on one side.
        let mut node = 0;
        loop {
            match self.tree.nodes()[node] {
                Node::Leaf(l) => {
                    sink(l, cell);
                    return false;
                }
                Node::Split {
                    axis,
                    value,
                    left,
                    right,
                } => {
                    let s = sides(cell, axis, value);
                    match reaches(&s[..n]) {
                        (_, false) => node = left,
                        (false, true) => node = right,
                        (true, true) => break,
                    }
                }
            }
        }
        self.cutter.reset(n);
        let reference = orientation(cell);
        if n == 4 {
            self.route_poly(node, cell, &reference, &mut sink);
            return true;
        }
        let mut stack = vec![(node, cell.to_vec())];
        while let Some((node, pieces)) = stack.pop() {
            match self.tree.nodes()[node] {
                Node::Leaf(l) => {
                    for piece in pieces.chunks_exact(n) {
                        let mut piece = [piece[0], piece[1 % n], piece[2 % n], piece[3 % n]];
                        orient(&mut piece[..n], &reference);
                        sink(l, &piece[..n]);
                    }
                }
                Node::Split {
                    axis,
                    value,
                    left,
                    right,
                } => {
                    self.cutter.node = node;
                    let mut halves = Halves::default();
                    for piece in pieces.chunks_exact(n) {
                        clip(piece, axis, value, &mut self.cutter, &mut halves);
                    }
                    if !halves.upper.is_empty() {
                        stack.push((right, halves.upper));
                    }
                    if !halves.lower.is_empty() {
                        stack.push((left, halves.lower));
                    }
                }
            }
        }
        true
    }

    /// Routes a straddling tet from `node` down as one convex polyhedron, split into tets only
    /// at the leaves it reaches.
    fn route_poly(
        &mut self,
        node: usize,
        cell: &[Vert],
        reference: &Orientation,
        sink: &mut impl FnMut(usize, &[Vert]),
    ) {
        self.poly.reset(cell);
        let mut stack = vec![(node, Poly::tet())];
        while let Some((node, poly)) = stack.pop() {
            match self.tree.nodes()[node] {
                Node::Leaf(l) => self.poly.tetrahedralize(&poly, |mut t| {
                    orient(&mut t, reference);
                    sink(l, &t);
                }),
                Node::Split {
                    axis,
                    value,
                    left,
                    right,
                } => {
                    self.cutter.node = node;
                    let (lower, upper) = self.poly.clip(poly, axis, value, &mut self.cutter);
                    if let Some(u) = upper {
                        stack.push((right, u));
                    }
                    if let Some(l) = lower {
                        stack.push((left, l));
                    }
                }
            }
        }
    }
}

/// What orientation pieces must match: the sign of a tet's volume or a triangle's normal.
#[derive(Debug)]
enum Orientation {
    Volume(f64),
    Normal(DVec3),
    None,
}

fn orientation(cell: &[Vert]) -> Orientation {
    match cell.len() {
        4 => Orientation::Volume(vol6(cell).signum()),
        3 => Orientation::Normal((cell[1].pos - cell[0].pos).cross(cell[2].pos - cell[0].pos)),
        _ => Orientation::None,
    }
}

fn orient(piece: &mut [Vert], reference: &Orientation) {
    match *reference {
        Orientation::Volume(sign) => {
            if vol6(piece) * sign < 0.0 {
                piece.swap(2, 3);
            }
        }
        Orientation::Normal(n) => {
            let pn = (piece[1].pos - piece[0].pos).cross(piece[2].pos - piece[0].pos);
            if pn.dot(n) < 0.0 {
                piece.swap(1, 2);
            }
        }
        Orientation::None => {}
    }
}

#[cfg(test)]
mod tests;
