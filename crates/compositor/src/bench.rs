//! Benchmark entry points for `cargo xtask bench`: one dense or sparse tile composited by
//! every rank, with per-frame statistics reduced over ranks, and a memory-copy baseline.

use crate::image::Image;
use crate::stats::{bytes_bounds, BytesBounds, FrameStats};
use crate::{composite, CompositeError, Contribution, Mode, Options, TileSpec};
use comm::{Communicator, ReduceOp};
use geom::Rect;
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// One frame's statistics over all ranks.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FrameSummary {
    /// Slowest rank's compositing time.
    pub total_s: f64,
    pub blend_s_max: f64,
    pub compress_s_max: f64,
    /// Summed over ranks.
    pub bytes_sent: u64,
    pub messages_sent: u64,
}

/// Collective: reduce one frame's per-rank statistics.
pub fn summarize(comm: &dyn Communicator, s: &FrameStats) -> Result<FrameSummary, CompositeError> {
    let mut t = [s.total_s, s.blend_s, s.compress_s];
    comm.allreduce_f64(&mut t, ReduceOp::Max)?;
    let mut b = [s.bytes_sent, s.messages_sent];
    comm.allreduce_u64(&mut b, ReduceOp::Sum)?;
    Ok(FrameSummary {
        total_s: t[0],
        blend_s_max: t[1],
        compress_s_max: t[2],
        bytes_sent: b[0],
        messages_sent: b[1],
    })
}

/// This rank's synthetic image for a `w × h` tile: the footprint is the whole tile, the
/// active pixels a rectangle of about `share` of it, placed differently on each rank;
/// translucent colour and a depth, in `opts.format`.
pub fn synthetic_image(rank: usize, w: usize, h: usize, share: f64, opts: &Options) -> Image {
    let s = share.clamp(0.0, 1.0).sqrt();
    let (aw, ah) = (
        ((w as f64) * s).round() as usize,
        ((h as f64) * s).round() as usize,
    );
    let (ox, oy) = ((rank * 37) % (w - aw + 1), (rank * 23) % (h - ah + 1));
    let mut px = vec![[0.0f32; 4]; w * h];
    let mut depth = vec![crate::FAR_DEPTH; w * h];
    for y in oy..oy + ah {
        for x in ox..ox + aw {
            let a = 0.25 + 0.5 * ((x + y + rank) % 7) as f32 / 7.0;
            px[y * w + x] = [a * 0.5, a * 0.25, a * 0.75, a];
            depth[y * w + x] = 0.1 + 0.8 * ((x * 3 + y * 5 + rank * 11) % 97) as f32 / 97.0;
        }
    }
    let rect = Rect::new(0, 0, w as i64, h as i64);
    let with_depth = (opts.mode == Mode::Z).then_some(depth);
    // The buffers have w·h entries, so this cannot fail.
    Image::from_rgba_f32(rect, opts.format, &px, with_depth).unwrap_or(Image {
        rect,
        format: opts.format,
        color: Vec::new(),
        depth: None,
    })
}

/// Composite `frames` frames of one `w × h` tile displayed on rank 0, every rank contributing
/// [`synthetic_image`]; returns each frame's summary over ranks (collective).
pub fn run_case(
    comm: &dyn Communicator,
    opts: &Options,
    w: usize,
    h: usize,
    share: f64,
    frames: usize,
) -> Result<Vec<FrameSummary>, CompositeError> {
    let tiles = [TileSpec {
        id: 0,
        rect: Rect::new(0, 0, w as i64, h as i64),
        display_rank: 0,
    }];
    let img = synthetic_image(comm.rank(), w, h, share, opts);
    let mut out = Vec::with_capacity(frames);
    for _ in 0..frames {
        let mine = vec![Contribution {
            tile: 0,
            image: img.clone(),
        }];
        let (_, stats) = composite(comm, &tiles, mine, opts)?;
        out.push(summarize(comm, &stats)?);
    }
    Ok(out)
}

/// Collective: choose radix-k's k for `opts` by measurement: the median composite time of
/// `frames` frames of [`run_case`] for each k in 2, 4, 8, 16 (up to the rank count); the
/// fastest k (the same on every rank, since times are reduced to the slowest rank).
pub fn tune_radix_k(
    comm: &dyn Communicator,
    opts: &Options,
    w: usize,
    h: usize,
    share: f64,
    frames: usize,
) -> Result<usize, CompositeError> {
    let mut best = (f64::INFINITY, 8);
    for k in [2usize, 4, 8, 16]
        .into_iter()
        .filter(|&k| k == 2 || k <= comm.size())
    {
        let o = Options {
            radix_k: Some(k),
            single: crate::SingleImage::RadixK,
            ..opts.clone()
        };
        let mut t: Vec<f64> = run_case(comm, &o, w, h, share, frames.max(1))?
            .iter()
            .map(|f| f.total_s)
            .collect();
        t.sort_by(f64::total_cmp);
        let median = t[t.len() / 2];
        if median < best.0 {
            best = (median, k);
        }
    }
    Ok(best.1)
}

/// The byte bounds for [`run_case`]'s tile with `opts.format` (plus depth in z mode).
pub fn case_bounds(p: usize, w: usize, h: usize, opts: &Options) -> BytesBounds {
    let b = opts.format.bytes_per_pixel() + if opts.mode == Mode::Z { 4 } else { 0 };
    bytes_bounds(p, w * h, b)
}

/// Memory bandwidth of one core: bytes per second copying a `bytes`-byte buffer (best of 5).
pub fn copy_bandwidth(bytes: usize) -> f64 {
    let src = vec![1u8; bytes];
    let mut dst = vec![0u8; bytes];
    let mut best = f64::INFINITY;
    for _ in 0..5 {
        let t = Instant::now();
        dst.copy_from_slice(&src);
        std::hint::black_box(&mut dst);
        best = best.min(t.elapsed().as_secs_f64());
    }
    // Read plus write traffic.
    2.0 * bytes as f64 / best.max(1e-9)
}
