//! Native CPU ray-walking backend (`cpu-ray`): one ray per sample, walked from tet to tet
//! through shared faces (Garrity 1990; Bunyk, Kaufman and Silva 1997), with cpu-pt's
//! pre-integrated colour for linear scalars, its opaque pass and its optical model.
//!
//! # Algorithm
//! Per scene (cached on [`Scene::generation`] and the piece's sizes; [`topology`]): face
//! adjacency and a 96-byte record per tet (four outward face planes shared bit for bit with
//! the neighbours, the linear scalar, the four neighbours), built in parallel.
//!
//! Per frame, for all tiles at once ([`frame`]): the boundary faces seen from outside and
//! the near plane's cross-sections of the tets it cuts become entry polygons ([`entry`]),
//! binned into bands of rows. Each band (a rayon task owning its pixels) z-buffers the opaque
//! triangles and lines with cpu-pt's opaque pass, rasterizes its entries conservatively into
//! per-sample lists sorted by t, and walks each sample front to back ([`walk`]): exact
//! segments from face to face, cut at the opaque surface and the far plane, colour and
//! opacity from cpu-pt's [`PreTable`], early termination at cpu-pt's
//! [`crate::cpu_pt::raster::SATURATED`], a step limit per ray.
//!
//! Unlike projected tetrahedra there is no visibility sort and no per-tet setup per frame:
//! the order along each ray is exact for any mesh, conforming or not (a ray leaving through
//! an unmatched face re-enters through the next entry on its list).
//!
//! # Speed
//! A band walks its samples in blocks of 16 columns (the rays of a block cross a narrow pencil
//! of tets). With AVX2 (`soa`) eight rays share one vector state: each step transposes the
//! eight current records into per-face vectors, picks every lane's exit face, shades the
//! eight segments with cpu-pt's AVX2 segment and composites them; only lanes that finish or
//! leave the mesh drop to the scalar code, for their next entry or a new ray. Two groups of
//! eight are in flight so that one's loads overlap the other's arithmetic. The scalar walk
//! elsewhere gives the same image bit for bit ([`CpuRayBackend::set_simd`]). Measured on
//! this machine (`ray_rate` example, 800×800, camera reset, CPU time): about 0.7 of cpu-pt's
//! frame on synthetic:60 (1.08 M tets, 36 M fragments) and under half of it on synthetic:100
//! (5 M tets, 54 M fragments): its cost follows the fragments, not the tets.
//!
//! Only the samples inside the box of the frame's entry polygons and opaque geometry are
//! banded ([`frame`]): a rank's piece covers part of the wall, and the per-sample fixed costs
//! (band buffers, entry lists, output) are not paid over the rest. [`rates`] measures the raw
//! walk rate (a trivial body: steps/s of exits, moves and compositing without the
//! pre-integrated shading) and the per-frame setup alone (no walk), beside the real frame.
//!
//! The bands' buffers (opaque pass, entry lists, walk order) and the bins are kept across
//! frames (`pool`); a band without opaque geometry sets none of the opaque pass's buffers;
//! the bands write straight into the tile images' rows, so a frame allocates only its tile
//! images. All of a frame is in its [`RenderTimings`]: checks, camera and topology upkeep
//! (a rebuild included) as `classify_s` with the entry polygons, the bands and the output as
//! `raster_s`. The topologies of the last two pieces drawn are kept (a reduced frame's
//! stand-in and the full piece take turns without rebuilding).
//!
//! # Level of detail
//! [`CpuRayBackend::set_resolution_scale`] renders on a coarser sample grid shared by all
//! tiles and reconstructs bilinearly ([`output`]), as cpu-pt does.

pub mod entry;
pub mod frame;
pub mod output;
mod pool;
pub mod rates;
#[cfg(target_arch = "x86_64")]
mod soa;
pub mod topology;
pub mod walk;

use crate::backend::{Backend, FrameView, RenderError, RenderTimings, TileImage};
use crate::cpu_pt::frame::FrameGeom;
use crate::cpu_pt::table::TableCache;
use crate::scene::Scene;
pub use frame::RayStats;
use frame::RayVolume;
use geom::Rect;
use std::time::Instant;
use topology::Topology;
pub use walk::{WalkBody, WalkMode};

/// Default rows per band.
const BAND_ROWS: usize = 16;

/// Topologies kept: the scene's and a reduced frame's stand-in.
const TOPOLOGIES: usize = 2;

/// The topology of one piece and what it was built from.
#[derive(Debug)]
struct CachedTopology {
    generation: u64,
    sizes: (usize, usize),
    topo: Topology,
}

/// The native CPU ray-walking backend.
#[derive(Debug)]
pub struct CpuRayBackend {
    scale: f32,
    band_rows: usize,
    /// The pre-integration table of the scene's transfer function and unit distance.
    table: TableCache,
    /// The topologies of the last [`TOPOLOGIES`] scenes drawn, the current one last (a
    /// reduced frame's stand-in and the full scene take turns without rebuilding).
    topo: Vec<CachedTopology>,
    last: RayStats,
    build_s: f64,
    builds: u64,
    mode: WalkMode,
    /// Band buffers and bins kept across frames.
    pool: pool::Pool,
}

impl Default for CpuRayBackend {
    fn default() -> Self {
        Self::new()
    }
}

impl CpuRayBackend {
    pub fn new() -> Self {
        CpuRayBackend {
            scale: 1.0,
            band_rows: BAND_ROWS,
            table: TableCache::default(),
            topo: Vec::new(),
            last: RayStats::default(),
            build_s: 0.0,
            builds: 0,
            mode: WalkMode::default(),
            pool: pool::Pool::default(),
        }
    }

    /// Renders on a grid of `scale` samples per pixel and axis (0 < scale ≤ 1) and
    /// reconstructs the tiles bilinearly.
    pub fn set_resolution_scale(&mut self, scale: f32) -> Result<(), RenderError> {
        self.scale = crate::backend::check_resolution_scale(scale)?;
        Ok(())
    }

    pub fn resolution_scale(&self) -> f32 {
        self.scale
    }

    /// Whether the walk may use AVX2 where the CPU has it (default true); off, every step is
    /// scalar. The images are the same bit for bit.
    pub fn set_simd(&mut self, on: bool) {
        self.mode.simd = on;
    }

    /// What the walk does per segment (default [`WalkBody::Full`]; the others measure the
    /// raw rates, see [`rates`]).
    pub fn set_walk_body(&mut self, body: WalkBody) {
        self.mode.body = body;
    }

    pub fn walk_mode(&self) -> WalkMode {
        self.mode
    }

    /// Rows of one band, the unit of parallel work (default 16).
    pub fn set_band_rows(&mut self, rows: usize) {
        self.band_rows = rows.max(1);
    }

    /// Work counts of the last frame rendered.
    pub fn last_stats(&self) -> RayStats {
        self.last
    }

    /// Topologies built so far (a scene whose generation or sizes changed needs one, unless it
    /// is one of the last two pieces drawn and unchanged).
    pub fn topology_builds(&self) -> u64 {
        self.builds
    }

    /// Seconds the last (re)build of the piece's topology took (0 before the first).
    pub fn last_build_seconds(&self) -> f64 {
        self.build_s
    }

    /// Makes the topology of the scene's piece the current one (the last of `topo`): a cached
    /// one of the same generation and sizes, else a new build (dropping the older ones).
    fn refresh_topology(&mut self, scene: &Scene) {
        let p = &scene.piece;
        let sizes = (p.points.len(), p.tets.len());
        let fits = |c: &CachedTopology| c.generation == scene.generation && c.sizes == sizes;
        if let Some(k) = self.topo.iter().position(fits) {
            let c = self.topo.remove(k);
            self.topo.push(c);
            return;
        }
        // One of the same sizes is this piece before a change: stale, and dropped first (so
        // that a change of the scene never holds two topologies of one piece).
        self.topo.retain(|c| c.sizes != sizes);
        if self.topo.len() >= TOPOLOGIES {
            self.topo.remove(0);
        }
        let t = Instant::now();
        let topo = Topology::build(&p.points, &p.scalars, &p.tets);
        self.build_s = t.elapsed().as_secs_f64();
        self.builds += 1;
        self.topo.push(CachedTopology {
            generation: scene.generation,
            sizes,
            topo,
        });
    }
}

impl Backend for CpuRayBackend {
    fn name(&self) -> &'static str {
        "cpu-ray"
    }

    fn set_resolution_scale(&mut self, scale: f32) -> bool {
        CpuRayBackend::set_resolution_scale(self, scale).is_ok()
    }

    fn render(
        &mut self,
        scene: &Scene,
        view: &FrameView,
    ) -> Result<(Vec<TileImage>, RenderTimings), RenderError> {
        // All of the frame is accounted: checks, camera and cached-state upkeep as setup
        // (classify), the tiles' output as raster.
        let start = Instant::now();
        scene.validate()?;
        view.check_tiles()?;
        // The scene's bounds (a pass over its points) only where the view sets no range.
        let (near, far) = match view.near_far {
            Some(nf) => nf,
            None => view.near_far(&scene.bounds()),
        };
        let (ww, wh) = (view.wall_width, view.wall_height);
        let cam = &view.camera;
        let proj = cam.tile_projection(ww, wh, Rect::new(0, 0, ww.into(), wh.into()), near, far);
        let scale = f64::from(self.scale);
        let fg = FrameGeom::new(
            cam.view_matrix(),
            proj,
            cam.parallel,
            (ww, wh),
            scale,
            near,
            far,
        )?;
        // Face slots (4 per tet) and tet indices are u32.
        if scene.piece.tets.len() > (u32::MAX / 4) as usize {
            return Err(RenderError::Invalid(format!(
                "{} tets in one piece: cpu-ray takes at most {}",
                scene.piece.tets.len(),
                u32::MAX / 4
            )));
        }
        let draw_volume = scene.volume && !scene.piece.tets.is_empty();
        if draw_volume {
            self.refresh_topology(scene);
        }
        let table = match draw_volume {
            true => Some(self.table.get(&scene.tf, scene.unit_distance)?),
            false => None,
        };
        let range = scene.tf.range();
        let volume = match (table, self.topo.last()) {
            (Some(table), Some(c)) => Some(RayVolume {
                piece: &scene.piece,
                topo: &c.topo,
                table,
                range: (range.0 as f32, range.1 as f32),
            }),
            _ => None,
        };
        let grids: Vec<output::SampleRect> = view
            .tiles
            .iter()
            .map(|t| output::samples_for(t, scale))
            .collect();
        let t_frame = Instant::now();
        let (pixels, mut timings, stats) = frame::render(
            volume,
            &scene.opaque,
            &fg,
            &grids,
            self.band_rows,
            self.mode,
            &mut self.pool,
        )?;
        self.last = stats;
        timings.classify_s += (t_frame - start).as_secs_f64();
        let t0 = Instant::now();
        let tiles = view
            .tiles
            .iter()
            .zip(grids)
            .zip(pixels)
            .map(|((t, g), px)| output::tile_image(*t, g, px, scale))
            .collect();
        timings.raster_s += t0.elapsed().as_secs_f64();
        Ok((tiles, timings))
    }
}
