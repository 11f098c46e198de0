//! Integration of the optical model (see [`crate::scene`]) along one segment, to convergence.

use rayon::prelude::*;

/// A finely sampled transfer function: colour and extinction τ = O/u at `n` evenly spaced
/// scalars over `lo..hi`, linearly interpolated and clamped outside.
#[derive(Clone, Debug)]
pub struct FineTable {
    lo: f64,
    scale: f64,
    rgb_tau: Vec<[f64; 4]>,
    /// Sorted scalars where the transfer function may not be smooth: every node of the colour
    /// map and the opacity, and each segment's midpoint position.
    breaks: Vec<f64>,
    /// `opaque_before[i]`: how many of samples 0..i have τ > 0 (length n + 1), so that a
    /// scalar interval whose samples all have τ = 0 is skipped exactly.
    opaque_before: Vec<u32>,
}

/// Samples in the reference's table: fine enough that linear interpolation between samples is
/// below 1e-6 of error for smooth transfer functions, and a step is blurred over 1/65536 of
/// the range only.
pub const FINE_SAMPLES: usize = 65_537;

impl FineTable {
    /// Samples `tf` at [`FINE_SAMPLES`] scalars over its range, τ = opacity/`unit_distance`.
    pub fn new(tf: &crate::transfer::TransferFunction, unit_distance: f64) -> FineTable {
        let (lo, hi) = tf.range();
        let n = FINE_SAMPLES;
        let span = hi - lo;
        let rgb_tau: Vec<[f64; 4]> = (0..n)
            .into_par_iter()
            .map(|i| {
                let x = lo + span * i as f64 / (n - 1) as f64;
                let c = tf.color_at(x);
                [c[0], c[1], c[2], tf.opacity_at(x) / unit_distance]
            })
            .collect();
        let scale = if span > 0.0 {
            (n - 1) as f64 / span
        } else {
            0.0
        };
        let mut breaks = Vec::new();
        let mut add = |xs: &[(f64, f64)]| {
            for (i, &(x, m)) in xs.iter().enumerate() {
                breaks.push(x);
                if let Some(&(x2, _)) = xs.get(i + 1) {
                    breaks.push(x + m * (x2 - x));
                }
            }
        };
        add(&tf
            .color
            .nodes
            .iter()
            .map(|n| (n.x, n.midpoint))
            .collect::<Vec<_>>());
        add(&tf
            .opacity
            .nodes
            .iter()
            .map(|n| (n.x, n.midpoint))
            .collect::<Vec<_>>());
        breaks.retain(|x| x.is_finite());
        breaks.sort_by(f64::total_cmp);
        breaks.dedup();
        let mut opaque_before = Vec::with_capacity(n + 1);
        opaque_before.push(0u32);
        for (i, v) in rgb_tau.iter().enumerate() {
            // NaN opacity counts as not transparent: it is integrated (and shows) as it is
            opaque_before.push(opaque_before[i] + u32::from(v[3] != 0.0));
        }
        FineTable {
            lo,
            scale,
            rgb_tau,
            breaks,
            opaque_before,
        }
    }

    /// Whether τ is 0 for every scalar of `lo..=hi` (`lo ≤ hi`): true exactly when every
    /// sample that [`Self::at`] interpolates between over that interval has τ = 0.
    pub fn transparent(&self, lo: f64, hi: f64) -> bool {
        let last = self.rgb_tau.len() - 1;
        let index = |s: f64| {
            let f = ((s - self.lo) * self.scale).clamp(0.0, last as f64);
            if f.is_nan() {
                0.0
            } else {
                f
            }
        };
        let (a, b) = (index(lo), index(hi));
        if lo.is_nan() || hi.is_nan() {
            return false;
        }
        // at(s) blends samples floor(f) and floor(f) + 1 (the last with itself)
        let i0 = (a as usize).min(last.saturating_sub(1));
        let i1 = ((b as usize) + 1).min(last);
        self.opaque_before[i1 + 1] == self.opaque_before[i0]
    }

    /// (r, g, b, τ) at scalar `s`.
    #[inline]
    pub fn at(&self, s: f64) -> [f64; 4] {
        let last = self.rgb_tau.len() - 1;
        let f = ((s - self.lo) * self.scale).clamp(0.0, last as f64);
        // NaN scalars clamp to the first entry
        let f = if f.is_nan() { 0.0 } else { f };
        let i = (f as usize).min(last.saturating_sub(1));
        let w = f - i as f64;
        let a = self.rgb_tau[i];
        let b = self.rgb_tau[(i + 1).min(last)];
        [0, 1, 2, 3].map(|k| a[k] + (b[k] - a[k]) * w)
    }
}

/// Premultiplied colour and opacity of one segment.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct SegmentResult {
    pub rgb: [f64; 3],
    pub alpha: f64,
}

/// Convergence tolerance on every channel between successive refinements.
pub const TOLERANCE: f64 = 2e-5;
/// The most sub-steps one segment may take.
pub const MAX_STEPS: usize = 1 << 14;

/// Midpoint-rule integration with `n` equal sub-steps, each treated as constant (exact for a
/// piecewise-constant transfer function): α_k = 1 − exp(−τ_k h), C += T·c_k·α_k, T *= 1 − α_k.
fn midpoint(table: &FineTable, len: f64, s_f: f64, s_b: f64, n: usize) -> SegmentResult {
    let h = len / n as f64;
    let mut t = 1.0;
    let mut c = [0.0; 3];
    for k in 0..n {
        let s = s_f + (s_b - s_f) * (k as f64 + 0.5) / n as f64;
        let [r, g, b, tau] = table.at(s);
        let a = 1.0 - (-tau * h).exp();
        c[0] += t * r * a;
        c[1] += t * g * a;
        c[2] += t * b * a;
        t *= 1.0 - a;
    }
    SegmentResult {
        rgb: c,
        alpha: 1.0 - t,
    }
}

fn max_diff(a: &SegmentResult, b: &SegmentResult) -> f64 {
    let mut d = (a.alpha - b.alpha).abs();
    for k in 0..3 {
        d = d.max((a.rgb[k] - b.rgb[k]).abs());
    }
    d
}

/// C = ∫₀^ℓ c(s(t)) τ(s(t)) exp(−∫₀^t τ) dt and α = 1 − exp(−∫₀^ℓ τ) for s linear from `s_f` to
/// `s_b` over length `len`: exact for a constant scalar; otherwise the segment is split where
/// the scalar crosses a transfer-function node or midpoint (so that every piece is smooth and
/// no narrow peak is stepped over), each piece is integrated by the midpoint rule with the
/// number of sub-steps doubled (from 2) until two successive results agree within
/// [`TOLERANCE`] on every channel, or [`MAX_STEPS`] is reached, and the pieces are composited
/// front to back.
pub fn segment(table: &FineTable, len: f64, s_f: f64, s_b: f64) -> SegmentResult {
    if len <= 0.0 || !len.is_finite() {
        return SegmentResult::default();
    }
    if s_f == s_b {
        return midpoint(table, len, s_f, s_b, 1);
    }
    let (lo, hi) = (s_f.min(s_b), s_f.max(s_b));
    if table.transparent(lo, hi) {
        return SegmentResult::default();
    }
    let a = table.breaks.partition_point(|&x| x <= lo);
    let b = table.breaks.partition_point(|&x| x < hi);
    let inner = &table.breaks[a..b.max(a)];
    if inner.is_empty() {
        return smooth(table, len, s_f, s_b);
    }
    let mut cuts: Vec<f64> = Vec::with_capacity(inner.len() + 2);
    cuts.push(s_f);
    if s_f < s_b {
        cuts.extend_from_slice(inner);
    } else {
        cuts.extend(inner.iter().rev());
    }
    cuts.push(s_b);
    let span = s_b - s_f;
    let mut out = SegmentResult::default();
    let mut trans = 1.0;
    for w in cuts.windows(2) {
        let piece = smooth(table, len * (w[1] - w[0]) / span, w[0], w[1]);
        for (o, c) in out.rgb.iter_mut().zip(piece.rgb) {
            *o += trans * c;
        }
        trans *= 1.0 - piece.alpha;
    }
    out.alpha = 1.0 - trans;
    out
}

/// [`segment`] for a piece over which the transfer function is smooth.
fn smooth(table: &FineTable, len: f64, s_f: f64, s_b: f64) -> SegmentResult {
    if len <= 0.0 || table.transparent(s_f.min(s_b), s_f.max(s_b)) {
        return SegmentResult::default();
    }
    let mut n = 2;
    let mut prev = midpoint(table, len, s_f, s_b, n);
    loop {
        n *= 2;
        let next = midpoint(table, len, s_f, s_b, n);
        if max_diff(&prev, &next) <= TOLERANCE || n >= MAX_STEPS {
            return next;
        }
        prev = next;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::transfer::{ColorMap, ColorSpace, PiecewiseFunction, TransferFunction};

    fn tf(color: &[(f64, [f64; 3])], opacity: &[(f64, f64)]) -> TransferFunction {
        TransferFunction {
            name: "t".into(),
            color: ColorMap::from_points(ColorSpace::Rgb, color),
            opacity: PiecewiseFunction::from_points(opacity),
        }
    }

    #[test]
    fn narrow_peak_is_not_stepped_over() {
        // opacity peak of width 0.002 at s = 0.5001 (height 1, u = 1): a segment from s = 0 to
        // 1 over ℓ = 1 sees ∫τ = area of the triangle × ℓ/Δs = 0.001
        let f = tf(
            &[(0.0, [1.0; 3]), (1.0, [1.0; 3])],
            &[
                (0.0, 0.0),
                (0.4991, 0.0),
                (0.5001, 1.0),
                (0.5011, 0.0),
                (1.0, 0.0),
            ],
        );
        let t = FineTable::new(&f, 1.0);
        let r = segment(&t, 1.0, 0.0, 1.0);
        let a = 1.0 - (-0.001f64).exp();
        assert!((r.alpha - a).abs() < 2e-6, "{} vs {a}", r.alpha);
        let back = segment(&t, 1.0, 1.0, 0.0);
        assert!((back.alpha - a).abs() < 2e-6);
    }

    #[test]
    fn transparent_intervals_are_exact() {
        // opacity 0 up to 0.4, a ramp to 1 at 0.5, 1 above
        let f = tf(
            &[(0.0, [1.0; 3]), (1.0, [1.0; 3])],
            &[(0.0, 0.0), (0.4, 0.0), (0.5, 1.0), (1.0, 1.0)],
        );
        let t = FineTable::new(&f, 1.0);
        let step = 1.0 / (FINE_SAMPLES - 1) as f64;
        assert!(t.transparent(-5.0, 0.0));
        assert!(t.transparent(0.1, 0.4 - step));
        // the sample at 0.4 is 0 but the next is not: at(0.4 + ε) > 0
        assert!(!t.transparent(0.1, 0.4));
        assert!(!t.transparent(0.45, 0.46));
        assert!(!t.transparent(0.9, 3.0));
        assert!(!t.transparent(f64::NAN, 0.2));
        assert_eq!(segment(&t, 2.0, 0.0, 0.39), SegmentResult::default());
        assert_eq!(segment(&t, 2.0, 0.39, 0.0), SegmentResult::default());
        // a segment from 0 to 0.5 over ℓ = 1: ∫τ = ℓ·(area of the ramp)/0.5 = 0.1
        let r = segment(&t, 1.0, 0.0, 0.5);
        let a = 1.0 - (-0.1f64).exp();
        assert!((r.alpha - a).abs() < 1e-6, "{} vs {a}", r.alpha);
        assert!((r.rgb[0] - a).abs() < 1e-6);
    }

    #[test]
    fn constant_scalar_is_exact() {
        let f = tf(
            &[(0.0, [1.0, 0.5, 0.0]), (1.0, [1.0, 0.5, 0.0])],
            &[(0.0, 0.5), (1.0, 0.5)],
        );
        let t = FineTable::new(&f, 2.0);
        let r = segment(&t, 3.0, 0.3, 0.3);
        let a = 1.0 - (-0.25f64 * 3.0).exp();
        assert!((r.alpha - a).abs() < 1e-12);
        assert!((r.rgb[0] - a).abs() < 1e-12 && (r.rgb[1] - 0.5 * a).abs() < 1e-12);
    }

    #[test]
    fn linear_opacity_matches_closed_form() {
        // O(s) = s over 0..1, u = 1; s goes 0 → 1 over ℓ = 2: ∫τ = ∫₀² t/2 dt = 1 → α = 1 − e⁻¹.
        // White: C = α exactly (∫ τ e^{−∫τ} = 1 − e^{−∫τ}).
        let f = tf(
            &[(0.0, [1.0; 3]), (1.0, [1.0; 3])],
            &[(0.0, 0.0), (1.0, 1.0)],
        );
        let t = FineTable::new(&f, 1.0);
        let r = segment(&t, 2.0, 0.0, 1.0);
        let a = 1.0 - (-1.0f64).exp();
        assert!((r.alpha - a).abs() < 1e-5, "{}", r.alpha);
        assert!((r.rgb[0] - a).abs() < 1e-5);
        // red ramping with s, constant τ = 1, ℓ = 1, s from 0 to 1: C_r = ∫₀¹ t e^{−t} dt = 1 − 2/e
        let f = tf(
            &[(0.0, [0.0; 3]), (1.0, [1.0, 0.0, 0.0])],
            &[(0.0, 1.0), (1.0, 1.0)],
        );
        let t = FineTable::new(&f, 1.0);
        let r = segment(&t, 1.0, 0.0, 1.0);
        assert!(
            (r.rgb[0] - (1.0 - 2.0 / std::f64::consts::E)).abs() < 1e-5,
            "{:?}",
            r
        );
        assert!((r.alpha - (1.0 - (-1.0f64).exp())).abs() < 1e-9);
    }
}
