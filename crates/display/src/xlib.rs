//! Losing the X connection as an error instead of an exit.
//!
//! Xlib's default I/O error path prints a message and calls `exit(1)` from inside whatever call
//! noticed the broken connection, so an MPI rank would vanish without a word to its peers.
//! libX11 ≥ 1.7 lets a client replace the exit with `XSetIOErrorExitHandler`: ours records the
//! loss and returns; Xlib then marks the display dead and its later calls return at once, so
//! [`crate::Window`] reports [`crate::DisplayError::ConnectionLost`] from its next frame and the
//! caller ends the job through its ordinary error path.
//!
//! GLFW loads libX11 with `dlopen`, so the functions are looked up in that same library
//! (`RTLD_NOLOAD`) rather than linked.

use std::ffi::{c_int, c_void};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;

static LOST: AtomicBool = AtomicBool::new(false);
/// What [`probe`] needs, as addresses: GLFW's display, `XSync`, and (when libX11-xcb is loaded)
/// the display's xcb connection and `xcb_connection_has_error`.
#[derive(Clone, Copy)]
struct Probe {
    display: usize,
    sync: usize,
    xcb: Option<(usize, usize)>,
}
/// Replaced by every [`install`]: GLFW may have been terminated and opened a new display.
static PROBE: Mutex<Option<Probe>> = Mutex::new(None);

/// Whether any X connection of this process broke.
pub(crate) fn lost() -> bool {
    LOST.load(Ordering::SeqCst)
}

/// Called by Xlib when the connection breaks; replaces the default message.
unsafe extern "C" fn on_io_error(_display: *mut c_void) -> c_int {
    LOST.store(true, Ordering::SeqCst);
    0
}

/// Called by Xlib after `on_io_error` instead of `exit(1)`.
unsafe extern "C" fn on_io_error_exit(_display: *mut c_void, _data: *mut c_void) {
    LOST.store(true, Ordering::SeqCst);
}

/// Checks the connection now. The Vulkan side talks to the server through the display's xcb
/// connection and may see a break before Xlib does: an xcb error counts as lost without another
/// Xlib call (which would only print complaints); otherwise a round trip (`XSync`) makes Xlib
/// notice a break. Returns [`lost`].
pub(crate) fn probe() -> bool {
    let p = PROBE.lock().ok().and_then(|g| *g);
    let (false, Some(p)) = (lost(), p) else {
        return lost();
    };
    // SAFETY: the addresses are libX11's `XSync`, libxcb's `xcb_connection_has_error`, GLFW's
    // open display and its xcb connection, stored by `install`; the display lives as long as
    // GLFW, which outlives every window.
    unsafe {
        if let Some((conn, has_error)) = p.xcb {
            let has_error: XcbHasError = std::mem::transmute(has_error);
            if has_error(conn as *mut c_void) != 0 {
                LOST.store(true, Ordering::SeqCst);
                return true;
            }
        }
        let sync: XSync = std::mem::transmute(p.sync);
        sync(p.display as *mut c_void, 0);
    }
    lost()
}

type XSync = unsafe extern "C" fn(*mut c_void, c_int) -> c_int;
type XGetXcbConnection = unsafe extern "C" fn(*mut c_void) -> *mut c_void;
type XcbHasError = unsafe extern "C" fn(*mut c_void) -> c_int;
type SetIoErrorHandler =
    unsafe extern "C" fn(Option<unsafe extern "C" fn(*mut c_void) -> c_int>) -> *mut c_void;
type SetIoErrorExitHandler = unsafe extern "C" fn(
    *mut c_void,
    Option<unsafe extern "C" fn(*mut c_void, *mut c_void)>,
    *mut c_void,
);

/// Installs the handlers on GLFW's X display. Returns false (Xlib keeps its exit) when GLFW
/// has no X display or libX11 is older than 1.7.
pub(crate) fn install() -> bool {
    // SAFETY: GLFW is initialized (the caller holds a `glfw::Glfw`); the call only reads it.
    let display = unsafe { glfw::ffi::glfwGetX11Display() };
    if display.is_null() {
        return false;
    }
    // SAFETY: dlopen/dlsym with NUL-terminated names; RTLD_NOLOAD only finds the libX11 GLFW
    // already loaded (the handle is kept, never closed). The symbols have these C types in
    // <X11/Xlib.h>; the handlers never unwind.
    unsafe {
        let lib = libc::dlopen(c"libX11.so.6".as_ptr(), libc::RTLD_NOW | libc::RTLD_NOLOAD);
        if lib.is_null() {
            return false;
        }
        let exit_sym = libc::dlsym(lib, c"XSetIOErrorExitHandler".as_ptr());
        let io_sym = libc::dlsym(lib, c"XSetIOErrorHandler".as_ptr());
        let sync_sym = libc::dlsym(lib, c"XSync".as_ptr());
        if exit_sym.is_null() || io_sym.is_null() || sync_sym.is_null() {
            return false;
        }
        let probe = Probe {
            display: display as usize,
            sync: sync_sym as usize,
            xcb: xcb_of(display),
        };
        if let Ok(mut g) = PROBE.lock() {
            *g = Some(probe);
        }
        // A display that just opened is not lost.
        LOST.store(false, Ordering::SeqCst);
        let set_exit: SetIoErrorExitHandler = std::mem::transmute(exit_sym);
        let set_io: SetIoErrorHandler = std::mem::transmute(io_sym);
        set_io(Some(on_io_error));
        set_exit(display, Some(on_io_error_exit), std::ptr::null_mut());
    }
    true
}

/// The display's xcb connection and `xcb_connection_has_error`, from the libraries GLFW loaded.
///
/// # Safety
/// `display` is an open Xlib display.
unsafe fn xcb_of(display: *mut c_void) -> Option<(usize, usize)> {
    // SAFETY: dlopen/dlsym with NUL-terminated names (RTLD_NOLOAD: only libraries already
    // loaded); the symbols have these C types; `display` is open (the caller's contract).
    unsafe {
        let flags = libc::RTLD_NOW | libc::RTLD_NOLOAD;
        let x11xcb = libc::dlopen(c"libX11-xcb.so.1".as_ptr(), flags);
        let xcb = libc::dlopen(c"libxcb.so.1".as_ptr(), flags);
        if x11xcb.is_null() || xcb.is_null() {
            return None;
        }
        let get = libc::dlsym(x11xcb, c"XGetXCBConnection".as_ptr());
        let has_error = libc::dlsym(xcb, c"xcb_connection_has_error".as_ptr());
        if get.is_null() || has_error.is_null() {
            return None;
        }
        let get: XGetXcbConnection = std::mem::transmute(get);
        let conn = get(display);
        (!conn.is_null()).then_some((conn as usize, has_error as usize))
    }
}
