//! Opens real windows on a private Xvfb and checks what reaches the screen: the image at its
//! position, scaled, and with the status line drawn in.

use display::xvfb::Xvfb;
use display::{Window, WindowPlacement};

/// A `w`×`h` RGBA8 image with four coloured quadrants: red, green / blue, white.
fn quadrants(w: u32, h: u32) -> Vec<u8> {
    let mut v = Vec::with_capacity((w * h * 4) as usize);
    for y in 0..h {
        for x in 0..w {
            let c = match (x < w / 2, y < h / 2) {
                (true, true) => [255, 0, 0, 255],
                (false, true) => [0, 255, 0, 255],
                (true, false) => [0, 0, 255, 255],
                (false, false) => [255, 255, 255, 255],
            };
            v.extend_from_slice(&c);
        }
    }
    v
}

fn pixel(shot: &[u8], screen_w: u32, x: u32, y: u32) -> [u8; 3] {
    let i = ((y * screen_w + x) * 3) as usize;
    [shot[i], shot[i + 1], shot[i + 2]]
}

fn assert_near(got: [u8; 3], want: [u8; 3], what: &str) {
    let err = got
        .iter()
        .zip(want)
        .map(|(a, b)| a.abs_diff(b))
        .max()
        .unwrap_or(0);
    assert!(err <= 2, "{what}: got {got:?}, want {want:?}");
}

/// Checks the quadrant centres of a 160×120 window at (x0, y0), and black outside it.
fn check_window(x: &Xvfb, x0: u32, y0: u32) {
    let shot = x.screenshot().unwrap();
    let probes = [
        (40, 30, [255, 0, 0]),
        (120, 30, [0, 255, 0]),
        (40, 90, [0, 0, 255]),
        (120, 90, [255, 255, 255]),
        (1, 1, [255, 0, 0]),
        (158, 118, [255, 255, 255]),
    ];
    for (px, py, c) in probes {
        assert_near(
            pixel(&shot, x.width, x0 + px, y0 + py),
            c,
            &format!("window pixel ({px},{py})"),
        );
    }
    assert_near(
        pixel(&shot, x.width, x.width - 2, x.height - 2),
        [0, 0, 0],
        "outside the window",
    );
}

#[test]
fn shows_an_image_at_its_position_and_scales_a_smaller_one() {
    let x = Xvfb::start(320, 240).unwrap();
    // Safe here: this test binary has one test, and GLFW reads DISPLAY at init.
    std::env::set_var("DISPLAY", &x.display);
    let place = WindowPlacement {
        fullscreen_monitor: None,
        pos: Some((100, 50)),
        size: (160, 120),
    };
    let mut win = Window::open("display test", place).unwrap();
    let _ = win.poll_events();
    assert_eq!(win.size(), (160, 120));
    let img = quadrants(160, 120);
    for _ in 0..3 {
        win.prepare_frame(&img, 160, 120).unwrap();
        win.present().unwrap();
        let _ = win.poll_events();
    }
    Xvfb::settle();
    check_window(&x, 100, 50);

    // An 80×60 image is scaled up 2× to fill the 160×120 window.
    let small = quadrants(80, 60);
    let t = std::time::Instant::now();
    let frames = 20;
    for _ in 0..frames {
        win.show(&small, 80, 60).unwrap();
    }
    let fps = f64::from(frames) / t.elapsed().as_secs_f64();
    eprintln!("160x120 window, 80x60 image: {fps:.0} frames/s");
    Xvfb::settle();
    check_window(&x, 100, 50);

    check_status_line(&x, &mut win);

    // Bad input is an error, not a panic.
    assert!(win.prepare_frame(&small, 80, 61).is_err());
    assert!(matches!(
        win.present(),
        Err(display::DisplayError::NotPrepared)
    ));
}

/// The status line darkens its band and writes light text into it, leaves every other pixel of
/// the window as the image has it, and goes away again.
fn check_status_line(x: &Xvfb, win: &mut Window) {
    let (x0, y0) = (100u32, 50u32);
    let img = quadrants(160, 120);
    win.set_status(Some("frame 7  25.0 ms  40.0 fps".into()));
    for _ in 0..3 {
        win.show(&img, 160, 120).unwrap();
    }
    let area = win.status_area(160, 120).unwrap().expect("status shown");
    // 11 px text (120/24 < 11): a band at the top left over the red and green quadrants.
    assert!(
        area.x == 0 && area.y == 0 && area.h < 40 && area.w > 80 && area.w <= 160,
        "{area:?}"
    );
    Xvfb::settle();
    let shot = x.screenshot().unwrap();
    let keep = 1.0 - display::overlay::BAND_ALPHA;
    let (mut band, mut text) = (0, 0);
    for y in 0..120 {
        for xx in 0..160 {
            let got = pixel(&shot, x.width, x0 + xx, y0 + y);
            let i = ((y * 160 + xx) * 4) as usize;
            let want = [img[i], img[i + 1], img[i + 2]];
            if !area.contains(xx, y) {
                assert_eq!(got, want, "pixel ({xx},{y}) outside the status line");
                continue;
            }
            let dark = want.map(|c| (f32::from(c) * keep).round() as u8);
            if got == dark {
                band += 1;
            } else {
                // Text: white blended over the darkened picture, lighter in every channel.
                let lighter = got.iter().zip(dark).all(|(g, d)| *g > d);
                assert!(lighter, "({xx},{y}) = {got:?}, band colour {dark:?}");
                text += 1;
            }
        }
    }
    assert!(band > 0 && text > 50, "band {band} text {text} pixels");

    win.set_status(None);
    for _ in 0..3 {
        win.show(&img, 160, 120).unwrap();
    }
    Xvfb::settle();
    check_window(x, x0, y0);
    assert_eq!(win.status_area(160, 120).unwrap(), None);
}
