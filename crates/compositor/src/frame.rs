//! One frame: validate and exchange footprints (one allgather), plan every tile, gather each
//! member's chunk, run the single-image schedule, collect at display ranks, agree on errors.

use crate::finish::{assembled, own_final, own_in_place, rest_in_place, tile_pixels, Held};
use crate::image::{ColorFormat, Image};
use crate::layout::{all_active, Footprint, Layout};
use crate::net::Net;
use crate::plan::{plan_tiles, Contributors, TilePlan};
use crate::pool;
use crate::single::{Group, Piece};
use crate::sparse::{Op, Sparse, View};
use crate::stats::FrameStats;
use crate::{CompositeError, Contribution, Mode, Options, TileOutput, TileSpec};
use comm::{Communicator, ReduceOp};
use geom::Rect;
use std::collections::HashMap;
use std::time::Instant;

const TAG_BASE: u32 = 1 << 16;
const TAG_CHUNK: u32 = 1;
const TAG_COLLECT: u32 = 250;
const MAX_TILES: usize = 1 << 20;

/// Composite one frame. Collective: every rank calls it with the same `tiles` and `opts`.
///
/// `mine` holds at most one contribution per tile, each image covering its footprint (a
/// sub-rect of the tile's rect, any colour format, depth required in z mode). Returns the
/// tiles this rank displays (full tile rect, in `opts.format`, background applied; depth in
/// z mode) and this rank's statistics. An error on any rank is an error on every rank.
pub fn composite(
    comm: &dyn Communicator,
    tiles: &[TileSpec],
    mine: Vec<Contribution>,
    opts: &Options,
) -> Result<(Vec<TileOutput>, FrameStats), CompositeError> {
    let t0 = Instant::now();
    let (p, me) = (comm.size(), comm.rank());
    let z = opts.mode == Mode::Z;
    // Which of my images cover their whole tile with every pixel active.
    let local = validate(p, tiles, mine, opts).map(|c| {
        let full: Vec<bool> = c
            .iter()
            .map(|(t, img)| img.rect == tiles[*t].rect && all_active(img, z))
            .collect();
        (c, full)
    });
    let payload = match &local {
        Ok((c, full)) => encode_footprints(c, full),
        Err(msg) => [&[1u8][..], msg.as_bytes()].concat(),
    };
    let all = comm.allgather(&payload)?;
    let (contrib, dense) = gather_contributors(&all, tiles, opts)?;
    let mine = local.map_err(|msg| CompositeError::Invalid { rank: me, msg })?;
    let pixels: Vec<usize> = tiles.iter().map(|t| t.rect.area() as usize).collect();
    let displays: Vec<usize> = tiles.iter().map(|t| t.display_rank).collect();
    let plans = plan_tiles(p, &pixels, &displays, &contrib, opts)?;

    let mut net = Net::new(comm, opts.format, opts.compress, z);
    let frame = Frame {
        tiles,
        contrib: &contrib,
        dense: &dense,
        plans: &plans,
        opts,
    };
    // A communication error returns at once: peers waiting on this rank then fail in their
    // communicator (thread ranks report PeerFailed; MPI errors abort the job).
    let out = run_frame(&mut net, &frame, mine)?;
    // Agree on deferred failures (bad messages): the lowest failing rank, or none.
    let mut flag = [if net.deferred.is_some() {
        me as u64
    } else {
        u64::MAX
    }];
    comm.allreduce_u64(&mut flag, ReduceOp::Min)?;
    if let Some(e) = net.deferred.take() {
        return Err(e);
    }
    if flag[0] != u64::MAX {
        return Err(CompositeError::PeerFailed(flag[0] as usize));
    }
    let mut stats = net.stats;
    stats.total_s = t0.elapsed().as_secs_f64();
    Ok((out, stats))
}

/// Local checks; returns this rank's contributions by tile index.
fn validate(
    p: usize,
    tiles: &[TileSpec],
    mine: Vec<Contribution>,
    opts: &Options,
) -> Result<Vec<(usize, Image)>, String> {
    if tiles.len() > MAX_TILES {
        return Err(format!("{} tiles (at most {MAX_TILES})", tiles.len()));
    }
    let mut index = HashMap::new();
    for (i, t) in tiles.iter().enumerate() {
        if t.display_rank >= p {
            return Err(format!(
                "tile {}: display rank {} of {p} ranks",
                t.id, t.display_rank
            ));
        }
        if t.rect.is_empty() || Layout::new(t.rect.w as usize, t.rect.h as usize, false).is_none() {
            return Err(format!("tile {}: bad rect {:?}", t.id, t.rect));
        }
        if index.insert(t.id, i).is_some() {
            return Err(format!("tile id {} given twice", t.id));
        }
    }
    if let Mode::Over { order } = &opts.mode {
        let mut seen = vec![false; p];
        if order.len() != p
            || order
                .iter()
                .any(|&r| r >= p || std::mem::replace(&mut seen[r], true))
        {
            return Err(format!(
                "over order {order:?} is not a permutation of 0..{p}"
            ));
        }
    }
    let mut out: Vec<(usize, Image)> = Vec::with_capacity(mine.len());
    for c in mine {
        let t = *index
            .get(&c.tile)
            .ok_or_else(|| format!("contribution to unknown tile {}", c.tile))?;
        if out.iter().any(|x| x.0 == t) {
            return Err(format!("two contributions to tile {}", c.tile));
        }
        if c.image.rect.is_empty() {
            continue;
        }
        if !tiles[t].rect.contains_rect(&c.image.rect) {
            return Err(format!(
                "tile {}: footprint {:?} outside the tile {:?}",
                c.tile, c.image.rect, tiles[t].rect
            ));
        }
        c.image
            .validate()
            .map_err(|e| format!("tile {}: {e}", c.tile))?;
        if opts.mode == Mode::Z && c.image.depth.is_none() {
            return Err(format!("tile {}: z mode needs depth", c.tile));
        }
        out.push((t, c.image));
    }
    Ok(out)
}

/// The length of one footprint record: tile index (u32), rect (4 × i64), full flag (u8).
const RECORD: usize = 37;

fn encode_footprints(c: &[(usize, Image)], full: &[bool]) -> Vec<u8> {
    let mut b = vec![0u8];
    for ((t, img), &f) in c.iter().zip(full) {
        b.extend_from_slice(&(*t as u32).to_le_bytes());
        for v in [img.rect.x, img.rect.y, img.rect.w, img.rect.h] {
            b.extend_from_slice(&v.to_le_bytes());
        }
        b.push(u8::from(f));
    }
    b
}

/// Per tile: contributors in blend order with their footprint areas, and whether the tile is
/// dense (every contribution covers it with every pixel active); an error if any rank
/// reported one (the lowest such rank's message, on every rank).
fn gather_contributors(
    all: &[Vec<u8>],
    tiles: &[TileSpec],
    opts: &Options,
) -> Result<(Contributors, Vec<bool>), CompositeError> {
    if let Some((rank, b)) = all.iter().enumerate().find(|(_, b)| b.first() != Some(&0)) {
        return Err(CompositeError::Invalid {
            rank,
            msg: String::from_utf8_lossy(b.get(1..).unwrap_or_default()).into_owned(),
        });
    }
    let mut contrib: Contributors = vec![Vec::new(); tiles.len()];
    let mut dense = vec![true; tiles.len()];
    for (rank, b) in all.iter().enumerate() {
        let body = &b[1..];
        if body.len() % RECORD != 0 {
            return Err(CompositeError::Decode {
                from: rank,
                msg: format!("footprint list of {} bytes", body.len()),
            });
        }
        for rec in body.chunks_exact(RECORD) {
            let t = u32::from_le_bytes([rec[0], rec[1], rec[2], rec[3]]) as usize;
            let v: Vec<i64> = rec[4..RECORD - 1]
                .chunks_exact(8)
                .map(|c| i64::from_le_bytes(c.try_into().unwrap_or([0; 8])))
                .collect();
            let r = Rect::new(v[0], v[1], v[2], v[3]);
            if t >= tiles.len() || !tiles[t].rect.contains_rect(&r) || r.is_empty() {
                return Err(CompositeError::Decode {
                    from: rank,
                    msg: format!("footprint {r:?} for tile index {t}"),
                });
            }
            dense[t] &= rec[RECORD - 1] == 1 && r == tiles[t].rect;
            contrib[t].push((rank, r));
        }
    }
    for (d, c) in dense.iter_mut().zip(&contrib) {
        *d &= !c.is_empty();
    }
    if let Mode::Over { order } = &opts.mode {
        let mut pos = vec![0usize; order.len()];
        order.iter().enumerate().for_each(|(i, &r)| pos[r] = i);
        contrib.iter_mut().for_each(|c| c.sort_by_key(|x| pos[x.0]));
    }
    Ok((contrib, dense))
}

/// What every rank knows about the frame after planning.
struct Frame<'f> {
    tiles: &'f [TileSpec],
    contrib: &'f Contributors,
    /// By tile: every contribution covers the tile with every pixel active.
    dense: &'f [bool],
    plans: &'f [Option<TilePlan>],
    opts: &'f Options,
}

/// Everything after planning; returns the displayed tiles.
fn run_frame(
    net: &mut Net<'_>,
    frame: &Frame<'_>,
    (mine, full): (Vec<(usize, Image)>, Vec<bool>),
) -> Result<Vec<TileOutput>, CompositeError> {
    let Frame {
        tiles,
        contrib,
        dense,
        plans,
        opts,
    } = *frame;
    let me = net.comm.rank();
    let p = net.comm.size();
    let op = if net.z { Op::Z } else { Op::Over };
    let involved = |t: usize| {
        tiles[t].display_rank == me
            || plans[t]
                .as_ref()
                .is_some_and(|pl| pl.members.contains(&me) || contrib[t].iter().any(|x| x.0 == me))
    };
    // Layouts and footprints for the tiles this rank touches.
    let mut geo: HashMap<usize, (Layout, Vec<Option<Footprint>>)> = HashMap::new();
    for t in (0..tiles.len()).filter(|&t| involved(t)) {
        let r = tiles[t].rect;
        // Interlacing balances sparse images; a dense tile is read in place, row-major.
        let interlace = opts.interlace && !dense[t];
        let layout = Layout::new(r.w as usize, r.h as usize, interlace).ok_or_else(|| {
            CompositeError::Invalid {
                rank: me,
                msg: format!("tile {} too large", tiles[t].id),
            }
        })?;
        let mut fps: Vec<Option<Footprint>> = (0..p).map(|_| None).collect();
        for &(rank, f) in &contrib[t] {
            let (x0, y0) = ((f.x - r.x) as usize, (f.y - r.y) as usize);
            fps[rank] = Some(layout.footprint(x0, y0, x0 + f.w as usize, y0 + f.h as usize));
        }
        geo.insert(t, (layout, fps));
    }
    let tag = |t: usize| TAG_BASE + (t as u32) * 256;
    // Whether tile t's final pixels may be blended into the display rank's own input image.
    let z = net.z;
    let in_place = |t: usize| dense[t] && !z && opts.format == ColorFormat::Rgba32F;

    // Phase 1: my images to the members whose chunks hold them (read in place when dense).
    let mut kept: HashMap<usize, View<'_>> = HashMap::new();
    for (&(t, ref img), &full) in mine.iter().zip(&full) {
        let (Some(plan), Some((layout, _))) = (&plans[t], geo.get(&t)) else {
            continue;
        };
        let t0 = Instant::now();
        let s = layout.view_of(&tiles[t].rect, img, net.z, full && dense[t]);
        net.stats.compress_s += t0.elapsed().as_secs_f64();
        let owner = plan
            .chunks
            .iter()
            .position(|c| c.contains(&me))
            .map(|j| plan.members[j]);
        match owner {
            Some(o) if o != me => net.send(o, tag(t) + TAG_CHUNK, &s)?,
            _ => {
                kept.insert(t, s);
            }
        }
    }

    // Phase 2: each group I belong to, in tile order.
    let mut finals: HashMap<usize, Piece<'static>> = HashMap::new();
    for (t, plan) in plans.iter().enumerate() {
        let Some(plan) = plan else { continue };
        let Some(j) = plan.members.iter().position(|&m| m == me) else {
            continue;
        };
        let (layout, fps) = &geo[&t];
        let n = layout.pixels();
        let others: Vec<(usize, u32, usize)> = plan.chunks[j]
            .iter()
            .filter(|&&c| c != me)
            .map(|&c| (c, tag(t) + TAG_CHUNK, n))
            .collect();
        let bufs = net.exchange(&[], &others)?;
        let mut got = net.decode_all(&bufs, &others).into_iter();
        let mut own = kept.remove(&t);
        let imgs: Vec<Option<View<'_>>> = plan.chunks[j]
            .iter()
            .map(|&c| if c == me { own.take() } else { got.next() })
            .collect();
        let start = net
            .blend_all(imgs, op)
            .unwrap_or_else(|| Sparse::empty(n, net.z).into());
        let d = tiles[t].display_rank;
        let group = Group {
            fps,
            w: layout.w,
            n,
            op,
            tag: tag(t),
            keep: d == me && in_place(t),
        };
        let team = (&plan.members[..], &plan.chunks[..], j);
        let collect = (d != me).then_some((d, tag(t) + TAG_COLLECT));
        let piece = group
            .run(net, &plan.schedule, team, start, collect)?
            .filter(|pc| !pc.sent);
        if let Some(pc) = piece {
            if group.touches(&plan.chunks, pc.lo, pc.hi) {
                if d == me {
                    let input = mine.iter().find(|x| x.0 == t).map(|x| &x.1);
                    finals.insert(t, own_final(pc, input, n));
                } else {
                    net.send(d, tag(t) + TAG_COLLECT, &pc.img)?;
                }
            }
        }
    }

    // The images' pages are mapped: they carry the final tiles (a dense tile's in place).
    drop(kept);
    let mut inputs: HashMap<usize, Image> = HashMap::new();
    for (t, img) in mine {
        if tiles[t].display_rank == me && in_place(t) && img.format == ColorFormat::Rgba32F {
            inputs.insert(t, img);
        } else {
            pool::give_bytes(img.color);
        }
    }

    // Phase 3: collect my display tiles.
    let mut out = Vec::new();
    for (t, spec) in tiles
        .iter()
        .enumerate()
        .filter(|(_, s)| s.display_rank == me)
    {
        let (layout, fps) = &geo[&t];
        let n = layout.pixels();
        let bg = opts.background;
        let mut ranges: Vec<((usize, usize), Held)> = Vec::new();
        let mut mine: Option<Piece<'static>> = None;
        let mut recvs = Vec::new();
        if let Some(plan) = &plans[t] {
            let group = Group {
                fps,
                w: layout.w,
                n,
                op,
                tag: tag(t),
                keep: false,
            };
            let pieces = plan.schedule.final_pieces(plan.members.len(), n);
            for (i, (lo, hi)) in pieces
                .into_iter()
                .enumerate()
                .filter_map(|(i, r)| Some((i, r?)))
            {
                // Which image holds the range: none (known empty), mine, or a receive.
                let src = if !group.touches(&plan.chunks, lo, hi) {
                    Held::Empty
                } else if plan.members[i] == me {
                    mine = finals.remove(&t);
                    Held::Mine
                } else {
                    recvs.push((plan.members[i], tag(t) + TAG_COLLECT, hi - lo));
                    Held::Received(recvs.len() - 1)
                };
                ranges.push(((lo, hi), src));
            }
        }
        // Each pixel written once, the background applied once under everything.
        let mut input = inputs.remove(&t);
        let dense = !net.z
            && opts.format == ColorFormat::Rgba32F
            && input.as_mut().is_some_and(|i| tile_pixels(i, n).is_some());
        let (color, depth) = match input {
            Some(mut img) if dense => {
                // This rank's own piece first, while the other members still blend theirs.
                let t0 = Instant::now();
                if let Some(tile) = tile_pixels(&mut img, n) {
                    own_in_place(net, tile, &ranges, mine.as_ref(), bg);
                }
                net.stats.blend_s += t0.elapsed().as_secs_f64();
                let bufs = net.exchange(&[], &recvs)?;
                let got = net.decode_all(&bufs, &recvs);
                let t0 = Instant::now();
                if let Some(tile) = tile_pixels(&mut img, n) {
                    rest_in_place(tile, &ranges, &got, bg);
                }
                net.stats.blend_s += t0.elapsed().as_secs_f64();
                (img.color, None)
            }
            input => {
                let bufs = net.exchange(&[], &recvs)?;
                let got = net.decode_all(&bufs, &recvs);
                let t0 = Instant::now();
                let own = mine;
                let r = assembled(net, layout, &ranges, &got, own, input, bg, opts.format);
                net.stats.blend_s += t0.elapsed().as_secs_f64();
                r
            }
        };
        let image = Image {
            rect: spec.rect,
            format: opts.format,
            color,
            depth,
        };
        out.push(TileOutput { id: spec.id, image });
    }
    Ok(out)
}
