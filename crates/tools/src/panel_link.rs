//! The link between the browser panel (plain messages, `panel` crate) and the running display
//! loop: conversions to and from the renderer's transfer functions and the camera, and the
//! controller's per-frame handling of the panel's events.
//!
//! Each frame the controller takes the panel's events ([`PanelLink::take`]): camera and LOD
//! changes go straight into its [`display::Controller`] (whose camera every rank gets anyway);
//! a changed transfer function and a screenshot request go into a [`Sync`] that the loop
//! broadcasts to every rank before rendering, so that all ranks draw the frame with the same
//! function. Every rank (the controller included) applies the decoded broadcast, so the
//! function is the same bit for bit everywhere.

use anyhow::{anyhow, Context, Result};
use geom::camera::Camera;
use geom::{Aabb, DVec3};
use panel::{CameraOp, Command, Event, Export, ExportReply, Panel, TfFormat, TfSpec};
use renderer::transfer::{
    ColorMap, ColorNode, ColorSpace, OpacityNode, PiecewiseFunction, TransferFunction,
};
use serde::{Deserialize, Serialize};

/// Bins of the scalar histogram the page draws under the opacity curve.
pub const HISTOGRAM_BINS: usize = 64;

pub fn space_to_panel(s: ColorSpace) -> panel::ColorSpace {
    match s {
        ColorSpace::Rgb => panel::ColorSpace::Rgb,
        ColorSpace::Hsv => panel::ColorSpace::Hsv,
        ColorSpace::Lab => panel::ColorSpace::Lab,
        ColorSpace::Diverging => panel::ColorSpace::Diverging,
    }
}

pub fn space_from_panel(s: panel::ColorSpace) -> ColorSpace {
    match s {
        panel::ColorSpace::Rgb => ColorSpace::Rgb,
        panel::ColorSpace::Hsv => ColorSpace::Hsv,
        panel::ColorSpace::Lab => ColorSpace::Lab,
        panel::ColorSpace::Diverging => ColorSpace::Diverging,
    }
}

/// The page's view of `tf`: its nodes over its own range.
pub fn tf_to_spec(tf: &TransferFunction) -> TfSpec {
    let (lo, hi) = tf.range();
    let (lo, hi) = renderer::transfer::adjust_range(lo, hi);
    TfSpec {
        name: tf.name.clone(),
        color_space: space_to_panel(tf.color.space),
        colors: tf
            .color
            .nodes
            .iter()
            .map(|n| panel::ColorPoint {
                x: n.x,
                r: n.rgb[0],
                g: n.rgb[1],
                b: n.rgb[2],
                midpoint: n.midpoint,
                sharpness: n.sharpness,
            })
            .collect(),
        opacity: tf
            .opacity
            .nodes
            .iter()
            .map(|n| panel::OpacityNode {
                x: n.x,
                opacity: n.y,
                midpoint: n.midpoint,
                sharpness: n.sharpness,
            })
            .collect(),
        range: [lo, hi],
    }
}

/// The renderer's function for a page's (already validated) spec, checked again by the
/// renderer's rules.
pub fn spec_to_tf(spec: &TfSpec) -> Result<TransferFunction> {
    let tf = TransferFunction {
        name: spec.name.clone(),
        color: ColorMap {
            space: space_from_panel(spec.color_space),
            nodes: spec
                .colors
                .iter()
                .map(|c| ColorNode {
                    x: c.x,
                    rgb: [c.r, c.g, c.b],
                    midpoint: c.midpoint,
                    sharpness: c.sharpness,
                })
                .collect(),
        },
        opacity: PiecewiseFunction {
            nodes: spec
                .opacity
                .iter()
                .map(|n| OpacityNode {
                    x: n.x,
                    y: n.opacity,
                    midpoint: n.midpoint,
                    sharpness: n.sharpness,
                })
                .collect(),
        },
    };
    tf.validate()?;
    Ok(tf)
}

/// A file's text as a transfer function (a ParaView file's first preset).
pub fn parse_tf(format: TfFormat, text: &str) -> Result<TransferFunction> {
    Ok(match format {
        TfFormat::Toml => TransferFunction::from_toml_named(text, "the loaded file")?,
        TfFormat::Paraview => TransferFunction::all_from_paraview_json(text, "the loaded file")?
            .into_iter()
            .next()
            .ok_or_else(|| anyhow!("the loaded file holds no preset"))?,
    })
}

/// Applies a camera operation from the page. `base` is the camera the job started with.
pub fn apply_camera(op: &CameraOp, cam: &mut Camera, base: &Camera, bounds: &Aabb, aspect: f64) {
    match *op {
        CameraOp::Reset => *cam = *base,
        CameraOp::View { axis } => {
            let (d, up) = axis.direction_and_up();
            let d = DVec3::from_array(d);
            cam.position = cam.focal_point - d * cam.distance().max(1e-12);
            cam.view_up = DVec3::from_array(up);
            cam.reset(bounds, aspect);
        }
        CameraOp::Azimuth { deg } => {
            cam.azimuth(deg);
            cam.orthogonalize_view_up();
        }
        CameraOp::Elevation { deg } => {
            cam.elevation(deg);
            cam.orthogonalize_view_up();
        }
        CameraOp::Dolly { factor } if cam.parallel => cam.zoom(factor),
        CameraOp::Dolly { factor } => cam.dolly(factor),
    }
}

/// What the controller broadcasts to every rank each frame when the panel is on.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Sync {
    /// A new transfer function for this frame.
    pub tf: Option<TransferFunction>,
    /// Stitch this frame's wall on the controller (for a screenshot).
    pub screenshot: bool,
}

impl Sync {
    /// Nothing to do is an empty buffer.
    pub fn encode(&self) -> Result<Vec<u8>> {
        if *self == Sync::default() {
            return Ok(Vec::new());
        }
        Ok(serde_json::to_vec(self)?)
    }

    pub fn decode(bytes: &[u8]) -> Result<Sync> {
        if bytes.is_empty() {
            return Ok(Sync::default());
        }
        serde_json::from_slice(bytes).context("panel changes from the controller")
    }
}

/// What [`PanelLink::take`] needs to know of the job.
#[derive(Clone, Copy, Debug)]
pub struct JobView<'a> {
    /// The function the frames use now.
    pub tf: &'a TransferFunction,
    pub data_range: (f64, f64),
    pub base_camera: Camera,
    pub bounds: Aabb,
    pub aspect: f64,
}

/// The panel as the controller's display loop drives it.
pub struct PanelLink {
    panel: Panel,
    /// Screenshot requests waiting for the frame being rendered.
    shots: Vec<ExportReply>,
}

impl PanelLink {
    /// Starts the panel's servers and publishes the job's function.
    pub fn start(addr: Option<&str>, hello: panel::Hello, tf: &TransferFunction) -> Result<Self> {
        let panel = Panel::start(addr, hello)?;
        panel.set_state(tf_to_spec(tf));
        Ok(PanelLink {
            panel,
            shots: Vec::new(),
        })
    }

    pub fn url(&self) -> String {
        self.panel.url()
    }

    /// Handles every event that arrived: camera and LOD go to `ctl` now; the rest comes back
    /// as the [`Sync`] to broadcast. `frame` is the number the coming frame will have.
    pub fn take(&mut self, job: JobView<'_>, ctl: &mut display::Controller, frame: u64) -> Sync {
        let mut sync = Sync::default();
        for ev in self.panel.poll() {
            match ev {
                Event::Command { command, reply } => {
                    let current = sync.tf.as_ref().unwrap_or(job.tf);
                    let done = self.command(&command, current, &job, ctl).and_then(|t| {
                        // A file or preset may hold more nodes than a page may send back.
                        if let Some(tf) = &t {
                            tf_to_spec(tf).validate()?;
                        }
                        Ok(t)
                    });
                    match done {
                        Ok(Some(tf)) => {
                            sync.tf = Some(tf);
                            reply.applied(frame);
                        }
                        Ok(None) => reply.applied(frame),
                        Err(e) => reply.error(format!("{e:#}")),
                    }
                }
                Event::Export { what, reply } => {
                    let tf = sync.tf.as_ref().unwrap_or(job.tf);
                    match what {
                        Export::TfToml => reply.send(Ok(tf.to_toml().into_bytes())),
                        Export::TfJson => reply.send(Ok(tf.to_paraview_json().into_bytes())),
                        Export::Screenshot => {
                            sync.screenshot = true;
                            self.shots.push(reply);
                        }
                        Export::CameraToml => reply.send(Ok(ctl.camera.to_toml().into_bytes())),
                        Export::CameraPvcc => reply.send(Ok(ctl.camera.to_pvcc().into_bytes())),
                    }
                }
            }
        }
        sync
    }

    /// One command: `Some(tf)` when it changes the transfer function.
    fn command(
        &self,
        c: &Command,
        current: &TransferFunction,
        job: &JobView<'_>,
        ctl: &mut display::Controller,
    ) -> Result<Option<TransferFunction>> {
        let (lo, hi) = current.range();
        let rescaled = |mut tf: TransferFunction, lo: f64, hi: f64| {
            tf.rescale(lo, hi);
            tf
        };
        Ok(match c {
            Command::SetTf { tf } => Some(spec_to_tf(tf)?),
            Command::Preset { name } => Some(rescaled(TransferFunction::preset(name)?, lo, hi)),
            Command::LoadTf { format, text } => Some(rescaled(parse_tf(*format, text)?, lo, hi)),
            Command::Range { min, max } => Some(rescaled(current.clone(), *min, *max)),
            Command::Rescale => {
                let (a, b) = job.data_range;
                Some(rescaled(current.clone(), a, b))
            }
            Command::Camera { op } => {
                apply_camera(
                    op,
                    &mut ctl.camera,
                    &job.base_camera,
                    &job.bounds,
                    job.aspect,
                );
                None
            }
            Command::LoadCamera { text } => {
                ctl.camera = Camera::from_file_text(text).context("camera file")?;
                None
            }
            Command::Lod { on } => {
                ctl.lod = *on;
                None
            }
        })
    }

    /// After the frame: answers the screenshot requests with the stitched wall (`shot`, RGBA8)
    /// and publishes the function when it changed.
    pub fn after_frame(
        &mut self,
        shot: Option<crate::render::WallImage>,
        changed: Option<&TransferFunction>,
    ) {
        if let Some(tf) = changed {
            self.panel.set_state(tf_to_spec(tf));
        }
        if self.shots.is_empty() {
            return;
        }
        let png = match shot {
            Some((w, h, px)) => encode_png(w, h, px).map_err(|e| format!("{e:#}")),
            None => Err("no screenshot was taken".to_string()),
        };
        for r in self.shots.drain(..) {
            r.send(png.clone());
        }
    }

    /// Pushes one frame's status to the pages.
    pub fn status(&self, s: panel::Status) {
        self.panel.push_status(s);
    }
}

/// RGBA8 rows as PNG bytes.
pub fn encode_png(w: u32, h: u32, px: Vec<u8>) -> Result<Vec<u8>> {
    let img = image::RgbaImage::from_raw(w, h, px)
        .ok_or_else(|| anyhow!("screenshot: pixel count does not match {w}x{h}"))?;
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Png)?;
    Ok(out.into_inner())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spec_round_trips_every_preset() {
        for name in renderer::presets::NAMES {
            let mut tf = TransferFunction::preset(name).unwrap();
            tf.rescale(-2.0, 5.0);
            tf.opacity.nodes[0].midpoint = 0.3;
            tf.opacity.nodes[0].sharpness = 0.6;
            let spec = tf_to_spec(&tf);
            assert_eq!(spec.range, [-2.0, 5.0]);
            spec.validate().unwrap();
            assert_eq!(spec_to_tf(&spec).unwrap(), tf, "{name}");
        }
    }

    #[test]
    fn renderer_rules_apply_to_specs() {
        let mut spec = tf_to_spec(&TransferFunction::preset("jet").unwrap());
        spec.opacity[0].opacity = 2.0;
        assert!(spec_to_tf(&spec).is_err());
    }

    #[test]
    fn sync_is_empty_when_idle_and_round_trips() {
        assert!(Sync::default().encode().unwrap().is_empty());
        assert_eq!(Sync::decode(&[]).unwrap(), Sync::default());
        let s = Sync {
            tf: Some(TransferFunction::preset("viridis").unwrap()),
            screenshot: true,
        };
        let back = Sync::decode(&s.encode().unwrap()).unwrap();
        assert!(back.screenshot);
        assert_eq!(back.tf.unwrap().name, "Viridis (matplotlib)");
        assert!(Sync::decode(b"{oops").is_err());
    }

    #[test]
    fn axis_views_look_along_the_axis() {
        let bounds = Aabb::new(DVec3::ZERO, DVec3::new(2.0, 2.0, 2.0));
        let mut base = Camera::default();
        base.reset(&bounds, 1.0);
        let mut cam = base;
        apply_camera(
            &CameraOp::View {
                axis: panel::Axis::PosX,
            },
            &mut cam,
            &base,
            &bounds,
            1.0,
        );
        let d = cam.direction();
        assert!((d - DVec3::X).length() < 1e-12, "{d:?}");
        assert!((cam.focal_point - DVec3::ONE).length() < 1e-12);
        apply_camera(
            &CameraOp::Azimuth { deg: 90.0 },
            &mut cam,
            &base,
            &bounds,
            1.0,
        );
        assert!((cam.direction() - DVec3::X).length() > 1.0);
        let before = cam.distance();
        apply_camera(
            &CameraOp::Dolly { factor: 2.0 },
            &mut cam,
            &base,
            &bounds,
            1.0,
        );
        assert!((cam.distance() - before / 2.0).abs() < 1e-9);
        apply_camera(&CameraOp::Reset, &mut cam, &base, &bounds, 1.0);
        assert_eq!(cam, base);
    }
}
