//! ParaView camera files (`.pvcc`, what ParaView's "Save Camera" writes and "Load Camera"
//! reads): read into a [`Camera`] and written from one, so that a view set up in ParaView
//! renders the same on the wall and a view found on the wall opens in ParaView.
//!
//! The file is XML: a `<PVCameraConfiguration>` root holding one `<Proxy>` of the render
//! view, whose `<Property name=… number_of_elements=…>` children hold `<Element index=…
//! value=…/>`. The camera is CameraPosition, CameraFocalPoint and CameraViewUp (required),
//! CameraViewAngle, CameraParallelScale and CameraParallelProjection (defaults as
//! [`Camera::default`]); the interaction-only CenterOfRotation and RotationFactor, and any
//! other property, are ignored.

use crate::camera::{Camera, CameraError};
use crate::{line_col, one_line};
use glam::DVec3;
use quick_xml::events::{BytesStart, Event};

/// The root element ParaView writes and checks.
const ROOT: &str = "PVCameraConfiguration";

/// The camera properties read, with their element counts.
const PROPERTIES: [(&str, usize); 6] = [
    ("CameraPosition", 3),
    ("CameraFocalPoint", 3),
    ("CameraViewUp", 3),
    ("CameraViewAngle", 1),
    ("CameraParallelScale", 1),
    ("CameraParallelProjection", 1),
];

/// One camera property being read: its slot in [`PROPERTIES`], its values by index, and where
/// its start tag is (for errors).
struct Open {
    slot: usize,
    values: [Option<f64>; 3],
    at: usize,
}

/// An error at byte `at` of `text`, as "line L, column C: msg".
fn err_at(text: &str, at: usize, msg: impl std::fmt::Display) -> CameraError {
    let (line, column) = line_col(text, at);
    CameraError::Pvcc(format!(
        "line {line}, column {column}: {}",
        one_line(&msg.to_string())
    ))
}

/// The attributes of `e` as (name, value) pairs.
fn attributes(
    text: &str,
    e: &BytesStart<'_>,
    at: usize,
) -> Result<Vec<(String, String)>, CameraError> {
    let mut out = Vec::new();
    for a in e.attributes() {
        let a = a.map_err(|x| err_at(text, at, format!("malformed XML: {x}")))?;
        let value = a
            .unescape_value()
            .map_err(|x| err_at(text, at, format!("malformed XML: {x}")))?;
        out.push((
            String::from_utf8_lossy(a.key.as_ref()).into_owned(),
            value.into_owned(),
        ));
    }
    Ok(out)
}

fn attr<'a>(attrs: &'a [(String, String)], key: &str) -> Option<&'a str> {
    attrs
        .iter()
        .find(|(k, _)| k == key)
        .map(|(_, v)| v.as_str())
}

/// The attribute `key` of the element at `at`, parsed; an error names the element and key.
fn number<T: std::str::FromStr>(
    text: &str,
    attrs: &[(String, String)],
    elem: &str,
    key: &str,
    at: usize,
) -> Result<T, CameraError> {
    let v = attr(attrs, key)
        .ok_or_else(|| err_at(text, at, format!("<{elem}> has no {key} attribute")))?;
    v.trim()
        .parse()
        .map_err(|_| err_at(text, at, format!("<{elem}> {key}=\"{v}\" is not a number")))
}

impl Camera {
    /// Reads a ParaView camera file (see the module documentation); the result is validated.
    /// Errors name the line and column.
    pub fn from_pvcc(text: &str) -> Result<Camera, CameraError> {
        let mut reader = quick_xml::Reader::from_str(text);
        // Element names from the root down to the current one.
        let mut path: Vec<String> = Vec::new();
        let mut found: [Option<[f64; 3]>; 6] = [None; 6];
        let mut open: Option<Open> = None;
        let mut proxies = 0usize;
        let mut seen_root = false;
        loop {
            let at = reader.buffer_position() as usize;
            let ev = reader.read_event().map_err(|e| {
                err_at(
                    text,
                    reader.error_position() as usize,
                    format!("malformed XML: {e}"),
                )
            })?;
            let (e, empty) = match ev {
                Event::Start(e) => (e, false),
                Event::Empty(e) => (e, true),
                Event::End(_) => {
                    if path.len() == 3 {
                        if let Some(o) = open.take() {
                            found[o.slot] = Some(complete(text, &o)?);
                        }
                    }
                    path.pop();
                    continue;
                }
                Event::Eof => break,
                _ => continue,
            };
            let name = String::from_utf8_lossy(e.name().as_ref()).into_owned();
            let parent = path.last().map(String::as_str);
            match (path.len(), parent) {
                (0, _) if name != ROOT => {
                    let msg = format!("the root element is <{name}>, not <{ROOT}>");
                    return Err(err_at(text, at, msg + ": not a ParaView camera file"));
                }
                (0, _) if seen_root => return Err(err_at(text, at, "a second root element")),
                (0, _) => seen_root = true,
                (1, _) if name == "Proxy" => {
                    proxies += 1;
                    if proxies > 1 {
                        return Err(err_at(
                            text,
                            at,
                            "more than one <Proxy>: one camera per file",
                        ));
                    }
                }
                (2, Some("Proxy")) if name == "Property" => {
                    let attrs = attributes(text, &e, at)?;
                    let pname = attr(&attrs, "name").unwrap_or("");
                    if let Some(slot) = PROPERTIES.iter().position(|(n, _)| *n == pname) {
                        let want = PROPERTIES[slot].1;
                        let n: usize = number(text, &attrs, "Property", "number_of_elements", at)?;
                        if n != want {
                            return Err(err_at(
                                text,
                                at,
                                format!("{pname} has number_of_elements=\"{n}\", expected {want}"),
                            ));
                        }
                        if found[slot].is_some() {
                            return Err(err_at(text, at, format!("{pname} is given twice")));
                        }
                        let o = Open {
                            slot,
                            values: [None; 3],
                            at,
                        };
                        if empty {
                            found[slot] = Some(complete(text, &o)?);
                        } else {
                            open = Some(o);
                        }
                    }
                }
                (3, Some("Property")) if name == "Element" => {
                    if let Some(o) = open.as_mut() {
                        let attrs = attributes(text, &e, at)?;
                        let (pname, want) = PROPERTIES[o.slot];
                        let i: usize = number(text, &attrs, "Element", "index", at)?;
                        if i >= want {
                            return Err(err_at(
                                text,
                                at,
                                format!("{pname} element index {i} is out of range 0..{want}"),
                            ));
                        }
                        let v: f64 = number(text, &attrs, "Element", "value", at)?;
                        o.values[i] = Some(v);
                    }
                }
                _ => {}
            }
            if !empty {
                path.push(name);
            }
        }
        if let Some(last) = path.last() {
            return Err(err_at(
                text,
                text.len(),
                format!("malformed XML: the file ends inside <{last}>"),
            ));
        }
        if !seen_root {
            let why = if text.trim().is_empty() {
                "empty file"
            } else {
                "no XML element"
            };
            return Err(CameraError::Pvcc(why.into()));
        }
        let need = |slot: usize| {
            found[slot]
                .ok_or_else(|| CameraError::Pvcc(format!("no {} property", PROPERTIES[slot].0)))
        };
        let d = Camera::default();
        let cam = Camera {
            position: DVec3::from(need(0)?),
            focal_point: DVec3::from(need(1)?),
            view_up: DVec3::from(need(2)?),
            view_angle: found[3].map_or(d.view_angle, |v| v[0]),
            parallel_scale: found[4].map_or(d.parallel_scale, |v| v[0]),
            parallel: match found[5].map(|v| v[0]) {
                None => d.parallel,
                Some(0.0) => false,
                Some(1.0) => true,
                Some(v) => {
                    return Err(CameraError::Pvcc(format!(
                        "CameraParallelProjection is {v}, expected 0 or 1"
                    )))
                }
            },
        };
        cam.validate()?;
        Ok(cam)
    }

    /// The camera as a ParaView camera file, in the layout ParaView 5.11 writes (ParaView's
    /// "Load Camera" reads it; [`Camera::from_pvcc`] reads it back exactly).
    pub fn to_pvcc(&self) -> String {
        let mut s = String::from(
            "<?xml version=\"1.0\"?>\n\
             <PVCameraConfiguration description=\"ParaView camera configuration\" version=\"1.0\">\n  \
             <Proxy group=\"views\" type=\"RenderView\" id=\"0\" servers=\"21\">\n",
        );
        let v3 = |v: DVec3| vec![v.x, v.y, v.z];
        let props: [(&str, Vec<f64>); 6] = [
            ("CameraPosition", v3(self.position)),
            ("CameraFocalPoint", v3(self.focal_point)),
            ("CameraViewUp", v3(self.view_up)),
            ("CameraViewAngle", vec![self.view_angle]),
            ("CameraParallelScale", vec![self.parallel_scale]),
            (
                "CameraParallelProjection",
                vec![f64::from(u8::from(self.parallel))],
            ),
        ];
        for (name, values) in props {
            s.push_str(&format!(
                "    <Property name=\"{name}\" id=\"0.{name}\" number_of_elements=\"{}\">\n",
                values.len()
            ));
            for (i, v) in values.iter().enumerate() {
                // `{:?}` is the shortest text that reads back to the same f64.
                s.push_str(&format!("      <Element index=\"{i}\" value=\"{v:?}\"/>\n"));
            }
            if name == "CameraParallelProjection" {
                s.push_str(&format!(
                    "      <Domain name=\"bool\" id=\"0.{name}.bool\"/>\n"
                ));
            }
            s.push_str("    </Property>\n");
        }
        s.push_str("  </Proxy>\n</PVCameraConfiguration>\n");
        s
    }

    /// A camera file of either kind Tessera reads: a ParaView `.pvcc` (XML: its first
    /// non-blank character is `<`) or Tessera's TOML ([`Camera::from_toml`]).
    pub fn from_file_text(text: &str) -> Result<Camera, CameraError> {
        if text.trim_start().starts_with('<') {
            Camera::from_pvcc(text)
        } else {
            Camera::from_toml(text)
        }
    }
}

/// The values of a finished property, every element given.
fn complete(text: &str, o: &Open) -> Result<[f64; 3], CameraError> {
    let (name, want) = PROPERTIES[o.slot];
    let mut out = [0.0; 3];
    for (i, (slot, v)) in out.iter_mut().zip(o.values).take(want).enumerate() {
        *slot = v.ok_or_else(|| err_at(text, o.at, format!("{name} has no element {i}")))?;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// What ParaView 5.11 (Debian) wrote for a view set from pvpython: see
    /// `tests/data/README.md` for the command.
    const PARAVIEW: &str = include_str!("../tests/data/paraview-5.11.pvcc");

    #[test]
    fn reads_what_paraview_writes() {
        let c = Camera::from_pvcc(PARAVIEW).unwrap();
        assert_eq!(c.position, DVec3::new(3.5, -2.25, 7.125));
        assert_eq!(c.focal_point, DVec3::new(0.5, 0.25, -0.75));
        assert_eq!(c.view_up, DVec3::new(0.0, 0.96, 0.28));
        assert_eq!(c.view_angle, 22.5);
        assert_eq!(c.parallel_scale, 1.75);
        assert!(!c.parallel);
        let par = PARAVIEW.replace(
            "CameraParallelProjection\" number_of_elements=\"1\">\n      <Element index=\"0\" value=\"0\"",
            "CameraParallelProjection\" number_of_elements=\"1\">\n      <Element index=\"0\" value=\"1\"",
        );
        assert_ne!(par, PARAVIEW);
        assert!(Camera::from_pvcc(&par).unwrap().parallel);
        // Either kind through the one entry point.
        assert_eq!(Camera::from_file_text(PARAVIEW).unwrap(), c);
        assert_eq!(Camera::from_file_text(&c.to_toml()).unwrap(), c);
    }

    #[test]
    fn writes_what_it_reads_back_exactly() {
        let c = Camera {
            position: DVec3::new(0.1 + 0.2, -1e-7, 12345678.9),
            focal_point: DVec3::new(1.0 / 3.0, 2.0f64.sqrt(), -0.0),
            view_up: DVec3::new(0.0, 0.0, 1.0),
            view_angle: 17.25,
            parallel: true,
            parallel_scale: 1e300,
        };
        let text = c.to_pvcc();
        assert_eq!(Camera::from_pvcc(&text).unwrap(), c);
        // The same layout as ParaView's file: line for line, but for ids and values.
        let shape = |t: &str| -> Vec<String> {
            t.lines()
                .filter(|l| !l.contains("CenterOfRotation") && !l.contains("RotationFactor"))
                .map(|l| {
                    l.split(" id=")
                        .next()
                        .unwrap_or("")
                        .split(" value=")
                        .next()
                        .unwrap_or("")
                        .to_string()
                })
                .collect()
        };
        let theirs: Vec<String> = {
            // ParaView's file without its two interaction properties (3 + 1 elements).
            let mut out = Vec::new();
            let mut skip = 0;
            for l in PARAVIEW.lines() {
                if l.contains("\"CenterOfRotation\"") {
                    skip = 5;
                } else if l.contains("\"RotationFactor\"") {
                    skip = 3;
                }
                if skip > 0 {
                    skip -= 1;
                    continue;
                }
                out.push(l.to_string());
            }
            shape(&out.join("\n"))
        };
        assert_eq!(shape(&text), theirs);
    }

    #[test]
    fn truncated_and_corrupted_files_give_one_line_never_a_panic() {
        let bytes = PARAVIEW.as_bytes();
        let one_line = |text: &str| {
            if let Err(e) = Camera::from_pvcc(text) {
                let e = e.to_string();
                assert!(!e.contains('\n') && !e.is_empty(), "{e:?}");
            }
        };
        for end in 0..bytes.len() {
            one_line(&String::from_utf8_lossy(&bytes[..end]));
        }
        // Every byte replaced by a few characters that matter to XML and numbers.
        let mut ok = 0;
        for at in (0..bytes.len()).step_by(3) {
            for c in [b'<', b'>', b'"', b'/', b'x', b'9', b' '] {
                let mut b = bytes.to_vec();
                b[at] = c;
                let text = String::from_utf8_lossy(&b);
                one_line(&text);
                ok += Camera::from_pvcc(&text).is_ok() as usize;
            }
        }
        // Some replacements (inside ids, descriptions, whitespace) leave a valid camera.
        assert!(ok > 100, "{ok}");
    }

    #[test]
    fn bad_files_are_one_line_naming_the_place() {
        let cases: [(&str, &str); 9] = [
            ("", "empty file"),
            ("<VTKFile/>", "line 1, column 1: the root element is <VTKFile>"),
            ("<PVCameraConfiguration><Proxy>", "malformed XML"),
            ("<PVCameraConfiguration>\n<Proxy>\n</Proxy>\n</PVCameraConfiguration>", "no CameraPosition property"),
            (
                "<PVCameraConfiguration><Proxy>\n  <Property name=\"CameraPosition\" number_of_elements=\"2\"/>",
                "line 2, column 3: CameraPosition has number_of_elements=\"2\", expected 3",
            ),
            (
                "<PVCameraConfiguration><Proxy><Property name=\"CameraViewAngle\" number_of_elements=\"1\">\n<Element index=\"1\" value=\"3\"/>",
                "line 2, column 1: CameraViewAngle element index 1 is out of range 0..1",
            ),
            (
                "<PVCameraConfiguration><Proxy><Property name=\"CameraViewAngle\" number_of_elements=\"1\">\n<Element index=\"0\" value=\"wide\"/>",
                "line 2, column 1: <Element> value=\"wide\" is not a number",
            ),
            (
                "<PVCameraConfiguration><Proxy><Property name=\"CameraFocalPoint\" number_of_elements=\"3\"><Element index=\"0\" value=\"1\"/></Property></Proxy></PVCameraConfiguration>",
                "CameraFocalPoint has no element 1",
            ),
            (
                "<PVCameraConfiguration><Proxy/><Proxy/></PVCameraConfiguration>",
                "more than one <Proxy>",
            ),
        ];
        for (text, want) in cases {
            let e = Camera::from_pvcc(text).unwrap_err().to_string();
            assert!(e.contains(want), "{text:?}: {e}");
            assert!(!e.contains('\n'), "{e}");
        }
        // Values that make no view are refused by the camera's own check.
        let same = PARAVIEW
            .replace("value=\"3.5\"", "value=\"0.5\"")
            .replace("value=\"-2.25\"", "value=\"0.25\"")
            .replace("value=\"7.125\"", "value=\"-0.75\"");
        let e = Camera::from_pvcc(&same).unwrap_err().to_string();
        assert!(e.contains("position equals focal_point"), "{e}");
        let odd = PARAVIEW.replace(
            "CameraParallelProjection\" number_of_elements=\"1\">\n      <Element index=\"0\" value=\"0\"",
            "CameraParallelProjection\" number_of_elements=\"1\">\n      <Element index=\"0\" value=\"2\"",
        );
        let e = Camera::from_pvcc(&odd).unwrap_err().to_string();
        assert!(e.contains("expected 0 or 1"), "{e}");
    }
}
