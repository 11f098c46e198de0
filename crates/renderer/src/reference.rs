//! The CPU reference renderer: one ray per pixel through every tet and opaque triangle,
//! integrating the optical model of [`crate::scene`] per segment to convergence (rayon).
//!
//! Per pixel (wall coordinates of its centre) the ray is cut to near ≤ view depth ≤ far (the
//! same clipping range the rasterizers use, [`FrameView::near_far`]) and at the nearest opaque
//! triangle; every tet the ray crosses gives a segment [t_in, t_out] with the scalar, exactly
//! linear in the tet, at both ends; segments are sorted by t_in, integrated by
//! [`integrate::segment`] and composited front to back with the premultiplied over operator;
//! the opaque surface, shaded by [`crate::scene::shade`] with its flat geometric normal, is
//! composited last with α = 1. Integration stops once the transmittance is below 1e-6. The
//! transfer function is sampled at [`integrate::FINE_SAMPLES`] points (see there). Depth is the
//! window depth of the opaque hit, 1 where there is none.
//!
//! Lines cover exactly the samples the `cpu-pt` backend's do: both call
//! [`crate::cpu_pt::lines::ScreenLine::cover`] on the same sample grid (this frame at resolution
//! scale 1), which also gives the line's depth and unlit colour at each sample; a line that is
//! nearer along the ray than the nearest triangle is the opaque hit there.
//!
//! Candidates per ray come from screen bins of the tets' and triangles' projected boxes (cut at
//! the near plane), built once per frame over the union of the tiles.

pub mod cases;
pub mod geometry;
pub mod integrate;
pub mod scenes;

use crate::backend::{Backend, FrameView, RenderError, RenderTimings, TileImage};
use crate::cpu_pt::frame::FrameGeom;
use crate::cpu_pt::lines::{view_point, ScreenLine};
use crate::scene::{shade, Scene};
use geom::{DVec3, Rect};
use geometry::{Bins, PixBox, Projector, TetRec};
use rayon::prelude::*;
use std::time::Instant;

/// The reference backend (`--backend reference`).
#[derive(Debug, Default)]
pub struct ReferenceBackend;

impl ReferenceBackend {
    pub fn new() -> Self {
        ReferenceBackend
    }
}

/// Transmittance below which a ray stops.
const MIN_TRANSMITTANCE: f64 = 1e-6;

fn dv(p: [f32; 3]) -> DVec3 {
    DVec3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]))
}

/// Everything per frame that does not depend on the pixel.
struct Frame<'a> {
    scene: &'a Scene,
    view: &'a FrameView,
    tets: Vec<Option<TetRec>>,
    tet_bins: Bins,
    tri_bins: Bins,
    table: Option<integrate::FineTable>,
    proj: Projector,
    view_dir: DVec3,
    /// The lines on the frame's sample grid.
    lines: Vec<ScreenLine>,
}

/// The nearest line at a pixel: its h (see [`crate::cpu_pt::frame`]) and unlit colour.
type LineHit = Option<(f32, [f32; 3])>;

/// What one ray gives.
struct Sample {
    rgba: [f32; 4],
    depth: f32,
}

impl Frame<'_> {
    /// The nearest line at each pixel of `tile` (row-major), z-buffered in line order.
    fn line_hits(&self, tile: Rect) -> Vec<LineHit> {
        let w = tile.w as usize;
        let mut hits: Vec<LineHit> = vec![None; tile.area() as usize];
        let rows = (tile.y as i32, (tile.bottom() - 1) as i32);
        let cols = (tile.x as i32, (tile.right() - 1) as i32);
        for l in &self.lines {
            l.cover(rows, cols, |x, y, h, rgb| {
                let k = (y - rows.0) as usize * w + (x - cols.0) as usize;
                if hits[k].is_none_or(|(old, _)| h > old) {
                    hits[k] = Some((h, rgb));
                }
            });
        }
        hits
    }

    fn ray(&self, wx: f64, wy: f64, line: LineHit) -> Sample {
        let cam = &self.view.camera;
        let (o, dir) = cam.wall_ray(self.view.wall_width, self.view.wall_height, wx, wy);
        let cos = dir.dot(self.view_dir).max(1e-12);
        let t_near = self.proj.near / cos;
        let mut t_far = self.proj.far / cos;
        let (x, y) = (wx.floor() as i64, wy.floor() as i64);

        // opaque: the nearest hit
        let op = &self.scene.opaque;
        let mut hit: Option<(f64, [f32; 3])> = None;
        for &i in self.tri_bins.at(x, y) {
            let [a, b, c] = op.triangles[i as usize].map(|k| k as usize);
            let (pa, pb, pc) = (dv(op.points[a]), dv(op.points[b]), dv(op.points[c]));
            let Some((t, u, v)) = geometry::ray_triangle(o, dir, pa, pb, pc) else {
                continue;
            };
            if t < t_near || t > t_far || hit.is_some_and(|h| t >= h.0) {
                continue;
            }
            let w = [(1.0 - u - v) as f32, u as f32, v as f32];
            let col = [0, 1, 2]
                .map(|k| w[0] * op.colors[a][k] + w[1] * op.colors[b][k] + w[2] * op.colors[c][k]);
            let n = (pb - pa).cross(pc - pa).normalize_or_zero();
            hit = Some((t, shade(col, n.dot(-dir) as f32)));
        }
        if let Some((h, rgb)) = line {
            // h is 1/w (perspective) or −w (parallel), w the view depth t·cos.
            let w = if self.view.camera.parallel {
                -f64::from(h)
            } else {
                1.0 / f64::from(h)
            };
            let t = w / cos;
            if hit.is_none_or(|h| t < h.0) {
                hit = Some((t, rgb));
            }
        }
        if let Some((t, _)) = hit {
            t_far = t;
        }

        // volume
        let mut acc = [0.0f64; 3];
        let mut trans = 1.0f64;
        if let Some(table) = &self.table {
            let mut segs: Vec<(f64, f64, f64, f64)> = Vec::new();
            for &i in self.tet_bins.at(x, y) {
                let Some(rec) = &self.tets[i as usize] else {
                    continue;
                };
                let Some((t0, t1)) = rec.intersect(o, dir) else {
                    continue;
                };
                let (t0, t1) = (t0.max(t_near), t1.min(t_far));
                if t1 > t0 {
                    segs.push((t0, t1, rec.scalar(o + dir * t0), rec.scalar(o + dir * t1)));
                }
            }
            segs.sort_by(|a, b| a.0.total_cmp(&b.0));
            for (t0, t1, sf, sb) in segs {
                let r = integrate::segment(table, t1 - t0, sf, sb);
                for (a, c) in acc.iter_mut().zip(r.rgb) {
                    *a += trans * c;
                }
                trans *= 1.0 - r.alpha;
                if trans < MIN_TRANSMITTANCE {
                    break;
                }
            }
        }
        let mut depth = 1.0f32;
        if let Some((t, col)) = hit {
            for (a, c) in acc.iter_mut().zip(col) {
                *a += trans * f64::from(c);
            }
            trans = 0.0;
            let pe = self.proj.view.transform_point3(o + dir * t);
            let c = self.proj.proj * pe.extend(1.0);
            depth = (c.z / c.w).clamp(0.0, 1.0) as f32;
        }
        Sample {
            rgba: [
                acc[0] as f32,
                acc[1] as f32,
                acc[2] as f32,
                (1.0 - trans) as f32,
            ],
            depth,
        }
    }
}

fn union_box(boxes: &[Option<PixBox>]) -> Option<PixBox> {
    boxes.iter().flatten().copied().reduce(|a, b| {
        [
            a[0].min(b[0]),
            a[1].min(b[1]),
            a[2].max(b[2]),
            a[3].max(b[3]),
        ]
    })
}

/// The whole pixels of `tile` that the continuous box `b` touches.
fn footprint_in(tile: Rect, b: Option<PixBox>) -> Option<Rect> {
    let b = b?;
    let x0 = b[0].floor().max(-1e15) as i64;
    let y0 = b[1].floor().max(-1e15) as i64;
    let x1 = b[2].ceil().min(1e15) as i64;
    let y1 = b[3].ceil().min(1e15) as i64;
    Rect::new(x0, y0, x1 - x0, y1 - y0).intersect(&tile)
}

impl Backend for ReferenceBackend {
    fn name(&self) -> &'static str {
        "reference"
    }

    fn render(
        &mut self,
        scene: &Scene,
        view: &FrameView,
    ) -> Result<(Vec<TileImage>, RenderTimings), RenderError> {
        scene.validate()?;
        view.camera
            .validate()
            .map_err(|e| RenderError::Invalid(e.to_string()))?;
        if let Some(t) = view.tiles.iter().find(|t| t.is_empty()) {
            return Err(RenderError::Invalid(format!("empty tile {t:?}")));
        }
        let start = Instant::now();
        let cam = &view.camera;
        let (near, far) = view.near_far(&scene.bounds());
        let wall = Rect::new(
            0,
            0,
            i64::from(view.wall_width),
            i64::from(view.wall_height),
        );
        let proj = Projector {
            view: cam.view_matrix(),
            proj: cam.tile_projection(view.wall_width, view.wall_height, wall, near, far),
            wall_w: f64::from(view.wall_width.max(1)),
            wall_h: f64::from(view.wall_height.max(1)),
            near,
            far,
        };
        let region = view.tiles.iter().fold(Rect::default(), |a, t| a.union(t));
        let piece = &scene.piece;
        let draw_volume = scene.volume && !piece.tets.is_empty();
        let (tets, tet_boxes): (Vec<Option<TetRec>>, Vec<Option<PixBox>>) = if draw_volume {
            piece
                .tets
                .par_iter()
                .map(|t| {
                    let p = t.map(|i| dv(piece.points[i as usize]));
                    let s = t.map(|i| f64::from(piece.scalars[i as usize]));
                    let rec = geometry::tet_record(*t, p, s);
                    let bx = rec.and_then(|_| proj.footprint(&p));
                    (rec, bx)
                })
                .unzip()
        } else {
            (Vec::new(), Vec::new())
        };
        let op = &scene.opaque;
        let tri_boxes: Vec<Option<PixBox>> = op
            .triangles
            .par_iter()
            .map(|t| proj.footprint(&t.map(|i| dv(op.points[i as usize]))))
            .collect();
        let lines = if op.lines.is_empty() {
            Vec::new()
        } else {
            let grid = FrameGeom::new(
                proj.view,
                proj.proj,
                cam.parallel,
                (view.wall_width, view.wall_height),
                1.0,
                near,
                far,
            )?;
            op.lines
                .iter()
                .filter_map(|l| {
                    let p = l.map(|i| view_point(&grid, op.points[i as usize]));
                    ScreenLine::new(p, l.map(|i| op.colors[i as usize]), &grid)
                })
                .collect()
        };
        let line_boxes: Vec<Option<PixBox>> = lines
            .iter()
            .map(|l| {
                let b = l.samples().map(f64::from);
                Some([b[0], b[1], b[2] + 1.0, b[3] + 1.0])
            })
            .collect();
        let tet_bins = Bins::build(region, &tet_boxes);
        let tri_bins = Bins::build(region, &tri_boxes);
        let all_box = union_box(&[
            union_box(&tet_boxes),
            union_box(&tri_boxes),
            union_box(&line_boxes),
        ]);
        let table = draw_volume
            .then(|| integrate::FineTable::new(&scene.tf, f64::from(scene.unit_distance)));
        let (_, _, back) = cam.frame();
        let frame = Frame {
            scene,
            view,
            tets,
            tet_bins,
            tri_bins,
            table,
            proj,
            view_dir: -back,
            lines,
        };
        let sort_s = start.elapsed().as_secs_f64();

        let start = Instant::now();
        let mut images = Vec::with_capacity(view.tiles.len());
        for &tile in &view.tiles {
            let w = tile.w as usize;
            let line_hits = frame.line_hits(tile);
            let samples: Vec<Sample> = line_hits
                .into_par_iter()
                .enumerate()
                .map(|(k, line)| {
                    let wx = (tile.x + (k % w) as i64) as f64 + 0.5;
                    let wy = (tile.y + (k / w) as i64) as f64 + 0.5;
                    frame.ray(wx, wy, line)
                })
                .collect();
            images.push(TileImage {
                rect: tile,
                color: samples.iter().map(|s| s.rgba).collect(),
                depth: samples.iter().map(|s| s.depth).collect(),
                footprint: footprint_in(tile, all_box),
            });
        }
        let timings = RenderTimings {
            sort_s,
            classify_s: 0.0,
            raster_s: start.elapsed().as_secs_f64(),
            readback_s: 0.0,
        };
        Ok((images, timings))
    }
}
