//! Per-frame geometry: the rays of the sample grid in view space, projection of view-space
//! points onto the grid, and the "h" depth coordinate that is affine in grid coordinates.
//!
//! The sample grid: sample (i, j) is the ray through wall point ((i + ½)/s, (j + ½)/s), s the
//! resolution scale (1 = one sample per wall pixel, the pixel centre). In view space the eye is
//! at the origin looking down −z. Perspective: the ray of grid point g is w·d(g), w the view
//! depth, d(g) = d₀ + dₓ·gx + d_y·gy affine with d.z = −1, and h = 1/w. Parallel: the ray is
//! o(g) + w·(0, 0, −1) with o affine, and h = −w. On any plane h is affine in g, so faces of
//! tets and triangles become three coefficients; a larger h is nearer in both cases.

use crate::backend::RenderError;
use geom::{DMat4, DVec3, DVec4, Vec3};

/// How w (view depth along the ray) follows from h; monomorphizes the inner loops.
pub trait Proj: Copy + Send + Sync + 'static {
    /// Perspective (h = 1/w) rather than parallel (h = −w).
    const PERSP: bool;
    fn w(h: f32) -> f32;
    /// (w(a), w(b)) with one division.
    fn w2(a: f32, b: f32) -> (f32, f32);
}

/// Perspective projection: h = 1/w.
#[derive(Clone, Copy, Debug)]
pub struct Persp;
/// Parallel projection: h = −w.
#[derive(Clone, Copy, Debug)]
pub struct Ortho;

impl Proj for Persp {
    const PERSP: bool = true;
    #[inline(always)]
    fn w(h: f32) -> f32 {
        1.0 / h
    }
    #[inline(always)]
    fn w2(a: f32, b: f32) -> (f32, f32) {
        let r = 1.0 / (a * b);
        (b * r, a * r)
    }
}
impl Proj for Ortho {
    const PERSP: bool = false;
    #[inline(always)]
    fn w(h: f32) -> f32 {
        -h
    }
    #[inline(always)]
    fn w2(a: f32, b: f32) -> (f32, f32) {
        (-a, -b)
    }
}

/// The frame's camera geometry in sample-grid terms.
#[derive(Clone, Copy, Debug)]
pub struct FrameGeom {
    pub parallel: bool,
    /// World → view.
    pub view: DMat4,
    /// Ray map: d(g) (perspective) or o(g) (parallel) = r0 + rx·gx + ry·gy.
    pub r0: Vec3,
    pub rx: Vec3,
    pub ry: Vec3,
    /// Inverse of the 2×2 matrix [rx.xy ry.xy] (column-major: inv[col][row]).
    inv: [[f32; 2]; 2],
    /// View depths of the clipping planes (w, positive in front for perspective).
    pub near: f32,
    pub far: f32,
    /// Rows 2 and 3 of the projection, for window depth.
    pz: DVec4,
    pw: DVec4,
}

impl FrameGeom {
    /// `proj` maps view space to clip space with NDC x −1..1 left to right and y −1..1 top to
    /// bottom across the wall of `wall_w × wall_h` pixels, z 0..1; `scale` is the resolution
    /// scale of the sample grid; `near < far` are the clipping depths `proj` was built with.
    pub fn new(
        view: DMat4,
        proj: DMat4,
        parallel: bool,
        wall: (u32, u32),
        scale: f64,
        near: f64,
        far: f64,
    ) -> Result<FrameGeom, RenderError> {
        let bad = |what: &str| RenderError::Invalid(format!("camera: {what}"));
        if wall.0 == 0 || wall.1 == 0 {
            return Err(bad("empty wall"));
        }
        if !(near.is_finite() && far.is_finite() && far > near && (parallel || near > 0.0)) {
            return Err(bad(&format!("clipping range {near}..{far}")));
        }
        let det = proj.determinant();
        if !det.is_finite() || det == 0.0 || !view.determinant().is_finite() {
            return Err(bad("singular view or projection matrix"));
        }
        let inv_proj = proj.inverse();
        let (ww, wh) = (wall.0 as f64, wall.1 as f64);
        let unproject = |gx: f64, gy: f64, z: f64| -> DVec3 {
            let nx = 2.0 * (gx + 0.5) / (scale * ww) - 1.0;
            let ny = 2.0 * (gy + 0.5) / (scale * wh) - 1.0;
            let p = inv_proj * DVec4::new(nx, ny, z, 1.0);
            p.truncate() / p.w
        };
        let ray = |gx: f64, gy: f64| -> DVec3 {
            let a = unproject(gx, gy, 0.0);
            let b = unproject(gx, gy, 1.0);
            if parallel {
                let dir = b - a;
                a - dir * (a.z / dir.z)
            } else {
                a / -a.z
            }
        };
        let r0 = ray(0.0, 0.0);
        let rx = ray(1.0, 0.0) - r0;
        let ry = ray(0.0, 1.0) - r0;
        let (r0, rx, ry) = (r0.as_vec3(), rx.as_vec3(), ry.as_vec3());
        let m_det = rx.x * ry.y - ry.x * rx.y;
        if !(m_det.is_finite() && m_det != 0.0 && r0.is_finite()) {
            return Err(bad("degenerate projection"));
        }
        let inv = [[ry.y / m_det, -rx.y / m_det], [-ry.x / m_det, rx.x / m_det]];
        Ok(FrameGeom {
            parallel,
            view,
            r0,
            rx: Vec3::new(rx.x, rx.y, 0.0),
            ry: Vec3::new(ry.x, ry.y, 0.0),
            inv,
            near: near as f32,
            far: far as f32,
            pz: proj.row(2),
            pw: proj.row(3),
        })
    }

    /// View depth w of a view-space point.
    #[inline(always)]
    pub fn depth(&self, p: Vec3) -> f32 {
        -p.z
    }

    /// h of the view depth w.
    #[inline(always)]
    pub fn h_of_w(&self, w: f32) -> f32 {
        if self.parallel {
            -w
        } else {
            1.0 / w
        }
    }

    /// Grid position of a view-space point (for perspective, only meaningful for w > 0).
    #[inline(always)]
    pub fn to_grid(&self, p: Vec3) -> [f32; 2] {
        let (x, y) = if self.parallel {
            (p.x, p.y)
        } else {
            let iw = 1.0 / -p.z;
            (p.x * iw, p.y * iw)
        };
        let (dx, dy) = (x - self.r0.x, y - self.r0.y);
        [
            self.inv[0][0] * dx + self.inv[1][0] * dy,
            self.inv[0][1] * dx + self.inv[1][1] * dy,
        ]
    }

    /// The ray map at grid point g (d(g) or o(g)).
    #[inline(always)]
    pub fn ray_at(&self, gx: f32, gy: f32) -> Vec3 {
        self.r0 + self.rx * gx + self.ry * gy
    }

    /// Length of the ray per unit of w at grid point g.
    #[inline(always)]
    pub fn ray_len(&self, gx: f32, gy: f32) -> f32 {
        if self.parallel {
            1.0
        } else {
            self.ray_at(gx, gy).length()
        }
    }

    /// Coefficients (c₀, cₓ, c_y) of the h at which the ray of grid point g meets the plane
    /// n·p = e (view space): perspective h = (n·d(g))/e, parallel h = (e − n·o(g))/n_z. A plane
    /// through the eye (e = 0) or along the rays (n_z = 0) gets ±huge coefficients, which the
    /// entry/exit comparisons of `tet` treat as the right half-space test.
    #[inline(always)]
    pub fn plane_h(&self, n: Vec3, e: f32) -> [f32; 3] {
        if self.parallel {
            // w = (e − n·o)/(n·(0,0,−1)) = (n·o − e)/n_z; h = −w = (e − n·o)/n_z.
            let nz = if n.z == 0.0 { f32::MIN_POSITIVE } else { n.z };
            let k = 1.0 / nz;
            [
                (e - n.dot(self.r0)) * k,
                -n.dot(self.rx) * k,
                -n.dot(self.ry) * k,
            ]
        } else {
            let e = if e == 0.0 { -f32::MIN_POSITIVE } else { e };
            let k = 1.0 / e;
            [n.dot(self.r0) * k, n.dot(self.rx) * k, n.dot(self.ry) * k]
        }
    }

    /// Window depth (NDC z, 0..1) of the point at h on the ray of grid point g.
    pub fn window_depth(&self, gx: f32, gy: f32, h: f32) -> f32 {
        let r = self.ray_at(gx, gy).as_dvec3();
        let p = if self.parallel {
            DVec3::new(r.x, r.y, h as f64)
        } else {
            r / h as f64
        };
        let p4 = p.extend(1.0);
        (self.pz.dot(p4) / self.pw.dot(p4)).clamp(0.0, 1.0) as f32
    }
}

/// Frames and random numbers for the unit tests of the backend's files.
#[cfg(test)]
pub(crate) mod testing {
    use super::*;
    use geom::camera::Camera;
    use geom::Rect;

    /// The wall projection of a camera at the origin looking down −z.
    pub fn geom_of(angle: f64, wall: (u32, u32), near: f64, far: f64) -> FrameGeom {
        let cam = Camera {
            position: DVec3::ZERO,
            focal_point: DVec3::new(0.0, 0.0, -1.0),
            view_angle: angle,
            ..Camera::default()
        };
        let r = Rect::new(0, 0, wall.0.into(), wall.1.into());
        let proj = cam.tile_projection(wall.0, wall.1, r, near, far);
        FrameGeom::new(cam.view_matrix(), proj, false, wall, 1.0, near, far).unwrap()
    }

    /// Numbers in −½..½, the same sequence for the same seed (a linear congruential
    /// generator).
    pub fn uniform(seed: u64) -> impl FnMut() -> f32 {
        let mut state = seed;
        move || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 40) as f32 / (1u64 << 24) as f32 - 0.5
        }
    }
}

#[cfg(test)]
mod tests {
    use super::testing::geom_of;
    use super::*;

    #[test]
    fn rays_project_back_onto_their_grid_points() {
        let g = geom_of(30.0, (200, 100), 0.5, 10.0);
        // The centre of the wall looks straight down −z.
        let c = g.ray_at(99.5, 49.5);
        assert!((c - Vec3::new(0.0, 0.0, -1.0)).length() < 1e-5, "{c}");
        // The top row looks up (y > 0 in view space), 15° at the top edge.
        let top = g.ray_at(99.5, -0.5);
        assert!((top.y - 15f32.to_radians().tan()).abs() < 1e-5, "{top}");
        let p = g.ray_at(13.0, 71.0) * 3.0;
        let back = g.to_grid(p);
        assert!((back[0] - 13.0).abs() < 1e-3 && (back[1] - 71.0).abs() < 1e-3);
        // Window depth: near plane 0, far plane 1.
        assert!(g.window_depth(5.0, 5.0, 1.0 / 0.5).abs() < 1e-5);
        assert!((g.window_depth(5.0, 5.0, 1.0 / 10.0) - 1.0).abs() < 1e-5);
    }

    #[test]
    fn plane_h_is_inverse_depth_along_rays() {
        let g = geom_of(40.0, (64, 64), 0.1, 10.0);
        let n = Vec3::new(0.3, -0.2, 1.0);
        let e = n.dot(Vec3::new(0.0, 0.0, -4.0));
        let c = g.plane_h(n, e);
        for (x, y) in [(3.0f32, 60.0f32), (32.0, 32.0), (63.0, 1.0)] {
            let h = c[0] + c[1] * x + c[2] * y;
            let p = g.ray_at(x, y) / h;
            assert!((n.dot(p) - e).abs() < 1e-4, "{x} {y}");
        }
        let proj = DMat4::IDENTITY;
        assert!(FrameGeom::new(DMat4::IDENTITY, proj, false, (0, 64), 1.0, 0.1, 10.0).is_err());
        assert!(FrameGeom::new(DMat4::IDENTITY, proj, false, (8, 8), 1.0, 0.0, 10.0).is_err());
    }
}
