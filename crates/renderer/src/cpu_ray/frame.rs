//! One `cpu-ray` frame on the sample grid, for all tiles at once: entry polygons and opaque
//! geometry prepared once, then bands of rows (one rayon task each, owning its pixels) run
//! cpu-pt's opaque pass, rasterize their entries and walk their samples.
//!
//! Only the samples inside the box of everything drawn (the entry polygons' and the opaque
//! geometry's sample boxes) are banded: a rank's piece usually covers a part of the wall, and
//! the rest of each tile is left empty (colour 0, depth 1) without per-sample work.

use super::entry::{entry_polys, raster_poly, EntryPoly, RayMap, SampleEntries};
use super::output::SampleRect;
use super::pool::{targets, Pool, Slot, Target};
use super::topology::Topology;
use super::walk::{walk_lanes, RayState, WalkBody, WalkMode, WalkParams};
use crate::backend::{OpaqueMesh, Piece, RenderError, RenderTimings};
use crate::cpu_pt::frame::FrameGeom;
use crate::cpu_pt::lines::{raster_line, view_point, ScreenLine};
use crate::cpu_pt::opaque::raster_triangle;
use crate::cpu_pt::raster::Band;
use crate::cpu_pt::table::PreTable;
use crate::cpu_pt::tet::{clipped_bounds, Vert};
use geom::Vec3;
use rayon::prelude::*;
use std::time::Instant;

/// The volume of a frame: the piece, its topology and its table.
#[derive(Clone, Copy, Debug)]
pub struct RayVolume<'a> {
    pub piece: &'a Piece,
    pub topo: &'a Topology,
    pub table: &'a PreTable,
    /// The scalar range the table spans.
    pub range: (f32, f32),
}

/// Counts of one frame's work.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RayStats {
    /// Entry events rasterized (duplicates included).
    pub entries: u64,
    /// Segments composited.
    pub fragments: u64,
    /// Tets visited by the walks (zero-length steps included).
    pub steps: u64,
    /// Rays stopped by the step limit.
    pub limited_rays: u64,
    /// Samples banded (in each tile, the box of everything drawn).
    pub samples: u64,
}

impl RayStats {
    fn add(&mut self, o: &RayStats) {
        self.entries += o.entries;
        self.fragments += o.fragments;
        self.steps += o.steps;
        self.limited_rays += o.limited_rays;
        self.samples += o.samples;
    }
}

/// The opaque mesh in view space with each triangle's and line's sample box.
struct Opaque<'a> {
    mesh: &'a OpaqueMesh,
    points: Vec<Vec3>,
    tri_boxes: Vec<Option<[i32; 4]>>,
    lines: Vec<Option<ScreenLine>>,
}

impl<'a> Opaque<'a> {
    fn new(mesh: &'a OpaqueMesh, fg: &FrameGeom) -> Opaque<'a> {
        let points: Vec<Vec3> = mesh.points.par_iter().map(|&p| view_point(fg, p)).collect();
        let vert = |i: u32| {
            let p = points[i as usize];
            Vert {
                p: p.into(),
                g: fg.to_grid(p),
                u: 0.0,
            }
        };
        let tri_boxes = mesh
            .triangles
            .par_iter()
            .map(|t| clipped_bounds(&t.map(vert), fg).and_then(|b| b.samples()))
            .collect();
        let lines = mesh
            .lines
            .par_iter()
            .map(|l| {
                let p = l.map(|i| points[i as usize]);
                ScreenLine::new(p, l.map(|i| mesh.colors[i as usize]), fg)
            })
            .collect();
        Opaque {
            mesh,
            points,
            tri_boxes,
            lines,
        }
    }

    /// Z-buffers the triangles, then the lines, that touch the slot's band (readying it for
    /// them at the first).
    fn draw(&self, slot: &mut Slot, fg: &FrameGeom) {
        let band = &slot.band;
        let (x0, y0) = (band.x0, band.y0);
        let (x1, y1) = (x0 + band.w as i32, y0 + band.h as i32);
        let touches = |b: &[i32; 4]| b[2] >= x0 && b[0] < x1 && b[3] >= y0 && b[1] < y1;
        for (t, b) in self.mesh.triangles.iter().zip(&self.tri_boxes) {
            if b.as_ref().is_some_and(touches) {
                slot.ready_opaque(fg);
                let p = t.map(|i| self.points[i as usize]);
                let c = t.map(|i| self.mesh.colors[i as usize]);
                raster_triangle(&p, &c, &mut slot.band, fg);
            }
        }
        for l in self.lines.iter().flatten() {
            if touches(&l.samples()) {
                slot.ready_opaque(fg);
                raster_line(l, &mut slot.band);
            }
        }
    }
}

/// The rendered samples of one tile's grid rectangle: premultiplied RGBA and window depth,
/// row-major.
#[derive(Clone, Debug, Default)]
pub struct GridPixels {
    pub color: Vec<[f32; 4]>,
    pub depth: Vec<f32>,
    /// The part of the rectangle rendered (outside it: colour 0, depth 1); None: nothing.
    pub drawn: Option<SampleRect>,
}

/// An inclusive sample box (x0, y0, x1, y1).
type SampleBox = [i32; 4];

/// The smallest box holding `a` and `b`.
fn union(a: Option<SampleBox>, b: SampleBox) -> Option<SampleBox> {
    Some(match a {
        None => b,
        Some(a) => [
            a[0].min(b[0]),
            a[1].min(b[1]),
            a[2].max(b[2]),
            a[3].max(b[3]),
        ],
    })
}

/// The part of `r` inside the box `b`, or None when empty.
fn clip_rect(r: &SampleRect, b: SampleBox) -> Option<SampleRect> {
    let x0 = r.x0.max(b[0]);
    let y0 = r.y0.max(b[1]);
    let x1 = (r.x0 + r.w as i32 - 1).min(b[2]);
    let y1 = (r.y0 + r.h as i32 - 1).min(b[3]);
    (x0 <= x1 && y0 <= y1).then(|| SampleRect {
        x0,
        y0,
        w: (x1 - x0 + 1) as usize,
        h: (y1 - y0 + 1) as usize,
    })
}

/// Columns of the blocks a band walks its samples in.
const BLOCK: usize = 16;

/// One band's rows of one tile.
#[derive(Clone, Copy, Debug)]
struct BandSpec {
    tile: usize,
    rect: SampleRect,
}

/// Renders every tile of the frame on the sample grid, with the band buffers of `pool`.
pub fn render(
    volume: Option<RayVolume<'_>>,
    opaque: &OpaqueMesh,
    fg: &FrameGeom,
    tiles: &[SampleRect],
    band_rows: usize,
    mode: WalkMode,
    pool: &mut Pool,
) -> Result<(Vec<GridPixels>, RenderTimings, RayStats), RenderError> {
    let t0 = Instant::now();
    let rows = band_rows.max(1);
    let volume = volume.filter(|v| !v.piece.tets.is_empty());
    let setup = volume.map(|v| {
        let rays = RayMap::new(fg, v.topo.origin);
        let polys = entry_polys(v.topo, v.piece, fg, &rays);
        (v, rays, polys)
    });
    let opaque = Opaque::new(opaque, fg);
    let mut drawn: Option<SampleBox> = None;
    for b in setup.iter().flat_map(|s| s.2.iter().map(|p| p.bbox)) {
        drawn = union(drawn, b);
    }
    for b in opaque.tri_boxes.iter().flatten() {
        drawn = union(drawn, *b);
    }
    for l in opaque.lines.iter().flatten() {
        drawn = union(drawn, l.samples());
    }
    let drawn: Vec<Option<SampleRect>> = tiles
        .iter()
        .map(|r| drawn.and_then(|b| clip_rect(r, b)))
        .collect();
    let mut specs = Vec::new();
    for (tile, d) in drawn.iter().enumerate() {
        let Some(r) = d else { continue };
        for y in (0..r.h).step_by(rows) {
            let rect = SampleRect {
                y0: r.y0 + y as i32,
                h: rows.min(r.h - y),
                ..*r
            };
            specs.push(BandSpec { tile, rect });
        }
    }
    pool.ready(specs.len());
    if let Some((_, _, polys)) = &setup {
        bin_polys(polys, &specs, &mut pool.bins);
    }
    let t1 = Instant::now();
    // Zeroed colour comes from the allocator's zeroed pages: only the drawn rows are touched.
    let mut images: Vec<GridPixels> = tiles
        .iter()
        .zip(drawn)
        .map(|(r, drawn)| GridPixels {
            color: vec![[0.0; 4]; r.w * r.h],
            depth: vec![1.0; r.w * r.h],
            drawn,
        })
        .collect();
    let targets = targets(&mut images, tiles, specs.iter().map(|s| (s.tile, s.rect)));
    let Pool { slots, bins } = pool;
    let outs: Vec<(RayStats, f64)> = specs
        .par_iter()
        .zip(&mut slots[..])
        .zip(bins)
        .zip(targets)
        .map(|(((spec, slot), bin), mut target)| {
            slot.reset(spec.rect);
            opaque.draw(slot, fg);
            match &setup {
                Some((v, rays, polys)) => {
                    let list = bin.iter().map(|&k| &polys[k as usize]);
                    volume_band(v, rays, list, slot, fg, mode, &mut target)
                }
                None => {
                    if slot.opaque {
                        finish(&slot.band, fg, &mut target);
                    }
                    (RayStats::default(), 0.0)
                }
            }
        })
        .collect();
    let mut stats = RayStats {
        samples: specs.iter().map(|s| (s.rect.w * s.rect.h) as u64).sum(),
        ..RayStats::default()
    };
    let mut entry_s = 0.0;
    for (st, s) in &outs {
        stats.add(st);
        entry_s += s;
    }
    drop(setup);
    let t2 = Instant::now();
    // Per-band entry rasterization runs inside the parallel phase: count its share.
    let entry_s = entry_s / rayon::current_num_threads().max(1) as f64;
    Ok((
        images,
        RenderTimings {
            sort_s: 0.0,
            classify_s: (t1 - t0).as_secs_f64() + entry_s,
            raster_s: ((t2 - t1).as_secs_f64() - entry_s).max(0.0),
            readback_s: 0.0,
        },
        stats,
    ))
}

/// Per band, the polygons whose sample box touches it.
fn bin_polys(polys: &[EntryPoly], specs: &[BandSpec], bins: &mut [Vec<u32>]) {
    // Bands of one tile are consecutive, top to bottom, of equal height but the last.
    let mut first = 0;
    while first < specs.len() {
        let tile = specs[first].tile;
        let end = (first..specs.len())
            .find(|&k| specs[k].tile != tile)
            .unwrap_or(specs.len());
        let (top, rows) = (specs[first].rect.y0, specs[first].rect.h.max(1) as i32);
        let r = specs[first].rect;
        let bottom = specs[end - 1].rect.y0 + specs[end - 1].rect.h as i32 - 1;
        for (k, p) in polys.iter().enumerate() {
            let b = p.bbox;
            if b[2] < r.x0 || b[0] >= r.x0 + r.w as i32 || b[3] < top || b[1] > bottom {
                continue;
            }
            let a = (b[1].max(top) - top) / rows;
            let z = (b[3].min(bottom) - top) / rows;
            for bin in &mut bins[first + a as usize..=first + z as usize] {
                bin.push(k as u32);
            }
        }
        first = end;
    }
}

/// The band's samples with entries, in blocks of [`BLOCK`] columns, row by row inside a
/// block: the rays of a block cross a narrow pencil of tets that stays in cache.
fn walk_order(band: &Band, grouped: &SampleEntries, order: &mut Vec<u32>) {
    order.clear();
    for x0 in (0..band.w).step_by(BLOCK) {
        for j in 0..band.h {
            for i in x0..(x0 + BLOCK).min(band.w) {
                let at = j * band.w + i;
                if grouped.start[at] < grouped.start[at + 1] {
                    order.push(at as u32);
                }
            }
        }
    }
}

/// Rasterizes a band's entries and walks its samples into `target`: the band's counts and
/// the seconds its entries took.
fn volume_band<'p>(
    v: &RayVolume<'_>,
    rays: &RayMap,
    polys: impl Iterator<Item = &'p EntryPoly>,
    slot: &mut Slot,
    fg: &FrameGeom,
    mode: WalkMode,
    target: &mut Target<'_>,
) -> (RayStats, f64) {
    let t = Instant::now();
    let Slot {
        band,
        opaque,
        entries,
        grouped,
        order,
    } = slot;
    let opaque = *opaque;
    let rect = SampleRect {
        x0: band.x0,
        y0: band.y0,
        w: band.w,
        h: band.h,
    };
    for p in polys {
        raster_poly(p, v.topo, rays, rect, fg.near, entries);
    }
    grouped.regroup(entries, band.w * band.h);
    let entry_s = t.elapsed().as_secs_f64();
    let (lo, hi) = v.range;
    let params = WalkParams {
        tets: &v.topo.tets,
        table: v.table,
        lo,
        inv: if hi > lo { 1.0 / (hi - lo) } else { 0.0 },
        scale: v.topo.diagonal as f32,
        simd: mode.simd && crate::cpu_pt::simd::available(),
        trivial: mode.body == WalkBody::Trivial,
    };
    let mut stats = RayStats {
        entries: entries.len() as u64,
        ..RayStats::default()
    };
    match mode.body {
        WalkBody::Skip => order.clear(),
        _ => walk_order(band, grouped, order),
    }
    // Lanes take consecutive samples: neighbouring rays cross the same tets at about the
    // same time (measured: faster than lanes far apart, whose misses would overlap).
    let mut queue = order.iter();
    let band: &Band = band;
    let far_h = fg.h_of_w(fg.far);
    let next_ray = |_lane: usize| {
        let at = *queue.next()? as usize;
        let (i, j) = (at % band.w, at / band.w);
        let (gx, gy) = ((band.x0 + i as i32) as f32, (band.y0 + j as i32) as f32);
        // Without opaque geometry the band's stop and ray lengths are not set (see `Slot`).
        let (h, len) = match opaque {
            true => (band.stop[at], band.ray_len[at]),
            false => (far_h, fg.ray_len(gx, gy)),
        };
        let t_stop = if fg.parallel { -h } else { 1.0 / h };
        let range = (grouped.start[at], grouped.start[at + 1]);
        Some((at, RayState::new(rays.ray(gx, gy), len, t_stop, range)))
    };
    let w = band.w;
    walk_lanes(&params, &grouped.items, next_ray, |at, s| {
        let k = target.at(at % w, at / w);
        target.color[k] = s.out.rgba;
        stats.fragments += u64::from(s.out.fragments);
        stats.steps += u64::from(s.out.steps);
        stats.limited_rays += u64::from(s.out.limited);
    });
    if opaque {
        finish(band, fg, target);
    }
    (stats, entry_s)
}

/// Composites the band's opaque surface behind the volume colour already in `target` (zero
/// where no ray walked) and writes the surface's window depth (1 where there is none). A band
/// without opaque geometry needs none of it: its colour is the volume's, its depth 1.
fn finish(band: &Band, fg: &FrameGeom, target: &mut Target<'_>) {
    for j in 0..band.h {
        let gy = (band.y0 + j as i32) as f32;
        let row = target.at(0, j);
        let color = &mut target.color[row..row + band.w];
        let depth = &mut target.depth[row..row + band.w];
        let k0 = j * band.w;
        let surface = &band.surface[k0..k0 + band.w];
        let stop = &band.stop[k0..k0 + band.w];
        for (i, (((c, d), s), &h)) in color
            .iter_mut()
            .zip(depth)
            .zip(surface)
            .zip(stop)
            .enumerate()
        {
            let left = 1.0 - c[3];
            *c = std::array::from_fn(|q| c[q] + left * s[q]);
            let gx = (band.x0 + i as i32) as f32;
            *d = if s[3] > 0.0 {
                fg.window_depth(gx, gy, h)
            } else {
                1.0
            };
        }
    }
}
