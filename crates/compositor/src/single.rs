//! Single-image strategies: radix-k (direct send and binary swap are special cases), binary
//! swap with telescoping or folding, and tree. Each member knows statically which pieces are
//! empty (from everyone's footprints), so empty pieces are never sent.

use crate::layout::Footprint;
use crate::net::Net;
use crate::plan::{floor_log2, part, radix_piece, telescope_parts, Schedule};
use crate::sparse::{Op, Sparse};
use crate::CompositeError;

/// Tag offsets inside a tile's tag block.
pub(crate) const TAG_ROUND: u32 = 8;
pub(crate) const TAG_FOLD: u32 = 7;
pub(crate) const TAG_MERGE: u32 = 100;

/// The group compositing one tile, as seen from one member.
pub(crate) struct Group<'a> {
    /// Footprints by global rank (None: no contribution to this tile).
    pub(crate) fps: &'a [Option<Footprint>],
    pub(crate) w: usize,
    pub(crate) n: usize,
    pub(crate) op: Op,
    pub(crate) tag: u32,
}

/// A piece of a tile: pixel range `lo..hi` and its image.
pub(crate) struct Piece {
    pub(crate) lo: usize,
    pub(crate) hi: usize,
    pub(crate) img: Sparse,
}

impl Group<'_> {
    /// Whether any contributor in `srcs` can have pixels in `lo..hi`.
    pub(crate) fn touches<'s>(
        &self,
        srcs: impl IntoIterator<Item = &'s Vec<usize>>,
        lo: usize,
        hi: usize,
    ) -> bool {
        srcs.into_iter().flatten().any(|&r| {
            self.fps
                .get(r)
                .and_then(Option::as_ref)
                .is_some_and(|f| f.touches(self.w, lo, hi))
        })
    }

    /// Run `schedule` from member `me` of `ranks` (global ranks; `srcs[i]` the contributors
    /// member i starts with). Returns the piece this member ends with, if any.
    pub(crate) fn run(
        &self,
        net: &mut Net<'_>,
        schedule: &Schedule,
        ranks: &[usize],
        srcs: &[Vec<usize>],
        me: usize,
        img: Sparse,
    ) -> Result<Option<Piece>, CompositeError> {
        let whole = Piece {
            lo: 0,
            hi: self.n,
            img,
        };
        match schedule {
            Schedule::Radix(f) => self
                .radix(net, ranks, srcs, me, whole, f, self.tag + TAG_ROUND)
                .map(Some),
            Schedule::Telescope => self.telescope(net, ranks, srcs, me, whole),
            Schedule::Fold => self.fold(net, ranks, srcs, me, whole),
            Schedule::Tree => self.tree(net, ranks, srcs, me, whole),
        }
    }

    /// Radix-k rounds `factors` over `ranks`, starting from the whole tile.
    #[allow(clippy::too_many_arguments)]
    fn radix(
        &self,
        net: &mut Net<'_>,
        ranks: &[usize],
        srcs: &[Vec<usize>],
        me: usize,
        start: Piece,
        factors: &[usize],
        tag: u32,
    ) -> Result<Piece, CompositeError> {
        let mut cur = start;
        let (mut q, mut k, mut stride) = (0usize, 1usize, 1usize);
        for (r, &f) in factors.iter().enumerate() {
            let tag = tag + r as u32;
            let d = (me / stride) % f;
            let base = me - d * stride;
            let ranges: Vec<(usize, usize)> =
                (0..f).map(|j| part(self.n, q * f + j, k * f)).collect();
            let cuts: Vec<usize> = ranges[1..].iter().map(|x| x.0 - cur.lo).collect();
            let mut pieces: Vec<Option<Sparse>> =
                cur.img.split(&cuts).into_iter().map(Some).collect();
            let block = |i: usize| &srcs[(i / stride) * stride..((i / stride) + 1) * stride];
            let mine = block(me);
            let mut sends = Vec::new();
            let mut recvs = Vec::new();
            for j in (0..f).filter(|&j| j != d) {
                let other = base + j * stride;
                if self.touches(mine, ranges[j].0, ranges[j].1) {
                    if let Some(p) = &pieces[j] {
                        sends.push((ranks[other], tag, p));
                    }
                }
                if self.touches(block(other), ranges[d].0, ranges[d].1) {
                    recvs.push((ranks[other], tag, ranges[d].1 - ranges[d].0, j));
                }
            }
            let want: Vec<(usize, u32, usize)> = recvs.iter().map(|x| (x.0, x.1, x.2)).collect();
            let got = net.exchange(&sends, &want)?;
            let own = pieces[d].take();
            let mut slots: Vec<Option<Sparse>> = (0..f).map(|_| None).collect();
            slots[d] = own;
            for (img, rv) in got.into_iter().zip(&recvs) {
                slots[rv.3] = Some(img);
            }
            let len = ranges[d].1 - ranges[d].0;
            let img = net
                .blend_all(slots, self.op)
                .unwrap_or_else(|| Sparse::empty(len, self.op == Op::Z));
            cur = Piece {
                lo: ranges[d].0,
                hi: ranges[d].1,
                img,
            };
            q = q * f + d;
            k *= f;
            stride *= f;
        }
        Ok(cur)
    }

    /// Binary swap inside each power-of-two part, then each part's pieces telescoped into
    /// the part before it (parts are in view order, so the later part lies behind).
    fn telescope(
        &self,
        net: &mut Net<'_>,
        ranks: &[usize],
        srcs: &[Vec<usize>],
        me: usize,
        whole: Piece,
    ) -> Result<Option<Piece>, CompositeError> {
        let sizes = telescope_parts(ranks.len());
        let offs: Vec<usize> = sizes
            .iter()
            .scan(0, |a, &s| {
                let o = *a;
                *a += s;
                Some(o)
            })
            .collect();
        let pi = offs.iter().rposition(|&o| o <= me).unwrap_or(0);
        let (off, size) = (offs[pi], sizes[pi]);
        let fac = |s: usize| vec![2usize; floor_log2(s)];
        let mut cur = self.radix(
            net,
            &ranks[off..off + size],
            &srcs[off..off + size],
            me - off,
            whole,
            &fac(size),
            self.tag + TAG_ROUND,
        )?;
        for i in (1..sizes.len()).rev() {
            if pi != i && pi != i - 1 {
                continue;
            }
            let tag = self.tag + TAG_MERGE + i as u32;
            let (a_off, a_size, b_off, b_size) = (offs[i - 1], sizes[i - 1], offs[i], sizes[i]);
            let (fa, fb) = (fac(a_size), fac(b_size));
            let ratio = a_size / b_size;
            let holder = |q: usize, size: usize, f: &[usize]| {
                (0..size).find(|&l| radix_piece(l, f).0 == q).unwrap_or(0)
            };
            let tail = &srcs[b_off..];
            if pi == i {
                let qb = radix_piece(me - b_off, &fb).0;
                let ranges: Vec<(usize, usize)> = (0..ratio)
                    .map(|t| part(self.n, qb * ratio + t, a_size))
                    .collect();
                let cuts: Vec<usize> = ranges[1..].iter().map(|x| x.0 - cur.lo).collect();
                let pieces = cur.img.split(&cuts);
                let sends: Vec<(usize, u32, &Sparse)> = (0..ratio)
                    .filter(|&t| self.touches(tail, ranges[t].0, ranges[t].1))
                    .map(|t| {
                        (
                            ranks[a_off + holder(qb * ratio + t, a_size, &fa)],
                            tag,
                            &pieces[t],
                        )
                    })
                    .collect();
                net.exchange(&sends, &[])?;
                return Ok(None);
            }
            let qa = radix_piece(me - a_off, &fa).0;
            if self.touches(tail, cur.lo, cur.hi) {
                let from = ranks[b_off + holder(qa / ratio, b_size, &fb)];
                let got = net.exchange(&[], &[(from, tag, cur.hi - cur.lo)])?;
                if let Some(back) = got.into_iter().next() {
                    cur.img = net.blend(cur.img, back, self.op);
                }
            }
        }
        Ok(Some(cur))
    }

    /// Fold the first 2·extra members pairwise (odd into even), then binary swap.
    fn fold(
        &self,
        net: &mut Net<'_>,
        ranks: &[usize],
        srcs: &[Vec<usize>],
        me: usize,
        mut whole: Piece,
    ) -> Result<Option<Piece>, CompositeError> {
        let g = ranks.len();
        let p2 = 1usize << floor_log2(g);
        let extra = g - p2;
        let tag = self.tag + TAG_FOLD;
        if me < 2 * extra {
            if me % 2 == 1 {
                if self.touches(&srcs[me..=me], 0, self.n) {
                    net.exchange(&[(ranks[me - 1], tag, &whole.img)], &[])?;
                }
                return Ok(None);
            }
            if self.touches(&srcs[me + 1..=me + 1], 0, self.n) {
                let got = net.exchange(&[], &[(ranks[me + 1], tag, self.n)])?;
                if let Some(back) = got.into_iter().next() {
                    whole.img = net.blend(whole.img, back, self.op);
                }
            }
        }
        let kept: Vec<usize> = (0..extra).map(|j| 2 * j).chain(2 * extra..g).collect();
        let kranks: Vec<usize> = kept.iter().map(|&i| ranks[i]).collect();
        let ksrcs: Vec<Vec<usize>> = kept
            .iter()
            .map(|&i| {
                if i < 2 * extra {
                    [srcs[i].as_slice(), srcs[i + 1].as_slice()].concat()
                } else {
                    srcs[i].clone()
                }
            })
            .collect();
        let kme = kept.iter().position(|&i| i == me).unwrap_or(0);
        self.radix(
            net,
            &kranks,
            &ksrcs,
            kme,
            whole,
            &vec![2; floor_log2(p2)],
            self.tag + TAG_ROUND,
        )
        .map(Some)
    }

    /// Binary tree of whole images: in round r, member i (i mod 2^(r+1) = 2^r) sends to i − 2^r.
    fn tree(
        &self,
        net: &mut Net<'_>,
        ranks: &[usize],
        srcs: &[Vec<usize>],
        me: usize,
        mut whole: Piece,
    ) -> Result<Option<Piece>, CompositeError> {
        let g = ranks.len();
        let (mut s, mut r) = (1usize, 0u32);
        while s < g {
            let tag = self.tag + TAG_ROUND + r;
            if me % (2 * s) == s {
                if self.touches(&srcs[me..(me + s).min(g)], 0, self.n) {
                    net.exchange(&[(ranks[me - s], tag, &whole.img)], &[])?;
                }
                return Ok(None);
            }
            if me + s < g && self.touches(&srcs[me + s..(me + 2 * s).min(g)], 0, self.n) {
                let got = net.exchange(&[], &[(ranks[me + s], tag, self.n)])?;
                if let Some(back) = got.into_iter().next() {
                    whole.img = net.blend(whole.img, back, self.op);
                }
            }
            s *= 2;
            r += 1;
        }
        Ok(Some(whole))
    }
}
