//! The final tile on its display rank: the pieces (ranges of the tile's layout order) over the
//! background, written row by row in row-major order so that every output byte is written once,
//! by appending (no zero fill first, no second pass).

use crate::image::ColorFormat;
use crate::layout::Layout;
use crate::sparse::{over_chunk, View, OVER_CHUNK};
use crate::FAR_DEPTH;

/// Background pixels appended per step.
const CHUNK: usize = 64;

/// A range `lo..hi` of the layout order and its image (`None`: background only).
pub(crate) struct Segment<'a> {
    pub(crate) lo: usize,
    pub(crate) hi: usize,
    pub(crate) img: Option<&'a View<'a>>,
}

/// A position in a list of segments: the segment, pixels used of it, and inside its image
/// the run, pixels used of that run and the index of the run's first active pixel.
#[derive(Clone, Copy, Default)]
struct Cur {
    seg: usize,
    pos: usize,
    run: usize,
    used: usize,
    k: usize,
}

/// What a step of [`walk`] covers: `n` background pixels, or active pixels.
enum Span<'a> {
    Gap(usize),
    Active(&'a [[f32; 4]], Option<&'a [f32]>),
}

/// Visit the next `len` pixels from `cur` (fewer only past the last segment).
fn walk<'a>(segs: &[Segment<'a>], cur: &mut Cur, mut len: usize, mut f: impl FnMut(Span<'a>)) {
    while len > 0 {
        let Some(s) = segs.get(cur.seg) else { return };
        let left = s.hi - s.lo - cur.pos;
        if left == 0 {
            *cur = Cur {
                seg: cur.seg + 1,
                ..Cur::default()
            };
            continue;
        }
        let run = s.img.and_then(|img| Some((img, *img.runs.get(cur.run)?)));
        let take = match run {
            // No image, or (for a malformed one) no runs left: background.
            None => {
                let take = left.min(len);
                f(Span::Gap(take));
                take
            }
            Some((_, [g, _])) if cur.used < g as usize => {
                let take = (g as usize - cur.used).min(left).min(len);
                f(Span::Gap(take));
                take
            }
            Some((img, [g, a])) => {
                let (g, a) = (g as usize, a as usize);
                let at = cur.k + cur.used - g;
                let take = (g + a - cur.used).min(left).min(len);
                let c = &img.color[at..at + take];
                f(Span::Active(
                    c,
                    img.depth.as_deref().map(|d| &d[at..at + take]),
                ));
                take
            }
        };
        cur.pos += take;
        cur.used += take;
        len -= take;
        if let Some((_, [g, a])) = run {
            if cur.used == (g + a) as usize {
                cur.run += 1;
                cur.k += a as usize;
                cur.used = 0;
            }
        }
    }
}

/// Appends final pixels: active ones over the background, the rest background.
struct Writer {
    format: ColorFormat,
    bg: [f32; 4],
    /// `CHUNK` background pixels in `format`.
    bg_block: Vec<u8>,
    color: Vec<u8>,
    depth: Option<Vec<f32>>,
}

impl Writer {
    fn put(&mut self, span: Span<'_>) {
        let bpp = self.format.bytes_per_pixel();
        match span {
            Span::Gap(n) => {
                let mut left = n;
                while left > 0 {
                    let m = left.min(CHUNK);
                    self.color.extend_from_slice(&self.bg_block[..m * bpp]);
                    left -= m;
                }
                if let Some(d) = &mut self.depth {
                    d.resize(d.len() + n, FAR_DEPTH);
                }
            }
            Span::Active(c, d) => {
                self.put_colors(c);
                if let Some(dv) = &mut self.depth {
                    match d {
                        Some(d) => dv.extend_from_slice(d),
                        None => dv.resize(dv.len() + c.len(), FAR_DEPTH),
                    }
                }
            }
        }
    }

    fn put_colors(&mut self, c: &[[f32; 4]]) {
        let native = self.format == ColorFormat::Rgba32F && cfg!(target_endian = "little");
        if native && self.bg.iter().all(|v| v.to_bits() == 0) {
            // Over a transparent black background every pixel is itself.
            self.color.extend_from_slice(bytemuck::cast_slice(c));
            return;
        }
        let mut buf = [[0.0f32; 4]; OVER_CHUNK];
        let bg = [self.bg; OVER_CHUNK];
        for part in c.chunks(OVER_CHUNK) {
            let out = &mut buf[..part.len()];
            over_chunk(part, &bg[..part.len()], out);
            if native {
                self.color.extend_from_slice(bytemuck::cast_slice(out));
            } else {
                let mut b = [0u8; 16];
                let bpp = self.format.bytes_per_pixel();
                for px in out.iter() {
                    self.format.write_px(*px, &mut b[..bpp]);
                    self.color.extend_from_slice(&b[..bpp]);
                }
            }
        }
    }
}

/// The final tile: row-major colour bytes in `format` (and depths, with `z`) of `layout`'s
/// tile, from `pieces` (ranges of the layout order, in any order; pixels no piece covers are
/// background). The background `bg` is applied once, under every pixel.
pub(crate) fn assemble(
    layout: &Layout,
    pieces: &[Segment<'_>],
    bg: [f32; 4],
    format: ColorFormat,
    z: bool,
) -> (Vec<u8>, Option<Vec<f32>>) {
    let (w, n) = (layout.w, layout.pixels());
    // The pieces sorted, with the gaps between them as background segments.
    let mut order: Vec<&Segment<'_>> = pieces.iter().filter(|s| s.lo < s.hi).collect();
    order.sort_by_key(|s| s.lo);
    let mut segs = Vec::with_capacity(2 * order.len() + 1);
    let mut at = 0usize;
    for s in order {
        if s.lo < at || s.hi > n {
            continue; // overlapping or out of range: cannot happen for a schedule's pieces
        }
        if s.lo > at {
            segs.push(Segment {
                lo: at,
                hi: s.lo,
                img: None,
            });
        }
        segs.push(Segment {
            lo: s.lo,
            hi: s.hi,
            img: s.img,
        });
        at = s.hi;
    }
    if at < n {
        segs.push(Segment {
            lo: at,
            hi: n,
            img: None,
        });
    }
    // Where each slot (a row of the layout order) starts in the segments.
    let mut starts = Vec::with_capacity(layout.h);
    let mut cur = Cur::default();
    for _ in 0..layout.h {
        starts.push(cur);
        walk(&segs, &mut cur, w, |_| {});
    }
    let bpp = format.bytes_per_pixel();
    let mut px = [0u8; 16];
    format.write_px(bg, &mut px[..bpp]);
    let mut out = Writer {
        format,
        bg,
        bg_block: px[..bpp].repeat(CHUNK),
        // Reused pages (an input image's, a message's) when the thread has them.
        color: crate::pool::take_bytes(n * bpp),
        depth: z.then(|| Vec::with_capacity(n)),
    };
    for &slot in layout.slots_by_row().iter() {
        let mut cur = starts[slot as usize];
        walk(&segs, &mut cur, w, |span| out.put(span));
    }
    (out.color, out.depth)
}

/// A range `lo..hi` of a dense tile (row-major RGBA32F, over mode) and its layers, front to
/// back; `None` stands for the pixels the tile holds there already (the display rank's own
/// input, blended in place). No layers: background only. Several layers must each be full
/// over the range (every pixel active); a single one may be sparse.
pub(crate) struct DenseRange<'a> {
    pub(crate) lo: usize,
    pub(crate) hi: usize,
    pub(crate) layers: Vec<Option<&'a View<'a>>>,
}

impl DenseRange<'_> {
    /// Whether [`write_dense`] can write the range into a tile of `n` pixels.
    pub(crate) fn fits(&self, n: usize) -> bool {
        let len = self.hi.saturating_sub(self.lo);
        let full = |v: &View<'_>| v.len == len && v.color.len() == len && v.is_full(false);
        self.lo <= self.hi
            && self.hi <= n
            && match self.layers[..] {
                [Some(v)] => v.len == len,
                _ => self.layers.iter().flatten().all(|v| full(v)),
            }
    }
}

/// Write range `r`'s final pixels into `tile` (row-major, premultiplied RGBA32F) in place:
/// the blend of its layers over the background `bg`, each pixel read and written once (the
/// blend goes straight into the final tile). A range that does not [`DenseRange::fits`] is
/// left alone.
pub(crate) fn write_dense(tile: &mut [[f32; 4]], r: &DenseRange<'_>, bg: [f32; 4]) {
    if !r.fits(tile.len()) {
        return;
    }
    let out = &mut tile[r.lo..r.hi];
    let clear = bg.iter().all(|v| v.to_bits() == 0);
    let bgs = [bg; OVER_CHUNK];
    // Pixels over the background, in place.
    let put = |out: &mut [[f32; 4]], px: &[[f32; 4]]| {
        if clear {
            out.copy_from_slice(px);
        } else {
            for (o, p) in out.chunks_mut(OVER_CHUNK).zip(px.chunks(OVER_CHUNK)) {
                over_chunk(p, &bgs[..p.len()], o);
            }
        }
    };
    match r.layers[..] {
        [] => out.fill(bg),
        [Some(v)] if !v.is_full(false) => {
            let mut at = 0usize;
            v.for_each_run(|off, c, _| {
                out[at..off].fill(bg);
                put(&mut out[off..off + c.len()], c);
                at = off + c.len();
            });
            out[at..].fill(bg);
        }
        _ => {
            let mut acc = [[0.0f32; 4]; OVER_CHUNK];
            let mut tmp = [[0.0f32; 4]; OVER_CHUNK];
            for (ci, out) in out.chunks_mut(OVER_CHUNK).enumerate() {
                let (k, m) = (ci * OVER_CHUNK, out.len());
                // The blend so far in `a`; `b` takes the next.
                let (mut a, mut b) = (&mut acc[..m], &mut tmp[..m]);
                for (i, l) in r.layers.iter().enumerate() {
                    let px: &[[f32; 4]] = match l {
                        Some(v) => &v.color[k..k + m],
                        None => out,
                    };
                    if i == 0 {
                        a.copy_from_slice(px);
                    } else {
                        over_chunk(a, px, b);
                        std::mem::swap(&mut a, &mut b);
                    }
                }
                put(out, a);
            }
        }
    }
}

/// Fill the pixels of `tile` outside every range of `covered` with the background `bg`.
pub(crate) fn fill_uncovered(tile: &mut [[f32; 4]], covered: &[(usize, usize)], bg: [f32; 4]) {
    let mut order: Vec<(usize, usize)> = covered.iter().copied().filter(|r| r.0 < r.1).collect();
    order.sort_unstable();
    let n = tile.len();
    let mut at = 0usize;
    for (lo, hi) in order {
        if lo > at {
            tile[at.min(n)..lo.min(n)].fill(bg);
        }
        at = at.max(hi);
    }
    if at < n {
        tile[at..].fill(bg);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::runs::Builder;
    use crate::sparse::over;

    #[test]
    fn pieces_land_in_row_major_order_over_the_background() {
        // A 3 × 5 interlaced tile (rows 0, 4, 2, 1, 3 in layout order), two pieces split
        // mid-row with a gap between them, in depth mode.
        let layout = Layout::new(3, 5, true).unwrap();
        let mut rows = [0usize; 5];
        for (y, &s) in layout.slots_by_row().iter().enumerate() {
            rows[s as usize] = y;
        }
        let mut a = Builder::new(true);
        a.skip(2);
        for i in 2..7 {
            a.push_one([0.5, 0.0, 0.0, i as f32 / 10.0], i as f32 / 100.0);
        }
        let a = a.finish();
        let mut b = Builder::new(true);
        b.push_one([0.0, 0.25, 0.0, 0.5], 0.5);
        b.skip(3);
        let b = b.finish();
        let (av, bv) = (a.view(), b.view());
        let pieces = [
            Segment {
                lo: 10,
                hi: 14,
                img: Some(&bv),
            },
            Segment {
                lo: 0,
                hi: 7,
                img: Some(&av),
            },
        ];
        let bg = [0.0, 0.0, 1.0, 1.0];
        let f = ColorFormat::Rgba32F;
        let (color, depth) = assemble(&layout, &pieces, bg, f, true);
        let (color, depth) = (f.get_all(&color), depth.unwrap());
        assert_eq!((color.len(), depth.len()), (15, 15));
        for i in 0..15 {
            let (slot, x) = (i / 3, i % 3);
            let at = rows[slot] * 3 + x;
            let (want_c, want_d) = match i {
                2..=6 => (over([0.5, 0.0, 0.0, i as f32 / 10.0], bg), i as f32 / 100.0),
                10 => (over([0.0, 0.25, 0.0, 0.5], bg), 0.5),
                _ => (bg, FAR_DEPTH),
            };
            assert_eq!((color[at], depth[at]), (want_c, want_d), "layout pixel {i}");
        }
        // No pieces: all background, in 8-bit too.
        let (c8, d8) = assemble(&layout, &[], bg, ColorFormat::Rgba8, false);
        assert_eq!(c8, [0u8, 0, 255, 255].repeat(15));
        assert!(d8.is_none());
    }

    #[test]
    fn dense_ranges_blend_in_place_over_the_background() {
        // 200 pixels: 0..70 the tile's own pixels between two layers, 70..150 one layer,
        // 150..170 background only, 170..200 in no range (background).
        let px = |i: usize, s: f32| {
            let a = ((i * 7) % 11 + 1) as f32 / 16.0 * s;
            [a * 0.5, a * 0.25, a * 0.75, a]
        };
        let front: Vec<[f32; 4]> = (0..70).map(|i| px(i, 0.5)).collect();
        let back: Vec<[f32; 4]> = (0..70).map(|i| px(i + 3, 0.9)).collect();
        let other: Vec<[f32; 4]> = (70..150).map(|i| px(i, 0.7)).collect();
        let (fv, bv, ov) = (View::full(&front), View::full(&back), View::full(&other));
        let bg = [0.1, 0.2, 0.3, 1.0];
        let own: Vec<[f32; 4]> = (0..200).map(|i| px(i + 5, 0.8)).collect();
        let mut tile = own.clone();
        let ranges = [
            DenseRange {
                lo: 70,
                hi: 150,
                layers: vec![Some(&ov)],
            },
            DenseRange {
                lo: 0,
                hi: 70,
                layers: vec![Some(&fv), None, Some(&bv)],
            },
            DenseRange {
                lo: 150,
                hi: 170,
                layers: vec![],
            },
        ];
        for r in &ranges {
            write_dense(&mut tile, r, bg);
        }
        fill_uncovered(&mut tile, &[(0, 70), (70, 150), (150, 170)], bg);
        for (i, got) in tile.iter().enumerate() {
            let want = match i {
                0..70 => over(over(over(front[i], own[i]), back[i]), bg),
                70..150 => over(other[i - 70], bg),
                _ => bg,
            };
            assert_eq!(*got, want, "pixel {i}");
        }
        // Over a transparent background the blend is written as it is.
        let mut tile = own.clone();
        write_dense(&mut tile, &ranges[1], [0.0; 4]);
        assert_eq!(tile[3], over(over(front[3], own[3]), back[3]));
        assert_eq!(tile[100], own[100]);
        // A sparse single layer: its active pixels over the background, the rest background.
        let mut b = Builder::new(false);
        b.skip(3);
        b.push_one([0.25, 0.0, 0.0, 0.5], 0.0);
        b.skip(6);
        let sparse = b.finish();
        let sv = sparse.view();
        let mut tile = own.clone();
        let r = DenseRange {
            lo: 10,
            hi: 20,
            layers: vec![Some(&sv)],
        };
        write_dense(&mut tile, &r, bg);
        for (i, got) in tile.iter().enumerate() {
            let want = match i {
                13 => over([0.25, 0.0, 0.0, 0.5], bg),
                10..20 => bg,
                _ => own[i],
            };
            assert_eq!(*got, want, "pixel {i}");
        }
        // A range longer than its layer is left alone.
        let bad = DenseRange {
            lo: 0,
            hi: 11,
            layers: vec![Some(&sv)],
        };
        assert!(!bad.fits(200));
    }
}
