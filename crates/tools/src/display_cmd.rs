//! `tessera display` and `tessera view`: render and composite frame after frame, show each tile
//! in its window with swap lock, and let the controller tile's user (or `--script`) move the
//! camera.
//!
//! Per frame: the controller rank polls its window and script and broadcasts the camera and
//! flags; every rank reduces a "stop" flag (a closed window or a quit anywhere ends the job on
//! every rank with status 0); all ranks render and composite; display ranks upload their tile;
//! a barrier (the swap lock); display ranks present.
//!
//! Detail: reduced from a mouse button's press to its release (and for
//! [`display::controller::INTERACTION_HOLD_S`] after a scroll, a reset, a panel camera button or
//! transfer-function edit), full from the first frame after. With the status line on (key `h`)
//! the controller prints [`display::detail_line`] to stderr for the first reduced frame of an
//! interaction and for the first full-quality frame after it (or of any new view).
//!
//! With `--panel` the controller also serves the browser panel (see [`crate::panel_link`]): it
//! takes the panel's events before the camera broadcast, then broadcasts the panel's changes
//! (a new transfer function, a screenshot request) so that every rank applies them to the same
//! frame; after the frame it answers screenshots and pushes the frame's status to the pages.

use crate::cli::{InteractiveArgs, RenderArgs};
use crate::job::phase;
use crate::panel_link::{JobView, PanelLink, Sync};
use crate::render::{Detail, Session};
use anyhow::{bail, Result};
use comm::{Communicator, ReduceOp};
use display::{Action, Controller, InputEvent, Script, ScriptPlayer, Window, WindowPlacement};
use geom::camera::Camera;
use std::time::Instant;
use wall_config::Wall;

/// `tessera display MESH …` (`single_window`: `tessera view`, one window of `--size`).
pub fn run_display(
    mesh: &str,
    a: &RenderArgs,
    i: &InteractiveArgs,
    single_window: bool,
) -> Result<()> {
    if single_window && a.wall.is_some() {
        bail!("`tessera view` shows one window of --size; use `tessera display` for --wall");
    }
    if a.save_camera.is_some() {
        bail!("--save-camera is for `tessera render`; here the panel (--panel) saves the camera");
    }
    if a.frames != 1 {
        bail!(
            "--frames is for `tessera render`; here the frames go on until the window closes, `q`, or the --script's `key q`"
        );
    }
    if a.backend == "help" {
        print!("{}", crate::backends::help());
        return Ok(());
    }
    let comm = crate::job::start_mpi()?;
    run_on(&comm, mesh, a, i)
}

/// The camera and flags the controller sends to every rank each frame.
#[derive(Clone, Copy, Debug, PartialEq)]
struct FrameState {
    camera: Camera,
    lod: bool,
    /// The resolution scale of a reduced frame.
    scale: f64,
    status: bool,
    preset: u8,
    quit: bool,
}

const STATE_F64S: usize = 17;

/// The frame-time budget while the user interacts (10 frames/s).
pub const INTERACTIVE_BUDGET_S: f64 = 0.1;

/// The resolution scale of reduced frames, picked from the measured frame time: halved (down
/// to ⅛) after a frame over the budget, doubled (up to ½) after one under 30 % of it (twice
/// the resolution costs up to four times as much).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LodScale {
    pub scale: f64,
}

impl Default for LodScale {
    fn default() -> Self {
        LodScale {
            scale: LodScale::MAX,
        }
    }
}

impl LodScale {
    pub const MAX: f64 = 0.5;
    pub const MIN: f64 = 0.125;

    /// Takes the time of a reduced frame drawn at the current scale.
    pub fn adapt(&mut self, frame_s: f64) {
        if frame_s > INTERACTIVE_BUDGET_S {
            self.scale = (self.scale * 0.5).max(Self::MIN);
        } else if frame_s < 0.3 * INTERACTIVE_BUDGET_S {
            self.scale = (self.scale * 2.0).min(Self::MAX);
        }
    }
}

impl FrameState {
    fn encode(&self) -> Vec<u8> {
        let c = &self.camera;
        let v: [f64; STATE_F64S] = [
            c.position.x,
            c.position.y,
            c.position.z,
            c.focal_point.x,
            c.focal_point.y,
            c.focal_point.z,
            c.view_up.x,
            c.view_up.y,
            c.view_up.z,
            c.view_angle,
            f64::from(u8::from(c.parallel)),
            c.parallel_scale,
            f64::from(u8::from(self.lod)),
            self.scale,
            f64::from(u8::from(self.status)),
            f64::from(self.preset),
            f64::from(u8::from(self.quit)),
        ];
        v.iter().flat_map(|x| x.to_le_bytes()).collect()
    }

    fn decode(bytes: &[u8]) -> Result<FrameState> {
        if bytes.len() != STATE_F64S * 8 {
            bail!(
                "frame state of {} bytes, expected {}",
                bytes.len(),
                STATE_F64S * 8
            );
        }
        let v: Vec<f64> = bytes
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]))
            .collect();
        let d = |i: usize| geom::DVec3::new(v[i], v[i + 1], v[i + 2]);
        let camera = Camera {
            position: d(0),
            focal_point: d(3),
            view_up: d(6),
            view_angle: v[9],
            parallel: v[10] != 0.0,
            parallel_scale: v[11],
        };
        Ok(FrameState {
            camera,
            lod: v[12] != 0.0,
            scale: v[13].clamp(LodScale::MIN, 1.0),
            status: v[14] != 0.0,
            preset: v[15].clamp(0.0, 10.0) as u8,
            quit: v[16] != 0.0,
        })
    }
}

/// Where this rank's window goes: fullscreen on its monitor, at its `window` rectangle, or
/// (no `window`) at its wall viewport position.
/// A `--size` tile (`desk`) is always a window.
fn placement(wall: &Wall, rank: usize, desk: bool) -> Option<WindowPlacement> {
    let t = wall.tile_of_rank(rank)?;
    let size = (t.viewport.w.max(1) as u32, t.viewport.h.max(1) as u32);
    Some(match (t.fullscreen && !desk, t.window) {
        (true, _) => WindowPlacement {
            fullscreen_monitor: Some(t.monitor.unwrap_or(0)),
            pos: None,
            size,
        },
        (false, Some(r)) => WindowPlacement {
            fullscreen_monitor: None,
            pos: Some((r.x as i32, r.y as i32)),
            size: (r.w.max(1) as u32, r.h.max(1) as u32),
        },
        // One window: where the window manager puts it. A wall on one screen: each window at
        // its tile's wall position.
        (false, None) => WindowPlacement {
            fullscreen_monitor: None,
            pos: (wall.tiles.len() > 1).then_some((t.viewport.x as i32, t.viewport.y as i32)),
            size,
        },
    })
}

/// With `--panel` (or `--panel-addr`): the histogram (collective), then the controller starts
/// the servers and prints the one line `panel: URL`. Collective; `None` without the panel and
/// on the other ranks.
fn start_panel(
    comm: &dyn Communicator,
    session: &Session<'_>,
    i: &InteractiveArgs,
    is_controller: bool,
) -> Result<Option<PanelLink>> {
    if !(i.panel || i.panel_addr.is_some()) {
        return Ok(None);
    }
    let range = session.data_range;
    let histogram = session.histogram(crate::panel_link::HISTOGRAM_BINS, range)?;
    let started = if is_controller {
        let wall = session.wall();
        let hello = panel::Hello {
            presets: renderer::presets::NAMES
                .iter()
                .map(|s| s.to_string())
                .collect(),
            data_range: [range.0, range.1],
            histogram,
            ranks: comm.size(),
            tiles: wall.tiles.len(),
            wall: [wall.viewport.w.max(0) as u32, wall.viewport.h.max(0) as u32],
        };
        PanelLink::start(i.panel_addr.as_deref(), hello, session.transfer_function()).map(Some)
    } else {
        Ok(None)
    };
    let link = phase(comm, started)?;
    if let Some(l) = &link {
        use std::io::Write;
        let mut out = std::io::stdout().lock();
        writeln!(out, "panel: {}", l.url())?;
        out.flush()?;
    }
    Ok(link)
}

/// The interactive loop on `comm` (every rank calls it with the same arguments).
pub fn run_on(
    comm: &dyn Communicator,
    mesh: &str,
    a: &RenderArgs,
    i: &InteractiveArgs,
) -> Result<()> {
    let rank = comm.rank();
    let panel_on = i.panel || i.panel_addr.is_some();
    let mut session = Session::prepare(comm, mesh, a, None)?;
    session.prepare_lod(crate::lod::INTERACTIVE_TETS)?;
    let wall = session.wall().clone();
    let controller_rank = wall.controller().display_rank;
    let is_controller = rank == controller_rank;
    let tile = wall.tile_of_rank(rank).map(|t| t.id);

    // The controller's script, then this rank's window: failures anywhere fail everyone.
    let script = match (&i.script, is_controller) {
        (Some(p), true) => Script::load(p).map(|s| Some(ScriptPlayer::new(s))),
        _ => Ok(None),
    };
    let mut script = phase(comm, script)?;
    let opened = match placement(&wall, rank, a.wall.is_none()) {
        Some(p) => Window::open(&format!("tessera — tile {}", tile.unwrap_or(0)), p).map(Some),
        None => Ok(None),
    };
    let mut window = phase(comm, opened)?;

    let mut link = start_panel(comm, &session, i, is_controller)?;

    let mut ctl = Controller::new(session.base_camera(), wall.viewport.h.max(1) as u32);
    let start = Instant::now();
    let mut frame = 0u64;
    let mut last_frame = Instant::now();
    let mut status_at = 0.0f64;
    let mut meter = display::FrameMeter::default();
    let (mut chosen_preset, mut applied_preset) = (0u8, 0u8);
    let mut lod_scale = LodScale::default();
    // The detail and camera of the last frame shown.
    let mut last_shown: Option<(bool, Camera)> = None;
    // For --stats, this rank's row of every frame; for --out, the last full-quality frame's
    // tiles (the same frames on every rank, so `full_shown` agrees everywhere).
    let mut rows = Vec::new();
    let (mut last_full, mut full_shown) = (Vec::new(), false);
    loop {
        let frame_t = Instant::now();
        let t = start.elapsed().as_secs_f64();
        // Input: the controller applies its window's events and the script's.
        let mut stop_here = false;
        let mut events: Vec<InputEvent> =
            window.as_mut().map(Window::poll_events).unwrap_or_default();
        if is_controller {
            if let Some(s) = script.as_mut() {
                events.extend(s.due(t));
            }
            for ev in &events {
                match ctl.apply(ev, t) {
                    Action::Quit => stop_here = true,
                    Action::Preset(p) => chosen_preset = p + 1,
                    _ => {}
                }
            }
        } else if events.contains(&InputEvent::Close) {
            stop_here = true;
        }
        let sync = match link.as_mut() {
            Some(l) => {
                let job = JobView {
                    tf: session.transfer_function(),
                    data_range: session.data_range,
                    base_camera: session.base_camera(),
                    bounds: session.bounds(),
                    aspect: wall.viewport.w as f64 / wall.viewport.h.max(1) as f64,
                };
                let before = ctl.camera;
                let sync = l.take(job, &mut ctl, frame + 1);
                // A camera button or a transfer-function edit is an input without an end.
                if ctl.camera != before || sync.tf.is_some() {
                    ctl.touch(t);
                }
                sync
            }
            None => Sync::default(),
        };
        let mut bytes = FrameState {
            camera: ctl.camera,
            // Reduced resolution while the user interacts, when LOD is on: the events of this
            // frame are in, so a release just now gives a full frame at once.
            lod: ctl.use_lod(t),
            scale: lod_scale.scale,
            status: ctl.status,
            // 0: the preset of the options; p + 1: built-in preset p.
            preset: chosen_preset,
            quit: stop_here,
        }
        .encode();
        comm.broadcast(controller_rank, &mut bytes)?;
        let state = FrameState::decode(&bytes)?;
        let mut stop = [u64::from(stop_here || state.quit)];
        comm.allreduce_u64(&mut stop, ReduceOp::Max)?;
        if stop[0] != 0 {
            break;
        }

        let mut tf_changed = false;
        if state.preset != applied_preset && state.preset > 0 {
            phase(comm, session.set_preset(usize::from(state.preset - 1)))?;
            applied_preset = state.preset;
            tf_changed = true;
        }
        let mut sync_ = Sync::default();
        if panel_on {
            let mut b = if is_controller {
                sync.encode()?
            } else {
                Vec::new()
            };
            comm.broadcast(controller_rank, &mut b)?;
            sync_ = phase(comm, Sync::decode(&b))?;
            if let Some(tf) = sync_.tf.take() {
                phase(comm, session.set_transfer_function(tf))?;
                tf_changed = true;
            }
        }
        // Screenshots are of full-quality frames.
        let reduced = state.lod && !sync_.screenshot;
        let detail = if reduced {
            Detail::Reduced { scale: state.scale }
        } else {
            Detail::Full
        };
        let (outs, times) = session.frame_at(&state.camera, detail)?;
        let shown = match (window.as_mut(), tile) {
            (Some(w), Some(id)) => match outs.iter().find(|o| o.id == id) {
                Some(o) => {
                    let r = o.image.rect;
                    let px = crate::output::to_rgba8(&o.image.to_rgba_f32());
                    w.prepare_frame(&px, r.w.max(0) as u32, r.h.max(0) as u32)
                }
                None => Ok(()),
            },
            _ => Ok(()),
        };
        phase(comm, shown)?;
        comm.barrier()?; // swap lock: every tile presents the same frame
        let presented = window.as_mut().map_or(Ok(()), Window::present);
        phase(comm, presented)?;

        frame += 1;
        // The first reduced frame, and the first full one after reduced frames or of a new
        // view (a whole short drag may fall within one full frame, whose view is the old one).
        let new_detail =
            last_shown.is_none_or(|(r, c)| if reduced { !r } else { r || c != state.camera });
        if is_controller && state.status && new_detail {
            // On the script's clock, once presented: the benchmark's time to full quality.
            let at = start.elapsed().as_secs_f64();
            eprintln!("{}", display::detail_line(frame, t, at, reduced));
        }
        last_shown = Some((reduced, state.camera));
        if reduced && is_controller {
            // After the swap lock: the slowest rank's frame.
            lod_scale.adapt(frame_t.elapsed().as_secs_f64());
        }
        let dt = last_frame.elapsed().as_secs_f64();
        last_frame = Instant::now();
        meter.record(start.elapsed().as_secs_f64());
        let shot = if sync_.screenshot {
            session.stitch_at(controller_rank, &outs)?
        } else {
            None
        };
        rows.push(session.rank_frame(&times, frame_t.elapsed().as_secs_f64()));
        if !reduced {
            (last_full, full_shown) = (outs, true);
        }
        if let Some(l) = link.as_mut() {
            l.after_frame(shot, tf_changed.then(|| session.transfer_function()));
            l.status(panel::Status {
                frame,
                lod: if reduced { "reduced" } else { "full" }.into(),
                lod_enabled: ctl.lod,
                frame_ms: dt * 1e3,
                fps: meter.fps(),
                tets_per_s: session.tets_in as f64 / dt.max(1e-9),
                ranks: comm.size(),
                tiles: wall.tiles.len(),
            });
        }
        if is_controller {
            let tets = if reduced {
                session.lod_tets
            } else {
                session.tets_partitioned
            };
            let tets_s = tets as f64 / times.render_s.max(1e-9);
            let line = display::status_line(frame, dt, meter.fps(), tets_s, reduced);
            if state.status && t - status_at >= 1.0 {
                status_at = t;
                eprintln!("{line}"); // the display benchmark reads these lines
            }
            if let Some(w) = window.as_mut() {
                w.set_status(state.status.then_some(line));
            }
        }
    }
    // --stats: every frame shown; --out: the last full-quality one (nothing before the first).
    let to = crate::render::Outputs {
        dir: a.out.as_deref().filter(|_| full_shown),
        stats: a.stats.as_deref(),
    };
    if to.dir.is_some() || to.stats.is_some() {
        crate::render::finish(&session, to, &rows, &last_full, false)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_state_round_trips() {
        let s = FrameState {
            camera: Camera {
                position: geom::DVec3::new(1.5, -2.0, 3.25),
                focal_point: geom::DVec3::new(0.1, 0.2, 0.3),
                view_up: geom::DVec3::new(0.0, 0.0, 1.0),
                view_angle: 17.0,
                parallel: true,
                parallel_scale: 4.5,
            },
            lod: false,
            scale: 0.25,
            status: true,
            preset: 7,
            quit: true,
        };
        assert_eq!(FrameState::decode(&s.encode()).unwrap(), s);
        assert!(FrameState::decode(&[0u8; 10]).is_err());
    }

    #[test]
    fn the_reduced_scale_follows_the_frame_time() {
        let mut s = LodScale::default();
        assert_eq!(s.scale, 0.5);
        s.adapt(0.2);
        assert_eq!(s.scale, 0.25);
        s.adapt(0.2);
        s.adapt(0.2);
        assert_eq!(s.scale, 0.125, "never below 1/8");
        s.adapt(0.05); // within the budget, not fast enough to double
        assert_eq!(s.scale, 0.125);
        s.adapt(0.02);
        assert_eq!(s.scale, 0.25);
        s.adapt(0.01);
        s.adapt(0.01);
        assert_eq!(s.scale, 0.5, "never above 1/2");
    }
}
