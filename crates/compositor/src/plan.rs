//! Who composites what: per tile, the group of ranks (members, in compositing order), which
//! contributions each member first gathers, and the single-image schedule's geometry.

use crate::{CompositeError, Mode, MultiTile, Options, SingleImage};

/// A single-image strategy with its parameters fixed for one group.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(crate) enum Schedule {
    /// Radix-k rounds with these group sizes (direct send is one round of g).
    Radix(Vec<usize>),
    /// Binary swap, telescoping the non-power-of-two remainder.
    Telescope,
    /// Binary swap after folding the extra ranks into their neighbours.
    Fold,
    /// Binary tree of whole images; member 0 ends with the tile.
    Tree,
}

/// One tile's compositing plan.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct TilePlan {
    /// Global ranks in compositing order (member j's data lies in front of member j+1's).
    pub(crate) members: Vec<usize>,
    /// Per member: the contributors it gathers and blends first, front to back.
    pub(crate) chunks: Vec<Vec<usize>>,
    pub(crate) schedule: Schedule,
}

/// Pixel range `q` of `k` equal parts of `n` pixels.
pub(crate) fn part(n: usize, q: usize, k: usize) -> (usize, usize) {
    let at = |q: usize| ((n as u128 * q as u128) / k as u128) as usize;
    (at(q), at(q + 1))
}

/// Factor `g` into group sizes, each the divisor of what is left nearest to `k`.
pub(crate) fn factor(g: usize, k: usize) -> Vec<usize> {
    let mut rest = g;
    let mut out = Vec::new();
    while rest > 1 {
        let d = (2..=rest)
            .filter(|&d| rest.is_multiple_of(d))
            .min_by_key(|&d| (d.abs_diff(k), usize::MAX - d))
            .unwrap_or(rest);
        out.push(d);
        rest /= d;
    }
    out
}

/// The piece (index, count) member `i` holds after radix rounds `factors`.
pub(crate) fn radix_piece(i: usize, factors: &[usize]) -> (usize, usize) {
    let (mut q, mut k, mut stride) = (0, 1, 1);
    for &f in factors {
        q = q * f + (i / stride) % f;
        k *= f;
        stride *= f;
    }
    (q, k)
}

/// log2 of the largest power of two not above `g` (g ≥ 1).
pub(crate) fn floor_log2(g: usize) -> usize {
    (usize::BITS - 1 - g.leading_zeros()) as usize
}

/// Sizes of the power-of-two parts of `g`, largest first.
pub(crate) fn telescope_parts(g: usize) -> Vec<usize> {
    (0..usize::BITS as usize)
        .rev()
        .map(|b| 1usize << b)
        .filter(|p| g & p != 0)
        .collect()
}

impl Schedule {
    /// Which members end with which pixel range of an `n`-pixel tile.
    pub(crate) fn final_pieces(&self, g: usize, n: usize) -> Vec<Option<(usize, usize)>> {
        let radix = |i: usize, f: &[usize]| {
            let (q, k) = radix_piece(i, f);
            part(n, q, k)
        };
        match self {
            Schedule::Radix(f) => (0..g).map(|i| Some(radix(i, f))).collect(),
            Schedule::Telescope => {
                let first = telescope_parts(g)[0];
                let f = vec![2; floor_log2(first)];
                (0..g).map(|i| (i < first).then(|| radix(i, &f))).collect()
            }
            Schedule::Fold => {
                let p2 = 1usize << floor_log2(g);
                let extra = g - p2;
                let f = vec![2; floor_log2(p2)];
                (0..g)
                    .map(|i| {
                        let kept = if i < 2 * extra {
                            (i % 2 == 0).then_some(i / 2)
                        } else {
                            Some(i - extra)
                        };
                        kept.map(|k| radix(k, &f))
                    })
                    .collect()
            }
            Schedule::Tree => (0..g).map(|i| (i == 0).then_some((0, n))).collect(),
        }
    }
}

/// A group: members in compositing order and each member's chunk of contributors.
type Grouping = (Vec<usize>, Vec<Vec<usize>>);

/// Per tile: its contributors (global rank, footprint in wall pixels), in blend order.
pub(crate) type Contributors = Vec<Vec<(usize, geom::Rect)>>;

/// Plan every tile (`None`: no contributor, the tile is background). Same on every rank.
pub(crate) fn plan_tiles(
    p: usize,
    pixels: &[usize],
    displays: &[usize],
    contrib: &Contributors,
    opts: &Options,
) -> Result<Vec<Option<TilePlan>>, CompositeError> {
    let over = matches!(opts.mode, Mode::Over { .. });
    if over && !opts.single.honours_order() {
        return Err(CompositeError::OrderUnsupported(opts.single.name()));
    }
    let blend_order: Vec<usize> = match &opts.mode {
        Mode::Over { order } => order.clone(),
        Mode::Z => (0..p).collect(),
    };
    let groups: Vec<Option<Grouping>> = match opts.strategy {
        MultiTile::Sequential => contrib
            .iter()
            .map(|c| {
                (!c.is_empty()).then(|| {
                    let chunks = blend_order
                        .iter()
                        .map(|&r| {
                            if c.iter().any(|x| x.0 == r) {
                                vec![r]
                            } else {
                                vec![]
                            }
                        })
                        .collect();
                    (blend_order.clone(), chunks)
                })
            })
            .collect(),
        MultiTile::Direct => contrib
            .iter()
            .zip(displays)
            .map(|(c, &d)| {
                (!c.is_empty()).then(|| (vec![d], vec![c.iter().map(|x| x.0).collect()]))
            })
            .collect(),
        MultiTile::Reduce => reduce_groups(p, displays, contrib),
    };
    Ok(groups
        .into_iter()
        .zip(pixels)
        .zip(contrib)
        .map(|((grp, &n), c)| {
            grp.map(|(mut members, mut chunks)| {
                let g = members.len();
                let k = opts.radix_k.unwrap_or(8).max(2);
                let schedule = match opts.single.resolve(g, n) {
                    SingleImage::Auto | SingleImage::Direct => Schedule::Radix(vec![g]),
                    SingleImage::Bswap => Schedule::Telescope,
                    SingleImage::BswapFold => Schedule::Fold,
                    SingleImage::RadixK => Schedule::Radix(factor(g, k)),
                    SingleImage::Tree => Schedule::Tree,
                    SingleImage::TreeBalanced => {
                        balance(&mut members, &mut chunks, c);
                        Schedule::Tree
                    }
                };
                TilePlan {
                    members,
                    chunks,
                    schedule,
                }
            })
        })
        .collect())
}

/// Reorder members so that tree partners pair heavy chunks with light ones (z mode only).
fn balance(members: &mut Vec<usize>, chunks: &mut Vec<Vec<usize>>, c: &[(usize, geom::Rect)]) {
    let weight = |ch: &Vec<usize>| {
        ch.iter()
            .map(|r| c.iter().find(|x| x.0 == *r).map_or(0, |x| x.1.area()))
            .sum::<i64>()
    };
    let mut idx: Vec<usize> = (0..members.len()).collect();
    idx.sort_by_key(|&i| (std::cmp::Reverse(weight(&chunks[i])), i));
    let mut order = Vec::with_capacity(idx.len());
    let (mut a, mut b) = (0usize, idx.len());
    while a < b {
        order.push(idx[a]);
        a += 1;
        if a < b {
            b -= 1;
            order.push(idx[b]);
        }
    }
    *members = order.iter().map(|&i| members[i]).collect();
    *chunks = order.iter().map(|&i| chunks[i].clone()).collect();
}

/// IceT's reduce: ranks divided among tiles in proportion to their contributor counts;
/// members preferably chosen from the contributors of their own chunk.
fn reduce_groups(p: usize, displays: &[usize], contrib: &Contributors) -> Vec<Option<Grouping>> {
    let active: Vec<usize> = (0..contrib.len())
        .filter(|&t| !contrib[t].is_empty())
        .collect();
    if active.len() > p {
        // More busy tiles than ranks: each tile's contributors composite it themselves.
        return contrib
            .iter()
            .map(|c| {
                (!c.is_empty()).then(|| {
                    (
                        c.iter().map(|x| x.0).collect(),
                        c.iter().map(|x| vec![x.0]).collect(),
                    )
                })
            })
            .collect();
    }
    let total: usize = active.iter().map(|&t| contrib[t].len()).sum();
    let mut size = vec![0usize; contrib.len()];
    for &t in &active {
        size[t] = (p * contrib[t].len() / total).clamp(1, contrib[t].len());
    }
    while size.iter().sum::<usize>() > p {
        if let Some(t) = (0..size.len())
            .filter(|&t| size[t] > 1)
            .max_by_key(|&t| (size[t], usize::MAX - t))
        {
            size[t] -= 1;
        }
    }
    while size.iter().sum::<usize>() < p {
        // The tile furthest below its share (compare m_t/(g_t+1) across tiles).
        let best = active
            .iter()
            .copied()
            .filter(|&t| size[t] < contrib[t].len())
            .max_by(|&a, &b| {
                (contrib[a].len() * (size[b] + 1))
                    .cmp(&(contrib[b].len() * (size[a] + 1)))
                    .then(b.cmp(&a))
            });
        match best {
            Some(t) => size[t] += 1,
            None => break,
        }
    }
    let mut taken = vec![false; p];
    type Partial = (Vec<Option<usize>>, Vec<Vec<usize>>);
    let mut groups: Vec<Option<Partial>> = vec![None; contrib.len()];
    for &t in &active {
        let (m, g) = (contrib[t].len(), size[t]);
        let chunks: Vec<Vec<usize>> = (0..g)
            .map(|j| {
                contrib[t][j * m / g..(j + 1) * m / g]
                    .iter()
                    .map(|x| x.0)
                    .collect()
            })
            .collect();
        let members = chunks
            .iter()
            .map(|ch| {
                let pick = if ch.contains(&displays[t]) && !taken[displays[t]] {
                    Some(displays[t])
                } else {
                    ch.iter().copied().find(|&r| !taken[r])
                };
                if let Some(r) = pick {
                    taken[r] = true;
                }
                pick
            })
            .collect();
        groups[t] = Some((members, chunks));
    }
    groups
        .into_iter()
        .enumerate()
        .map(|(t, grp)| {
            grp.map(|(members, chunks)| {
                let members = members
                    .into_iter()
                    .map(|m| {
                        m.unwrap_or_else(|| {
                            let r = if taken[displays[t]] {
                                (0..p).find(|&r| !taken[r]).unwrap_or(displays[t])
                            } else {
                                displays[t]
                            };
                            taken[r] = true;
                            r
                        })
                    })
                    .collect();
                (members, chunks)
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn factors_near_k() {
        assert_eq!(factor(16, 4), vec![4, 4]);
        assert_eq!(factor(12, 8), vec![6, 2]);
        assert_eq!(factor(31, 8), vec![31]);
        assert_eq!(factor(1, 8), Vec::<usize>::new());
        assert_eq!(factor(8, 2), vec![2, 2, 2]);
    }

    #[test]
    fn final_pieces_tile_the_range() {
        for g in 1..=33 {
            for s in [
                Schedule::Radix(factor(g, 4)),
                Schedule::Radix(vec![g]),
                Schedule::Telescope,
                Schedule::Fold,
                Schedule::Tree,
            ] {
                let mut r: Vec<(usize, usize)> =
                    s.final_pieces(g, 1000).into_iter().flatten().collect();
                r.sort_unstable();
                assert_eq!(r.first().map(|x| x.0), Some(0), "{s:?} {g}");
                assert_eq!(r.last().map(|x| x.1), Some(1000));
                assert!(r.windows(2).all(|w| w[0].1 == w[1].0), "{s:?} {g}: {r:?}");
            }
        }
    }

    #[test]
    fn reduce_assigns_each_rank_once() {
        let r = geom::Rect::new(0, 0, 1, 1);
        let contrib: Contributors = vec![
            vec![(0, r), (1, r), (2, r), (3, r)],
            vec![],
            vec![(1, r), (4, r)],
            vec![(5, r)],
        ];
        let g = reduce_groups(6, &[0, 1, 2, 3], &contrib);
        assert!(g[1].is_none());
        let mut all: Vec<usize> = g.iter().flatten().flat_map(|x| x.0.clone()).collect();
        assert_eq!(all.len(), 6);
        all.sort_unstable();
        assert_eq!(all, vec![0, 1, 2, 3, 4, 5]);
        // Every contributor lies in exactly one chunk of its tile.
        let (_, ch) = g[0].as_ref().unwrap();
        assert_eq!(ch.concat(), vec![0, 1, 2, 3]);
    }
}
