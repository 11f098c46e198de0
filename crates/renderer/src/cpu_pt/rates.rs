//! The backend's raw rates on a real scene and view, measured in one run: the real frame, the
//! same frame with the per-pixel body skipped (setup rate: tets/s of everything per tet —
//! transform, classification, sort, setup, row spans) and with a trivial body (fill rate:
//! samples/s of the span loop blending a constant), and the ratio of the real frame to what
//! those two rates predict for its tets and fragments.

use super::raster::{PixelBody, RasterMode};
use super::CpuPtBackend;
use crate::backend::{Backend, FrameView, RenderError, RenderTimings};
pub use crate::rates::RateOptions;
use crate::rates::{per, ratio_to_raw, timed_frames};
use crate::scene::Scene;
use serde::Serialize;

/// The frames of one per-pixel body.
#[derive(Clone, Debug, Serialize)]
pub struct BodyRun {
    pub body: &'static str,
    /// Median seconds of `Backend::render`.
    pub frame_s: f64,
    /// The stage timings of the median frame.
    pub timings: RenderTimings,
    pub tets_drawn: u64,
    /// Samples the body composited (for the trivial body: unsaturated span samples).
    pub fragments: u64,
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
    /// Tets drawn per second with the per-pixel body skipped.
    pub setup_tets_per_s: f64,
    /// Span samples per second of the trivial body, above the skipped frame.
    pub fill_fragments_per_s: f64,
    /// Fragments per second of the real body, above the skipped frame.
    pub full_fragments_per_s: f64,
    /// The frame the raw rates predict: tets drawn / setup rate + real fragments / fill rate.
    pub raw_frame_s: f64,
    /// Real frame / raw frame (1 would be a real body as cheap as the trivial one).
    pub ratio_to_raw: f64,
}

fn run_body(
    b: &mut CpuPtBackend,
    scene: &Scene,
    view: &FrameView,
    body: PixelBody,
    opts: &RateOptions,
) -> Result<BodyRun, RenderError> {
    b.set_raster_mode(RasterMode {
        body,
        simd: opts.simd,
    });
    let (frame_s, timings) = timed_frames(opts.frames, || Ok(b.render(scene, view)?.1))?;
    let stats = b.last_stats();
    Ok(BodyRun {
        body: match body {
            PixelBody::Full => "full",
            PixelBody::Trivial => "trivial",
            PixelBody::Skip => "skip",
        },
        frame_s,
        timings,
        tets_drawn: stats.tets_drawn,
        fragments: stats.fragments,
    })
}

/// Measures the three bodies on `scene` seen through `view`; leaves the backend with the real
/// body.
pub fn measure(
    b: &mut CpuPtBackend,
    scene: &Scene,
    view: &FrameView,
    opts: &RateOptions,
) -> Result<RateReport, RenderError> {
    let full = run_body(b, scene, view, PixelBody::Full, opts);
    let trivial = full.and_then(|f| Ok((f, run_body(b, scene, view, PixelBody::Trivial, opts)?)));
    let skip =
        trivial.and_then(|(f, t)| Ok((f, t, run_body(b, scene, view, PixelBody::Skip, opts)?)));
    b.set_raster_mode(RasterMode {
        body: PixelBody::Full,
        simd: opts.simd,
    });
    let (full, trivial, skip) = skip?;
    let setup = per(skip.tets_drawn, skip.frame_s);
    let fill = per(trivial.fragments, trivial.frame_s - skip.frame_s);
    let raw_frame_s = full.tets_drawn as f64 / setup + full.fragments as f64 / fill;
    let tets = scene.piece.tets.len() as u64;
    Ok(RateReport {
        tets,
        width: view.wall_width,
        height: view.wall_height,
        threads: rayon::current_num_threads(),
        simd: opts.simd && super::simd::available(),
        tets_per_s: per(tets, full.frame_s),
        setup_tets_per_s: setup,
        fill_fragments_per_s: fill,
        full_fragments_per_s: per(full.fragments, full.frame_s - skip.frame_s),
        raw_frame_s,
        ratio_to_raw: ratio_to_raw(full.frame_s, raw_frame_s),
        full,
        trivial,
        skip,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backend::Piece;
    use geom::camera::Camera;

    #[test]
    fn bodies_count_the_same_tets_and_consistent_fragments() {
        let m = mesh::synthetic::synthetic(6);
        let arr = &m.point_arrays[0];
        let s: Vec<f64> = (0..arr.len()).map(|i| arr.magnitude(i)).collect();
        let (lo, hi) = arr.range(None).unwrap();
        let mut tf = crate::transfer::TransferFunction::preset("Cool to Warm").unwrap();
        tf.rescale(lo, hi);
        let scene = Scene {
            piece: Piece::from_mesh(&m, &s).unwrap(),
            opaque: Default::default(),
            tf,
            unit_distance: 0.1,
            volume: true,
            generation: 1,
        };
        let mut cam = Camera::default();
        cam.reset(&m.bounds(), 1.0);
        let view = FrameView::single(cam, 64, 64);
        let mut b = CpuPtBackend::new();
        let opts = RateOptions {
            frames: 1,
            simd: true,
        };
        let r = measure(&mut b, &scene, &view, &opts).unwrap();
        assert_eq!(r.tets, 5 * 6 * 6 * 6);
        assert_eq!(r.full.tets_drawn, r.skip.tets_drawn);
        assert_eq!(r.full.tets_drawn, r.trivial.tets_drawn);
        assert_eq!(r.skip.fragments, 0);
        // The spans are a superset of the samples the exact test keeps.
        assert!(r.trivial.fragments >= r.full.fragments && r.full.fragments > 1000);
        assert!(r.setup_tets_per_s > 0.0 && r.raw_frame_s > 0.0);
        assert_eq!(b.raster_mode().body, PixelBody::Full);
    }
}
