//! Rasterization into one band of a tile (a run of whole rows, owned by one task): the volume's
//! exact ray segments composited front to back, after the opaque pass has set where each ray
//! stops.
//!
//! Per tet and row, the silhouette span comes from the entry/exit pairs set up once per tet
//! ([`TetRaster::pairs`], no division per row); the samples of the span then run through the
//! per-pixel body: the exact segment, its pre-integrated colour and the blend, either eight
//! samples at a time, up to two runs of a row ([`Chunk`]) per 8-lane vector ([`super::simd`],
//! AVX2, bit-for-bit the scalar result), or one sample at a time.
//! The trivial and skipped bodies exist to measure the raw setup and fill rates.

use super::frame::Proj;
use super::table::{ceil_i, floor_i, PreTable};
use super::tet::TetRaster;

/// Accumulated opacity beyond which a pixel takes no more fragments (early ray termination; the
/// skipped light is at most 1 − SATURATED of the pixel).
pub const SATURATED: f32 = 0.999;

/// Widening of a row's silhouette span (grid units), against rounding.
pub(super) const SPAN_EPS: f32 = 1e-3;

/// What the per-pixel loop does.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum PixelBody {
    /// The real body: exact segment, pre-integrated colour, front-to-back blend.
    #[default]
    Full,
    /// Raw fill rate: every unsaturated sample of each row span takes a constant fragment.
    Trivial,
    /// Raw setup rate: spans are computed, no sample is touched.
    Skip,
}

/// How the band's tets are rasterized.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RasterMode {
    pub body: PixelBody,
    /// Use the SIMD pixel loop where the CPU has it (AVX2).
    pub simd: bool,
}

impl Default for RasterMode {
    fn default() -> Self {
        RasterMode {
            body: PixelBody::Full,
            simd: true,
        }
    }
}

/// The buffers of one band: rows `y0..y0 + h` and columns `x0..x0 + w` of the sample grid
/// (empty by default).
#[derive(Debug, Default)]
pub struct Band {
    pub x0: i32,
    pub y0: i32,
    pub w: usize,
    pub h: usize,
    /// Premultiplied volume colour and opacity, front to back, one plane per channel (r, g, b,
    /// α), so the pixel loop loads eight samples of a channel at once.
    pub rgba: [Vec<f32>; 4],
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
    pub fn new(fg: &super::frame::FrameGeom, x0: i32, y0: i32, w: usize, h: usize) -> Band {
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
            rgba: std::array::from_fn(|_| vec![0.0; n]),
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

/// One row span of one tet: the samples `a..b` of the band (row-major indices), the faces' h
/// on the row as `base + sx·gx`, the scalar coefficients on the row.
#[derive(Clone, Copy, Debug)]
pub struct Row {
    pub a: usize,
    pub b: usize,
    /// Grid x of sample `a`.
    pub x_start: f32,
    pub base: [f32; 4],
    pub sx: [f32; 4],
    /// u along the ray = (ua + u0x·gx) + w·(ub + u1x·gx).
    pub ua: f32,
    pub ub: f32,
    pub u0x: f32,
    pub u1x: f32,
}

/// Composites one tet behind what the band holds.
pub fn raster_tet<P: Proj>(
    t: &TetRaster,
    band: &mut Band,
    tab: &PreTable,
    h_near: f32,
    mode: RasterMode,
) {
    match t.n_entry {
        0 => raster_k::<P, 0>(t, band, tab, h_near, mode),
        1 => raster_k::<P, 1>(t, band, tab, h_near, mode),
        2 => raster_k::<P, 2>(t, band, tab, h_near, mode),
        3 => raster_k::<P, 3>(t, band, tab, h_near, mode),
        _ => raster_k::<P, 4>(t, band, tab, h_near, mode),
    }
}

/// The span of the tet's silhouette on row `gy` (inclusive grid columns, unclipped), or None
/// when it holds no sample.
#[inline(always)]
pub(super) fn row_span(t: &TetRaster, gy: f32) -> Option<(i32, i32)> {
    // Every entry face's h above every exit face's h: each pair an affine inequality in x whose
    // bound is affine in y, a superset of the samples the pixel test keeps.
    let (mut xl, mut xr) = (t.bounds.x0 - SPAN_EPS, t.bounds.x1 + SPAN_EPS);
    for p in &t.pairs[..t.n_pairs] {
        let c = p.c0 + p.cy * gy;
        if p.inv > 0.0 {
            xl = xl.max(-c * p.inv - SPAN_EPS);
        } else if p.inv < 0.0 {
            xr = xr.min(-c * p.inv + SPAN_EPS);
        } else if c <= 0.0 {
            return None;
        }
    }
    if xl.is_nan() || xr.is_nan() || xl > xr {
        return None;
    }
    let (xs, xe) = (ceil_i(xl.max(-1.0e9)), floor_i(xr.min(1.0e9)));
    if xs > xe {
        return None;
    }
    clip_edges(t, gy, (xs, xe))
}

/// `span` of row `gy` cut exactly by the tet's edge-on faces (which the pixel test does not
/// see, [`super::edge`]).
#[inline(always)]
pub(super) fn clip_edges(t: &TetRaster, gy: f32, span: (i32, i32)) -> Option<(i32, i32)> {
    let mut span = span;
    for e in &t.edges[..t.n_edges] {
        span = e.clip_row(gy, span.0, span.1)?;
    }
    Some(span)
}

/// At most eight consecutive samples of one row of a tet's span. The SIMD body packs up to
/// two chunks per 8-lane vector, cutting a row where the lanes run out, so that a tet's short
/// rows (about 4.8 samples on average at 800×800 for a million tets) fill the lanes.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Chunk {
    /// Band index (row-major) of the first sample.
    pub k: u32,
    /// Samples: 1..=8 (0 for the missing second chunk of a vector).
    pub n: u32,
    /// Grid x and y of the first sample.
    pub gx: f32,
    pub gy: f32,
}

impl Chunk {
    /// The chunk as a one-row span of `t` (the scalar body's input): the same coefficients,
    /// computed by the same operations, as the SIMD body's lanes.
    pub fn row(&self, t: &TetRaster) -> Row {
        let a = self.k as usize;
        Row::of(t, a, a + self.n as usize, self.gx, self.gy)
    }
}

impl Row {
    /// The samples `a..b` of grid row `gy` of `t`, the first at grid x `x_start`.
    #[inline(always)]
    pub fn of(t: &TetRaster, a: usize, b: usize, x_start: f32, gy: f32) -> Row {
        Row {
            a,
            b,
            x_start,
            base: std::array::from_fn(|j| t.faces[j][0] + t.faces[j][2] * gy),
            sx: std::array::from_fn(|j| t.faces[j][1]),
            ua: t.u0[0] + t.u0[2] * gy,
            ub: t.u1[0] + t.u1[2] * gy,
            u0x: t.u0[1],
            u1x: t.u1[1],
        }
    }
}

fn raster_k<P: Proj, const K: usize>(
    t: &TetRaster,
    band: &mut Band,
    tab: &PreTable,
    h_near: f32,
    mode: RasterMode,
) {
    let Some([_, sy0, _, sy1]) = t.bounds.samples() else {
        return;
    };
    let Some((r0, r1)) = band.rows(sy0, sy1) else {
        return;
    };
    #[cfg(target_arch = "x86_64")]
    if mode.body == PixelBody::Full && mode.simd && super::simd::available() {
        // SAFETY: the CPU has AVX2 (checked just above).
        band.fragments +=
            unsafe { super::simd::avx2::packed_tet::<P, K>(t, (r0, r1), band, tab, h_near) };
        return;
    }
    let mut count = 0u64;
    for r in r0..=r1 {
        let gy = (band.y0 + r as i32) as f32;
        let Some((xs, xe)) = row_span(t, gy) else {
            continue;
        };
        let Some((c0, c1)) = band.cols(xs, xe) else {
            continue;
        };
        let a = r * band.w;
        let row = Row::of(t, a + c0, a + c1 + 1, (band.x0 + c0 as i32) as f32, gy);
        count += match mode.body {
            PixelBody::Full => full_row::<P, K>(&row, band, tab, h_near),
            PixelBody::Trivial => trivial_row(&row, band),
            PixelBody::Skip => 0,
        };
    }
    band.fragments += count;
}

/// The real per-pixel body, one sample at a time; returns the fragments composited.
pub fn full_row<P: Proj, const K: usize>(
    row: &Row,
    band: &mut Band,
    tab: &PreTable,
    h_near: f32,
) -> u64 {
    let (a, b) = (row.a, row.b);
    let [pr, pg, pb, pa] = &mut band.rgba;
    let pixels = pr[a..b]
        .iter_mut()
        .zip(&mut pg[a..b])
        .zip(&mut pb[a..b])
        .zip(&mut pa[a..b])
        .zip(&band.stop[a..b])
        .zip(&band.ray_len[a..b]);
    let mut count = 0;
    for (n, (((((r, g), bl), al), &stop), &len)) in pixels.enumerate() {
        if *al >= SATURATED {
            continue;
        }
        let gx = row.x_start + n as f32;
        let mut hf = h_near;
        for j in 0..K {
            hf = hf.min(row.base[j] + row.sx[j] * gx);
        }
        let mut hb = stop;
        for j in K..4 {
            hb = hb.max(row.base[j] + row.sx[j] * gx);
        }
        // Also false for NaN: no segment.
        if hf.partial_cmp(&hb) != Some(std::cmp::Ordering::Greater) {
            continue;
        }
        count += 1;
        let (wf, wb) = P::w2(hf, hb);
        let ell = (wb - wf) * len;
        let uu0 = row.ua + row.u0x * gx;
        let uu1 = row.ub + row.u1x * gx;
        let seg = tab.segment(uu0 + wf * uu1, uu0 + wb * uu1, ell);
        let tr = 1.0 - *al;
        *r += tr * seg.color[0];
        *g += tr * seg.color[1];
        *bl += tr * seg.color[2];
        *al += tr * seg.alpha;
    }
    count
}

/// Opacity of the trivial body's constant fragment.
const TRIVIAL_ALPHA: f32 = 1.0 / 64.0;

/// The trivial body: a constant grey fragment on every unsaturated sample of the span.
fn trivial_row(row: &Row, band: &mut Band) -> u64 {
    let (a, b) = (row.a, row.b);
    let [pr, pg, pb, pa] = &mut band.rgba;
    let mut count = 0;
    for k in a..b {
        let live = pa[k] < SATURATED;
        let tr = if live { 1.0 - pa[k] } else { 0.0 };
        let c = tr * TRIVIAL_ALPHA;
        pr[k] += 0.5 * c;
        pg[k] += 0.5 * c;
        pb[k] += 0.5 * c;
        pa[k] += c;
        count += live as u64;
    }
    count
}
