//! Rasterization into one band of a tile (a run of whole rows, owned by one task): the volume's
//! exact ray segments composited front to back, after the opaque pass has set where each ray
//! stops.

use super::frame::{FrameGeom, Proj};
use super::table::{ceil_i, floor_i, PreTable};
use super::tet::TetRaster;

/// Accumulated opacity beyond which a pixel takes no more fragments (early ray termination; the
/// skipped light is at most 1 − SATURATED of the pixel).
pub const SATURATED: f32 = 0.999;

/// Widening of a row's silhouette span (grid units), against rounding.
const SPAN_EPS: f32 = 1e-3;

/// The buffers of one band: rows `y0..y0 + h` and columns `x0..x0 + w` of the sample grid.
#[derive(Debug)]
pub struct Band {
    pub x0: i32,
    pub y0: i32,
    pub w: usize,
    pub h: usize,
    /// Premultiplied volume colour and opacity, front to back.
    pub color: Vec<[f32; 4]>,
    /// Where rays stop, in h: the far plane or the nearest opaque surface.
    pub stop: Vec<f32>,
    /// Colour of the opaque surface at `stop` (alpha 1), or None-marker alpha 0.
    pub surface: Vec<[f32; 4]>,
    /// Ray length per unit view depth (perspective), per sample.
    pub ray_len: Vec<f32>,
    /// Volume fragments (ray segments) composited so far.
    pub fragments: u64,
}

impl Band {
    pub fn new(fg: &FrameGeom, x0: i32, y0: i32, w: usize, h: usize) -> Band {
        let n = w * h;
        let mut ray_len = Vec::with_capacity(n);
        for j in 0..h {
            for i in 0..w {
                ray_len.push(fg.ray_len((x0 + i as i32) as f32, (y0 + j as i32) as f32));
            }
        }
        Band {
            x0,
            y0,
            w,
            h,
            color: vec![[0.0; 4]; n],
            stop: vec![fg.h_of_w(fg.far); n],
            surface: vec![[0.0; 4]; n],
            ray_len,
            fragments: 0,
        }
    }

    /// Rows of the band that `[y0, y1]` (inclusive sample rows) covers, band-relative.
    #[inline]
    pub fn rows(&self, y0: i32, y1: i32) -> Option<(usize, usize)> {
        let a = y0.max(self.y0);
        let b = y1.min(self.y0 + self.h as i32 - 1);
        (a <= b).then(|| ((a - self.y0) as usize, (b - self.y0) as usize))
    }

    /// Columns of the band that `[x0, x1]` covers, band-relative.
    #[inline]
    pub fn cols(&self, x0: i32, x1: i32) -> Option<(usize, usize)> {
        let a = x0.max(self.x0);
        let b = x1.min(self.x0 + self.w as i32 - 1);
        (a <= b).then(|| ((a - self.x0) as usize, (b - self.x0) as usize))
    }
}

/// Composites one tet behind what the band holds.
pub fn raster_tet<P: Proj>(t: &TetRaster, band: &mut Band, tab: &PreTable, h_near: f32) {
    match t.n_entry {
        0 => raster_k::<P, 0>(t, band, tab, h_near),
        1 => raster_k::<P, 1>(t, band, tab, h_near),
        2 => raster_k::<P, 2>(t, band, tab, h_near),
        3 => raster_k::<P, 3>(t, band, tab, h_near),
        _ => raster_k::<P, 4>(t, band, tab, h_near),
    }
}

fn raster_k<P: Proj, const K: usize>(t: &TetRaster, band: &mut Band, tab: &PreTable, h_near: f32) {
    let Some([_, sy0, _, sy1]) = t.bounds.samples() else {
        return;
    };
    let Some((r0, r1)) = band.rows(sy0, sy1) else {
        return;
    };
    let sx: [f32; 4] = std::array::from_fn(|j| t.faces[j][1]);
    let mut count = 0u64;
    for r in r0..=r1 {
        let gy = (band.y0 + r as i32) as f32;
        let base: [f32; 4] = std::array::from_fn(|j| t.faces[j][0] + t.faces[j][2] * gy);
        // The silhouette on this row: every entry face's h above every exit face's h (each
        // pair an affine inequality in x), a superset of the samples the test below keeps.
        let (mut xl, mut xr) = (t.bounds.x0 - SPAN_EPS, t.bounds.x1 + SPAN_EPS);
        for i in 0..K {
            for j in K..4 {
                let d = sx[i] - sx[j];
                let c = base[i] - base[j];
                if d > 0.0 {
                    xl = xl.max(-c / d - SPAN_EPS);
                } else if d < 0.0 {
                    xr = xr.min(-c / d + SPAN_EPS);
                } else if c <= 0.0 {
                    xl = f32::INFINITY;
                }
            }
        }
        if xl.is_nan() || xr.is_nan() || xl > xr {
            continue;
        }
        let xs = ceil_i(xl.max(-1.0e9));
        let xe = floor_i(xr.min(1.0e9));
        let Some((c0, c1)) = band.cols(xs, xe) else {
            continue;
        };
        let (a, b) = (r * band.w + c0, r * band.w + c1 + 1);
        let ua = t.u0[0] + t.u0[2] * gy;
        let ub = t.u1[0] + t.u1[2] * gy;
        let x_start = (band.x0 + c0 as i32) as f32;
        let pixels = band.color[a..b]
            .iter_mut()
            .zip(&band.stop[a..b])
            .zip(&band.ray_len[a..b]);
        for (n, ((px, &stop), &len)) in pixels.enumerate() {
            if px[3] >= SATURATED {
                continue;
            }
            let gx = x_start + n as f32;
            let mut hf = h_near;
            for j in 0..K {
                hf = hf.min(base[j] + sx[j] * gx);
            }
            let mut hb = stop;
            for j in K..4 {
                hb = hb.max(base[j] + sx[j] * gx);
            }
            // Also false for NaN: no segment.
            if hf.partial_cmp(&hb) != Some(std::cmp::Ordering::Greater) {
                continue;
            }
            count += 1;
            let (wf, wb) = P::w2(hf, hb);
            let ell = (wb - wf) * len;
            let uu0 = ua + t.u0[1] * gx;
            let uu1 = ub + t.u1[1] * gx;
            let seg = tab.segment(uu0 + wf * uu1, uu0 + wb * uu1, ell);
            let tr = 1.0 - px[3];
            *px = [
                px[0] + tr * seg.color[0],
                px[1] + tr * seg.color[1],
                px[2] + tr * seg.color[2],
                px[3] + tr * seg.alpha,
            ];
        }
    }
    band.fragments += count;
}
