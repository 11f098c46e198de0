//! What a backend renders: a rank's piece, its opaque geometry, the transfer function and the
//! optical model's parameters.
//!
//! # Optical model (every backend must match it)
//!
//! Absorption plus emission (Max 1995) with premultiplied colour. Along a ray, a segment of
//! length ℓ (world units) through a tet, over which the scalar varies linearly from s_f (front)
//! to s_b (back), s(t) = s_f + (s_b − s_f)·t/ℓ, has extinction τ(s) = O(s)/u, O the opacity
//! transfer function and u = [`Scene::unit_distance`], and emits the colour map's colour c(s)
//! weighted by τ:
//!
//! ```text
//! C = ∫₀^ℓ c(s(t)) τ(s(t)) exp(−∫₀^t τ(s(t')) dt') dt      (premultiplied RGB)
//! α = 1 − exp(−∫₀^ℓ τ(s(t)) dt)
//! ```
//!
//! For a constant scalar this is C = c·α, α = 1 − exp(−τℓ). Segments compose front to back with
//! the premultiplied over operator, C = C_front + (1 − α_front)·C_back (same for α). The
//! convention 1 − (1 − O)^(ℓ/u) is **not** used. Opaque triangles are shaded with a headlight
//! (see [`shade`]), are opaque (α = 1) and end the ray: a segment that contains the surface is
//! cut short at it. Lines are opaque too, unlit (their vertex colours), one sample wide: every
//! backend, the reference included, covers the samples of a one-pixel-wide rectangle along the
//! segment (lavapipe's strict lines; `cpu_pt::lines` has the rule).

use crate::backend::{OpaqueMesh, Piece};
use crate::transfer::TransferFunction;

/// Ambient term of the opaque surfaces' shading.
pub const AMBIENT: f32 = 0.2;
/// Diffuse (Lambert) weight of the opaque surfaces' shading.
pub const DIFFUSE: f32 = 0.8;

/// Everything one frame renders except the view.
#[derive(Clone, Debug)]
pub struct Scene {
    pub piece: Piece,
    pub opaque: OpaqueMesh,
    pub tf: TransferFunction,
    /// The opacity unit distance u (world units): τ(s) = O(s)/u.
    pub unit_distance: f32,
    /// Draw the volume (false: only the opaque geometry).
    pub volume: bool,
    /// Bumped by the caller whenever piece, opaque or tf change, so a backend may cache
    /// uploads and tables keyed on it.
    pub generation: u64,
}

impl Scene {
    /// Checks the indices and sizes a backend relies on, so that backends may index without
    /// bounds failures: tets and triangles index existing points, one scalar per point, one
    /// colour per opaque point, unit distance positive and finite when the volume is drawn.
    pub fn validate(&self) -> Result<(), crate::backend::RenderError> {
        use crate::backend::RenderError::Invalid;
        let np = self.piece.points.len();
        if self.piece.scalars.len() != np {
            return Err(Invalid(format!(
                "piece has {np} points but {} scalars",
                self.piece.scalars.len()
            )));
        }
        if let Some(i) = self
            .piece
            .tets
            .iter()
            .position(|t| t.iter().any(|&v| v as usize >= np))
        {
            return Err(Invalid(format!("tet {i} indexes a point beyond {np}")));
        }
        let no = self.opaque.points.len();
        if self.opaque.colors.len() != no {
            return Err(Invalid(format!(
                "opaque mesh has {no} points but {} colours",
                self.opaque.colors.len()
            )));
        }
        if let Some(i) = self
            .opaque
            .triangles
            .iter()
            .position(|t| t.iter().any(|&v| v as usize >= no))
        {
            return Err(Invalid(format!(
                "opaque triangle {i} indexes a point beyond {no}"
            )));
        }
        if let Some(i) = self
            .opaque
            .lines
            .iter()
            .position(|t| t.iter().any(|&v| v as usize >= no))
        {
            return Err(Invalid(format!(
                "opaque line {i} indexes a point beyond {no}"
            )));
        }
        if self.volume && !(self.unit_distance > 0.0 && self.unit_distance.is_finite()) {
            return Err(Invalid(format!(
                "unit distance {} must be positive and finite",
                self.unit_distance
            )));
        }
        Ok(())
    }
}

/// Headlight shading of an opaque surface: `colour · (AMBIENT + DIFFUSE·|n·v|)` with `n` the unit
/// surface normal and `v` the unit direction from the surface to the eye (two-sided, as VTK's
/// default two-sided lighting).
pub fn shade(color: [f32; 3], normal_dot_view: f32) -> [f32; 3] {
    let k = AMBIENT + DIFFUSE * normal_dot_view.abs().min(1.0);
    color.map(|c| c * k)
}

impl Scene {
    /// The bounds of the piece's points and the opaque points together (empty if none).
    pub fn bounds(&self) -> geom::Aabb {
        let to = |p: &[f32; 3]| geom::DVec3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]));
        geom::Aabb::from_points(self.piece.points.iter().chain(&self.opaque.points).map(to))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reference::scenes::{gray_tf, unit_tet, volume_scene};

    #[test]
    fn validate_names_the_bad_item() {
        let ok = volume_scene(unit_tet(0.5), gray_tf(&[(0.0, 0.0), (1.0, 1.0)]), 1.0);
        ok.validate().unwrap();
        let mut s = ok.clone();
        s.piece.tets[0][2] = 4;
        assert!(s.validate().unwrap_err().to_string().contains("tet 0"));
        let mut s = ok.clone();
        s.piece.scalars.pop();
        assert!(s.validate().unwrap_err().to_string().contains("3 scalars"));
        let mut s = ok.clone();
        s.unit_distance = 0.0;
        assert!(s.validate().is_err());
        s.volume = false;
        s.validate().unwrap();
        let mut s = ok;
        s.opaque = crate::reference::scenes::square_at_z(0.0, [0.0; 2], [1.0; 2], [1.0; 3]);
        s.opaque.triangles[1][1] = 7;
        assert!(s
            .validate()
            .unwrap_err()
            .to_string()
            .contains("opaque triangle 1"));
        assert_eq!(shade([1.0, 0.5, 0.0], -1.0), [1.0, 0.5, 0.0]);
        assert_eq!(shade([1.0, 0.5, 0.0], 0.0), [AMBIENT, 0.5 * AMBIENT, 0.0]);
    }
}
