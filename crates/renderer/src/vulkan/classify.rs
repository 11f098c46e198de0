//! Shirley–Tuchman classification of projected tets into fans of 3 or 4 triangles, on the CPU,
//! with tets crossing the near plane clipped to it (1 or 3 sub-tets) instead of dropped.
//!
//! Every tet becomes one *slot* of five vertices `[T, a, b, c, d]` drawn as the fan
//! (T,a,b), (T,b,c), (T,c,d), (T,d,a) by a fixed index pattern. Class 1 (one vertex projects
//! inside the triangle of the others): T is that vertex, (a, b, c) the others, d = a (the
//! fourth triangle is empty); where T lies on an edge (a face seen edge-on) the triangle on it
//! is left out too, T standing in for its vertices, so no sliver is rasterized. Class 2 (two
//! edges cross): T is the crossing point and a, c, b, d the hull in order. The thick vertex T
//! carries the front point (eye space), the back point's eye depth and both scalars; the points
//! along the view ray are found with perspective-correct parameters on the correct edges (not
//! the screen-space ones, VTK's class-2 fault).

use bytemuck::{Pod, Zeroable};
use geom::{DMat4, DVec3, DVec4};

/// A 2D point (screen or NDC).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct P2 {
    pub x: f64,
    pub y: f64,
}

impl P2 {
    pub const fn new(x: f64, y: f64) -> P2 {
        P2 { x, y }
    }
    fn min(self, o: P2) -> P2 {
        P2::new(self.x.min(o.x), self.y.min(o.y))
    }
    fn max(self, o: P2) -> P2 {
        P2::new(self.x.max(o.x), self.y.max(o.y))
    }
}

/// One vertex of a slot (24 bytes): front point in eye space, eye z of the back point on the
/// same view ray, front and back scalars.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct PtVertex {
    pub pos: [f32; 3],
    pub zb: f32,
    pub sf: f32,
    pub sb: f32,
}

/// Vertices per slot.
pub const SLOT_VERTS: usize = 5;
/// The slot's triangle fan as indices into its five vertices.
pub const SLOT_INDICES: [u32; 12] = [0, 1, 2, 0, 2, 3, 0, 3, 4, 0, 4, 1];

/// Screen-space bounds (wall NDC) of what was emitted.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bounds2 {
    pub min: P2,
    pub max: P2,
}

impl Bounds2 {
    pub const EMPTY: Bounds2 = Bounds2 {
        min: P2::new(f64::INFINITY, f64::INFINITY),
        max: P2::new(f64::NEG_INFINITY, f64::NEG_INFINITY),
    };
    pub fn add(&mut self, p: P2) {
        self.min = self.min.min(p);
        self.max = self.max.max(p);
    }
    pub fn union(self, o: Bounds2) -> Bounds2 {
        Bounds2 {
            min: self.min.min(o.min),
            max: self.max.max(o.max),
        }
    }
    pub fn is_empty(&self) -> bool {
        !(self.min.x <= self.max.x && self.min.y <= self.max.y)
    }
}

type Corner = (DVec3, f64);

/// Per-frame classification state: eye-space points, scalars and the wall's projection.
pub struct Classifier<'a> {
    pub eye: &'a [DVec3],
    pub scalars: &'a [f32],
    /// Eye → wall clip space.
    pub proj: DMat4,
    pub parallel: bool,
    /// Distance along the view axis where tets are clipped (a hair beyond the near plane).
    pub near: f64,
    pub far: f64,
}

fn orient(a: P2, b: P2, c: P2) -> f64 {
    (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x)
}

impl Classifier<'_> {
    fn corners(&self, t: [u32; 4]) -> [Corner; 4] {
        t.map(|i| (self.eye[i as usize], f64::from(self.scalars[i as usize])))
    }

    fn ndc(&self, p: DVec3) -> P2 {
        let c = self.proj * DVec4::new(p.x, p.y, p.z, 1.0);
        P2::new(c.x / c.w, c.y / c.w)
    }

    /// Slots `emit` writes for tet `t`: 0 (behind the near plane, beyond far, or outside the
    /// wall), 1, or 3 (a near-clipped tet keeping two or three vertices).
    pub fn slots(&self, t: [u32; 4]) -> usize {
        let c = self.corners(t);
        let behind = c.iter().filter(|(p, _)| -p.z < self.near).count();
        match behind {
            4 => 0,
            3 => 1,
            1 | 2 => 3,
            _ => {
                if c.iter().all(|(p, _)| -p.z > self.far) {
                    return 0;
                }
                let n = c.map(|(p, _)| self.ndc(p));
                let out = |f: &dyn Fn(P2) -> bool| n.iter().all(|&q| f(q));
                if out(&|q| q.x < -1.0)
                    || out(&|q| q.x > 1.0)
                    || out(&|q| q.y < -1.0)
                    || out(&|q| q.y > 1.0)
                {
                    0
                } else {
                    1
                }
            }
        }
    }

    /// Writes `slots(t)` slots into `out` (exactly that many × 5 vertices) and grows `bounds`.
    pub fn emit(&self, t: [u32; 4], out: &mut [PtVertex], bounds: &mut Bounds2) {
        let c = self.corners(t);
        let behind = c.iter().filter(|(p, _)| -p.z < self.near).count();
        let mut sub = [[(DVec3::ZERO, 0.0); 4]; 3];
        let n = match behind {
            0 => {
                sub[0] = c;
                usize::from(!out.is_empty())
            }
            4 => 0,
            _ => self.clip(c, &mut sub),
        };
        for (k, tet) in sub[..n].iter().enumerate() {
            let slot = &mut out[k * SLOT_VERTS..(k + 1) * SLOT_VERTS];
            match classify(tet, self.parallel) {
                Some(v) => {
                    slot.copy_from_slice(&v);
                    for q in &v[1..] {
                        let p = DVec3::new(
                            f64::from(q.pos[0]),
                            f64::from(q.pos[1]),
                            f64::from(q.pos[2]),
                        );
                        bounds.add(self.ndc(p));
                    }
                }
                // Flat in projection: an empty slot.
                None => slot.fill(silhouette(&tet[0])),
            }
        }
    }

    /// Clips to the near plane (keeps −z ≥ near): returns the number of sub-tets (1 or 3).
    fn clip(&self, c: [Corner; 4], sub: &mut [[Corner; 4]; 3]) -> usize {
        let keep: Vec<usize> = (0..4).filter(|&i| -c[i].0.z >= self.near).collect();
        let drop: Vec<usize> = (0..4).filter(|&i| -c[i].0.z < self.near).collect();
        let cut = |a: usize, b: usize| -> Corner {
            let (pa, sa) = c[a];
            let (pb, sb) = c[b];
            let (da, db) = (-pa.z, -pb.z);
            let t = ((da - self.near) / (da - db)).clamp(0.0, 1.0);
            let mut p = pa + (pb - pa) * t;
            p.z = -self.near;
            (p, sa + (sb - sa) * t)
        };
        match keep.len() {
            1 => {
                let k = keep[0];
                sub[0] = [c[k], cut(k, drop[0]), cut(k, drop[1]), cut(k, drop[2])];
                1
            }
            2 => {
                let (k0, k1) = (keep[0], keep[1]);
                let prism = [
                    c[k0],
                    cut(k0, drop[0]),
                    cut(k0, drop[1]),
                    c[k1],
                    cut(k1, drop[0]),
                    cut(k1, drop[1]),
                ];
                split_prism(prism, sub)
            }
            3 => {
                let d = drop[0];
                let prism = [
                    c[keep[0]],
                    c[keep[1]],
                    c[keep[2]],
                    cut(keep[0], d),
                    cut(keep[1], d),
                    cut(keep[2], d),
                ];
                split_prism(prism, sub)
            }
            _ => 0,
        }
    }
}

/// A prism (A0 A1 A2 / B0 B1 B2, edges Ai–Bi) as three tets.
fn split_prism(p: [Corner; 6], sub: &mut [[Corner; 4]; 3]) -> usize {
    sub[0] = [p[0], p[1], p[2], p[5]];
    sub[1] = [p[0], p[1], p[4], p[5]];
    sub[2] = [p[0], p[3], p[4], p[5]];
    3
}

fn silhouette(c: &Corner) -> PtVertex {
    let (p, s) = *c;
    PtVertex {
        pos: [p.x as f32, p.y as f32, p.z as f32],
        zb: p.z as f32,
        sf: s as f32,
        sb: s as f32,
    }
}

/// The thick vertex from two points on one view ray (either order) and their scalars.
fn thick(p: DVec3, sp: f64, q: DVec3, sq: f64) -> PtVertex {
    let ((f, sf), (b, sb)) = if -p.z <= -q.z {
        ((p, sp), (q, sq))
    } else {
        ((q, sq), (p, sp))
    };
    PtVertex {
        pos: [f.x as f32, f.y as f32, f.z as f32],
        zb: b.z as f32,
        sf: sf as f32,
        sb: sb as f32,
    }
}

/// Barycentric weight (relative to the projected triangle) below which the projected inner
/// vertex counts as lying on the triangle's edge: far above f64 rounding of the projection,
/// far below a pixel.
const ON_EDGE: f64 = 1e-9;

/// The class-1 slot: thick vertex `t` inside the silhouette triangle `v` (weights `l`, one per
/// vertex of `v`), as the fan (t, v0, v1), (t, v1, v2), (t, v2, v0). Where `t` lies on an edge
/// (a zero weight: the tet has a face seen edge-on) the triangle on that edge has no area; it
/// is left out by repeating `t` (an exactly empty triangle), since its rounding to f32 and to
/// the rasterizer's grid could otherwise leave a sliver that takes pixel centres on the edge
/// from the neighbouring tet with a meaningless interpolated thickness.
fn class1_fan(t: PtVertex, v: [PtVertex; 3], l: [f64; 3]) -> [PtVertex; 5] {
    // Triangle (t, v[k], v[k+1]) is empty when the weight of the third vertex is zero.
    let empty = |k: usize| l[(k + 2) % 3] == 0.0;
    let Some(k) = (0..3).find(|&k| empty(k)) else {
        return [t, v[0], v[1], v[2], v[0]];
    };
    // Start after the empty triangle: (t, s0, s1), (t, s1, s2), then two empty ones.
    let s = [0, 1, 2].map(|j| v[(k + 1 + j) % 3]);
    let mut slot = [t, s[0], s[1], s[2], t];
    if empty((k + 2) % 3) {
        slot[3] = t; // (t, s1, s2) is empty too
    }
    if empty((k + 1) % 3) {
        slot[1] = t; // (t, s0, s1) is empty too
    }
    slot
}

/// Classifies one tet (all vertices in front of the eye) into a slot; `None` if it projects
/// to no area.
pub fn classify(c: &[Corner; 4], parallel: bool) -> Option<[PtVertex; 5]> {
    let w = c.map(|(p, _)| if parallel { 1.0 } else { -p.z });
    let q = [0, 1, 2, 3].map(|i| {
        let p = c[i].0;
        P2::new(p.x / w[i], p.y / w[i])
    });
    // Class 1: a vertex inside (or on) the triangle of the other three.
    for i in 0..4 {
        let [a, b, d] = match i {
            0 => [1, 2, 3],
            1 => [0, 2, 3],
            2 => [0, 1, 3],
            _ => [0, 1, 2],
        };
        let o = orient(q[a], q[b], q[d]);
        if o == 0.0 {
            continue;
        }
        let l = [
            orient(q[b], q[d], q[i]) / o,
            orient(q[d], q[a], q[i]) / o,
            orient(q[a], q[b], q[i]) / o,
        ];
        if l.iter().all(|&x| x >= -ON_EDGE) {
            // On an edge (within rounding): exactly on it, so that the tet sharing the face
            // seen edge-on splits the shared screen edge at the same vertex.
            let l = l.map(|x| if x <= ON_EDGE { 0.0 } else { x });
            let [la, lb, ld] = l;
            // Perspective-correct barycentrics of the ray point on face (a, b, d).
            let m = [la / w[a], lb / w[b], ld / w[d]];
            let sum = m[0] + m[1] + m[2];
            let m = m.map(|x| x / sum);
            let p = c[a].0 * m[0] + c[b].0 * m[1] + c[d].0 * m[2];
            let s = c[a].1 * m[0] + c[b].1 * m[1] + c[d].1 * m[2];
            let t = thick(c[i].0, c[i].1, p, s);
            return Some(class1_fan(t, [a, b, d].map(|k| silhouette(&c[k])), l));
        }
    }
    // Class 2: the pair of opposite edges whose projections cross.
    for [a, b, x, y] in [[0, 1, 2, 3], [0, 2, 1, 3], [0, 3, 1, 2]] {
        let (o1, o2) = (orient(q[a], q[b], q[x]), orient(q[a], q[b], q[y]));
        let (o3, o4) = (orient(q[x], q[y], q[a]), orient(q[x], q[y], q[b]));
        if o1 * o2 < 0.0 && o3 * o4 < 0.0 {
            // Screen parameters along each edge, then perspective-correct ones.
            let u = o3 / (o3 - o4);
            let v = o1 / (o1 - o2);
            let pc = |u: f64, i: usize, j: usize| (u / w[j]) / ((1.0 - u) / w[i] + u / w[j]);
            let (u3, v3) = (pc(u, a, b), pc(v, x, y));
            let p = c[a].0 + (c[b].0 - c[a].0) * u3;
            let sp = c[a].1 + (c[b].1 - c[a].1) * u3;
            let r = c[x].0 + (c[y].0 - c[x].0) * v3;
            let sr = c[x].1 + (c[y].1 - c[x].1) * v3;
            let t = thick(p, sp, r, sr);
            return Some([
                t,
                silhouette(&c[a]),
                silhouette(&c[x]),
                silhouette(&c[b]),
                silhouette(&c[y]),
            ]);
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    fn corner(x: f64, y: f64, z: f64, s: f64) -> Corner {
        (DVec3::new(x, y, z), s)
    }

    #[test]
    fn class1_thick_vertex_meets_the_opposite_face() {
        // Base triangle at z = −4, apex at z = −3 projecting inside it (perspective).
        let c = [
            corner(-1.0, -1.0, -4.0, 0.0),
            corner(1.0, -1.0, -4.0, 0.0),
            corner(0.0, 1.0, -4.0, 0.0),
            corner(0.0, 0.0, -3.0, 3.0),
        ];
        let v = classify(&c, false).expect("visible");
        // The ray through the apex hits the base at (0, 0, −4): thickness 1 along z.
        assert_eq!(v[0].pos, [0.0, 0.0, -3.0]);
        assert_eq!(v[0].zb, -4.0);
        assert_eq!((v[0].sf, v[0].sb), (3.0, 0.0));
        assert_eq!(v[4], v[1]);
    }

    #[test]
    fn class2_uses_perspective_correct_edge_parameters() {
        // Edge A: (−1,0,−2)…(1,0,−6) (slanted in depth); edge B: (0,−1,−5)…(0,1,−5).
        let c = [
            corner(-1.0, 0.0, -2.0, 0.0),
            corner(1.0, 0.0, -6.0, 1.0),
            corner(0.0, -1.0, -5.0, 10.0),
            corner(0.0, 1.0, -5.0, 10.0),
        ];
        let v = classify(&c, false).expect("visible");
        // Projections: edge A crosses x/−z = 0 where x = 0, i.e. halfway in 3D: (0, 0, −4),
        // scalar 0.5; edge B is at x = 0 everywhere and y/−z = 0 at its midpoint (0, 0, −5).
        assert_eq!(v[0].pos, [0.0, 0.0, -4.0]);
        assert_eq!(v[0].zb, -5.0);
        assert!(
            (v[0].sf - 0.5).abs() < 1e-6 && v[0].sb == 10.0,
            "{:?}",
            v[0]
        );
    }

    /// Screen areas (parallel: eye x, y) of the slot's four fan triangles.
    fn fan_areas(v: &[PtVertex; 5]) -> [f64; 4] {
        let p = v.map(|q| P2::new(f64::from(q.pos[0]), f64::from(q.pos[1])));
        [[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 4, 1]].map(|[a, b, c]| orient(p[a], p[b], p[c]))
    }

    #[test]
    fn face_seen_edge_on_leaves_out_the_empty_triangle() {
        // Parallel view down −z; face (A, B, M) lies in the plane y = 0, which holds the view
        // direction: M projects onto the edge A–B. The ray through M leaves through face
        // (A, B, C) at (1, 0, −4), the midpoint of A–B.
        for dy in [0.0, 1e-13, -1e-13] {
            let c = [
                corner(0.0, 0.0, -3.0, 0.0),
                corner(2.0, 0.0, -5.0, 0.0),
                corner(1.0, 2.0, -4.0, 1.0),
                corner(1.0, dy, -3.5, 2.0),
            ];
            let v = classify(&c, true).expect("visible");
            assert_eq!((v[0].pos[2], v[0].zb), (-3.5, -4.0), "dy {dy}");
            assert_eq!((v[0].sf, v[0].sb), (2.0, 0.0), "dy {dy}");
            let areas = fan_areas(&v);
            // Exactly two triangles, (M, B, C) and (M, C, A), each of area 1 (orient = 2);
            // the other two repeat M (exactly empty, no sliver along A–B).
            let nonzero: Vec<f64> = areas.into_iter().filter(|&a| a != 0.0).collect();
            assert_eq!(nonzero.len(), 2, "dy {dy}: {areas:?}");
            assert!(
                nonzero.iter().all(|a| (a.abs() - 2.0).abs() < 1e-6),
                "{areas:?}"
            );
            let repeats_m = v[1..].iter().filter(|q| **q == v[0]).count();
            assert_eq!(repeats_m, 1, "dy {dy}: {v:?}");
        }
    }

    #[test]
    fn near_clipping_keeps_the_front_part() {
        let eye = [
            DVec3::new(0.0, 0.0, -0.5),
            DVec3::new(1.0, 0.0, -3.0),
            DVec3::new(0.0, 1.0, -3.0),
            DVec3::new(0.0, 0.0, -3.0),
        ];
        let s = [0.0f32, 1.0, 1.0, 1.0];
        let cl = Classifier {
            eye: &eye,
            scalars: &s,
            proj: DMat4::IDENTITY,
            parallel: false,
            near: 1.0,
            far: 10.0,
        };
        assert_eq!(cl.slots([0, 1, 2, 3]), 3);
        let mut out = vec![PtVertex::default(); 15];
        let mut b = Bounds2::EMPTY;
        cl.emit([0, 1, 2, 3], &mut out, &mut b);
        assert!(out
            .iter()
            .all(|v| -v.pos[2] >= 1.0 - 1e-6 && -v.zb >= 1.0 - 1e-6));
        // The cut point on edge 0–1 is at depth 1, 20 % along: scalar 0.2.
        assert!(out
            .iter()
            .any(|v| (v.pos[0] - 0.2).abs() < 1e-6 && (v.sf - 0.2).abs() < 1e-6));
        let cl_all = Classifier { near: 5.0, ..cl };
        assert_eq!(cl_all.slots([0, 1, 2, 3]), 0);
    }
}
