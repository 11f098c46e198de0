//! The display rank's final tile from its final pieces. A dense over-mode tile is written
//! into the display rank's own input image, in place: first this rank's own piece, whose last
//! radix-k round is blended straight into the tile (see [`crate::single::Pending`]) while the
//! other members still blend theirs, then the received pieces. Any other tile goes through
//! [`assemble`].

use crate::assemble::{assemble, fill_uncovered, write_dense, DenseRange, Segment};
use crate::image::{ColorFormat, Image};
use crate::layout::Layout;
use crate::net::Net;
use crate::pool;
use crate::single::{Pending, Piece};
use crate::sparse::{Op, View};

/// Where the display rank finds a final piece.
#[derive(Clone, Copy)]
pub(crate) enum Held {
    /// Known empty (no contributor touches its range).
    Empty,
    /// This rank composited it.
    Mine,
    /// The `k`-th receive.
    Received(usize),
}

/// This rank's final piece for a tile as it keeps it until the tile is assembled: pending
/// layers whose base is `input`'s own pixels (the whole tile, read in place) drop the borrow
/// (they are blended in place later); everything else owns its pixels.
pub(crate) fn own_final(pc: Piece<'_>, input: Option<&Image>, n: usize) -> Piece<'static> {
    let mut pc = pc;
    if let (Some(p), Some(img)) = (pc.pending.as_mut(), input) {
        let in_place = p.base.as_ref().is_some_and(|b| {
            p.base_lo == 0
                && b.len == n
                && b.color.len() == n
                && std::ptr::eq(b.color.as_ptr().cast::<u8>(), img.color.as_ptr())
        });
        if in_place {
            p.base = None;
        }
    }
    pc.owned()
}

/// `img`'s pixels as the final tile of `n` pixels in place, if they can be: RGBA32F, `n`
/// pixels, aligned.
pub(crate) fn tile_pixels(img: &mut Image, n: usize) -> Option<&mut [[f32; 4]]> {
    if img.format != ColorFormat::Rgba32F || !cfg!(target_endian = "little") {
        return None;
    }
    bytemuck::try_cast_slice_mut::<u8, [f32; 4]>(&mut img.color)
        .ok()
        .filter(|c| c.len() == n)
}

/// The layers of a pending round, front to back; `own` is this member's layer (`None`: in
/// place).
fn layers<'v>(
    p: &Pending<'_>,
    msgs: &'v [View<'v>],
    own: Option<&'v View<'v>>,
) -> Vec<Option<&'v View<'v>>> {
    let mut l: Vec<(usize, Option<&View<'_>>)> = msgs
        .iter()
        .zip(&p.slot_of)
        .map(|(v, &s)| (s, Some(v)))
        .collect();
    l.push((p.own, own));
    l.sort_by_key(|x| x.0);
    l.into_iter().map(|x| x.1).collect()
}

/// This member's own layer of a pending round over `lo..hi`, cut out of its base (none when
/// the base is the tile itself, in place).
fn base_part<'p>(p: &'p Pending<'_>, lo: usize, hi: usize) -> Vec<View<'p>> {
    p.base.as_ref().map_or_else(Vec::new, |b| {
        let (a, z) = (lo.saturating_sub(p.base_lo), hi.saturating_sub(p.base_lo));
        b.split(&[a.min(b.len), z.min(b.len)])
    })
}

/// The range this rank holds among a tile's final pieces.
fn own_range(ranges: &[((usize, usize), Held)]) -> Option<(usize, usize)> {
    ranges
        .iter()
        .find(|r| matches!(r.1, Held::Mine))
        .map(|r| r.0)
}

/// Write this rank's own final piece into the dense `tile` (over the background `bg`), in
/// place: a pending round's layers blended straight into it.
pub(crate) fn own_in_place(
    net: &mut Net<'_>,
    tile: &mut [[f32; 4]],
    ranges: &[((usize, usize), Held)],
    own: Option<&Piece<'static>>,
    bg: [f32; 4],
) {
    let (Some((lo, hi)), Some(pc)) = (own_range(ranges), own) else {
        return;
    };
    let Some(p) = pc.pending.as_deref() else {
        let r = DenseRange {
            lo,
            hi,
            layers: vec![Some(&pc.img)],
        };
        write_dense(tile, &r, bg);
        return;
    };
    let msgs = net.decode_again(&p.msgs, &p.recvs);
    let part = base_part(p, lo, hi);
    let own_layer = if p.base.is_some() { part.get(1) } else { None };
    let r = DenseRange {
        lo,
        hi,
        layers: layers(p, &msgs, own_layer),
    };
    if r.fits(tile.len()) {
        write_dense(tile, &r, bg);
        return;
    }
    // Not every layer full (cannot happen for a pending round): blend them first.
    let whole = tile.get(lo..hi).map(View::full);
    let l = layers(p, &msgs, own_layer.or(whole.as_ref()));
    let blended = net
        .blend_all(l.into_iter().map(|v| v.map(View::reborrow)), Op::Over)
        .map(View::owned);
    drop(whole);
    let r = DenseRange {
        lo,
        hi,
        layers: blended.as_ref().map_or_else(Vec::new, |v| vec![Some(v)]),
    };
    write_dense(tile, &r, bg);
}

/// Write every other final piece into the dense `tile` (received ones from `got`; known
/// empty ones and pixels no piece covers as background `bg`).
pub(crate) fn rest_in_place(
    tile: &mut [[f32; 4]],
    ranges: &[((usize, usize), Held)],
    got: &[View<'_>],
    bg: [f32; 4],
) {
    for &((lo, hi), src) in ranges {
        let layers = match src {
            Held::Mine => continue,
            Held::Empty => Vec::new(),
            Held::Received(k) => vec![got.get(k)],
        };
        write_dense(tile, &DenseRange { lo, hi, layers }, bg);
    }
    let covered: Vec<(usize, usize)> = ranges.iter().map(|r| r.0).collect();
    fill_uncovered(tile, &covered, bg);
}

/// Any other tile: its colour bytes in `format` (and depths, in z mode) from the final
/// pieces (this rank's own blended first, if pending), background `bg` applied once under
/// every pixel. `input` (this rank's image for the tile, if kept) goes back to the pool.
#[allow(clippy::too_many_arguments)]
pub(crate) fn assembled(
    net: &mut Net<'_>,
    layout: &Layout,
    ranges: &[((usize, usize), Held)],
    got: &[View<'_>],
    own: Option<Piece<'static>>,
    input: Option<Image>,
    bg: [f32; 4],
    format: ColorFormat,
) -> (Vec<u8>, Option<Vec<f32>>) {
    let n = layout.pixels();
    let pending = own.as_ref().and_then(|pc| pc.pending.as_deref());
    let mine: Option<View<'_>> = match (&own, pending, own_range(ranges)) {
        (_, Some(p), Some((lo, hi))) => {
            let msgs = net.decode_again(&p.msgs, &p.recvs);
            let part = base_part(p, lo, hi);
            let whole = input.as_ref().and_then(|i| {
                bytemuck::try_cast_slice::<u8, [f32; 4]>(&i.color)
                    .ok()
                    .filter(|c| c.len() == n)
                    .map(|c| View::full(&c[lo..hi]))
            });
            let own_layer = if p.base.is_some() {
                part.get(1)
            } else {
                whole.as_ref()
            };
            let l = layers(p, &msgs, own_layer);
            net.blend_all(l.into_iter().map(|v| v.map(View::reborrow)), Op::Over)
                .map(View::owned)
        }
        (Some(pc), None, _) => Some(pc.img.reborrow()),
        _ => None,
    };
    // `mine` owns its pixels: the input's pages may carry the final tile.
    if let Some(i) = input {
        pool::give_bytes(i.color);
    }
    let segs: Vec<Segment<'_>> = ranges
        .iter()
        .map(|&((lo, hi), src)| Segment {
            lo,
            hi,
            img: match src {
                Held::Mine => mine.as_ref(),
                Held::Received(k) => got.get(k),
                Held::Empty => None,
            },
        })
        .collect();
    assemble(layout, &segs, bg, format, net.z)
}

#[cfg(test)]
mod tests {
    use crate::sparse::over;
    use crate::{composite, ColorFormat, Contribution, Image, Mode, Options, SingleImage};
    use crate::{MultiTile, TileSpec};
    use geom::Rect;

    /// Rank r's pixel i: every pixel active.
    fn px(r: usize, i: usize) -> [f32; 4] {
        let a = ((i * 5 + r * 3) % 7 + 1) as f32 / 10.0;
        [a * 0.5, a * 0.25, a * 0.125, a]
    }

    /// Every rank covers the tile with every pixel active (a dense tile, so the display rank,
    /// not the front rank, blends its last round into its own input), under a coloured
    /// background.
    #[test]
    fn dense_tiles_blended_in_place_equal_the_serial_blend() {
        let (w, h, p) = (40usize, 30usize, 4usize);
        let rect = Rect::new(0, 0, w as i64, h as i64);
        let bg = [0.0, 0.1, 0.2, 1.0];
        for single in [SingleImage::RadixK, SingleImage::Bswap] {
            let got = comm::threads::run_ok(p, |c| {
                let me = c.rank();
                let pixels: Vec<[f32; 4]> = (0..w * h).map(|i| px(me, i)).collect();
                let image = Image::from_rgba_f32(rect, ColorFormat::Rgba32F, &pixels, None)
                    .expect("an image");
                let opts = Options {
                    mode: Mode::Over {
                        order: (0..p).rev().collect(),
                    },
                    strategy: MultiTile::Sequential,
                    single,
                    background: bg,
                    ..Options::default()
                };
                let tiles = [TileSpec {
                    id: 0,
                    rect,
                    display_rank: 1,
                }];
                let mine = vec![Contribution { tile: 0, image }];
                let (out, _) = composite(c, &tiles, mine, &opts).expect("composited");
                out.first().map(|t| t.image.clone())
            });
            assert!(got.iter().enumerate().all(|(r, g)| (r == 1) == g.is_some()));
            let tile = got[1].clone().expect("rank 1 displays the tile");
            assert_eq!((tile.rect, tile.format), (rect, ColorFormat::Rgba32F));
            let colors = ColorFormat::Rgba32F.get_all(&tile.color);
            assert_eq!(colors.len(), w * h);
            for (i, c) in colors.iter().enumerate() {
                // Ranks in reverse order: rank 3 in front.
                let mut want = px(3, i);
                for r in (0..3).rev() {
                    want = over(want, px(r, i));
                }
                let want = over(want, bg);
                for k in 0..4 {
                    assert!(
                        (c[k] - want[k]).abs() <= 1e-6,
                        "{single:?} pixel {i}: {c:?} vs {want:?}"
                    );
                }
            }
        }
    }
}
