//! The display crate's error type.

use ash::vk;

/// Everything that can go wrong opening or driving a window.
#[derive(Debug, thiserror::Error)]
pub enum DisplayError {
    /// No X server to talk to.
    #[error(
        "cannot open a window: no X display ({0}); set DISPLAY to a running X server, \
         or run under `xvfb-run -a`"
    )]
    NoDisplay(String),
    /// No usable Vulkan driver or no presentation support.
    #[error(
        "cannot open a window: no Vulkan presentation support ({0}); install \
         mesa-vulkan-drivers (lavapipe) or a GPU driver"
    )]
    NoVulkan(String),
    /// `fullscreen_monitor` names a monitor that is not connected.
    #[error("monitor {index} requested but only {count} monitor(s) are connected")]
    NoSuchMonitor { index: usize, count: usize },
    /// The window could not be created.
    #[error("GLFW could not create the window: {0}")]
    CreateWindow(String),
    /// A frame of the wrong size was passed.
    #[error("image is {len} bytes but {w}x{h} RGBA8 needs {need}")]
    BadImage {
        w: u32,
        h: u32,
        len: usize,
        need: usize,
    },
    /// `present` without a prepared frame.
    #[error("present() called without a prepared frame")]
    NotPrepared,
    /// The window was closed or the surface lost.
    #[error("the window was closed or its surface was lost")]
    Closed,
    /// The status line's font could not be loaded.
    #[error("cannot load the status-line font {path}: {msg}")]
    Font { path: &'static str, msg: String },
    /// The connection to the X server broke (the server died or killed this client).
    #[error("lost the connection to the X server {0}")]
    ConnectionLost(String),
    /// Any other Vulkan failure.
    #[error("Vulkan call {call} failed: {result}")]
    Vulkan {
        call: &'static str,
        result: vk::Result,
    },
}

/// Attaches the Vulkan call name to an `ash` error.
pub(crate) trait VkCtx<T> {
    fn ctx(self, call: &'static str) -> Result<T, DisplayError>;
}

impl<T> VkCtx<T> for Result<T, vk::Result> {
    fn ctx(self, call: &'static str) -> Result<T, DisplayError> {
        self.map_err(|result| match result {
            vk::Result::ERROR_SURFACE_LOST_KHR => DisplayError::Closed,
            _ => DisplayError::Vulkan { call, result },
        })
    }
}
