//! From sample-grid images to tiles: bilinear upsampling of premultiplied colour (nearest
//! depth) for reduced resolution, and the footprint (bounding rectangle of touched pixels).

use super::pipeline::GridImage;
use crate::backend::TileImage;
use geom::Rect;

/// The tile image of `tile` from `img`, the grid image [`super::grid_rect`] asked for.
pub fn to_tile(tile: Rect, img: GridImage, scale: f64) -> TileImage {
    let (w, h) = (tile.w.max(0) as usize, tile.h.max(0) as usize);
    let (color, depth) = if scale == 1.0 {
        (img.color, img.depth)
    } else {
        upsample(tile, &img, scale)
    };
    let footprint = footprint(tile, w, h, &color, &depth);
    TileImage {
        rect: tile,
        color,
        depth,
        footprint,
    }
}

fn upsample(tile: Rect, img: &GridImage, scale: f64) -> (Vec<[f32; 4]>, Vec<f32>) {
    let (w, h) = (tile.w.max(0) as usize, tile.h.max(0) as usize);
    let r = img.rect;
    let mut color = Vec::with_capacity(w * h);
    let mut depth = Vec::with_capacity(w * h);
    if r.w == 0 || r.h == 0 {
        return (vec![[0.0; 4]; w * h], vec![1.0; w * h]);
    }
    // Sample coordinate of a pixel centre, split into a clamped index and a fraction.
    let axis = |p: i64, origin: i32, n: usize| {
        let g = (p as f64 + 0.5) * scale - 0.5 - origin as f64;
        let i = g.floor().clamp(0.0, (n - 1) as f64);
        let f = (g - i).clamp(0.0, 1.0) as f32;
        let i = i as usize;
        (i, (i + 1).min(n - 1), f)
    };
    let cols: Vec<(usize, usize, f32)> =
        (0..w).map(|i| axis(tile.x + i as i64, r.x0, r.w)).collect();
    for j in 0..h {
        let (y0, y1, fy) = axis(tile.y + j as i64, r.y0, r.h);
        for &(x0, x1, fx) in &cols {
            let at = |x: usize, y: usize| img.color[y * r.w + x];
            let (a, b, c, d) = (at(x0, y0), at(x1, y0), at(x0, y1), at(x1, y1));
            color.push(std::array::from_fn(|k| {
                let top = a[k] + (b[k] - a[k]) * fx;
                let bot = c[k] + (d[k] - c[k]) * fx;
                top + (bot - top) * fy
            }));
            let nx = if fx < 0.5 { x0 } else { x1 };
            let ny = if fy < 0.5 { y0 } else { y1 };
            depth.push(img.depth[ny * r.w + nx]);
        }
    }
    (color, depth)
}

/// The bounding rectangle (wall coordinates) of pixels with some colour, opacity or depth.
fn footprint(tile: Rect, w: usize, h: usize, color: &[[f32; 4]], depth: &[f32]) -> Option<Rect> {
    let (mut x0, mut y0, mut x1, mut y1) = (usize::MAX, usize::MAX, 0, 0);
    for j in 0..h {
        let row = &color[j * w..(j + 1) * w];
        let drow = &depth[j * w..(j + 1) * w];
        let touched = |i: &usize| row[*i] != [0.0; 4] || drow[*i] < 1.0;
        if let Some(a) = (0..w).find(touched) {
            let b = (0..w).rev().find(touched).unwrap_or(a);
            x0 = x0.min(a);
            x1 = x1.max(b);
            y0 = y0.min(j);
            y1 = j;
        }
    }
    (x0 <= x1 && y0 <= y1).then(|| {
        Rect::new(
            tile.x + x0 as i64,
            tile.y + y0 as i64,
            (x1 - x0 + 1) as i64,
            (y1 - y0 + 1) as i64,
        )
    })
}
