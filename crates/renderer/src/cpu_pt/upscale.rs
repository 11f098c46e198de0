//! From bands to tile images: a band's rows composited over the opaque surface and written
//! straight into the image (empty where nothing was drawn), bilinear upsampling of
//! premultiplied colour (nearest depth) for reduced resolution, and the footprint (bounding
//! rectangle of the pixels with some colour, opacity or depth < 1), gathered while the pixels
//! are written rather than by a second scan.

use super::frame::FrameGeom;
use super::pipeline::{union, GBox, GridImage, Work, NO_BOX};
use super::raster::Band;
use crate::backend::TileImage;
use geom::Rect;
use rayon::prelude::*;
use std::mem::MaybeUninit;

/// An empty pixel: no colour, no opacity.
const EMPTY: [f32; 4] = [0.0; 4];

/// Whether a pixel counts for the footprint.
#[inline(always)]
fn touched(c: &[f32; 4], d: f32) -> bool {
    *c != EMPTY || d < 1.0
}

/// `buf` emptied with room for `n` items: its first `n` (uninitialized) slots, to be written
/// before `set_len(n)`.
pub(super) fn uninit<T>(buf: &mut Vec<T>, n: usize) -> &mut [MaybeUninit<T>] {
    buf.clear();
    buf.reserve(n);
    &mut buf.spare_capacity_mut()[..n]
}

/// Writes empty pixels (alpha 0, depth 1).
pub(super) fn fill_empty(color: &mut [MaybeUninit<[f32; 4]>], depth: &mut [MaybeUninit<f32>]) {
    for c in color {
        c.write(EMPTY);
    }
    for d in depth {
        d.write(1.0);
    }
}

/// Writes the band's rows (`color` and `depth`: `band.w × band.h` pixels): inside
/// `work.rect` (a box of the band holding every sample its items drew on) the volume
/// composited over the opaque surface, with the surface's window depth (the volume or the
/// surface taken as empty where the band has none: their buffers are stale there); elsewhere
/// empty pixels. Returns the grid box of the touched pixels written.
pub(super) fn finish_band(
    band: &Band,
    work: &Work,
    fg: &FrameGeom,
    color: &mut [MaybeUninit<[f32; 4]>],
    depth: &mut [MaybeUninit<f32>],
) -> Option<GBox> {
    let w = band.w;
    let x1 = band.x0 + w as i32 - 1;
    let r = work.rect;
    let (c0, c1) = (r[0].max(band.x0), r[2].min(x1));
    let mut fp = NO_BOX;
    let rows = color.chunks_mut(w.max(1)).zip(depth.chunks_mut(w.max(1)));
    for (j, (crow, drow)) in rows.enumerate() {
        let gy = band.y0 + j as i32;
        if gy < r[1] || gy > r[3] || c0 > c1 || crow.len() < w || drow.len() < w {
            fill_empty(crow, drow);
            continue;
        }
        let (a, b) = ((c0 - band.x0) as usize, (c1 - band.x0) as usize + 1);
        let (cl, rest) = crow.split_at_mut(a);
        let (cm, cr) = rest.split_at_mut(b - a);
        let (dl, rest) = drow.split_at_mut(a);
        let (dm, dr) = rest.split_at_mut(b - a);
        fill_empty(cl, dl);
        fill_empty(cr, dr);
        let k = j * w;
        let (k0, k1) = (k + a, k + b);
        let [pr, pg, pb, pa] = band.rgba.each_ref().map(|p| &p[k0..k1]);
        let (surface, stop) = (&band.surface[k0..k1], &band.stop[k0..k1]);
        let (mut first, mut last) = (None, 0);
        for (i, (c, d)) in cm.iter_mut().zip(dm).enumerate() {
            let v = if work.volume {
                [pr[i], pg[i], pb[i], pa[i]]
            } else {
                EMPTY
            };
            let s = if work.opaque { surface[i] } else { EMPTY };
            let t = 1.0 - v[3];
            let px = [
                v[0] + t * s[0],
                v[1] + t * s[1],
                v[2] + t * s[2],
                v[3] + t * s[3],
            ];
            let dep = if s[3] > 0.0 {
                fg.window_depth((c0 + i as i32) as f32, gy as f32, stop[i])
            } else {
                1.0
            };
            if touched(&px, dep) {
                first.get_or_insert(i);
                last = i;
            }
            c.write(px);
            d.write(dep);
        }
        if let Some(f) = first {
            fp = union(fp, [c0 + f as i32, gy, c0 + last as i32, gy]);
        }
    }
    (fp[0] <= fp[2]).then_some(fp)
}

/// The tile image of `tile` from the grid image [`super::grid_rect`] made for it at scale 1
/// (the same pixels): its buffers and footprint move over.
pub fn direct(tile: Rect, img: GridImage) -> TileImage {
    TileImage {
        rect: tile,
        color: img.color,
        depth: img.depth,
        footprint: img.footprint.map(|b| {
            let (x0, y0) = (i64::from(b[0]), i64::from(b[1]));
            Rect::new(x0, y0, i64::from(b[2]) - x0 + 1, i64::from(b[3]) - y0 + 1)
        }),
    }
}

/// Rows of the tile image per parallel task of the upsampling.
const UPSAMPLE_ROWS: usize = 16;

/// The tile image of `tile` from the grid image [`super::grid_rect`] made for it at `scale`
/// (< 1), upsampled bilinearly. Pixels whose samples all lie outside the grid image's
/// footprint are empty, and written so without interpolating.
pub fn upsampled(tile: Rect, img: &GridImage, scale: f64) -> TileImage {
    let (w, h) = (tile.w.max(0) as usize, tile.h.max(0) as usize);
    let n = w * h;
    let r = img.rect;
    let (mut color, mut depth) = (Vec::new(), Vec::new());
    // The footprint relative to the grid image (None: nothing to interpolate).
    let fp: Option<[i64; 4]> = img
        .footprint
        .filter(|_| r.w > 0 && r.h > 0)
        .filter(|_| img.color.len() >= r.w * r.h && img.depth.len() >= r.w * r.h)
        .map(|b| {
            let (x0, y0) = (i64::from(r.x0), i64::from(r.y0));
            let [a, b, c, d] = b.map(i64::from);
            [a - x0, b - y0, c - x0, d - y0]
        });
    // Sample coordinate of a pixel centre, split into a clamped index and a fraction.
    let axis = |p: i64, origin: i32, n: usize| {
        let g = (p as f64 + 0.5) * scale - 0.5 - origin as f64;
        let i = g.floor().clamp(0.0, (n - 1) as f64);
        let f = (g - i).clamp(0.0, 1.0) as f32;
        let i = i as usize;
        (i, (i + 1).min(n - 1), f)
    };
    let cols: Vec<(usize, usize, f32)> = match fp {
        Some(_) => (0..w).map(|i| axis(tile.x + i as i64, r.x0, r.w)).collect(),
        None => Vec::new(),
    };
    let out = uninit(&mut color, n)
        .par_chunks_mut(UPSAMPLE_ROWS * w.max(1))
        .zip(uninit(&mut depth, n).par_chunks_mut(UPSAMPLE_ROWS * w.max(1)))
        .enumerate()
        .map(|(block, (cb, db))| {
            let mut fpo = NO_BOX;
            let rows = cb.chunks_mut(w.max(1)).zip(db.chunks_mut(w.max(1)));
            for (jj, (crow, drow)) in rows.enumerate() {
                let j = block * UPSAMPLE_ROWS + jj;
                let Some(f) = fp else {
                    fill_empty(crow, drow);
                    continue;
                };
                let (y0, y1, fy) = axis(tile.y + j as i64, r.y0, r.h);
                let out_y = |y: usize| (y as i64) < f[1] || (y as i64) > f[3];
                if out_y(y0) && out_y(y1) {
                    fill_empty(crow, drow);
                    continue;
                }
                let (mut first, mut last) = (None, 0);
                let pixels = crow.iter_mut().zip(drow).zip(&cols);
                for (i, ((c, d), &(x0, x1, fx))) in pixels.enumerate() {
                    let out_x = |x: usize| (x as i64) < f[0] || (x as i64) > f[2];
                    if out_x(x0) && out_x(x1) {
                        c.write(EMPTY);
                        d.write(1.0);
                        continue;
                    }
                    let at = |x: usize, y: usize| img.color[y * r.w + x];
                    let (a, b, cc, dd) = (at(x0, y0), at(x1, y0), at(x0, y1), at(x1, y1));
                    let px = std::array::from_fn(|k| {
                        let top = a[k] + (b[k] - a[k]) * fx;
                        let bot = cc[k] + (dd[k] - cc[k]) * fx;
                        top + (bot - top) * fy
                    });
                    let nx = if fx < 0.5 { x0 } else { x1 };
                    let ny = if fy < 0.5 { y0 } else { y1 };
                    let dep = img.depth[ny * r.w + nx];
                    if touched(&px, dep) {
                        first.get_or_insert(i);
                        last = i;
                    }
                    c.write(px);
                    d.write(dep);
                }
                if let Some(a) = first {
                    fpo = union(fpo, [a as i32, j as i32, last as i32, j as i32]);
                }
            }
            fpo
        })
        .reduce(|| NO_BOX, union);
    // SAFETY: the chunks of the first n slots of both buffers cover them all, and every row
    // of every chunk was written above, pixel by pixel or by `fill_empty`.
    unsafe {
        color.set_len(n);
        depth.set_len(n);
    }
    let footprint = (out[0] <= out[2]).then(|| {
        let (x0, y0) = (i64::from(out[0]), i64::from(out[1]));
        Rect::new(
            tile.x + x0,
            tile.y + y0,
            i64::from(out[2]) - x0 + 1,
            i64::from(out[3]) - y0 + 1,
        )
    });
    TileImage {
        rect: tile,
        color,
        depth,
        footprint,
    }
}

/// The box (columns, rows from 0) of the touched pixels of a `w`-wide image, by a scan of
/// every pixel.
#[cfg(test)]
fn scan(w: usize, color: &[[f32; 4]], depth: &[f32]) -> Option<[i64; 4]> {
    let mut fp = [i64::MAX, i64::MAX, i64::MIN, i64::MIN];
    for (k, (c, &d)) in color.iter().zip(depth).enumerate() {
        if touched(c, d) {
            let (x, y) = ((k % w.max(1)) as i64, (k / w.max(1)) as i64);
            fp = [fp[0].min(x), fp[1].min(y), fp[2].max(x), fp[3].max(y)];
        }
    }
    (fp[0] <= fp[2]).then_some(fp)
}

/// The footprint of a grid image by a scan of every sample (what the pipeline computed before
/// it gathered it while writing).
#[cfg(test)]
pub(super) fn scan_footprint(img: &GridImage) -> Option<GBox> {
    let (x0, y0) = (i64::from(img.rect.x0), i64::from(img.rect.y0));
    scan(img.rect.w, &img.color, &img.depth)
        .map(|b| [b[0] + x0, b[1] + y0, b[2] + x0, b[3] + y0].map(|v| v as i32))
}

/// The footprint of a tile image by a scan of every pixel.
#[cfg(test)]
pub(super) fn scan_tile(t: &TileImage) -> Option<Rect> {
    scan(t.rect.w.max(0) as usize, &t.color, &t.depth).map(|b| {
        Rect::new(
            t.rect.x + b[0],
            t.rect.y + b[1],
            b[2] - b[0] + 1,
            b[3] - b[1] + 1,
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cpu_pt::pipeline::GridRect;

    /// A grid image of `rect` that is empty but for the samples `set` (colour and depth from
    /// their position).
    fn sparse(rect: GridRect, set: &[(usize, usize)]) -> GridImage {
        let n = rect.w * rect.h;
        let mut img = GridImage {
            rect,
            color: vec![EMPTY; n],
            depth: vec![1.0; n],
            footprint: None,
        };
        for &(i, j) in set {
            let k = j * rect.w + i;
            img.color[k] = [0.1 * i as f32, 0.05 * j as f32, 0.3, 0.5];
            img.depth[k] = 0.25 + 0.01 * (i + j) as f32;
        }
        img.footprint = scan_footprint(&img);
        img
    }

    fn bits(t: &TileImage) -> (Vec<u32>, Vec<u32>) {
        let c = t.color.iter().flat_map(|p| p.map(f32::to_bits)).collect();
        (c, t.depth.iter().map(|d| d.to_bits()).collect())
    }

    /// Upsampling only around the grid footprint equals upsampling every pixel, bit for bit,
    /// and its footprint is that of a scan of the tile image.
    #[test]
    fn footprint_limited_upsampling_equals_the_full_one() {
        type Case = (f64, Rect, &'static [(usize, usize)]);
        let cases: [Case; 4] = [
            (0.5, Rect::new(10, 6, 37, 23), &[(3, 2), (4, 2), (7, 9)]),
            (0.25, Rect::new(0, 0, 40, 33), &[(0, 0)]),
            (0.3, Rect::new(5, 3, 50, 31), &[(0, 4), (17, 0), (16, 10)]),
            (0.5, Rect::new(2, 2, 20, 20), &[]),
        ];
        for (scale, tile, set) in cases {
            let r = super::super::grid_rect(&tile, scale);
            let (w, h) = (r.w, r.h);
            let set: Vec<(usize, usize)> = set.iter().map(|&(i, j)| (i % w, j % h)).collect();
            let img = sparse(r, &set);
            let got = upsampled(tile, &img, scale);
            let mut all = img.clone();
            all.footprint = r.samples();
            let want = upsampled(tile, &all, scale);
            assert!(bits(&got) == bits(&want), "scale {scale} tile {tile:?}");
            let scan = scan_tile(&got);
            assert_eq!(got.footprint, scan, "scale {scale} tile {tile:?}");
            assert_eq!(want.footprint, scan, "scale {scale} tile {tile:?}");
            assert_eq!(
                scan.is_none(),
                set.is_empty(),
                "scale {scale} tile {tile:?}"
            );
        }
    }
}
