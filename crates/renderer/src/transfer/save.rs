//! Writing transfer functions: Tessera's TOML (every node with its midpoint and sharpness, read
//! back exactly by [`TransferFunction::from_toml`]) and ParaView's colour-map preset JSON
//! (`RGBPoints` and the opacity's `Points`; the format has no place for a colour node's
//! midpoint and sharpness, so those are written as ParaView would export them: dropped).
//!
//! Numbers are written in their shortest round-trip form: TOML reads back bit for bit; JSON
//! within an ulp (serde_json's default float parser is not always correctly rounded).

use super::{ColorSpace, TransferFunction};
use serde::Serialize;

impl ColorSpace {
    /// ParaView's name of the space, as both formats spell it.
    pub fn name(self) -> &'static str {
        match self {
            ColorSpace::Rgb => "RGB",
            ColorSpace::Hsv => "HSV",
            ColorSpace::Lab => "Lab",
            ColorSpace::Diverging => "Diverging",
        }
    }
}

#[derive(Serialize)]
struct TomlOut<'a> {
    name: &'a str,
    color_space: &'static str,
    color: Vec<[f64; 6]>,
    opacity: Vec<[f64; 4]>,
}

#[derive(Serialize)]
#[serde(rename_all = "PascalCase")]
struct ParaviewOut<'a> {
    name: &'a str,
    color_space: &'static str,
    #[serde(rename = "RGBPoints")]
    rgb_points: Vec<f64>,
    points: Vec<f64>,
}

impl TransferFunction {
    /// The TOML format of [`super::load`]: `name`, `color_space`, `color` rows
    /// `[x, r, g, b, midpoint, sharpness]` and `opacity` rows `[x, y, midpoint, sharpness]`.
    pub fn to_toml(&self) -> String {
        let out = TomlOut {
            name: &self.name,
            color_space: self.color.space.name(),
            color: self
                .color
                .nodes
                .iter()
                .map(|n| [n.x, n.rgb[0], n.rgb[1], n.rgb[2], n.midpoint, n.sharpness])
                .collect(),
            opacity: self
                .opacity
                .nodes
                .iter()
                .map(|n| [n.x, n.y, n.midpoint, n.sharpness])
                .collect(),
        };
        let body = toml::to_string(&out).unwrap_or_else(|e| format!("# cannot write: {e}\n"));
        format!("# Tessera transfer function (tessera render --tf FILE)\n{body}")
    }

    /// A ParaView preset JSON file holding this one function (a list of one object).
    pub fn to_paraview_json(&self) -> String {
        let out = [ParaviewOut {
            name: &self.name,
            color_space: self.color.space.name(),
            rgb_points: self
                .color
                .nodes
                .iter()
                .flat_map(|n| [n.x, n.rgb[0], n.rgb[1], n.rgb[2]])
                .collect(),
            points: self
                .opacity
                .nodes
                .iter()
                .flat_map(|n| [n.x, n.y, n.midpoint, n.sharpness])
                .collect(),
        }];
        serde_json::to_string_pretty(&out).unwrap_or_else(|e| format!("cannot write: {e}"))
    }
}

#[cfg(test)]
mod tests {
    use crate::transfer::{
        ColorMap, ColorNode, ColorSpace, OpacityNode, PiecewiseFunction, TransferFunction,
    };

    fn odd() -> TransferFunction {
        TransferFunction {
            name: "odd \"quoted\" name".into(),
            color: ColorMap {
                space: ColorSpace::Hsv,
                nodes: vec![
                    ColorNode {
                        x: -1.0 / 3.0,
                        rgb: [0.1, 0.2, 0.30000000000000004],
                        midpoint: 0.25,
                        sharpness: 0.75,
                    },
                    ColorNode {
                        x: 1e-7,
                        rgb: [1.0, 0.0, 0.5],
                        midpoint: 0.5,
                        sharpness: 0.0,
                    },
                    ColorNode {
                        x: 12345.678,
                        rgb: [0.0, 1.0, 0.0],
                        midpoint: 0.5,
                        sharpness: 0.0,
                    },
                ],
            },
            opacity: PiecewiseFunction {
                nodes: vec![
                    OpacityNode {
                        x: -1.0 / 3.0,
                        y: 0.0,
                        midpoint: 0.1,
                        sharpness: 0.9,
                    },
                    OpacityNode {
                        x: 2.0_f64.sqrt(),
                        y: 0.625,
                        midpoint: 0.5,
                        sharpness: 0.0,
                    },
                    OpacityNode {
                        x: 12345.678,
                        y: 1.0,
                        midpoint: 0.5,
                        sharpness: 0.0,
                    },
                ],
            },
        }
    }

    #[test]
    fn toml_round_trips_bit_for_bit() {
        let tf = odd();
        let text = tf.to_toml();
        assert!(text.contains("color_space = \"HSV\""), "{text}");
        assert_eq!(TransferFunction::from_toml(&text).unwrap(), tf);
        for name in crate::presets::NAMES {
            let mut p = TransferFunction::preset(name).unwrap();
            p.rescale(-3.5, 17.25);
            assert_eq!(
                TransferFunction::from_toml(&p.to_toml()).unwrap(),
                p,
                "{name}"
            );
        }
    }

    #[test]
    fn paraview_json_round_trips_all_it_can_hold() {
        let mut tf = odd();
        let text = tf.to_paraview_json();
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert_eq!(v[0]["ColorSpace"], "HSV");
        assert_eq!(v[0]["RGBPoints"].as_array().unwrap().len(), 12);
        assert_eq!(v[0]["Points"].as_array().unwrap().len(), 12);
        // ParaView's format has no colour midpoint or sharpness: they come back as defaults.
        tf.color.nodes[0].midpoint = 0.5;
        tf.color.nodes[0].sharpness = 0.0;
        assert_close(&TransferFunction::from_paraview_json(&text).unwrap(), &tf);
        for name in crate::presets::NAMES {
            let p = TransferFunction::preset(name).unwrap();
            let back = TransferFunction::from_paraview_json(&p.to_paraview_json()).unwrap();
            assert_close(&back, &p);
        }
    }

    /// Equal names, spaces and node counts; every number within 2 ulps.
    fn assert_close(a: &TransferFunction, b: &TransferFunction) {
        assert_eq!((&a.name, a.color.space), (&b.name, b.color.space));
        let nums = |t: &TransferFunction| -> Vec<f64> {
            let c = t.color.nodes.iter();
            let o = t.opacity.nodes.iter();
            c.flat_map(|n| [n.x, n.rgb[0], n.rgb[1], n.rgb[2], n.midpoint, n.sharpness])
                .chain(o.flat_map(|n| [n.x, n.y, n.midpoint, n.sharpness]))
                .collect()
        };
        let (na, nb) = (nums(a), nums(b));
        assert_eq!(na.len(), nb.len(), "{}", a.name);
        for (x, y) in na.iter().zip(&nb) {
            assert!(
                (x - y).abs() <= 4.5e-16 * x.abs().max(y.abs()),
                "{}: {x} vs {y}",
                a.name
            );
        }
    }
}
