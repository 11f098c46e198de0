//! Native CPU projected-tetrahedra backend (`cpu-pt`): every tet's exact ray segments,
//! rasterized in software on all cores (rayon), with pre-integrated colour for linear scalars.
//!
//! # Algorithm (one frame, for all tiles at once)
//! 1. Transform the points to view space and onto the sample grid (parallel).
//! 2. Classify the tets (parallel, in mesh order): drop those behind the eye, beyond the far
//!    plane, outside every tile, covering no sample centre, or whose scalar range has zero
//!    opacity; key the rest by the squared distance from the eye to the centroid
//!    (perspective-correct; the view depth for parallel projection).
//! 3. Bin them into bands of rows of each tile (32 rows by default); each band radix-sorts its
//!    own keys. Sorting per band instead of once globally keeps a band's tets — a slab of the
//!    mesh — and their vertices in cache while it renders (measured: about 25% less CPU time
//!    than one global sort followed by binning in order); the work is still done once per
//!    frame whatever the number of tiles.
//! 4. Each band (a rayon task that owns its pixels: no atomics) first z-buffers the opaque
//!    triangles (Lambert plus ambient headlight, [`crate::scene::shade`]) and lines
//!    ([`lines`], unlit, one sample wide), then composites its
//!    tets front to back. For each sample it computes the tet's ray segment exactly from the
//!    four face planes (see [`tet`]) — instead of Shirley–Tuchman triangles, which this is
//!    equivalent to but exact per pixel — clamped to the near plane (cells crossing it, the eye
//!    inside the mesh) and to the opaque surface (the segment is cut at it). Colour and opacity
//!    come from the cumulative pre-integration tables of [`table`]. Early ray termination at
//!    α ≥ [`raster::SATURATED`]. Per tet, the entry/exit face pairs that bound each row's
//!    silhouette span are set up once ([`tet::SpanPair`]); the spans are cut into runs of
//!    at most eight samples ([`raster::Chunk`]) and up to two runs — of the same row or of
//!    two rows, split where the lanes run out — go through the body per 8-lane AVX2 vector
//!    ([`simd`], run-time detected, bit-for-bit the scalar body of [`raster::full_row`],
//!    which other CPUs use), so the short rows of small tets still fill the lanes. A face seen edge-on (the rays in its
//!    plane: axis views of grids) has no depth along the rays; it bounds the span as an exact
//!    2-D edge instead, which gives each sample on it to one of the two tets sharing it
//!    ([`edge`]).
//! 5. The band then writes its finished rows straight into the tile image. Per-pixel work is
//!    kept to the box its items' sample boxes cover: a band nothing touches is written empty
//!    without band work, and the footprint is gathered while the rows are written. Band
//!    buffers, bins and key lists live in a pool kept across frames (so are ray lengths while
//!    the rays stay the same); a frame allocates nothing big but the tile images it returns.
//!
//! # Raw rates
//! [`CpuPtBackend::set_raster_mode`] swaps the per-pixel body for a trivial one or none, and
//! [`rates::measure`] times the three on one scene: the setup rate (tets/s, body skipped), the
//! fill rate (samples/s of the trivial body) and the real frame's ratio to what they predict
//! (the `raster_rate` program of `tools` prints them).
//!
//! # Limits
//! The centroid-distance order is exact for many meshes but not all (no visibility sort by
//! centroids is: long thin or very different-sized neighbours can be misordered); a misordered
//! pair of adjacent tets swaps two short segments of similar colour, a small error. An exact
//! MPVONC-style topological sort needs face adjacency and fails on cycles; not done here.
//! Lines of the opaque mesh are drawn one sample wide, unlit, as Vulkan's strict lines ([`lines`]).
//!
//! # Level of detail
//! [`CpuPtBackend::set_resolution_scale`] renders on a coarser sample grid (scale s in 0..1:
//! one sample per 1/s pixels, on a grid shared by all tiles) and upsamples bilinearly
//! (premultiplied colour; nearest depth), so tiles still stitch exactly.
//! [`CpuPtBackend::set_frame_budget`] picks the scale (1, ½, ¼) from the last frame's time.

pub mod edge;
pub mod frame;
pub mod lines;
pub mod opaque;
pub mod pipeline;
pub mod raster;
pub mod rates;
pub mod simd;
pub mod sort;
pub mod table;
pub mod tet;
mod upscale;

use crate::backend::{Backend, FrameView, RenderError, RenderTimings, TileImage};
use crate::scene::Scene;
use frame::FrameGeom;
use geom::Rect;
pub use pipeline::FrameStats;
use pipeline::{FrameInput, GridImage, GridRect, Pool, Volume};
pub use raster::{PixelBody, RasterMode};
use table::TableCache;

/// The lowest resolution scale automatic level of detail picks.
pub const MIN_AUTO_SCALE: f32 = 0.25;

/// Default rows per band.
const BAND_ROWS: usize = 32;

/// The native CPU projected-tetrahedra backend.
#[derive(Debug)]
pub struct CpuPtBackend {
    scale: f32,
    band_rows: usize,
    /// The pre-integration table of the scene's transfer function and unit distance.
    table: TableCache,
    last: FrameStats,
    /// Frame-time budget in seconds for automatic level of detail.
    budget: Option<f64>,
    mode: RasterMode,
    /// Band buffers and per-frame lists, kept across frames.
    pool: Pool,
    /// Sample-grid images of reduced-resolution frames, kept across frames.
    grids: Vec<GridImage>,
}

impl Default for CpuPtBackend {
    fn default() -> Self {
        Self::new()
    }
}

impl CpuPtBackend {
    pub fn new() -> Self {
        CpuPtBackend {
            scale: 1.0,
            band_rows: BAND_ROWS,
            table: TableCache::default(),
            last: FrameStats::default(),
            budget: None,
            mode: RasterMode::default(),
            pool: Pool::default(),
            grids: Vec::new(),
        }
    }

    /// The per-pixel body and SIMD use (default: the real body, SIMD where the CPU has AVX2).
    /// Anything but [`PixelBody::Full`] renders wrong images on purpose: it measures the raw
    /// setup and fill rates.
    pub fn set_raster_mode(&mut self, mode: RasterMode) {
        self.mode = mode;
    }

    pub fn raster_mode(&self) -> RasterMode {
        self.mode
    }

    /// Automatic level of detail: after each frame, halve the resolution scale (down to
    /// [`MIN_AUTO_SCALE`]) when the frame took longer than `seconds`, double it (up to 1) when
    /// it took less than a fifth of it (a frame at double resolution costs about 4×). None
    /// turns it off and leaves the scale where it is.
    pub fn set_frame_budget(&mut self, seconds: Option<f64>) {
        self.budget = seconds.filter(|s| *s > 0.0 && s.is_finite());
    }

    fn adapt_scale(&mut self, frame_s: f64) {
        let Some(budget) = self.budget else { return };
        if frame_s > budget && self.scale > MIN_AUTO_SCALE {
            self.scale = (self.scale * 0.5).max(MIN_AUTO_SCALE);
        } else if frame_s < budget / 5.0 && self.scale < 1.0 {
            self.scale = (self.scale * 2.0).min(1.0);
        }
    }

    /// Work counts of the last frame rendered.
    pub fn last_stats(&self) -> FrameStats {
        self.last
    }

    /// Renders on a grid of `scale` samples per pixel and axis (1, ½, ¼, …; 0 < scale ≤ 1)
    /// and upsamples: the level of detail for interaction.
    pub fn set_resolution_scale(&mut self, scale: f32) -> Result<(), RenderError> {
        self.scale = crate::backend::check_resolution_scale(scale)?;
        Ok(())
    }

    pub fn resolution_scale(&self) -> f32 {
        self.scale
    }

    /// Rows of one band, the unit of parallel work (default 32).
    pub fn set_band_rows(&mut self, rows: usize) {
        self.band_rows = rows.max(1);
    }

    /// Checks the scene and view, readies the table and calls `f` with the frame's input, the
    /// pool and the reduced-resolution grid images.
    fn with_frame<R>(
        &mut self,
        scene: &Scene,
        view: &FrameView,
        f: impl FnOnce(&FrameInput<'_>, &mut Pool, &mut Vec<GridImage>) -> Result<R, RenderError>,
    ) -> Result<R, RenderError> {
        scene.validate()?;
        view.check_tiles()?;
        let (near, far) = view.near_far(&scene.bounds());
        let cam = &view.camera;
        let wall = Rect::new(0, 0, view.wall_width.into(), view.wall_height.into());
        let proj = cam.tile_projection(view.wall_width, view.wall_height, wall, near, far);
        let scale = self.scale as f64;
        let geom = FrameGeom::new(
            cam.view_matrix(),
            proj,
            cam.parallel,
            (view.wall_width, view.wall_height),
            scale,
            near,
            far,
        )?;
        let table = self.table.get(&scene.tf, scene.unit_distance)?;
        let range = scene.tf.range();
        let range = (range.0 as f32, range.1 as f32);
        let volume = scene.volume.then_some(Volume {
            points: &scene.piece.points,
            scalars: &scene.piece.scalars,
            tets: &scene.piece.tets,
            table,
            range,
        });
        let grids: Vec<GridRect> = view.tiles.iter().map(|t| grid_rect(t, scale)).collect();
        let input = FrameInput {
            volume,
            opaque: &scene.opaque,
            geom,
            tiles: &grids,
            band_rows: self.band_rows,
            mode: self.mode,
        };
        f(&input, &mut self.pool, &mut self.grids)
    }
}

/// The sample-grid rectangle that bilinear upsampling of `tile` at `scale` needs.
fn grid_rect(tile: &Rect, scale: f64) -> GridRect {
    if scale == 1.0 {
        return GridRect {
            x0: tile.x as i32,
            y0: tile.y as i32,
            w: tile.w.max(0) as usize,
            h: tile.h.max(0) as usize,
        };
    }
    let lo = |a: i64| ((a as f64 + 0.5) * scale - 0.5).floor() as i32;
    let hi = |a: i64, n: i64| ((((a + n) as f64) - 0.5) * scale - 0.5).ceil() as i32;
    let (x0, y0) = (lo(tile.x), lo(tile.y));
    GridRect {
        x0,
        y0,
        w: (hi(tile.x, tile.w) - x0 + 1).max(0) as usize,
        h: (hi(tile.y, tile.h) - y0 + 1).max(0) as usize,
    }
}

impl Backend for CpuPtBackend {
    fn set_resolution_scale(&mut self, scale: f32) -> bool {
        CpuPtBackend::set_resolution_scale(self, scale).is_ok()
    }

    fn name(&self) -> &'static str {
        "cpu-pt"
    }

    fn render(
        &mut self,
        scene: &Scene,
        view: &FrameView,
    ) -> Result<(Vec<TileImage>, RenderTimings), RenderError> {
        let start = std::time::Instant::now();
        let scale = self.scale as f64;
        let (tiles, timings, stats) = self.with_frame(scene, view, |input, pool, grids| {
            if scale == 1.0 {
                // The grid images are the tile images: render into fresh buffers, moved out.
                let mut images = Vec::with_capacity(view.tiles.len());
                let (timings, stats) = pipeline::render(input, pool, &mut images)?;
                let tiles = view.tiles.iter().zip(images);
                let tiles = tiles.map(|(t, img)| upscale::direct(*t, img)).collect();
                return Ok((tiles, timings, stats));
            }
            let (mut timings, stats) = pipeline::render(input, pool, grids)?;
            let t0 = std::time::Instant::now();
            let tiles = view.tiles.iter().zip(grids.iter());
            let tiles = tiles
                .map(|(t, img)| upscale::upsampled(*t, img, scale))
                .collect();
            timings.raster_s += t0.elapsed().as_secs_f64();
            Ok((tiles, timings, stats))
        })?;
        self.last = stats;
        self.adapt_scale(start.elapsed().as_secs_f64());
        Ok((tiles, timings))
    }
}

#[cfg(test)]
mod tests {
    //! The pooled, skipping, parallel-finishing pipeline against the unpooled one it replaced
    //! ([`pipeline::render_unpooled`]): images bit for bit, footprints against a scan of the
    //! tile image, over a sequence of frames on one backend (so stale pooled buffers would
    //! show).

    use super::*;
    use crate::isosurface::piece_isosurface;
    use crate::reference::scenes::grid_piece;
    use crate::transfer::TransferFunction;
    use crate::OpaqueMesh;
    use geom::camera::Camera;

    /// A blob of scalar in the unit cube (an isosurface at 0.5 inside), the volume's colour
    /// map, and lines along two cube edges.
    fn blob_scene(n: usize, volume: bool, iso: bool) -> Scene {
        let piece = grid_piece(n, [0.0; 3], [1.0; 3], |p| {
            let d = [p[0] - 0.45, p[1] - 0.55, p[2] - 0.5];
            (1.0 - 1.2 * (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()).max(0.0)
        });
        let mut opaque = if iso {
            piece_isosurface(&piece, 0.5, [0.9, 0.6, 0.2])
        } else {
            OpaqueMesh::default()
        };
        opaque.append(&OpaqueMesh {
            points: vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0]],
            colors: vec![[0.2, 0.9, 0.3]; 3],
            triangles: Vec::new(),
            lines: vec![[0, 1], [1, 2]],
        });
        let mut tf = TransferFunction::default();
        tf.rescale(0.0, 1.0);
        Scene {
            piece,
            opaque,
            tf,
            unit_distance: 0.15,
            volume,
            generation: 1,
        }
    }

    fn camera(scene: &Scene, azimuth: f64, parallel: bool, zoom: f64) -> Camera {
        let mut c = Camera {
            parallel,
            ..Camera::default()
        };
        c.reset(&scene.bounds(), 1.25);
        c.azimuth(azimuth);
        c.elevation(20.0);
        c.zoom(zoom);
        c
    }

    /// A 100×80 wall as 2×2 tiles with 6-pixel mullions (the bottom-right tile cut short).
    fn wall_view(cam: Camera) -> FrameView {
        let tiles = vec![
            Rect::new(0, 0, 47, 37),
            Rect::new(53, 0, 47, 37),
            Rect::new(0, 43, 47, 37),
            Rect::new(53, 43, 30, 37),
        ];
        FrameView::new(cam, 100, 80, tiles)
    }

    /// The frame as the unpooled pipeline renders it (upsampling every pixel).
    fn unpooled(b: &mut CpuPtBackend, scene: &Scene, view: &FrameView) -> Vec<TileImage> {
        let scale = b.resolution_scale() as f64;
        let grids = b
            .with_frame(scene, view, |input, _, _| pipeline::render_unpooled(input))
            .expect("renders");
        let tiles = view.tiles.iter().zip(grids);
        tiles
            .map(|(t, mut g)| {
                if scale == 1.0 {
                    return upscale::direct(*t, g);
                }
                g.footprint = g.rect.samples();
                upscale::upsampled(*t, &g, scale)
            })
            .collect()
    }

    /// Renders `view` of `scene` with `b` and checks it against the unpooled pipeline; returns
    /// the pixels with some colour, summed over the tiles.
    fn check(b: &mut CpuPtBackend, scene: &Scene, view: &FrameView, what: &str) -> usize {
        let (got, _) = b.render(scene, view).expect("renders");
        let stats = b.last_stats();
        let want = unpooled(b, scene, view);
        assert_eq!(got.len(), want.len(), "{what}");
        let mut colored = 0;
        for (k, (g, w)) in got.iter().zip(&want).enumerate() {
            assert_eq!(g.rect, w.rect, "{what} tile {k}");
            let n = (g.rect.w * g.rect.h) as usize;
            assert_eq!((g.color.len(), g.depth.len()), (n, n), "{what} tile {k}");
            let bits = |c: &[[f32; 4]]| {
                c.iter()
                    .flat_map(|p| p.map(f32::to_bits))
                    .collect::<Vec<_>>()
            };
            let dbits = |d: &[f32]| d.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert!(
                bits(&g.color) == bits(&w.color),
                "{what} tile {k}: colour differs"
            );
            assert!(
                dbits(&g.depth) == dbits(&w.depth),
                "{what} tile {k}: depth differs"
            );
            assert_eq!(
                g.footprint,
                upscale::scan_tile(g),
                "{what} tile {k}: footprint"
            );
            assert_eq!(
                w.footprint,
                upscale::scan_tile(w),
                "{what} tile {k}: unpooled footprint"
            );
            colored += g.color.iter().filter(|c| c[3] > 0.0).count();
        }
        assert_eq!(b.last_stats(), stats, "{what}: stats");
        colored
    }

    #[test]
    fn pooled_frames_equal_the_unpooled_pipeline_bit_for_bit() {
        let full = blob_scene(7, true, true);
        let iso = blob_scene(7, false, true);
        let vol = blob_scene(7, true, false);
        let mut b = CpuPtBackend::new();
        b.set_band_rows(8);
        let cam = camera(&full, 30.0, false, 1.0);
        let single = FrameView::single(cam, 90, 70);
        // The same camera twice (ray lengths reused), then other scenes over stale buffers.
        let a = check(&mut b, &full, &single, "volume and isosurface");
        assert!(a > 1000, "{a} coloured pixels");
        assert_eq!(check(&mut b, &full, &single, "again"), a);
        let i = check(&mut b, &iso, &single, "isosurface only");
        assert!(i > 300 && i < a, "{i} coloured pixels");
        check(&mut b, &vol, &single, "volume only");
        check(&mut b, &full, &wall_view(cam), "2x2 wall");
        // Zoomed in: the mesh fills the tiles and crosses their edges.
        check(
            &mut b,
            &full,
            &wall_view(camera(&full, 75.0, false, 2.5)),
            "zoomed wall",
        );
        check(
            &mut b,
            &vol,
            &FrameView::single(camera(&vol, 10.0, true, 1.3), 64, 64),
            "parallel",
        );
        // Looking away: empty tiles, no footprint.
        let mut away = cam;
        away.focal_point = cam.position * 2.0 - cam.focal_point;
        let mut v = FrameView::single(away, 40, 30);
        v.near_far = Some((0.1, 10.0));
        assert_eq!(check(&mut b, &full, &v, "looking away"), 0);
        for scale in [0.5, 0.25] {
            b.set_resolution_scale(scale).expect("scale");
            check(&mut b, &full, &single, &format!("scale {scale}"));
            check(
                &mut b,
                &iso,
                &wall_view(cam),
                &format!("wall at scale {scale}"),
            );
        }
    }
}
