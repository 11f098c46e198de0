//! The shape of one transfer-function segment, shared by the colour map and the opacity
//! function: ParaView's midpoint and sharpness (vtkPiecewiseFunction / vtkColorTransferFunction).
//!
//! With t = (x − x1)/(x2 − x1) in 0..1 and the *left* node's midpoint m and sharpness σ:
//! 1. midpoint: t ← t/(2m) below m, else ½ + ½(t − m)/(1 − m);
//! 2. σ > 0.99: a step at ½ (left value below, right value from ½ on);
//! 3. σ < 0.01: linear in t;
//! 4. otherwise sharpen, t ← ½(2t)^(1+10σ) below ½, 1 − ½(2 − 2t)^(1+10σ) above, and blend with
//!    the cubic Hermite basis using the slope (1 − σ)(y2 − y1) at both ends, clamped to the two
//!    nodes' range.

/// How a segment blends its two end values at one position.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Blend {
    /// Take the left (false) or right (true) value.
    Step(bool),
    /// Linear interpolation at this parameter.
    Linear(f64),
    /// Hermite blend at this (sharpened) parameter with this sharpness.
    Hermite(f64, f64),
}

/// The blend at parameter `t` (0..1) of a segment whose left node has `midpoint`, `sharpness`.
pub fn blend(t: f64, midpoint: f64, sharpness: f64) -> Blend {
    let t = t.clamp(0.0, 1.0);
    let s = if t < midpoint {
        0.5 * t / midpoint
    } else {
        0.5 + 0.5 * (t - midpoint) / (1.0 - midpoint)
    };
    // midpoint = 1 with t = 1 divides 0 by 0: the segment's right end.
    let s = if s.is_finite() { s } else { 1.0 };
    if sharpness > 0.99 {
        return Blend::Step(s >= 0.5);
    }
    if sharpness < 0.01 {
        return Blend::Linear(s);
    }
    let e = 1.0 + 10.0 * sharpness;
    let s = if s < 0.5 {
        0.5 * (2.0 * s).powf(e)
    } else if s > 0.5 {
        1.0 - 0.5 * (2.0 - 2.0 * s).powf(e)
    } else {
        s
    };
    Blend::Hermite(s, sharpness)
}

/// The Hermite value between `y1` and `y2` at `s` with slope (1 − σ)(y2 − y1) at both ends,
/// clamped to [min(y1, y2), max(y1, y2)].
pub fn hermite(y1: f64, y2: f64, s: f64, sharpness: f64) -> f64 {
    let ss = s * s;
    let sss = ss * s;
    let h1 = 2.0 * sss - 3.0 * ss + 1.0;
    let h2 = -2.0 * sss + 3.0 * ss;
    let h3 = sss - 2.0 * ss + s;
    let h4 = sss - ss;
    let slope = (1.0 - sharpness) * (y2 - y1);
    let v = h1 * y1 + h2 * y2 + (h3 + h4) * slope;
    v.clamp(y1.min(y2), y1.max(y2))
}

/// Applies a blend to two scalar end values.
pub fn apply(b: Blend, y1: f64, y2: f64) -> f64 {
    match b {
        Blend::Step(right) => {
            if right {
                y2
            } else {
                y1
            }
        }
        Blend::Linear(s) => y1 + (y2 - y1) * s,
        Blend::Hermite(s, sharp) => hermite(y1, y2, s, sharp),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn midpoint_quarter_linear() {
        // m = 0.25, σ = 0: t = 0.25 → s = 0.5; t = 0.125 → 0.25; t = 0.625 → 0.5 + 0.5·0.375/0.75
        assert_eq!(blend(0.25, 0.25, 0.0), Blend::Linear(0.5));
        assert_eq!(blend(0.125, 0.25, 0.0), Blend::Linear(0.25));
        assert_eq!(blend(0.625, 0.25, 0.0), Blend::Linear(0.75));
        assert_eq!(apply(blend(0.125, 0.25, 0.0), 0.0, 2.0), 0.5);
    }

    #[test]
    fn sharpness_half_by_hand() {
        // m = 0.5, σ = 0.5, t = 0.25: s = 0.25; exponent 6: s = 0.5·0.5^6 = 1/128.
        let b = blend(0.25, 0.5, 0.5);
        assert_eq!(b, Blend::Hermite(1.0 / 128.0, 0.5));
        let s: f64 = 1.0 / 128.0;
        // y1 = 0, y2 = 1: h2 + (h3 + h4)·0.5 = (3s² − 2s³) + 0.5(2s³ − 3s² + s)
        let expect = 3.0 * s * s - 2.0 * s * s * s + 0.5 * (2.0 * s * s * s - 3.0 * s * s + s);
        assert!((apply(b, 0.0, 1.0) - expect).abs() < 1e-15);
        // symmetric above ½: t = 0.75 → s = 1 − 1/128
        assert_eq!(
            blend(0.75, 0.5, 0.5),
            Blend::Hermite(1.0 - 1.0 / 128.0, 0.5)
        );
        assert!((apply(blend(0.75, 0.5, 0.5), 0.0, 1.0) - (1.0 - expect)).abs() < 1e-12);
    }

    #[test]
    fn step_and_clamp() {
        assert_eq!(apply(blend(0.49, 0.5, 1.0), 3.0, 7.0), 3.0);
        assert_eq!(apply(blend(0.5, 0.5, 1.0), 3.0, 7.0), 7.0);
        // Hermite with σ just above 0.01 overshoots nowhere: clamped to the nodes' range
        for i in 0..=100 {
            let v = apply(blend(i as f64 / 100.0, 0.3, 0.02), 1.0, 0.0);
            assert!((0.0..=1.0).contains(&v));
        }
        assert_eq!(apply(blend(1.0, 1.0, 0.0), 0.0, 1.0), 1.0);
    }
}
