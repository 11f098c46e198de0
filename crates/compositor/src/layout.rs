//! A tile's pixel order: row-major, or interlaced (rows in bit-reversed order, so that any
//! contiguous range of pixels samples the whole tile); footprints in that order; an image's
//! sparse form over that order (the final tile is put back together by `assemble`).

use crate::image::{ColorFormat, Image};
use crate::runs::Builder;
use crate::sparse::{Sparse, View};
use crate::FAR_DEPTH;
use geom::Rect;
use std::borrow::Cow;

/// Pixel order of one tile of `w × h` pixels: linear index `i` is row `slot_row[i / w]`,
/// column `i % w`.
pub(crate) struct Layout {
    pub(crate) w: usize,
    pub(crate) h: usize,
    slot_row: Vec<u32>,
}

impl Layout {
    /// The order of a `w × h` tile; `None` if it has 2^32 pixels or more.
    pub(crate) fn new(w: usize, h: usize, interlace: bool) -> Option<Layout> {
        let n = w.checked_mul(h)?;
        if n >= u32::MAX as usize {
            return None;
        }
        let slot_row = if interlace && h > 2 {
            let bits = usize::BITS - (h - 1).leading_zeros();
            (0..1usize << bits)
                .map(|s| (s.reverse_bits() >> (usize::BITS - bits)) as u32)
                .filter(|&r| (r as usize) < h)
                .collect()
        } else {
            (0..h as u32).collect()
        };
        Some(Layout { w, h, slot_row })
    }

    pub(crate) fn pixels(&self) -> usize {
        self.w * self.h
    }

    /// Index of a footprint (tile-relative `x0..x1`, `y0..y1`) for fast overlap tests.
    pub(crate) fn footprint(&self, x0: usize, y0: usize, x1: usize, y1: usize) -> Footprint {
        let mut pre = Vec::with_capacity(self.h + 1);
        pre.push(0u32);
        let mut acc = 0u32;
        for &r in &self.slot_row {
            acc += u32::from((r as usize) >= y0 && (r as usize) < y1);
            pre.push(acc);
        }
        Footprint {
            x0,
            x1,
            y0,
            y1,
            pre,
        }
    }

    /// The sparse form of `img` (whose rect lies inside `tile`), over the tile's whole order.
    /// Over mode (`z == false`): active where alpha > 0; z mode: where depth < far.
    pub(crate) fn sparse_of(&self, tile: &Rect, img: &Image, z: bool) -> Sparse {
        let (fx0, fy0) = (
            (img.rect.x - tile.x) as usize,
            (img.rect.y - tile.y) as usize,
        );
        let (fw, fh) = (img.rect.w as usize, img.rect.h as usize);
        let mut b = Builder::with_capacity(z, fw * fh);
        let depth = img.depth.as_deref().filter(|_| z);
        let pb = img.format.bytes_per_pixel();
        for &row in &self.slot_row {
            let row = row as usize;
            if row < fy0 || row >= fy0 + fh {
                b.skip(self.w);
                continue;
            }
            b.skip(fx0);
            let base = (row - fy0) * fw;
            let bytes = &img.color[base * pb..(base + fw) * pb];
            let scratch;
            // RGBA32F rows are read in place; other formats are converted once.
            let c: &[[f32; 4]] = match bytemuck::try_cast_slice(bytes) {
                Ok(c) if img.format == ColorFormat::Rgba32F && cfg!(target_endian = "little") => c,
                _ => {
                    scratch = img.format.get_all(bytes);
                    &scratch
                }
            };
            match depth {
                Some(d) => {
                    let d = &d[base..base + fw];
                    b.push_filtered(c, Some(d), d, |&v| v < FAR_DEPTH);
                }
                None => b.push_filtered(c, None, c, |p| p[3] > 0.0),
            }
            b.skip(self.w - fx0 - fw);
        }
        b.finish()
    }

    /// `img` in this layout, read in place when it can be: a row-major layout, an image that
    /// covers the whole tile with every pixel active (`full`, see [`all_active`]); else its
    /// sparse form ([`Layout::sparse_of`]).
    pub(crate) fn view_of<'i>(&self, tile: &Rect, img: &'i Image, z: bool, full: bool) -> View<'i> {
        let n = self.pixels();
        let row_major = self
            .slot_row
            .iter()
            .enumerate()
            .all(|(i, &r)| r as usize == i);
        let covers = img.rect == *tile && img.pixel_count() == n;
        let color = (img.format == ColorFormat::Rgba32F && cfg!(target_endian = "little"))
            .then(|| bytemuck::try_cast_slice::<u8, [f32; 4]>(&img.color).ok())
            .flatten();
        let depth = img.depth.as_deref().filter(|d| d.len() == n);
        match color {
            Some(c) if full && row_major && covers && c.len() == n && (!z || depth.is_some()) => {
                View {
                    len: n,
                    runs: Cow::Owned(if n > 0 { vec![[0, n as u32]] } else { vec![] }),
                    color: Cow::Borrowed(c),
                    depth: depth.filter(|_| z).map(Cow::Borrowed),
                }
            }
            _ => self.sparse_of(tile, img, z).into(),
        }
    }

    /// For each row of the tile, top to bottom, its slot in the layout order.
    pub(crate) fn slots_by_row(&self) -> Vec<u32> {
        let mut inv = vec![0u32; self.h];
        for (slot, &row) in self.slot_row.iter().enumerate() {
            inv[row as usize] = slot as u32;
        }
        inv
    }
}

/// Whether every pixel of `img` is active (over mode: alpha > 0; z mode, `z`: depth nearer
/// than [`FAR_DEPTH`]), checked for RGBA32F images that can be read in place (others:
/// `false`; they are converted anyway). One read of the alpha (or depth) channel.
pub(crate) fn all_active(img: &Image, z: bool) -> bool {
    if img.format != ColorFormat::Rgba32F || img.pixel_count() == 0 {
        return false;
    }
    // Blocks of pixels tested without branches, stopping at the first block with a miss.
    const BLOCK: usize = 1024;
    match (&img.depth, z) {
        (Some(d), true) => d
            .chunks(BLOCK)
            .all(|b| b.iter().fold(true, |a, &v| a & (v < FAR_DEPTH))),
        (None, true) => false,
        (_, false) => match bytemuck::try_cast_slice::<u8, [f32; 4]>(&img.color) {
            Ok(c) if cfg!(target_endian = "little") => c
                .chunks(BLOCK)
                .all(|b| b.iter().fold(true, |a, p| a & (p[3] > 0.0))),
            _ => false,
        },
    }
}

/// A footprint rectangle of a tile, with prefix counts of its rows in layout order.
pub(crate) struct Footprint {
    x0: usize,
    x1: usize,
    y0: usize,
    y1: usize,
    /// `pre[s]`: how many of the first `s` slots hold a row of the footprint.
    pre: Vec<u32>,
}

impl Footprint {
    fn slot_in(&self, s: usize) -> bool {
        self.pre[s + 1] > self.pre[s]
    }

    fn cols_overlap(&self, a: usize, b: usize) -> bool {
        a < self.x1 && b > self.x0
    }

    /// Whether any pixel of the linear range `lo..hi` lies in the footprint.
    pub(crate) fn touches(&self, w: usize, lo: usize, hi: usize) -> bool {
        if lo >= hi || self.y0 >= self.y1 {
            return false;
        }
        let (s0, s1) = (lo / w, (hi - 1) / w);
        if s0 == s1 {
            return self.slot_in(s0) && self.cols_overlap(lo % w, (hi - 1) % w + 1);
        }
        (self.slot_in(s0) && self.cols_overlap(lo % w, w))
            || (self.slot_in(s1) && self.cols_overlap(0, (hi - 1) % w + 1))
            || self.pre[s1] > self.pre[s0 + 1]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interlace_is_a_permutation_that_spreads() {
        let l = Layout::new(3, 11, true).unwrap();
        let mut rows = l.slot_row.clone();
        assert_eq!(&rows[..4], &[0, 8, 4, 2]);
        rows.sort_unstable();
        assert_eq!(rows, (0..11).collect::<Vec<u32>>());
        assert!(Layout::new(1 << 16, 1 << 16, false).is_none());
    }

    #[test]
    fn touches_agrees_with_brute_force() {
        for interlace in [false, true] {
            let l = Layout::new(7, 9, interlace).unwrap();
            let fp = l.footprint(2, 3, 5, 6);
            let inside = |i: usize| {
                let (r, x) = (l.slot_row[i / 7] as usize, i % 7);
                (3..6).contains(&r) && (2..5).contains(&x)
            };
            for lo in 0..63 {
                for hi in lo..=63 {
                    assert_eq!(
                        fp.touches(7, lo, hi),
                        (lo..hi).any(inside),
                        "{lo}..{hi} {interlace}"
                    );
                }
            }
        }
    }

    #[test]
    fn full_covering_images_are_read_in_place_row_major_only() {
        let tile = Rect::new(4, 2, 3, 4);
        let px: Vec<[f32; 4]> = (0..12)
            .map(|i| [0.0, 0.5, 0.0, 0.25 + i as f32 / 64.0])
            .collect();
        let depth: Vec<f32> = (0..12).map(|i| i as f32 / 16.0).collect();
        let f = ColorFormat::Rgba32F;
        let img = Image::from_rgba_f32(tile, f, &px, Some(depth.clone())).unwrap();
        assert!(all_active(&img, false) && all_active(&img, true));
        let rows = Layout::new(3, 4, false).unwrap();
        let interlaced = Layout::new(3, 4, true).unwrap();
        for z in [false, true] {
            let v = rows.view_of(&tile, &img, z, true);
            assert!(matches!(v.color, Cow::Borrowed(_)), "z {z}");
            assert_eq!((v.active(), v.runs.as_ref()), (12, &[[0u32, 12]][..]));
            assert_eq!(v.depth.is_some(), z);
            // The same image as the scan builds it.
            assert_eq!(v.into_owned(), rows.sparse_of(&tile, &img, z));
            // Interlaced, not full, or not covering the tile: converted.
            let v = interlaced.view_of(&tile, &img, z, true);
            assert!(matches!(v.color, Cow::Owned(_)));
            assert_eq!(v.into_owned(), interlaced.sparse_of(&tile, &img, z));
            assert!(matches!(
                rows.view_of(&tile, &img, z, false).color,
                Cow::Owned(_)
            ));
        }
        let part = Rect::new(4, 2, 3, 3);
        let small = Image::from_rgba_f32(part, f, &px[..9], None).unwrap();
        let v = rows.view_of(&tile, &small, false, true);
        assert!(matches!(v.color, Cow::Owned(_)));
        assert_eq!((v.len, v.active()), (12, 9));
        // One transparent pixel (or one far depth) and the image is not all active; other
        // formats are never read in place.
        let mut holes = px.clone();
        holes[7][3] = 0.0;
        let mut far = depth;
        far[11] = FAR_DEPTH;
        let img = Image::from_rgba_f32(tile, f, &holes, Some(far)).unwrap();
        assert!(!all_active(&img, false) && !all_active(&img, true));
        let img = Image::from_rgba_f32(tile, ColorFormat::Rgba16F, &px, None).unwrap();
        assert!(!all_active(&img, false));
    }

    #[test]
    fn sparse_of_and_write_invert() {
        let tile = Rect::new(10, 20, 5, 4);
        let fp = Rect::new(11, 21, 3, 2);
        let px: Vec<[f32; 4]> = (0..6)
            .map(|i| {
                if i == 2 {
                    [0.0; 4]
                } else {
                    [0.1, 0.0, 0.0, 0.5]
                }
            })
            .collect();
        let img = Image::from_rgba_f32(fp, ColorFormat::Rgba32F, &px, None).unwrap();
        let l = Layout::new(5, 4, true).unwrap();
        let s = l.sparse_of(&tile, &img, false);
        assert_eq!((s.len(), s.active()), (20, 5));
        let f = ColorFormat::Rgba32F;
        let v = s.view();
        let piece = crate::assemble::Segment {
            lo: 0,
            hi: 20,
            img: Some(&v),
        };
        let (bytes, _) = crate::assemble::assemble(&l, &[piece], [0.0; 4], f, false);
        let out = f.get_all(&bytes);
        for y in 0..4 {
            for x in 0..5 {
                let want = if (1..3).contains(&y) && (1..4).contains(&x) {
                    px[(y - 1) * 3 + x - 1]
                } else {
                    [0.0; 4]
                };
                assert_eq!(out[y * 5 + x], want);
            }
        }
    }
}
