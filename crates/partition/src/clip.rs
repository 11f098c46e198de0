//! Clipping of simplices (tets, triangles, segments) by axis planes, and routing them down the
//! kd-tree so that every piece lands in exactly one leaf box.
//!
//! A tet cut by one plane becomes 1+3 or 3+3 tets, or 1+1 / 1+2 when vertices lie on the plane;
//! a triangle 1+2 or 1+1; a segment 1+1. A vertex counts as on the plane when it is within
//! [`SNAP_REL`] of the piece's extent across the plane, so no piece thinner than that appears.
//! Vertices are never moved: the pieces tile the input cell exactly (volume is conserved to
//! rounding) and stick out of their box by at most that tolerance. Prisms and pyramids are split
//! by the minimum-vertex rule (each quad's diagonal goes through its smallest vertex, ordered by
//! position), so neighbouring cells split a shared face the same way. Every vertex carries its
//! barycentric weights in the input cell, so any point data is interpolated exactly as linear
//! interpolation along the cut edges gives it.

use crate::tree::{KdTree, Node};
use geom::DVec3;

/// Relative tolerance for "on the plane": a fraction of a piece's extent across the plane.
pub const SNAP_REL: f64 = 1e-7;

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
        let d = v.pos[axis] - value;
        *si = if d < -tol {
            -1
        } else if d > tol {
            1
        } else {
            0
        };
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

/// Clips `piece` (2, 3 or 4 vertices) by `p[axis] = value`, appending to `out`.
pub(crate) fn clip(piece: &[Vert], axis: usize, value: f64, cutter: &mut Cutter, out: &mut Halves) {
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
        4 => clip_tet(&m, &p, &z, &mut c, out),
        3 => clip_tri(&m, &p, &z, &mut c, out),
        _ => {
            let x = c(&m[0], &p[0]);
            out.lower.extend([m[0], x]);
            out.upper.extend([x, p[0]]);
        }
    }
}

fn clip_tet(
    m: &[Vert],
    p: &[Vert],
    z: &[Vert],
    c: &mut impl FnMut(&Vert, &Vert) -> Vert,
    out: &mut Halves,
) {
    match (m.len(), p.len()) {
        (1, 3) => {
            let x = [c(&m[0], &p[0]), c(&m[0], &p[1]), c(&m[0], &p[2])];
            out.lower.extend([m[0], x[0], x[1], x[2]]);
            prism([p[0], p[1], p[2]], x, &mut out.upper);
        }
        (3, 1) => {
            let x = [c(&m[0], &p[0]), c(&m[1], &p[0]), c(&m[2], &p[0])];
            out.upper.extend([p[0], x[0], x[1], x[2]]);
            prism([m[0], m[1], m[2]], x, &mut out.lower);
        }
        (2, 2) => {
            let x00 = c(&m[0], &p[0]);
            let x01 = c(&m[0], &p[1]);
            let x10 = c(&m[1], &p[0]);
            let x11 = c(&m[1], &p[1]);
            prism([m[0], x00, x01], [m[1], x10, x11], &mut out.lower);
            prism([p[0], x00, x10], [p[1], x01, x11], &mut out.upper);
        }
        (1, 1) => {
            let x = c(&m[0], &p[0]);
            out.lower.extend([m[0], z[0], z[1], x]);
            out.upper.extend([p[0], z[0], z[1], x]);
        }
        (1, 2) => {
            let x0 = c(&m[0], &p[0]);
            let x1 = c(&m[0], &p[1]);
            out.lower.extend([m[0], z[0], x0, x1]);
            pyramid([p[0], p[1], x1, x0], z[0], &mut out.upper);
        }
        _ => {
            // (2, 1)
            let x0 = c(&m[0], &p[0]);
            let x1 = c(&m[1], &p[0]);
            out.upper.extend([p[0], z[0], x0, x1]);
            pyramid([m[0], m[1], x1, x0], z[0], &mut out.lower);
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

/// A pyramid (cyclic quad base, apex) as two tets.
fn pyramid(q: [Vert; 4], apex: Vert, out: &mut Vec<Vert>) {
    if argmin(&q).is_multiple_of(2) {
        out.extend([apex, q[0], q[1], q[2], apex, q[0], q[2], q[3]]);
    } else {
        out.extend([apex, q[1], q[2], q[3], apex, q[1], q[3], q[0]]);
    }
}

/// A prism with triangles `a`, `b` and lateral edges `a[i]`–`b[i]` as three tets.
fn prism(a: [Vert; 3], b: [Vert; 3], out: &mut Vec<Vert>) {
    let all = [a[0], a[1], a[2], b[0], b[1], b[2]];
    let k = argmin(&all);
    let (a, b) = if k < 3 { (a, b) } else { (b, a) };
    let r = k % 3;
    let a = [a[r], a[(r + 1) % 3], a[(r + 2) % 3]];
    let b = [b[r], b[(r + 1) % 3], b[(r + 2) % 3]];
    out.extend([a[0], b[0], b[1], b[2]]);
    let lo12 = if vless(&a[1], &b[2]) { a[1] } else { b[2] };
    let lo21 = if vless(&a[2], &b[1]) { a[2] } else { b[1] };
    if vless(&lo12, &lo21) {
        out.extend([a[0], a[1], a[2], b[2], a[0], a[1], b[2], b[1]]);
    } else {
        out.extend([a[0], a[1], a[2], b[1], a[0], a[2], b[2], b[1]]);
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
}

impl<'t> Router<'t> {
    pub(crate) fn new(tree: &'t KdTree) -> Self {
        Router {
            tree,
            cutter: Cutter::default(),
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
