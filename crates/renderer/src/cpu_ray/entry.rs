//! Per frame: where rays enter the piece. The boundary faces seen from outside and the
//! cross-sections of tets cut by the near plane become convex polygons on the sample grid,
//! rasterized conservatively per band into (sample, t, tet) entries, sorted per sample by t.
//!
//! Coverage is conservative (a sample within [`COVER_EPS`] of an edge counts for both
//! polygons sharing it): the walk skips an entry that lies behind where the last walk left
//! the piece, so duplicates cost a lookup and never a double count, while gaps cannot occur.

use super::output::SampleRect;
use super::topology::{face_vertices, Ray, Topology};
use crate::backend::Piece;
use crate::cpu_pt::frame::FrameGeom;
use geom::{DMat4, DVec3, Vec3};
use rayon::prelude::*;

/// Samples this close to a polygon's edge (in samples) are covered.
const COVER_EPS: f32 = 1e-3;

/// Face number of a near-plane cross-section (entries at t = near).
pub const NEAR_FACE: u8 = 4;

/// The rays of the sample grid in the topology's world frame (relative to its origin):
/// origin o(g) = o0 + ox·gx + oy·gy, direction d(g) likewise, t = view depth.
#[derive(Clone, Copy, Debug)]
pub struct RayMap {
    pub o0: Vec3,
    pub ox: Vec3,
    pub oy: Vec3,
    pub d0: Vec3,
    pub dx: Vec3,
    pub dy: Vec3,
    /// The eye (perspective) relative to the origin.
    pub eye: DVec3,
    /// The view direction in world space (unit).
    pub forward: DVec3,
    pub parallel: bool,
}

impl RayMap {
    pub fn new(fg: &FrameGeom, origin: DVec3) -> RayMap {
        let inv: DMat4 = fg.view.inverse();
        let v = |a: Vec3| inv.transform_vector3(a.as_dvec3());
        let p = |a: Vec3| inv.transform_point3(a.as_dvec3()) - origin;
        let eye = p(Vec3::ZERO);
        let forward = v(Vec3::new(0.0, 0.0, -1.0)).normalize_or_zero();
        if fg.parallel {
            RayMap {
                o0: p(fg.r0).as_vec3(),
                ox: v(fg.rx).as_vec3(),
                oy: v(fg.ry).as_vec3(),
                d0: v(Vec3::new(0.0, 0.0, -1.0)).as_vec3(),
                dx: Vec3::ZERO,
                dy: Vec3::ZERO,
                eye,
                forward,
                parallel: true,
            }
        } else {
            RayMap {
                o0: eye.as_vec3(),
                ox: Vec3::ZERO,
                oy: Vec3::ZERO,
                d0: v(fg.r0).as_vec3(),
                dx: v(fg.rx).as_vec3(),
                dy: v(fg.ry).as_vec3(),
                eye,
                forward,
                parallel: false,
            }
        }
    }

    /// The ray of grid sample (gx, gy).
    #[inline(always)]
    pub fn ray(&self, gx: f32, gy: f32) -> Ray {
        Ray {
            o: self.o0 + self.ox * gx + self.oy * gy,
            d: self.d0 + self.dx * gx + self.dy * gy,
        }
    }
}

/// A convex polygon on the sample grid through which rays enter `tet`: one of its boundary
/// faces (`face` 0..4) or its near-plane cross-section ([`NEAR_FACE`]).
#[derive(Clone, Copy, Debug)]
pub struct EntryPoly {
    pub pts: [[f32; 2]; 4],
    pub n: u8,
    pub face: u8,
    /// The sign of its area (±1): which side of its edges is inside.
    pub orient: f32,
    pub tet: u32,
    /// Inclusive sample box (x0, y0, x1, y1).
    pub bbox: [i32; 4],
}

/// Twice the signed area of the polygon `g`, from its vertices relative to the first.
///
/// Relative, because the faces that clipping at a piece's boundary leaves can be far smaller
/// than a sample, far from the grid's origin: the shoelace sum of absolute coordinates (terms
/// near x·y ~ 10⁵, rounded to ~10⁻²) then loses such an area, to 0 (the face dropped) or to
/// the wrong sign (its edges turned inside out), and the rays through it enter nowhere. The
/// differences of nearby vertices are exact in f32 (Sterbenz), so the area keeps its sign.
#[inline]
fn area2(g: &[[f32; 2]]) -> f32 {
    let Some(&p0) = g.first() else { return 0.0 };
    let rel = |q: [f32; 2]| [q[0] - p0[0], q[1] - p0[1]];
    g.windows(2)
        .skip(1)
        .map(|w| {
            let (a, b) = (rel(w[0]), rel(w[1]));
            a[0] * b[1] - a[1] * b[0]
        })
        .sum()
}

/// A polygon from view-space points, or None when it covers no sample or is degenerate.
fn poly_of(fg: &FrameGeom, pts: &[Vec3], tet: u32, face: u8) -> Option<EntryPoly> {
    let mut g = [[0.0f32; 2]; 4];
    for (k, p) in pts.iter().enumerate() {
        g[k] = fg.to_grid(*p);
    }
    let n = pts.len();
    let area = area2(&g[..n]);
    if area == 0.0 || !area.is_finite() {
        return None;
    }
    let (mut lo, mut hi) = ([f32::INFINITY; 2], [f32::NEG_INFINITY; 2]);
    for q in &g[..n] {
        for a in 0..2 {
            lo[a] = lo[a].min(q[a]);
            hi[a] = hi[a].max(q[a]);
        }
    }
    let lim = 1.0e9f32;
    let c = |x: f32| x.clamp(-lim, lim);
    let bbox = [
        c(lo[0] - COVER_EPS).ceil() as i32,
        c(lo[1] - COVER_EPS).ceil() as i32,
        c(hi[0] + COVER_EPS).floor() as i32,
        c(hi[1] + COVER_EPS).floor() as i32,
    ];
    (bbox[0] <= bbox[2] && bbox[1] <= bbox[3]).then_some(EntryPoly {
        pts: g,
        n: n as u8,
        face,
        orient: area.signum(),
        tet,
        bbox,
    })
}

/// The part of the polygon `p` in front of the near plane (view depth ≥ near), at most one
/// more vertex than it had.
fn clip_near(p: &[Vec3], near: f32, out: &mut [Vec3; 5]) -> usize {
    let mut n = 0;
    for i in 0..p.len() {
        let (a, b) = (p[i], p[(i + 1) % p.len()]);
        let (wa, wb) = (-a.z, -b.z);
        if wa >= near {
            out[n] = a;
            n += 1;
        }
        if (wa >= near) != (wb >= near) {
            let t = (near - wa) / (wb - wa);
            let q = a + (b - a) * t;
            out[n] = Vec3::new(q.x, q.y, -near);
            n += 1;
        }
    }
    n
}

/// Everything that enters rays this frame: boundary faces facing the eye (clipped at the
/// near plane) and, when the near plane cuts the piece, the cross-sections of the tets it
/// cuts.
pub fn entry_polys(
    topo: &Topology,
    piece: &Piece,
    fg: &FrameGeom,
    rays: &RayMap,
) -> Vec<EntryPoly> {
    let view = fg.view;
    let vp = |i: u32| vp_of(&view, &piece.points[i as usize]);
    let eye = rays.eye.as_vec3();
    let dir = rays.d0;
    let mut polys: Vec<EntryPoly> = topo
        .boundary
        .par_iter()
        .filter_map(|b| {
            let r = &topo.tets[b.tet as usize];
            let f = b.face as usize;
            let n = Vec3::new(r.nx[f], r.ny[f], r.nz[f]);
            // Seen from outside: the eye in front of the face (perspective), or the rays
            // against its normal (parallel).
            let front = if rays.parallel {
                n.dot(dir) < 0.0
            } else {
                n.dot(eye) - r.e[f] > 0.0
            };
            if !front {
                return None;
            }
            let v = face_vertices(&piece.tets[b.tet as usize], f).map(vp);
            if v.iter().all(|p| -p.z < fg.near) || v.iter().all(|p| -p.z > fg.far) {
                return None;
            }
            let mut c = [Vec3::ZERO; 5];
            let k = clip_near(&v, fg.near, &mut c);
            (k >= 3).then(|| poly_of(fg, &c[..k.min(4)], b.tet, b.face))?
        })
        .collect();
    if near_cuts(topo, piece, fg) {
        let w: Vec<f32> = piece
            .points
            .par_iter()
            .map(|p| -vp_of(&view, p).z)
            .collect();
        let near = fg.near;
        let cut: Vec<EntryPoly> = piece
            .tets
            .par_iter()
            .enumerate()
            .filter(|(i, _)| topo.valid[*i])
            .filter_map(|(i, t)| {
                let ws = t.map(|v| w[v as usize]);
                let front = ws.iter().filter(|&&x| x >= near).count();
                if front == 0 || front == 4 {
                    return None;
                }
                section(fg, t.map(vp), ws, near, i as u32)
            })
            .collect();
        polys.extend(cut);
    }
    polys
}

fn vp_of(view: &DMat4, p: &[f32; 3]) -> Vec3 {
    view.transform_point3(DVec3::new(p[0].into(), p[1].into(), p[2].into()))
        .as_vec3()
}

/// Whether the near plane passes through the bounds of the piece's valid tets (the
/// topology's, cached: no pass over the points per frame).
fn near_cuts(topo: &Topology, piece: &Piece, fg: &FrameGeom) -> bool {
    if piece.tets.is_empty() || topo.diagonal == 0.0 {
        return false;
    }
    let ws = topo.corners.map(|c| -fg.view.transform_point3(c).z);
    let near = f64::from(fg.near);
    ws.iter().any(|&w| w < near) && ws.iter().any(|&w| w >= near)
}

/// The cross-section of a tet (view-space corners `p`, depths `w`) with the near plane.
fn section(fg: &FrameGeom, p: [Vec3; 4], w: [f32; 4], near: f32, tet: u32) -> Option<EntryPoly> {
    let (mut front, mut back) = ([0usize; 4], [0usize; 4]);
    let (mut nf, mut nb) = (0, 0);
    for (k, &wk) in w.iter().enumerate() {
        if wk >= near {
            front[nf] = k;
            nf += 1;
        } else {
            back[nb] = k;
            nb += 1;
        }
    }
    let cross = |a: usize, b: usize| {
        let t = (near - w[a]) / (w[b] - w[a]);
        let q = p[a] + (p[b] - p[a]) * t;
        Vec3::new(q.x, q.y, -near)
    };
    let mut pts = [Vec3::ZERO; 4];
    let n = match (nf, nb) {
        (1, 3) => {
            for (q, &b) in pts.iter_mut().zip(&back[..3]) {
                *q = cross(front[0], b);
            }
            3
        }
        (3, 1) => {
            for (q, &a) in pts.iter_mut().zip(&front[..3]) {
                *q = cross(a, back[0]);
            }
            3
        }
        (2, 2) => {
            // a, b in front, c, d behind: the cycle ac, ad, bd, bc.
            let (a, b, c, d) = (front[0], front[1], back[0], back[1]);
            pts = [cross(a, c), cross(a, d), cross(b, d), cross(b, c)];
            4
        }
        _ => return None,
    };
    poly_of(fg, &pts[..n], tet, NEAR_FACE)
}

/// One entry: band-relative sample, t along its ray, tet.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Entry {
    pub pix: u32,
    pub t: f32,
    pub tet: u32,
}

/// Rasterizes `poly` into the band `rect` (grid rows and columns), pushing an entry per
/// covered sample whose ray meets the face plane going in (t from the tet's plane) or, for a
/// near section, at t = `near`.
pub fn raster_poly(
    poly: &EntryPoly,
    topo: &Topology,
    rays: &RayMap,
    rect: SampleRect,
    near: f32,
    out: &mut Vec<Entry>,
) {
    let x0 = poly.bbox[0].max(rect.x0);
    let y0 = poly.bbox[1].max(rect.y0);
    let x1 = poly.bbox[2].min(rect.x0 + rect.w as i32 - 1);
    let y1 = poly.bbox[3].min(rect.y0 + rect.h as i32 - 1);
    if x0 > x1 || y0 > y1 {
        return;
    }
    let n = poly.n as usize;
    let g = &poly.pts;
    let s = poly.orient;
    // Edge k: inside where ex·x + ey·y + ec ≥ −eps·|edge|, oriented by the area's sign, in
    // coordinates relative to the first vertex (small numbers for a small polygon, see
    // [`area2`]).
    let p0 = g[0];
    let rel = |q: [f32; 2]| [q[0] - p0[0], q[1] - p0[1]];
    let mut edges = [[0.0f32; 3]; 4];
    for (k, e) in edges.iter_mut().enumerate().take(n) {
        let (a, b) = (rel(g[k]), rel(g[(k + 1) % n]));
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let len = (dx * dx + dy * dy).sqrt();
        *e = [
            -dy * s,
            dx * s,
            (dy * a[0] - dx * a[1]) * s + COVER_EPS * len,
        ];
    }
    let rec = &topo.tets[poly.tet as usize];
    let plane = (poly.face != NEAR_FACE).then(|| {
        let f = poly.face as usize;
        (Vec3::new(rec.nx[f], rec.ny[f], rec.nz[f]), rec.e[f])
    });
    for y in y0..=y1 {
        let (gy, ry) = (y as f32, y as f32 - p0[1]);
        for x in x0..=x1 {
            let (gx, rx) = (x as f32, x as f32 - p0[0]);
            if !edges[..n]
                .iter()
                .all(|e| e[0] * rx + e[1] * ry + e[2] >= 0.0)
            {
                continue;
            }
            let t = match plane {
                Some((nn, e)) => {
                    let r = rays.ray(gx, gy);
                    let nd = nn.dot(r.d);
                    // Going in (also false for NaN).
                    if nd.partial_cmp(&0.0) != Some(std::cmp::Ordering::Less) {
                        continue;
                    }
                    let t = (e - nn.dot(r.o)) / nd;
                    if !t.is_finite() {
                        continue;
                    }
                    t.max(near)
                }
                None => near,
            };
            let pix = (y - rect.y0) as u32 * rect.w as u32 + (x - rect.x0) as u32;
            out.push(Entry {
                pix,
                t,
                tet: poly.tet,
            });
        }
    }
}

/// Entries grouped by sample: `start[k]..start[k + 1]` index `items` (t, tet), sorted by t.
#[derive(Debug, Default)]
pub struct SampleEntries {
    pub start: Vec<u32>,
    pub items: Vec<(f32, u32)>,
    /// Scratch of [`SampleEntries::regroup`], kept with the buffers.
    fill: Vec<u32>,
}

impl SampleEntries {
    /// Groups `entries` of a band of `n` samples (counting sort, then by t per sample) into
    /// these buffers (reused across frames).
    pub fn regroup(&mut self, entries: &[Entry], n: usize) {
        let start = &mut self.start;
        start.clear();
        start.resize(n + 1, 0);
        for e in entries {
            start[e.pix as usize + 1] += 1;
        }
        for k in 0..n {
            start[k + 1] += start[k];
        }
        self.fill.clear();
        self.fill.extend_from_slice(start);
        let items = &mut self.items;
        items.clear();
        items.resize(entries.len(), (0.0f32, 0u32));
        for e in entries {
            let at = &mut self.fill[e.pix as usize];
            items[*at as usize] = (e.t, e.tet);
            *at += 1;
        }
        for k in 0..n {
            let s = &mut items[start[k] as usize..start[k + 1] as usize];
            if s.len() > 1 {
                s.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            }
        }
    }

    /// The entries of sample `k`.
    #[inline]
    pub fn of(&self, k: usize) -> &[(f32, u32)] {
        &self.items[self.start[k] as usize..self.start[k + 1] as usize]
    }
}
