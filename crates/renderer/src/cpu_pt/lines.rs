//! Opaque lines on the sample grid, covering the samples Vulkan's line rasterization does:
//! the "strict" rectangle of width one sample centred on the segment, from endpoint to endpoint
//! (what lavapipe draws, `strictLines = true`; other drivers' non-strict parallelograms differ
//! by a sample at the ends and on diagonals). The rectangle's corners are snapped to 1/256 of a
//! sample (Vulkan's usual 8 sub-pixel bits) and every sample is tested against its four edges in
//! exact integer arithmetic with a top-left tie rule, so the coverage is a function of the
//! segment alone: tiles and bands stitch exactly, and the CPU reference, which calls
//! [`ScreenLine::cover`] too, covers exactly the same samples.
//!
//! The segment is clipped at the near plane in view space first. Along the line, the depth
//! coordinate h (see [`super::frame`]) is interpolated linearly in the sample's projection t
//! onto the segment (h is affine on the grid, so this is the exact depth of the line point the
//! sample sees), and the colour perspective-correctly, unlit.

use super::frame::FrameGeom;
use super::raster::Band;
use geom::{DVec3, Vec3};

/// Sub-sample units per sample of the snapped rectangle corners.
const SUBPIXEL: f64 = 256.0;

/// Grid coordinates beyond which a segment is cut in 2D before snapping, so that the integer
/// edge functions cannot overflow (corners below 2^29 units, so a, b < 2^38 and c < 2^59; the
/// samples evaluated lie within the corners' box, so |a·x|, |b·y| < 2^60).
const GRID_LIMIT: f64 = (1u32 << 21) as f64;

/// A view-space point of a world-space one, as the opaque pass computes it.
#[inline]
pub fn view_point(fg: &FrameGeom, p: [f32; 3]) -> Vec3 {
    let q = fg.view.transform_point3(DVec3::new(
        f64::from(p[0]),
        f64::from(p[1]),
        f64::from(p[2]),
    ));
    q.as_vec3()
}

/// The largest h (nearest depth) an opaque sample may have: the near plane's, with a relative
/// tolerance for points clipped onto it.
#[inline]
pub fn h_near_limit(fg: &FrameGeom) -> f32 {
    let h = fg.h_of_w(fg.near);
    h + h.abs() * 1e-6
}

/// One line, projected onto the sample grid and ready to rasterize.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ScreenLine {
    /// Grid endpoints (after the near-plane clip).
    a: [f32; 2],
    b: [f32; 2],
    /// h at the endpoints.
    h: [f32; 2],
    /// Colours at the endpoints (times h for perspective, so that they interpolate linearly).
    col: [[f32; 3]; 2],
    persp: bool,
    /// Accepted h range of a sample: (h_far, h_near] with tolerance.
    h_far: f32,
    h_near: f32,
    /// The rectangle's four edges as exact integer functions of the sample (x, y).
    edges: [Edge; 4],
    /// 1 / |b − a|² on the grid.
    inv_len2: f32,
    /// Inclusive sample box (x0, y0, x1, y1) that holds every covered sample.
    bbox: [i32; 4],
}

impl ScreenLine {
    /// The line from view-space `p[0]` to `p[1]` with RGB colours `c`, or None when nothing of
    /// it lies in front of the near plane, it has no length on the grid, or it is not finite.
    pub fn new(p: [Vec3; 2], c: [[f32; 3]; 2], fg: &FrameGeom) -> Option<ScreenLine> {
        let (mut p0, mut p1, mut c0, mut c1) = (p[0], p[1], c[0], c[1]);
        let (w0, w1) = (-p0.z, -p1.z);
        let near = fg.near;
        if !(w0.is_finite() && w1.is_finite()) || (w0 < near && w1 < near) {
            return None;
        }
        let lerp =
            |a: [f32; 3], b: [f32; 3], t: f32| std::array::from_fn(|k| a[k] + (b[k] - a[k]) * t);
        if w0 < near {
            let t = (near - w0) / (w1 - w0);
            p0 = p0 + (p1 - p0) * t;
            p0.z = -near;
            c0 = lerp(c0, c1, t);
        } else if w1 < near {
            let t = (near - w1) / (w0 - w1);
            p1 = p1 + (p0 - p1) * t;
            p1.z = -near;
            c1 = lerp(c1, c0, t);
        }
        let (a, b) = (fg.to_grid(p0), fg.to_grid(p1));
        let h = [fg.h_of_w(-p0.z), fg.h_of_w(-p1.z)];
        if !(a.iter().chain(&b).chain(&h).all(|v| v.is_finite())) {
            return None;
        }
        let persp = !fg.parallel;
        let col = if persp {
            [c0.map(|x| x * h[0]), c1.map(|x| x * h[1])]
        } else {
            [c0, c1]
        };
        let corners = rectangle(a, b)?;
        let edges = std::array::from_fn(|i| Edge::new(corners[i], corners[(i + 1) % 4]));
        let d = [b[0] - a[0], b[1] - a[1]];
        let lo = |k: usize| corners.iter().map(|q| q[k]).min().unwrap_or(0);
        let hi = |k: usize| corners.iter().map(|q| q[k]).max().unwrap_or(0);
        let unit = SUBPIXEL as i64;
        let bbox = [
            lo(0).div_euclid(unit) as i32,
            lo(1).div_euclid(unit) as i32,
            (hi(0).div_euclid(unit) + 1) as i32,
            (hi(1).div_euclid(unit) + 1) as i32,
        ];
        Some(ScreenLine {
            a,
            b,
            h,
            col,
            persp,
            h_far: fg.h_of_w(fg.far),
            h_near: h_near_limit(fg),
            edges,
            inv_len2: 1.0 / (d[0] * d[0] + d[1] * d[1]),
            bbox,
        })
    }

    /// The inclusive sample box (x0, y0, x1, y1) holding every sample the line may cover.
    pub fn samples(&self) -> [i32; 4] {
        self.bbox
    }

    /// Whether the rectangle covers sample (x, y): inside all four edges, or on an edge that is
    /// a left edge (inward normal towards +x) or a horizontal top edge (inward normal +y).
    #[inline]
    pub fn covers(&self, x: i32, y: i32) -> bool {
        self.edges.iter().all(|e| e.inside(e.at(x, y)))
    }

    /// Calls `f(x, y, h, rgb)` for every covered sample in rows `y0..=y1` and columns
    /// `x0..=x1` (inclusive) whose depth lies between the near and the far plane.
    pub fn cover(
        &self,
        rows: (i32, i32),
        cols: (i32, i32),
        mut f: impl FnMut(i32, i32, f32, [f32; 3]),
    ) {
        let y0 = rows.0.max(self.bbox[1]);
        let y1 = rows.1.min(self.bbox[3]);
        let d = [self.b[0] - self.a[0], self.b[1] - self.a[1]];
        for y in y0..=y1 {
            let Some((xa, xb)) = self.row_span(y) else {
                continue;
            };
            let (xa, xb) = (xa.max(cols.0), xb.min(cols.1));
            if xa > xb {
                continue;
            }
            // The edge functions step by `a` per sample along the row (exact integers).
            let mut e = self.edges.map(|e| e.at(xa, y));
            for x in xa..=xb {
                let inside = (0..4).all(|i| self.edges[i].inside(e[i]));
                for (v, edge) in e.iter_mut().zip(&self.edges) {
                    *v += edge.a;
                }
                if !inside {
                    continue;
                }
                let (qx, qy) = (x as f32 - self.a[0], y as f32 - self.a[1]);
                let t = ((qx * d[0] + qy * d[1]) * self.inv_len2).clamp(0.0, 1.0);
                let h = self.h[0] + (self.h[1] - self.h[0]) * t;
                if !(h > self.h_far && h <= self.h_near) {
                    continue;
                }
                let norm = if self.persp { 1.0 / h } else { 1.0 };
                let rgb = std::array::from_fn(|k| {
                    let c = self.col[0][k] + (self.col[1][k] - self.col[0][k]) * t;
                    (c * norm).clamp(0.0, 1.0)
                });
                f(x, y, h, rgb);
            }
        }
    }

    /// The columns of row `y` that may be covered (a superset: [`Self::covers`] decides), from
    /// the edges in floating point, widened by one sample.
    fn row_span(&self, y: i32) -> Option<(i32, i32)> {
        let (mut lo, mut hi) = (f64::from(self.bbox[0]), f64::from(self.bbox[2]));
        for e in &self.edges {
            // a·x + r ≥ 0 on the row
            let r = (e.b * i64::from(y) + e.c) as f64;
            if e.a > 0 {
                lo = lo.max(-r * e.inv_a);
            } else if e.a < 0 {
                hi = hi.min(-r * e.inv_a);
            } else if r < 0.0 {
                return None;
            }
        }
        let (lo, hi) = ((lo - 1.0).floor(), (hi + 1.0).ceil());
        (lo <= hi).then_some((lo as i32, hi as i32))
    }
}

/// One edge p→q of the snapped rectangle as the exact function a·x + b·y + c of the sample
/// (x, y) (the cross product (q − p) × (s − p) in sub-sample units squared, ≥ 0 inside).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Edge {
    a: i64,
    b: i64,
    c: i64,
    /// Whether a sample exactly on the edge is inside (a left or top edge).
    tie: bool,
    inv_a: f64,
}

impl Edge {
    fn new(p: [i64; 2], q: [i64; 2]) -> Edge {
        let unit = SUBPIXEL as i64;
        let (ex, ey) = (q[0] - p[0], q[1] - p[1]);
        // ex·(y·unit − py) − (x·unit − px)·ey; the inward normal is (−ey, ex).
        let (a, b) = (-ey * unit, ex * unit);
        Edge {
            a,
            b,
            c: p[0] * ey - p[1] * ex,
            tie: a > 0 || (a == 0 && b > 0),
            inv_a: if a == 0 { 0.0 } else { 1.0 / a as f64 },
        }
    }

    #[inline(always)]
    fn at(&self, x: i32, y: i32) -> i64 {
        self.a * i64::from(x) + self.b * i64::from(y) + self.c
    }

    #[inline(always)]
    fn inside(&self, e: i64) -> bool {
        e > 0 || (e == 0 && self.tie)
    }
}

/// The snapped corners of the rectangle of width 1 around the grid segment a–b, counter-clockwise
/// on the grid (x right, y down), after cutting the segment to ±[`GRID_LIMIT`]; None for a
/// segment of (almost) no length or entirely outside the limit.
fn rectangle(a: [f32; 2], b: [f32; 2]) -> Option<[[i64; 2]; 4]> {
    let a = [f64::from(a[0]), f64::from(a[1])];
    let b = [f64::from(b[0]), f64::from(b[1])];
    let d = [b[0] - a[0], b[1] - a[1]];
    let len = (d[0] * d[0] + d[1] * d[1]).sqrt();
    if len.is_nan() || len <= 1e-6 {
        return None;
    }
    // Liang–Barsky against the square |x|, |y| ≤ GRID_LIMIT.
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for k in 0..2 {
        for (p, q) in [(-d[k], a[k] + GRID_LIMIT), (d[k], GRID_LIMIT - a[k])] {
            if p == 0.0 {
                if q < 0.0 {
                    return None;
                }
            } else {
                let r = q / p;
                if p < 0.0 {
                    t0 = t0.max(r);
                } else {
                    t1 = t1.min(r);
                }
            }
        }
    }
    if t0 > t1 {
        return None;
    }
    let at = |t: f64| [a[0] + d[0] * t, a[1] + d[1] * t];
    let (s, e) = (at(t0), at(t1));
    // Unit normal × ½, turned so the corner order below runs counter-clockwise on a y-down grid.
    let n = [-d[1] / len * 0.5, d[0] / len * 0.5];
    let snap = |p: [f64; 2]| p.map(|v| (v * SUBPIXEL).round() as i64);
    let c = [
        snap([s[0] - n[0], s[1] - n[1]]),
        snap([e[0] - n[0], e[1] - n[1]]),
        snap([e[0] + n[0], e[1] + n[1]]),
        snap([s[0] + n[0], s[1] + n[1]]),
    ];
    Some(c)
}

/// Z-buffers a line into the band: each covered sample nearer than what the band holds takes
/// the line's unlit colour and depth.
pub fn raster_line(l: &ScreenLine, band: &mut Band) {
    let rows = (band.y0, band.y0 + band.h as i32 - 1);
    let cols = (band.x0, band.x0 + band.w as i32 - 1);
    let (x0, y0, w) = (band.x0, band.y0, band.w);
    l.cover(rows, cols, |x, y, h, rgb| {
        let i = (y - y0) as usize * w + (x - x0) as usize;
        if h > band.stop[i] {
            band.stop[i] = h;
            band.surface[i] = [rgb[0], rgb[1], rgb[2], 1.0];
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rect_line(a: [f32; 2], b: [f32; 2]) -> ScreenLine {
        let corners = rectangle(a, b).unwrap();
        let d = [b[0] - a[0], b[1] - a[1]];
        ScreenLine {
            a,
            b,
            h: [1.0, 1.0],
            col: [[1.0; 3]; 2],
            persp: false,
            h_far: -10.0,
            h_near: 10.0,
            edges: std::array::from_fn(|i| Edge::new(corners[i], corners[(i + 1) % 4])),
            inv_len2: 1.0 / (d[0] * d[0] + d[1] * d[1]),
            bbox: [-100, -100, 100, 100],
        }
    }

    fn covered(l: &ScreenLine) -> Vec<(i32, i32)> {
        let mut v = Vec::new();
        l.cover((-100, 100), (-100, 100), |x, y, _, _| v.push((x, y)));
        v
    }

    #[test]
    fn horizontal_line_covers_one_row() {
        // From x = 0.3 to 5.7 at y = 2.2: samples 1..=5 of row 2.
        let l = rect_line([0.3, 2.2], [5.7, 2.2]);
        assert_eq!(covered(&l), (1..=5).map(|x| (x, 2)).collect::<Vec<_>>());
        // A row exactly on the lower edge (y = 2.5 + 0.5 = 3): the bottom edge is not top-left.
        let l = rect_line([0.3, 2.5], [5.7, 2.5]);
        assert_eq!(covered(&l), (1..=5).map(|x| (x, 2)).collect::<Vec<_>>());
        // Ends on sample centres: the start cap (inward normal +x) is a left edge, the end not.
        let l = rect_line([1.0, 0.0], [4.0, 0.0]);
        assert_eq!(covered(&l), vec![(1, 0), (2, 0), (3, 0)]);
        // The tie rule is geometric: reversed, the left cap is still the one included.
        let l = rect_line([4.0, 0.0], [1.0, 0.0]);
        assert_eq!(covered(&l), vec![(1, 0), (2, 0), (3, 0)]);
    }

    #[test]
    fn diagonal_line_covers_within_half_a_sample() {
        let (a, b) = ([0.1f32, 0.2f32], [9.7f32, 6.1f32]);
        let l = rect_line(a, b);
        let d = [b[0] - a[0], b[1] - a[1]];
        let len = (d[0] * d[0] + d[1] * d[1]).sqrt();
        let mut n = 0;
        for y in -2..12 {
            for x in -2..12 {
                let (qx, qy) = (x as f32 - a[0], y as f32 - a[1]);
                let along = (qx * d[0] + qy * d[1]) / len;
                let perp = (qx * d[1] - qy * d[0]) / len;
                let inside = perp.abs() < 0.499 && along > 0.001 && along < len - 0.001;
                let outside = perp.abs() > 0.501 || along < -0.001 || along > len + 0.001;
                if inside {
                    assert!(l.covers(x, y), "{x} {y}");
                    n += 1;
                }
                if outside {
                    assert!(!l.covers(x, y), "{x} {y}");
                }
            }
        }
        // The rectangle has area ≈ len, so it holds about len samples.
        assert!((n as f32 - len).abs() < 3.0, "{n} vs {len}");
        assert_eq!(
            covered(&l).len(),
            (0..12)
                .flat_map(|y| (0..12).map(move |x| (x, y)))
                .filter(|&(x, y)| l.covers(x, y))
                .count()
        );
    }

    /// A perspective frame of a camera at the origin looking down −z, 64×64, 40°.
    fn persp_frame(near: f64) -> FrameGeom {
        let cam = geom::camera::Camera {
            position: DVec3::ZERO,
            focal_point: DVec3::new(0.0, 0.0, -1.0),
            view_angle: 40.0,
            ..geom::camera::Camera::default()
        };
        let r = geom::Rect::new(0, 0, 64, 64);
        let proj = cam.tile_projection(64, 64, r, near, 20.0);
        FrameGeom::new(cam.view_matrix(), proj, false, (64, 64), 1.0, near, 20.0).unwrap()
    }

    /// Depth and colour at each covered sample are those of the 3D point of the segment that
    /// projects to the sample's foot on the projected segment, found here by bisection.
    #[test]
    fn depth_and_colour_are_exact_along_a_perspective_line() {
        let fg = persp_frame(0.1);
        let (pa, pb) = (Vec3::new(-1.0, -0.4, -2.0), Vec3::new(1.5, 0.8, -9.0));
        let (ca, cb) = ([1.0, 0.0, 0.2], [0.0, 1.0, 0.6]);
        let l = ScreenLine::new([pa, pb], [ca, cb], &fg).unwrap();
        let (ga, gb) = (fg.to_grid(pa), fg.to_grid(pb));
        let d = [gb[0] - ga[0], gb[1] - ga[1]];
        let foot = |q: [f32; 2]| {
            ((q[0] - ga[0]) * d[0] + (q[1] - ga[1]) * d[1]) / (d[0] * d[0] + d[1] * d[1])
        };
        let mut n = 0;
        l.cover((0, 63), (0, 63), |x, y, h, rgb| {
            let t = foot([x as f32, y as f32]);
            if !(0.01..0.99).contains(&t) {
                return;
            }
            let (mut lo, mut hi) = (0.0f32, 1.0f32);
            for _ in 0..40 {
                let s = 0.5 * (lo + hi);
                if foot(fg.to_grid(pa + (pb - pa) * s)) < t {
                    lo = s;
                } else {
                    hi = s;
                }
            }
            let s = 0.5 * (lo + hi);
            let w = -(pa.z + (pb.z - pa.z) * s);
            assert!(
                (1.0 / h - w).abs() < 1e-4 * w,
                "{x} {y}: {} vs {w}",
                1.0 / h
            );
            for k in 0..3 {
                let want = ca[k] + (cb[k] - ca[k]) * s;
                assert!(
                    (rgb[k] - want).abs() < 1e-4,
                    "{x} {y} {k}: {rgb:?} vs {want}"
                );
            }
            n += 1;
        });
        assert!(n > 20, "{n}");
    }

    /// A line from behind the eye is cut at the near plane: nothing nearer than it is drawn and
    /// the colour at the cut is the colour of the segment's point there.
    #[test]
    fn near_plane_cuts_lines() {
        let near = 0.5;
        let fg = persp_frame(near);
        let (pa, pb) = (Vec3::new(0.1, 0.0, 1.0), Vec3::new(0.3, 0.2, -3.0));
        let l = ScreenLine::new([pa, pb], [[0.0; 3], [1.0; 3]], &fg).unwrap();
        // The cut: w = 0.5 at s = (0.5 + 1)/4 of the way.
        let s = 1.5 / 4.0;
        assert!((l.h[0] - 1.0 / near as f32).abs() < 1e-6);
        assert!((l.col[0][0] / l.h[0] - s).abs() < 1e-6, "{:?}", l.col[0]);
        let mut n = 0;
        l.cover((-100, 200), (-100, 200), |_, _, h, _| {
            assert!(h <= h_near_limit(&fg));
            n += 1;
        });
        assert!(n > 10, "{n}");
        let behind = [Vec3::new(0.0, 0.0, 1.0), Vec3::new(0.3, 0.0, -0.4)];
        assert!(ScreenLine::new(behind, [[1.0; 3]; 2], &fg).is_none());
    }

    #[test]
    fn degenerate_and_far_away_lines() {
        assert!(rectangle([1.0, 1.0], [1.0, 1.0]).is_none());
        assert!(rectangle([3e7, 0.0], [4e7, 1.0]).is_none());
        // A line from far outside the limit into the grid still covers its samples.
        let l = rect_line([-1e9, 0.0], [3.6, 0.0]);
        assert_eq!(
            covered(&l)
                .iter()
                .filter(|p| p.0 >= -3)
                .copied()
                .collect::<Vec<_>>(),
            vec![(-3, 0), (-2, 0), (-1, 0), (0, 0), (1, 0), (2, 0), (3, 0)]
        );
    }
}
