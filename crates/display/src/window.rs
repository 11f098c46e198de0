//! A GLFW window with a Vulkan surface that shows one RGBA8 image per frame.
//!
//! Losing the X connection is an error, not an exit: [`crate::xlib`] replaces Xlib's exit, and
//! the next [`Window::prepare_frame`] or [`Window::present`] returns
//! [`DisplayError::ConnectionLost`] (with libX11 older than 1.7, Xlib still exits with status 1,
//! which under `mpirun` also ends the job). Every GPU wait has a timeout, so a dead presentation
//! engine gives an error, not a hang.
//!
//! [`Window::set_status`] puts a line of text over the top left of every frame shown.

use crate::error::{DisplayError, VkCtx};
use crate::input::{InputEvent, Key, MouseButton};
use crate::overlay::{Area, StatusOverlay};
use crate::vulkan::{self, Gpu};
use crate::xlib;
use ash::vk;
use glfw::{GlfwReceiver, WindowEvent};
use std::mem::ManuallyDrop;
use std::sync::Mutex;

/// Where a window goes: fullscreen on a monitor, or windowed at a position (undecorated, for wall
/// tiles) or wherever the window manager puts it (decorated).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct WindowPlacement {
    /// Index into the connected monitors; the window takes that monitor's current mode.
    pub fullscreen_monitor: Option<usize>,
    /// Top-left corner in screen pixels.
    pub pos: Option<(i32, i32)>,
    /// Width and height in pixels (ignored when fullscreen).
    pub size: (u32, u32),
}

static LAST_GLFW_ERROR: Mutex<String> = Mutex::new(String::new());

fn last_error() -> String {
    LAST_GLFW_ERROR
        .lock()
        .map(|s| s.clone())
        .unwrap_or_default()
}

/// Checks that an X display is named before GLFW tries to open one.
pub fn check_display_env(display: Option<&std::ffi::OsStr>) -> Result<(), DisplayError> {
    match display {
        Some(d) if !d.is_empty() => Ok(()),
        _ => Err(DisplayError::NoDisplay("DISPLAY is not set".into())),
    }
}

/// An open window. Drop closes it (after a lost X connection it only frees the Vulkan side: Xlib
/// calls on a dead display only print complaints).
pub struct Window {
    // Dropped by hand, in this order: the Vulkan surface before the window it belongs to.
    gpu: ManuallyDrop<Gpu>,
    window: ManuallyDrop<glfw::PWindow>,
    glfw: ManuallyDrop<glfw::Glfw>,
    events: GlfwReceiver<(f64, WindowEvent)>,
    cursor: Option<(f64, f64)>,
    held: [bool; 3],
    close_sent: bool,
    overlay: StatusOverlay,
    /// The X display's name, for errors.
    display: String,
}

impl std::fmt::Debug for Window {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Window")
            .field("extent", &self.gpu.extent())
            .finish_non_exhaustive()
    }
}

impl Window {
    /// Opens a window titled `title` at `placement` with a FIFO (vsync) UNORM swapchain.
    pub fn open(title: &str, placement: WindowPlacement) -> Result<Window, DisplayError> {
        let display = std::env::var_os("DISPLAY");
        check_display_env(display.as_deref())?;
        let display = display.unwrap_or_default().to_string_lossy().into_owned();
        let mut glfw = glfw::init(|e, desc| {
            if let Ok(mut s) = LAST_GLFW_ERROR.lock() {
                *s = format!("{e:?}: {desc}");
            }
        })
        .map_err(|e| DisplayError::NoDisplay(format!("{e:?}: {}", last_error())))?;
        xlib::install();
        if !glfw.vulkan_supported() {
            return Err(DisplayError::NoVulkan("GLFW found no Vulkan loader".into()));
        }
        let exts = glfw.get_required_instance_extensions().ok_or_else(|| {
            DisplayError::NoVulkan(format!("no surface extensions: {}", last_error()))
        })?;
        glfw.window_hint(glfw::WindowHint::ClientApi(glfw::ClientApiHint::NoApi));
        glfw.window_hint(glfw::WindowHint::Visible(false));
        glfw.window_hint(glfw::WindowHint::Decorated(placement.pos.is_none()));
        let (w, h) = (placement.size.0.max(1), placement.size.1.max(1));
        let created = match placement.fullscreen_monitor {
            Some(index) => glfw.with_connected_monitors(|g, monitors| {
                let Some(m) = monitors.get(index) else {
                    return Err(DisplayError::NoSuchMonitor {
                        index,
                        count: monitors.len(),
                    });
                };
                let (mw, mh) = m.get_video_mode().map_or((w, h), |v| (v.width, v.height));
                Ok(g.create_window(mw, mh, title, glfw::WindowMode::FullScreen(m)))
            })?,
            None => glfw.create_window(w, h, title, glfw::WindowMode::Windowed),
        };
        let (mut window, events) =
            created.ok_or_else(|| DisplayError::CreateWindow(last_error()))?;
        if let Some((x, y)) = placement.pos {
            window.set_pos(x, y);
        }
        window.set_all_polling(true);
        window.show();
        let (entry, instance) = vulkan::instance(&exts)?;
        let mut surface = vk::SurfaceKHR::null();
        let r = window.create_window_surface(instance.handle(), std::ptr::null(), &mut surface);
        if r != vk::Result::SUCCESS {
            // SAFETY: nothing was created from the instance.
            unsafe { instance.destroy_instance(None) };
            return Err(r).ctx("glfwCreateWindowSurface");
        }
        let gpu = Gpu::new(entry, instance, surface)?;
        Ok(Window {
            gpu: ManuallyDrop::new(gpu),
            window: ManuallyDrop::new(window),
            glfw: ManuallyDrop::new(glfw),
            events,
            cursor: None,
            held: [false; 3],
            close_sent: false,
            overlay: StatusOverlay::default(),
            display,
        })
    }

    /// The framebuffer size in pixels.
    pub fn size(&self) -> (u32, u32) {
        let (w, h) = self.window.get_framebuffer_size();
        (w.max(0) as u32, h.max(0) as u32)
    }

    /// Uploads `rgba` (`w`×`h`, RGBA8, row 0 at the top) and blits it, scaled to the window if the
    /// sizes differ, to the next swapchain image. Call [`Window::present`] next (after the swap
    /// lock barrier).
    /// The status line, if set, is drawn over the top left of the image.
    pub fn prepare_frame(&mut self, rgba: &[u8], w: u32, h: u32) -> Result<(), DisplayError> {
        self.check_connection()?;
        // Font and text mask first: nothing can fail after a swapchain image is acquired.
        let fb = self.size();
        self.overlay.set_shown_height(Some(fb.1).filter(|&s| s > 0));
        self.overlay.area(w, h)?;
        let r = self.gpu.prepare(rgba, w, h, fb, &mut self.overlay);
        self.check_after(r)
    }

    /// Presents the prepared frame (FIFO: vsync where the X server has it).
    pub fn present(&mut self) -> Result<(), DisplayError> {
        self.check_connection()?;
        let r = self.gpu.present();
        self.check_after(r)
    }

    /// Shows `text` as a status line over the top left of every later frame (None hides it).
    /// The font (DejaVu Sans Mono) is loaded by the next [`Window::prepare_frame`], which
    /// reports a missing font.
    pub fn set_status(&mut self, text: Option<String>) {
        self.overlay.set_text(text);
    }

    /// The pixels the status line covers in a `w`×`h` image shown in this window (None while
    /// hidden). The text keeps its size on the screen when the image is scaled to the window.
    pub fn status_area(&mut self, w: u32, h: u32) -> Result<Option<Area>, DisplayError> {
        let fb = self.size();
        self.overlay.set_shown_height(Some(fb.1).filter(|&s| s > 0));
        self.overlay.area(w, h)
    }

    /// Whether the connection to the X server broke (every later frame is an error).
    pub fn connection_lost(&self) -> bool {
        xlib::lost()
    }

    /// A failed GPU call may be the X connection breaking (xcb sees it before Xlib).
    fn check_after(&self, r: Result<(), DisplayError>) -> Result<(), DisplayError> {
        if r.is_err() {
            xlib::probe();
        }
        self.check_connection()?;
        r
    }

    fn check_connection(&self) -> Result<(), DisplayError> {
        if xlib::lost() {
            return Err(DisplayError::ConnectionLost(self.display.clone()));
        }
        Ok(())
    }

    /// `prepare_frame` then `present`, for a window without swap lock.
    pub fn show(&mut self, rgba: &[u8], w: u32, h: u32) -> Result<(), DisplayError> {
        self.prepare_frame(rgba, w, h)?;
        self.present()
    }

    /// Everything the user did since the last call. A close request yields `Close` once.
    /// Nothing once the X connection is lost (see [`Window::connection_lost`]).
    pub fn poll_events(&mut self) -> Vec<InputEvent> {
        if xlib::lost() {
            return Vec::new();
        }
        self.glfw.poll_events();
        let mut out = Vec::new();
        let raw: Vec<WindowEvent> = glfw::flush_messages(&self.events).map(|(_, e)| e).collect();
        for e in raw {
            if let WindowEvent::Focus(false) = e {
                // A release that goes elsewhere must not leave the interaction running.
                out.extend(release_all(&mut self.held));
            } else if let Some(ev) = self.translate(e) {
                out.push(ev);
            }
        }
        if self.window.should_close() && !self.close_sent {
            self.close_sent = true;
            out.push(InputEvent::Close);
        }
        out
    }

    fn translate(&mut self, e: WindowEvent) -> Option<InputEvent> {
        match e {
            WindowEvent::CursorPos(x, y) => {
                let prev = self.cursor.replace((x, y));
                let button = [MouseButton::Left, MouseButton::Right, MouseButton::Middle]
                    .into_iter()
                    .zip(self.held)
                    .find_map(|(b, h)| h.then_some(b))?;
                let (px, py) = prev?;
                Some(InputEvent::MouseDrag {
                    button,
                    dx: x - px,
                    dy: y - py,
                })
            }
            WindowEvent::MouseButton(b, action, _) => {
                let (slot, button) = match b {
                    glfw::MouseButton::Button1 => (0, MouseButton::Left),
                    glfw::MouseButton::Button2 => (1, MouseButton::Right),
                    glfw::MouseButton::Button3 => (2, MouseButton::Middle),
                    _ => return None,
                };
                let pressed = action != glfw::Action::Release;
                let changed = self.held[slot] != pressed;
                self.held[slot] = pressed;
                changed.then_some(InputEvent::Button { button, pressed })
            }
            WindowEvent::Scroll(_, dy) => Some(InputEvent::Scroll { dy }),
            WindowEvent::Key(k, _, glfw::Action::Press | glfw::Action::Repeat, _) => {
                map_key(k).map(InputEvent::Key)
            }
            WindowEvent::Close => {
                self.close_sent = true;
                Some(InputEvent::Close)
            }
            WindowEvent::FramebufferSize(w, h) => {
                self.gpu.stale = true;
                Some(InputEvent::Resize {
                    w: w.max(0) as u32,
                    h: h.max(0) as u32,
                })
            }
            _ => None,
        }
    }
}

impl Drop for Window {
    fn drop(&mut self) {
        // SAFETY: each field is dropped once, here, and never used again.
        unsafe {
            ManuallyDrop::drop(&mut self.gpu);
            if !xlib::probe() {
                ManuallyDrop::drop(&mut self.window);
                ManuallyDrop::drop(&mut self.glfw);
            }
        }
    }
}

/// Releases every held button (left, right, middle): the release events.
fn release_all(held: &mut [bool; 3]) -> Vec<InputEvent> {
    let buttons = [MouseButton::Left, MouseButton::Right, MouseButton::Middle];
    let out = buttons
        .into_iter()
        .zip(held.iter())
        .filter(|(_, &h)| h)
        .map(|(button, _)| InputEvent::Button {
            button,
            pressed: false,
        })
        .collect();
    *held = [false; 3];
    out
}

/// GLFW key codes are ASCII for letters and digits; keypad digits map to digits.
fn map_key(k: glfw::Key) -> Option<Key> {
    let code = k as i32;
    match k {
        glfw::Key::Escape => Some(Key::Escape),
        glfw::Key::Enter | glfw::Key::KpEnter => Some(Key::Enter),
        glfw::Key::Space => Some(Key::Space),
        _ if (65..=90).contains(&code) => char::from_u32((code + 32) as u32).map(Key::Char),
        _ if (48..=57).contains(&code) => char::from_u32(code as u32).map(Key::Char),
        _ if (320..=329).contains(&code) => char::from_u32((code - 320 + 48) as u32).map(Key::Char),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn missing_display_names_display_and_xvfb() {
        let e = check_display_env(None).unwrap_err().to_string();
        assert!(e.contains("DISPLAY") && e.contains("xvfb-run"), "{e}");
        assert!(check_display_env(Some(std::ffi::OsStr::new(""))).is_err());
        assert!(check_display_env(Some(std::ffi::OsStr::new(":3"))).is_ok());
    }

    #[test]
    fn losing_focus_releases_the_held_buttons() {
        let mut held = [true, false, true];
        let up = |button| InputEvent::Button {
            button,
            pressed: false,
        };
        assert_eq!(
            release_all(&mut held),
            vec![up(MouseButton::Left), up(MouseButton::Middle)]
        );
        assert_eq!(held, [false; 3]);
        assert!(release_all(&mut held).is_empty());
    }

    #[test]
    fn keys_map_to_lower_case_chars() {
        assert_eq!(map_key(glfw::Key::Q), Some(Key::Char('q')));
        assert_eq!(map_key(glfw::Key::A), Some(Key::Char('a')));
        assert_eq!(map_key(glfw::Key::Num7), Some(Key::Char('7')));
        assert_eq!(map_key(glfw::Key::Kp3), Some(Key::Char('3')));
        assert_eq!(map_key(glfw::Key::Escape), Some(Key::Escape));
        assert_eq!(map_key(glfw::Key::F1), None);
    }
}
