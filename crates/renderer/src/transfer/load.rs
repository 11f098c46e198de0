//! Loading transfer functions: Tessera's TOML format and ParaView's colour-map preset JSON.
//!
//! # TOML
//!
//! ```toml
//! name = "my map"                  # optional
//! preset = "Viridis"               # either a preset to start from ...
//! color_space = "Lab"              # ... or explicit colours: RGB | HSV | Lab | Diverging
//! color = [[0.0, 0, 0, 1], [1.0, 1, 0, 0, 0.5, 0.0]]   # [x, r, g, b] or [x, r, g, b, midpoint, sharpness]
//! opacity = [[0.0, 0.0], [1.0, 1.0, 0.5, 0.0]]         # [x, y] or [x, y, midpoint, sharpness]
//! range = [0.0, 10.0]              # optional: rescale colours and opacity onto this range
//!                                  # (`tessera --tf` keeps it unless `--range` is given)
//! ```
//!
//! `color_space` defaults to Diverging (ParaView's default), `opacity` to the linear ramp over
//! the colours' range. With `preset`, `color` must be absent and `color_space` overrides the
//! preset's space. `range` rescales as [`TransferFunction::rescale`] does (each function from
//! its own node span onto the range, as ParaView rescales a preset).
//!
//! # ParaView JSON
//!
//! A list of preset objects (or one object) as ParaView's "Export presets" writes them: `Name`,
//! `ColorSpace`, `RGBPoints` = [x, r, g, b, ...], optional `Points` = [x, y, midpoint,
//! sharpness, ...] for the opacity; `NanColor` and other keys are ignored. Indexed
//! (categorical) presets are not supported.

use super::{
    ColorMap, ColorNode, ColorSpace, OpacityNode, PiecewiseFunction, TransferError,
    TransferFunction,
};
use serde::Deserialize;
use std::path::Path;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TomlTf {
    name: Option<String>,
    preset: Option<String>,
    color_space: Option<String>,
    color: Option<Vec<Vec<f64>>>,
    opacity: Option<Vec<Vec<f64>>>,
    range: Option<[f64; 2]>,
}

fn perr(origin: &str, msg: impl Into<String>) -> TransferError {
    TransferError::Parse {
        origin: origin.to_string(),
        msg: msg.into(),
    }
}

fn space_of(origin: &str, key: &str, name: &str) -> Result<ColorSpace, TransferError> {
    ColorSpace::parse(name).ok_or_else(|| {
        perr(
            origin,
            format!("{key} = {name:?}: expected RGB, HSV, Lab or Diverging"),
        )
    })
}

fn color_nodes(origin: &str, rows: &[Vec<f64>]) -> Result<Vec<ColorNode>, TransferError> {
    rows.iter()
        .enumerate()
        .map(|(i, r)| match r.as_slice() {
            [x, cr, cg, cb] => Ok(ColorNode {
                x: *x,
                rgb: [*cr, *cg, *cb],
                midpoint: 0.5,
                sharpness: 0.0,
            }),
            [x, cr, cg, cb, m, s] => Ok(ColorNode {
                x: *x,
                rgb: [*cr, *cg, *cb],
                midpoint: *m,
                sharpness: *s,
            }),
            _ => Err(perr(
                origin,
                format!("color[{i}]: expected 4 or 6 numbers, got {}", r.len()),
            )),
        })
        .collect()
}

fn opacity_nodes(origin: &str, rows: &[Vec<f64>]) -> Result<Vec<OpacityNode>, TransferError> {
    rows.iter()
        .enumerate()
        .map(|(i, r)| match r.as_slice() {
            [x, y] => Ok(OpacityNode {
                x: *x,
                y: *y,
                midpoint: 0.5,
                sharpness: 0.0,
            }),
            [x, y, m, s] => Ok(OpacityNode {
                x: *x,
                y: *y,
                midpoint: *m,
                sharpness: *s,
            }),
            _ => Err(perr(
                origin,
                format!("opacity[{i}]: expected 2 or 4 numbers, got {}", r.len()),
            )),
        })
        .collect()
}

/// Validation errors re-labelled with where the function came from.
fn checked(origin: &str, tf: TransferFunction) -> Result<TransferFunction, TransferError> {
    tf.validate().map_err(|e| perr(origin, e.to_string()))?;
    Ok(tf)
}

impl TransferFunction {
    /// Parses the TOML format above; `origin` names the source in errors (a path, or
    /// "<string>").
    pub fn from_toml_named(text: &str, origin: &str) -> Result<TransferFunction, TransferError> {
        Self::toml_with_range(text, origin).map(|(tf, _)| tf)
    }

    /// [`Self::from_toml_named`], and the file's `range` (onto which the nodes were rescaled)
    /// where it gives one.
    fn toml_with_range(
        text: &str,
        origin: &str,
    ) -> Result<(TransferFunction, Option<(f64, f64)>), TransferError> {
        let t: TomlTf =
            toml::from_str(text).map_err(|e| perr(origin, geom::toml_error_line(text, &e)))?;
        let space = t
            .color_space
            .as_deref()
            .map(|s| space_of(origin, "color_space", s))
            .transpose()?;
        let mut tf = match (&t.preset, &t.color) {
            (Some(_), Some(_)) => {
                return Err(perr(origin, "give either `preset` or `color`, not both"))
            }
            (None, None) => return Err(perr(origin, "missing `preset` or `color`")),
            (Some(p), None) => {
                TransferFunction::preset(p).map_err(|e| perr(origin, e.to_string()))?
            }
            (None, Some(rows)) => {
                let nodes = color_nodes(origin, rows)?;
                let color = ColorMap {
                    space: ColorSpace::Diverging,
                    nodes,
                };
                TransferFunction {
                    name: String::new(),
                    color,
                    opacity: PiecewiseFunction { nodes: vec![] },
                }
            }
        };
        if let Some(s) = space {
            tf.color.space = s;
        }
        if let Some(rows) = &t.opacity {
            tf.opacity.nodes = opacity_nodes(origin, rows)?;
        } else if tf.opacity.nodes.is_empty() {
            let (lo, hi) = tf.range();
            tf.opacity = PiecewiseFunction::ramp(lo, hi);
        }
        if let Some(n) = t.name {
            tf.name = n;
        } else if tf.name.is_empty() {
            tf.name = origin.to_string();
        }
        let mut tf = checked(origin, tf)?;
        if let Some([lo, hi]) = t.range {
            if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
                return Err(perr(
                    origin,
                    format!("range = [{lo}, {hi}] must be finite with min ≤ max"),
                ));
            }
            tf.rescale(lo, hi);
        }
        Ok((tf, t.range.map(|[lo, hi]| (lo, hi))))
    }

    /// [`Self::from_toml_named`] with origin "<string>".
    pub fn from_toml(text: &str) -> Result<TransferFunction, TransferError> {
        Self::from_toml_named(text, "<string>")
    }

    /// All presets of a ParaView colour-map JSON file (a list of objects, or one object).
    pub fn all_from_paraview_json(
        text: &str,
        origin: &str,
    ) -> Result<Vec<TransferFunction>, TransferError> {
        let v: serde_json::Value =
            serde_json::from_str(text).map_err(|e| perr(origin, e.to_string()))?;
        let list = match v {
            serde_json::Value::Array(a) => a,
            o @ serde_json::Value::Object(_) => vec![o],
            _ => return Err(perr(origin, "expected a JSON list of preset objects")),
        };
        list.iter()
            .enumerate()
            .map(|(i, p)| paraview_preset(p, &format!("{origin}: preset [{i}]")))
            .collect()
    }

    /// The first preset of a ParaView colour-map JSON file.
    pub fn from_paraview_json(text: &str) -> Result<TransferFunction, TransferError> {
        Self::all_from_paraview_json(text, "<string>")?
            .into_iter()
            .next()
            .ok_or_else(|| perr("<string>", "the JSON list holds no preset"))
    }

    /// Loads a file: `.json` as ParaView JSON (its first preset), anything else as TOML. Errors
    /// name the path.
    pub fn load(path: &Path) -> Result<TransferFunction, TransferError> {
        Self::load_with_range(path).map(|(tf, _)| tf)
    }

    /// [`Self::load`], and the range a TOML file puts its nodes on (its `range` key), if it
    /// has one (a ParaView JSON preset never does).
    pub fn load_with_range(
        path: &Path,
    ) -> Result<(TransferFunction, Option<(f64, f64)>), TransferError> {
        let origin = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| perr(&origin, e.to_string()))?;
        let is_json = path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("json"));
        if is_json {
            Self::all_from_paraview_json(&text, &origin)?
                .into_iter()
                .next()
                .map(|tf| (tf, None))
                .ok_or_else(|| perr(&origin, "the JSON list holds no preset"))
        } else {
            Self::toml_with_range(&text, &origin)
        }
    }
}

fn numbers(
    p: &serde_json::Value,
    key: &str,
    origin: &str,
) -> Result<Option<Vec<f64>>, TransferError> {
    let Some(v) = p.get(key) else { return Ok(None) };
    let arr = v
        .as_array()
        .ok_or_else(|| perr(origin, format!("{key}: expected a list of numbers")))?;
    arr.iter()
        .enumerate()
        .map(|(i, x)| {
            x.as_f64()
                .ok_or_else(|| perr(origin, format!("{key}[{i}]: expected a number, got {x}")))
        })
        .collect::<Result<Vec<_>, _>>()
        .map(Some)
}

/// A flat ParaView list (`RGBPoints`, `Points`) as rows of four numbers.
fn rows_of_four(origin: &str, key: &str, v: &[f64]) -> Result<Vec<Vec<f64>>, TransferError> {
    if v.is_empty() || !v.len().is_multiple_of(4) {
        return Err(perr(
            origin,
            format!("{key}: {} numbers is not a positive multiple of 4", v.len()),
        ));
    }
    Ok(v.chunks_exact(4).map(<[f64]>::to_vec).collect())
}

fn paraview_preset(p: &serde_json::Value, origin: &str) -> Result<TransferFunction, TransferError> {
    if !p.is_object() {
        return Err(perr(origin, "expected an object"));
    }
    let name = p
        .get("Name")
        .and_then(|n| n.as_str())
        .unwrap_or("")
        .to_string();
    let space = match p.get("ColorSpace").and_then(|s| s.as_str()) {
        Some(s) => space_of(origin, "ColorSpace", s)?,
        None => ColorSpace::Rgb,
    };
    let Some(rgb) = numbers(p, "RGBPoints", origin)? else {
        let what = if p.get("IndexedColors").is_some() {
            "indexed (categorical) presets are not supported"
        } else {
            "missing RGBPoints"
        };
        return Err(perr(origin, what));
    };
    let rows = rows_of_four(origin, "RGBPoints", &rgb)?;
    let color = ColorMap {
        space,
        nodes: color_nodes(origin, &rows)?,
    };
    let opacity = match numbers(p, "Points", origin)? {
        Some(pts) => PiecewiseFunction {
            nodes: opacity_nodes(origin, &rows_of_four(origin, "Points", &pts)?)?,
        },
        None => {
            let lo = color.nodes.first().map_or(0.0, |n| n.x);
            let hi = color.nodes.last().map_or(1.0, |n| n.x);
            PiecewiseFunction::ramp(lo, hi)
        }
    };
    checked(
        origin,
        TransferFunction {
            name,
            color,
            opacity,
        },
    )
}
