//! Contribution culling: the wall-pixel footprint of a world-space box seen by the camera,
//! handling boxes partly (or wholly) behind the eye, and its part in each tile.

use geom::camera::Camera;
use geom::{Aabb, DVec3, Rect};

/// The 12 edges of a box, as corner index pairs (corner bit 0: x, bit 1: y, bit 2: z).
const EDGES: [(usize, usize); 12] = [
    (0, 1),
    (2, 3),
    (4, 5),
    (6, 7),
    (0, 2),
    (1, 3),
    (4, 6),
    (5, 7),
    (0, 4),
    (1, 5),
    (2, 6),
    (3, 7),
];

/// The smallest pixel rectangle of the `wall_w × wall_h` wall covering the projection of the
/// part of `bounds` beyond the near plane at distance `near` (> 0) in front of the eye, cut to
/// the wall; `None` if nothing of it is visible. For perspective, corners behind the near plane
/// are replaced by the points where the box's edges cross it, so boxes around or behind the
/// eye come out right (conservative: the hull of the clipped box's vertices).
pub fn box_footprint(
    camera: &Camera,
    wall_w: u32,
    wall_h: u32,
    bounds: &Aabb,
    near: f64,
) -> Option<Rect> {
    if bounds.is_empty() || wall_w == 0 || wall_h == 0 {
        return None;
    }
    let view = camera.view_matrix();
    let corners: Vec<DVec3> = (0..8)
        .map(|i| {
            let p = DVec3::new(
                if i & 1 == 0 {
                    bounds.min.x
                } else {
                    bounds.max.x
                },
                if i & 2 == 0 {
                    bounds.min.y
                } else {
                    bounds.max.y
                },
                if i & 4 == 0 {
                    bounds.min.z
                } else {
                    bounds.max.z
                },
            );
            view.transform_point3(p)
        })
        .collect();
    let near = near.max(f64::MIN_POSITIVE);
    let mut pts: Vec<DVec3> = Vec::with_capacity(20);
    if camera.parallel {
        pts.extend(corners.iter().filter(|c| -c.z >= near));
    } else {
        pts.extend(corners.iter().filter(|c| -c.z >= near));
        for (a, b) in EDGES {
            let (pa, pb) = (corners[a], corners[b]);
            let (da, db) = (-pa.z - near, -pb.z - near);
            if (da < 0.0) != (db < 0.0) {
                pts.push(pa + (pb - pa) * (da / (da - db)));
            }
        }
    }
    if pts.is_empty() {
        return None;
    }
    let top = if camera.parallel {
        camera.parallel_scale
    } else {
        (camera.view_angle.to_radians() * 0.5).tan()
    };
    let (ww, wh) = (f64::from(wall_w), f64::from(wall_h));
    let right = top * ww / wh;
    let (mut x0, mut y0, mut x1, mut y1) = (
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    );
    for p in pts {
        let (u, v) = if camera.parallel {
            (p.x, p.y)
        } else {
            (p.x / -p.z, p.y / -p.z)
        };
        let (px, py) = (
            (u + right) / (2.0 * right) * ww,
            (top - v) / (2.0 * top) * wh,
        );
        x0 = x0.min(px);
        x1 = x1.max(px);
        y0 = y0.min(py);
        y1 = y1.max(py);
    }
    let clamp = |v: f64, hi: f64| v.clamp(0.0, hi) as i64;
    let (ix0, iy0) = (clamp(x0.floor(), ww), clamp(y0.floor(), wh));
    let (ix1, iy1) = (clamp(x1.ceil(), ww), clamp(y1.ceil(), wh));
    Rect::new(ix0, iy0, ix1 - ix0, iy1 - iy0).intersect(&Rect::new(
        0,
        0,
        i64::from(wall_w),
        i64::from(wall_h),
    ))
}

/// The part of a footprint in each tile: `(tile index, rect)` for the tiles it touches.
pub fn tiles_touched(footprint: Option<Rect>, tiles: &[crate::TileSpec]) -> Vec<(usize, Rect)> {
    let Some(f) = footprint else {
        return Vec::new();
    };
    tiles
        .iter()
        .enumerate()
        .filter_map(|(i, t)| t.rect.intersect(&f).map(|r| (i, r)))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::check::Rng;

    fn camera() -> Camera {
        Camera {
            position: DVec3::new(0.0, 0.0, 5.0),
            focal_point: DVec3::ZERO,
            ..Camera::default()
        }
    }

    /// Pixel of a world point through geom's own whole-wall projection.
    fn pixel(c: &Camera, w: u32, h: u32, p: DVec3) -> Option<(f64, f64)> {
        let m = c.tile_projection(w, h, Rect::new(0, 0, w as i64, h as i64), 0.1, 100.0)
            * c.view_matrix();
        let q = m * p.extend(1.0);
        (q.w > 0.0).then(|| {
            (
                (q.x / q.w + 1.0) * 0.5 * w as f64,
                (q.y / q.w + 1.0) * 0.5 * h as f64,
            )
        })
    }

    fn covers_samples(c: &Camera, b: &Aabb, near: f64) {
        let (w, h) = (320, 200);
        let fp = box_footprint(c, w, h, b, near);
        let mut rng = Rng::new(9);
        let view = c.view_matrix();
        for _ in 0..2000 {
            let t = DVec3::new(rng.unit() as f64, rng.unit() as f64, rng.unit() as f64);
            let p = b.min + (b.max - b.min) * t;
            if -view.transform_point3(p).z < near {
                continue;
            }
            let Some((x, y)) = pixel(c, w, h, p) else {
                continue;
            };
            if x < 0.0 || y < 0.0 || x >= w as f64 || y >= h as f64 {
                continue;
            }
            let f = fp.unwrap_or_else(|| panic!("{b:?}: visible point {p} but no footprint"));
            assert!(
                x >= f.x as f64 - 1e-6
                    && x <= f.right() as f64 + 1e-6
                    && y >= f.y as f64 - 1e-6
                    && y <= f.bottom() as f64 + 1e-6,
                "{p} at ({x},{y}) outside {f:?}"
            );
        }
    }

    #[test]
    fn box_in_front_matches_its_projection() {
        let c = camera();
        let b = Aabb::new(DVec3::new(-0.5, -0.25, -0.5), DVec3::new(0.5, 0.25, 0.5));
        let f = box_footprint(&c, 320, 200, &b, 0.1).unwrap();
        // Symmetric about the view axis: centred on the wall.
        assert_eq!(f.x + f.right(), 320);
        assert_eq!(f.y + f.bottom(), 200);
        let (x, _) = pixel(&c, 320, 200, DVec3::new(0.5, 0.0, 0.5)).unwrap();
        assert_eq!(f.right(), x.ceil() as i64);
        covers_samples(&c, &b, 0.1);
    }

    #[test]
    fn boxes_partly_or_wholly_behind_the_eye() {
        let c = camera();
        // Around the eye: visible everywhere.
        let around = Aabb::new(DVec3::new(-1.0, -1.0, 4.0), DVec3::new(1.0, 1.0, 6.0));
        assert_eq!(
            box_footprint(&c, 320, 200, &around, 0.1),
            Some(Rect::new(0, 0, 320, 200))
        );
        // Reaching from behind the eye to its right side, in front.
        let side = Aabb::new(DVec3::new(0.5, -0.2, 3.0), DVec3::new(1.5, 0.2, 8.0));
        let f = box_footprint(&c, 320, 200, &side, 0.1).unwrap();
        assert!(f.x >= 160 && f.right() == 320, "{f:?}");
        covers_samples(&c, &side, 0.1);
        // Wholly behind.
        let behind = Aabb::new(DVec3::new(-1.0, -1.0, 6.0), DVec3::new(1.0, 1.0, 9.0));
        assert_eq!(box_footprint(&c, 320, 200, &behind, 0.1), None);
        // Off to the side, in front: outside the wall.
        let off = Aabb::new(DVec3::new(50.0, 0.0, -1.0), DVec3::new(51.0, 1.0, 0.0));
        assert_eq!(box_footprint(&c, 320, 200, &off, 0.1), None);
    }

    #[test]
    fn random_boxes_are_covered() {
        let mut rng = Rng::new(4);
        for k in 0..40 {
            let mut c = camera();
            c.parallel = k % 4 == 0;
            c.parallel_scale = 2.0;
            let lo = DVec3::new(
                rng.unit() as f64 * 8.0 - 4.0,
                rng.unit() as f64 * 8.0 - 4.0,
                rng.unit() as f64 * 10.0 - 5.0,
            );
            let size = DVec3::new(
                rng.unit() as f64 * 3.0,
                rng.unit() as f64 * 3.0,
                rng.unit() as f64 * 3.0,
            );
            covers_samples(&c, &Aabb::new(lo, lo + size), 0.1);
        }
    }

    #[test]
    fn footprint_split_by_tiles() {
        let tiles: Vec<crate::TileSpec> = (0..2)
            .map(|i| crate::TileSpec {
                id: i,
                rect: Rect::new(i as i64 * 10, 0, 10, 10),
                display_rank: 0,
            })
            .collect();
        assert_eq!(
            tiles_touched(Some(Rect::new(5, 2, 10, 3)), &tiles),
            vec![(0, Rect::new(5, 2, 5, 3)), (1, Rect::new(10, 2, 5, 3))]
        );
        assert!(tiles_touched(None, &tiles).is_empty());
    }
}
