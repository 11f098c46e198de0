//! From `cpu-ray`'s sample grid to tiles: the grid rectangle a tile needs at a resolution
//! scale, bilinear reconstruction of premultiplied colour (depth from the nearest sample) when
//! the scale is below 1, and the footprint of the pixels drawn.

use super::frame::GridPixels;
use crate::backend::TileImage;
use geom::Rect;

/// A rectangle of the sample grid: columns x0..x0+w, rows y0..y0+h.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SampleRect {
    pub x0: i32,
    pub y0: i32,
    pub w: usize,
    pub h: usize,
}

/// The samples whose bilinear reconstruction covers the pixels of `tile` at `scale` (the
/// grid is shared by all tiles, so tiles stitch).
pub fn samples_for(tile: &Rect, scale: f64) -> SampleRect {
    // Pixel p's centre lies at sample coordinate (p + ½)·scale − ½.
    let at = |p: f64| (p + 0.5) * scale - 0.5;
    let (x0, y0) = (at(tile.x as f64).floor(), at(tile.y as f64).floor());
    let x1 = at((tile.x + tile.w - 1) as f64).ceil();
    let y1 = at((tile.y + tile.h - 1) as f64).ceil();
    if tile.w <= 0 || tile.h <= 0 {
        return SampleRect {
            x0: x0 as i32,
            y0: y0 as i32,
            w: 0,
            h: 0,
        };
    }
    SampleRect {
        x0: x0 as i32,
        y0: y0 as i32,
        w: (x1 - x0) as usize + 1,
        h: (y1 - y0) as usize + 1,
    }
}

/// One axis of the reconstruction: for each pixel the two samples (relative to the grid
/// rectangle) and the weight of the second.
fn weights(
    first_pixel: i64,
    pixels: usize,
    origin: i32,
    n: usize,
    scale: f64,
) -> Vec<(usize, usize, f32)> {
    (0..pixels)
        .map(|i| {
            let g = (first_pixel as f64 + i as f64 + 0.5) * scale - 0.5 - f64::from(origin);
            let last = n.saturating_sub(1) as f64;
            let a = g.floor().clamp(0.0, last);
            let f = (g - a).clamp(0.0, 1.0);
            let a = a as usize;
            (a, (a + 1).min(n.saturating_sub(1)), f as f32)
        })
        .collect()
}

/// The tile image from the samples `rect` (`px`) rendered at `scale`.
pub fn tile_image(tile: Rect, rect: SampleRect, px: GridPixels, scale: f64) -> TileImage {
    let (w, h) = (tile.w.max(0) as usize, tile.h.max(0) as usize);
    let GridPixels {
        color,
        depth,
        drawn,
    } = px;
    // The pixels that may hold something: at full scale the drawn samples, else all.
    let window = match (scale == 1.0, drawn) {
        (_, None) => None,
        (true, Some(d)) => Some(d),
        (false, Some(_)) => Some(SampleRect {
            x0: tile.x as i32,
            y0: tile.y as i32,
            w,
            h,
        }),
    };
    let (color, depth) = if scale == 1.0 || rect.w == 0 || rect.h == 0 {
        (color, depth)
    } else {
        let xs = weights(tile.x, w, rect.x0, rect.w, scale);
        let ys = weights(tile.y, h, rect.y0, rect.h, scale);
        let mut c = Vec::with_capacity(w * h);
        let mut d = Vec::with_capacity(w * h);
        for &(ya, yb, fy) in &ys {
            let (ra, rb) = (ya * rect.w, yb * rect.w);
            let near_row = if fy < 0.5 { ra } else { rb };
            for &(xa, xb, fx) in &xs {
                let mix = |p: [f32; 4], q: [f32; 4], f: f32| -> [f32; 4] {
                    std::array::from_fn(|k| p[k] + (q[k] - p[k]) * f)
                };
                let top = mix(color[ra + xa], color[ra + xb], fx);
                let bottom = mix(color[rb + xa], color[rb + xb], fx);
                c.push(mix(top, bottom, fy));
                d.push(depth[near_row + if fx < 0.5 { xa } else { xb }]);
            }
        }
        (c, d)
    };
    let footprint = window.and_then(|win| footprint_of(tile, w, win, &color, &depth));
    TileImage {
        rect: tile,
        color,
        depth,
        footprint,
    }
}

/// The bounding rectangle of the pixels with colour, opacity or a depth in front of the far
/// plane, among those of the window `win` (pixel coordinates; the tile's pixels outside it are
/// empty).
fn footprint_of(
    tile: Rect,
    w: usize,
    win: SampleRect,
    color: &[[f32; 4]],
    depth: &[f32],
) -> Option<Rect> {
    let h = color.len() / w.max(1);
    let cols = (win.x0 as i64 - tile.x).max(0) as usize
        ..((win.x0 as i64 + win.w as i64 - tile.x).max(0) as usize).min(w);
    let rows = (win.y0 as i64 - tile.y).max(0) as usize
        ..((win.y0 as i64 + win.h as i64 - tile.y).max(0) as usize).min(h);
    let mut b: Option<[usize; 4]> = None;
    for j in rows {
        for i in cols.clone() {
            let k = j * w + i;
            if color[k] == [0.0; 4] && depth[k] >= 1.0 {
                continue;
            }
            b = Some(match b {
                None => [i, j, i, j],
                Some([x0, y0, x1, _]) => [x0.min(i), y0, x1.max(i), j],
            });
        }
    }
    b.map(|[x0, y0, x1, y1]| {
        Rect::new(
            tile.x + x0 as i64,
            tile.y + y0 as i64,
            (x1 - x0 + 1) as i64,
            (y1 - y0 + 1) as i64,
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn half_scale_needs_the_samples_around_the_tile() {
        // Pixels 10..20 at ½: centres at samples 4.75..9.25.
        let r = samples_for(&Rect::new(10, 0, 10, 4), 0.5);
        assert_eq!((r.x0, r.w, r.y0, r.h), (4, 7, -1, 4));
        let full = samples_for(&Rect::new(3, 5, 7, 2), 1.0);
        assert_eq!(
            full,
            SampleRect {
                x0: 3,
                y0: 5,
                w: 7,
                h: 2
            }
        );
    }

    #[test]
    fn footprint_and_upsampling() {
        // A 4×4 tile at ½ scale reads samples −1..=2 in both axes; one lit sample at (1, 1).
        let rect = samples_for(&Rect::new(0, 0, 4, 4), 0.5);
        assert_eq!((rect.x0, rect.y0, rect.w, rect.h), (-1, -1, 4, 4));
        let mut color = vec![[0.0; 4]; 16];
        color[2 * 4 + 2] = [1.0; 4];
        let px = GridPixels {
            color,
            depth: vec![1.0; 16],
            drawn: Some(rect),
        };
        let img = tile_image(Rect::new(0, 0, 4, 4), rect, px, 0.5);
        // Pixel centres 0, 1, 2, 3 sit at samples −0.25, 0.25, 0.75, 1.25: the lit sample
        // weighs 0, 0.25, 0.75, 0.75 per axis.
        let at = |i: usize, j: usize| img.color[j * 4 + i][0];
        assert_eq!(at(0, 0), 0.0);
        assert!((at(1, 1) - 0.0625).abs() < 1e-6);
        assert!((at(2, 2) - 0.5625).abs() < 1e-6);
        assert!((at(3, 3) - 0.5625).abs() < 1e-6);
        assert!((at(3, 1) - 0.1875).abs() < 1e-6);
        assert_eq!(img.footprint, Some(Rect::new(1, 1, 3, 3)));
    }
}
