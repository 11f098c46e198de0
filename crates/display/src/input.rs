//! Input events, independent of GLFW so that scripts and tests can produce them.

/// A mouse button.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MouseButton {
    Left,
    Right,
    Middle,
}

/// A key press.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Key {
    /// A printable key, lower case (`'a'`..`'z'`, `'0'`..`'9'`).
    Char(char),
    Escape,
    Enter,
    Space,
}

/// What the user did since the last poll.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum InputEvent {
    /// A mouse button went down (`pressed`) or up. A press starts an interaction that lasts
    /// until the release (see [`crate::Controller::use_lod`]).
    Button {
        button: MouseButton,
        pressed: bool,
    },
    /// The cursor moved by (dx, dy) pixels (x right, y down) while `button` was held.
    MouseDrag {
        button: MouseButton,
        dx: f64,
        dy: f64,
    },
    /// The wheel turned by `dy` notches (positive away from the user).
    Scroll {
        dy: f64,
    },
    Key(Key),
    /// The window was asked to close.
    Close,
    /// The framebuffer is now `w`×`h` pixels.
    Resize {
        w: u32,
        h: u32,
    },
}
