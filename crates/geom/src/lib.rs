//! Shared geometric vocabulary: vectors (glam), boxes, wall rectangles, planes and the camera.
//!
//! Coordinates of meshes are `f64` (see `mesh`); rendering converts to `f32`.

pub mod camera;
mod pvcc;
mod toml_error;
pub use toml_error::{line_col, one_line, toml_error_line, toml_message, ONE_LINE_MAX};

pub use glam::{DMat4, DVec3, DVec4, Mat4, Vec3, Vec4};
use serde::{Deserialize, Serialize};

/// An axis-aligned box in world space. An empty box has `min > max` on every axis.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Aabb {
    pub min: DVec3,
    pub max: DVec3,
}

impl Aabb {
    /// The empty box: extending it by a point gives that point.
    pub const EMPTY: Aabb = Aabb {
        min: DVec3::splat(f64::INFINITY),
        max: DVec3::splat(f64::NEG_INFINITY),
    };

    pub fn new(min: DVec3, max: DVec3) -> Self {
        Aabb { min, max }
    }

    pub fn is_empty(&self) -> bool {
        self.min.x > self.max.x || self.min.y > self.max.y || self.min.z > self.max.z
    }

    pub fn extend(&mut self, p: DVec3) {
        self.min = self.min.min(p);
        self.max = self.max.max(p);
    }

    pub fn union(&self, o: &Aabb) -> Aabb {
        Aabb {
            min: self.min.min(o.min),
            max: self.max.max(o.max),
        }
    }

    pub fn from_points<I: IntoIterator<Item = DVec3>>(pts: I) -> Aabb {
        let mut b = Aabb::EMPTY;
        for p in pts {
            b.extend(p);
        }
        b
    }

    pub fn size(&self) -> DVec3 {
        if self.is_empty() {
            DVec3::ZERO
        } else {
            self.max - self.min
        }
    }

    pub fn center(&self) -> DVec3 {
        (self.min + self.max) * 0.5
    }

    /// Length of the diagonal (0 for an empty box).
    pub fn diagonal(&self) -> f64 {
        self.size().length()
    }

    pub fn contains(&self, p: DVec3, tol: f64) -> bool {
        p.cmpge(self.min - DVec3::splat(tol)).all() && p.cmple(self.max + DVec3::splat(tol)).all()
    }

    /// The eight corners, in binary order (bit 0 = x max, bit 1 = y max, bit 2 = z max).
    pub fn corners(&self) -> [DVec3; 8] {
        let mut c = [DVec3::ZERO; 8];
        for (i, ci) in c.iter_mut().enumerate() {
            *ci = DVec3::new(
                if i & 1 == 0 { self.min.x } else { self.max.x },
                if i & 2 == 0 { self.min.y } else { self.max.y },
                if i & 4 == 0 { self.min.z } else { self.max.z },
            );
        }
        c
    }

    /// Index (0, 1, 2) of the longest axis.
    pub fn longest_axis(&self) -> usize {
        let s = self.size();
        if s.x >= s.y && s.x >= s.z {
            0
        } else if s.y >= s.z {
            1
        } else {
            2
        }
    }
}

/// A rectangle of whole pixels in wall coordinates: origin top left, y down.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
pub struct Rect {
    pub x: i64,
    pub y: i64,
    pub w: i64,
    pub h: i64,
}

impl Rect {
    pub const fn new(x: i64, y: i64, w: i64, h: i64) -> Self {
        Rect { x, y, w, h }
    }
    pub fn is_empty(&self) -> bool {
        self.w <= 0 || self.h <= 0
    }
    pub fn area(&self) -> i64 {
        if self.is_empty() {
            0
        } else {
            self.w * self.h
        }
    }
    pub fn right(&self) -> i64 {
        self.x + self.w
    }
    pub fn bottom(&self) -> i64 {
        self.y + self.h
    }
    /// The overlap of two rectangles, or `None` if they share no pixel.
    pub fn intersect(&self, o: &Rect) -> Option<Rect> {
        let x0 = self.x.max(o.x);
        let y0 = self.y.max(o.y);
        let x1 = self.right().min(o.right());
        let y1 = self.bottom().min(o.bottom());
        (x1 > x0 && y1 > y0).then(|| Rect::new(x0, y0, x1 - x0, y1 - y0))
    }
    /// The smallest rectangle holding both (an empty one is ignored).
    pub fn union(&self, o: &Rect) -> Rect {
        if self.is_empty() {
            return *o;
        }
        if o.is_empty() {
            return *self;
        }
        let x0 = self.x.min(o.x);
        let y0 = self.y.min(o.y);
        Rect::new(
            x0,
            y0,
            self.right().max(o.right()) - x0,
            self.bottom().max(o.bottom()) - y0,
        )
    }
    pub fn contains_rect(&self, o: &Rect) -> bool {
        o.x >= self.x && o.y >= self.y && o.right() <= self.right() && o.bottom() <= self.bottom()
    }
}

/// An oriented plane `n·p = d`; the positive side is `n·p > d`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Plane {
    pub normal: DVec3,
    pub d: f64,
}

impl Plane {
    /// The axis-aligned plane `p[axis] = value`.
    pub fn axis(axis: usize, value: f64) -> Self {
        let mut n = DVec3::ZERO;
        n[axis] = 1.0;
        Plane {
            normal: n,
            d: value,
        }
    }
    /// Signed distance (scaled by |n|) of `p` from the plane.
    pub fn eval(&self, p: DVec3) -> f64 {
        self.normal.dot(p) - self.d
    }
}

/// The squared length of the longest of a tet's six edges: the scale that degenerate-tet tests
/// (`tessera info`, the reference, cpu-ray) measure a volume against.
pub fn longest_edge_squared(p: &[DVec3; 4]) -> f64 {
    let mut l2: f64 = 0.0;
    for a in 0..4 {
        for b in a + 1..4 {
            l2 = l2.max(p[a].distance_squared(p[b]));
        }
    }
    l2
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rect_intersect_and_union() {
        let a = Rect::new(0, 0, 10, 10);
        let b = Rect::new(5, 5, 10, 10);
        assert_eq!(a.intersect(&b), Some(Rect::new(5, 5, 5, 5)));
        assert_eq!(a.union(&b), Rect::new(0, 0, 15, 15));
        assert_eq!(a.intersect(&Rect::new(10, 0, 5, 5)), None);
    }

    #[test]
    fn aabb_basics() {
        let b = Aabb::from_points([DVec3::new(0.0, 1.0, 2.0), DVec3::new(3.0, -1.0, 2.5)]);
        assert_eq!(b.longest_axis(), 0);
        assert!(b.contains(DVec3::new(1.0, 0.0, 2.2), 0.0));
        assert!(Aabb::EMPTY.is_empty());
        assert_eq!(b.corners()[7], DVec3::new(3.0, 1.0, 2.5));
    }
}
