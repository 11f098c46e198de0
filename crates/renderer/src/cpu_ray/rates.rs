//! `cpu-ray`'s raw rates on a real scene and view, measured in one run (as cpu-pt's
//! [`crate::cpu_pt::rates`]): the real frame, the same frame with no walk (the per-frame setup:
//! entry polygons, their rasterization per band, the opaque pass, the output) and with a
//! trivial body (every segment composites a constant: the walk's own rate in steps/s — exits,
//! the tet-to-tet moves, compositing — without the pre-integrated shading), and the ratio of
//! the real frame to what those rates predict for its steps.

use super::walk::WalkBody;
use super::CpuRayBackend;
use crate::backend::{Backend, FrameView, RenderError, RenderTimings};
pub use crate::rates::RateOptions;
use crate::rates::{per, ratio_to_raw, timed_frames};
use crate::scene::Scene;
use serde::Serialize;

/// The frames of one body.
#[derive(Clone, Debug, Serialize)]
pub struct BodyRun {
    pub body: &'static str,
    /// Median seconds of `Backend::render`.
    pub frame_s: f64,
    /// The stage timings of the frame nearest the median.
    pub timings: RenderTimings,
    /// Tets visited, segments composited and entries rasterized (last frame).
    pub steps: u64,
    pub fragments: u64,
    pub entries: u64,
}

/// Rates of one scene and view.
#[derive(Clone, Debug, Serialize)]
pub struct RateReport {
    pub tets: u64,
    pub width: u32,
    pub height: u32,
    pub threads: usize,
    pub simd: bool,
    pub full: BodyRun,
    pub trivial: BodyRun,
    pub skip: BodyRun,
    /// Real tets/s: tets / full frame.
    pub tets_per_s: f64,
    /// Steps per second of the trivial body, above the frame without a walk.
    pub walk_steps_per_s: f64,
    /// Steps per second of the real body, above the frame without a walk.
    pub full_steps_per_s: f64,
    /// The frame the raw rates predict: the frame without a walk + real steps / walk rate.
    pub raw_frame_s: f64,
    /// Real frame / raw frame (1 would be shading as cheap as the trivial body).
    pub ratio_to_raw: f64,
}

fn run_body(
    b: &mut CpuRayBackend,
    scene: &Scene,
    view: &FrameView,
    body: WalkBody,
    opts: &RateOptions,
) -> Result<BodyRun, RenderError> {
    b.set_walk_body(body);
    b.set_simd(opts.simd);
    let (frame_s, timings) = timed_frames(opts.frames, || Ok(b.render(scene, view)?.1))?;
    let s = b.last_stats();
    Ok(BodyRun {
        body: match body {
            WalkBody::Full => "full",
            WalkBody::Trivial => "trivial",
            WalkBody::Skip => "skip",
        },
        frame_s,
        timings,
        steps: s.steps,
        fragments: s.fragments,
        entries: s.entries,
    })
}

/// Measures the three bodies on `scene` seen through `view`; leaves the backend with the real
/// body and its former SIMD setting.
pub fn measure(
    b: &mut CpuRayBackend,
    scene: &Scene,
    view: &FrameView,
    opts: &RateOptions,
) -> Result<RateReport, RenderError> {
    let before = b.walk_mode();
    let runs = [WalkBody::Full, WalkBody::Trivial, WalkBody::Skip]
        .map(|body| run_body(b, scene, view, body, opts));
    b.set_walk_body(WalkBody::Full);
    b.set_simd(before.simd);
    let [full, trivial, skip] = runs;
    let (full, trivial, skip) = (full?, trivial?, skip?);
    let walk = per(trivial.steps, trivial.frame_s - skip.frame_s);
    let raw_frame_s = skip.frame_s + full.steps as f64 / walk;
    Ok(RateReport {
        tets: scene.piece.tets.len() as u64,
        width: view.wall_width,
        height: view.wall_height,
        threads: rayon::current_num_threads(),
        simd: opts.simd && crate::cpu_pt::simd::available(),
        tets_per_s: per(scene.piece.tets.len() as u64, full.frame_s),
        walk_steps_per_s: walk,
        full_steps_per_s: per(full.steps, full.frame_s - skip.frame_s),
        raw_frame_s,
        ratio_to_raw: ratio_to_raw(full.frame_s, raw_frame_s),
        full,
        trivial,
        skip,
    })
}

#[cfg(test)]
mod tests {
    use super::super::walk::WalkMode;
    use super::*;
    use crate::reference::scenes::{gray_tf, grid_piece, volume_scene};
    use geom::camera::Camera;

    #[test]
    fn bodies_walk_the_same_rays_and_the_trivial_one_never_stops_early() {
        // A 4³ grid of 384 tets, opacity 1 with a short unit distance: the real body
        // saturates rays early, the trivial one walks each to the far side.
        let piece = grid_piece(4, [-1.0; 3], [1.0; 3], |p| 0.5 + 0.25 * p[0]);
        let scene = volume_scene(piece, gray_tf(&[(0.0, 1.0), (1.0, 1.0)]), 0.05);
        let mut cam = Camera::default();
        cam.reset(&scene.bounds(), 1.0);
        let view = FrameView::single(cam, 48, 48);
        let mut b = CpuRayBackend::new();
        b.set_simd(false);
        let opts = RateOptions {
            frames: 1,
            simd: true,
        };
        let r = measure(&mut b, &scene, &view, &opts).unwrap();
        assert_eq!(r.tets, 384);
        // The same entries in every body; no walk without one.
        assert_eq!(r.full.entries, r.skip.entries);
        assert_eq!(r.full.entries, r.trivial.entries);
        assert!(r.full.entries > 500);
        assert_eq!((r.skip.steps, r.skip.fragments), (0, 0));
        // Saturation stops the real walk short of the trivial one.
        assert!(r.trivial.steps > r.full.steps && r.full.steps > 0);
        assert!(r.trivial.fragments <= r.trivial.steps && r.trivial.fragments > 1000);
        assert!(r.raw_frame_s > 0.0 && r.walk_steps_per_s > 0.0);
        let real = WalkMode {
            body: WalkBody::Full,
            simd: false,
        };
        assert_eq!(b.walk_mode(), real);
    }
}
