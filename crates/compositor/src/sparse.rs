//! Sparse images: runs of (inactive, active) pixel counts over a range of pixels, with the
//! active pixels only; split, concatenated and blended run by run, never decompressed.

use crate::pool;
use crate::runs::{Builder, Cursor, Runs};
use std::borrow::Cow;

/// How two active pixels combine.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Op {
    /// Premultiplied over, first operand in front.
    Over,
    /// Nearest depth wins; exact ties go to the larger colour (commutative).
    Z,
}

/// A run-length image of `len` pixels (a range of a tile's pixels in layout order).
///
/// Invariant: the runs' counts sum to `len`; `color` (and `depth`, in z mode) hold one entry
/// per active pixel, in order.
#[derive(Clone, Debug, PartialEq)]
pub struct Sparse {
    pub(crate) len: usize,
    pub(crate) runs: Vec<[u32; 2]>,
    pub(crate) color: Vec<[f32; 4]>,
    pub(crate) depth: Option<Vec<f32>>,
}

/// A sparse image whose runs and pixels may be borrowed: from a [`Sparse`] (a piece cut out
/// of it by [`View::split`] shares its pixels) or from a received message's bytes.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct View<'a> {
    pub(crate) len: usize,
    pub(crate) runs: Cow<'a, [[u32; 2]]>,
    pub(crate) color: Cow<'a, [[f32; 4]]>,
    pub(crate) depth: Option<Cow<'a, [f32]>>,
}

impl Sparse {
    /// `len` inactive pixels.
    pub fn empty(len: usize, with_depth: bool) -> Sparse {
        let mut b = Builder::new(with_depth);
        b.skip(len);
        b.finish()
    }

    /// Pixel count.
    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Number of active pixels.
    pub fn active(&self) -> usize {
        self.color.len()
    }

    /// Number of (inactive, active) runs.
    pub fn run_count(&self) -> usize {
        self.runs.len()
    }

    pub fn has_depth(&self) -> bool {
        self.depth.is_some()
    }

    /// Visit every active pixel: `(offset, colour, depth)`.
    pub fn for_each_active(&self, mut f: impl FnMut(usize, [f32; 4], f32)) {
        self.view().for_each_run(|off, c, d| {
            for (k, px) in c.iter().enumerate() {
                f(off + k, *px, d.map_or(0.0, |d| d[k]));
            }
        });
    }

    /// Split into consecutive parts at the increasing offsets `cuts` (each in `0..=len`).
    pub fn split(&self, cuts: &[usize]) -> Vec<Sparse> {
        self.view()
            .split(cuts)
            .into_iter()
            .map(View::into_owned)
            .collect()
    }

    /// Concatenate consecutive parts into one.
    pub fn concat(parts: &[Sparse]) -> Sparse {
        let with_depth = parts.first().is_some_and(Sparse::has_depth);
        let mut b = Builder::new(with_depth);
        for p in parts {
            let mut at = 0usize;
            p.view().for_each_run(|off, c, d| {
                b.skip(off - at);
                b.push_slice(c, d);
                at = off + c.len();
            });
            b.skip(p.len - at);
        }
        b.finish()
    }

    /// This image, borrowed.
    pub(crate) fn view(&self) -> View<'_> {
        View {
            len: self.len,
            runs: Cow::Borrowed(&self.runs),
            color: Cow::Borrowed(&self.color),
            depth: self.depth.as_deref().map(Cow::Borrowed),
        }
    }
}

impl<'a> View<'a> {
    /// Take ownership (copying what is borrowed).
    pub(crate) fn into_owned(mut self) -> Sparse {
        let color = match std::mem::take(&mut self.color) {
            Cow::Owned(c) => c,
            Cow::Borrowed(c) => {
                let mut v = pool::take_colors(c.len());
                v.extend_from_slice(c);
                v
            }
        };
        Sparse {
            len: self.len,
            runs: std::mem::take(&mut self.runs).into_owned(),
            color,
            depth: self.depth.take().map(Cow::into_owned),
        }
    }

    pub(crate) fn active(&self) -> usize {
        self.color.len()
    }

    pub(crate) fn has_depth(&self) -> bool {
        self.depth.is_some()
    }

    /// Whether every pixel is active, in one run (and, for `z`, with depths).
    pub(crate) fn is_full(&self, z: bool) -> bool {
        self.len > 0 && self.runs.as_ref() == [[0, self.len as u32]] && (!z || self.has_depth())
    }

    /// Pixels `at..at + c.len()` of the blend of `layers` (front to back, each
    /// [`View::is_full`], of one length) into `c` (and `d`, in z mode): exactly what
    /// [`View::blend`] gives pixel by pixel, without building the images in between.
    pub(crate) fn blend_full_into(
        layers: &[&View<'_>],
        at: usize,
        op: Op,
        c: &mut [[f32; 4]],
        d: &mut [f32],
    ) {
        let m = c.len();
        let Some((first, rest)) = layers.split_first() else {
            return;
        };
        c.copy_from_slice(&first.color[at..at + m]);
        if op == Op::Z {
            d.copy_from_slice(first.depth_slice(at, m).unwrap_or_default());
        }
        let mut tmp = [[0.0f32; 4]; OVER_CHUNK];
        for back in rest {
            let bc = &back.color[at..at + m];
            match op {
                Op::Over => {
                    for (part, (b, t)) in c
                        .chunks_mut(OVER_CHUNK)
                        .zip(bc.chunks(OVER_CHUNK).zip(tmp.chunks_mut(OVER_CHUNK)))
                    {
                        let t = &mut t[..part.len()];
                        over_chunk(part, b, t);
                        part.copy_from_slice(t);
                    }
                }
                Op::Z => {
                    let bd = back.depth_slice(at, m).unwrap_or_default();
                    for k in 0..m.min(bd.len()) {
                        if !z_front_wins(d[k], c[k], bd[k], bc[k]) {
                            (c[k], d[k]) = (bc[k], bd[k]);
                        }
                    }
                }
            }
        }
    }

    /// A full image (every pixel active, no depth) of the pixels `color`, borrowed.
    pub(crate) fn full(color: &[[f32; 4]]) -> View<'_> {
        let n = color.len();
        View {
            len: n,
            runs: Cow::Owned(if n > 0 { vec![[0, n as u32]] } else { vec![] }),
            color: Cow::Borrowed(color),
            depth: None,
        }
    }

    /// This image, borrowed again (nothing copied).
    pub(crate) fn reborrow(&self) -> View<'_> {
        View {
            len: self.len,
            runs: Cow::Borrowed(&self.runs),
            color: Cow::Borrowed(&self.color),
            depth: self.depth.as_deref().map(Cow::Borrowed),
        }
    }

    /// The same image owning its pixels (copying only what is borrowed).
    pub(crate) fn owned(self) -> View<'static> {
        self.into_owned().into()
    }

    fn depth_slice(&self, at: usize, n: usize) -> Option<&[f32]> {
        self.depth.as_ref().map(|d| &d[at..at + n])
    }

    /// Visit every active run: `(offset of its first pixel, colours, depths)`.
    pub(crate) fn for_each_run(&self, mut f: impl FnMut(usize, &[[f32; 4]], Option<&[f32]>)) {
        let (mut off, mut k) = (0usize, 0usize);
        for r in self.runs.iter() {
            off += r[0] as usize;
            let a = r[1] as usize;
            if a > 0 {
                f(off, &self.color[k..k + a], self.depth_slice(k, a));
            }
            off += a;
            k += a;
        }
    }

    /// Split into consecutive parts at the increasing offsets `cuts` (each in `0..=len`); the
    /// parts borrow this image's pixels (only their runs are new).
    pub(crate) fn split(&self, cuts: &[usize]) -> Vec<View<'_>> {
        let mut cur = Cursor::new(&self.runs);
        let mut out = Vec::with_capacity(cuts.len() + 1);
        let mut at = 0usize;
        for end in cuts.iter().copied().chain(std::iter::once(self.len)) {
            let mut runs = Runs::default();
            let first = cur.px;
            let mut need = end.min(self.len).saturating_sub(at);
            at = at.max(end);
            while need > 0 {
                let (active, n) = cur.peek();
                if n == 0 {
                    break;
                }
                let take = n.min(need);
                if active {
                    runs.active(take);
                } else {
                    runs.skip(take);
                }
                cur.advance(take);
                need -= take;
            }
            let px = first..cur.px;
            out.push(View {
                len: runs.len,
                runs: Cow::Owned(runs.finish()),
                color: Cow::Borrowed(&self.color[px.clone()]),
                depth: self.depth.as_ref().map(|d| Cow::Borrowed(&d[px])),
            });
        }
        out
    }

    /// Combine `front` with `back` (same length), run by run.
    pub(crate) fn blend(front: &View<'_>, back: &View<'_>, op: Op) -> Sparse {
        debug_assert_eq!(front.len, back.len);
        let with_depth = op == Op::Z;
        let mut out = Builder::with_capacity(with_depth, front.active().max(back.active()));
        let (mut f, mut b) = (Cursor::new(&front.runs), Cursor::new(&back.runs));
        let mut left = front.len.min(back.len);
        while left > 0 {
            let (fa, fnum) = f.peek();
            let (ba, bnum) = b.peek();
            let n = fnum.min(bnum).min(left);
            if n == 0 {
                break;
            }
            match (fa, ba) {
                (false, false) => out.skip(n),
                (true, false) => {
                    out.push_slice(&front.color[f.px..f.px + n], front.depth_slice(f.px, n))
                }
                (false, true) => {
                    out.push_slice(&back.color[b.px..b.px + n], back.depth_slice(b.px, n))
                }
                (true, true) => blend_span(front, f.px, back, b.px, n, op, &mut out),
            }
            f.advance(n);
            b.advance(n);
            left -= n;
        }
        out.finish()
    }
}

impl From<Sparse> for View<'static> {
    fn from(mut s: Sparse) -> View<'static> {
        View {
            len: s.len,
            runs: Cow::Owned(std::mem::take(&mut s.runs)),
            color: Cow::Owned(std::mem::take(&mut s.color)),
            depth: s.depth.take().map(Cow::Owned),
        }
    }
}

/// Large colour arrays go back to the thread's pool for the next frame.
impl Drop for Sparse {
    fn drop(&mut self) {
        pool::give_colors(std::mem::take(&mut self.color));
    }
}

impl Drop for View<'_> {
    fn drop(&mut self) {
        if let Cow::Owned(c) = &mut self.color {
            pool::give_colors(std::mem::take(c));
        }
    }
}

fn blend_span(
    front: &View<'_>,
    fi: usize,
    back: &View<'_>,
    bi: usize,
    n: usize,
    op: Op,
    out: &mut Builder,
) {
    let fc = &front.color[fi..fi + n];
    let bc = &back.color[bi..bi + n];
    match op {
        Op::Over => {
            let mut buf = [[0.0f32; 4]; OVER_CHUNK];
            out.color.reserve(n);
            for (f, b) in fc.chunks(OVER_CHUNK).zip(bc.chunks(OVER_CHUNK)) {
                let o = &mut buf[..f.len()];
                over_chunk(f, b, o);
                out.color.extend_from_slice(o);
            }
            out.active_run(n);
        }
        Op::Z => {
            let (Some(fd), Some(bd)) = (front.depth_slice(fi, n), back.depth_slice(bi, n)) else {
                out.push_slice(fc, None);
                return;
            };
            out.push_each(n, |k| {
                if z_front_wins(fd[k], fc[k], bd[k], bc[k]) {
                    (fc[k], fd[k])
                } else {
                    (bc[k], bd[k])
                }
            });
        }
    }
}

/// Premultiplied over, `f` in front.
#[inline]
pub(crate) fn over(f: [f32; 4], b: [f32; 4]) -> [f32; 4] {
    let t = 1.0 - f[3];
    [
        f[0] + t * b[0],
        f[1] + t * b[1],
        f[2] + t * b[2],
        f[3] + t * b[3],
    ]
}

/// Pixels per step of [`over_chunk`] (a stack buffer of 1 KiB).
pub(crate) const OVER_CHUNK: usize = 64;

/// `out[k] = over(front[k], back[k])` for slices of one length (at most [`OVER_CHUNK`] for
/// callers that stage through a stack buffer): each pixel's transmittance first, then one flat
/// multiply-add over every channel, which compiles to whole-register vector arithmetic (pixel by
/// pixel, the compiler gathers lanes one at a time: about 1.3× slower, measured).
#[inline]
pub(crate) fn over_chunk(front: &[[f32; 4]], back: &[[f32; 4]], out: &mut [[f32; 4]]) {
    for (o, f) in out.iter_mut().zip(front) {
        *o = [1.0 - f[3]; 4];
    }
    let o: &mut [f32] = bytemuck::cast_slice_mut(out);
    let f: &[f32] = bytemuck::cast_slice(front);
    let b: &[f32] = bytemuck::cast_slice(back);
    for ((o, f), b) in o.iter_mut().zip(f).zip(b) {
        *o = f + *o * b;
    }
}

/// Z test with a rank-independent tie break: nearer depth wins, then the larger colour.
#[inline]
pub(crate) fn z_front_wins(fd: f32, fc: [f32; 4], bd: f32, bc: [f32; 4]) -> bool {
    match fd.total_cmp(&bd) {
        std::cmp::Ordering::Less => true,
        std::cmp::Ordering::Greater => false,
        std::cmp::Ordering::Equal => {
            for (x, y) in fc.iter().zip(&bc) {
                match x.total_cmp(y) {
                    std::cmp::Ordering::Equal => continue,
                    o => return o == std::cmp::Ordering::Greater,
                }
            }
            true
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Dense form: None for inactive.
    fn dense(s: &Sparse) -> Vec<Option<([f32; 4], f32)>> {
        let mut v = vec![None; s.len()];
        s.for_each_active(|i, c, d| v[i] = Some((c, d)));
        v
    }

    fn from_dense(v: &[Option<([f32; 4], f32)>], z: bool) -> Sparse {
        let mut b = Builder::new(z);
        for p in v {
            match p {
                Some((c, d)) => b.push_one(*c, *d),
                None => b.skip(1),
            }
        }
        b.finish()
    }

    fn pattern(n: usize, seed: u64, z: bool) -> Vec<Option<([f32; 4], f32)>> {
        let mut x = seed;
        (0..n)
            .map(|_| {
                x = x
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                let r = (x >> 33) as f32 / (1u64 << 31) as f32;
                (r < 0.5).then(|| {
                    let a = r + 0.1;
                    ([a * 0.5, a * 0.25, a, a], if z { r } else { 0.0 })
                })
            })
            .collect()
    }

    #[test]
    fn split_concat_round_trip() {
        let d = pattern(101, 7, true);
        let s = from_dense(&d, true);
        assert_eq!(s.len(), 101);
        let parts = s.split(&[0, 10, 10, 57, 100]);
        assert_eq!(
            parts.iter().map(Sparse::len).collect::<Vec<_>>(),
            vec![0, 10, 0, 47, 43, 1]
        );
        assert_eq!(dense(&parts[3]), d[10..57].to_vec());
        assert_eq!(Sparse::concat(&parts), s);
    }

    #[test]
    fn blend_matches_pixelwise() {
        for z in [false, true] {
            let (a, b) = (pattern(77, 1, z), pattern(77, 2, z));
            let op = if z { Op::Z } else { Op::Over };
            let (fa, fb) = (from_dense(&a, z), from_dense(&b, z));
            let got = dense(&View::blend(&fa.view(), &fb.view(), op));
            for i in 0..77 {
                let want = match (a[i], b[i]) {
                    (None, x) | (x, None) => x,
                    (Some(f), Some(k)) if z => Some(if z_front_wins(f.1, f.0, k.1, k.0) {
                        f
                    } else {
                        k
                    }),
                    (Some(f), Some(k)) => Some((over(f.0, k.0), 0.0)),
                };
                assert_eq!(got[i], want, "pixel {i} z={z}");
            }
        }
    }

    #[test]
    fn split_views_share_the_pixels() {
        let s = from_dense(&pattern(101, 3, false), false);
        let v = s.view();
        let parts = v.split(&[40]);
        assert_eq!(parts[0].active() + parts[1].active(), s.active());
        // The second part's pixels are the parent's, from the first part's end on.
        assert!(std::ptr::eq(
            parts[1].color.as_ptr(),
            s.color[parts[0].active()..].as_ptr()
        ));
        assert!(matches!(parts[1].color, Cow::Borrowed(_)));
    }

    #[test]
    fn empty_is_one_run() {
        let e = Sparse::empty(9, false);
        assert_eq!((e.len(), e.active(), e.run_count()), (9, 0, 1));
        assert_eq!(Sparse::empty(0, false).run_count(), 0);
    }
}
