//! display crate: GLFW windows with a Vulkan swapchain that show one RGBA8 image per frame,
//! input events, the camera interaction mapping, and scripted input (no meshes, no MPI).
//!
//! Swap lock is the caller's job: call [`Window::prepare_frame`] on every display rank, put a
//! barrier between, then [`Window::present`].

pub mod controller;
pub mod error;
pub mod input;
pub mod script;
mod vulkan;
pub mod window;
pub mod xvfb;

pub use controller::{Action, Controller, DOLLY_PER_NOTCH, ORBIT_DEG_PER_PX};
pub use error::DisplayError;
pub use input::{InputEvent, Key, MouseButton};
pub use script::{Script, ScriptError, ScriptPlayer};
pub use window::{Window, WindowPlacement};
