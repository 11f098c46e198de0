//! One frame on the sample grid, for all tiles at once: transform the points, classify the
//! tets once and bin them into bands of rows; each band — one task, owning its pixels and its
//! rows of the tile image — sorts its tets front to back, z-buffers the opaque triangles and
//! lines, composites the tets and writes its finished rows straight into the image.
//!
//! Fixed per-pixel costs are kept to the samples something touches: a band works only on the
//! box its items' sample boxes cover (reset, ray lengths, finishing), a band nothing touches is
//! written empty (alpha 0, depth 1) without band work, and the footprint is gathered while the
//! rows are written. Every buffer lives in a [`Pool`] kept across frames (ray lengths too,
//! while the rays stay the same), so a frame allocates nothing big but the images it returns.

use super::frame::{FrameGeom, Ortho, Persp, Proj};
use super::lines::{raster_line, view_point, ScreenLine};
use super::opaque::raster_triangle;
use super::raster::{raster_tet, Band, RasterMode};
use super::sort::{key_of, radix_sort};
use super::table::PreTable;
use super::tet::{clipped_bounds, TetRaster, Vert};
use super::upscale::{fill_empty, finish_band, uninit};
use crate::backend::{OpaqueMesh, RenderError, RenderTimings};
use geom::{DVec3, Vec3};
use rayon::prelude::*;
use std::mem::MaybeUninit;
use std::time::Instant;

/// A rectangle of the sample grid: columns x0..x0+w, rows y0..y0+h.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct GridRect {
    pub x0: i32,
    pub y0: i32,
    pub w: usize,
    pub h: usize,
}

/// An inclusive box `[x0, y0, x1, y1]` of sample-grid columns and rows; empty when x0 > x1 or
/// y0 > y1 (as [`NO_BOX`]).
pub type GBox = [i32; 4];

/// The empty box, the identity of [`union`].
pub const NO_BOX: GBox = [i32::MAX, i32::MAX, i32::MIN, i32::MIN];

/// The bounding box of two boxes.
#[inline]
pub fn union(a: GBox, b: GBox) -> GBox {
    [
        a[0].min(b[0]),
        a[1].min(b[1]),
        a[2].max(b[2]),
        a[3].max(b[3]),
    ]
}

/// The common part of two boxes, None when empty.
#[inline]
pub fn intersect(a: GBox, b: GBox) -> Option<GBox> {
    let c = [
        a[0].max(b[0]),
        a[1].max(b[1]),
        a[2].min(b[2]),
        a[3].min(b[3]),
    ];
    (c[0] <= c[2] && c[1] <= c[3]).then_some(c)
}

/// What a band draws: the box of its samples its items may touch (inside the band), and which
/// kinds of items it has.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Work {
    pub rect: GBox,
    /// Tets (they read and write the volume colour and read where rays stop and their
    /// lengths).
    pub volume: bool,
    /// Triangles or lines (they set where rays stop and the surface colour).
    pub opaque: bool,
    /// Triangles (their shading reads the rays' lengths).
    pub triangles: bool,
}

fn contains(outer: GBox, inner: GBox) -> bool {
    outer[0] <= inner[0] && outer[1] <= inner[1] && outer[2] >= inner[2] && outer[3] >= inner[3]
}

impl GridRect {
    /// The rectangle as an inclusive box, None when it has no sample.
    pub fn samples(&self) -> Option<GBox> {
        let (w, h) = (i32::try_from(self.w).ok()?, i32::try_from(self.h).ok()?);
        (w > 0 && h > 0).then(|| [self.x0, self.y0, self.x0 + (w - 1), self.y0 + (h - 1)])
    }
}

/// A rendered grid rectangle: premultiplied RGBA and window depth, row-major top-down, and the
/// box of its samples with some colour, opacity or depth < 1 (None when there is none).
#[derive(Clone, Debug, Default)]
pub struct GridImage {
    pub rect: GridRect,
    pub color: Vec<[f32; 4]>,
    pub depth: Vec<f32>,
    pub footprint: Option<GBox>,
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

/// A band to render: its rows of a tile.
#[derive(Clone, Copy, Debug)]
struct BinSpec {
    rect: GridRect,
}

fn bins_of(tiles: &[GridRect], band_rows: usize) -> (Vec<BinSpec>, Vec<usize>) {
    let rows = band_rows.max(1);
    let mut bins = Vec::new();
    let mut first = Vec::with_capacity(tiles.len() + 1);
    for r in tiles {
        first.push(bins.len());
        let mut y = 0;
        while y < r.h {
            let h = rows.min(r.h - y);
            bins.push(BinSpec {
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

/// Where the bins are: tiles, the first bin of each tile, rows per band, bin count.
#[derive(Clone, Copy)]
struct BinLayout<'a> {
    tiles: &'a [GridRect],
    first: &'a [usize],
    rows: usize,
    count: usize,
}

impl BinLayout<'_> {
    /// Calls `f` with every bin the sample box `b` (inclusive) touches.
    fn for_each_bin(&self, b: GBox, mut f: impl FnMut(usize)) {
        for (t, r) in self.tiles.iter().enumerate() {
            let (tx1, ty1) = (r.x0 + r.w as i32 - 1, r.y0 + r.h as i32 - 1);
            if b[2] < r.x0 || b[0] > tx1 || b[3] < r.y0 || b[1] > ty1 {
                continue;
            }
            let a = (b[1].max(r.y0) - r.y0) as usize / self.rows;
            let z = (b[3].min(ty1) - r.y0) as usize / self.rows;
            (self.first[t] + a..=self.first[t] + z).for_each(&mut f);
        }
    }

    fn touches_any(&self, b: GBox) -> bool {
        self.tiles.iter().any(|r| {
            b[2] >= r.x0 && b[0] < r.x0 + r.w as i32 && b[3] >= r.y0 && b[1] < r.y0 + r.h as i32
        })
    }
}

/// One chunk of tets' share of the bins: per bin, key << 32 | tet index in mesh order (sorted
/// per bin later: a band's tets are a slab of the mesh, so its vertices stay in cache while it
/// renders), and the union of those tets' sample boxes.
#[derive(Debug, Default)]
struct ChunkBins {
    items: Vec<Vec<u64>>,
    boxes: Vec<GBox>,
    drawn: u64,
}

impl ChunkBins {
    fn reset(&mut self, count: usize) {
        self.items.resize_with(count, Vec::new);
        self.items.iter_mut().for_each(Vec::clear);
        self.boxes.clear();
        self.boxes.resize(count, NO_BOX);
        self.drawn = 0;
    }
}

/// The frame's classified and binned work, shared read-only by the bands (kept across frames
/// for its buffers).
#[derive(Debug, Default)]
struct Shared {
    /// Whether the volume is drawn this frame (tets classified into `chunks`).
    volume: bool,
    /// The volume's points in view space and on the grid.
    verts: Vec<Vert>,
    chunks: Vec<ChunkBins>,
    /// The opaque mesh's points in view space, its triangles' sample boxes (empty boxes for
    /// those not drawn) and its lines on the grid (None where nothing of a line is visible).
    opaque_verts: Vec<Vert>,
    tri_boxes: Vec<GBox>,
    lines: Vec<Option<ScreenLine>>,
    tri_bins: Vec<Vec<u32>>,
    line_bins: Vec<Vec<u32>>,
    /// Per bin, the union of its items' sample boxes.
    work: Vec<GBox>,
}

/// The buffers of the bands and of one frame's classification, kept across frames.
#[derive(Debug, Default)]
pub struct Pool {
    slots: Vec<BandSlot>,
    shared: Shared,
}

/// Samples around the items' boxes that a band also treats as touched (against rounding).
const WORK_MARGIN: i32 = 1;

impl Shared {
    /// Classifies the volume, transforms the opaque mesh and bins both.
    fn prepare(
        &mut self,
        input: &FrameInput<'_>,
        layout: BinLayout<'_>,
    ) -> Result<(), RenderError> {
        let fg = &input.geom;
        self.volume = false;
        if let Some(v) = input.volume.as_ref().filter(|v| !v.tets.is_empty()) {
            self.classify(v, fg, layout)?;
            self.volume = true;
        }
        self.transform_opaque(input.opaque, fg)?;
        let count = layout.count;
        for bins in [&mut self.tri_bins, &mut self.line_bins] {
            bins.resize_with(count, Vec::new);
            bins.iter_mut().for_each(Vec::clear);
        }
        self.work.clear();
        self.work.resize(count, NO_BOX);
        let work = &mut self.work;
        for (k, &b) in self.tri_boxes.iter().enumerate() {
            if b[0] <= b[2] {
                layout.for_each_bin(b, |i| {
                    self.tri_bins[i].push(k as u32);
                    work[i] = union(work[i], b);
                });
            }
        }
        for (k, l) in self.lines.iter().enumerate() {
            if let Some(l) = l {
                let b = l.samples();
                layout.for_each_bin(b, |i| {
                    self.line_bins[i].push(k as u32);
                    work[i] = union(work[i], b);
                });
            }
        }
        if self.volume {
            for c in &self.chunks {
                for (w, b) in work.iter_mut().zip(&c.boxes) {
                    *w = union(*w, *b);
                }
            }
        }
        Ok(())
    }

    /// What bin `bi` (rows `r`) draws, None when nothing.
    fn work_of(&self, bi: usize, r: GridRect) -> Option<Work> {
        let b = *self.work.get(bi)?;
        if b[0] > b[2] || b[1] > b[3] {
            return None;
        }
        let m = WORK_MARGIN;
        let grown = [
            b[0].saturating_sub(m),
            b[1].saturating_sub(m),
            b[2].saturating_add(m),
            b[3].saturating_add(m),
        ];
        let triangles = self.tri_bins.get(bi).is_some_and(|v| !v.is_empty());
        let lines = self.line_bins.get(bi).is_some_and(|v| !v.is_empty());
        Some(Work {
            rect: intersect(grown, r.samples()?)?,
            volume: self.volume && self.chunks.iter().any(|c| !c.items[bi].is_empty()),
            opaque: triangles || lines,
            triangles,
        })
    }

    fn classify(
        &mut self,
        v: &Volume<'_>,
        fg: &FrameGeom,
        layout: BinLayout<'_>,
    ) -> Result<(), RenderError> {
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
        v.points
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
            .collect_into_vec(&mut self.verts);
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
        let n_chunks = v.tets.len().div_ceil(chunk);
        self.chunks.resize_with(n_chunks, ChunkBins::default);
        let verts = &self.verts;
        self.chunks
            .par_iter_mut()
            .zip(v.tets.par_chunks(chunk))
            .enumerate()
            .for_each(|(ci, (out, tets))| {
                out.reset(layout.count);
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
                    if !layout.touches_any(b) {
                        continue;
                    }
                    let c = q.iter().fold(Vec3::ZERO, |a, x| a + Vec3::from(x.p)) * 0.25;
                    let d = if parallel { -c.z } else { c.length_squared() };
                    let item = ((key_of(d) as u64) << 32) | (ci * chunk + k) as u64;
                    layout.for_each_bin(b, |i| {
                        out.items[i].push(item);
                        out.boxes[i] = union(out.boxes[i], b);
                    });
                    out.drawn += 1;
                }
            });
        Ok(())
    }

    /// The opaque triangles and lines in view space, with their sample boxes.
    fn transform_opaque(&mut self, o: &OpaqueMesh, fg: &FrameGeom) -> Result<(), RenderError> {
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
        o.points
            .par_iter()
            .map(|&p| {
                let pv = view_point(fg, p);
                Vert {
                    p: pv.into(),
                    g: fg.to_grid(pv),
                    u: 0.0,
                }
            })
            .collect_into_vec(&mut self.opaque_verts);
        let verts = &self.opaque_verts;
        o.triangles
            .par_iter()
            .map(|t| {
                let q = t.map(|i| verts[i as usize]);
                clipped_bounds(&q, fg)
                    .and_then(|b| b.samples())
                    .unwrap_or(NO_BOX)
            })
            .collect_into_vec(&mut self.tri_boxes);
        o.lines
            .par_iter()
            .map(|l| {
                let p = l.map(|i| Vec3::from(verts[i as usize].p));
                ScreenLine::new(p, l.map(|i| o.colors[i as usize]), fg)
            })
            .collect_into_vec(&mut self.lines);
        Ok(())
    }

    fn drawn(&self) -> u64 {
        if self.volume {
            self.chunks.iter().map(|c| c.drawn).sum()
        } else {
            0
        }
    }
}

/// Counts of one frame's work.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct FrameStats {
    /// Tets that passed classification (in front, inside a tile, visible opacity).
    pub tets_drawn: u64,
    /// Ray segments composited.
    pub fragments: u64,
}

/// The rays a band's ray lengths were computed for (projection kind and ray map bits).
type RayKey = [u32; 10];

fn ray_key(fg: &FrameGeom) -> RayKey {
    let mut k = [u32::from(fg.parallel); 10];
    for (i, v) in [fg.r0, fg.rx, fg.ry].iter().enumerate() {
        k[1 + 3 * i..4 + 3 * i].copy_from_slice(&v.to_array().map(f32::to_bits));
    }
    k
}

/// One band's buffers and scratch, kept across frames.
#[derive(Debug, Default)]
struct BandSlot {
    band: Band,
    keys: Vec<u64>,
    scratch: Vec<u64>,
    /// The rays `band.ray_len` holds, and the box it holds them for.
    rays: Option<(RayKey, GBox)>,
}

impl BandSlot {
    /// Readies the band for rows `r`, of which only `work.rect` (inside `r`) is drawn on:
    /// there the buffers that its kinds of items read are reset (no volume, rays stopping at
    /// the far plane, no surface) and the rays' lengths computed, unless held for the same rays
    /// already. The rest keeps stale values that nothing reads ([`finish_band`] reads the
    /// volume and surface only where the band has them).
    fn prepare(&mut self, fg: &FrameGeom, r: GridRect, work: &Work) {
        let b = &mut self.band;
        if (b.x0, b.y0, b.w, b.h) != (r.x0, r.y0, r.w, r.h) {
            (b.x0, b.y0, b.w, b.h) = (r.x0, r.y0, r.w, r.h);
            self.rays = None;
        }
        let n = r.w * r.h;
        for p in &mut b.rgba {
            p.resize(n, 0.0);
        }
        b.stop.resize(n, 0.0);
        b.surface.resize(n, [0.0; 4]);
        b.ray_len.resize(n, 0.0);
        b.fragments = 0;
        let far = fg.h_of_w(fg.far);
        let row = |y: i32, x0: i32, x1: i32| {
            let s = (y - r.y0) as usize * r.w;
            s + (x0 - r.x0) as usize..s + (x1 - r.x0) as usize + 1
        };
        let w = work.rect;
        for y in w[1]..=w[3] {
            let span = row(y, w[0], w[2]);
            if work.volume {
                for p in &mut b.rgba {
                    p[span.clone()].fill(0.0);
                }
            }
            if work.volume || work.opaque {
                b.stop[span.clone()].fill(far);
            }
            if work.opaque {
                b.surface[span].fill([0.0; 4]);
            }
        }
        if !(work.volume || work.triangles) {
            return;
        }
        let key = ray_key(fg);
        let area = match self.rays {
            Some((k, held)) if k == key && contains(held, w) => return,
            Some((k, held)) if k == key => union(held, w),
            _ => w,
        };
        for y in area[1]..=area[3] {
            let span = row(y, area[0], area[2]);
            for (x, len) in (area[0]..).zip(&mut b.ray_len[span]) {
                *len = fg.ray_len(x as f32, y as f32);
            }
        }
        self.rays = Some((key, area));
    }
}

/// Renders every tile of the frame on the sample grid into `images` (one per tile, in order;
/// their buffers are reused).
pub fn render(
    input: &FrameInput<'_>,
    pool: &mut Pool,
    images: &mut Vec<GridImage>,
) -> Result<(RenderTimings, FrameStats), RenderError> {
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
    let Pool { slots, shared } = pool;
    shared.prepare(input, layout)?;
    let t2 = Instant::now();
    images.resize_with(tiles.len(), GridImage::default);
    // Each bin's rows of its tile's image, uninitialized: the band task writes all of them.
    type Rows<'a> = (&'a mut [MaybeUninit<[f32; 4]>], &'a mut [MaybeUninit<f32>]);
    let mut outs: Vec<Rows<'_>> = Vec::with_capacity(nb);
    for (t, img) in images.iter_mut().enumerate() {
        let r = tiles[t];
        img.rect = r;
        let n = r.w * r.h;
        let (mut color, mut depth) = (uninit(&mut img.color, n), uninit(&mut img.depth, n));
        for spec in &bins[first[t]..first[t + 1]] {
            let m = (spec.rect.w * spec.rect.h).min(color.len());
            let (c, rest_c) = std::mem::take(&mut color).split_at_mut(m);
            let (d, rest_d) = std::mem::take(&mut depth).split_at_mut(m);
            outs.push((c, d));
            (color, depth) = (rest_c, rest_d);
        }
        // Nothing is left (the bins cover the tile), but make sure every slot is written.
        fill_empty(color, depth);
    }
    if slots.len() < nb {
        slots.resize_with(nb, BandSlot::default);
    }
    let shared = &*shared;
    let done: Vec<(Option<GBox>, u64, f64)> = slots[..nb]
        .par_iter_mut()
        .zip(outs)
        .zip(&bins)
        .enumerate()
        .map(|(bi, ((slot, (color, depth)), spec))| {
            let Some(work) = shared.work_of(bi, spec.rect) else {
                fill_empty(color, depth);
                return (None, 0, 0.0);
            };
            slot.prepare(fg, spec.rect, &work);
            let sort_s = draw_band(
                shared,
                input,
                bi,
                &mut slot.band,
                &mut slot.keys,
                &mut slot.scratch,
            );
            let fp = finish_band(&slot.band, &work, fg, color, depth);
            (fp, slot.band.fragments, sort_s)
        })
        .collect();
    for (t, img) in images.iter_mut().enumerate() {
        let n = tiles[t].w * tiles[t].h;
        // SAFETY: the slots 0..n of both buffers (reserved by `uninit`) were all written
        // above: each bin's rows by its band task (finished or filled empty), the rest (none)
        // by `fill_empty`.
        unsafe {
            img.color.set_len(n);
            img.depth.set_len(n);
        }
        img.footprint = done[first[t]..first[t + 1]]
            .iter()
            .filter_map(|d| d.0)
            .reduce(union);
    }
    let stats = FrameStats {
        tets_drawn: shared.drawn(),
        fragments: done.iter().map(|d| d.1).sum(),
    };
    // Per-band sorting runs inside the parallel band phase: count its share of the wall time.
    let sort_s = done.iter().map(|d| d.2).sum::<f64>() / rayon::current_num_threads().max(1) as f64;
    let t3 = Instant::now();
    Ok((
        RenderTimings {
            sort_s,
            classify_s: (t2 - t0).as_secs_f64(),
            raster_s: ((t3 - t2).as_secs_f64() - sort_s).max(0.0),
            readback_s: 0.0,
        },
        stats,
    ))
}

/// Draws bin `bi`'s triangles, lines and tets into `band` (ready for the bin's rows); returns
/// the seconds sorting took.
fn draw_band(
    shared: &Shared,
    input: &FrameInput<'_>,
    bi: usize,
    band: &mut Band,
    keys: &mut Vec<u64>,
    scratch: &mut Vec<u64>,
) -> f64 {
    let fg = &input.geom;
    let o = input.opaque;
    for &k in &shared.tri_bins[bi] {
        let t = o.triangles[k as usize];
        let p = t.map(|i| Vec3::from(shared.opaque_verts[i as usize].p));
        let c = t.map(|i| o.colors[i as usize]);
        raster_triangle(&p, &c, band, fg);
    }
    // Lines after the triangles, as the Vulkan backend draws them.
    for &k in &shared.line_bins[bi] {
        if let Some(l) = &shared.lines[k as usize] {
            raster_line(l, band);
        }
    }
    match &input.volume {
        Some(v) if shared.volume && fg.parallel => {
            volume_band::<Ortho>(shared, v, bi, input, band, keys, scratch)
        }
        Some(v) if shared.volume => volume_band::<Persp>(shared, v, bi, input, band, keys, scratch),
        _ => 0.0,
    }
}

/// Sorts one band's tets front to back and composites them; returns the seconds sorting took.
fn volume_band<P: Proj>(
    shared: &Shared,
    v: &Volume<'_>,
    bi: usize,
    input: &FrameInput<'_>,
    band: &mut Band,
    keys: &mut Vec<u64>,
    scratch: &mut Vec<u64>,
) -> f64 {
    let fg = &input.geom;
    let h_near = fg.h_of_w(fg.near);
    let t = Instant::now();
    keys.clear();
    for c in &shared.chunks {
        keys.extend_from_slice(&c.items[bi]);
    }
    radix_sort(keys, scratch);
    let sort_s = t.elapsed().as_secs_f64();
    let verts = &shared.verts;
    // The tets of a band come in depth order, scattered over the band's slab of the mesh:
    // fetch a tet's indices 16 items ahead and its vertices 8 ahead.
    let tet_of = |k: usize| keys.get(k).map(|&item| item as u32 as usize);
    for (k, &item) in keys.iter().enumerate() {
        if let Some(t) = tet_of(k + 16) {
            prefetch(&v.tets[t]);
        }
        if let Some(t) = tet_of(k + 8) {
            for &i in &v.tets[t] {
                if let Some(p) = verts.get(i as usize) {
                    prefetch(p);
                }
            }
        }
        let q = v.tets[item as u32 as usize].map(|i| verts[i as usize]);
        if let Some(t) = TetRaster::new(&q, fg) {
            raster_tet::<P>(&t, band, v.table, h_near, input.mode);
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

/// The frame as the pipeline rendered it before bands were pooled, skipped and finished in
/// parallel (a fresh [`Band::new`] per bin, every sample finished serially, the footprint by
/// a full scan): what [`render`] must equal bit for bit.
#[cfg(test)]
pub(super) fn render_unpooled(input: &FrameInput<'_>) -> Result<Vec<GridImage>, RenderError> {
    let fg = &input.geom;
    let rows = input.band_rows.max(1);
    let (bins, first) = bins_of(input.tiles, rows);
    let layout = BinLayout {
        tiles: input.tiles,
        first: &first,
        rows,
        count: bins.len(),
    };
    let mut shared = Shared::default();
    shared.prepare(input, layout)?;
    let mut images: Vec<GridImage> = input
        .tiles
        .iter()
        .map(|r| GridImage {
            rect: *r,
            ..GridImage::default()
        })
        .collect();
    for (t, img) in images.iter_mut().enumerate() {
        for (bi, spec) in bins.iter().enumerate().take(first[t + 1]).skip(first[t]) {
            let r = spec.rect;
            let mut band = Band::new(fg, r.x0, r.y0, r.w, r.h);
            draw_band(
                &shared,
                input,
                bi,
                &mut band,
                &mut Vec::new(),
                &mut Vec::new(),
            );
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
                        let (gx, gy) = (band.x0 + i as i32, band.y0 + j as i32);
                        fg.window_depth(gx as f32, gy as f32, band.stop[k])
                    } else {
                        1.0
                    });
                }
            }
        }
    }
    for img in &mut images {
        img.footprint = super::upscale::scan_footprint(img);
    }
    Ok(images)
}
