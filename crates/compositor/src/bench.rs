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
    /// Slowest rank's time in the communicator (transfers and waiting).
    pub comm_s_max: f64,
    /// Summed over ranks.
    pub bytes_sent: u64,
    pub messages_sent: u64,
}

/// Collective: reduce one frame's per-rank statistics.
pub fn summarize(comm: &dyn Communicator, s: &FrameStats) -> Result<FrameSummary, CompositeError> {
    let mut t = [s.total_s, s.blend_s, s.compress_s, s.comm_s];
    comm.allreduce_f64(&mut t, ReduceOp::Max)?;
    let mut b = [s.bytes_sent, s.messages_sent];
    comm.allreduce_u64(&mut b, ReduceOp::Sum)?;
    Ok(FrameSummary {
        total_s: t[0],
        blend_s_max: t[1],
        compress_s_max: t[2],
        comm_s_max: t[3],
        bytes_sent: b[0],
        messages_sent: b[1],
    })
}

/// This rank's synthetic image for a `w × h` tile: the footprint is the whole tile, the
/// active pixels a rectangle of about `share` of it, placed differently on each rank;
/// translucent colour and a depth, in `opts.format`. The colours repeat every 7 pixels, which
/// lz4 compresses far better than any rendered image (see [`noisy_image`]).
pub fn synthetic_image(rank: usize, w: usize, h: usize, share: f64, opts: &Options) -> Image {
    pattern_image(rank, w, h, share, opts, false)
}

/// [`synthetic_image`] with every active pixel's colour scaled by its own factor in
/// [0.95, 1): like a rendered RGBA32F image, no two neighbouring pixels share their low
/// mantissa bits, so lz4 finds little to compress.
pub fn noisy_image(rank: usize, w: usize, h: usize, share: f64, opts: &Options) -> Image {
    pattern_image(rank, w, h, share, opts, true)
}

fn pattern_image(
    rank: usize,
    w: usize,
    h: usize,
    share: f64,
    opts: &Options,
    noise: bool,
) -> Image {
    let s = share.clamp(0.0, 1.0).sqrt();
    let (aw, ah) = (
        ((w as f64) * s).round() as usize,
        ((h as f64) * s).round() as usize,
    );
    let (ox, oy) = ((rank * 37) % (w - aw + 1), (rank * 23) % (h - ah + 1));
    let mut px = vec![[0.0f32; 4]; w * h];
    let mut depth = vec![crate::FAR_DEPTH; w * h];
    let mut rng = crate::check::Rng::new(rank as u64 + 1);
    for y in oy..oy + ah {
        for x in ox..ox + aw {
            let mut a = 0.25 + 0.5 * ((x + y + rank) % 7) as f32 / 7.0;
            if noise {
                a *= 1.0 - 0.05 * rng.unit();
            }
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

/// One benchmark case: a `w × h` tile displayed on rank 0, `share` of each rank's image
/// active, composited `frames` times; `noisy` picks [`noisy_image`] over [`synthetic_image`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Workload {
    pub w: usize,
    pub h: usize,
    pub share: f64,
    pub frames: usize,
    pub noisy: bool,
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
    let work = Workload {
        w,
        h,
        share,
        frames,
        noisy: false,
    };
    run_workload(comm, opts, &work)
}

/// [`run_case`] for any [`Workload`] (collective). Each frame starts after a barrier, so its
/// time is the compositing's own, not the ranks' skew in preparing their input.
pub fn run_workload(
    comm: &dyn Communicator,
    opts: &Options,
    work: &Workload,
) -> Result<Vec<FrameSummary>, CompositeError> {
    let (w, h) = (work.w, work.h);
    let tiles = [TileSpec {
        id: 0,
        rect: Rect::new(0, 0, w as i64, h as i64),
        display_rank: 0,
    }];
    let make = if work.noisy {
        noisy_image
    } else {
        synthetic_image
    };
    let img = make(comm.rank(), w, h, work.share, opts);
    let mut out = Vec::with_capacity(work.frames);
    for _ in 0..work.frames {
        let mine = vec![Contribution {
            tile: 0,
            image: img.clone(),
        }];
        // Every rank starts the frame together: the time is the compositing's own, not the
        // skew of the ranks' copying of their input (a fresh allocation's page faults).
        comm.barrier()?;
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

/// Collective: the copy bandwidth of the whole machine as these ranks see it, every rank
/// copying a `bytes`-byte buffer at once (repeated to at least 32 MiB per rank), timed from one
/// barrier to the next: read plus write bytes per second, summed over ranks (best of 5). With
/// P ranks oversubscribed on fewer cores this is what those cores achieve, not P times one.
pub fn copy_bandwidth_all(comm: &dyn Communicator, bytes: usize) -> Result<f64, CompositeError> {
    let bytes = bytes.max(1);
    let reps = (32usize << 20).div_ceil(bytes);
    let src = vec![1u8; bytes];
    let mut dst = vec![0u8; bytes];
    // Touch every page before timing.
    dst.copy_from_slice(&src);
    let mut best = f64::INFINITY;
    for _ in 0..5 {
        comm.barrier()?;
        let t = Instant::now();
        for _ in 0..reps {
            dst.copy_from_slice(std::hint::black_box(&src));
            std::hint::black_box(&mut dst);
        }
        comm.barrier()?;
        let mut e = [t.elapsed().as_secs_f64()];
        comm.allreduce_f64(&mut e, ReduceOp::Max)?;
        best = best.min(e[0]);
    }
    Ok(2.0 * (bytes * reps) as f64 * comm.size() as f64 / best.max(1e-9))
}

/// Collective: the rate of one message between two ranks as the compositor sends it, every
/// even rank sending `bytes` to the next odd rank while that one sends `bytes` back (one
/// [`Communicator::exchange`] each, as a binary-swap round does): bytes received per second
/// on one rank, the median of 5 (a lone last rank of an odd count sits out). On one host this
/// is MPI's shared-memory path: with no single-copy mechanism, a copy into shared memory and
/// one out of it, plus the receive buffer's allocation.
pub fn transfer_bandwidth(comm: &dyn Communicator, bytes: usize) -> Result<f64, CompositeError> {
    let (me, p) = (comm.rank(), comm.size());
    let peer = if me % 2 == 0 { me + 1 } else { me - 1 };
    let data = vec![1u8; bytes.max(1)];
    let mut times = Vec::with_capacity(6);
    for _ in 0..6 {
        comm.barrier()?;
        let t = Instant::now();
        if peer < p {
            let got = comm.exchange(&[(peer, 1, &data)], &[(peer, 1)])?;
            std::hint::black_box(&got);
        }
        let mut e = [t.elapsed().as_secs_f64()];
        comm.allreduce_f64(&mut e, ReduceOp::Max)?;
        times.push(e[0]);
    }
    // The first is a warm-up.
    let mut t = times[1..].to_vec();
    t.sort_by(f64::total_cmp);
    Ok(data.len() as f64 / t[t.len() / 2].max(1e-9))
}

/// A lower bound on the time to composite one `n`-pixel tile of `b` bytes a pixel on `p` ranks
/// with `share` of it active, at `copy_all` bytes per second of machine copy bandwidth (read
/// plus write, as [`copy_bandwidth_all`] measures). It counts the memory traffic no strategy
/// avoids: (P−1) blends, each reading two images and writing one, 3·(P−1)·N·b; and the
/// (P−1)·N·b bytes that must leave their ranks, each copied at least once between address
/// spaces (on one host a network transfer is a memory copy: read plus write, 2·(P−1)·N·b).
/// In all 5·(P−1)·N·b·share bytes of traffic. It leaves out latency, the conversion of the
/// input images and the final tile, and Open MPI's second copy when its shared-memory
/// transport runs without a single-copy mechanism (as here), so it is not attainable.
pub fn time_bound_s(p: usize, n: usize, b: usize, share: f64, copy_all: f64) -> f64 {
    let traffic = 5.0 * p.saturating_sub(1) as f64 * n as f64 * b as f64 * share;
    traffic / copy_all.max(1.0)
}

#[cfg(test)]
mod tests {
    #[test]
    fn time_bound_counts_blend_and_transfer_traffic() {
        // P = 3, 10 pixels of 16 bytes, half active: 5 · 2 · 160 · 0.5 = 800 bytes.
        assert_eq!(super::time_bound_s(3, 10, 16, 0.5, 400.0), 2.0);
        assert_eq!(super::time_bound_s(1, 10, 16, 1.0, 400.0), 0.0);
    }

    #[test]
    fn copy_bandwidth_all_sums_ranks() {
        let bw = comm::threads::run_ok(2, |c| super::copy_bandwidth_all(c, 1 << 16));
        for b in &bw {
            assert!(b.as_ref().is_ok_and(|v| *v > 0.0), "{b:?}");
        }
        // Every rank gets the same (reduced) figure.
        assert_eq!(bw[0], bw[1]);
    }
}
