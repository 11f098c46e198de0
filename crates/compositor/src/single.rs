//! Single-image strategies: radix-k (direct send and binary swap are special cases), binary
//! swap with telescoping or folding, and tree. Each member knows statically which pieces are
//! empty (from everyone's footprints), so empty pieces are never sent.

use crate::layout::Footprint;
use crate::net::{Messages, Net, Recv};
use crate::plan::{floor_log2, part, radix_piece, telescope_parts, Schedule};
use crate::sparse::{Op, Sparse, View};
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
    /// This member displays the tile: a last radix-k round of full over-mode layers is left
    /// unblended ([`Pending`]), to be blended straight into the final tile.
    pub(crate) keep: bool,
}

/// The members running one schedule, as seen from member `me`: their global ranks and the
/// contributors each starts with.
#[derive(Clone, Copy)]
struct Team<'s> {
    ranks: &'s [usize],
    srcs: &'s [Vec<usize>],
    me: usize,
}

/// A piece of a tile: pixel range `lo..hi` and its image (borrowed, e.g. from an input image
/// read in place, until the first blend).
pub(crate) struct Piece<'a> {
    pub(crate) lo: usize,
    pub(crate) hi: usize,
    pub(crate) img: View<'a>,
    /// Already sent to the display rank (blended straight into the message); `img` is empty.
    pub(crate) sent: bool,
    /// The last round's layers, not yet blended (see [`Group::keep`]); `img` is empty.
    pub(crate) pending: Option<Box<Pending<'a>>>,
}

/// The display rank's last radix-k round, left unblended: layer `own` (front to back) is
/// pixels `lo - base_lo..hi - base_lo` of `base` (`None`: the display rank's own input image,
/// whose pixels are then blended in place), the others the messages `msgs` (received for
/// `recvs`), message k being layer `slot_of[k]`. Every layer is full over the range.
pub(crate) struct Pending<'a> {
    pub(crate) base: Option<View<'a>>,
    pub(crate) base_lo: usize,
    pub(crate) own: usize,
    pub(crate) msgs: Messages,
    pub(crate) recvs: Vec<Recv>,
    pub(crate) slot_of: Vec<usize>,
}

/// What a round leaves its member with.
enum Step {
    /// The blend of the round's layers.
    Blended(View<'static>),
    /// Blended straight into the message to the display rank.
    Sent,
    /// Left unblended for the display rank's final tile: the messages, their receives and
    /// their layers.
    Kept(Messages, Vec<Recv>, Vec<usize>),
}

impl Piece<'_> {
    /// The same piece owning its pixels.
    pub(crate) fn owned(self) -> Piece<'static> {
        Piece {
            lo: self.lo,
            hi: self.hi,
            img: self.img.owned(),
            sent: self.sent,
            pending: self.pending.map(|p| {
                Box::new(Pending {
                    base: p.base.map(View::owned),
                    base_lo: p.base_lo,
                    own: p.own,
                    msgs: p.msgs,
                    recvs: p.recvs,
                    slot_of: p.slot_of,
                })
            }),
        }
    }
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
    /// member i starts with). Returns the piece this member ends with, if any. With
    /// `collect` (the display rank, when another, and the tag to send the final piece on), a
    /// schedule whose last step is a radix-k (or binary-swap) round may send the final piece
    /// itself as it blends it (the piece says so).
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn run<'i>(
        &self,
        net: &mut Net<'_>,
        schedule: &Schedule,
        team: (&[usize], &[Vec<usize>], usize),
        img: View<'i>,
        collect: Option<(usize, u32)>,
    ) -> Result<Option<Piece<'i>>, CompositeError> {
        let whole = Piece {
            lo: 0,
            hi: self.n,
            img,
            sent: false,
            pending: None,
        };
        let (ranks, srcs, me) = team;
        let team = Team { ranks, srcs, me };
        match schedule {
            Schedule::Radix(f) => self
                .radix(net, team, whole, f, (collect, self.keep))
                .map(Some),
            Schedule::Telescope => self.telescope(net, team, whole, collect),
            Schedule::Fold => self.fold(net, team, whole, collect),
            Schedule::Tree => self.tree(net, team, whole),
        }
    }

    /// Radix-k rounds `factors` over the team, starting from the whole tile. `ends`: how the
    /// last round may end when it is the schedule's last: blended straight into the message
    /// to the display rank (`Some((rank, tag))`), or, with `true`, left pending for this
    /// member's own final tile ([`Group::keep`]).
    fn radix<'i>(
        &self,
        net: &mut Net<'_>,
        team: Team<'_>,
        start: Piece<'i>,
        factors: &[usize],
        ends: (Option<(usize, u32)>, bool),
    ) -> Result<Piece<'i>, CompositeError> {
        let Team { ranks, srcs, me } = team;
        let (collect, keep) = ends;
        let mut cur = start;
        let (mut q, mut k, mut stride) = (0usize, 1usize, 1usize);
        for (r, &f) in factors.iter().enumerate() {
            let tag = self.tag + TAG_ROUND + r as u32;
            let d = (me / stride) % f;
            let base = me - d * stride;
            let ranges: Vec<(usize, usize)> =
                (0..f).map(|j| part(self.n, q * f + j, k * f)).collect();
            let cuts: Vec<usize> = ranges[1..].iter().map(|x| x.0 - cur.lo).collect();
            let block = |i: usize| &srcs[(i / stride) * stride..((i / stride) + 1) * stride];
            let mine = block(me);
            let len = ranges[d].1 - ranges[d].0;
            let last = r + 1 == factors.len();
            let step =
                {
                    let whole = cur.img.reborrow();
                    // The pieces borrow `cur`'s pixels: nothing is copied before encoding.
                    let mut pieces: Vec<Option<View<'_>>> =
                        whole.split(&cuts).into_iter().map(Some).collect();
                    let mut sends = Vec::new();
                    let mut recvs = Vec::new();
                    let mut slot_of = Vec::new();
                    for j in (0..f).filter(|&j| j != d) {
                        let other = base + j * stride;
                        if self.touches(mine, ranges[j].0, ranges[j].1) {
                            if let Some(p) = &pieces[j] {
                                sends.push((ranks[other], tag, p));
                            }
                        }
                        if self.touches(block(other), ranges[d].0, ranges[d].1) {
                            recvs.push((ranks[other], tag, len));
                            slot_of.push(j);
                        }
                    }
                    let bufs = net.exchange(&sends, &recvs)?;
                    let got = net.decode_all(&bufs, &recvs);
                    let mut slots: Vec<Option<View<'_>>> = (0..f).map(|_| None).collect();
                    slots[d] = pieces[d].take();
                    for (img, &j) in got.into_iter().zip(&slot_of) {
                        slots[j] = Some(img);
                    }
                    let layers: Vec<&View<'_>> = slots.iter().flatten().collect();
                    let full = layers.iter().all(|v| v.len == len && v.is_full(false));
                    let sent = match collect.filter(|_| last) {
                        Some((dest, ctag)) => net.send_blended(dest, ctag, &layers, self.op)?,
                        None => false,
                    };
                    if sent {
                        Step::Sent
                    } else if last && keep && self.op == Op::Over && full && slots[d].is_some() {
                        drop(layers);
                        drop(slots);
                        Step::Kept(bufs, recvs, slot_of)
                    } else {
                        Step::Blended(net.blend_all(slots, self.op).map_or_else(
                            || Sparse::empty(len, self.op == Op::Z).into(),
                            View::owned,
                        ))
                    }
                };
            let (lo, hi) = ranges[d];
            let done = |pending: Option<Box<Pending<'i>>>| Piece {
                lo,
                hi,
                img: Sparse::empty(0, false).into(),
                sent: pending.is_none(),
                pending,
            };
            cur = match step {
                Step::Sent => return Ok(done(None)),
                Step::Kept(msgs, recvs, slot_of) => {
                    let pending = Pending {
                        base_lo: cur.lo,
                        base: Some(cur.img),
                        own: d,
                        msgs,
                        recvs,
                        slot_of,
                    };
                    return Ok(done(Some(Box::new(pending))));
                }
                Step::Blended(img) => Piece {
                    lo,
                    hi,
                    img,
                    sent: false,
                    pending: None,
                },
            };
            q = q * f + d;
            k *= f;
            stride *= f;
        }
        Ok(cur)
    }

    /// Send `img` to `to` on `tag` unless the contributors `srcs` leave it known empty.
    fn give(
        &self,
        net: &mut Net<'_>,
        to: usize,
        tag: u32,
        srcs: &[Vec<usize>],
        img: &View<'_>,
    ) -> Result<(), CompositeError> {
        if self.touches(srcs, 0, self.n) {
            net.exchange(&[(to, tag, img)], &[])?;
        }
        Ok(())
    }

    /// Blend `from`'s image of `cur`'s range (sent on `tag`) behind `cur`, unless the
    /// contributors `srcs` leave it known empty.
    fn take_behind(
        &self,
        net: &mut Net<'_>,
        from: usize,
        tag: u32,
        srcs: &[Vec<usize>],
        cur: &mut Piece<'_>,
    ) -> Result<(), CompositeError> {
        if self.touches(srcs, cur.lo, cur.hi) {
            let front = std::mem::replace(&mut cur.img, Sparse::empty(0, false).into());
            cur.img = net.receive_behind(front, &[(from, tag, cur.hi - cur.lo)], self.op)?;
        }
        Ok(())
    }

    /// Binary swap inside each power-of-two part, then each part's pieces telescoped into
    /// the part before it (parts are in view order, so the later part lies behind).
    fn telescope<'i>(
        &self,
        net: &mut Net<'_>,
        team: Team<'_>,
        whole: Piece<'i>,
        collect: Option<(usize, u32)>,
    ) -> Result<Option<Piece<'i>>, CompositeError> {
        let Team { ranks, srcs, me } = team;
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
        let part_team = Team {
            ranks: &ranks[off..off + size],
            srcs: &srcs[off..off + size],
            me: me - off,
        };
        // One part (a power of two): its binary swap's last round is the schedule's last.
        let last = collect.filter(|_| sizes.len() == 1);
        let keep = self.keep && sizes.len() == 1;
        let mut cur = self.radix(net, part_team, whole, &fac(size), (last, keep))?;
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
                let whole = cur.img.reborrow();
                let pieces = whole.split(&cuts);
                let sends: Vec<(usize, u32, &View<'_>)> = (0..ratio)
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
            let from = ranks[b_off + holder(qa / ratio, b_size, &fb)];
            self.take_behind(net, from, tag, tail, &mut cur)?;
        }
        Ok(Some(cur))
    }

    /// Fold the first 2·extra members pairwise (odd into even), then binary swap.
    fn fold<'i>(
        &self,
        net: &mut Net<'_>,
        team: Team<'_>,
        mut whole: Piece<'i>,
        collect: Option<(usize, u32)>,
    ) -> Result<Option<Piece<'i>>, CompositeError> {
        let Team { ranks, srcs, me } = team;
        let g = ranks.len();
        let p2 = 1usize << floor_log2(g);
        let extra = g - p2;
        let tag = self.tag + TAG_FOLD;
        if me < 2 * extra {
            if me % 2 == 1 {
                self.give(net, ranks[me - 1], tag, &srcs[me..=me], &whole.img)?;
                return Ok(None);
            }
            self.take_behind(net, ranks[me + 1], tag, &srcs[me + 1..=me + 1], &mut whole)?;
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
        let kept_team = Team {
            ranks: &kranks,
            srcs: &ksrcs,
            me: kept.iter().position(|&i| i == me).unwrap_or(0),
        };
        let ends = (collect, self.keep);
        self.radix(net, kept_team, whole, &vec![2; floor_log2(p2)], ends)
            .map(Some)
    }

    /// Binary tree of whole images: in round r, member i (i mod 2^(r+1) = 2^r) sends to i − 2^r.
    fn tree<'i>(
        &self,
        net: &mut Net<'_>,
        team: Team<'_>,
        mut whole: Piece<'i>,
    ) -> Result<Option<Piece<'i>>, CompositeError> {
        let Team { ranks, srcs, me } = team;
        let g = ranks.len();
        let (mut s, mut r) = (1usize, 0u32);
        while s < g {
            let tag = self.tag + TAG_ROUND + r;
            if me % (2 * s) == s {
                self.give(
                    net,
                    ranks[me - s],
                    tag,
                    &srcs[me..(me + s).min(g)],
                    &whole.img,
                )?;
                return Ok(None);
            }
            if me + s < g {
                let from = &srcs[me + s..(me + 2 * s).min(g)];
                self.take_behind(net, ranks[me + s], tag, from, &mut whole)?;
            }
            s *= 2;
            r += 1;
        }
        Ok(Some(whole))
    }
}
