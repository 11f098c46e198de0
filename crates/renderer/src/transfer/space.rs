//! Colour-space conversions and the interpolation of two colours, as vtkMath and
//! vtkColorTransferFunction define them: RGB, HSV (hue wraps the short way), CIE L*a*b* (sRGB
//! primaries, D65 white) and Moreland's diverging interpolation in Msh.

use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// The space in which a colour map interpolates between its nodes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum ColorSpace {
    #[serde(alias = "rgb", alias = "RGB")]
    Rgb,
    #[serde(alias = "hsv", alias = "HSV")]
    Hsv,
    #[serde(alias = "lab", alias = "Lab", alias = "CIELAB")]
    Lab,
    #[default]
    #[serde(alias = "diverging")]
    Diverging,
}

impl ColorSpace {
    /// Parses ParaView's names ("RGB", "HSV", "Lab", "CIELAB", "Diverging"), any case.
    pub fn parse(name: &str) -> Option<ColorSpace> {
        match name.to_ascii_lowercase().as_str() {
            "rgb" => Some(ColorSpace::Rgb),
            "hsv" => Some(ColorSpace::Hsv),
            "lab" | "cielab" | "lab/ciede2000" => Some(ColorSpace::Lab),
            "diverging" | "msh" => Some(ColorSpace::Diverging),
            _ => None,
        }
    }
}

/// RGB (0–1) to HSV with hue in 0..1 (vtkMath::RGBToHSV).
pub fn rgb_to_hsv(c: [f64; 3]) -> [f64; 3] {
    let [r, g, b] = c;
    let max = r.max(g).max(b);
    let min = r.min(g).min(b);
    let v = max;
    let s = if max > 0.0 { (max - min) / max } else { 0.0 };
    if s == 0.0 {
        return [0.0, 0.0, v];
    }
    let d = max - min;
    let h6 = if r == max {
        (g - b) / d
    } else if g == max {
        2.0 + (b - r) / d
    } else {
        4.0 + (r - g) / d
    };
    let mut h = h6 / 6.0;
    if h < 0.0 {
        h += 1.0;
    }
    [h, s, v]
}

/// HSV (hue 0..1) to RGB.
pub fn hsv_to_rgb(c: [f64; 3]) -> [f64; 3] {
    let [h, s, v] = c;
    let h6 = (h.rem_euclid(1.0)) * 6.0;
    let sector = h6.floor();
    let f = h6 - sector;
    let p = v * (1.0 - s);
    let q = v * (1.0 - s * f);
    let t = v * (1.0 - s * (1.0 - f));
    match sector as i64 {
        0 => [v, t, p],
        1 => [q, v, p],
        2 => [p, v, t],
        3 => [p, q, v],
        4 => [t, p, v],
        _ => [v, p, q],
    }
}

/// D65 reference white used by vtkMath's Lab conversions.
const WHITE: [f64; 3] = [0.9505, 1.0, 1.089];

fn srgb_decode(c: f64) -> f64 {
    if c > 0.04045 {
        ((c + 0.055) / 1.055).powf(2.4)
    } else {
        c / 12.92
    }
}

fn srgb_encode(c: f64) -> f64 {
    if c > 0.0031308 {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    } else {
        12.92 * c
    }
}

fn lab_f(t: f64) -> f64 {
    if t > 0.008856 {
        t.cbrt()
    } else {
        7.787 * t + 16.0 / 116.0
    }
}

fn lab_f_inv(t: f64) -> f64 {
    let t3 = t * t * t;
    if t3 > 0.008856 {
        t3
    } else {
        (t - 16.0 / 116.0) / 7.787
    }
}

/// sRGB (0–1) to CIE L*a*b* (D65).
pub fn rgb_to_lab(c: [f64; 3]) -> [f64; 3] {
    let [r, g, b] = c.map(srgb_decode);
    let x = r * 0.4124 + g * 0.3576 + b * 0.1805;
    let y = r * 0.2126 + g * 0.7152 + b * 0.0722;
    let z = r * 0.0193 + g * 0.1192 + b * 0.9505;
    let fx = lab_f(x / WHITE[0]);
    let fy = lab_f(y / WHITE[1]);
    let fz = lab_f(z / WHITE[2]);
    [116.0 * fy - 16.0, 500.0 * (fx - fy), 200.0 * (fy - fz)]
}

/// CIE L*a*b* (D65) to sRGB, brought into gamut as VTK does (scaled down by the largest
/// channel when above 1, negatives clamped to 0).
pub fn lab_to_rgb(c: [f64; 3]) -> [f64; 3] {
    let [l, a, b] = c;
    let fy = (l + 16.0) / 116.0;
    let fx = a / 500.0 + fy;
    let fz = fy - b / 200.0;
    let x = WHITE[0] * lab_f_inv(fx);
    let y = WHITE[1] * lab_f_inv(fy);
    let z = WHITE[2] * lab_f_inv(fz);
    let r = x * 3.2406 + y * -1.5372 + z * -0.4986;
    let g = x * -0.9689 + y * 1.8758 + z * 0.0415;
    let bb = x * 0.0557 + y * -0.2040 + z * 1.0570;
    let mut rgb = [r, g, bb].map(srgb_encode);
    let max = rgb[0].max(rgb[1]).max(rgb[2]);
    if max > 1.0 {
        rgb = rgb.map(|v| v / max);
    }
    rgb.map(|v| v.max(0.0))
}

/// L*a*b* to Moreland's Msh (magnitude, saturation angle, hue angle).
pub fn lab_to_msh(c: [f64; 3]) -> [f64; 3] {
    let [l, a, b] = c;
    let m = (l * l + a * a + b * b).sqrt();
    let s = if m > 0.001 {
        (l / m).clamp(-1.0, 1.0).acos()
    } else {
        0.0
    };
    let h = if s > 0.001 { b.atan2(a) } else { 0.0 };
    [m, s, h]
}

/// Msh to L*a*b*.
pub fn msh_to_lab(c: [f64; 3]) -> [f64; 3] {
    let [m, s, h] = c;
    [m * s.cos(), m * s.sin() * h.cos(), m * s.sin() * h.sin()]
}

/// The absolute difference of two angles, folded into 0..π.
fn angle_diff(a: f64, b: f64) -> f64 {
    let d = (a - b).abs().rem_euclid(2.0 * PI);
    if d > PI {
        2.0 * PI - d
    } else {
        d
    }
}

/// The hue an unsaturated colour of magnitude `unsat_m` takes next to the saturated `msh`
/// (Moreland 2009, "Diverging Color Maps for Scientific Visualization", eq. for h_spin).
fn adjust_hue(msh: [f64; 3], unsat_m: f64) -> f64 {
    let [m, s, h] = msh;
    if m >= unsat_m - 0.1 {
        return h;
    }
    let spin = s * (unsat_m * unsat_m - m * m).sqrt() / (m * s.sin());
    if h > -0.3 * PI {
        h + spin
    } else {
        h - spin
    }
}

fn lerp3(a: [f64; 3], b: [f64; 3], t: f64) -> [f64; 3] {
    [0, 1, 2].map(|i| a[i] + (b[i] - a[i]) * t)
}

/// Moreland's diverging interpolation between two RGB colours at `t` in 0..1: through white
/// (M = max(M1, M2, 88)) when both ends are saturated and their hues differ by more than
/// 0.33π, with the hue of an unsaturated end adjusted.
pub fn diverging(c1: [f64; 3], c2: [f64; 3], t: f64) -> [f64; 3] {
    let mut m1 = lab_to_msh(rgb_to_lab(c1));
    let mut m2 = lab_to_msh(rgb_to_lab(c2));
    let mut t = t;
    if m1[1] > 0.05 && m2[1] > 0.05 && angle_diff(m1[2], m2[2]) > 0.33 * PI {
        let mid = m1[0].max(m2[0]).max(88.0);
        if t < 0.5 {
            m2 = [mid, 0.0, 0.0];
            t *= 2.0;
        } else {
            m1 = [mid, 0.0, 0.0];
            t = 2.0 * t - 1.0;
        }
    }
    if m1[1] < 0.05 && m2[1] > 0.05 {
        m1[2] = adjust_hue(m2, m1[0]);
    } else if m2[1] < 0.05 && m1[1] > 0.05 {
        m2[2] = adjust_hue(m1, m2[0]);
    }
    lab_to_rgb(msh_to_lab(lerp3(m1, m2, t)))
}

/// Interpolates two RGB colours at `t` in `space` (linear in that space; the short way round
/// the hue circle for HSV).
pub fn interpolate(space: ColorSpace, c1: [f64; 3], c2: [f64; 3], t: f64) -> [f64; 3] {
    match space {
        ColorSpace::Rgb => lerp3(c1, c2, t),
        ColorSpace::Hsv => {
            let (mut h1, mut h2) = (rgb_to_hsv(c1), rgb_to_hsv(c2));
            wrap_hues(&mut h1, &mut h2);
            let mut h = lerp3(h1, h2, t);
            if h[0] < 0.0 {
                h[0] += 1.0;
            }
            hsv_to_rgb(h)
        }
        ColorSpace::Lab => lab_to_rgb(lerp3(rgb_to_lab(c1), rgb_to_lab(c2), t)),
        ColorSpace::Diverging => diverging(c1, c2, t),
    }
}

/// Makes the hue difference at most ½ by lowering the larger hue by 1 (VTK's HSVWrap).
pub(crate) fn wrap_hues(h1: &mut [f64; 3], h2: &mut [f64; 3]) {
    if (h1[0] - h2[0]).abs() > 0.5 {
        if h1[0] > h2[0] {
            h1[0] -= 1.0;
        } else {
            h2[0] -= 1.0;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: [f64; 3], b: [f64; 3], tol: f64) -> bool {
        (0..3).all(|i| (a[i] - b[i]).abs() <= tol)
    }

    #[test]
    fn hsv_round_trip_and_known() {
        assert!(close(rgb_to_hsv([1.0, 0.0, 0.0]), [0.0, 1.0, 1.0], 1e-12));
        assert!(close(
            rgb_to_hsv([0.0, 0.0, 1.0]),
            [2.0 / 3.0, 1.0, 1.0],
            1e-12
        ));
        assert!(close(
            rgb_to_hsv([1.0, 0.0, 1.0]),
            [5.0 / 6.0, 1.0, 1.0],
            1e-12
        ));
        for c in [[0.2, 0.5, 0.9], [0.9, 0.1, 0.3], [0.4, 0.4, 0.4]] {
            assert!(close(hsv_to_rgb(rgb_to_hsv(c)), c, 1e-12));
        }
    }

    #[test]
    fn hsv_wraps_the_short_way() {
        // magenta (h = 5/6) to red (h = 0): the short way passes h = 11/12, not green
        let c = interpolate(ColorSpace::Hsv, [1.0, 0.0, 1.0], [1.0, 0.0, 0.0], 0.5);
        // h = 11/12: sector 5, f = 0.5 → (v, p, q) = (1, 0, 0.5)
        assert!(close(c, [1.0, 0.0, 0.5], 1e-12), "{c:?}");
    }

    #[test]
    fn lab_known_values() {
        // white: Y = 1 → L = 100, a = 500(fx − 1) with X = 0.9505 = Xn exactly (row sum)
        let w = rgb_to_lab([1.0, 1.0, 1.0]);
        assert!((w[0] - 100.0).abs() < 1e-9);
        assert!(w[1].abs() < 1e-9);
        // Z row sums to 1.089 = Zn
        assert!(w[2].abs() < 1e-9);
        // pure red: X = 0.4124, Y = 0.2126, Z = 0.0193
        let r = rgb_to_lab([1.0, 0.0, 0.0]);
        let fy = 0.2126f64.cbrt();
        let fx = (0.4124f64 / 0.9505).cbrt();
        let fz = (0.0193f64 / 1.089).cbrt();
        assert!(close(
            r,
            [116.0 * fy - 16.0, 500.0 * (fx - fy), 200.0 * (fy - fz)],
            1e-9
        ));
        assert!((r[0] - 53.24).abs() < 0.01, "{r:?}");
        for c in [[0.2, 0.5, 0.9], [0.9, 0.1, 0.3], [0.01, 0.02, 0.0]] {
            assert!(close(lab_to_rgb(rgb_to_lab(c)), c, 2e-4), "{c:?}");
        }
    }

    #[test]
    fn diverging_passes_through_white_midpoint() {
        // Cool to Warm's ends: the midpoint of a diverging interpolation is the unsaturated
        // Msh (M = max(M1, M2, 88), s = 0) = Lab (88 or more, 0, 0): a neutral grey.
        let blue = [0.23137254902, 0.298039215686, 0.752941176471];
        let red = [0.705882352941, 0.0156862745098, 0.149019607843];
        let mid = diverging(blue, red, 0.5);
        let m = lab_to_msh(rgb_to_lab(blue))[0]
            .max(lab_to_msh(rgb_to_lab(red))[0])
            .max(88.0);
        let expect = lab_to_rgb([m, 0.0, 0.0]);
        assert!(close(mid, expect, 1e-9));
        assert!((mid[0] - mid[1]).abs() < 1e-3 && (mid[1] - mid[2]).abs() < 1e-3);
        assert!(close(diverging(blue, red, 0.0), blue, 2e-3));
        let r = diverging(blue, red, 1.0);
        // VTK's sRGB matrices are 4-digit inverses of each other: round trips agree to ~1e-3
        assert!(close(r, red, 2e-3), "{r:?}");
    }

    #[test]
    fn msh_round_trip() {
        let lab = [50.0, 20.0, -30.0];
        let msh = lab_to_msh(lab);
        assert!((msh[0] - (2500.0f64 + 400.0 + 900.0).sqrt()).abs() < 1e-12);
        assert!(close(msh_to_lab(msh), lab, 1e-9));
    }
}
