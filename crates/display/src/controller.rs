//! The camera interaction mapping: input events to camera moves and actions (pure, no window).
//!
//! Mapping (ParaView's trackball conventions, screen y down):
//! - left drag: orbit, [`ORBIT_DEG_PER_PX`] degrees per pixel — dragging right by `dx` pixels is
//!   `Camera::azimuth(-dx * 0.5)`, dragging down by `dy` is `Camera::elevation(dy * 0.5)`, then
//!   `orthogonalize_view_up`;
//! - right (or middle) drag: pan, the focal point and position move so that the point under the
//!   cursor follows it (world units per pixel from the view angle at the focal distance, or the
//!   parallel scale);
//! - scroll: dolly by [`DOLLY_PER_NOTCH`] per notch (zoom for a parallel projection);
//! - keys: `r` reset, `l` toggle level of detail, `1`–`9` colour-map preset, `h` status line,
//!   `q` or Esc quit.
//!
//! Interaction, as ParaView has it: a mouse button press starts an interaction and its release
//! ends it, so the full-quality frame is the first frame after the release. Inputs that have no
//! end (scroll, `r`, a panel's camera button or transfer-function edit, a scripted drag without
//! a `press`) count as interacting for [`INTERACTION_HOLD_S`] after them.

use crate::input::{InputEvent, Key, MouseButton};
use geom::camera::Camera;

/// Orbit speed, degrees per pixel of drag, for azimuth and elevation.
pub const ORBIT_DEG_PER_PX: f64 = 0.5;
/// Dolly factor per scroll notch (> 1 moves closer).
pub const DOLLY_PER_NOTCH: f64 = 1.1;
/// Seconds after an input that has no end (scroll, reset, a drag without a press) during which
/// the view counts as interacting.
pub const INTERACTION_HOLD_S: f64 = 0.15;

/// What an event asks of the application besides the camera update.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Action {
    /// Nothing beyond what the camera already shows.
    None,
    /// The camera moved.
    CameraMoved,
    /// The camera was reset to the base camera.
    Reset,
    /// Level of detail toggled; the new state.
    ToggleLod(bool),
    /// Colour-map preset index 0..9 (key `1` is 0).
    Preset(u8),
    /// Status line toggled; the new state.
    ToggleStatus(bool),
    /// The window was resized.
    Resized {
        w: u32,
        h: u32,
    },
    Quit,
}

/// Orbits `cam` for a left drag of (dx, dy) pixels.
pub fn orbit(cam: &mut Camera, dx: f64, dy: f64) {
    cam.azimuth(-dx * ORBIT_DEG_PER_PX);
    cam.elevation(dy * ORBIT_DEG_PER_PX);
    cam.orthogonalize_view_up();
}

/// Pans `cam` for a drag of (dx, dy) pixels in a viewport `viewport_h` pixels tall.
pub fn pan(cam: &mut Camera, dx: f64, dy: f64, viewport_h: u32) {
    let h = f64::from(viewport_h.max(1));
    let world_per_px = if cam.parallel {
        2.0 * cam.parallel_scale / h
    } else {
        2.0 * cam.distance() * (cam.view_angle.to_radians() * 0.5).tan() / h
    };
    let (right, up, _) = cam.frame();
    let shift = (-dx * right + dy * up) * world_per_px;
    cam.position += shift;
    cam.focal_point += shift;
}

/// Dollies `cam` for `notches` of scroll.
pub fn scroll(cam: &mut Camera, notches: f64) {
    let factor = DOLLY_PER_NOTCH.powf(notches);
    if cam.parallel {
        cam.zoom(factor);
    } else {
        cam.dolly(factor);
    }
}

/// The controller state: camera, base camera for reset, toggles and the last input time.
#[derive(Clone, Debug)]
pub struct Controller {
    base: Camera,
    pub camera: Camera,
    pub lod: bool,
    pub status: bool,
    pub preset: u8,
    viewport_h: u32,
    /// Mouse buttons down (left, right, middle), from [`InputEvent::Button`].
    held: [bool; 3],
    /// The time of the last input without an end.
    last_input: Option<f64>,
}

fn slot(b: MouseButton) -> usize {
    match b {
        MouseButton::Left => 0,
        MouseButton::Right => 1,
        MouseButton::Middle => 2,
    }
}

impl Controller {
    /// A controller starting at `base`, for a viewport `viewport_h` pixels tall; LOD on.
    pub fn new(base: Camera, viewport_h: u32) -> Controller {
        Controller {
            camera: base,
            base,
            lod: true,
            status: false,
            preset: 0,
            viewport_h,
            held: [false; 3],
            last_input: None,
        }
    }

    /// Applies one event at time `t` (seconds) and says what else it asks for.
    pub fn apply(&mut self, ev: &InputEvent, t: f64) -> Action {
        let mut endless = false;
        let action = match *ev {
            InputEvent::Button { button, pressed } => {
                self.held[slot(button)] = pressed;
                Action::None
            }
            InputEvent::MouseDrag { button, dx, dy } => {
                match button {
                    MouseButton::Left => orbit(&mut self.camera, dx, dy),
                    MouseButton::Right | MouseButton::Middle => {
                        pan(&mut self.camera, dx, dy, self.viewport_h)
                    }
                }
                // Without a press (an old script) nothing will end the drag.
                endless = !self.held[slot(button)];
                Action::CameraMoved
            }
            InputEvent::Scroll { dy } => {
                scroll(&mut self.camera, dy);
                endless = true;
                Action::CameraMoved
            }
            InputEvent::Key(k) => self.key(k),
            InputEvent::Close => Action::Quit,
            InputEvent::Resize { w, h } => {
                self.viewport_h = h;
                Action::Resized { w, h }
            }
        };
        if endless || action == Action::Reset {
            self.touch(t);
        }
        action
    }

    /// Marks an input without an end at time `t` (a panel's camera button or transfer-function
    /// edit): the view counts as interacting for [`INTERACTION_HOLD_S`].
    pub fn touch(&mut self, t: f64) {
        self.last_input = Some(self.last_input.map_or(t, |l| l.max(t)));
    }

    /// True while a mouse button is down or the last input without an end is less than
    /// [`INTERACTION_HOLD_S`] before `t`.
    pub fn interacting(&self, t: f64) -> bool {
        self.held.iter().any(|&h| h) || self.last_input.is_some_and(|l| t - l < INTERACTION_HOLD_S)
    }

    fn key(&mut self, k: Key) -> Action {
        match k {
            Key::Escape | Key::Char('q') => Action::Quit,
            Key::Char('r') => {
                self.camera = self.base;
                Action::Reset
            }
            Key::Char('l') => {
                self.lod = !self.lod;
                Action::ToggleLod(self.lod)
            }
            Key::Char('h') => {
                self.status = !self.status;
                Action::ToggleStatus(self.status)
            }
            Key::Char(c @ '1'..='9') => {
                self.preset = c as u8 - b'1';
                Action::Preset(self.preset)
            }
            _ => Action::None,
        }
    }

    /// True while [`Controller::interacting`] and LOD is on: render at reduced detail.
    pub fn use_lod(&self, t: f64) -> bool {
        self.lod && self.interacting(t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use geom::DVec3;

    fn cam() -> Camera {
        Camera {
            position: DVec3::new(0.0, 0.0, 10.0),
            focal_point: DVec3::ZERO,
            view_up: DVec3::Y,
            ..Camera::default()
        }
    }

    fn close(a: DVec3, b: DVec3) -> bool {
        (a - b).length() < 1e-9
    }

    #[test]
    fn left_drag_orbits_half_degree_per_pixel() {
        let mut c = Controller::new(cam(), 100);
        let a = c.apply(
            &InputEvent::MouseDrag {
                button: MouseButton::Left,
                dx: 180.0,
                dy: 0.0,
            },
            0.0,
        );
        assert_eq!(a, Action::CameraMoved);
        // 180 px → azimuth −90°: the camera moves from +z to −x about +y.
        assert!(
            close(c.camera.position, DVec3::new(-10.0, 0.0, 0.0)),
            "{:?}",
            c.camera.position
        );
        let mut e = cam();
        e.azimuth(-90.0);
        assert!(close(c.camera.position, e.position));
    }

    #[test]
    fn vertical_drag_elevates_and_keeps_view_up_orthogonal() {
        let mut c = Controller::new(cam(), 100);
        c.apply(
            &InputEvent::MouseDrag {
                button: MouseButton::Left,
                dx: 0.0,
                dy: 60.0,
            },
            0.0,
        );
        // 60 px down → elevation +30°: camera rises to y = 10 sin 30° = 5.
        let p = c.camera.position;
        assert!((p.y - 5.0).abs() < 1e-9 && (p.z - 10.0 * 30f64.to_radians().cos()).abs() < 1e-9);
        assert!(c.camera.view_up.dot(c.camera.direction()).abs() < 1e-12);
    }

    #[test]
    fn right_drag_pans_by_view_height() {
        let mut base = cam();
        base.view_angle = 90.0; // half-height at distance 10 is 10 → 20 world units per 100 px
        let mut c = Controller::new(base, 100);
        c.apply(
            &InputEvent::MouseDrag {
                button: MouseButton::Right,
                dx: 50.0,
                dy: -25.0,
            },
            0.0,
        );
        // dragging right moves the scene right: camera moves −x by 10; up-drag moves camera −y 5.
        assert!(
            close(c.camera.focal_point, DVec3::new(-10.0, -5.0, 0.0)),
            "{:?}",
            c.camera.focal_point
        );
        assert!(close(c.camera.position, DVec3::new(-10.0, -5.0, 10.0)));
    }

    #[test]
    fn scroll_dollies_per_notch_and_zooms_parallel() {
        let mut c = Controller::new(cam(), 100);
        c.apply(&InputEvent::Scroll { dy: 2.0 }, 0.0);
        assert!((c.camera.distance() - 10.0 / 1.21).abs() < 1e-9);
        let mut p = cam();
        p.parallel = true;
        p.parallel_scale = 4.0;
        let mut c = Controller::new(p, 100);
        c.apply(&InputEvent::Scroll { dy: -1.0 }, 0.0);
        assert!((c.camera.parallel_scale - 4.4).abs() < 1e-9);
        assert!((c.camera.distance() - 10.0).abs() < 1e-12);
    }

    #[test]
    fn keys_map_to_actions() {
        let mut c = Controller::new(cam(), 100);
        c.apply(&InputEvent::Scroll { dy: 3.0 }, 0.0);
        assert_eq!(
            c.apply(&InputEvent::Key(Key::Char('r')), 0.0),
            Action::Reset
        );
        assert_eq!(c.camera, cam());
        assert_eq!(
            c.apply(&InputEvent::Key(Key::Char('l')), 0.0),
            Action::ToggleLod(false)
        );
        assert_eq!(
            c.apply(&InputEvent::Key(Key::Char('l')), 0.0),
            Action::ToggleLod(true)
        );
        assert_eq!(
            c.apply(&InputEvent::Key(Key::Char('h')), 0.0),
            Action::ToggleStatus(true)
        );
        assert_eq!(
            c.apply(&InputEvent::Key(Key::Char('1')), 0.0),
            Action::Preset(0)
        );
        assert_eq!(
            c.apply(&InputEvent::Key(Key::Char('9')), 0.0),
            Action::Preset(8)
        );
        assert_eq!(c.apply(&InputEvent::Key(Key::Char('0')), 0.0), Action::None);
        assert_eq!(c.apply(&InputEvent::Key(Key::Char('q')), 0.0), Action::Quit);
        assert_eq!(c.apply(&InputEvent::Key(Key::Escape), 0.0), Action::Quit);
        assert_eq!(c.apply(&InputEvent::Close, 0.0), Action::Quit);
    }

    #[test]
    fn endless_inputs_hold_lod_briefly() {
        let mut c = Controller::new(cam(), 100);
        assert!(!c.use_lod(0.0));
        c.apply(&InputEvent::Scroll { dy: 1.0 }, 1.0);
        assert!(c.use_lod(1.1));
        assert!(!c.use_lod(1.2), "the hold is {INTERACTION_HOLD_S} s");
        // A drag without a press (an old script) holds the same way.
        let drag = InputEvent::MouseDrag {
            button: MouseButton::Left,
            dx: 4.0,
            dy: 0.0,
        };
        c.apply(&drag, 2.0);
        assert!(c.use_lod(2.1) && !c.use_lod(2.2));
        c.apply(&InputEvent::Key(Key::Char('r')), 3.0);
        assert!(c.use_lod(3.1) && !c.use_lod(3.2));
        // Keys other than reset are no interaction.
        c.apply(&InputEvent::Key(Key::Char('h')), 4.0);
        assert!(!c.use_lod(4.0));
        // A panel action.
        c.touch(5.0);
        c.touch(4.5); // an older stamp does not shorten the hold
        assert!(c.use_lod(5.1) && !c.use_lod(5.2));
        c.apply(&InputEvent::Key(Key::Char('l')), 5.0);
        assert!(
            c.interacting(5.1) && !c.use_lod(5.1),
            "LOD off: full frames"
        );
    }

    #[test]
    fn a_pressed_drag_is_reduced_until_the_release_and_full_at_once_after() {
        let mut c = Controller::new(cam(), 100);
        let press = |pressed| InputEvent::Button {
            button: MouseButton::Right,
            pressed,
        };
        assert_eq!(c.apply(&press(true), 1.0), Action::None);
        // Held without moving: still the interaction, however long.
        assert!(c.use_lod(1.0) && c.use_lod(9.0));
        c.apply(
            &InputEvent::MouseDrag {
                button: MouseButton::Right,
                dx: 3.0,
                dy: 0.0,
            },
            9.0,
        );
        assert!(c.use_lod(9.0));
        c.apply(&press(false), 9.0);
        // The release ends it: the frame at the same instant is full quality.
        assert!(!c.interacting(9.0) && !c.use_lod(9.0));
        // Any one held button keeps it going.
        c.apply(&press(true), 10.0);
        c.apply(
            &InputEvent::Button {
                button: MouseButton::Left,
                pressed: true,
            },
            10.0,
        );
        c.apply(&press(false), 10.5);
        assert!(c.use_lod(20.0));
        c.apply(
            &InputEvent::Button {
                button: MouseButton::Left,
                pressed: false,
            },
            20.0,
        );
        assert!(!c.use_lod(20.0));
    }
}
