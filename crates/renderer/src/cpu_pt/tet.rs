//! One tetrahedron, set up for exact ray segments: its four face planes as affine functions of
//! the sample grid (in h, see `frame`), its scalar along every ray, its grid bounds (clipped at
//! the near plane).
//!
//! The ray of a sample enters a convex cell at the farthest of its entry planes and leaves at
//! the nearest of its exit planes (entry: the eye is outside that face). In h (larger = nearer)
//! that is h_f = min over entry faces, h_b = max over exit faces; the ray hits the cell iff
//! h_f > h_b. Clamping h_f to the near plane handles cells crossing it and the eye inside a
//! cell (no entry face); raising h_b to an opaque surface cuts the segment exactly there.

use super::edge::SilhouetteEdge;
use super::frame::FrameGeom;
use super::table::{ceil_i, floor_i};
use geom::{Vec3, Vec4};

/// A transformed mesh point: view-space position, grid position, normalized scalar.
#[derive(Clone, Copy, Debug, Default)]
#[repr(C)]
pub struct Vert {
    pub p: [f32; 3],
    pub g: [f32; 2],
    pub u: f32,
}

/// A rectangle of the sample grid with float bounds (inclusive).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GridBox {
    pub x0: f32,
    pub y0: f32,
    pub x1: f32,
    pub y1: f32,
}

impl GridBox {
    fn of(points: &[[f32; 2]]) -> GridBox {
        let mut b = GridBox {
            x0: f32::INFINITY,
            y0: f32::INFINITY,
            x1: f32::NEG_INFINITY,
            y1: f32::NEG_INFINITY,
        };
        for p in points {
            b.x0 = b.x0.min(p[0]);
            b.y0 = b.y0.min(p[1]);
            b.x1 = b.x1.max(p[0]);
            b.y1 = b.y1.max(p[1]);
        }
        b
    }

    /// The integer samples inside, (x0, y0, x1, y1) inclusive, or None when it holds none.
    pub fn samples(&self) -> Option<[i32; 4]> {
        const EPS: f32 = 1e-3;
        let lim = 1.0e9f32;
        let x0 = ceil_i((self.x0 - EPS).max(-lim));
        let y0 = ceil_i((self.y0 - EPS).max(-lim));
        let x1 = floor_i((self.x1 + EPS).min(lim));
        let y1 = floor_i((self.y1 + EPS).min(lim));
        (x0 <= x1 && y0 <= y1).then_some([x0, y0, x1, y1])
    }
}

/// Grid bounds of the part of a tet (or triangle) in front of the near plane and not beyond
/// the far plane; None when it is entirely behind the near plane or beyond the far plane.
pub fn clipped_bounds(v: &[Vert], fg: &FrameGeom) -> Option<GridBox> {
    let last = v.last()?;
    // Four vertices (the last repeated for a triangle), side by side; a NaN depth drops the
    // cell (the comparisons below fail).
    let q: [&Vert; 4] = std::array::from_fn(|i| v.get(i).unwrap_or(last));
    let w = Vec4::new(-q[0].p[2], -q[1].p[2], -q[2].p[2], -q[3].p[2]);
    let (wmin, wmax) = (w.min_element(), w.max_element());
    if !(wmax >= fg.near && wmin <= fg.far) {
        return None;
    }
    if fg.parallel || wmin >= fg.near {
        let a = Vec4::new(q[0].g[0], q[0].g[1], q[1].g[0], q[1].g[1]);
        let b = Vec4::new(q[2].g[0], q[2].g[1], q[3].g[0], q[3].g[1]);
        let (lo, hi) = (a.min(b), a.max(b));
        return Some(GridBox {
            x0: lo.x.min(lo.z),
            y0: lo.y.min(lo.w),
            x1: hi.x.max(hi.z),
            y1: hi.y.max(hi.w),
        });
    }
    // Vertices in front of the near plane, and the edges' crossings of it.
    let mut pts = [[0.0f32; 2]; 10];
    let mut n = 0;
    let depth = |p: &[f32; 3]| -p[2];
    for (i, a) in v.iter().enumerate() {
        let wa = depth(&a.p);
        if wa >= fg.near {
            pts[n] = a.g;
            n += 1;
        }
        for b in &v[i + 1..] {
            let wb = depth(&b.p);
            if (wa < fg.near) != (wb < fg.near) {
                let t = (fg.near - wa) / (wb - wa);
                let pa = Vec3::from(a.p);
                let p = pa + (Vec3::from(b.p) - pa) * t;
                pts[n] = fg.to_grid(Vec3::new(p.x, p.y, -fg.near));
                n += 1;
            }
        }
    }
    Some(GridBox::of(&pts[..n]))
}

/// One (entry face, exit face) pair of a tet: the ray of grid point g is inside the pair's
/// wedge iff h_entry − h_exit = (c0 + cy·gy) + d·gx > 0, d = 1/inv; per row that bounds gx
/// from the left (inv > 0) or the right (inv < 0) by −(c0 + cy·gy)·inv. inv = 0 (d = 0): the
/// row is inside iff c0 + cy·gy > 0.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SpanPair {
    pub c0: f32,
    pub cy: f32,
    pub inv: f32,
}

/// A tet ready to rasterize.
#[derive(Clone, Debug)]
pub struct TetRaster {
    /// h = c₀ + cₓ·gx + c_y·gy per face; entry faces first.
    pub faces: [[f32; 3]; 4],
    pub n_entry: usize,
    /// The entry/exit pairs that bound each row's silhouette span (at most 4).
    pub pairs: [SpanPair; 4],
    pub n_pairs: usize,
    /// Normalized scalar along the ray: u = U0(g) + w·U1(g), each (c₀, cₓ, c_y).
    pub u0: [f32; 3],
    pub u1: [f32; 3],
    pub bounds: GridBox,
    /// Faces seen edge-on, as silhouette edges (see [`super::edge`]).
    pub edges: [SilhouetteEdge; 2],
    pub n_edges: usize,
}

/// Faces whose normal is within this (relative, L1) of across the rays are tested for being
/// seen edge-on ([`SilhouetteEdge::of_face`] decides); the rest are ordinary faces.
const EDGE_ON_SCREEN: f32 = 1e-3;

/// The (entry, exit) face pairs of a tet with a given number of entry and exit faces:
/// `PAIRS[entries][exits][k]` is the k-th pair (entry index, exit index among the exits),
/// row-major; entries × exits ≤ 4 pairs are used (entries + exits ≤ 4).
const PAIRS: [[[(u8, u8); 4]; 5]; 5] = {
    let mut t = [[[(0u8, 0u8); 4]; 5]; 5];
    let mut e = 0;
    while e < 5 {
        let mut x = 0;
        while x < 5 {
            let mut k = 0;
            let mut i = 0;
            while i < e {
                let mut j = 0;
                while j < x {
                    if k < 4 {
                        t[e][x][k] = (i as u8, j as u8);
                        k += 1;
                    }
                    j += 1;
                }
                i += 1;
            }
            x += 1;
        }
        e += 1;
    }
    t
};

/// The h coefficients of an entry face that never limits a segment.
const NO_LIMIT: [f32; 3] = [f32::MAX, 0.0, 0.0];

impl TetRaster {
    /// Sets up a tet; None when degenerate (zero volume) or not visible in front of the eye.
    pub fn new(v: &[Vert; 4], fg: &FrameGeom) -> Option<TetRaster> {
        let bounds = clipped_bounds(v, fg)?;
        let p: [Vec3; 4] = std::array::from_fn(|i| Vec3::from(v[i].p));
        let (e1, e2, e3) = (p[1] - p[0], p[2] - p[0], p[3] - p[0]);
        // Twice the area vectors of the faces through p0: c23 ⟂ (p0, p2, p3), etc. They give
        // both the scalar gradient and the face normals (no further cross products).
        let (c23, c31, c12) = (e2.cross(e3), e3.cross(e1), e1.cross(e2));
        let det = e1.dot(c23);
        let scale2 = e1.length_squared() * e2.length_squared() * e3.length_squared();
        if det.is_nan() || det * det <= 1e-14 * scale2 || !det.is_finite() {
            return None;
        }
        // Scalar gradient: solve [e1; e2; e3] g = Δu.
        let du = [v[1].u - v[0].u, v[2].u - v[0].u, v[3].u - v[0].u];
        let grad = (c23 * du[0] + c31 * du[1] + c12 * du[2]) * (1.0 / det);
        let u_at_eye = v[0].u - grad.dot(p[0]);
        let (u0, u1) = if fg.parallel {
            (
                [u_at_eye + grad.dot(fg.r0), grad.dot(fg.rx), grad.dot(fg.ry)],
                [-grad.z, 0.0, 0.0],
            )
        } else {
            (
                [u_at_eye, 0.0, 0.0],
                [grad.dot(fg.r0), grad.dot(fg.rx), grad.dot(fg.ry)],
            )
        };
        // Outward normals of the faces opposite p1, p2, p3 (e1·c23 = det: c23 points towards
        // p1 when det > 0), and of the face opposite p0 (the four sum to zero), each with a
        // point on its face: the four faces side by side, one per lane.
        let s = if det > 0.0 { -1.0 } else { 1.0 };
        let (n1, n2, n3) = (c23 * s, c31 * s, c12 * s);
        let n0 = -(n1 + n2 + n3);
        let n = [
            Vec4::new(n0.x, n1.x, n2.x, n3.x),
            Vec4::new(n0.y, n1.y, n2.y, n3.y),
            Vec4::new(n0.z, n1.z, n2.z, n3.z),
        ];
        let a = [
            Vec4::new(p[1].x, p[0].x, p[0].x, p[0].x),
            Vec4::new(p[1].y, p[0].y, p[0].y, p[0].y),
            Vec4::new(p[1].z, p[0].z, p[0].z, p[0].z),
        ];
        let dot = |r: Vec3| n[0] * r.x + n[1] * r.y + n[2] * r.z;
        let e = n[0] * a[0] + n[1] * a[1] + n[2] * a[2];
        let l1n = n[0].abs() + n[1].abs() + n[2].abs();
        // Cheap screen first: the rays nearly in the face's plane (its normal nearly across
        // the view direction, or its plane nearly through the eye).
        let eps = Vec4::splat(EDGE_ON_SCREEN);
        let (screen, entry_lanes, coef) = if fg.parallel {
            // h = (e − n·o(g))/n_z (see `FrameGeom::plane_h`).
            let nz = Vec4::select(n[2].cmpeq(Vec4::ZERO), Vec4::splat(f32::MIN_POSITIVE), n[2]);
            let k = Vec4::ONE / nz;
            (
                n[2].abs().cmple(eps * l1n),
                n[2].cmpge(Vec4::ZERO),
                [(e - dot(fg.r0)) * k, -dot(fg.rx) * k, -dot(fg.ry) * k],
            )
        } else {
            // h = (n·d(g))/e.
            let l1a = a[0].abs() + a[1].abs() + a[2].abs();
            let ez = Vec4::select(e.cmpeq(Vec4::ZERO), Vec4::splat(-f32::MIN_POSITIVE), e);
            let k = Vec4::ONE / ez;
            (
                e.abs().cmple(eps * l1n * l1a),
                e.cmple(Vec4::ZERO),
                [dot(fg.r0) * k, dot(fg.rx) * k, dot(fg.ry) * k],
            )
        };
        // Faces seen edge-on (their plane holds the rays) bound the silhouette as 2-D edges;
        // their depth along the rays is undefined. (Perspective: only with every vertex in front
        // of the eye, where the grid positions are projections.)
        let mut edges = [SilhouetteEdge::default(); 2];
        let mut n_edges = 0;
        let mut edge_lanes = 0u32;
        let maybe = screen.bitmask();
        if maybe != 0 && (fg.parallel || v.iter().all(|x| -x.p[2] > 0.0)) {
            for i in (0..4).filter(|i| maybe & (1 << i) != 0) {
                if n_edges == edges.len() {
                    break;
                }
                if let Some(edge) = SilhouetteEdge::of_face(v, i) {
                    edges[n_edges] = edge;
                    n_edges += 1;
                    edge_lanes |= 1 << i;
                }
            }
        }
        let [c0, cx, cy] = coef.map(|c| c.to_array());
        let entry_bits = entry_lanes.bitmask() & !edge_lanes;
        let exit_bits = !entry_lanes.bitmask() & !edge_lanes & 0xf;
        // Entry faces first, then (an edge-on face is an entry face that never limits the
        // segment: h_f is a minimum) the edge-on ones, then the exit faces. (The three masks
        // are disjoint subsets of four lanes: at most four faces in all.)
        let mut faces = [NO_LIMIT; 4];
        let mut nf = 0;
        let mut put = |bits: u32, nf: &mut usize| {
            let mut m = bits;
            while m != 0 {
                let i = m.trailing_zeros() as usize & 3;
                faces[*nf & 3] = [c0[i], cx[i], cy[i]];
                *nf += 1;
                m &= m - 1;
            }
        };
        put(entry_bits, &mut nf);
        let real_entries = nf;
        let ne = nf + n_edges;
        nf = ne;
        put(exit_bits, &mut nf);
        // The entry/exit pairs (at most 4: 1·3, 2·2 or 3·1), their reciprocals at once.
        let n_exits = nf - ne;
        let n_pairs = (real_entries * n_exits).min(4);
        let mut pairs = [SpanPair::default(); 4];
        let mut d = [1.0f32; 4];
        let table = &PAIRS[real_entries.min(4)][n_exits.min(4)];
        for (&(i, j), (p, d)) in table.iter().zip(pairs.iter_mut().zip(&mut d)).take(n_pairs) {
            let (fi, fj) = (faces[i as usize], faces[(ne + j as usize) & 3]);
            *p = SpanPair {
                c0: fi[0] - fj[0],
                cy: fi[2] - fj[2],
                inv: 0.0,
            };
            *d = fi[1] - fj[1];
        }
        let d = Vec4::from_array(d);
        let inv = Vec4::select(d.cmpeq(Vec4::ZERO), Vec4::ZERO, Vec4::ONE / d).to_array();
        for (p, inv) in pairs.iter_mut().zip(inv) {
            p.inv = inv;
        }
        Some(TetRaster {
            faces,
            n_entry: ne,
            pairs,
            n_pairs,
            u0,
            u1,
            bounds,
            edges,
            n_edges,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::super::frame::testing;
    use super::super::raster::row_span;
    use super::*;

    /// Entry and exit view depths of the ray w·d through the tet `p`, by clipping the ray
    /// against each face's half-space (normals from the face's own vertices, oriented away
    /// from the fourth vertex): independent of `TetRaster`'s face pairs. None where a face's
    /// plane nearly holds the eye (the face is seen nearly edge-on: either side is right).
    fn clip_ray(p: &[Vec3; 4], d: Vec3) -> Option<(f32, f32)> {
        let (mut enter, mut exit) = (0.0f32, f32::INFINITY);
        for opp in 0..4 {
            let f: Vec<Vec3> = (0..4).filter(|&i| i != opp).map(|i| p[i]).collect();
            let mut n = (f[1] - f[0]).cross(f[2] - f[0]);
            if n.dot(p[opp] - f[0]) > 0.0 {
                n = -n;
            }
            // Inside: n·(w d − f0) ≤ 0.
            let (nd, na) = (n.dot(d), n.dot(f[0]));
            if na.abs() < 1e-2 * n.length() * f[0].length() {
                return None;
            }
            if nd > 0.0 {
                exit = exit.min(na / nd);
            } else if nd < 0.0 {
                enter = enter.max(na / nd);
            } else if na < 0.0 {
                return Some((1.0, 0.0));
            }
        }
        Some((enter, exit))
    }

    /// On random tets in perspective, the entry/exit faces give the ray segment that clipping
    /// the ray against the four half-spaces gives, and every hit sample lies in its row's span.
    #[test]
    fn faces_give_the_clipped_ray_segment() {
        let fg = testing::geom_of(30.0, (64, 64), 0.1, 100.0);
        let mut next = testing::uniform(5);
        let (mut hits, mut misses) = (0, 0);
        for _ in 0..300 {
            let c = Vec3::new(next() * 0.6, next() * 0.6, -2.0 + next());
            let p: [Vec3; 4] = std::array::from_fn(|_| c + Vec3::new(next(), next(), next()) * 0.4);
            let v = p.map(|q| Vert {
                p: q.into(),
                g: fg.to_grid(q),
                u: 0.0,
            });
            let Some(t) = TetRaster::new(&v, &fg) else {
                continue;
            };
            assert!(t.n_entry >= 1 && t.n_entry <= 3, "{}", t.n_entry);
            assert_eq!(t.n_pairs, (t.n_entry - t.n_edges) * (4 - t.n_entry));
            for _ in 0..40 {
                // Sample centres in (and around) the tet's grid box.
                let b = t.bounds;
                let gx = (b.x0 + (next() * 1.2 + 0.5) * (b.x1 - b.x0)).round();
                let gy = (b.y0 + (next() * 1.2 + 0.5) * (b.y1 - b.y0)).round();
                let Some((enter, exit)) = clip_ray(&p, fg.ray_at(gx, gy)) else {
                    continue;
                };
                let h = |j: usize| t.faces[j][0] + t.faces[j][1] * gx + t.faces[j][2] * gy;
                let hf = (0..t.n_entry).map(h).fold(f32::INFINITY, f32::min);
                let hb = (t.n_entry..4).map(h).fold(f32::NEG_INFINITY, f32::max);
                let len = exit - enter;
                if len > 1e-2 * exit {
                    hits += 1;
                    assert!(hf > hb, "hit missed: {enter}..{exit}, h {hf} {hb}");
                    assert!(
                        (1.0 / hf - enter).abs() < 1e-3 * enter,
                        "{} {enter}",
                        1.0 / hf
                    );
                    assert!((1.0 / hb - exit).abs() < 1e-3 * exit, "{} {exit}", 1.0 / hb);
                    let span = row_span(&t, gy).expect("a hit row has a span");
                    assert!(span.0 as f32 <= gx && gx <= span.1 as f32, "{span:?} {gx}");
                } else if len < -1e-2 * enter {
                    misses += 1;
                    assert!(hf <= hb, "miss hit: {enter}..{exit}, h {hf} {hb}");
                }
            }
        }
        assert!(hits > 300 && misses > 300, "{hits} hits, {misses} misses");
    }
}
