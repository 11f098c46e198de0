//! One frame on the sample grid, for all tiles at once: transform the points, classify the
//! tets once and bin them into bands of rows; each band — one task, owning its pixels — sorts
//! its tets front to back, z-buffers the opaque triangles and lines and composites the tets.

use super::frame::{FrameGeom, Ortho, Persp, Proj};
use super::lines::{raster_line, view_point, ScreenLine};
use super::opaque::raster_triangle;
use super::raster::{raster_tet, Band, RasterMode};
use super::sort::{key_of, radix_sort};
use super::table::PreTable;
use super::tet::{clipped_bounds, TetRaster, Vert};
use crate::backend::{OpaqueMesh, RenderError, RenderTimings};
use geom::{DVec3, Vec3};
use rayon::prelude::*;
use std::time::Instant;

/// A rectangle of the sample grid: columns x0..x0+w, rows y0..y0+h.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct GridRect {
    pub x0: i32,
    pub y0: i32,
    pub w: usize,
    pub h: usize,
}

/// A rendered grid rectangle: premultiplied RGBA and window depth, row-major top-down.
#[derive(Clone, Debug)]
pub struct GridImage {
    pub rect: GridRect,
    pub color: Vec<[f32; 4]>,
    pub depth: Vec<f32>,
}

/// The volume of a frame.
#[derive(Clone, Copy, Debug)]
pub struct Volume<'a> {
    pub points: &'a [[f32; 3]],
    pub scalars: &'a [f32],
    pub tets: &'a [[u32; 4]],
    pub table: &'a PreTable,
    /// The scalar range the table spans.
    pub range: (f32, f32),
}

/// Everything one frame needs.
#[derive(Clone, Copy, Debug)]
pub struct FrameInput<'a> {
    pub volume: Option<Volume<'a>>,
    pub opaque: &'a OpaqueMesh,
    pub geom: FrameGeom,
    pub tiles: &'a [GridRect],
    /// Rows per band (the unit of parallel work).
    pub band_rows: usize,
    /// The per-pixel body and whether it may use SIMD.
    pub mode: RasterMode,
}

/// A band to render: its tile and rows.
#[derive(Clone, Copy, Debug)]
struct BinSpec {
    tile: usize,
    rect: GridRect,
}

fn bins_of(tiles: &[GridRect], band_rows: usize) -> (Vec<BinSpec>, Vec<usize>) {
    let rows = band_rows.max(1);
    let mut bins = Vec::new();
    let mut first = Vec::with_capacity(tiles.len() + 1);
    for (t, r) in tiles.iter().enumerate() {
        first.push(bins.len());
        let mut y = 0;
        while y < r.h {
            let h = rows.min(r.h - y);
            bins.push(BinSpec {
                tile: t,
                rect: GridRect {
                    x0: r.x0,
                    y0: r.y0 + y as i32,
                    w: r.w,
                    h,
                },
            });
            y += h;
        }
    }
    first.push(bins.len());
    (bins, first)
}

/// Pushes `item` into every bin its sample box `b` (inclusive) touches.
fn bin_box<T: Copy>(
    b: [i32; 4],
    tiles: &[GridRect],
    first: &[usize],
    rows: usize,
    item: T,
    out: &mut [Vec<T>],
) {
    for (t, r) in tiles.iter().enumerate() {
        let (tx1, ty1) = (r.x0 + r.w as i32 - 1, r.y0 + r.h as i32 - 1);
        if b[2] < r.x0 || b[0] > tx1 || b[3] < r.y0 || b[1] > ty1 {
            continue;
        }
        let a = (b[1].max(r.y0) - r.y0) as usize / rows;
        let z = (b[3].min(ty1) - r.y0) as usize / rows;
        for bin in &mut out[first[t] + a..=first[t] + z] {
            bin.push(item);
        }
    }
}

fn touches_any(b: [i32; 4], tiles: &[GridRect]) -> bool {
    tiles.iter().any(|r| {
        b[2] >= r.x0 && b[0] < r.x0 + r.w as i32 && b[3] >= r.y0 && b[1] < r.y0 + r.h as i32
    })
}

/// The transformed volume and its visible tets, binned.
struct Classified {
    verts: Vec<Vert>,
    /// Per chunk of tets, per bin: key << 32 | tet index, in mesh order (sorted per bin later:
    /// a band's tets are a slab of the mesh, so its vertices stay in cache while it renders).
    lists: Vec<Vec<Vec<u64>>>,
    drawn: u64,
}

/// Where the bins are: tiles, the first bin of each tile, rows per band, bin count.
#[derive(Clone, Copy)]
struct BinLayout<'a> {
    tiles: &'a [GridRect],
    first: &'a [usize],
    rows: usize,
    count: usize,
}

fn classify(
    v: &Volume<'_>,
    fg: &FrameGeom,
    layout: BinLayout<'_>,
) -> Result<Classified, RenderError> {
    let n = v.points.len();
    if v.scalars.len() != n {
        return Err(RenderError::Invalid(format!(
            "piece has {n} points but {} scalars",
            v.scalars.len()
        )));
    }
    if u32::try_from(v.tets.len()).is_err() {
        return Err(RenderError::Invalid(
            "more than 2^32 tets in one piece".into(),
        ));
    }
    let (lo, hi) = v.range;
    let inv = if hi > lo { 1.0 / (hi - lo) } else { 0.0 };
    let view = fg.view;
    let verts: Vec<Vert> = v
        .points
        .par_iter()
        .zip(v.scalars.par_iter())
        .map(|(p, &s)| {
            let q = view.transform_point3(DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64));
            let pv = q.as_vec3();
            let u = (s - lo) * inv;
            Vert {
                p: pv.into(),
                g: fg.to_grid(pv),
                u: if u.is_finite() { u } else { 0.0 },
            }
        })
        .collect();
    let bad = v
        .tets
        .par_iter()
        .position_any(|t| t.iter().any(|&i| i as usize >= n));
    if let Some(k) = bad {
        return Err(RenderError::Invalid(format!(
            "tet {k} refers to a point beyond the piece's {n} points"
        )));
    }
    let table = v.table;
    let parallel = fg.parallel;
    let chunk = (v.tets.len() / (8 * rayon::current_num_threads().max(1))).max(16384);
    let parts: Vec<(Vec<Vec<u64>>, u64)> = v
        .tets
        .par_chunks(chunk)
        .enumerate()
        .map(|(ci, tets)| {
            let mut out = vec![Vec::new(); layout.count];
            let mut drawn = 0;
            for (k, t) in tets.iter().enumerate() {
                let q = t.map(|i| verts[i as usize]);
                let (umin, umax) = q
                    .iter()
                    .fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), x| {
                        (a.min(x.u), b.max(x.u))
                    });
                if !table.any_visible(umin, umax) {
                    continue;
                }
                let Some(b) = clipped_bounds(&q, fg).and_then(|b| b.samples()) else {
                    continue;
                };
                if !touches_any(b, layout.tiles) {
                    continue;
                }
                let c = q.iter().fold(Vec3::ZERO, |a, x| a + Vec3::from(x.p)) * 0.25;
                let d = if parallel { -c.z } else { c.length_squared() };
                let item = ((key_of(d) as u64) << 32) | (ci * chunk + k) as u64;
                bin_box(b, layout.tiles, layout.first, layout.rows, item, &mut out);
                drawn += 1;
            }
            (out, drawn)
        })
        .collect();
    let drawn = parts.iter().map(|p| p.1).sum();
    Ok(Classified {
        verts,
        lists: parts.into_iter().map(|p| p.0).collect(),
        drawn,
    })
}

/// The opaque mesh of a frame: its points in view space, its triangles' sample boxes and its
/// lines projected onto the sample grid (None where nothing of a line is visible).
struct OpaqueFrame {
    verts: Vec<Vert>,
    tri_boxes: Vec<[i32; 4]>,
    lines: Vec<Option<ScreenLine>>,
}

/// The opaque triangles and lines in view space, with their sample boxes.
fn transform_opaque(o: &OpaqueMesh, fg: &FrameGeom) -> Result<OpaqueFrame, RenderError> {
    let n = o.points.len();
    if o.colors.len() != n {
        return Err(RenderError::Invalid(format!(
            "opaque mesh has {n} points but {} colours",
            o.colors.len()
        )));
    }
    if let Some(k) = o
        .triangles
        .iter()
        .position(|t| t.iter().any(|&i| i as usize >= n))
    {
        return Err(RenderError::Invalid(format!(
            "triangle {k} refers to a point beyond the opaque mesh's {n} points"
        )));
    }
    if let Some(k) = o
        .lines
        .iter()
        .position(|l| l.iter().any(|&i| i as usize >= n))
    {
        return Err(RenderError::Invalid(format!(
            "line {k} refers to a point beyond the opaque mesh's {n} points"
        )));
    }
    let verts: Vec<Vert> = o
        .points
        .par_iter()
        .map(|&p| {
            let pv = view_point(fg, p);
            Vert {
                p: pv.into(),
                g: fg.to_grid(pv),
                u: 0.0,
            }
        })
        .collect();
    let tri_boxes = o
        .triangles
        .iter()
        .map(|t| {
            let q = t.map(|i| verts[i as usize]);
            clipped_bounds(&q, fg)
                .and_then(|b| b.samples())
                .unwrap_or([1, 1, 0, 0])
        })
        .collect();
    let lines = o
        .lines
        .par_iter()
        .map(|l| {
            let p = l.map(|i| Vec3::from(verts[i as usize].p));
            ScreenLine::new(p, l.map(|i| o.colors[i as usize]), fg)
        })
        .collect();
    Ok(OpaqueFrame {
        verts,
        tri_boxes,
        lines,
    })
}

/// Counts of one frame's work.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct FrameStats {
    /// Tets that passed classification (in front, inside a tile, visible opacity).
    pub tets_drawn: u64,
    /// Ray segments composited.
    pub fragments: u64,
}

/// Renders every tile of the frame on the sample grid.
pub fn render(
    input: &FrameInput<'_>,
) -> Result<(Vec<GridImage>, RenderTimings, FrameStats), RenderError> {
    let fg = &input.geom;
    let tiles = input.tiles;
    let rows = input.band_rows.max(1);
    let t0 = Instant::now();
    let (bins, first) = bins_of(tiles, rows);
    let nb = bins.len();
    let layout = BinLayout {
        tiles,
        first: &first,
        rows,
        count: nb,
    };
    let classified = match &input.volume {
        Some(v) if !v.tets.is_empty() => Some((classify(v, fg, layout)?, v.table)),
        _ => None,
    };
    let opaque = transform_opaque(input.opaque, fg)?;
    let mut tri_bins = vec![Vec::new(); nb];
    for (k, b) in opaque.tri_boxes.iter().enumerate() {
        if b[0] <= b[2] {
            bin_box(*b, tiles, &first, rows, k as u32, &mut tri_bins);
        }
    }
    let mut line_bins = vec![Vec::new(); nb];
    for (k, l) in opaque.lines.iter().enumerate() {
        if let Some(l) = l {
            bin_box(l.samples(), tiles, &first, rows, k as u32, &mut line_bins);
        }
    }
    let t2 = Instant::now();
    let bands: Vec<(Band, f64)> = bins
        .par_iter()
        .enumerate()
        .map(|(bi, spec)| {
            let r = spec.rect;
            let mut band = Band::new(fg, r.x0, r.y0, r.w, r.h);
            for &k in &tri_bins[bi] {
                let t = input.opaque.triangles[k as usize];
                let p = t.map(|i| Vec3::from(opaque.verts[i as usize].p));
                let c = t.map(|i| input.opaque.colors[i as usize]);
                raster_triangle(&p, &c, &mut band, fg);
            }
            // Lines after the triangles, as the Vulkan backend draws them.
            for &k in &line_bins[bi] {
                if let Some(l) = &opaque.lines[k as usize] {
                    raster_line(l, &mut band);
                }
            }
            let sort_s = match &classified {
                Some((c, table)) if fg.parallel => {
                    volume_band::<Ortho>(c, table, bi, input, &mut band)
                }
                Some((c, table)) => volume_band::<Persp>(c, table, bi, input, &mut band),
                None => 0.0,
            };
            (band, sort_s)
        })
        .collect();
    let mut images: Vec<GridImage> = tiles
        .iter()
        .map(|r| GridImage {
            rect: *r,
            color: Vec::with_capacity(r.w * r.h),
            depth: Vec::with_capacity(r.w * r.h),
        })
        .collect();
    let mut stats = FrameStats {
        tets_drawn: classified.as_ref().map_or(0, |(c, _)| c.drawn),
        fragments: 0,
    };
    // Per-band sorting runs inside the parallel band phase: count its share of the wall time.
    let sort_s =
        bands.iter().map(|b| b.1).sum::<f64>() / rayon::current_num_threads().max(1) as f64;
    for (spec, (band, _)) in bins.iter().zip(bands) {
        stats.fragments += band.fragments;
        finish_band(&band, fg, &mut images[spec.tile]);
    }
    let t3 = Instant::now();
    Ok((
        images,
        RenderTimings {
            sort_s,
            classify_s: (t2 - t0).as_secs_f64(),
            raster_s: ((t3 - t2).as_secs_f64() - sort_s).max(0.0),
            readback_s: 0.0,
        },
        stats,
    ))
}

/// Sorts one band's tets front to back and composites them; returns the seconds sorting took.
fn volume_band<P: Proj>(
    c: &Classified,
    table: &PreTable,
    bi: usize,
    input: &FrameInput<'_>,
    band: &mut Band,
) -> f64 {
    let Some(v) = &input.volume else { return 0.0 };
    let fg = &input.geom;
    let h_near = fg.h_of_w(fg.near);
    let t = Instant::now();
    let mut keys: Vec<u64> = Vec::with_capacity(c.lists.iter().map(|l| l[bi].len()).sum());
    for l in &c.lists {
        keys.extend_from_slice(&l[bi]);
    }
    let mut scratch = Vec::new();
    radix_sort(&mut keys, &mut scratch);
    let sort_s = t.elapsed().as_secs_f64();
    // The tets of a band come in depth order, scattered over the band's slab of the mesh:
    // fetch a tet's indices 16 items ahead and its vertices 8 ahead.
    let tet_of = |k: usize| keys.get(k).map(|&item| item as u32 as usize);
    for (k, &item) in keys.iter().enumerate() {
        if let Some(t) = tet_of(k + 16) {
            prefetch(&v.tets[t]);
        }
        if let Some(t) = tet_of(k + 8) {
            for &i in &v.tets[t] {
                if let Some(p) = c.verts.get(i as usize) {
                    prefetch(p);
                }
            }
        }
        let q = v.tets[item as u32 as usize].map(|i| c.verts[i as usize]);
        if let Some(t) = TetRaster::new(&q, fg) {
            raster_tet::<P>(&t, band, table, h_near, input.mode);
        }
    }
    sort_s
}

/// A hint to bring `x` into the cache (no effect off x86_64).
#[inline(always)]
fn prefetch<T>(x: &T) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        // SAFETY: a prefetch never faults and reads nothing into the program.
        unsafe { _mm_prefetch::<_MM_HINT_T0>((x as *const T).cast::<i8>()) };
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = x;
}

/// Composites the opaque surface behind the volume and appends the band's rows to the image.
fn finish_band(band: &Band, fg: &FrameGeom, img: &mut GridImage) {
    for j in 0..band.h {
        for i in 0..band.w {
            let k = j * band.w + i;
            let c = band.rgba.each_ref().map(|p| p[k]);
            let s = band.surface[k];
            let t = 1.0 - c[3];
            img.color.push([
                c[0] + t * s[0],
                c[1] + t * s[1],
                c[2] + t * s[2],
                c[3] + t * s[3],
            ]);
            img.depth.push(if s[3] > 0.0 {
                fg.window_depth(
                    (band.x0 + i as i32) as f32,
                    (band.y0 + j as i32) as f32,
                    band.stop[k],
                )
            } else {
                1.0
            });
        }
    }
}
