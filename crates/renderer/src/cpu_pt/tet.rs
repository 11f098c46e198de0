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
use geom::Vec3;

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
    let w = |p: &[f32; 3]| -p[2];
    let (mut wmin, mut wmax) = (f32::INFINITY, f32::NEG_INFINITY);
    for x in v {
        wmin = wmin.min(w(&x.p));
        wmax = wmax.max(w(&x.p));
    }
    if !(wmax >= fg.near && wmin <= fg.far) {
        return None;
    }
    if fg.parallel || wmin >= fg.near {
        let g: [[f32; 2]; 4] = std::array::from_fn(|i| v[i.min(v.len() - 1)].g);
        return Some(GridBox::of(&g[..v.len()]));
    }
    // Vertices in front of the near plane, and the edges' crossings of it.
    let mut pts = [[0.0f32; 2]; 10];
    let mut n = 0;
    for (i, a) in v.iter().enumerate() {
        let wa = w(&a.p);
        if wa >= fg.near {
            pts[n] = a.g;
            n += 1;
        }
        for b in &v[i + 1..] {
            let wb = w(&b.p);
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
        let grad = (c23 * du[0] + c31 * du[1] + c12 * du[2]) / det;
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
        // point on its face.
        let s = if det > 0.0 { -1.0 } else { 1.0 };
        let (n1, n2, n3) = (c23 * s, c31 * s, c12 * s);
        let normals = [(-(n1 + n2 + n3), p[1]), (n1, p[0]), (n2, p[0]), (n3, p[0])];
        let mut entry = [[0.0f32; 3]; 4];
        let mut exit = [[0.0f32; 3]; 4];
        let (mut ne, mut nx) = (0, 0);
        // Faces seen edge-on (their plane holds the rays) bound the silhouette as 2-D edges;
        // their depth along the rays is undefined. (Perspective: only with every vertex in front
        // of the eye, where the grid positions are projections.)
        let all_front = || fg.parallel || v.iter().all(|x| -x.p[2] > 0.0);
        let mut edges = [SilhouetteEdge::default(); 2];
        let mut n_edges = 0;
        let l1 = |x: Vec3| x.x.abs() + x.y.abs() + x.z.abs();
        for (i, (n, a)) in normals.into_iter().enumerate() {
            let e = n.dot(a);
            // Cheap screen first: the rays nearly in the face's plane (its normal nearly
            // across the view direction, or its plane nearly through the eye).
            let maybe_edge_on = if fg.parallel {
                n.z.abs() <= EDGE_ON_SCREEN * l1(n)
            } else {
                e.abs() <= EDGE_ON_SCREEN * l1(n) * l1(a)
            };
            if maybe_edge_on && n_edges < edges.len() && all_front() {
                if let Some(edge) = SilhouetteEdge::of_face(v, i) {
                    edges[n_edges] = edge;
                    n_edges += 1;
                    continue;
                }
            }
            let is_entry = if fg.parallel { n.z >= 0.0 } else { e <= 0.0 };
            let h = fg.plane_h(n, e);
            if is_entry {
                entry[ne] = h;
                ne += 1;
            } else {
                exit[nx] = h;
                nx += 1;
            }
        }
        // An edge-on face is an entry face that never limits the segment (h_f is a minimum).
        for _ in 0..n_edges {
            entry[ne] = NO_LIMIT;
            ne += 1;
        }
        let mut faces = [[0.0f32; 3]; 4];
        faces[..ne].copy_from_slice(&entry[..ne]);
        faces[ne..].copy_from_slice(&exit[..nx]);
        let mut pairs = [SpanPair::default(); 4];
        let mut n_pairs = 0;
        for i in 0..ne - n_edges {
            for j in ne..4 {
                let d = faces[i][1] - faces[j][1];
                pairs[n_pairs] = SpanPair {
                    c0: faces[i][0] - faces[j][0],
                    cy: faces[i][2] - faces[j][2],
                    inv: if d == 0.0 { 0.0 } else { 1.0 / d },
                };
                n_pairs += 1;
            }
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
