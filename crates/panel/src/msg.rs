//! The panel's wire protocol: plain message types (no rendering types) in JSON, tagged by
//! `"type"`, and the validation every message from a page goes through before the job sees it.
//!
//! Page → job ([`ClientMsg`]): `set_tf`, `preset`, `load_tf`, `range`, `rescale`, `camera`,
//! `load_camera`, `lod`; each may carry an `id` that the job's reply (`applied` or `error`) echoes.
//! Job → page ([`ServerMsg`]): `hello` (static facts), `state` (the transfer function and
//! ranges), `status` (each frame), `applied`, `error`.

use serde::{Deserialize, Serialize};

/// Most opacity nodes a transfer function may have.
pub const MAX_OPACITY_NODES: usize = 256;
/// Most colour points a transfer function may have (ParaView's matplotlib maps have 256).
pub const MAX_COLOR_POINTS: usize = 1024;
/// Largest transfer-function or camera file text a page may send (bytes).
pub const MAX_FILE_TEXT: usize = 512 * 1024;
/// Largest message a page may send (bytes); larger frames are refused by the WebSocket layer.
pub const MAX_MESSAGE: usize = 1024 * 1024;

/// Interpolation space of the colour map.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum ColorSpace {
    #[serde(rename = "RGB")]
    Rgb,
    #[serde(rename = "HSV")]
    Hsv,
    Lab,
    Diverging,
}

fn half() -> f64 {
    0.5
}

/// A colour point: scalar x, RGB in 0..1, and the shape of the segment to its right.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ColorPoint {
    pub x: f64,
    pub r: f64,
    pub g: f64,
    pub b: f64,
    #[serde(default = "half")]
    pub midpoint: f64,
    #[serde(default)]
    pub sharpness: f64,
}

/// An opacity node: scalar x, opacity in 0..1, and the shape of the segment to its right
/// (ParaView's midpoint and sharpness).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OpacityNode {
    pub x: f64,
    pub opacity: f64,
    #[serde(default = "half")]
    pub midpoint: f64,
    #[serde(default)]
    pub sharpness: f64,
}

/// A whole transfer function as the page edits it: every node lies in `range`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TfSpec {
    #[serde(default)]
    pub name: String,
    pub color_space: ColorSpace,
    pub colors: Vec<ColorPoint>,
    pub opacity: Vec<OpacityNode>,
    pub range: [f64; 2],
}

/// A camera operation from the page.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum CameraOp {
    /// Back to the camera the job started with.
    Reset,
    /// Look along an axis (`+x` looks from −x towards +x, as ParaView's "Set view direction to
    /// +X"), then reset to fit the data.
    View {
        axis: Axis,
    },
    Azimuth {
        deg: f64,
    },
    Elevation {
        deg: f64,
    },
    /// Dolly by `factor` (> 1 moves closer), as vtkCamera::Dolly.
    Dolly {
        factor: f64,
    },
}

/// A view direction.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Axis {
    #[serde(rename = "+x")]
    PosX,
    #[serde(rename = "-x")]
    NegX,
    #[serde(rename = "+y")]
    PosY,
    #[serde(rename = "-y")]
    NegY,
    #[serde(rename = "+z")]
    PosZ,
    #[serde(rename = "-z")]
    NegZ,
}

impl Axis {
    /// The unit view direction and the view-up vector ParaView uses with it.
    pub fn direction_and_up(self) -> ([f64; 3], [f64; 3]) {
        match self {
            Axis::PosX => ([1.0, 0.0, 0.0], [0.0, 0.0, 1.0]),
            Axis::NegX => ([-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]),
            Axis::PosY => ([0.0, 1.0, 0.0], [0.0, 0.0, 1.0]),
            Axis::NegY => ([0.0, -1.0, 0.0], [0.0, 0.0, 1.0]),
            Axis::PosZ => ([0.0, 0.0, 1.0], [0.0, 1.0, 0.0]),
            Axis::NegZ => ([0.0, 0.0, -1.0], [0.0, 1.0, 0.0]),
        }
    }
}

/// A transfer-function file format.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TfFormat {
    /// Tessera's TOML (`--tf FILE.toml`).
    Toml,
    /// ParaView's colour-map preset JSON.
    Paraview,
}

/// What a page asks of the job.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum Command {
    /// Replace the transfer function.
    SetTf { tf: TfSpec },
    /// A built-in preset, rescaled to the current range.
    Preset { name: String },
    /// A transfer-function file's text, rescaled to the current range.
    LoadTf { format: TfFormat, text: String },
    /// Map the transfer function onto `min..max`.
    Range { min: f64, max: f64 },
    /// Map the transfer function onto the data's range.
    Rescale,
    /// `{"type":"camera","op":"reset"}`, `{"type":"camera","op":{"azimuth":{"deg":10}}}`, …
    Camera { op: CameraOp },
    /// A camera file's text: Tessera's TOML or a ParaView `.pvcc` (the job parses it).
    LoadCamera { text: String },
    /// Level of detail while interacting on or off.
    Lod { on: bool },
}

/// A page's message: a command and an optional id that the reply echoes.
#[derive(Clone, Debug, PartialEq)]
pub struct ClientMsg {
    pub id: Option<u64>,
    pub command: Command,
}

/// What one frame reports to the pages.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Status {
    /// Frames presented so far (the one this status describes).
    pub frame: u64,
    /// "full" or "reduced" (the level of detail this frame was rendered at).
    pub lod: String,
    /// Whether level of detail while interacting is enabled.
    pub lod_enabled: bool,
    pub frame_ms: f64,
    pub fps: f64,
    pub tets_per_s: f64,
    pub ranks: usize,
    pub tiles: usize,
}

/// Facts that do not change while the job runs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Hello {
    /// Built-in preset names the page may offer.
    pub presets: Vec<String>,
    /// The data's scalar range.
    pub data_range: [f64; 2],
    /// Histogram counts of the scalar over `data_range`, in equal bins.
    pub histogram: Vec<u64>,
    pub ranks: usize,
    pub tiles: usize,
    /// Wall size in pixels.
    pub wall: [u32; 2],
}

/// What the job sends to pages.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum ServerMsg {
    Hello(Hello),
    /// The current transfer function (after any change, and on connecting).
    State {
        tf: TfSpec,
    },
    Status(Status),
    /// Message `id` took effect; frame `frame` is the first to show it.
    Applied {
        id: Option<u64>,
        frame: u64,
    },
    /// Message `id` was refused.
    Error {
        id: Option<u64>,
        message: String,
    },
}

/// Why a message was refused.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum MsgError {
    #[error("malformed message: {0}")]
    Malformed(String),
    #[error("invalid message: {0}")]
    Invalid(String),
}

fn invalid(msg: impl Into<String>) -> MsgError {
    MsgError::Invalid(msg.into())
}

fn finite(what: &str, v: f64) -> Result<(), MsgError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(invalid(format!("{what} is not a finite number")))
    }
}

fn unit(what: &str, v: f64) -> Result<(), MsgError> {
    if (0.0..=1.0).contains(&v) {
        Ok(())
    } else {
        Err(invalid(format!("{what} = {v} is not in 0..1")))
    }
}

/// A finite range with min < max.
pub fn check_range(min: f64, max: f64) -> Result<(), MsgError> {
    finite("range min", min)?;
    finite("range max", max)?;
    if min < max {
        Ok(())
    } else {
        Err(invalid(format!("range [{min}, {max}] needs min < max")))
    }
}

/// Node positions: finite, non-decreasing, inside `range` (to a relative 1e-9).
fn check_xs(what: &str, xs: &[f64], range: [f64; 2]) -> Result<(), MsgError> {
    let slack = (range[1] - range[0]).abs() * 1e-9;
    for (i, &x) in xs.iter().enumerate() {
        finite(&format!("{what} {i}: x"), x)?;
        if x < range[0] - slack || x > range[1] + slack {
            return Err(invalid(format!(
                "{what} {i}: x = {x} is outside the range [{}, {}]",
                range[0], range[1]
            )));
        }
        if i > 0 && x < xs[i - 1] {
            return Err(invalid(format!(
                "{what} {i}: x = {x} is less than the previous x = {}",
                xs[i - 1]
            )));
        }
    }
    Ok(())
}

fn check_count(what: &str, n: usize, max: usize) -> Result<(), MsgError> {
    if n == 0 || n > max {
        return Err(invalid(format!("{what}: {n} nodes, expected 1 to {max}")));
    }
    Ok(())
}

impl TfSpec {
    /// Counts, finite numbers, values in 0..1, nodes sorted and inside the range.
    pub fn validate(&self) -> Result<(), MsgError> {
        check_range(self.range[0], self.range[1])?;
        check_count("colors", self.colors.len(), MAX_COLOR_POINTS)?;
        check_count("opacity", self.opacity.len(), MAX_OPACITY_NODES)?;
        let xs: Vec<f64> = self.colors.iter().map(|c| c.x).collect();
        check_xs("colour point", &xs, self.range)?;
        let xs: Vec<f64> = self.opacity.iter().map(|c| c.x).collect();
        check_xs("opacity node", &xs, self.range)?;
        for (i, c) in self.colors.iter().enumerate() {
            for (name, v) in [
                ("r", c.r),
                ("g", c.g),
                ("b", c.b),
                ("midpoint", c.midpoint),
                ("sharpness", c.sharpness),
            ] {
                unit(&format!("colour point {i}: {name}"), v)?;
            }
        }
        for (i, n) in self.opacity.iter().enumerate() {
            for (name, v) in [
                ("opacity", n.opacity),
                ("midpoint", n.midpoint),
                ("sharpness", n.sharpness),
            ] {
                unit(&format!("opacity node {i}: {name}"), v)?;
            }
        }
        if self.name.len() > 256 {
            return Err(invalid("name longer than 256 bytes"));
        }
        Ok(())
    }
}

impl Command {
    /// The checks that need no knowledge of the job.
    pub fn validate(&self) -> Result<(), MsgError> {
        match self {
            Command::SetTf { tf } => tf.validate(),
            Command::Preset { name } if name.is_empty() || name.len() > 256 => {
                Err(invalid("preset name must have 1 to 256 bytes"))
            }
            Command::LoadTf { text, .. } | Command::LoadCamera { text }
                if text.len() > MAX_FILE_TEXT =>
            {
                Err(invalid(format!(
                    "file of {} bytes; at most {MAX_FILE_TEXT}",
                    text.len()
                )))
            }
            Command::Range { min, max } => check_range(*min, *max),
            Command::Camera { op } => match *op {
                CameraOp::Azimuth { deg } | CameraOp::Elevation { deg } => {
                    finite("deg", deg)?;
                    if deg.abs() > 360.0 {
                        return Err(invalid(format!("{deg} degrees: at most 360 either way")));
                    }
                    Ok(())
                }
                CameraOp::Dolly { factor } => {
                    finite("factor", factor)?;
                    if !(0.01..=100.0).contains(&factor) {
                        return Err(invalid(format!("dolly factor {factor} not in 0.01..100")));
                    }
                    Ok(())
                }
                CameraOp::Reset | CameraOp::View { .. } => Ok(()),
            },
            _ => Ok(()),
        }
    }
}

/// Parses and validates one text message from a page. On failure also returns the message's
/// `id` when it could be read, so that the error reply can name it.
pub fn parse_client(text: &str) -> Result<ClientMsg, (Option<u64>, MsgError)> {
    let value: serde_json::Value =
        serde_json::from_str(text).map_err(|e| (None, MsgError::Malformed(e.to_string())))?;
    let serde_json::Value::Object(mut obj) = value else {
        return Err((None, MsgError::Malformed("expected a JSON object".into())));
    };
    let id = match obj.remove("id") {
        None | Some(serde_json::Value::Null) => None,
        Some(v) => Some(
            v.as_u64()
                .ok_or((None, invalid("id must be a non-negative integer")))?,
        ),
    };
    let command: Command = serde_json::from_value(serde_json::Value::Object(obj))
        .map_err(|e| (id, MsgError::Malformed(e.to_string())))?;
    command.validate().map_err(|e| (id, e))?;
    Ok(ClientMsg { id, command })
}

impl ServerMsg {
    /// The JSON text.
    pub fn to_json(&self) -> String {
        // Serialising these plain types cannot fail (string keys, no maps of other keys);
        // non-finite floats become null.
        serde_json::to_string(self).unwrap_or_else(|e| {
            format!(r#"{{"type":"error","id":null,"message":"cannot encode: {e}"}}"#)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tf() -> TfSpec {
        TfSpec {
            name: "t".into(),
            color_space: ColorSpace::Lab,
            colors: vec![
                ColorPoint {
                    x: 0.0,
                    r: 0.0,
                    g: 0.0,
                    b: 1.0,
                    midpoint: 0.5,
                    sharpness: 0.0,
                },
                ColorPoint {
                    x: 2.0,
                    r: 1.0,
                    g: 0.0,
                    b: 0.0,
                    midpoint: 0.5,
                    sharpness: 0.0,
                },
            ],
            opacity: vec![
                OpacityNode {
                    x: 0.0,
                    opacity: 0.0,
                    midpoint: 0.5,
                    sharpness: 0.0,
                },
                OpacityNode {
                    x: 2.0,
                    opacity: 1.0,
                    midpoint: 0.25,
                    sharpness: 0.75,
                },
            ],
            range: [0.0, 2.0],
        }
    }

    #[test]
    fn set_tf_round_trips_through_json() {
        let cmd = Command::SetTf { tf: tf() };
        let mut v = serde_json::to_value(&cmd).unwrap();
        v["id"] = 7.into();
        let m = parse_client(&v.to_string()).unwrap();
        assert_eq!(m.id, Some(7));
        assert_eq!(m.command, cmd);
    }

    #[test]
    fn page_spelling_of_commands_parses() {
        let m = parse_client(r#"{"type":"camera","op":{"view":{"axis":"-z"}},"id":3}"#).unwrap();
        assert_eq!(
            m.command,
            Command::Camera {
                op: CameraOp::View { axis: Axis::NegZ }
            }
        );
        let m = parse_client(r#"{"type":"camera","op":{"dolly":{"factor":1.5}}}"#).unwrap();
        assert_eq!(m.id, None);
        assert_eq!(
            m.command,
            Command::Camera {
                op: CameraOp::Dolly { factor: 1.5 }
            }
        );
        let m = parse_client(r#"{"type":"camera","op":"reset"}"#).unwrap();
        assert_eq!(
            m.command,
            Command::Camera {
                op: CameraOp::Reset
            }
        );
        let m = parse_client(r#"{"type":"lod","on":false}"#).unwrap();
        assert_eq!(m.command, Command::Lod { on: false });
        let m = parse_client(r#"{"type":"load_camera","text":"<PVCameraConfiguration/>","id":9}"#)
            .unwrap();
        assert_eq!(
            (m.id, m.command),
            (
                Some(9),
                Command::LoadCamera {
                    text: "<PVCameraConfiguration/>".into()
                }
            )
        );
        // Opacity nodes may leave out midpoint and sharpness: ParaView's defaults.
        let m = parse_client(
            r#"{"type":"set_tf","tf":{"color_space":"RGB","colors":[{"x":0,"r":1,"g":1,"b":1}],
                "opacity":[{"x":0,"opacity":0.5}],"range":[0,1]}}"#,
        )
        .unwrap();
        let Command::SetTf { tf } = m.command else {
            panic!("not set_tf")
        };
        assert_eq!(tf.opacity[0].midpoint, 0.5);
        assert_eq!(tf.opacity[0].sharpness, 0.0);
    }

    #[test]
    fn malformed_and_invalid_messages_are_refused_with_their_id() {
        assert!(matches!(
            parse_client("{not json"),
            Err((None, MsgError::Malformed(_)))
        ));
        assert!(matches!(
            parse_client("[1,2]"),
            Err((None, MsgError::Malformed(_)))
        ));
        assert!(matches!(
            parse_client(r#"{"type":"warp","id":4}"#),
            Err((Some(4), MsgError::Malformed(_)))
        ));
        let e = parse_client(r#"{"type":"range","min":3,"max":1,"id":5}"#).unwrap_err();
        assert_eq!(e.0, Some(5));
        assert!(e.1.to_string().contains("min < max"), "{}", e.1);
        // JSON has no NaN; 1e999 parses as infinity in some parsers, serde_json refuses it.
        assert!(parse_client(r#"{"type":"camera","op":{"azimuth":{"deg":1e999}}}"#).is_err());
        assert!(parse_client(r#"{"type":"camera","op":{"azimuth":{"deg":720}}}"#).is_err());
        assert!(parse_client(r#"{"type":"camera","op":{"dolly":{"factor":0}}}"#).is_err());
        assert!(parse_client(r#"{"type":"lod","on":true,"extra":1}"#).is_err());
        let big = serde_json::json!({"type": "load_camera", "text": "x".repeat(MAX_FILE_TEXT + 1)});
        let e = parse_client(&big.to_string()).unwrap_err().1.to_string();
        assert!(e.contains("at most"), "{e}");
    }

    #[test]
    fn transfer_function_checks_name_the_node() {
        let mut t = tf();
        t.opacity[1].x = -1.0;
        let e = t.validate().unwrap_err().to_string();
        assert!(e.contains("opacity node 1") && e.contains("outside"), "{e}");
        let mut t = tf();
        t.colors.swap(0, 1);
        let e = t.validate().unwrap_err().to_string();
        assert!(e.contains("colour point 1") && e.contains("less"), "{e}");
        let mut t = tf();
        t.opacity[0].opacity = 1.5;
        assert!(t
            .validate()
            .unwrap_err()
            .to_string()
            .contains("opacity node 0"));
        let mut t = tf();
        t.colors[1].g = f64::NAN;
        assert!(t.validate().is_err());
        let mut t = tf();
        t.opacity = vec![t.opacity[0]; MAX_OPACITY_NODES + 1];
        assert!(t.validate().unwrap_err().to_string().contains("257 nodes"));
        let mut t = tf();
        t.opacity.clear();
        assert!(t.validate().is_err());
        assert!(tf().validate().is_ok());
    }
}
