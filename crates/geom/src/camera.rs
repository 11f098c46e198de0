//! The camera, with ParaView/VTK conventions, and the off-axis sub-frustum of a tile.
//!
//! Conventions:
//! - World space is right-handed; the eye looks from `position` towards `focal_point`.
//! - `view_angle` is the *vertical* full view angle in degrees (vtkCamera's default, with
//!   `UseHorizontalViewAngle` off); the horizontal extent follows from the wall's aspect.
//! - Projections map to **Vulkan clip space**: NDC x −1..1 left→right, y −1..1 top→bottom, z 0..1
//!   near→far. A tile is a sub-rectangle of the wall viewport (wall pixels, origin top left, y
//!   down), and [`Camera::tile_projection`] of the full wall rect is the whole-wall projection,
//!   so rendering tile by tile and stitching equals rendering the wall at once.
//! - Camera motions ([`Camera::azimuth`], [`Camera::elevation`], [`Camera::roll`],
//!   [`Camera::dolly`], [`Camera::zoom`]) do exactly what vtkCamera's methods of the same name
//!   do. Like vtkCamera (and unlike ParaView's mouse interactor), `elevation` does not
//!   orthogonalize the stored view up; [`Camera::view_matrix`] orthogonalizes it when it builds
//!   the look-at frame, so the rendered image is the same either way. Call
//!   [`Camera::orthogonalize_view_up`] to do what the interactor does.

use crate::{Aabb, Rect};
use glam::{DMat3, DMat4, DVec3, DVec4};
use serde::{Deserialize, Serialize};

/// A camera as vtkCamera defines it. Angles in degrees.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Camera {
    pub position: DVec3,
    pub focal_point: DVec3,
    pub view_up: DVec3,
    /// Vertical view angle in degrees (vtkCamera's default 30).
    pub view_angle: f64,
    pub parallel: bool,
    /// Half the height of the view in world units, for parallel projection.
    pub parallel_scale: f64,
}

impl Default for Camera {
    fn default() -> Self {
        Camera {
            position: DVec3::new(0.0, 0.0, 1.0),
            focal_point: DVec3::ZERO,
            view_up: DVec3::Y,
            view_angle: 30.0,
            parallel: false,
            parallel_scale: 1.0,
        }
    }
}

/// Errors from loading or validating a camera.
#[derive(Debug, thiserror::Error)]
pub enum CameraError {
    #[error("camera TOML: {0}")]
    Toml(String),
    #[error("ParaView camera (.pvcc): {0}")]
    Pvcc(String),
    #[error("camera: {0}")]
    Invalid(String),
}

/// vtkRenderer's `ClippingRangeExpansion` default: the clipping range is widened by this
/// fraction of its length on each side.
pub const CLIPPING_RANGE_EXPANSION: f64 = 0.5;
/// vtkRenderer's `NearClippingPlaneTolerance` for a depth buffer of more than 16 bits: near is at
/// least this fraction of far.
pub const NEAR_CLIPPING_PLANE_TOLERANCE: f64 = 0.001;

/// Rotation by `deg` degrees about `axis` (right-handed), as vtkTransform::RotateWXYZ.
fn rotation(deg: f64, axis: DVec3) -> DMat3 {
    let len = axis.length();
    if len == 0.0 || !len.is_finite() {
        return DMat3::IDENTITY;
    }
    DMat3::from_axis_angle(axis / len, deg.to_radians())
}

impl Camera {
    /// Distance from position to focal point.
    pub fn distance(&self) -> f64 {
        (self.focal_point - self.position).length()
    }

    /// Unit direction of projection (from position towards the focal point).
    pub fn direction(&self) -> DVec3 {
        (self.focal_point - self.position).normalize_or_zero()
    }

    /// Checks that the camera can produce a view: finite values, position ≠ focal point, view
    /// up not parallel to the direction of projection, 0 < view angle < 180, parallel scale > 0.
    pub fn validate(&self) -> Result<(), CameraError> {
        let finite = self.position.is_finite()
            && self.focal_point.is_finite()
            && self.view_up.is_finite()
            && self.view_angle.is_finite()
            && self.parallel_scale.is_finite();
        if !finite {
            return Err(CameraError::Invalid("non-finite value".into()));
        }
        if self.distance() <= 0.0 {
            return Err(CameraError::Invalid("position equals focal_point".into()));
        }
        if self.view_up.cross(self.direction()).length() <= 1e-12 * self.view_up.length()
            || self.view_up.length() == 0.0
        {
            return Err(CameraError::Invalid(
                "view_up is zero or parallel to the view direction".into(),
            ));
        }
        if !(self.view_angle > 0.0 && self.view_angle < 180.0) {
            return Err(CameraError::Invalid(format!(
                "view_angle {} not in (0, 180)",
                self.view_angle
            )));
        }
        if self.parallel_scale <= 0.0 {
            return Err(CameraError::Invalid(format!(
                "parallel_scale {} must be positive",
                self.parallel_scale
            )));
        }
        Ok(())
    }

    /// Parses a camera from TOML: keys `position`, `focal_point`, `view_up` (arrays of three
    /// numbers), `view_angle` (degrees), `parallel` (bool), `parallel_scale`; missing keys take
    /// [`Camera::default`]'s values; unknown keys are errors. The result is validated.
    pub fn from_toml(text: &str) -> Result<Camera, CameraError> {
        let cam: Camera = toml::from_str(text)
            .map_err(|e| CameraError::Toml(crate::toml_error_line(text, &e)))?;
        cam.validate()?;
        Ok(cam)
    }

    /// The camera as TOML in the format [`Camera::from_toml`] reads.
    pub fn to_toml(&self) -> String {
        // Camera has only numbers, arrays and a bool: serialization cannot fail
        toml::to_string(self).unwrap_or_default()
    }

    /// Frames `bounds` exactly as vtkRenderer::ResetCamera does: keeps the view direction and view
    /// up, resets the view angle to 30°, puts the focal point at the centre, and sets the
    /// distance so that the bounding sphere (radius = half the diagonal; 0.5 for a single point)
    /// fits the view: `distance = radius / sin(angle/2)`, where for a window taller than wide
    /// (`aspect` = width/height < 1) the angle is the horizontal one,
    /// `2·atan(tan(angle/2)·aspect)`, and the parallel scale `radius / aspect`. If view up is
    /// (nearly) parallel to the view direction it is replaced by (−up.z, up.x, up.y) as VTK
    /// does. An empty box leaves the camera unchanged.
    pub fn reset(&mut self, bounds: &Aabb, aspect: f64) {
        if bounds.is_empty() || !bounds.min.is_finite() || !bounds.max.is_finite() {
            return;
        }
        self.view_angle = 30.0;
        let w = bounds.size();
        let r2 = w.length_squared();
        let radius = if r2 == 0.0 { 1.0 } else { r2 }.sqrt() * 0.5;
        let mut angle = self.view_angle.to_radians();
        let mut parallel_scale = radius;
        let aspect = if aspect.is_finite() && aspect > 0.0 {
            aspect
        } else {
            1.0
        };
        if aspect < 1.0 {
            angle = 2.0 * ((angle * 0.5).tan() * aspect).atan();
            parallel_scale /= aspect;
        }
        let distance = radius / (angle * 0.5).sin();
        let mut vn = -self.direction();
        if vn == DVec3::ZERO {
            vn = DVec3::Z;
        }
        let up = self.view_up.normalize_or_zero();
        if up.dot(vn).abs() > 0.999 || up == DVec3::ZERO {
            let u = if up == DVec3::ZERO { DVec3::Y } else { up };
            self.view_up = DVec3::new(-u.z, u.x, u.y);
        }
        let center = bounds.center();
        self.focal_point = center;
        self.position = center + distance * vn;
        self.parallel_scale = parallel_scale;
    }

    /// vtkCamera::Azimuth: rotates the position about the view up vector centred at the focal
    /// point.
    pub fn azimuth(&mut self, deg: f64) {
        let r = rotation(deg, self.view_up);
        self.position = self.focal_point + r * (self.position - self.focal_point);
    }

    /// vtkCamera::Elevation: rotates the position about the negated camera-right axis (the cross
    /// of view up and the view plane normal) centred at the focal point; positive angles move the
    /// camera up. View up is kept as stored (VTK's behaviour).
    pub fn elevation(&mut self, deg: f64) {
        let right = self.direction().cross(self.view_up).normalize_or_zero();
        let r = rotation(deg, -right);
        self.position = self.focal_point + r * (self.position - self.focal_point);
    }

    /// vtkCamera::Roll: rotates view up about the direction of projection.
    pub fn roll(&mut self, deg: f64) {
        self.view_up = rotation(deg, self.direction()) * self.view_up;
    }

    /// vtkCamera::Dolly: divides the distance to the focal point by `factor` (ignored if ≤ 0).
    pub fn dolly(&mut self, factor: f64) {
        if !(factor > 0.0 && factor.is_finite()) {
            return;
        }
        let d = self.distance() / factor;
        self.position = self.focal_point - d * self.direction();
    }

    /// vtkCamera::Zoom: divides the view angle (perspective; clamped to VTK's 1e-8..179) or the
    /// parallel scale by `factor` (ignored if ≤ 0).
    pub fn zoom(&mut self, factor: f64) {
        if !(factor > 0.0 && factor.is_finite()) {
            return;
        }
        if self.parallel {
            self.parallel_scale /= factor;
        } else {
            self.view_angle = (self.view_angle / factor).clamp(1e-8, 179.0);
        }
    }

    /// vtkCamera::OrthogonalizeViewUp: makes view up perpendicular to the view direction.
    pub fn orthogonalize_view_up(&mut self) {
        let (_, up, _) = self.frame();
        self.view_up = up;
    }

    /// The orthonormal camera frame (right, up, back), back = −direction.
    pub fn frame(&self) -> (DVec3, DVec3, DVec3) {
        let back = -self.direction();
        let right = self.view_up.cross(back).normalize_or_zero();
        let up = back.cross(right);
        (right, up, back)
    }

    /// Right-handed look-at: world → eye, the eye at the origin looking down −z, y up.
    pub fn view_matrix(&self) -> DMat4 {
        let (r, u, b) = self.frame();
        let p = self.position;
        DMat4::from_cols(
            DVec4::new(r.x, u.x, b.x, 0.0),
            DVec4::new(r.y, u.y, b.y, 0.0),
            DVec4::new(r.z, u.z, b.z, 0.0),
            DVec4::new(-r.dot(p), -u.dot(p), -b.dot(p), 1.0),
        )
    }

    /// Near and far distances along the view direction that hold `bounds`, as
    /// vtkRenderer::ResetCameraClippingRange computes them (minimum gap, breathing room of
    /// [`CLIPPING_RANGE_EXPANSION`], near ≥ [`NEAR_CLIPPING_PLANE_TOLERANCE`]·far). An empty box
    /// gives a range around the focal point.
    pub fn clipping_range(&self, bounds: &Aabb) -> (f64, f64) {
        let vn = self.direction();
        let corners = if bounds.is_empty() {
            [self.focal_point; 8]
        } else {
            bounds.corners()
        };
        let mut near = f64::INFINITY;
        let mut far = 1e-18_f64;
        for c in corners {
            let d = vn.dot(c - self.position);
            near = near.min(d);
            far = far.max(d);
        }
        let min_gap = if self.parallel {
            0.2 * self.parallel_scale
        } else {
            0.2 * (self.view_angle.to_radians() / 2.0).tan() * far
        };
        if far - near < min_gap {
            let g = min_gap - far + near;
            far += g / 2.0;
            near -= g / 2.0;
        }
        if near < 0.0 {
            near = 0.0;
        }
        let len = far - near;
        near = 0.99 * near - len * CLIPPING_RANGE_EXPANSION;
        far = 1.01 * far + len * CLIPPING_RANGE_EXPANSION;
        if near >= far {
            near = 0.01 * far;
        }
        if near < NEAR_CLIPPING_PLANE_TOLERANCE * far {
            near = NEAR_CLIPPING_PLANE_TOLERANCE * far;
        }
        (near, far)
    }

    /// Half extents (right, top) of the whole wall's view window: at unit distance from the eye
    /// for perspective, in world units for parallel projection.
    fn half_extents(&self, wall_w: u32, wall_h: u32) -> (f64, f64) {
        let aspect = f64::from(wall_w.max(1)) / f64::from(wall_h.max(1));
        let top = if self.parallel {
            self.parallel_scale
        } else {
            (self.view_angle.to_radians() * 0.5).tan()
        };
        (top * aspect, top)
    }

    /// The window (left, right, bottom, top) of `tile` inside the wall, in the units of
    /// [`Self::half_extents`].
    fn tile_window(&self, wall_w: u32, wall_h: u32, tile: Rect) -> (f64, f64, f64, f64) {
        let (hr, ht) = self.half_extents(wall_w, wall_h);
        let ww = f64::from(wall_w.max(1));
        let wh = f64::from(wall_h.max(1));
        let l = -hr + 2.0 * hr * tile.x as f64 / ww;
        let r = -hr + 2.0 * hr * tile.right() as f64 / ww;
        let t = ht - 2.0 * ht * tile.y as f64 / wh;
        let b = ht - 2.0 * ht * tile.bottom() as f64 / wh;
        (l, r, b, t)
    }

    /// The off-axis projection (eye → Vulkan clip space) of `tile`, a rectangle of the wall
    /// viewport of `wall_w × wall_h` pixels: NDC x −1..1 spans the tile left→right, y −1..1
    /// top→bottom, z 0..1 near→far. Compose with [`Self::view_matrix`].
    pub fn tile_projection(
        &self,
        wall_w: u32,
        wall_h: u32,
        tile: Rect,
        near: f64,
        far: f64,
    ) -> DMat4 {
        let (l, r, b, t) = self.tile_window(wall_w, wall_h, tile);
        let (w, h) = (
            (r - l).max(f64::MIN_POSITIVE),
            (t - b).max(f64::MIN_POSITIVE),
        );
        let depth = (far - near).max(f64::MIN_POSITIVE);
        if self.parallel {
            DMat4::from_cols(
                DVec4::new(2.0 / w, 0.0, 0.0, 0.0),
                DVec4::new(0.0, -2.0 / h, 0.0, 0.0),
                DVec4::new(0.0, 0.0, -1.0 / depth, 0.0),
                DVec4::new(-(r + l) / w, (t + b) / h, -near / depth, 1.0),
            )
        } else {
            // The window above is at unit distance; the near-plane window is `near` times it,
            // so 2n/(r_n − l_n) = 2/(r − l) and (r_n + l_n)/(r_n − l_n) = (r + l)/(r − l).
            DMat4::from_cols(
                DVec4::new(2.0 / w, 0.0, 0.0, 0.0),
                DVec4::new(0.0, -2.0 / h, 0.0, 0.0),
                DVec4::new((r + l) / w, -(t + b) / h, -far / depth, -1.0),
                DVec4::new(0.0, 0.0, -far * near / depth, 0.0),
            )
        }
    }

    /// The ray through wall pixel coordinates (`wx`, `wy`) (continuous: the centre of pixel
    /// (i, j) is (i + 0.5, j + 0.5)): its origin and unit direction in world space. For
    /// perspective the origin is the eye; for parallel projection it lies on the plane through
    /// the eye perpendicular to the view direction.
    pub fn wall_ray(&self, wall_w: u32, wall_h: u32, wx: f64, wy: f64) -> (DVec3, DVec3) {
        let (hr, ht) = self.half_extents(wall_w, wall_h);
        let u = -hr + 2.0 * hr * wx / f64::from(wall_w.max(1));
        let v = ht - 2.0 * ht * wy / f64::from(wall_h.max(1));
        let (right, up, back) = self.frame();
        if self.parallel {
            (self.position + u * right + v * up, -back)
        } else {
            (self.position, (u * right + v * up - back).normalize())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: DVec3, b: DVec3, tol: f64) -> bool {
        (a - b).abs().max_element() <= tol
    }

    fn project(m: DMat4, p: DVec3) -> DVec3 {
        let c = m * p.extend(1.0);
        c.truncate() / c.w
    }

    #[test]
    fn reset_frames_unit_cube_like_vtk() {
        let b = Aabb::new(DVec3::ZERO, DVec3::new(2.0, 2.0, 2.0));
        let mut c = Camera::default();
        c.reset(&b, 1.0);
        // radius = sqrt(12)/2 = sqrt(3); distance = sqrt(3)/sin(15°) = 6.6921...
        let d = 3f64.sqrt() / 15f64.to_radians().sin();
        assert!((d - 6.692130429902464).abs() < 1e-12);
        assert!(close(c.focal_point, DVec3::ONE, 1e-12));
        assert!(close(c.position, DVec3::new(1.0, 1.0, 1.0 + d), 1e-12));
        assert_eq!(c.view_up, DVec3::Y);
        assert!((c.parallel_scale - 3f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn reset_tall_window_uses_horizontal_angle() {
        let b = Aabb::new(DVec3::ZERO, DVec3::new(2.0, 2.0, 2.0));
        let mut c = Camera::default();
        c.reset(&b, 0.5);
        let half = (15f64.to_radians().tan() * 0.5).atan();
        let d = 3f64.sqrt() / half.sin();
        assert!((c.distance() - d).abs() < 1e-12);
        assert!((c.parallel_scale - 2.0 * 3f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn reset_keeps_direction_and_fixes_parallel_up() {
        let b = Aabb::new(DVec3::splat(-1.0), DVec3::splat(1.0));
        let mut c = Camera {
            position: DVec3::new(0.0, 5.0, 0.0),
            ..Camera::default()
        };
        c.reset(&b, 1.0);
        assert!(close(c.direction(), -DVec3::Y, 1e-12));
        // up (0,1,0) ∥ vn → (−up.z, up.x, up.y) = (0, 0, 1)
        assert_eq!(c.view_up, DVec3::Z);
    }

    #[test]
    fn azimuth_90_moves_to_plus_x() {
        let mut c = Camera {
            position: DVec3::new(1.0, 2.0, 8.0),
            focal_point: DVec3::new(1.0, 2.0, 3.0),
            ..Camera::default()
        };
        c.azimuth(90.0);
        // rotating (0,0,5) about +y by 90° gives (5,0,0)
        assert!(close(c.position, DVec3::new(6.0, 2.0, 3.0), 1e-12));
        assert_eq!(c.view_up, DVec3::Y);
    }

    #[test]
    fn elevation_roll_dolly_zoom() {
        let mut c = Camera {
            position: DVec3::new(0.0, 0.0, 4.0),
            ..Camera::default()
        };
        c.elevation(30.0);
        assert!(close(
            c.position,
            DVec3::new(0.0, 4.0 * 0.5, 4.0 * 0.75f64.sqrt()),
            1e-12
        ));
        assert_eq!(c.view_up, DVec3::Y, "VTK's Elevation keeps view up");
        let mut c = Camera {
            position: DVec3::new(0.0, 0.0, 4.0),
            ..Camera::default()
        };
        // direction of projection −z; rotating +y by 90° about −z gives +x
        c.roll(90.0);
        assert!(close(c.view_up, DVec3::X, 1e-12));
        c.dolly(2.0);
        assert!(close(c.position, DVec3::new(0.0, 0.0, 2.0), 1e-12));
        c.zoom(2.0);
        assert_eq!(c.view_angle, 15.0);
        c.parallel = true;
        c.zoom(4.0);
        assert_eq!(c.parallel_scale, 0.25);
        c.dolly(-1.0);
        assert!(close(c.position, DVec3::new(0.0, 0.0, 2.0), 1e-12));
    }

    #[test]
    fn view_matrix_is_look_at() {
        let c = Camera {
            position: DVec3::new(3.0, 0.0, 0.0),
            ..Camera::default()
        };
        let v = c.view_matrix();
        assert!(close(
            v.transform_point3(DVec3::ZERO),
            DVec3::new(0.0, 0.0, -3.0),
            1e-12
        ));
        // looking down −x with up +y: world −z is to the right... right = up × back = y × x = −z
        assert!(close(
            v.transform_point3(DVec3::new(0.0, 0.0, -1.0)),
            DVec3::new(1.0, 0.0, -3.0),
            1e-12
        ));
    }

    #[test]
    fn clipping_range_cube() {
        let b = Aabb::new(DVec3::splat(-1.0), DVec3::splat(1.0));
        let c = Camera {
            position: DVec3::new(0.0, 0.0, 10.0),
            ..Camera::default()
        };
        let (n, f) = c.clipping_range(&b);
        // raw range 9..11, gap 2 > 0.2·tan(15°)·11; n = 0.99·9 − 1, f = 1.01·11 + 1
        assert!((n - 7.91).abs() < 1e-12);
        assert!((f - 12.11).abs() < 1e-12);
        // camera inside: near clamps to the tolerance
        let c = Camera::default();
        let (n, f) = c.clipping_range(&b);
        assert!((n - NEAR_CLIPPING_PLANE_TOLERANCE * f).abs() < 1e-15);
    }

    #[test]
    fn tile_projection_maps_wall_corners() {
        let c = Camera {
            position: DVec3::new(0.0, 0.0, 5.0),
            ..Camera::default()
        };
        let (w, h) = (400u32, 200u32);
        let (n, f) = (1.0, 10.0);
        let full = Rect::new(0, 0, 400, 200);
        let pv = c.tile_projection(w, h, full, n, f) * c.view_matrix();
        let t = 15f64.to_radians().tan();
        // the top-left corner of the view at distance 5 (the focal plane): (−2·5t, 5t, 0)
        let tl = project(pv, DVec3::new(-2.0 * 5.0 * t, 5.0 * t, 0.0));
        assert!(close(tl, DVec3::new(-1.0, -1.0, tl.z), 1e-12));
        // depth of the focal plane: f(d−n)/(d(f−n)) with d = 5
        assert!((tl.z - 10.0 * 4.0 / (5.0 * 9.0)).abs() < 1e-12);
        let br = project(pv, DVec3::new(2.0 * 9.0 * t, -9.0 * t, -4.0));
        assert!(close(br, DVec3::new(1.0, 1.0, br.z), 1e-12));
        assert!(project(pv, DVec3::new(0.0, 0.0, 4.0)).z.abs() < 1e-12);
        assert!((project(pv, DVec3::new(0.0, 0.0, -5.0)).z - 1.0).abs() < 1e-12);
        // the right-bottom quarter tile: the wall centre is its top-left corner
        let tile = Rect::new(200, 100, 200, 100);
        let pt = c.tile_projection(w, h, tile, n, f) * c.view_matrix();
        let centre = project(pt, DVec3::new(0.0, 0.0, 0.0));
        assert!(close(centre, DVec3::new(-1.0, -1.0, centre.z), 1e-12));
        let p = project(pt, DVec3::new(2.0 * 5.0 * t, -5.0 * t, 0.0));
        assert!(close(p, DVec3::new(1.0, 1.0, p.z), 1e-12));
    }

    #[test]
    fn tiles_agree_with_wall_pixels() {
        for parallel in [false, true] {
            let c = Camera {
                position: DVec3::new(1.0, 2.0, 7.0),
                focal_point: DVec3::new(0.5, -0.5, 0.0),
                view_up: DVec3::new(0.1, 1.0, 0.0),
                parallel,
                parallel_scale: 2.5,
                ..Camera::default()
            };
            let (w, h) = (300u32, 170u32);
            let full = c.tile_projection(w, h, Rect::new(0, 0, 300, 170), 0.5, 20.0);
            let tile = Rect::new(120, 40, 77, 33);
            let part = c.tile_projection(w, h, tile, 0.5, 20.0);
            let p = DVec3::new(0.3, 0.1, -0.7);
            let pe = c.view_matrix().transform_point3(p);
            let a = project(full, pe);
            let b = project(part, pe);
            // wall pixel coordinates from each projection must agree
            let wx = (a.x + 1.0) * 0.5 * f64::from(w);
            let wy = (a.y + 1.0) * 0.5 * f64::from(h);
            let tx = tile.x as f64 + (b.x + 1.0) * 0.5 * tile.w as f64;
            let ty = tile.y as f64 + (b.y + 1.0) * 0.5 * tile.h as f64;
            assert!((wx - tx).abs() < 1e-9 && (wy - ty).abs() < 1e-9);
            assert!((a.z - b.z).abs() < 1e-12);
            // and the wall ray through that pixel passes through the point
            let (o, d) = c.wall_ray(w, h, wx, wy);
            let q = o + d * d.dot(p - o);
            assert!(close(q, p, 1e-9), "{parallel}: {q} vs {p}");
        }
    }

    #[test]
    fn toml_round_trip_and_errors() {
        let c = Camera::from_toml(
            "position = [1, 2, 3]\nfocal_point = [0, 0, 0]\nview_up = [0, 0, 1]\nview_angle = 45.0\n",
        )
        .unwrap();
        assert_eq!(c.position, DVec3::new(1.0, 2.0, 3.0));
        assert_eq!(c.view_up, DVec3::Z);
        assert_eq!(c.view_angle, 45.0);
        assert!(!c.parallel);
        let back = Camera::from_toml(&c.to_toml()).unwrap();
        assert_eq!(back, c);
        assert!(matches!(
            Camera::from_toml("position = [0, 0, 0]"),
            Err(CameraError::Invalid(_))
        ));
        let e = Camera::from_toml("positon = [0, 0, 1]").unwrap_err();
        assert!(e.to_string().contains("positon"), "{e}");
    }
}
