//! The camera, with ParaView/VTK conventions, and the off-axis sub-frustum of a tile.

use glam::DVec3;
use serde::{Deserialize, Serialize};

/// A camera as vtkCamera defines it. Angles in degrees.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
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
