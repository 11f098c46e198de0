//! Faces that contain the rays: a tet face whose plane holds the viewing direction (parallel
//! projection) or the eye (perspective) projects to a line on the sample grid, and its h
//! (depth) along the rays is undefined. Such a face bounds the tet's silhouette as a 2-D edge
//! instead: samples on the tet's side of the line are inside, samples exactly on the line
//! belong to exactly one of the two tets that share the face.
//!
//! Both tets compute the line from the face's three projected vertices sorted the same way,
//! with the same operations, so they evaluate bit-identical edge functions; the tet on the
//! positive side owns the samples where it is zero. (Floating-point rounding is monotone, so
//! the edge function is monotone along a row and the boundary sample is found by stepping.)

use super::table::floor_i;
use super::tet::Vert;

/// Projected faces thinner than this (grid units, the height of the projected triangle over
/// its longest side) are treated as edges.
const THIN: f32 = 1e-4;

/// The line of a face that contains the rays, and which side of it the tet is on.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SilhouetteEdge {
    a: [f32; 2],
    d: [f32; 2],
    /// +1: the tet lies where the edge function is positive (and owns its zeros); −1: negative.
    side: f32,
    /// 1 / d.y (infinite for a horizontal edge): where the line crosses a row, roughly.
    inv_dy: f32,
}

impl SilhouetteEdge {
    /// The edge of the face of `v` opposite vertex `opp` when that face projects to (nearly) a
    /// line on the grid; None for an ordinary face.
    pub fn of_face(v: &[Vert; 4], opp: usize) -> Option<SilhouetteEdge> {
        let mut f = [[0.0f32; 2]; 3];
        for (slot, x) in f
            .iter_mut()
            .zip(v.iter().enumerate().filter(|(i, _)| *i != opp))
        {
            *slot = x.1.g;
        }
        // Cheap test first (most faces are far from edge-on), in any order.
        let cross = |a: [f32; 2], b: [f32; 2], c: [f32; 2]| {
            (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
        };
        let side2 = |a: [f32; 2], b: [f32; 2]| (b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2);
        let longest = side2(f[0], f[1])
            .max(side2(f[1], f[2]))
            .max(side2(f[0], f[2]));
        let area2 = cross(f[0], f[1], f[2]).abs();
        if area2.is_nan() || area2 >= 16.0 * THIN * longest.sqrt() {
            return None;
        }
        // A canonical order: the same points in the same order for both tets of the face.
        let key = |p: &[f32; 2], q: &[f32; 2]| p[0].total_cmp(&q[0]).then(p[1].total_cmp(&q[1]));
        f.sort_by(key);
        let (a, c) = (f[0], f[2]);
        let d = [c[0] - a[0], c[1] - a[1]];
        let len = (d[0] * d[0] + d[1] * d[1]).sqrt();
        if !(len > 0.0 && len.is_finite()) {
            return None;
        }
        let e = SilhouetteEdge {
            a,
            d,
            side: 1.0,
            inv_dy: 1.0 / d[1],
        };
        // Twice the projected area over the longest side (a to c: first and last in order).
        let height = e.value(f[1][0], f[1][1]).abs() / len;
        if height.is_nan() || height >= THIN {
            return None;
        }
        let s = e.value(v[opp].g[0], v[opp].g[1]);
        // The fourth vertex on the line too: the tet is seen edge-on, it covers nothing.
        let apex = s.abs() / len;
        if apex.is_nan() || apex < THIN {
            return None;
        }
        Some(SilhouetteEdge {
            side: s.signum(),
            ..e
        })
    }

    /// The edge function at grid point (x, y): the same operations for every tet.
    #[inline]
    fn value(&self, x: f32, y: f32) -> f32 {
        self.d[0] * (y - self.a[1]) - self.d[1] * (x - self.a[0])
    }

    /// Whether the sample at (x, y) is on the tet's side (zeros go to the positive side).
    #[inline]
    pub fn inside(&self, x: f32, y: f32) -> bool {
        let e = self.value(x, y) * self.side;
        e > 0.0 || (e == 0.0 && self.side > 0.0)
    }

    /// The samples of row `y` within `xs..=xe` on the tet's side, or None.
    pub fn clip_row(&self, y: f32, xs: i32, xe: i32) -> Option<(i32, i32)> {
        if xs > xe {
            return None;
        }
        let inside = |x: i32| self.inside(x as f32, y);
        // Along a row the edge function times the side changes by −d.y·side per sample: the
        // inside part is a suffix of the span where that is positive, a prefix where negative.
        let rising = -self.d[1] * self.side > 0.0;
        let falling = -self.d[1] * self.side < 0.0;
        if !rising && !falling {
            return inside(xs).then_some((xs, xe));
        }
        // The span's ends decide the common cases (all in or all out) without a search.
        let (first, last) = (inside(xs), inside(xe));
        match (rising, first, last) {
            (true, true, _) | (false, _, true) => return Some((xs, xe)),
            (true, _, false) | (false, false, _) => return None,
            _ => {}
        }
        // One end in, one out: step from where the line crosses the row (the reciprocal of
        // d.y only places the start; the steps find the exact boundary).
        let x = self.a[0] + self.d[0] * (y - self.a[1]) * self.inv_dy;
        let guess = if x.is_finite() {
            floor_i(x.clamp(xs as f32, xe as f32))
        } else {
            xs
        };
        if rising {
            // Inside from some x in xs + 1..=xe on: find the first inside sample.
            let mut k = guess.clamp(xs + 1, xe);
            while k > xs + 1 && inside(k - 1) {
                k -= 1;
            }
            while k < xe && !inside(k) {
                k += 1;
            }
            Some((k, xe))
        } else {
            // Inside up to some x in xs..xe: find the last inside sample.
            let mut k = guess.clamp(xs, xe - 1);
            while k < xe - 1 && inside(k + 1) {
                k += 1;
            }
            while k > xs && !inside(k) {
                k -= 1;
            }
            Some((xs, k))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn vert(x: f32, y: f32) -> Vert {
        Vert {
            p: [x, y, -1.0],
            g: [x, y],
            u: 0.0,
        }
    }

    /// Two tets sharing a face that projects onto the line x = y: every sample of the shared
    /// range of rows is taken by exactly one of them (the diagonal samples by one only).
    #[test]
    fn shared_edge_samples_go_to_one_tet() {
        let (a, b, c) = (vert(0.0, 0.0), vert(4.0, 4.0), vert(8.0, 8.0));
        let t1 = [a, b, c, vert(8.0, 0.0)];
        let t2 = [c, a, b, vert(0.0, 8.0)];
        let e1 = SilhouetteEdge::of_face(&t1, 3).expect("edge");
        let e2 = SilhouetteEdge::of_face(&t2, 3).expect("edge");
        for y in 0..=8 {
            let r1 = e1.clip_row(y as f32, 0, 8);
            let r2 = e2.clip_row(y as f32, 0, 8);
            for x in 0..=8 {
                let in1 = r1.is_some_and(|(s, e)| s <= x && x <= e);
                let in2 = r2.is_some_and(|(s, e)| s <= x && x <= e);
                assert!(in1 != in2, "({x},{y}) {r1:?} {r2:?}");
                assert_eq!(in1, e1.inside(x as f32, y as f32));
                // t1 is below the diagonal (x > y): it has those samples.
                if x != y {
                    assert_eq!(in1, x > y, "({x},{y})");
                }
            }
        }
        // An ordinary face is not an edge.
        assert!(SilhouetteEdge::of_face(&t1, 0).is_none());
    }

    /// On random edge-on faces, `clip_row` is exactly the samples of the span that `inside`
    /// accepts (a brute-force scan), whichever ends of the span are in.
    #[test]
    fn clipped_rows_are_the_inside_samples() {
        let mut next = super::super::frame::testing::uniform(3);
        let (mut cut, mut whole, mut none) = (0, 0, 0);
        for _ in 0..300 {
            // A face on a random line through (cx, cy), the fourth vertex off it.
            // (`next` is uniform in −½..½.)
            let (cx, cy) = (20.0 + next() * 40.0, 20.0 + next() * 40.0);
            let (dx, dy) = (next(), next());
            let p = |t: f32| vert(cx + t * dx * 30.0, cy + t * dy * 30.0);
            let apex = vert(cx + next() * 20.0, cy + next() * 20.0);
            let t = [p(-1.0), p(0.3), p(1.0), apex];
            let Some(e) = SilhouetteEdge::of_face(&t, 3) else {
                continue;
            };
            for _ in 0..20 {
                let y = (20.0 + next() * 60.0).round();
                let xs = (20.0 + next() * 60.0) as i32;
                let xe = xs + ((0.5 + next()) * 30.0) as i32;
                let inside: Vec<i32> = (xs..=xe).filter(|&x| e.inside(x as f32, y)).collect();
                let want = inside.first().zip(inside.last()).map(|(a, b)| (*a, *b));
                if let Some((a, b)) = want {
                    assert_eq!(inside.len() as i32, b - a + 1, "not one interval");
                }
                assert_eq!(e.clip_row(y, xs, xe), want, "row {y} span {xs}..={xe}");
                match want {
                    None => none += 1,
                    Some(w) if w == (xs, xe) => whole += 1,
                    Some(_) => cut += 1,
                }
            }
        }
        assert!(
            cut > 200 && whole > 200 && none > 200,
            "{cut} {whole} {none}"
        );
    }

    #[test]
    fn horizontal_and_vertical_edges() {
        // The face lies on the row y = 2; the tet is above it (smaller y).
        let t = [
            vert(0.0, 2.0),
            vert(3.0, 2.0),
            vert(6.0, 2.0),
            vert(3.0, 0.0),
        ];
        let e = SilhouetteEdge::of_face(&t, 3).expect("edge");
        assert_eq!(e.clip_row(1.0, 0, 6), Some((0, 6)));
        assert_eq!(e.clip_row(3.0, 0, 6), None);
        // The face lies on the column x = 2; the tet is to its right.
        let t = [
            vert(2.0, 0.0),
            vert(2.0, 3.0),
            vert(2.0, 6.0),
            vert(5.0, 3.0),
        ];
        let e = SilhouetteEdge::of_face(&t, 3).expect("edge");
        let r = e.clip_row(3.0, 0, 6).expect("span");
        let r_other = {
            let t2 = [
                vert(2.0, 6.0),
                vert(2.0, 0.0),
                vert(2.0, 3.0),
                vert(0.0, 3.0),
            ];
            SilhouetteEdge::of_face(&t2, 3)
                .expect("edge")
                .clip_row(3.0, 0, 6)
        };
        let r_other = r_other.expect("span");
        assert_eq!(r.0, r_other.1 + 1, "{r:?} {r_other:?}");
    }
}
