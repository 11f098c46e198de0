//! The serial reference: one rank blends every image of a tile in order (dense, f32), then
//! the background, then the output format. Tests compare every strategy with it.

use crate::image::{ColorFormat, Image};
use crate::sparse::{over, z_front_wins};
use crate::FAR_DEPTH;
use geom::Rect;

/// Blend `images` (front to back in over mode; any order in z mode) into the tile `rect`.
pub fn reference_tile(
    rect: Rect,
    images: &[&Image],
    z: bool,
    background: [f32; 4],
    format: ColorFormat,
) -> Image {
    let (w, n) = (rect.w as usize, rect.area().max(0) as usize);
    let mut color = vec![[0.0f32; 4]; n];
    let mut depth = vec![FAR_DEPTH; n];
    for img in images {
        let Some(r) = img.rect.intersect(&rect) else {
            continue;
        };
        let iw = img.rect.w as usize;
        for y in 0..r.h as usize {
            for x in 0..r.w as usize {
                let (ix, iy) = (
                    (r.x - img.rect.x) as usize + x,
                    (r.y - img.rect.y) as usize + y,
                );
                let i = iy * iw + ix;
                let at = ((r.y - rect.y) as usize + y) * w + (r.x - rect.x) as usize + x;
                let c = img.pixel(i);
                if z {
                    let d = img.depth.as_ref().map_or(FAR_DEPTH, |d| d[i]);
                    if d < FAR_DEPTH
                        && (depth[at] >= FAR_DEPTH || z_front_wins(d, c, depth[at], color[at]))
                    {
                        color[at] = c;
                        depth[at] = d;
                    }
                } else if c[3] > 0.0 {
                    color[at] = over(color[at], c);
                }
            }
        }
    }
    color.iter_mut().for_each(|c| *c = over(*c, background));
    // The buffers match the rect by construction.
    Image {
        rect,
        format,
        color: {
            let mut b = Vec::new();
            format.put_all(&color, &mut b);
            b
        },
        depth: z.then_some(depth),
    }
}

/// Largest channel difference between two images of the same rect (`None` if shapes differ).
pub fn max_difference(a: &Image, b: &Image) -> Option<f32> {
    if a.rect != b.rect || a.pixel_count() != b.pixel_count() {
        return None;
    }
    let (pa, pb) = (a.to_rgba_f32(), b.to_rgba_f32());
    Some(
        pa.iter()
            .zip(&pb)
            .flat_map(|(x, y)| x.iter().zip(y).map(|(u, v)| (u - v).abs()))
            .fold(0.0, f32::max),
    )
}

/// The per-format tolerance of the acceptance tests (values are in 0–1, so relative 1e-5 for
/// RGBA32F is absolute 1e-5 here).
pub fn tolerance(format: ColorFormat) -> f32 {
    match format {
        ColorFormat::Rgba32F => 1e-5,
        ColorFormat::Rgba16F => 2e-3,
        ColorFormat::Rgba8 => 4.0 / 255.0 + 1e-6,
    }
}
