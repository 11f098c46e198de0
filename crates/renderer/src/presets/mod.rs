//! Built-in colour-map presets with ParaView's names, node values and colour spaces.
//!
//! Every preset gets ParaView's default opacity (a linear ramp from 0 to 1 over its range) and is
//! meant to be rescaled to the data range ([`crate::transfer::TransferFunction::rescale`]).

mod matplotlib;

use crate::transfer::{ColorMap, ColorSpace, PiecewiseFunction, TransferError, TransferFunction};

/// ParaView's names of the built-in presets, in listing order; the first is the default.
pub const NAMES: [&str; 10] = [
    "Cool to Warm",
    "Viridis (matplotlib)",
    "Inferno (matplotlib)",
    "Plasma (matplotlib)",
    "Magma (matplotlib)",
    "Black-Body Radiation",
    "Jet",
    "Grayscale",
    "X Ray",
    "Blue to Red Rainbow",
];

/// Short aliases (compared after [`normalize`]) and the preset each names.
const ALIASES: [(&str, &str); 13] = [
    ("default", "Cool to Warm"),
    ("coolwarm", "Cool to Warm"),
    ("viridis", "Viridis (matplotlib)"),
    ("inferno", "Inferno (matplotlib)"),
    ("plasma", "Plasma (matplotlib)"),
    ("magma", "Magma (matplotlib)"),
    ("blackbody", "Black-Body Radiation"),
    ("gray", "Grayscale"),
    ("grey", "Grayscale"),
    ("greyscale", "Grayscale"),
    ("xray", "X Ray"),
    ("rainbow", "Blue to Red Rainbow"),
    ("bluetored", "Blue to Red Rainbow"),
];

/// Lower case with everything but letters and digits removed ("Black-Body Radiation" →
/// "blackbodyradiation").
fn normalize(s: &str) -> String {
    s.chars()
        .filter(|c| c.is_ascii_alphanumeric())
        .map(|c| c.to_ascii_lowercase())
        .collect()
}

/// Resolves a preset name: ParaView's name in any case and spacing, the name without
/// " (matplotlib)", or an alias of [`ALIASES`].
pub fn canonical_name(name: &str) -> Option<&'static str> {
    let n = normalize(name);
    NAMES
        .iter()
        .find(|p| normalize(p) == n || normalize(p) == format!("{n}matplotlib"))
        .copied()
        .or_else(|| ALIASES.iter().find(|(a, _)| *a == n).map(|(_, p)| *p))
}

fn make(name: &str, space: ColorSpace, points: &[(f64, [f64; 3])]) -> TransferFunction {
    let color = ColorMap::from_points(space, points);
    let lo = points.first().map_or(0.0, |p| p.0);
    let hi = points.last().map_or(1.0, |p| p.0);
    TransferFunction {
        name: name.to_string(),
        color,
        opacity: PiecewiseFunction::ramp(lo, hi),
    }
}

fn listed(name: &str, table: &[[f64; 3]]) -> TransferFunction {
    let n = table.len().max(2) - 1;
    let pts: Vec<(f64, [f64; 3])> = table
        .iter()
        .enumerate()
        .map(|(i, &c)| (i as f64 / n as f64, c))
        .collect();
    make(name, ColorSpace::Diverging, &pts)
}

/// ParaView's default colour map, "Cool to Warm" (Moreland's diverging map) over 0..1.
pub fn cool_to_warm() -> TransferFunction {
    make(
        "Cool to Warm",
        ColorSpace::Diverging,
        &[
            (0.0, [0.23137254902, 0.298039215686, 0.752941176471]),
            (0.5, [0.865, 0.865, 0.865]),
            (1.0, [0.705882352941, 0.0156862745098, 0.149019607843]),
        ],
    )
}

/// The preset `name` resolves to (see [`canonical_name`]).
pub fn by_name(name: &str) -> Result<TransferFunction, TransferError> {
    let Some(canon) = canonical_name(name) else {
        return Err(TransferError::UnknownPreset {
            name: name.to_string(),
            known: NAMES.join(", "),
        });
    };
    Ok(match canon {
        "Viridis (matplotlib)" => listed(canon, &matplotlib::VIRIDIS),
        "Inferno (matplotlib)" => listed(canon, &matplotlib::INFERNO),
        "Plasma (matplotlib)" => listed(canon, &matplotlib::PLASMA),
        "Magma (matplotlib)" => listed(canon, &matplotlib::MAGMA),
        "Black-Body Radiation" => make(
            canon,
            ColorSpace::Rgb,
            &[
                (0.0, [0.0, 0.0, 0.0]),
                (0.4, [0.901960784314, 0.0, 0.0]),
                (0.8, [0.901960784314, 0.901960784314, 0.0]),
                (1.0, [1.0, 1.0, 1.0]),
            ],
        ),
        "Jet" => make(
            canon,
            ColorSpace::Rgb,
            &[
                (-1.0, [0.0, 0.0, 0.5625]),
                (-0.777778, [0.0, 0.0, 1.0]),
                (-0.269841, [0.0, 1.0, 1.0]),
                (-0.015873, [0.5, 1.0, 0.5]),
                (0.238095, [1.0, 1.0, 0.0]),
                (0.746032, [1.0, 0.0, 0.0]),
                (1.0, [0.5, 0.0, 0.0]),
            ],
        ),
        "Grayscale" => make(
            canon,
            ColorSpace::Rgb,
            &[(0.0, [0.0, 0.0, 0.0]), (1.0, [1.0, 1.0, 1.0])],
        ),
        "X Ray" => make(
            canon,
            ColorSpace::Rgb,
            &[(0.0, [1.0, 1.0, 1.0]), (1.0, [0.0, 0.0, 0.0])],
        ),
        "Blue to Red Rainbow" => make(
            canon,
            ColorSpace::Hsv,
            &[(0.0, [0.0, 0.0, 1.0]), (1.0, [1.0, 0.0, 0.0])],
        ),
        _ => cool_to_warm(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_and_aliases_resolve() {
        for n in NAMES {
            let tf = by_name(n).unwrap();
            assert_eq!(tf.name, n);
            tf.validate().unwrap();
            assert_eq!(tf.opacity_at(tf.range().0), 0.0);
            assert_eq!(tf.opacity_at(tf.range().1), 1.0);
        }
        assert_eq!(canonical_name("VIRIDIS"), Some("Viridis (matplotlib)"));
        assert_eq!(
            canonical_name("viridis (matplotlib)"),
            Some("Viridis (matplotlib)")
        );
        assert_eq!(
            canonical_name("black-body radiation"),
            Some("Black-Body Radiation")
        );
        assert_eq!(canonical_name("cool to warm"), Some("Cool to Warm"));
        assert_eq!(canonical_name("grey"), Some("Grayscale"));
        let e = by_name("nope").unwrap_err().to_string();
        assert!(e.contains("nope") && e.contains("Jet"), "{e}");
    }

    #[test]
    fn preset_values() {
        let v = by_name("viridis").unwrap();
        assert_eq!(v.color.nodes.len(), 256);
        assert_eq!(v.color_at(0.0), [0.267004, 0.004874, 0.329415]);
        assert_eq!(v.color_at(1.0), [0.993248, 0.906157, 0.143936]);
        let cw = cool_to_warm();
        let mid = cw.color_at(0.5);
        assert_eq!(mid, [0.865, 0.865, 0.865]);
        // Black-Body halfway between 0.4 and 0.8 in RGB: (0.90196, 0.45098, 0)
        let bb = by_name("Black-Body Radiation").unwrap().color_at(0.6);
        assert!((bb[0] - 0.901960784314).abs() < 1e-12);
        assert!((bb[1] - 0.450980392157).abs() < 1e-12);
        assert_eq!(bb[2], 0.0);
    }
}
