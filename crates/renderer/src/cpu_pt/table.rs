//! Pre-integration of the transfer function for linear scalars: cumulative opacity and
//! opacity-weighted colour over the normalized scalar, and the exact segment integral built on it.
//!
//! With u the scalar normalized to the transfer function's range (0..1, clamped outside) and
//! O(u), c(u) its opacity and colour, the tables hold T(u) = ∫₀ᵘ O and K(u) = ∫₀ᵘ c·O. A segment
//! of length ℓ along which u goes linearly from u_f to u_b has optical depth
//! ℓ/unit · (T(u_b) − T(u_f))/(u_b − u_f), exactly (up to the table's resolution; T and K extend
//! linearly outside 0..1, which is the clamped transfer function). Its colour uses the
//! τ-weighted mean colour (K differences over T differences) times α; a segment of optical depth
//! over 0.3 whose colour changes is integrated front to back in pieces of depth about 0.25 each
//! integrated so (until the light left is negligible), which converges to the reference integral
//! C = ∫ c τ exp(−∫τ) dt.

/// Number of table entries the backend bakes (the transfer function is sampled at this many
/// evenly spaced scalars).
pub const TABLE_SIZE: usize = 2048;

/// Segments of opacity above this, 1 − exp(−0.3) (optical depth 0.3), whose colour changes are
/// split (the SIMD body compares the same): one piece's colour is off by about Δc·od²/12, under
/// 1/255 for a full colour swing at depth 0.3.
pub(super) const SPLIT_ALPHA: f32 = 0.259_181_8;

/// The optical depth of one piece of a split segment.
const PIECE_DEPTH: f32 = 0.25;

/// The colour error (relative to the segment's opacity) that a thick segment may keep in one
/// piece.
const COLOR_TOL: f32 = 0.5 / 255.0;

/// Transmission below which the rest of a split segment is one piece (its light is under
/// this).
const TRANS_STOP: f32 = 1e-4;

/// The most steps of one split segment.
const MAX_STEPS: usize = 96;

/// The table of the last transfer function and unit distance asked for, rebuilt only when
/// either changes. Compared by value, so a caller that forgets to bump `Scene::generation`
/// still gets the right table (a compare of a few nodes per frame).
#[derive(Clone, Debug, Default)]
pub struct TableCache(Option<(crate::transfer::TransferFunction, u32, PreTable)>);

impl TableCache {
    /// The table of `tf` at `unit_distance`, built at [`TABLE_SIZE`] nodes when it changed.
    pub fn get(
        &mut self,
        tf: &crate::transfer::TransferFunction,
        unit_distance: f32,
    ) -> Result<&PreTable, crate::backend::RenderError> {
        let unit = unit_distance.to_bits();
        if !matches!(&self.0, Some((t, u, _)) if *u == unit && t == tf) {
            let table = PreTable::new(&tf.bake(TABLE_SIZE), unit_distance).ok_or_else(|| {
                crate::backend::RenderError::Invalid(format!("unit distance {unit_distance}"))
            })?;
            self.0 = Some((tf.clone(), unit, table));
        }
        match &self.0 {
            Some((_, _, t)) => Ok(t),
            None => Err(crate::backend::RenderError::Invalid(
                "no transfer function table".into(),
            )),
        }
    }
}

/// Cumulative tables for one transfer function and one opacity unit distance.
#[derive(Clone, Debug)]
pub struct PreTable {
    /// The base table (r, g, b, opacity) at nodes k = 0..n, u_k = k/(n−1), then the cumulative
    /// table (T, K_r, K_g, K_b) at the same nodes: one allocation, so that one SIMD lookup
    /// reads the base table for some lanes and the cumulative one for others.
    nodes: Vec<[f32; 4]>,
    /// n, the nodes per table.
    n: usize,
    /// Prefix count of table cells with some opacity: cell k (between nodes k and k+1) is
    /// visible when base[k] or base[k+1] has opacity > 0.
    visible_prefix: Vec<u32>,
    /// n − 1.
    pub(super) scale: f32,
    /// 1 / unit distance.
    pub(super) inv_unit: f32,
}

/// The colour (premultiplied) and opacity of one segment.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Segment {
    pub color: [f32; 3],
    pub alpha: f32,
}

impl PreTable {
    /// Builds the tables from `baked` (r, g, b, opacity) at evenly spaced scalars over the
    /// transfer function's range, for opacity unit distance `unit_distance`. Returns None when
    /// fewer than 2 samples are given or the unit distance is not positive and finite.
    pub fn new(baked: &[[f32; 4]], unit_distance: f32) -> Option<PreTable> {
        if baked.len() < 2 || !(unit_distance > 0.0 && unit_distance.is_finite()) {
            return None;
        }
        let base: Vec<[f32; 4]> = baked
            .iter()
            .map(|c| {
                let f = |v: f32| {
                    if v.is_finite() {
                        v.clamp(0.0, 1.0)
                    } else {
                        0.0
                    }
                };
                [f(c[0]), f(c[1]), f(c[2]), f(c[3])]
            })
            .collect();
        let n = base.len();
        let h = 1.0 / (n - 1) as f64;
        let mut cum = Vec::with_capacity(n);
        let mut acc = [0.0f64; 4];
        cum.push([0.0f32; 4]);
        let weighted = |c: &[f32; 4]| {
            let o = c[3] as f64;
            [o, c[0] as f64 * o, c[1] as f64 * o, c[2] as f64 * o]
        };
        for k in 1..n {
            let a = weighted(&base[k - 1]);
            let b = weighted(&base[k]);
            for ch in 0..4 {
                acc[ch] += 0.5 * h * (a[ch] + b[ch]);
            }
            cum.push(acc.map(|v| v as f32));
        }
        let mut visible_prefix = Vec::with_capacity(n);
        visible_prefix.push(0u32);
        for k in 0..n - 1 {
            let vis = base[k][3] > 0.0 || base[k + 1][3] > 0.0;
            visible_prefix.push(visible_prefix[k] + vis as u32);
        }
        let mut nodes = base;
        nodes.extend_from_slice(&cum);
        Some(PreTable {
            nodes,
            n,
            visible_prefix,
            scale: (n - 1) as f32,
            inv_unit: 1.0 / unit_distance,
        })
    }

    /// Both tables: base at `0..n`, cumulative at `n..2n` (n = [`Self::len`]).
    #[inline(always)]
    pub(super) fn nodes(&self) -> &[[f32; 4]] {
        &self.nodes
    }

    /// Nodes per table (at least 2).
    #[inline(always)]
    pub(super) fn len(&self) -> usize {
        self.n
    }

    /// The base table: (r, g, b, opacity) at node k.
    #[inline(always)]
    pub(super) fn base(&self) -> &[[f32; 4]] {
        &self.nodes[..self.n]
    }

    /// The cumulative table: (T, K_r, K_g, K_b) at node k.
    #[inline(always)]
    pub(super) fn cum(&self) -> &[[f32; 4]] {
        &self.nodes[self.n..]
    }

    /// Whether some scalar in `lo..=hi` (normalized, clamped to 0..1) has non-zero opacity.
    pub fn any_visible(&self, lo: f32, hi: f32) -> bool {
        let last = self.visible_prefix.len() - 1;
        let cell = |u: f32| ((u.clamp(0.0, 1.0) * self.scale) as usize).min(last - 1);
        let (a, b) = (cell(lo), cell(hi));
        if lo.is_nan() || hi.is_nan() || lo > hi {
            return false;
        }
        self.visible_prefix[b + 1] > self.visible_prefix[a]
    }

    /// The base (r, g, b, O) at u, linearly interpolated, clamped outside 0..1.
    #[inline(always)]
    fn base_at(&self, u: f32) -> [f32; 4] {
        let x = clamp_ps(u * self.scale, 0.0, self.scale);
        let base = self.base();
        let k = (x as usize).min(base.len() - 2);
        let f = x - k as f32;
        lerp4(&base[k], &base[k + 1], f)
    }

    /// (T, K) at u, extended linearly outside 0..1.
    #[inline(always)]
    fn cum_at(&self, u: f32) -> [f32; 4] {
        let x = u * self.scale;
        if x <= 0.0 {
            let s = &self.base()[0];
            let d = u; // times the slope at the low end
            [d * s[3], d * s[0] * s[3], d * s[1] * s[3], d * s[2] * s[3]]
        } else if x >= self.scale {
            let last = self.n - 1;
            let s = &self.base()[last];
            let c = &self.cum()[last];
            let d = u - 1.0;
            [
                c[0] + d * s[3],
                c[1] + d * s[0] * s[3],
                c[2] + d * s[1] * s[3],
                c[3] + d * s[2] * s[3],
            ]
        } else {
            let cum = self.cum();
            let k = (x as usize).min(cum.len() - 2);
            let f = x - k as f32;
            lerp4(&cum[k], &cum[k + 1], f)
        }
    }

    /// Colour and opacity of a segment of length `ell` along which the normalized scalar goes
    /// linearly from `uf` (front) to `ub` (back).
    ///
    /// A segment of opacity above [`SPLIT_ALPHA`] whose colour changes is integrated in
    /// pieces of depth about [`PIECE_DEPTH`] (see [`Self::march`]); the rest in one piece.
    #[inline(always)]
    pub fn segment(&self, uf: f32, ub: f32, ell: f32) -> Segment {
        let du = ub - uf;
        let cells = du.abs() * self.scale;
        if cells < 0.5 {
            return self.piece_const(0.5 * (uf + ub), ell);
        }
        let a = self.cum_at(uf);
        let b = self.cum_at(ub);
        let (seg, od) = self.piece_od(&a, &b, du, ell);
        // Optically thin: the τ-weighted mean colour is off by at most Δc·od²/12.
        if seg.alpha <= SPLIT_ALPHA {
            return seg;
        }
        self.split(uf, ub, ell, [a, b], seg, od)
    }

    /// The thick segment `uf..ub` (one piece: `seg`, optical depth `od`, cumulative values
    /// `ends` at both ends) integrated in pieces where its colour changes.
    #[inline(never)]
    fn split(
        &self,
        uf: f32,
        ub: f32,
        ell: f32,
        ends: [[f32; 4]; 2],
        seg: Segment,
        od: f32,
    ) -> Segment {
        // The one-piece colour is the τ-weighted mean c̄. With the colour at the ends within
        // dev of c̄, one piece is off by about dev·min(od, 6)/6 relative to its opacity (dev·od²/6
        // when thin, dev when opaque): kept where that is under COLOR_TOL.
        let inv_a = 1.0 / seg.alpha;
        let (cf, cb) = (self.base_at(uf), self.base_at(ub));
        let dev = (0..3).fold(0.0f32, |m, ch| {
            let mean = seg.color[ch] * inv_a;
            m.max((cf[ch] - mean).abs()).max((cb[ch] - mean).abs())
        });
        if dev * od.min(6.0) <= 6.0 * COLOR_TOL {
            return seg;
        }
        self.march(uf, ub, ell, ends, od)
    }

    /// Front-to-back integration of `uf..ub` in pieces of optical depth about
    /// [`PIECE_DEPTH`]: each step's length is adapted to the depth of the last piece (a piece
    /// over twice the target is redone shorter), and once the transmission is below
    /// [`TRANS_STOP`] the rest is one piece. At most [`MAX_STEPS`] steps.
    fn march(&self, uf: f32, ub: f32, ell: f32, ends: [[f32; 4]; 2], od: f32) -> Segment {
        let [first, back] = ends;
        let du = ub - uf;
        let mut h = (PIECE_DEPTH / od).min(1.0);
        let (mut f0, mut u0, mut prev) = (0.0f32, uf, first);
        let mut color = [0.0f32; 3];
        let mut trans = 1.0f32;
        for step in 0..=MAX_STEPS {
            // The rest in one piece: forced (no light left, or out of steps) or the step
            // reaches the back.
            let forced = trans < TRANS_STOP || step == MAX_STEPS;
            let last = forced || f0 + h >= 1.0;
            let (f1, u1, next) = if last {
                (1.0, ub, back)
            } else {
                let u1 = uf + du * (f0 + h);
                (f0 + h, u1, self.cum_at(u1))
            };
            let (p, d) = self.piece_od(&prev, &next, u1 - u0, ell * (f1 - f0));
            if !forced && d > 2.0 * PIECE_DEPTH {
                h = h.min(1.0 - f0) * (PIECE_DEPTH / d).max(1.0 / 16.0);
                continue;
            }
            for (c, pc) in color.iter_mut().zip(p.color) {
                *c += trans * pc;
            }
            trans *= 1.0 - p.alpha;
            if last {
                break;
            }
            if d < 0.5 * PIECE_DEPTH {
                h *= (PIECE_DEPTH / d).min(4.0);
            }
            (f0, u0, prev) = (f1, u1, next);
        }
        Segment {
            color,
            alpha: 1.0 - trans,
        }
    }

    /// One piece from cumulative values `a` (front) and `b` (back), scalar change `du`, and its
    /// optical depth (0 for an empty piece).
    #[inline(always)]
    fn piece_od(&self, a: &[f32; 4], b: &[f32; 4], du: f32, ell: f32) -> (Segment, f32) {
        let dt = b[0] - a[0];
        // One division for both dt/du and 1/dt.
        let r = 1.0 / (du * dt);
        if !r.is_finite() {
            let empty = Segment {
                color: [0.0; 3],
                alpha: 0.0,
            };
            return (empty, 0.0);
        }
        let od = (dt * dt * r * ell * self.inv_unit).max(0.0);
        let alpha = 1.0 - fast_exp_neg(od);
        let inv = du * r * alpha;
        let c = |ch: usize| clamp_ps((b[ch] - a[ch]) * inv, 0.0, alpha);
        let seg = Segment {
            color: [c(1), c(2), c(3)],
            alpha,
        };
        (seg, od)
    }

    /// A piece with (nearly) constant scalar u.
    #[inline(always)]
    fn piece_const(&self, u: f32, ell: f32) -> Segment {
        let s = self.base_at(u);
        let alpha = 1.0 - fast_exp_neg(s[3] * ell * self.inv_unit);
        Segment {
            color: [s[0] * alpha, s[1] * alpha, s[2] * alpha],
            alpha,
        }
    }
}

#[inline(always)]
fn lerp4(a: &[f32; 4], b: &[f32; 4], f: f32) -> [f32; 4] {
    [
        a[0] + (b[0] - a[0]) * f,
        a[1] + (b[1] - a[1]) * f,
        a[2] + (b[2] - a[2]) * f,
        a[3] + (b[3] - a[3]) * f,
    ]
}

/// Coefficients of the degree-5 polynomial for 2^f (after the constant 1) in
/// [`fast_exp_neg`]; shared with the SIMD version, which must give the same bits.
pub(super) const EXP2_POLY: [f32; 5] = [
    std::f32::consts::LN_2,
    0.240_226_5,
    0.055_504_11,
    0.009_618_129,
    0.001_333_355_8,
];

/// exp(−x) for x ≥ 0, relative error below 5e-6 (2^f by a degree-5 Taylor polynomial on
/// f in −½..½, the integer part in the exponent bits); 0 beyond x ≈ 87.
#[inline(always)]
pub fn fast_exp_neg(x: f32) -> f32 {
    let y = -x * std::f32::consts::LOG2_E;
    if y.is_nan() || y < -126.0 {
        return 0.0;
    }
    // Truncation of y − ½ (negative) rounds y to the nearest integer, up at ties.
    let fi = (y - 0.5) as i32;
    let f = y - fi as f32; // −½..½
    let [c1, c2, c3, c4, c5] = EXP2_POLY;
    let p = 1.0 + f * (c1 + f * (c2 + f * (c3 + f * (c4 + f * c5))));
    let bits = ((fi + 127) as u32) << 23;
    p * f32::from_bits(bits)
}

/// `x` clamped to `lo..=hi` as x86's `min(max(x, lo), hi)` computes it (MAXPS/MINPS give
/// their second operand when either is NaN, so a NaN `x` gives `lo`): one instruction each,
/// and the SIMD body computes the same bits.
#[inline(always)]
pub(super) fn clamp_ps(x: f32, lo: f32, hi: f32) -> f32 {
    let m = if x > lo { x } else { lo };
    if m < hi {
        m
    } else {
        hi
    }
}

/// ⌊x⌋ as an integer (saturating), without a libm call.
#[inline(always)]
pub fn floor_i(x: f32) -> i32 {
    let i = x as i32;
    i - ((i as f32) > x) as i32
}

/// ⌈x⌉ as an integer (saturating), without a libm call.
#[inline(always)]
pub fn ceil_i(x: f32) -> i32 {
    let i = x as i32;
    i + ((i as f32) < x) as i32
}

#[cfg(test)]
pub(super) mod tests {
    use super::*;
    use crate::transfer::{PiecewiseFunction, TransferFunction};

    #[test]
    fn fast_exp_matches_std() {
        for i in 0..2000 {
            let x = i as f32 * 0.01;
            let a = fast_exp_neg(x);
            let b = (-x).exp();
            assert!((a - b).abs() <= 5e-6 * b + 1e-30, "x={x} {a} {b}");
        }
        assert_eq!(fast_exp_neg(200.0), 0.0);
        assert_eq!(fast_exp_neg(f32::NAN), 0.0);
    }

    #[test]
    fn clamp_ps_is_min_of_max() {
        assert_eq!(clamp_ps(0.5, 0.0, 1.0), 0.5);
        assert_eq!(clamp_ps(-2.0, 0.0, 1.0), 0.0);
        assert_eq!(clamp_ps(7.0, 0.0, 1.0), 1.0);
        assert_eq!(clamp_ps(f32::NAN, 0.25, 1.0), 0.25);
        assert_eq!(clamp_ps(f32::INFINITY, 0.0, 3.0), 3.0);
    }

    #[test]
    fn floor_and_ceil() {
        for x in [-2.5f32, -2.0, -0.1, 0.0, 0.3, 1.0, 7.9] {
            assert_eq!(floor_i(x), x.floor() as i32, "{x}");
            assert_eq!(ceil_i(x), x.ceil() as i32, "{x}");
        }
    }

    /// Constant opacity 0.5, constant colour: α = 1 − exp(−0.5 ℓ/u) whatever the scalars.
    #[test]
    fn constant_tf_is_beer_lambert() {
        let t = PreTable::new(&[[0.2, 0.4, 0.6, 0.5]; 16], 2.0).unwrap();
        for (uf, ub) in [(0.1f32, 0.9f32), (0.5, 0.5), (-1.0, 2.0), (0.7, 0.2)] {
            let s = t.segment(uf, ub, 3.0);
            let want = 1.0 - (-0.5f32 * 3.0 / 2.0).exp();
            assert!((s.alpha - want).abs() < 1e-5, "{uf} {ub} {s:?}");
            assert!((s.color[1] - 0.4 * want).abs() < 1e-5);
        }
    }

    /// Linear opacity ramp O(u) = u: optical depth ℓ/u_d · (u_f + u_b)/2.
    #[test]
    fn ramp_optical_depth_is_the_mean_opacity() {
        let n = 257;
        let baked: Vec<[f32; 4]> = (0..n)
            .map(|k| {
                let u = k as f32 / (n - 1) as f32;
                [1.0, 1.0, 1.0, u]
            })
            .collect();
        let t = PreTable::new(&baked, 1.0).unwrap();
        let s = t.segment(0.2, 0.6, 0.5);
        let want = 1.0 - (-0.5f32 * 0.4).exp();
        assert!((s.alpha - want).abs() < 1e-5, "{s:?} {want}");
        // Clamped beyond the range: u from 0.5 to 1.5 has mean opacity (0.75·0.5 + 1·0.5).
        let s = t.segment(0.5, 1.5, 1.0);
        let want = 1.0 - (-(0.375f32 + 0.5)).exp();
        assert!((s.alpha - want).abs() < 1e-5, "{s:?} {want}");
        assert!(t.any_visible(0.0, 0.001));
    }

    #[test]
    fn invisible_ranges_are_found() {
        let mut baked = vec![[1.0, 0.0, 0.0, 0.0]; 11];
        baked[7][3] = 0.3;
        let t = PreTable::new(&baked, 1.0).unwrap();
        assert!(!t.any_visible(0.0, 0.55));
        assert!(t.any_visible(0.0, 0.65));
        assert!(t.any_visible(0.75, 0.79));
        assert!(!t.any_visible(0.81, 2.0));
        assert!(PreTable::new(&baked[..1], 1.0).is_none());
        assert!(PreTable::new(&baked, 0.0).is_none());
    }

    /// The DESIGN.md optical model integrated directly from the transfer function in `steps`
    /// midpoint steps: (premultiplied colour, α).
    fn reference(tf: &TransferFunction, unit: f64, uf: f64, ub: f64, ell: f64) -> [f64; 4] {
        let steps = 100_000;
        let dl = ell / steps as f64;
        let (mut c, mut trans) = ([0.0f64; 3], 1.0f64);
        for i in 0..steps {
            let u = uf + (ub - uf) * (i as f64 + 0.5) / steps as f64;
            let a = 1.0 - (-tf.opacity_at(u.clamp(0.0, 1.0)) / unit * dl).exp();
            let col = tf.color_at(u.clamp(0.0, 1.0));
            for ch in 0..3 {
                c[ch] += trans * a * col[ch];
            }
            trans *= 1.0 - a;
        }
        [c[0], c[1], c[2], 1.0 - trans]
    }

    fn black_body_opaque() -> TransferFunction {
        let mut tf = TransferFunction::preset("Black-Body Radiation").unwrap();
        tf.opacity = PiecewiseFunction::from_points(&[(0.0, 0.0), (0.2, 1.0), (1.0, 1.0)]);
        tf.rescale(0.0, 1.0);
        tf
    }

    /// Worst channel error (of 255) of `segment` against [`reference`] over `cases`.
    fn worst(tf: &TransferFunction, unit: f32, cases: &[(f32, f32, f32)]) -> f64 {
        let t = PreTable::new(&tf.bake(TABLE_SIZE), unit).unwrap();
        let mut worst = 0.0f64;
        for &(uf, ub, ell) in cases {
            let s = t.segment(uf, ub, ell);
            let want = reference(tf, unit as f64, uf as f64, ub as f64, ell as f64);
            let got = [s.color[0], s.color[1], s.color[2], s.alpha];
            for ch in 0..4 {
                let e = (got[ch] as f64 - want[ch]).abs() * 255.0;
                assert!(
                    e <= 1.0,
                    "{uf}→{ub} ℓ {ell} channel {ch}: {got:?} vs {want:?}"
                );
                worst = worst.max(e);
            }
        }
        worst
    }

    /// Thick, near-opaque segments (the accuracy bench's opaque look, unit distance 0.05,
    /// length 1) and thinner ones: within 1/255 of the directly integrated model, where one
    /// τ-weighted piece was off by 7.8, 39 and 68/255 on the first three.
    #[test]
    fn thick_segments_match_fine_integration() {
        let tf = black_body_opaque();
        let cases = [
            (0.25, 0.28, 1.0),
            (0.3, 0.6, 1.0),
            (0.6, 0.3, 1.0),
            (0.0, 1.0, 1.0),
            (0.95, 0.05, 1.0),
            (0.1, 0.2, 1.0),
            (0.18, 0.4, 0.02),
            (0.3, 0.9, 0.05),
            (0.7, 0.2, 0.2),
            (-0.2, 0.5, 0.5),
            (0.4, 0.401, 3.0),
        ];
        let w = worst(&tf, 0.05, &cases);
        eprintln!("worst {w:.3}/255");
        assert!(w > 0.0, "{w}");
        // A tenth of the unit distance (the bench's dense case): depths up to 200.
        worst(&tf, 0.005, &cases);
    }

    /// A sharp opacity peak with a changing colour (Cool to Warm), thin and thick segments.
    /// Cool to Warm with a sharp opacity peak and a near-opaque top: segments of every kind
    /// (constant scalar, linear, split into pieces, outside the range). Also the SIMD tests'.
    pub(in crate::cpu_pt) fn peaked_tf() -> TransferFunction {
        let mut tf = TransferFunction::preset("Cool to Warm").unwrap();
        tf.opacity = PiecewiseFunction::from_points(&[
            (0.0, 0.0),
            (0.3, 0.0),
            (0.33, 1.0),
            (0.36, 0.0),
            (0.8, 0.1),
            (1.0, 0.9),
        ]);
        tf
    }

    #[test]
    fn peaked_segments_match_fine_integration() {
        let mut tf = peaked_tf();
        tf.rescale(0.0, 1.0);
        let cases = [
            (0.2, 0.5, 0.1),
            (0.2, 0.5, 1.0),
            (0.34, 0.31, 0.5),
            (0.0, 1.0, 0.3),
            (1.0, 0.5, 1.0),
            (0.85, 0.95, 0.05),
        ];
        worst(&tf, 0.05, &cases);
    }

    #[test]
    fn split_alpha_is_depth_point_three() {
        assert!((SPLIT_ALPHA as f64 - (1.0 - (-0.3f64).exp())).abs() < 1e-7);
    }
}
