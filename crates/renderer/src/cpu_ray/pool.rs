//! `cpu-ray`'s buffers kept across frames (one slot per band, reused in band order, and the
//! bins of entry polygons) and the split of the tile images into the rows each band writes, so
//! that a frame allocates and clears only its tile images and the bands write into them
//! directly (no per-band output to copy back).

use super::entry::{Entry, SampleEntries};
use super::frame::GridPixels;
use super::output::SampleRect;
use crate::cpu_pt::frame::FrameGeom;
use crate::cpu_pt::raster::Band;

/// The buffers of one band, kept across frames.
#[derive(Debug, Default)]
pub(super) struct Slot {
    /// The opaque pass's buffers (stop, surface, ray lengths); cpu-pt's colour planes stay
    /// empty: cpu-ray composites into the tile image.
    pub band: Band,
    /// Whether opaque geometry touches the band this frame (else its stop, surface and ray
    /// lengths are not set: the far plane, none, and `fg.ray_len`).
    pub opaque: bool,
    pub entries: Vec<Entry>,
    pub grouped: SampleEntries,
    pub order: Vec<u32>,
}

impl Slot {
    /// Readies the band for the samples `r`, without opaque geometry and entries.
    pub fn reset(&mut self, r: SampleRect) {
        let b = &mut self.band;
        (b.x0, b.y0, b.w, b.h, b.fragments) = (r.x0, r.y0, r.w, r.h, 0);
        self.opaque = false;
        self.entries.clear();
    }

    /// Readies the band for the opaque pass, once per frame: rays stop at the far plane, no
    /// surface, each sample's ray length (the values cpu-pt's `Band::new` sets).
    pub fn ready_opaque(&mut self, fg: &FrameGeom) {
        if self.opaque {
            return;
        }
        self.opaque = true;
        let b = &mut self.band;
        let n = b.w * b.h;
        b.stop.clear();
        b.stop.resize(n, fg.h_of_w(fg.far));
        b.surface.clear();
        b.surface.resize(n, [0.0; 4]);
        b.ray_len.clear();
        for j in 0..b.h {
            let gy = (b.y0 + j as i32) as f32;
            let (x0, w) = (b.x0, b.w);
            b.ray_len
                .extend((0..w).map(|i| fg.ray_len((x0 + i as i32) as f32, gy)));
        }
    }
}

/// The buffers of the bands and the bins of the last frame.
#[derive(Debug, Default)]
pub struct Pool {
    pub(super) slots: Vec<Slot>,
    pub(super) bins: Vec<Vec<u32>>,
}

impl Pool {
    /// At least `n` slots and exactly `n` empty bins.
    pub(super) fn ready(&mut self, n: usize) {
        if self.slots.len() < n {
            self.slots.resize_with(n, Slot::default);
        }
        self.bins.resize_with(n, Vec::new);
        self.bins.iter_mut().for_each(Vec::clear);
    }
}

/// Where one band's samples go: its rows of the tile image (`stride` samples each), starting
/// `off` columns in.
pub(super) struct Target<'a> {
    pub color: &'a mut [[f32; 4]],
    pub depth: &'a mut [f32],
    pub stride: usize,
    pub off: usize,
}

impl Target<'_> {
    /// The image index of band sample (i, j).
    #[inline]
    pub fn at(&self, i: usize, j: usize) -> usize {
        j * self.stride + self.off + i
    }
}

/// The rows of `images` (tile `k` covering `tiles[k]`) that each band of `bands` (tile index,
/// samples; the bands of a tile consecutive, top to bottom, inside its rectangle) writes.
pub(super) fn targets<'a>(
    images: &'a mut [GridPixels],
    tiles: &[SampleRect],
    bands: impl Iterator<Item = (usize, SampleRect)>,
) -> Vec<Target<'a>> {
    // Per tile, its rows not yet handed out and the first of them.
    let mut rest: Vec<(Target<'a>, i32)> = images
        .iter_mut()
        .zip(tiles)
        .map(|(g, t)| {
            let all = Target {
                color: &mut g.color[..],
                depth: &mut g.depth[..],
                stride: t.w,
                off: 0,
            };
            (all, t.y0)
        })
        .collect();
    bands
        .map(|(tile, r)| {
            let t = &tiles[tile];
            let (all, row) = &mut rest[tile];
            let skip = (r.y0 - *row) as usize * t.w;
            let len = r.h * t.w;
            let (color, color_rest) = std::mem::take(&mut all.color)[skip..].split_at_mut(len);
            let (depth, depth_rest) = std::mem::take(&mut all.depth)[skip..].split_at_mut(len);
            (all.color, all.depth, *row) = (color_rest, depth_rest, r.y0 + r.h as i32);
            Target {
                color,
                depth,
                stride: t.w,
                off: (r.x0 - t.x0) as usize,
            }
        })
        .collect()
}
