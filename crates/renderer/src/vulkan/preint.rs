//! Exact per-fragment integration tables: the partial pre-integration function ψ (Moreland &
//! Angel 2004), independent of the transfer function, and the transfer function as a
//! simplified piecewise-linear function with a cell → segment lookup, rebuilt when it changes.
//!
//! For a piece of ray of length D over which colour c and extinction τ vary linearly from front
//! (c_f, τ_f) to back (c_b, τ_b), with x = τ·D, the optical model of [`crate::scene`] gives
//! exactly C = c_f(1 − ψ) + c_b(ψ − ζ), α = 1 − ζ, where ζ = exp(−(x_f + x_b)/2) and
//! ψ(x_f, x_b) = ∫₀¹ exp(−(x_f u + (x_b − x_f)u²/2)) du. A ray segment through a tet is split at
//! the transfer function's nodes, so each piece is linear. The transfer function is baked at
//! [`BAKE_N`] samples and simplified to the fewest nodes that stay within [`SIMPLIFY_EPS`] of
//! every sample (on every channel), so a fragment usually loops over one or two pieces.

use crate::transfer::TransferFunction;
use std::sync::OnceLock;

/// ψ table resolution per axis, over γ = x/(1 + x) at γ = i/(N − 1).
pub const PSI_N: usize = 256;
/// Samples of the baked transfer function.
pub const BAKE_N: usize = 4096;
/// Largest deviation (any channel, colour 0..1 or opacity 0..1) of the simplified transfer
/// function from the baked samples.
pub const SIMPLIFY_EPS: f32 = 5e-4;
/// Longest simplified segment, in baked cells (bounds the simplification's cost).
const MAX_SEGMENT: usize = 256;
/// Sentinel node position outside 0..1 (the function is clamped beyond its range).
const FAR: f32 = 1e30;

/// Gauss–Legendre nodes and weights on [−1, 1] (Newton iteration on Pₙ).
fn gauss_legendre(n: usize) -> Vec<(f64, f64)> {
    (0..n)
        .map(|i| {
            let mut x = (std::f64::consts::PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
            let mut dp = 1.0;
            for _ in 0..100 {
                let (mut p0, mut p1) = (1.0, x);
                for k in 2..=n {
                    let k = k as f64;
                    let p2 = ((2.0 * k - 1.0) * x * p1 - (k - 1.0) * p0) / k;
                    p0 = p1;
                    p1 = p2;
                }
                dp = n as f64 * (x * p1 - p0) / (x * x - 1.0);
                let dx = p1 / dp;
                x -= dx;
                if dx.abs() < 1e-15 {
                    break;
                }
            }
            (x, 2.0 / ((1.0 - x * x) * dp * dp))
        })
        .collect()
}

/// ψ(x_f, x_b) by quadrature (relative error ≲ 1e-12); 0 when either is infinite.
pub fn psi_exact(xf: f64, xb: f64) -> f64 {
    static GL: OnceLock<Vec<(f64, f64)>> = OnceLock::new();
    let gl = GL.get_or_init(|| gauss_legendre(16));
    if !(xf.is_finite() && xb.is_finite()) {
        return 0.0;
    }
    let f = |u: f64| xf * u + 0.5 * (xb - xf) * u * u;
    // f is increasing on [0, 1]; beyond f = 45 the integrand is below 3e-20.
    let mut upper = 1.0;
    if f(1.0) > 45.0 {
        let (mut lo, mut hi) = (0.0, 1.0);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if f(mid) > 45.0 {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        upper = hi;
    }
    let panels = 4;
    let h = upper / panels as f64;
    let mut sum = 0.0;
    for p in 0..panels {
        let a = p as f64 * h;
        for &(x, w) in gl {
            let u = a + 0.5 * h * (x + 1.0);
            sum += 0.5 * h * w * (-f(u)).exp();
        }
    }
    sum
}

/// The ψ table, `psi[j·N + i]` = ψ(x(γ_i), x(γ_j)), γ_k = k/(N − 1), x(γ) = γ/(1 − γ).
pub fn psi_table() -> &'static [f32] {
    static TABLE: OnceLock<Vec<f32>> = OnceLock::new();
    TABLE.get_or_init(|| {
        use rayon::prelude::*;
        let x = |k: usize| {
            let g = k as f64 / (PSI_N - 1) as f64;
            if k == PSI_N - 1 {
                f64::INFINITY
            } else {
                g / (1.0 - g)
            }
        };
        (0..PSI_N * PSI_N)
            .into_par_iter()
            .map(|idx| psi_exact(x(idx % PSI_N), x(idx / PSI_N)) as f32)
            .collect()
    })
}

/// The transfer function as the shader reads it.
#[derive(Clone, Debug)]
pub struct TfTable {
    /// Padded nodes, two vec4 each: (r, g, b, opacity), (u, 0, 0, 0); first and last are
    /// sentinels at ∓`FAR` with the end values.
    pub nodes: Vec<[f32; 4]>,
    /// For each of the `BAKE_N − 1` cells of u ∈ 0..1: the padded segment holding it.
    pub segs: Vec<u32>,
    /// Scalar at u = 0.
    pub lo: f32,
    /// 1/(hi − lo) (0 for a one-value range).
    pub inv_range: f32,
}

fn fits(b: &[[f32; 4]], i: usize, j: usize) -> bool {
    let len = (j - i) as f32;
    (i + 1..j).all(|k| {
        let t = (k - i) as f32 / len;
        (0..4).all(|c| (b[k][c] - (b[i][c] + (b[j][c] - b[i][c]) * t)).abs() <= SIMPLIFY_EPS)
    })
}

impl TfTable {
    pub fn build(tf: &TransferFunction) -> TfTable {
        let baked = tf.bake(BAKE_N);
        let n = baked.len();
        let mut keep = vec![0usize];
        let mut i = 0;
        while i + 1 < n {
            let mut j = i + 1;
            while j + 1 < n && j + 1 - i <= MAX_SEGMENT && fits(&baked, i, j + 1) {
                j += 1;
            }
            keep.push(j);
            i = j;
        }
        let mut nodes = Vec::with_capacity(2 * (keep.len() + 2));
        let mut push = |v: [f32; 4], u: f32| {
            nodes.push(v);
            nodes.push([u, 0.0, 0.0, 0.0]);
        };
        push(baked[0], -FAR);
        for &k in &keep {
            push(baked[k], k as f32 / (n - 1) as f32);
        }
        push(baked[n - 1], FAR);
        let mut segs = Vec::with_capacity(n - 1);
        for (s, w) in keep.windows(2).enumerate() {
            segs.extend(std::iter::repeat_n(s as u32 + 1, w[1] - w[0]));
        }
        let (lo, hi) = tf.range();
        TfTable {
            nodes,
            segs,
            lo: lo as f32,
            inv_range: if hi > lo {
                (1.0 / (hi - lo)) as f32
            } else {
                0.0
            },
        }
    }

    /// Number of real (non-sentinel) nodes.
    pub fn node_count(&self) -> usize {
        self.nodes.len() / 2 - 2
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn psi_matches_closed_forms() {
        // Constant extinction: ψ = (1 − e^−x)/x.
        for x in [0.01f64, 0.5, 3.0, 40.0, 500.0] {
            let want = (1.0 - (-x).exp()) / x;
            assert!(
                (psi_exact(x, x) - want).abs() < 1e-12 * want.max(1e-3),
                "x = {x}"
            );
        }
        // x_f = 0, x_b = 2a: ψ = ∫ exp(−a u²) = √π erf(√a)/(2√a); for a = 1, 0.746824132812427.
        assert!((psi_exact(0.0, 2.0) - 0.746_824_132_812_427).abs() < 1e-12);
        assert_eq!(psi_exact(f64::INFINITY, 1.0), 0.0);
    }

    #[test]
    fn psi_table_interpolates_accurately() {
        let t = psi_table();
        let n = PSI_N;
        let lookup = |xf: f64, xb: f64| {
            let gf = xf / (1.0 + xf) * (n - 1) as f64;
            let gb = xb / (1.0 + xb) * (n - 1) as f64;
            let (i, j) = ((gf as usize).min(n - 2), (gb as usize).min(n - 2));
            let (tx, ty) = (gf - i as f64, gb - j as f64);
            let at = |i: usize, j: usize| f64::from(t[j * n + i]);
            let a = at(i, j) + (at(i + 1, j) - at(i, j)) * tx;
            let b = at(i, j + 1) + (at(i + 1, j + 1) - at(i, j + 1)) * tx;
            a + (b - a) * ty
        };
        let mut worst: f64 = 0.0;
        for a in 0..40 {
            for b in 0..40 {
                let xf = 0.05 * 1.23f64.powi(a);
                let xb = 0.05 * 1.19f64.powi(b);
                worst = worst.max((lookup(xf, xb) - psi_exact(xf, xb)).abs());
            }
        }
        // Largest where x_f is small and x_b large (ψ ~ √(1 − γ_b) there): still below 1/16
        // of an 8-bit step in C = c_f(1 − ψ) + c_b(ψ − ζ).
        assert!(worst < 2.5e-4, "worst ψ interpolation error {worst}");
    }

    #[test]
    fn linear_ramp_simplifies_to_few_nodes_within_tolerance() {
        let tf = TransferFunction::default();
        let t = TfTable::build(&tf);
        assert_eq!(t.segs.len(), BAKE_N - 1);
        assert!(
            t.node_count() >= 2 && t.node_count() < 200,
            "{} nodes",
            t.node_count()
        );
        // Every baked sample is within tolerance of the simplified function.
        let baked = tf.bake(BAKE_N);
        for (k, b) in baked.iter().enumerate() {
            let u = k as f32 / (BAKE_N - 1) as f32;
            let c = k.min(BAKE_N - 2);
            let s = t.segs[c] as usize;
            let (x0, x1) = (t.nodes[2 * s + 1][0], t.nodes[2 * s + 3][0]);
            let w = ((u - x0) / (x1 - x0)).clamp(0.0, 1.0);
            for (ch, &want) in b.iter().enumerate() {
                let v = t.nodes[2 * s][ch] + (t.nodes[2 * s + 2][ch] - t.nodes[2 * s][ch]) * w;
                assert!(
                    (v - want).abs() <= SIMPLIFY_EPS * 1.01,
                    "sample {k} ch {ch}"
                );
            }
        }
    }
}
