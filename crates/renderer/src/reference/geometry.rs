//! Per-frame preparation for the reference ray caster: tets as four half-spaces and a linear
//! scalar, triangles, their screen footprints clipped at the near plane, and screen bins.

use geom::{DMat4, DVec3, DVec4};
use rayon::prelude::*;

/// A tet ready for ray intersection: inside is `n·p ≤ d` for all four planes; the scalar is
/// `grad·p + c` (exactly linear through the tet).
///
/// Each face plane is computed from its three vertices in the order of their global indices,
/// so the two tets sharing a face get bitwise opposite planes and split every ray exactly between
/// them; a ray lying *in* a shared face belongs to the tet whose outward normal is the
/// side an infinitesimal shift of the ray by the fixed generic vector [`NUDGE`] falls in
/// (simulation of simplicity), so a ray along a shared face or edge is counted once; only when
/// the shift is parallel to the face too does the canonical orientation (`tie_inside`) decide.
#[derive(Clone, Copy, Debug)]
pub struct TetRec {
    pub planes: [DVec4; 4],
    pub tie_inside: [bool; 4],
    pub grad: DVec3,
    pub c: f64,
}

/// The direction of the infinitesimal shift that decides rays lying in a face plane.
pub const NUDGE: DVec3 = DVec3::new(0.5773502691896258, 0.6180339887498949, 0.5345224838248488);

/// Builds the record of the tet with global point indices `ids`, points `p` and scalars `s`,
/// or None for a degenerate one, which holds no volume: |6·volume| ≤ 1e-12 · (longest edge)³,
/// as `tessera info` counts them. Measured against the longest edge, not the edges at one
/// corner, so that a needle whose corner pair nearly coincides (two points 1e-21 apart at a
/// kd cut, seen in a partition) counts as flat too: its face planes bound no closed region in
/// floating point, and a ray through its screen box would take an endless segment.
pub fn tet_record(ids: [u32; 4], p: [DVec3; 4], s: [f64; 4]) -> Option<TetRec> {
    let (e1, e2, e3) = (p[1] - p[0], p[2] - p[0], p[3] - p[0]);
    let (c23, c31, c12) = (e2.cross(e3), e3.cross(e1), e1.cross(e2));
    let det = e1.dot(c23);
    let longest = geom::longest_edge_squared(&p).sqrt();
    if det.abs().is_nan() || det.abs() <= 1e-12 * longest.powi(3) {
        return None;
    }
    // solve e_k·grad = s_k − s_0 (k = 1, 2, 3) by Cramer's rule
    let grad = (c23 * (s[1] - s[0]) + c31 * (s[2] - s[0]) + c12 * (s[3] - s[0])) / det;
    let c = s[0] - grad.dot(p[0]);
    let mut planes = [DVec4::ZERO; 4];
    let mut tie_inside = [true; 4];
    for i in 0..4 {
        let mut face = [(i + 1) % 4, (i + 2) % 4, (i + 3) % 4];
        face.sort_by_key(|&k| (ids[k], k));
        let [a, b, cc] = face.map(|k| p[k]);
        let n = (b - a).cross(cc - a);
        let plane = n.extend(n.dot(a));
        if n.dot(p[i] - a) > 0.0 {
            planes[i] = -plane;
            tie_inside[i] = false;
        } else {
            planes[i] = plane;
        }
    }
    Some(TetRec {
        planes,
        tie_inside,
        grad,
        c,
    })
}

impl TetRec {
    /// The parameter interval of the ray `o + t·dir` inside the tet, if any.
    #[inline]
    pub fn intersect(&self, o: DVec3, dir: DVec3) -> Option<(f64, f64)> {
        let mut t0 = f64::NEG_INFINITY;
        let mut t1 = f64::INFINITY;
        for (pl, &tie) in self.planes.iter().zip(&self.tie_inside) {
            let n = pl.truncate();
            let denom = n.dot(dir);
            let num = pl.w - n.dot(o);
            if denom == 0.0 {
                if num < 0.0 {
                    return None;
                }
                if num == 0.0 {
                    // the shifted origin o + εW has num' = −ε n·W
                    let side = n.dot(NUDGE);
                    if side > 0.0 || (side == 0.0 && !tie) {
                        return None;
                    }
                }
                continue;
            }
            let t = num / denom;
            if denom < 0.0 {
                t0 = t0.max(t);
            } else {
                t1 = t1.min(t);
            }
        }
        (t1 > t0).then_some((t0, t1))
    }

    /// The scalar at point `p`.
    #[inline]
    pub fn scalar(&self, p: DVec3) -> f64 {
        self.grad.dot(p) + self.c
    }
}

/// Slack on the barycentric bounds of [`ray_triangle`].
pub const EDGE_SLACK: f64 = 1e-9;

/// Ray–triangle intersection (two-sided): (t, u, v) with the hit at
/// (1 − u − v)·a + u·b + v·c. The barycentric bounds are widened by [`EDGE_SLACK`] so that a ray
/// through an edge shared by two triangles hits at least one of them (no pinholes; a double hit
/// is harmless since the nearest is kept).
#[inline]
pub fn ray_triangle(o: DVec3, dir: DVec3, a: DVec3, b: DVec3, c: DVec3) -> Option<(f64, f64, f64)> {
    let e1 = b - a;
    let e2 = c - a;
    let pv = dir.cross(e2);
    let det = e1.dot(pv);
    if det.abs() < 1e-300 {
        return None;
    }
    let inv = 1.0 / det;
    let tv = o - a;
    let u = tv.dot(pv) * inv;
    if !(-EDGE_SLACK..=1.0 + EDGE_SLACK).contains(&u) {
        return None;
    }
    let qv = tv.cross(e1);
    let v = dir.dot(qv) * inv;
    if v < -EDGE_SLACK || u + v > 1.0 + EDGE_SLACK {
        return None;
    }
    Some((e2.dot(qv) * inv, u, v))
}

/// Projects eye-space points to wall pixel coordinates, clipped at the near plane.
#[derive(Clone, Copy, Debug)]
pub struct Projector {
    /// World → eye.
    pub view: DMat4,
    /// Eye → clip of the whole wall.
    pub proj: DMat4,
    pub wall_w: f64,
    pub wall_h: f64,
    pub near: f64,
    pub far: f64,
}

/// A pixel-space box (x0, y0, x1, y1) in continuous wall coordinates.
pub type PixBox = [f64; 4];

impl Projector {
    fn wall_xy(&self, pe: DVec3) -> (f64, f64) {
        let c = self.proj * pe.extend(1.0);
        let (x, y) = (c.x / c.w, c.y / c.w);
        ((x + 1.0) * 0.5 * self.wall_w, (y + 1.0) * 0.5 * self.wall_h)
    }

    /// The wall-pixel bounding box of the convex hull of `pts` (world space) cut to
    /// near ≤ depth ≤ far, or None if nothing of it lies in that depth range. Every pair of
    /// points is treated as an edge (true for a tet or a triangle).
    pub fn footprint(&self, pts: &[DVec3]) -> Option<PixBox> {
        let eye: Vec<DVec3> = pts.iter().map(|&p| self.view.transform_point3(p)).collect();
        let depth = |p: &DVec3| -p.z;
        if eye.iter().all(|p| depth(p) < self.near) || eye.iter().all(|p| depth(p) > self.far) {
            return None;
        }
        let mut b = [
            f64::INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        ];
        let mut add = |pe: DVec3| {
            let (x, y) = self.wall_xy(pe);
            b = [b[0].min(x), b[1].min(y), b[2].max(x), b[3].max(y)];
        };
        for (i, &p) in eye.iter().enumerate() {
            if depth(&p) >= self.near {
                add(p);
            }
            for &q in &eye[i + 1..] {
                let (dp, dq) = (depth(&p), depth(&q));
                if (dp < self.near) != (dq < self.near) {
                    let t = (self.near - dp) / (dq - dp);
                    add(p + (q - p) * t);
                }
            }
        }
        b.iter().all(|v| v.is_finite()).then_some(b)
    }
}

/// Items (tets or triangles) listed per screen bin of `BIN`×`BIN` pixels over a region.
#[derive(Clone, Debug, Default)]
pub struct Bins {
    /// Region origin and size in bins.
    x0: i64,
    y0: i64,
    nx: i64,
    ny: i64,
    offsets: Vec<u32>,
    items: Vec<u32>,
}

/// Bin size in pixels.
pub const BIN: i64 = 8;

impl Bins {
    /// Bins the boxes over the wall rectangle `region` (x, y, w, h).
    pub fn build(region: geom::Rect, boxes: &[Option<PixBox>]) -> Bins {
        let x0 = region.x.div_euclid(BIN);
        let y0 = region.y.div_euclid(BIN);
        let nx = (region.right() - 1).div_euclid(BIN) - x0 + 1;
        let ny = (region.bottom() - 1).div_euclid(BIN) - y0 + 1;
        let mut bins = Bins {
            x0,
            y0,
            nx: nx.max(0),
            ny: ny.max(0),
            ..Bins::default()
        };
        let ranges: Vec<Option<[i64; 4]>> = boxes
            .par_iter()
            .map(|b| b.and_then(|b| bins.range(b)))
            .collect();
        let nb = (bins.nx * bins.ny) as usize;
        let mut counts = vec![0u32; nb + 1];
        for r in ranges.iter().flatten() {
            for by in r[1]..=r[3] {
                for bx in r[0]..=r[2] {
                    counts[(by * bins.nx + bx) as usize + 1] += 1;
                }
            }
        }
        for i in 0..nb {
            counts[i + 1] += counts[i];
        }
        let mut fill = counts.clone();
        let mut items = vec![0u32; counts[nb] as usize];
        for (i, r) in ranges.iter().enumerate() {
            let Some(r) = r else { continue };
            for by in r[1]..=r[3] {
                for bx in r[0]..=r[2] {
                    let k = (by * bins.nx + bx) as usize;
                    items[fill[k] as usize] = i as u32;
                    fill[k] += 1;
                }
            }
        }
        bins.offsets = counts;
        bins.items = items;
        bins
    }

    /// The inclusive bin range (relative to the region) a pixel box touches, or None.
    fn range(&self, b: PixBox) -> Option<[i64; 4]> {
        let lo = |v: f64| (v.floor() as i64 - 1).div_euclid(BIN);
        let hi = |v: f64| (v.ceil() as i64 + 1).div_euclid(BIN);
        let bx0 = lo(b[0].max(-1e15)).max(self.x0) - self.x0;
        let by0 = lo(b[1].max(-1e15)).max(self.y0) - self.y0;
        let bx1 = hi(b[2].min(1e15)).min(self.x0 + self.nx - 1) - self.x0;
        let by1 = hi(b[3].min(1e15)).min(self.y0 + self.ny - 1) - self.y0;
        (bx0 <= bx1 && by0 <= by1).then_some([bx0, by0, bx1, by1])
    }

    /// The items whose boxes may contain wall pixel (x, y).
    pub fn at(&self, x: i64, y: i64) -> &[u32] {
        let bx = x.div_euclid(BIN) - self.x0;
        let by = y.div_euclid(BIN) - self.y0;
        if bx < 0 || by < 0 || bx >= self.nx || by >= self.ny {
            return &[];
        }
        let k = (by * self.nx + bx) as usize;
        &self.items[self.offsets[k] as usize..self.offsets[k + 1] as usize]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tet_intersection_and_scalar() {
        let p = [DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::Z];
        let t = tet_record([0, 1, 2, 3], p, [0.0, 1.0, 2.0, 3.0]).unwrap();
        assert!((t.scalar(DVec3::new(0.2, 0.3, 0.1)) - (0.2 + 0.6 + 0.3)).abs() < 1e-12);
        // a ray along +z at (0.25, 0.25): enters z = 0, leaves at x + y + z = 1 → z = 0.5
        let (t0, t1) = t.intersect(DVec3::new(0.25, 0.25, -1.0), DVec3::Z).unwrap();
        assert!((t0 - 1.0).abs() < 1e-12 && (t1 - 1.5).abs() < 1e-12);
        assert!(t
            .intersect(DVec3::new(0.75, 0.75, -1.0), DVec3::Z)
            .is_none());
        assert!(tet_record(
            [0, 1, 2, 3],
            [DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::new(1.0, 1.0, 0.0)],
            [0.0; 4]
        )
        .is_none());
        // a ray in the shared face x = y of two Kuhn tets is counted by exactly one of them
        let q = [DVec3::ZERO, DVec3::X, DVec3::new(1.0, 1.0, 0.0), DVec3::ONE];
        let r = [DVec3::ZERO, DVec3::Y, DVec3::new(1.0, 1.0, 0.0), DVec3::ONE];
        let a = tet_record([0, 1, 3, 7], q, [0.0; 4]).unwrap();
        let b = tet_record([0, 2, 3, 7], r, [0.0; 4]).unwrap();
        let o = DVec3::new(0.5, 0.5, 5.0);
        let hits = [a.intersect(o, -DVec3::Z), b.intersect(o, -DVec3::Z)];
        assert_eq!(hits.iter().flatten().count(), 1, "{hits:?}");
    }

    /// A needle from a kd cut of heated disk (corners 0 and 1 are 3.4e-21 apart): its planes
    /// bound no closed region in floating point, and it held an endless segment for every ray
    /// through its screen box. It counts as flat; a fair thin tet does not.
    #[test]
    fn a_needle_with_nearly_coincident_corners_is_flat() {
        let p = [
            DVec3::new(
                -5.361999988555908,
                4.228561945041065e-14,
                1.1211124658584595,
            ),
            DVec3::new(
                -5.361999988555908,
                4.228562283854244e-14,
                1.1211124658584595,
            ),
            DVec3::new(-4.898433685302734, -0.863726019859314, 0.5491163730621338),
            DVec3::new(
                -4.973999977111816,
                5.694056337546272e-14,
                0.5491163730621338,
            ),
        ];
        assert!(tet_record([0, 1, 2, 3], p, [0.0, 1.0, 2.0, 3.0]).is_none());
        let thin = [DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::new(0.3, 0.3, 1e-4)];
        assert!(tet_record([0, 1, 2, 3], thin, [0.0; 4]).is_some());
    }

    #[test]
    fn triangle_hit() {
        let h = ray_triangle(
            DVec3::new(0.2, 0.2, 5.0),
            -DVec3::Z,
            DVec3::ZERO,
            DVec3::X,
            DVec3::Y,
        )
        .unwrap();
        assert!(
            (h.0 - 5.0).abs() < 1e-12 && (h.1 - 0.2).abs() < 1e-12 && (h.2 - 0.2).abs() < 1e-12
        );
        assert!(ray_triangle(
            DVec3::new(0.8, 0.8, 5.0),
            -DVec3::Z,
            DVec3::ZERO,
            DVec3::X,
            DVec3::Y
        )
        .is_none());
    }

    #[test]
    fn bins_list_overlapping_items() {
        let region = geom::Rect::new(0, 0, 32, 32);
        let boxes = [
            Some([1.0, 1.0, 3.0, 3.0]),
            Some([20.0, 20.0, 30.0, 30.0]),
            None,
        ];
        let b = Bins::build(region, &boxes);
        assert_eq!(b.at(2, 2), &[0]);
        assert_eq!(b.at(25, 25), &[1]);
        assert!(b.at(12, 28).is_empty());
        assert!(b.at(100, 100).is_empty());
    }
}
