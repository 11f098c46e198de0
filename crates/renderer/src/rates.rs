//! What the CPU backends' raw-rate measurements share ([`crate::cpu_pt::rates`],
//! [`crate::cpu_ray::rates`]): the options, the median of timed frames after a warm-up, and the
//! rate and ratio arithmetic.

use crate::backend::{RenderError, RenderTimings};
use std::time::Instant;

/// How to measure.
#[derive(Clone, Copy, Debug)]
pub struct RateOptions {
    /// Timed frames per body (after one warm-up frame each); the median is reported.
    pub frames: usize,
    /// Let the real body use SIMD.
    pub simd: bool,
}

fn median(xs: &mut [f64]) -> f64 {
    xs.sort_by(f64::total_cmp);
    match xs.len() {
        0 => 0.0,
        n if n % 2 == 1 => xs[n / 2],
        n => 0.5 * (xs[n / 2 - 1] + xs[n / 2]),
    }
}

/// One warm-up call of `render`, then `frames` (at least one) timed ones: the median seconds
/// and the stage timings of the frame nearest it.
pub(crate) fn timed_frames(
    frames: usize,
    mut render: impl FnMut() -> Result<RenderTimings, RenderError>,
) -> Result<(f64, RenderTimings), RenderError> {
    render()?;
    let mut runs = Vec::with_capacity(frames.max(1));
    for _ in 0..frames.max(1) {
        let t = Instant::now();
        let timings = render()?;
        runs.push((t.elapsed().as_secs_f64(), timings));
    }
    let mut secs: Vec<f64> = runs.iter().map(|r| r.0).collect();
    let frame_s = median(&mut secs);
    let timings = runs
        .iter()
        .min_by(|a, b| (a.0 - frame_s).abs().total_cmp(&(b.0 - frame_s).abs()))
        .map_or_else(RenderTimings::default, |r| r.1);
    Ok((frame_s, timings))
}

/// `n` per `s` seconds (infinite for no time: a difference lost in the noise).
pub(crate) fn per(n: u64, s: f64) -> f64 {
    if s > 0.0 {
        n as f64 / s
    } else {
        f64::INFINITY
    }
}

/// The real frame over the one the raw rates predict (NaN when that is not positive).
pub(crate) fn ratio_to_raw(real_s: f64, raw_s: f64) -> f64 {
    if raw_s > 0.0 {
        real_s / raw_s
    } else {
        f64::NAN
    }
}
