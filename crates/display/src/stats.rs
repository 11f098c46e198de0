//! The status line's figures: frames per second over the last second, and the line's text; the
//! line that marks a change of detail.

use std::collections::VecDeque;

/// Frames per second measured over a sliding window of the most recent frames.
#[derive(Clone, Debug)]
pub struct FrameMeter {
    /// End times (seconds) of the frames within `window_s` of the newest, and the one before
    /// them (so that frames slower than the window still give a rate).
    ends: VecDeque<f64>,
    window_s: f64,
}

impl Default for FrameMeter {
    fn default() -> Self {
        FrameMeter::new(1.0)
    }
}

impl FrameMeter {
    /// A meter averaging over the last `window_s` seconds (at least a millisecond).
    pub fn new(window_s: f64) -> FrameMeter {
        FrameMeter {
            ends: VecDeque::new(),
            window_s: if window_s.is_finite() {
                window_s.max(1e-3)
            } else {
                1.0
            },
        }
    }

    /// Records a frame that ended at `t` seconds (non-decreasing).
    pub fn record(&mut self, t: f64) {
        self.ends.push_back(t);
        while self.ends.len() > 2 && self.ends.get(1).is_some_and(|&s| t - s > self.window_s) {
            self.ends.pop_front();
        }
    }

    /// Frames per second: the frames that ended in the window, over the time since the end of
    /// the frame before them (0 before two frames).
    pub fn fps(&self) -> f64 {
        match (self.ends.front(), self.ends.back()) {
            (Some(a), Some(b)) if b > a => (self.ends.len() - 1) as f64 / (b - a),
            _ => 0.0,
        }
    }
}

/// The line marking the first frame of a new level of detail (or a full-quality frame of a new
/// view): `detail full|reduced: frame N started at S s, presented at T s`, on the script's
/// clock (seconds since the first frame): `started` when the frame took its input, `presented`
/// once it was shown. The display benchmark measures the time from the last input to full
/// quality with it.
pub fn detail_line(frame: u64, started: f64, presented: f64, reduced: bool) -> String {
    format!(
        "detail {}: frame {frame} started at {started:.3} s, presented at {presented:.3} s",
        if reduced { "reduced" } else { "full" }
    )
}

/// The status line: `frame N  X ms  Y fps  Z tets/s  lod on (interacting)|full`.
/// `lod` says whether this frame was drawn at reduced resolution.
pub fn status_line(frame: u64, frame_s: f64, fps: f64, tets_per_s: f64, lod: bool) -> String {
    format!(
        "frame {frame}  {:.1} ms  {fps:.1} fps  {tets_per_s:.3e} tets/s  lod {}",
        frame_s * 1e3,
        if lod { "on (interacting)" } else { "full" }
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fps_counts_frames_over_the_last_second() {
        let mut m = FrameMeter::default();
        assert_eq!(m.fps(), 0.0);
        m.record(0.0);
        assert_eq!(m.fps(), 0.0);
        // 10 frames/s for 3 s, then 4 frames/s: the window forgets the fast part.
        for k in 1..=30 {
            m.record(f64::from(k) * 0.1);
        }
        assert!((m.fps() - 10.0).abs() < 1e-9, "{}", m.fps());
        for k in 1..=8 {
            m.record(3.0 + f64::from(k) * 0.25);
        }
        assert!((m.fps() - 4.0).abs() < 1e-9, "{}", m.fps());
        // Frames slower than the window: the rate of the last one.
        m.record(10.0);
        m.record(12.5);
        assert!((m.fps() - 0.4).abs() < 1e-9, "{}", m.fps());
    }

    #[test]
    fn status_line_names_every_figure() {
        let s = status_line(42, 0.0853, 11.72, 2.5e6, true);
        assert_eq!(
            s,
            "frame 42  85.3 ms  11.7 fps  2.500e6 tets/s  lod on (interacting)"
        );
        assert!(status_line(1, 1.0, 1.0, 1.0, false).ends_with("lod full"));
    }

    #[test]
    fn detail_line_names_level_frame_and_times() {
        // The display benchmark (xtask bench_display.rs) parses exactly these lines.
        assert_eq!(
            detail_line(120, 11.9, 12.34567, false),
            "detail full: frame 120 started at 11.900 s, presented at 12.346 s"
        );
        assert_eq!(
            detail_line(7, 0.95, 1.0, true),
            "detail reduced: frame 7 started at 0.950 s, presented at 1.000 s"
        );
    }
}
