//! Sparse images: runs of (inactive, active) pixel counts over a range of pixels, with the
//! active pixels only; split, concatenated and blended run by run, never decompressed.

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
        let mut off = 0usize;
        let mut k = 0usize;
        for r in &self.runs {
            off += r[0] as usize;
            for _ in 0..r[1] {
                let d = self.depth.as_ref().map_or(0.0, |d| d[k]);
                f(off, self.color[k], d);
                off += 1;
                k += 1;
            }
        }
    }

    /// Split into consecutive parts at the increasing offsets `cuts` (each in `0..=len`).
    pub fn split(&self, cuts: &[usize]) -> Vec<Sparse> {
        let mut cur = Cursor::new(self);
        let mut out = Vec::with_capacity(cuts.len() + 1);
        let mut at = 0usize;
        for end in cuts.iter().copied().chain(std::iter::once(self.len)) {
            let mut b = Builder::new(self.has_depth());
            let mut need = end.saturating_sub(at);
            at = at.max(end);
            while need > 0 {
                let (active, n) = cur.peek();
                let take = n.min(need);
                if active {
                    b.push_slice(
                        &self.color[cur.px..cur.px + take],
                        self.depth_slice(cur.px, take),
                    );
                } else {
                    b.skip(take);
                }
                cur.advance(take);
                need -= take;
            }
            out.push(b.finish());
        }
        out
    }

    /// Concatenate consecutive parts into one.
    pub fn concat(parts: &[Sparse]) -> Sparse {
        let with_depth = parts.first().is_some_and(Sparse::has_depth);
        let mut b = Builder::new(with_depth);
        for p in parts {
            let mut k = 0usize;
            for r in &p.runs {
                b.skip(r[0] as usize);
                let a = r[1] as usize;
                b.push_slice(&p.color[k..k + a], p.depth_slice(k, a));
                k += a;
            }
        }
        b.finish()
    }

    fn depth_slice(&self, at: usize, n: usize) -> Option<&[f32]> {
        self.depth.as_ref().map(|d| &d[at..at + n])
    }

    /// Combine `front` with `back` (same length), run by run.
    pub(crate) fn blend(front: &Sparse, back: &Sparse, op: Op) -> Sparse {
        debug_assert_eq!(front.len, back.len);
        let with_depth = op == Op::Z;
        let mut out = Builder::with_capacity(with_depth, front.active().max(back.active()));
        let (mut f, mut b) = (Cursor::new(front), Cursor::new(back));
        let mut left = front.len.min(back.len);
        while left > 0 {
            let (fa, fnum) = f.peek();
            let (ba, bnum) = b.peek();
            let n = fnum.min(bnum).min(left);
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

fn blend_span(
    front: &Sparse,
    fi: usize,
    back: &Sparse,
    bi: usize,
    n: usize,
    op: Op,
    out: &mut Builder,
) {
    let fc = &front.color[fi..fi + n];
    let bc = &back.color[bi..bi + n];
    match op {
        Op::Over => {
            out.color
                .extend(fc.iter().zip(bc).map(|(f, b)| over(*f, *b)));
            out.active_run(n);
        }
        Op::Z => {
            let (Some(fd), Some(bd)) = (front.depth_slice(fi, n), back.depth_slice(bi, n)) else {
                out.push_slice(fc, None);
                return;
            };
            for k in 0..n {
                if z_front_wins(fd[k], fc[k], bd[k], bc[k]) {
                    out.push_one(fc[k], fd[k]);
                } else {
                    out.push_one(bc[k], bd[k]);
                }
            }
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

/// Walks a sparse image's runs.
struct Cursor<'a> {
    s: &'a Sparse,
    run: usize,
    /// Inactive and active pixels left in the current run.
    inactive: usize,
    active: usize,
    /// Index of the next active pixel.
    px: usize,
}

impl<'a> Cursor<'a> {
    fn new(s: &'a Sparse) -> Self {
        let (inactive, active) = s
            .runs
            .first()
            .map_or((0, 0), |r| (r[0] as usize, r[1] as usize));
        Cursor {
            s,
            run: 0,
            inactive,
            active,
            px: 0,
        }
    }

    /// The current state and how many pixels it lasts (0 only past the end).
    fn peek(&mut self) -> (bool, usize) {
        while self.inactive == 0 && self.active == 0 && self.run + 1 < self.s.runs.len() {
            self.run += 1;
            let r = self.s.runs[self.run];
            self.inactive = r[0] as usize;
            self.active = r[1] as usize;
        }
        if self.inactive > 0 {
            (false, self.inactive)
        } else {
            (true, self.active)
        }
    }

    /// Consume `n` pixels of the current state (at most what [`Cursor::peek`] said).
    fn advance(&mut self, n: usize) {
        if self.inactive > 0 {
            self.inactive -= n;
        } else {
            self.active -= n;
            self.px += n;
        }
    }
}

/// Builds a sparse image left to right, merging adjacent runs.
pub(crate) struct Builder {
    len: usize,
    runs: Vec<[u32; 2]>,
    color: Vec<[f32; 4]>,
    depth: Option<Vec<f32>>,
    cur: [u32; 2],
}

impl Builder {
    pub(crate) fn new(with_depth: bool) -> Self {
        Builder::with_capacity(with_depth, 0)
    }

    pub(crate) fn with_capacity(with_depth: bool, active: usize) -> Self {
        Builder {
            len: 0,
            runs: Vec::new(),
            color: Vec::with_capacity(active),
            depth: with_depth.then(|| Vec::with_capacity(active)),
            cur: [0, 0],
        }
    }

    /// `n` inactive pixels. Lengths stay below 2^32 (layouts check the tile size).
    pub(crate) fn skip(&mut self, n: usize) {
        if n == 0 {
            return;
        }
        if self.cur[1] > 0 {
            self.runs.push(self.cur);
            self.cur = [0, 0];
        }
        self.cur[0] += n as u32;
        self.len += n;
    }

    fn active_run(&mut self, n: usize) {
        self.cur[1] += n as u32;
        self.len += n;
    }

    pub(crate) fn push_one(&mut self, c: [f32; 4], d: f32) {
        self.color.push(c);
        if let Some(dv) = &mut self.depth {
            dv.push(d);
        }
        self.active_run(1);
    }

    pub(crate) fn push_slice(&mut self, c: &[[f32; 4]], d: Option<&[f32]>) {
        self.color.extend_from_slice(c);
        if let Some(dv) = &mut self.depth {
            match d {
                Some(d) => dv.extend_from_slice(d),
                None => dv.extend(std::iter::repeat_n(0.0, c.len())),
            }
        }
        self.active_run(c.len());
    }

    /// Append `c` (with depths `d` in z mode), keeping the pixels `active(i)` says are active
    /// and skipping the rest, in runs.
    pub(crate) fn push_filtered(
        &mut self,
        c: &[[f32; 4]],
        d: Option<&[f32]>,
        active: impl Fn(usize) -> bool,
    ) {
        let mut j = 0;
        while j < c.len() {
            let on = active(j);
            let mut k = j + 1;
            while k < c.len() && active(k) == on {
                k += 1;
            }
            if on {
                self.push_slice(&c[j..k], d.map(|d| &d[j..k]));
            } else {
                self.skip(k - j);
            }
            j = k;
        }
    }

    pub(crate) fn finish(mut self) -> Sparse {
        if self.cur != [0, 0] {
            self.runs.push(self.cur);
        }
        Sparse {
            len: self.len,
            runs: self.runs,
            color: self.color,
            depth: self.depth,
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
            let got = dense(&Sparse::blend(&from_dense(&a, z), &from_dense(&b, z), op));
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
    fn empty_is_one_run() {
        let e = Sparse::empty(9, false);
        assert_eq!((e.len(), e.active(), e.run_count()), (9, 0, 1));
        assert_eq!(Sparse::empty(0, false).run_count(), 0);
    }
}
