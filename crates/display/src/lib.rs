//! display crate: GLFW windows with a Vulkan swapchain that show one RGBA8 image per frame,
//! input events, the camera interaction mapping, and scripted input (no meshes, no MPI).
//!
//! The status line: [`Window::set_status`] draws a line of text (e.g. [`status_line`]) over
//! the top left of every frame shown.
//!
//! Interaction ends with the mouse button's release (see [`controller`]): a caller that asks
//! [`Controller::use_lod`] before each frame draws full quality from the first frame after it.
//!
//! Swap lock is the caller's job: call [`Window::prepare_frame`] on every display rank, put a
//! barrier between, then [`Window::present`].

pub mod controller;
pub mod error;
pub mod input;
pub mod overlay;
pub mod script;
pub mod stats;
mod vulkan;
pub mod window;
mod xlib;
pub mod xvfb;

pub use controller::{Action, Controller, DOLLY_PER_NOTCH, ORBIT_DEG_PER_PX};
pub use error::DisplayError;
pub use input::{InputEvent, Key, MouseButton};
pub use overlay::{Area, StatusOverlay};
pub use script::{Script, ScriptError, ScriptPlayer};
pub use stats::{detail_line, status_line, FrameMeter};
pub use window::{Window, WindowPlacement};
