//! A straddling tet clipped as one convex polyhedron: every plane on its way down the kd-tree
//! cuts the polyhedron (not the tets of earlier cuts), and only the piece that reaches a leaf is
//! split into tets, once.
//!
//! One plane gives 1 + 3 or 3 + 3 tets (1 + 1 or 1 + 2 where vertices lie on the plane); a cell
//! cut by several planes gets fewer tets than clipping the tets of each cut again (a prism cut
//! across its edges gives two prisms, 3 + 3, not its three tets cut). Each face is split by a
//! fan from its smallest vertex (by position), so faces shared with neighbouring cells are split
//! alike (the minimum-vertex rule); the inside is a cone from one vertex, see
//! [`PolyClipper::tetrahedralize`].

use super::{vless, Cutter, Vert, SNAP_REL};

/// A convex polyhedron over a per-cell vertex pool: faces as cyclic lists of pool indices.
#[derive(Clone, Debug, Default)]
pub(crate) struct Poly {
    /// The faces' vertex indices, one face after another.
    idx: Vec<u32>,
    /// Where each face ends in `idx`.
    ends: Vec<u32>,
    /// Whether each face lies on a cut plane (a neighbouring cell never shares it in the box).
    cap: Vec<bool>,
}

impl Poly {
    /// The input tet, whose corners are pool entries 0..4.
    pub(crate) fn tet() -> Poly {
        Poly {
            idx: vec![0, 1, 2, 0, 1, 3, 0, 2, 3, 1, 2, 3],
            ends: vec![3, 6, 9, 12],
            cap: vec![false; 4],
        }
    }

    fn faces(&self) -> impl Iterator<Item = &[u32]> + '_ {
        let mut start = 0usize;
        self.ends.iter().map(move |&e| {
            let f = &self.idx[start..e as usize];
            start = e as usize;
            f
        })
    }

    /// An empty polyhedron with room for a part of `poly` and its cap.
    fn with_room(poly: &Poly) -> Poly {
        Poly {
            idx: Vec::with_capacity(poly.idx.len() + 2 * poly.ends.len()),
            ends: Vec::with_capacity(poly.ends.len() + 1),
            cap: Vec::with_capacity(poly.ends.len() + 1),
        }
    }

    fn push_face(&mut self, f: &[u32], cap: bool) {
        self.idx.extend_from_slice(f);
        self.ends.push(self.idx.len() as u32);
        self.cap.push(cap);
    }
}

/// A straddling tet's vertex pool and the scratch space of its clips.
#[derive(Debug, Default)]
pub(crate) struct PolyClipper {
    /// The cell's vertices: its corners first, then the cut vertices (`Vert::id` = index).
    pool: Vec<Vert>,
    side: Vec<i8>,
    score: Vec<Option<usize>>,
    /// Per face of the piece being split, the position of its smallest vertex.
    firsts: Vec<usize>,
    lower: Vec<u32>,
    upper: Vec<u32>,
    cap: Vec<u32>,
}

impl PolyClipper {
    /// Starts a new cell with corners `cell`.
    pub(crate) fn reset(&mut self, cell: &[Vert]) {
        self.pool.clear();
        self.pool.extend_from_slice(cell);
    }

    /// Splits `poly` by `p[axis] = value` into the parts below and above; a part that would be
    /// empty is `None` (then the other is `poly` itself). New vertices go to the end of the
    /// pool.
    pub(crate) fn clip(
        &mut self,
        poly: Poly,
        axis: usize,
        value: f64,
        cutter: &mut Cutter,
    ) -> (Option<Poly>, Option<Poly>) {
        let pool = &mut self.pool;
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for &i in &poly.idx {
            let x = pool[i as usize].pos[axis];
            lo = lo.min(x);
            hi = hi.max(x);
        }
        let tol = SNAP_REL * (hi - lo);
        // Only the entries of this piece's vertices are read, and all of them are written.
        let side = &mut self.side;
        if side.len() < pool.len() {
            side.resize(pool.len(), 0);
        }
        let (mut neg, mut pos) = (false, false);
        for &i in &poly.idx {
            let s = super::side(&pool[i as usize], axis, value, tol);
            side[i as usize] = s;
            neg |= s < 0;
            pos |= s > 0;
        }
        match (neg, pos) {
            (_, false) => return (Some(poly), None),
            (false, true) => return (None, Some(poly)),
            (true, true) => {}
        }
        let cap = &mut self.cap;
        cap.clear();
        for &i in &poly.idx {
            if side[i as usize] == 0 && !cap.contains(&i) {
                cap.push(i);
            }
        }
        let (mut lower, mut upper) = (Poly::with_room(&poly), Poly::with_room(&poly));
        let (l, u) = (&mut self.lower, &mut self.upper);
        for (f, &on_cut) in poly.faces().zip(&poly.cap) {
            l.clear();
            u.clear();
            let (mut l_neg, mut u_pos) = (false, false);
            for (k, &i) in f.iter().enumerate() {
                let j = f[(k + 1) % f.len()];
                let (si, sj) = (side[i as usize], side[j as usize]);
                if si <= 0 {
                    l.push(i);
                    l_neg |= si < 0;
                }
                if si >= 0 {
                    u.push(i);
                    u_pos |= si > 0;
                }
                if si * sj < 0 {
                    let x = cutter.cut(&pool[i as usize], &pool[j as usize], axis, value);
                    if x.id as usize == pool.len() {
                        pool.push(x);
                    }
                    l.push(x.id);
                    u.push(x.id);
                    if !cap.contains(&x.id) {
                        cap.push(x.id);
                    }
                }
            }
            if l.len() >= 3 && l_neg {
                lower.push_face(l, on_cut);
            }
            if u.len() >= 3 && u_pos {
                upper.push_face(u, on_cut);
            }
        }
        if cap.len() >= 3 {
            order_around(cap, pool, axis);
            lower.push_face(cap, true);
            upper.push_face(cap, true);
        }
        (Some(lower), Some(upper))
    }

    /// Splits a convex polyhedron into tets (orientation not fixed), calling `emit` for each.
    ///
    /// Every face is a fan from its smallest vertex, and the tets are a cone from one vertex
    /// over the faces not through it; the faces through it are then fans from it, so it must
    /// be the smallest vertex of each of those that a neighbouring cell may share (the faces
    /// with four or more vertices not on a cut plane). The polyhedron's smallest vertex always
    /// qualifies; among those that do, the one leaving the fewest tets is taken.
    pub(crate) fn tetrahedralize(&mut self, poly: &Poly, mut emit: impl FnMut([Vert; 4])) {
        let pool = &self.pool;
        let first_of = |f: &[u32]| {
            let mut first = 0;
            for k in 1..f.len() {
                if vless(&pool[f[k] as usize], &pool[f[first] as usize]) {
                    first = k;
                }
            }
            first
        };
        // Score: the tets the faces through a vertex would give (None: ruled out).
        let firsts = &mut self.firsts;
        firsts.clear();
        firsts.extend(poly.faces().map(first_of));
        let score = &mut self.score;
        score.clear();
        score.resize(pool.len(), Some(0));
        for ((f, &on_cut), &k) in poly.faces().zip(&poly.cap).zip(firsts.iter()) {
            let first = f[k];
            for &i in f {
                let s = &mut score[i as usize];
                if !on_cut && f.len() > 3 && i != first {
                    *s = None;
                } else if let Some(s) = s {
                    *s += f.len() - 2;
                }
            }
        }
        let Some(apex) = poly.idx.iter().copied().reduce(|best, i| {
            let (sb, si) = (score[best as usize], score[i as usize]);
            if si > sb || (si == sb && vless(&pool[i as usize], &pool[best as usize])) {
                i
            } else {
                best
            }
        }) else {
            return;
        };
        let top = pool[apex as usize];
        for (f, &first) in poly.faces().zip(firsts.iter()) {
            if f.contains(&apex) {
                continue;
            }
            // A fan from the face's smallest vertex.
            let at = |k: usize| pool[f[(first + k) % f.len()] as usize];
            for k in 1..f.len() - 1 {
                emit([top, at(0), at(k), at(k + 1)]);
            }
        }
    }
}

/// Puts the vertices of a convex polygon lying in a plane `p[axis] = const` in cyclic order.
fn order_around(ids: &mut [u32], pool: &[Vert], axis: usize) {
    let (a, b) = ((axis + 1) % 3, (axis + 2) % 3);
    let n = ids.len() as f64;
    let (mut ca, mut cb) = (0.0, 0.0);
    for &i in ids.iter() {
        ca += pool[i as usize].pos[a] / n;
        cb += pool[i as usize].pos[b] / n;
    }
    // A pseudo-angle (0..4 counter-clockwise), monotonic in the angle around the centre.
    let angle = |i: &u32| {
        let p = pool[*i as usize].pos;
        let (x, y) = (p[a] - ca, p[b] - cb);
        let t = y / (x.abs() + y.abs());
        if x < 0.0 {
            2.0 - t
        } else if y < 0.0 {
            4.0 + t
        } else {
            t
        }
    };
    ids.sort_unstable_by(|x, y| angle(x).total_cmp(&angle(y)));
}
