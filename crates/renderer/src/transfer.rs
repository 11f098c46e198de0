//! Transfer functions with ParaView's semantics: a colour map and a piecewise opacity function,
//! each made of nodes (x, value, midpoint, sharpness); presets; TOML and ParaView JSON loading;
//! the baked table the backends sample; ParaView's default opacity unit distance.
//!
//! Evaluation outside the nodes' range clamps to the end nodes (ParaView's Clamping on). Each
//! segment uses its *left* node's midpoint and sharpness (see [`segment`]).

pub mod load;
pub mod save;
pub mod segment;
pub mod space;

pub use space::ColorSpace;

use segment::Blend;
use serde::{Deserialize, Serialize};

/// A colour node: position, RGB in 0..1, and the shape of the segment to its right.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ColorNode {
    pub x: f64,
    pub rgb: [f64; 3],
    pub midpoint: f64,
    pub sharpness: f64,
}

/// An opacity node: position, opacity in 0..1, and the shape of the segment to its right.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct OpacityNode {
    pub x: f64,
    pub y: f64,
    pub midpoint: f64,
    pub sharpness: f64,
}

/// ParaView's colour transfer function (vtkColorTransferFunction): nodes sorted by x.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ColorMap {
    pub space: ColorSpace,
    pub nodes: Vec<ColorNode>,
}

/// ParaView's scalar opacity function (vtkPiecewiseFunction): nodes sorted by x.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PiecewiseFunction {
    pub nodes: Vec<OpacityNode>,
}

/// Errors from building, loading or looking up a transfer function.
#[derive(Debug, thiserror::Error)]
pub enum TransferError {
    #[error("unknown preset {name:?}; known: {known}")]
    UnknownPreset { name: String, known: String },
    #[error("{origin}: {msg}")]
    Parse { origin: String, msg: String },
    #[error("transfer function: {0}")]
    Invalid(String),
}

/// Finds the segment holding `x` among nodes sorted by `key`: `Ok(i)` for a node to take as is
/// (outside the range, exactly on a node, or NaN), `Err((i, t))` for the segment from node i to
/// i + 1 at parameter t.
fn locate<T>(nodes: &[T], key: impl Fn(&T) -> f64, x: f64) -> Result<usize, (usize, f64)> {
    let n = nodes.len();
    if n <= 1 || x.is_nan() || x <= key(&nodes[0]) {
        return Ok(0);
    }
    if x >= key(&nodes[n - 1]) {
        return Ok(n - 1);
    }
    // first index with x_i > x; the segment is (i − 1, i)
    let i = nodes.partition_point(|p| key(p) <= x);
    let (x1, x2) = (key(&nodes[i - 1]), key(&nodes[i]));
    if x2 <= x1 {
        return Ok(i);
    }
    if x == x1 {
        return Ok(i - 1);
    }
    Err((i - 1, (x - x1) / (x2 - x1)))
}

/// Checks nodes given as (x, midpoint, sharpness, values): at least one; finite x,
/// non-decreasing; midpoint, sharpness and every value (named `values`) in 0..1.
fn check_nodes<'a>(
    what: &str,
    values: &str,
    nodes: impl ExactSizeIterator<Item = (f64, f64, f64, &'a [f64])>,
) -> Result<(), TransferError> {
    if nodes.len() == 0 {
        return Err(TransferError::Invalid(format!("{what} has no nodes")));
    }
    let bad =
        |i: usize, msg: String| Err(TransferError::Invalid(format!("{what} node {i}: {msg}")));
    let mut prev = f64::NEG_INFINITY;
    for (i, (x, m, s, v)) in nodes.enumerate() {
        if !x.is_finite() {
            return bad(i, "x is not finite".into());
        }
        if x < prev {
            return bad(
                i,
                format!("x = {x} is less than the previous node's {prev}"),
            );
        }
        prev = x;
        if !(0.0..=1.0).contains(&m) || !(0.0..=1.0).contains(&s) {
            return bad(
                i,
                format!("midpoint {m} and sharpness {s} must lie in 0..1"),
            );
        }
        if v.iter().any(|c| !(0.0..=1.0).contains(c)) {
            return bad(i, format!("{values} = {v:?} not in 0..1"));
        }
    }
    Ok(())
}

impl ColorMap {
    /// A map from `(x, rgb)` points with ParaView's default midpoint 0.5 and sharpness 0.
    pub fn from_points(space: ColorSpace, points: &[(f64, [f64; 3])]) -> ColorMap {
        ColorMap {
            space,
            nodes: points
                .iter()
                .map(|&(x, rgb)| ColorNode {
                    x,
                    rgb,
                    midpoint: 0.5,
                    sharpness: 0.0,
                })
                .collect(),
        }
    }

    /// Checks: at least one node, finite x non-decreasing, colours and shapes in 0..1.
    pub fn validate(&self) -> Result<(), TransferError> {
        let nodes = self.nodes.iter();
        check_nodes(
            "colour map",
            "rgb",
            nodes.map(|n| (n.x, n.midpoint, n.sharpness, &n.rgb[..])),
        )
    }

    /// The colour at scalar `x` (black for a map without nodes).
    pub fn at(&self, x: f64) -> [f64; 3] {
        if self.nodes.is_empty() {
            return [0.0; 3];
        }
        match locate(&self.nodes, |n| n.x, x) {
            Ok(i) => self.nodes[i].rgb,
            Err((i, t)) => {
                let (a, b) = (&self.nodes[i], &self.nodes[i + 1]);
                let c = self.blend(blend_of(t, a.midpoint, a.sharpness), a.rgb, b.rgb);
                c.map(|v| v.clamp(0.0, 1.0))
            }
        }
    }

    fn blend(&self, b: Blend, c1: [f64; 3], c2: [f64; 3]) -> [f64; 3] {
        match b {
            Blend::Step(right) => {
                if right {
                    c2
                } else {
                    c1
                }
            }
            Blend::Linear(s) => space::interpolate(self.space, c1, c2, s),
            Blend::Hermite(s, sharp) => {
                let per_channel = |a: [f64; 3], b: [f64; 3]| {
                    [0, 1, 2].map(|j| segment::hermite(a[j], b[j], s, sharp))
                };
                match self.space {
                    ColorSpace::Rgb => per_channel(c1, c2),
                    ColorSpace::Hsv => {
                        let (mut h1, mut h2) = (space::rgb_to_hsv(c1), space::rgb_to_hsv(c2));
                        space::wrap_hues(&mut h1, &mut h2);
                        let mut h = per_channel(h1, h2);
                        if h[0] < 0.0 {
                            h[0] += 1.0;
                        }
                        space::hsv_to_rgb(h)
                    }
                    ColorSpace::Lab => {
                        space::lab_to_rgb(per_channel(space::rgb_to_lab(c1), space::rgb_to_lab(c2)))
                    }
                    // VTK does not Hermite-blend in Msh: it interpolates at the sharpened s.
                    ColorSpace::Diverging => space::diverging(c1, c2, s),
                }
            }
        }
    }
}

fn blend_of(t: f64, m: f64, s: f64) -> Blend {
    segment::blend(t, m, s)
}

impl PiecewiseFunction {
    /// A function from `(x, y)` points with midpoint 0.5 and sharpness 0.
    pub fn from_points(points: &[(f64, f64)]) -> PiecewiseFunction {
        PiecewiseFunction {
            nodes: points
                .iter()
                .map(|&(x, y)| OpacityNode {
                    x,
                    y,
                    midpoint: 0.5,
                    sharpness: 0.0,
                })
                .collect(),
        }
    }

    /// ParaView's default: a linear ramp from 0 at `lo` to 1 at `hi`.
    pub fn ramp(lo: f64, hi: f64) -> PiecewiseFunction {
        PiecewiseFunction::from_points(&[(lo, 0.0), (hi, 1.0)])
    }

    /// Checks: at least one node, finite x non-decreasing, y and shapes in 0..1.
    pub fn validate(&self) -> Result<(), TransferError> {
        let nodes = self.nodes.iter();
        check_nodes(
            "opacity",
            "y",
            nodes.map(|n| (n.x, n.midpoint, n.sharpness, std::slice::from_ref(&n.y))),
        )
    }

    /// The value at `x` (0 for a function without nodes).
    pub fn at(&self, x: f64) -> f64 {
        if self.nodes.is_empty() {
            return 0.0;
        }
        match locate(&self.nodes, |n| n.x, x) {
            Ok(i) => self.nodes[i].y,
            Err((i, t)) => {
                let (a, b) = (&self.nodes[i], &self.nodes[i + 1]);
                segment::apply(blend_of(t, a.midpoint, a.sharpness), a.y, b.y)
            }
        }
    }
}

/// A colour map and an opacity function over the same scalar.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TransferFunction {
    pub name: String,
    pub color: ColorMap,
    pub opacity: PiecewiseFunction,
}

impl Default for TransferFunction {
    /// "Cool to Warm" over 0..1 with the linear opacity ramp.
    fn default() -> Self {
        crate::presets::cool_to_warm()
    }
}

fn node_range(xs: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for x in xs {
        lo = lo.min(x);
        hi = hi.max(x);
    }
    (lo <= hi).then_some((lo, hi))
}

/// A non-degenerate version of `(min, max)`: when `max ≤ min`, max becomes the next
/// representable-ish value above min (as ParaView's vtkSMCoreUtilities::AdjustRange widens a
/// single-value range so that a colour map can span it).
pub fn adjust_range(min: f64, max: f64) -> (f64, f64) {
    if max > min {
        return (min, max);
    }
    let eps = (min.abs() * 1e-12).max(1e-12);
    (min, min + eps)
}

impl TransferFunction {
    /// A named built-in preset (see [`crate::presets`]); ParaView names, any case, or aliases.
    pub fn preset(name: &str) -> Result<TransferFunction, TransferError> {
        crate::presets::by_name(name)
    }

    /// Checks both functions.
    pub fn validate(&self) -> Result<(), TransferError> {
        self.color.validate()?;
        self.opacity.validate()
    }

    /// The scalar span of all nodes, colour and opacity together ((0, 1) without nodes): the
    /// range [`Self::bake`] samples. After [`Self::rescale`] both functions span it exactly.
    pub fn range(&self) -> (f64, f64) {
        let xs = self.color.nodes.iter().map(|n| n.x);
        node_range(xs.chain(self.opacity.nodes.iter().map(|n| n.x))).unwrap_or((0.0, 1.0))
    }

    /// Rescales to `min..max` as ParaView rescales a preset to the data range: each function's
    /// nodes are mapped linearly from that function's own node span onto `min..max` (the colour
    /// map's and the opacity's separately, as vtkSMTransferFunctionProxy does for each). A
    /// degenerate new range is widened by [`adjust_range`]; a function with a single node (or all
    /// nodes at one x) is moved to `min`.
    pub fn rescale(&mut self, min: f64, max: f64) {
        let (min, max) = adjust_range(min, max);
        let map = |xs: &mut dyn Iterator<Item = &mut f64>| {
            let xs: Vec<&mut f64> = xs.collect();
            let lo = xs.iter().map(|x| **x).fold(f64::INFINITY, f64::min);
            let hi = xs.iter().map(|x| **x).fold(f64::NEG_INFINITY, f64::max);
            for x in xs {
                *x = if hi > lo {
                    min + (*x - lo) / (hi - lo) * (max - min)
                } else {
                    min
                };
            }
        };
        map(&mut self.color.nodes.iter_mut().map(|n| &mut n.x));
        map(&mut self.opacity.nodes.iter_mut().map(|n| &mut n.x));
    }

    /// The colour (RGB 0..1) at scalar `s`.
    pub fn color_at(&self, s: f64) -> [f64; 3] {
        self.color.at(s)
    }

    /// The opacity (0..1) at scalar `s`.
    pub fn opacity_at(&self, s: f64) -> f64 {
        self.opacity.at(s)
    }

    /// `n` samples (r, g, b, opacity) at scalars evenly spaced over [`Self::range`], first and
    /// last on the range's ends: sample i is at lo + (hi − lo)·i/(n − 1). Backends sample this
    /// table (linearly between entries); one sample gives the value at lo.
    pub fn bake(&self, n: usize) -> Vec<[f32; 4]> {
        let (lo, hi) = self.range();
        (0..n)
            .map(|i| {
                let x = if n > 1 {
                    lo + (hi - lo) * i as f64 / (n - 1) as f64
                } else {
                    lo
                };
                let c = self.color_at(x);
                [
                    c[0] as f32,
                    c[1] as f32,
                    c[2] as f32,
                    self.opacity_at(x) as f32,
                ]
            })
            .collect()
    }
}

/// ParaView's default opacity unit distance: the bounds' diagonal divided by the cube root of
/// the input data set's cell count over all ranks (before tetrahedralization and clipping).
/// Returns 1 when either is not positive.
pub fn default_unit_distance(bounds_diagonal: f64, total_input_cells: u64) -> f64 {
    if total_input_cells == 0
        || bounds_diagonal.is_nan()
        || bounds_diagonal <= 0.0
        || bounds_diagonal.is_infinite()
    {
        return 1.0;
    }
    bounds_diagonal / (total_input_cells as f64).cbrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn opacity_midpoint_and_sharpness_by_hand() {
        let f = PiecewiseFunction {
            nodes: vec![
                OpacityNode {
                    x: 10.0,
                    y: 0.2,
                    midpoint: 0.25,
                    sharpness: 0.0,
                },
                OpacityNode {
                    x: 20.0,
                    y: 0.6,
                    midpoint: 0.5,
                    sharpness: 0.5,
                },
                OpacityNode {
                    x: 30.0,
                    y: 1.0,
                    midpoint: 0.5,
                    sharpness: 0.0,
                },
            ],
        };
        // first segment: t = 0.125 → s = 0.25 → 0.2 + 0.4·0.25
        assert!((f.at(11.25) - 0.3).abs() < 1e-12);
        // t = 0.25 = m → s = ½ → 0.4
        assert!((f.at(12.5) - 0.4).abs() < 1e-12);
        // second segment uses the left node's σ = 0.5: t = 0.25 → s = 1/128, Hermite
        let s: f64 = 1.0 / 128.0;
        let (h2, h34) = (
            3.0 * s * s - 2.0 * s.powi(3),
            2.0 * s.powi(3) - 3.0 * s * s + s,
        );
        let expect = 0.6 * (1.0 - h2) + 1.0 * h2 + h34 * 0.5 * 0.4;
        assert!((f.at(22.5) - expect).abs() < 1e-12);
        // clamped outside
        assert_eq!(f.at(-5.0), 0.2);
        assert_eq!(f.at(99.0), 1.0);
        assert_eq!(f.at(20.0), 0.6);
    }

    #[test]
    fn rescale_and_bake() {
        let mut tf = TransferFunction::preset("grayscale").unwrap();
        tf.rescale(-2.0, 6.0);
        assert_eq!(tf.range(), (-2.0, 6.0));
        let t = tf.bake(5);
        assert_eq!(t.len(), 5);
        // sample 1 at x = 0: gray 0.25, ramp 0.25
        for v in t[1] {
            assert!((v - 0.25).abs() < 1e-6, "{:?}", t[1]);
        }
        assert_eq!(t[4], [1.0, 1.0, 1.0, 1.0]);
        assert_eq!(tf.opacity_at(-2.0), 0.0);
    }

    #[test]
    fn rescale_maps_each_function_from_its_own_span() {
        let mut tf = TransferFunction::preset("jet").unwrap();
        tf.opacity = PiecewiseFunction::from_points(&[(-0.5, 0.0), (0.0, 1.0), (0.5, 0.0)]);
        tf.rescale(10.0, 20.0);
        assert_eq!(tf.range(), (10.0, 20.0));
        let xs: Vec<f64> = tf.opacity.nodes.iter().map(|n| n.x).collect();
        assert_eq!(xs, vec![10.0, 15.0, 20.0]);
        // Jet's node at −0.777778 of −1..1 goes to 10 + 10·0.222222/2
        assert!((tf.color.nodes[1].x - (10.0 + 10.0 * 0.222222 / 2.0)).abs() < 1e-9);
    }

    #[test]
    fn hsv_map_wraps() {
        let tf = TransferFunction {
            name: "t".into(),
            color: ColorMap::from_points(
                ColorSpace::Hsv,
                &[(0.0, [1.0, 0.0, 1.0]), (1.0, [1.0, 0.0, 0.0])],
            ),
            opacity: PiecewiseFunction::ramp(0.0, 1.0),
        };
        let c = tf.color_at(0.5);
        assert!((c[0] - 1.0).abs() < 1e-12 && c[1].abs() < 1e-12 && (c[2] - 0.5).abs() < 1e-12);
    }

    #[test]
    fn unit_distance() {
        assert!((default_unit_distance(3.0, 27) - 1.0).abs() < 1e-12);
        assert!((default_unit_distance(10.0, 1000) - 1.0).abs() < 1e-12);
        assert_eq!(default_unit_distance(10.0, 0), 1.0);
    }

    #[test]
    fn validation_names_the_node() {
        let f = PiecewiseFunction::from_points(&[(0.0, 0.0), (-1.0, 1.0)]);
        let e = f.validate().unwrap_err().to_string();
        assert!(e.contains("node 1"), "{e}");
        let f = PiecewiseFunction::from_points(&[(0.0, 1.5)]);
        assert!(f.validate().is_err());
    }
}
