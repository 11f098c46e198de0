//! A window whose X server dies: the next frame is a `ConnectionLost` error naming the display
//! (not Xlib's exit), later calls keep saying so, and dropping the window returns.

use display::xvfb::Xvfb;
use display::{DisplayError, Window, WindowPlacement};

#[test]
fn a_dead_x_server_is_an_error_not_an_exit() {
    let x = Xvfb::start(160, 120).unwrap();
    // Safe here: this test binary has one test, and GLFW reads DISPLAY at init.
    std::env::set_var("DISPLAY", &x.display);
    let place = WindowPlacement {
        fullscreen_monitor: None,
        pos: Some((0, 0)),
        size: (64, 48),
    };
    let mut win = Window::open("lost x", place).unwrap();
    let img = vec![128u8; 64 * 48 * 4];
    win.show(&img, 64, 48).unwrap();
    assert!(!win.connection_lost());
    let name = x.display.clone();
    drop(x);

    // Frames until the break is noticed (the first may still reach the dead socket's buffer).
    let mut err = None;
    for _ in 0..50 {
        let _ = win.poll_events();
        if let Err(e) = win.show(&img, 64, 48) {
            err = Some(e);
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    match err {
        Some(DisplayError::ConnectionLost(d)) => assert_eq!(d, name),
        other => panic!("expected ConnectionLost({name}), got {other:?}"),
    }
    assert!(win.connection_lost());
    assert!(win.poll_events().is_empty());
    let again = win.prepare_frame(&img, 64, 48).unwrap_err().to_string();
    assert_eq!(again, format!("lost the connection to the X server {name}"));
    drop(win);
}
