//! `tessera render` and `tessera demo`: read → partition → (render → composite) per frame →
//! tile PNGs, the stitched wall and statistics, on every rank of an MPI job.

use crate::cli::{Mode, OnOff, RenderArgs, SiStrategy, Strategy};
use crate::job::phase;
use crate::output;
use crate::scene_setup::{self as setup, ArraySpec};
use crate::stats::{RankFrame, RankStats, Stats};
use anyhow::{bail, Result};
use comm::Communicator;
use compositor::{ColorFormat, Contribution, Image, MultiTile, SingleImage, TileSpec};
use geom::Rect;
use std::time::Instant;
use wall_config::Wall;

/// Parse `WxH`.
fn parse_size(s: &str) -> Result<(u32, u32)> {
    let bad = || anyhow::anyhow!("--size needs WxH with positive integers, got {s:?}");
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(bad)?;
    let (w, h): (u32, u32) = (
        w.trim().parse().map_err(|_| bad())?,
        h.trim().parse().map_err(|_| bad())?,
    );
    if w == 0 || h == 0 || w > 32768 || h > 32768 {
        return Err(bad());
    }
    Ok((w, h))
}

/// The wall of `--wall` or `--size` (default 800x800).
fn wall_of(a: &RenderArgs) -> Result<Wall> {
    match (&a.wall, &a.size) {
        (Some(p), _) => Ok(wall_config::load(p)?),
        (None, Some(s)) => {
            let (w, h) = parse_size(s)?;
            Ok(wall_config::single(w, h))
        }
        (None, None) => Ok(wall_config::single(800, 800)),
    }
}

/// This rank's piece and what the job learnt making it (read and partitioned, or loaded
/// from a saved partition).
struct Pieces {
    mesh: mesh::TetMesh,
    surface: mesh::Surface,
    tree: partition::KdTree,
    tets_in: u64,
    tets_partitioned: u64,
    data_range: (f64, f64),
    partition_s: f64,
    /// The rendered array's name and the mesh's other arrays, for messages.
    names: Option<(String, Vec<String>)>,
}

/// The compositing options that do not change per frame.
struct Plan {
    over: bool,
    strategy: MultiTile,
    single: SingleImage,
}

fn plan(a: &RenderArgs, tiles: usize) -> Result<Plan> {
    let volume = a.volume == OnOff::On;
    let over = match a.mode {
        Mode::Auto => volume,
        Mode::Over => true,
        Mode::Z if volume => bail!(
            "--mode z cannot composite a translucent volume: add --volume off, or use --mode over"
        ),
        Mode::Z => false,
    };
    let strategy = match a.strategy {
        Some(Strategy::Sequential) => MultiTile::Sequential,
        Some(Strategy::Direct) => MultiTile::Direct,
        Some(Strategy::Reduce) => MultiTile::Reduce,
        None if tiles == 1 => MultiTile::Sequential,
        None => MultiTile::Reduce,
    };
    let single = match a.si_strategy {
        SiStrategy::Auto => SingleImage::Auto,
        SiStrategy::Direct => SingleImage::Direct,
        SiStrategy::Bswap => SingleImage::Bswap,
        SiStrategy::BswapFold => SingleImage::BswapFold,
        SiStrategy::Radixk => SingleImage::RadixK,
        SiStrategy::Tree => SingleImage::Tree,
    };
    if let Some(k) = a.radix_k {
        if k < 2 {
            bail!("--radix-k must be at least 2, got {k}");
        }
    }
    Ok(Plan {
        over,
        strategy,
        single,
    })
}

/// The part of a rendered tile inside its footprint, as a compositor image.
fn contribution(
    tile: usize,
    t: &renderer::TileImage,
    with_depth: bool,
) -> Result<Option<Contribution>> {
    let Some(fp) = t.footprint.and_then(|f| f.intersect(&t.rect)) else {
        return Ok(None);
    };
    let depth = with_depth.then_some(t.depth.as_slice());
    let image = Image::from_region(t.rect, &t.color, depth, fp, ColorFormat::Rgba32F)
        .map_err(anyhow::Error::msg)?;
    Ok(Some(Contribution { tile, image }))
}

/// `tessera render MESH …` (and the demo, which calls it with its own arguments).
pub fn render(mesh_arg: &str, a: &RenderArgs, wall: Option<Wall>) -> Result<()> {
    if a.backend == "help" {
        print!("{}", crate::backends::help());
        return Ok(());
    }
    let comm = crate::job::start_mpi()?;
    let out = run_pipeline(&comm, mesh_arg, a, wall, false)?;
    if comm.rank() == 0 {
        eprintln!("{}", out.summary);
    }
    Ok(())
}

/// A stitched wall: width, height and RGBA8 pixels, rows top first.
pub type WallImage = (u32, u32, Vec<u8>);

/// What a pipeline run hands back: the stitched wall (RGBA8, on rank 0, when asked for or
/// written) and the statistics (complete on rank 0).
pub struct Outcome {
    pub wall: Option<WallImage>,
    /// One line of timing, for rank 0 to print.
    pub summary: String,
    pub frames: usize,
    pub tets_in: u64,
    pub tets_partitioned: u64,
}

/// A prepared pipeline: read, partitioned, with its scene and backend ready; each call of
/// [`Session::frame`] renders and composites one frame for a camera. Every rank holds one and
/// calls its methods in step.
pub struct Session<'c> {
    comm: &'c dyn Communicator,
    wall: Wall,
    plan: Plan,
    scene: renderer::Scene,
    backend: Box<dyn renderer::Backend>,
    /// A backend of its own for reduced frames (made by [`Session::prepare_lod`] with the
    /// stand-in), so that neither backend's scene cache is dropped when the detail changes:
    /// the first full frame after an interaction uploads nothing again.
    coarse_backend: Option<Box<dyn renderer::Backend>>,
    backend_name: String,
    tree: partition::KdTree,
    bounds: geom::Aabb,
    base_camera: geom::camera::Camera,
    tiles: Vec<TileSpec>,
    background: [f32; 4],
    radix_k: Option<usize>,
    /// The coarse stand-in for interaction (see [`crate::lod`]), once [`Session::prepare_lod`]
    /// built it and only where it has fewer tets than the piece.
    coarse: Option<renderer::Piece>,
    /// The scalar each point of the opaque pass is coloured by (None: a colour of its own).
    opaque_scalars: Vec<Option<f64>>,
    /// Tets drawn in a reduced frame, over all ranks (0 before [`Session::prepare_lod`]).
    pub lod_tets: u64,
    /// Tets read, over all ranks.
    pub tets_in: u64,
    /// Tets after partitioning and clipping, over all ranks.
    pub tets_partitioned: u64,
    pub partition_s: f64,
    /// The scalar's range over all ranks (before `--range`).
    pub data_range: (f64, f64),
}

/// How much detail a frame has.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Detail {
    /// The whole piece at the wall's resolution.
    Full,
    /// While the user interacts: the coarse stand-in, at `scale` (0 < scale ≤ 1) of the wall's
    /// resolution.
    Reduced { scale: f64 },
}

/// The bit flipped in [`renderer::Scene::generation`] while the stand-in is swapped in.
const COARSE_GENERATION: u64 = 1 << 63;

/// `tiles` with every rectangle scaled by `scale` about the wall's origin, rounding the edges
/// so that neighbours stay neighbours (at least one pixel each way).
fn scaled_tiles(tiles: &[TileSpec], scale: f64) -> Vec<TileSpec> {
    let sc = |v: i64| (v as f64 * scale).round() as i64;
    tiles
        .iter()
        .map(|t| {
            let r = t.rect;
            let (x, y) = (sc(r.x), sc(r.y));
            TileSpec {
                rect: Rect::new(x, y, (sc(r.x + r.w) - x).max(1), (sc(r.y + r.h) - y).max(1)),
                ..t.clone()
            }
        })
        .collect()
}

/// The opaque pass ([`setup::opaque`]) and the scalar each of its points is coloured by: a
/// file surface's point scalar where it has no colours, an isosurface's value; None for a
/// colour of its own.
fn opaque_with_scalars(
    surface: &mesh::Surface,
    piece: &renderer::Piece,
    isovalues: &[f64],
    tf: &renderer::transfer::TransferFunction,
) -> Result<(renderer::OpaqueMesh, Vec<Option<f64>>)> {
    let mut o = setup::opaque(surface, piece, &[], tf)?;
    let mut by: Vec<Option<f64>> = match (&surface.colors, &surface.scalars) {
        (None, Some(s)) => s.iter().map(|&v| Some(v)).collect(),
        _ => Vec::new(),
    };
    by.resize(o.points.len(), None);
    for &v in isovalues {
        let iso = setup::opaque(&mesh::Surface::default(), piece, &[v], tf)?;
        by.resize(by.len() + iso.points.len(), Some(v));
        o.append(&iso);
    }
    Ok((o, by))
}

/// What one frame took on this rank.
#[derive(Clone, Copy, Debug, Default)]
pub struct FrameTimes {
    /// This rank's own rendering and the conversion of its tiles, before the agreement that
    /// every rank rendered: the wait for slower ranks is not in it, so the ranks' figures show
    /// the load balance.
    pub render_s: f64,
    /// The backend's own stages (sort, classify, raster, readback).
    pub stages: renderer::RenderTimings,
    pub composite_s: f64,
    pub bytes_sent: u64,
    /// Pixels of this rank's screen footprint, over all tiles.
    pub footprint_px: u64,
}

impl<'c> Session<'c> {
    /// Read, partition and set up the scene. `wall` overrides `--wall`/`--size`. Collective.
    pub fn prepare(
        comm: &'c dyn Communicator,
        mesh_arg: &str,
        a: &RenderArgs,
        wall: Option<Wall>,
    ) -> Result<Session<'c>> {
        let (rank, size) = (comm.rank(), comm.size());
        // Options and the wall: the same on every rank, checked collectively all the same.
        let setup = (|| -> Result<_> {
            let wall = match wall.clone() {
                Some(w) => w,
                None => wall_of(a)?,
            };
            wall.check_world(size).map_err(anyhow::Error::msg)?;
            let plan = plan(a, wall.tiles.len())?;
            let background = match &a.background {
                Some(v) => Some(setup::rgb(v, "--background")?),
                None => None,
            };
            let spec = ArraySpec::parse(a.array.as_deref())?;
            if a.frames == 0 {
                bail!("--frames must be at least 1");
            }
            if let Some(dir) = &a.out {
                if rank == 0 {
                    let ids: Vec<usize> = wall.tiles.iter().map(|t| t.id).collect();
                    output::prepare_dir(dir, &output::output_names(&ids))?;
                }
            }
            Ok((wall, plan, background, spec))
        })();
        let (wall, plan, background, spec) = phase(comm, setup)?;

        // A saved partition for this many ranks loads as it is; anything else is read and
        // partitioned.
        use crate::saved::Saved;
        let saved_dir = crate::saved::saved_dir(mesh_arg);
        let (saved, saved_cells, saved_input_tets) = match &saved_dir {
            Some(dir) => {
                let loaded = crate::saved::load(comm, dir).and_then(|l| {
                    let n = l.input_tets;
                    match l.saved {
                        Saved::Piece(..) if !a.surface.is_empty() => bail!("--surface cannot be combined with a saved partition yet: render the original mesh"),
                        Saved::Piece(m, tree) => {
                            let names = setup::scalar_names(&m, &spec);
                            Ok((Some((setup::select_scalar(m, &spec, mesh_arg)?, tree, names)), None, n))
                        }
                        Saved::Other { source_cells } => Ok((None, Some(source_cells), n)),
                    }
                });
                phase(comm, loaded)?
            }
            None => (None, None, None),
        };
        // Read a saved partition's .pvtu when it was saved for another rank count.
        let mesh_arg = &match (&saved_cells, &saved_dir) {
            (Some(_), Some(dir)) => dir.join("partition.pvtu").to_string_lossy().into_owned(),
            _ => mesh_arg.to_string(),
        };
        let pieces = match saved {
            Some((m, tree, names)) => {
                let mut n = [m.tets.len() as u64];
                comm.allreduce_u64(&mut n, comm::ReduceOp::Sum)?;
                let range = setup::global_range(comm, &m)?;
                Pieces {
                    mesh: m,
                    surface: mesh::Surface::default(),
                    tree,
                    tets_in: saved_input_tets.unwrap_or(n[0]),
                    tets_partitioned: n[0],
                    data_range: range,
                    partition_s: 0.0,
                    names,
                }
            }
            None => {
                let read = (|| -> Result<_> {
                    let src =
                        mesh::read::MeshSource::parse(mesh_arg, a.q.clone())?.with_time(a.time);
                    let loaded = crate::progress::while_busy("reading", || {
                        mesh::read::read_share(&src, rank, size)
                    })?;
                    let names = setup::scalar_names(&loaded.mesh, &spec);
                    let mut m = setup::select_scalar(loaded.mesh, &spec, &src.describe())?;
                    if let Some(cells) = saved_cells {
                        // The unit distance counts the original input's cells, not the pieces'.
                        m.source_cells = if rank == 0 { cells } else { 0 };
                    }
                    let surf = if rank == 0 {
                        setup::file_surfaces(a, loaded.surface)?
                    } else {
                        mesh::Surface::default()
                    };
                    Ok((m, surf, names))
                })();
                let (local, surface, names) = phase(comm, read)?;
                let mut tets_in = [local.tets.len() as u64];
                comm.allreduce_u64(&mut tets_in, comm::ReduceOp::Sum)?;
                let data_range = setup::global_range(comm, &local)?;
                let t0 = Instant::now();
                let parted = partition::partition(
                    comm,
                    local,
                    surface,
                    &partition::PartitionOptions { rule: a.cut.into() },
                );
                let parted = phase(comm, parted)?;
                let partition_s = t0.elapsed().as_secs_f64();
                Pieces {
                    mesh: parted.mesh,
                    surface: parted.surface,
                    tree: parted.tree,
                    // A saved partition re-read for another rank count: its input's tets.
                    tets_in: saved_input_tets.unwrap_or(tets_in[0]),
                    tets_partitioned: parted.stats.tets_total,
                    data_range,
                    partition_s,
                    names,
                }
            }
        };
        let Pieces {
            mesh: part_mesh,
            surface: part_surface,
            tree,
            tets_in,
            tets_partitioned,
            data_range,
            partition_s,
            names,
        } = pieces;
        // Rank 0 says why a constant scalar's volume shows nothing (read or saved alike).
        let warning =
            setup::constant_scalar_warning(mesh_arg, names.as_ref(), data_range, a.range.is_some());
        if let (0, Some(w)) = (rank, warning) {
            eprintln!("{w}");
        }

        // The scene.
        let scene = (|| -> Result<_> {
            let range = setup::scalar_range(a, data_range)?;
            let tf = setup::transfer_function(a, range)?;
            let piece = setup::piece(&part_mesh)?;
            let (opaque, by) = opaque_with_scalars(&part_surface, &piece, &a.isosurface, &tf)?;
            Ok((piece, opaque, by, tf))
        })();
        let (piece, opaque, opaque_scalars, tf) = phase(comm, scene)?;
        // The camera frames the volume and the surfaces; ParaView's default unit distance is
        // the volume's own (its data set's bounds).
        let bounds = setup::global_bounds(comm, &[part_mesh.bounds(), part_surface.bounds()])?;
        let unit_distance = match a.unit_distance {
            Some(u) => u,
            None => renderer::transfer::default_unit_distance(
                setup::global_bounds(comm, &[part_mesh.bounds()])?.diagonal(),
                part_mesh.source_cells.max(1),
            ),
        };
        let scene = renderer::Scene {
            piece,
            opaque,
            tf,
            unit_distance: unit_distance as f32,
            volume: a.volume == OnOff::On,
            generation: 1,
        };
        let samples = (wall.viewport.w.max(0) as usize) * (wall.viewport.h.max(0) as usize);
        let backend = crate::backends::create(&a.backend, scene.piece.tets.len(), samples)
            .and_then(|b| {
                scene.validate()?;
                if !(unit_distance > 0.0 && unit_distance.is_finite()) {
                    bail!("--unit-distance must be positive, got {unit_distance}");
                }
                Ok(b)
            });
        let backend = phase(comm, backend)?;
        let base_camera = phase(
            comm,
            setup::camera(a, &bounds, wall.viewport.w as f64 / wall.viewport.h as f64),
        )?;
        let tiles = wall
            .tiles
            .iter()
            .map(|t| TileSpec {
                id: t.id,
                rect: t.viewport,
                display_rank: t.display_rank,
            })
            .collect();
        // --background, else the wall file's (black without --wall).
        let background = background.unwrap_or(wall.background);
        Ok(Session {
            comm,
            wall,
            plan,
            scene,
            backend,
            coarse_backend: None,
            backend_name: a.backend.clone(),
            tree,
            bounds,
            base_camera,
            tiles,
            background: [
                background[0] as f32,
                background[1] as f32,
                background[2] as f32,
                1.0,
            ],
            radix_k: a.radix_k,
            coarse: None,
            opaque_scalars,
            lod_tets: 0,
            tets_in,
            tets_partitioned,
            partition_s,
            data_range,
        })
    }

    /// The camera after `--camera` or the reset and moves of the options.
    pub fn base_camera(&self) -> geom::camera::Camera {
        self.base_camera
    }

    /// Bounds of the whole data set (all ranks).
    pub fn bounds(&self) -> geom::Aabb {
        self.bounds
    }

    pub fn wall(&self) -> &Wall {
        &self.wall
    }

    /// Switch to built-in preset `index` of [`renderer::presets::NAMES`], rescaled to the
    /// current scalar range (the same on every rank).
    pub fn set_preset(&mut self, index: usize) -> Result<()> {
        let name = renderer::presets::NAMES
            .get(index)
            .ok_or_else(|| anyhow::anyhow!("no preset {index}"))?;
        let (lo, hi) = self.scene.tf.range();
        let mut tf = renderer::transfer::TransferFunction::preset(name)?;
        tf.rescale(lo, hi);
        self.scene.tf = tf;
        self.recolor_opaque();
        self.scene.generation += 1;
        Ok(())
    }

    /// Colours isosurfaces and scalar-coloured surfaces by the current transfer function.
    fn recolor_opaque(&mut self) {
        let tf = &self.scene.tf;
        for (c, s) in self
            .scene
            .opaque
            .colors
            .iter_mut()
            .zip(&self.opaque_scalars)
        {
            if let Some(v) = *s {
                *c = tf.color_at(v).map(|x| x as f32);
            }
        }
    }

    /// The transfer function the frames use now.
    pub fn transfer_function(&self) -> &renderer::transfer::TransferFunction {
        &self.scene.tf
    }

    /// Replaces the transfer function (every rank must pass the same one); isosurfaces and
    /// surfaces coloured by the scalar take its colours.
    pub fn set_transfer_function(
        &mut self,
        tf: renderer::transfer::TransferFunction,
    ) -> Result<()> {
        tf.validate()?;
        self.scene.tf = tf;
        self.recolor_opaque();
        self.scene.generation += 1;
        Ok(())
    }

    /// Counts of this rank's point scalars in `bins` equal bins over `range`, summed over all
    /// ranks (points on kd-tree cuts count once per piece). Collective.
    pub fn histogram(&self, bins: usize, range: (f64, f64)) -> Result<Vec<u64>> {
        let n = bins.max(1);
        let mut counts = vec![0u64; n];
        let (lo, hi) = range;
        let span = hi - lo;
        for &s in &self.scene.piece.scalars {
            let s = f64::from(s);
            if !(s >= lo && s <= hi) {
                continue;
            }
            let b = if span > 0.0 {
                (((s - lo) / span) * n as f64) as usize
            } else {
                0
            };
            counts[b.min(n - 1)] += 1;
        }
        self.comm.allreduce_u64(&mut counts, comm::ReduceOp::Sum)?;
        Ok(counts)
    }

    /// The tiles of one frame's outputs stitched into the whole wall (RGBA8, mullions black)
    /// on rank `root`; `None` elsewhere. Collective.
    pub fn stitch_at(
        &self,
        root: usize,
        outs: &[compositor::TileOutput],
    ) -> Result<Option<WallImage>> {
        gather_wall(self.comm, root, &self.wall, outs, None)
    }

    /// Builds this rank's coarse stand-in for reduced frames ([`crate::lod::coarse_piece`] of
    /// the piece inside its kd-tree box, about `target_tets` tets); kept only where it is
    /// smaller than the piece. Collective (it sums [`Session::lod_tets`]).
    pub fn prepare_lod(&mut self, target_tets: usize) -> Result<()> {
        let piece = &self.scene.piece;
        let kd_box = self
            .tree
            .boxes()
            .get(self.comm.rank())
            .copied()
            .unwrap_or(self.bounds);
        let coarse = crate::lod::coarse_piece(piece, kd_box, target_tets);
        self.coarse = (coarse.tets.len() < piece.tets.len()).then_some(coarse);
        let made = match (&self.coarse, &self.coarse_backend) {
            (Some(c), None) => {
                let v = self.wall.viewport;
                let samples = (v.w.max(0) as usize) * (v.h.max(0) as usize);
                crate::backends::create(&self.backend_name, c.tets.len(), samples).map(Some)
            }
            _ => Ok(None),
        };
        if let Some(b) = phase(self.comm, made)? {
            self.coarse_backend = Some(b);
        }
        let mine = self.coarse.as_ref().unwrap_or(&self.scene.piece).tets.len();
        let mut n = [mine as u64];
        self.comm.allreduce_u64(&mut n, comm::ReduceOp::Sum)?;
        self.lod_tets = n[0];
        Ok(())
    }

    /// Render and composite one frame seen through `cam` at full quality: the display ranks
    /// get their tile. Collective.
    pub fn frame(
        &mut self,
        cam: &geom::camera::Camera,
    ) -> Result<(Vec<compositor::TileOutput>, FrameTimes)> {
        self.frame_at(cam, Detail::Full)
    }

    /// This rank's row of the statistics for a frame that took `frame_s` in all.
    pub fn rank_frame(&self, t: &FrameTimes, frame_s: f64) -> RankFrame {
        RankFrame {
            row: RankStats {
                rank: self.comm.rank(),
                render_s: t.render_s,
                composite_s: t.composite_s,
                bytes_sent: t.bytes_sent,
                tets: self.scene.piece.tets.len() as u64,
                footprint_px: t.footprint_px,
            },
            stages: t.stages,
            frame_s,
        }
    }

    /// [`Session::frame`] at `detail`: a reduced frame draws the coarse stand-in (when
    /// prepared) into tiles and a wall scaled by `scale`, so that the display ranks get small
    /// tiles to upscale. Every rank must pass the same `detail`. Collective.
    pub fn frame_at(
        &mut self,
        cam: &geom::camera::Camera,
        detail: Detail,
    ) -> Result<(Vec<compositor::TileOutput>, FrameTimes)> {
        let scale = match detail {
            Detail::Full => 1.0,
            Detail::Reduced { scale } if scale > 0.0 && scale <= 1.0 => scale,
            Detail::Reduced { scale } => bail!("a reduced frame needs 0 < scale <= 1, got {scale}"),
        };
        let tiles = scaled_tiles(&self.tiles, scale);
        let sc = |v: i64| ((v as f64 * scale).round() as i64).max(1) as u32;
        let rects: Vec<Rect> = tiles.iter().map(|t| t.rect).collect();
        let mut view = renderer::FrameView::new(
            *cam,
            sc(self.wall.viewport.w),
            sc(self.wall.viewport.h),
            rects,
        );
        view.near_far = Some(cam.clipping_range(&self.bounds));
        let rt = Instant::now();
        let over = self.plan.over;
        // A reduced frame swaps the stand-in in (and back), under its own generation so that
        // caches keyed on it stay apart; tables keyed on the transfer function stay.
        let coarse = match (detail, self.coarse.as_mut()) {
            (Detail::Reduced { .. }, Some(c)) => Some(c),
            _ => None,
        };
        let swapped = coarse.is_some();
        if let Some(c) = coarse {
            std::mem::swap(&mut self.scene.piece, c);
            self.scene.generation ^= COARSE_GENERATION;
        }
        let backend = match (swapped, self.coarse_backend.as_mut()) {
            (true, Some(b)) => b,
            _ => &mut self.backend,
        };
        let result = backend.render(&self.scene, &view);
        if let (true, Some(c)) = (swapped, self.coarse.as_mut()) {
            std::mem::swap(&mut self.scene.piece, c);
            self.scene.generation ^= COARSE_GENERATION;
        }
        let tiles = &tiles;
        let mut footprint_px = 0;
        let rendered = result
            .map_err(anyhow::Error::from)
            .and_then(|(imgs, timings)| {
                footprint_px = imgs
                    .iter()
                    .filter_map(|t| t.footprint.and_then(|f| f.intersect(&t.rect)))
                    .map(|f| f.area().max(0) as u64)
                    .sum();
                let mine = imgs
                    .iter()
                    .zip(tiles)
                    .filter_map(|(t, spec)| contribution(spec.id, t, !over).transpose())
                    .collect::<Result<Vec<_>>>()?;
                Ok((mine, timings))
            });
        // This rank's own work, before the ranks agree (the agreement waits for the slowest).
        let render_s = rt.elapsed().as_secs_f64();
        let comm = self.comm;
        let (mine, stages) = phase(comm, rendered)?;
        let order = if cam.parallel {
            self.tree.view_order_parallel(cam.direction())
        } else {
            self.tree.view_order(cam.position)
        };
        let opts = compositor::Options {
            mode: if over {
                compositor::Mode::Over { order }
            } else {
                compositor::Mode::Z
            },
            strategy: self.plan.strategy,
            single: self.plan.single,
            radix_k: self.radix_k,
            background: self.background,
            compress: false,
            format: ColorFormat::Rgba32F,
            interlace: true,
        };
        let ct = Instant::now();
        let (outs, cstats) = phase(comm, compositor::composite(comm, tiles, mine, &opts))?;
        Ok((
            outs,
            FrameTimes {
                render_s,
                stages,
                composite_s: ct.elapsed().as_secs_f64(),
                bytes_sent: cstats.bytes_sent,
                footprint_px,
            },
        ))
    }
}

/// The whole pipeline on `comm`: every rank calls it with the same arguments. With
/// `collect_wall` rank 0 gets the stitched wall even without `--out`.
/// `cam` as the text of a camera file named `path`: ParaView's `.pvcc` for that extension,
/// Tessera's TOML otherwise.
fn camera_file_text(cam: &geom::camera::Camera, path: &std::path::Path) -> String {
    let pvcc = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("pvcc"));
    if pvcc {
        cam.to_pvcc()
    } else {
        cam.to_toml()
    }
}

pub fn run_pipeline(
    comm: &dyn Communicator,
    mesh_arg: &str,
    a: &RenderArgs,
    wall: Option<Wall>,
    collect_wall: bool,
) -> Result<Outcome> {
    let (rank, size) = (comm.rank(), comm.size());
    let mut session = Session::prepare(comm, mesh_arg, a, wall)?;
    let base_camera = session.base_camera();
    let mut rows = Vec::with_capacity(a.frames);
    let mut last: Vec<compositor::TileOutput> = Vec::new();
    let mut last_camera = base_camera;
    for f in 0..a.frames {
        let frame_t = Instant::now();
        let mut cam = base_camera;
        cam.azimuth(360.0 * f as f64 / a.frames as f64);
        last_camera = cam;
        let (outs, t) = session.frame(&cam)?;
        rows.push(session.rank_frame(&t, frame_t.elapsed().as_secs_f64()));
        last = outs;
    }
    let outputs = Outputs {
        dir: a.out.as_deref(),
        stats: a.stats.as_deref(),
    };
    let (stitched, stats) = finish(&session, outputs, &rows, &last, collect_wall)?;
    if let Some(p) = &a.save_camera {
        let w = if rank == 0 {
            std::fs::write(p, camera_file_text(&last_camera, p))
                .map_err(|e| anyhow::anyhow!("--save-camera: cannot write {}: {e}", p.display()))
        } else {
            Ok(())
        };
        phase(comm, w)?;
    }
    let summary = format!(
        "rendered {} frame(s) of {} tets on {size} rank(s) with {}: median frame {:.3} s ({:.2} M tets/s), partition {:.3} s",
        stats.frames.len(),
        stats.tets_in,
        stats.backend,
        stats.median_frame_s,
        stats.tets_per_s / 1e6,
        stats.partition_s
    );
    Ok(Outcome {
        wall: stitched,
        summary,
        frames: stats.frames.len(),
        tets_in: stats.tets_in,
        tets_partitioned: stats.tets_partitioned,
    })
}

/// Where [`finish`] writes: `--out`'s folder and `--stats`' file, either absent.
#[derive(Clone, Copy, Debug, Default)]
pub struct Outputs<'a> {
    pub dir: Option<&'a std::path::Path>,
    pub stats: Option<&'a std::path::Path>,
}

/// After a run of frames (`rows`, this rank's, one per frame): `to.dir` gets the tiles and the
/// stitched wall of `last` (a frame's tile outputs), `to.stats` the statistics; returns the
/// wall (on rank 0, when written or `collect_wall`) and the statistics (complete on rank 0).
/// Collective.
pub fn finish(
    session: &Session<'_>,
    to: Outputs<'_>,
    rows: &[RankFrame],
    last: &[compositor::TileOutput],
    collect_wall: bool,
) -> Result<(Option<WallImage>, Stats)> {
    let comm = session.comm;
    let (rank, size) = (comm.rank(), comm.size());
    let wall = session.wall().clone();
    let (tets_in, tets_partitioned, partition_s) = (
        session.tets_in,
        session.tets_partitioned,
        session.partition_s,
    );
    let backend_name = session.backend.name().to_string();
    let frames = crate::stats::frames(comm, rows)?;

    let mut stitched = None;
    if to.dir.is_some() || collect_wall {
        let written = write_outputs(comm, &wall, to.dir, last);
        stitched = phase(comm, written)?;
    }
    let mut frame_times: Vec<f64> = frames.iter().map(|f| f.frame_s).collect();
    let median_frame_s = crate::stats::median(&mut frame_times);
    let stats = Stats {
        schema: "tessera.stats/1",
        ranks: size,
        tets_in,
        tets_partitioned,
        partition_s,
        median_frame_s,
        tets_per_s: tets_in as f64 / median_frame_s,
        frames,
        backend: backend_name,
        threads: rayon::current_num_threads(),
    };
    if let Some(p) = to.stats {
        let w = if rank == 0 {
            std::fs::write(p, serde_json::to_string_pretty(&stats)?)
                .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", p.display()))
        } else {
            Ok(())
        };
        phase(comm, w)?;
    }
    Ok((stitched, stats))
}

/// Display ranks write their tile; rank 0 gathers every tile, stitches the wall, writes it
/// (when `dir` is given) and returns it.
fn write_outputs(
    comm: &dyn Communicator,
    wall: &Wall,
    dir: Option<&std::path::Path>,
    outs: &[compositor::TileOutput],
) -> Result<Option<WallImage>> {
    gather_wall(comm, 0, wall, outs, dir)
}

/// [`write_outputs`] with the stitching on rank `root`.
fn gather_wall(
    comm: &dyn Communicator,
    root: usize,
    wall: &Wall,
    outs: &[compositor::TileOutput],
    dir: Option<&std::path::Path>,
) -> Result<Option<WallImage>> {
    let mut mine = Vec::new();
    let mut result = Ok(());
    for o in outs {
        let px = output::to_rgba8(&o.image.to_rgba_f32());
        let r = o.image.rect;
        if let (Some(dir), true) = (dir, result.is_ok()) {
            let name = format!("tile-{}.png", o.id);
            result = output::write_png(&dir.join(name), r.w as u32, r.h as u32, px.clone());
        }
        mine.extend_from_slice(&(o.id as u64).to_le_bytes());
        mine.extend_from_slice(&px);
    }
    let mut stitched = None;
    if let Some(all) = comm.gather(root, &mine)? {
        let mut tiles = Vec::new();
        for buf in all.iter().filter(|b| b.len() >= 8) {
            let id = u64::from_le_bytes(<[u8; 8]>::try_from(&buf[..8])?) as usize;
            if let Some(t) = wall.tiles.iter().find(|t| t.id == id) {
                tiles.push((t.viewport, buf[8..].to_vec()));
            }
        }
        let v = wall.viewport;
        let img = output::stitch(v, &tiles);
        if let (Some(dir), true) = (dir, result.is_ok()) {
            result = output::write_png(&dir.join("wall.png"), v.w as u32, v.h as u32, img.clone());
        }
        stitched = Some((v.w as u32, v.h as u32, img));
    }
    result.map(|()| stitched)
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    type Pixels = Vec<[f32; 4]>;

    /// Rank 0's tile (the only tile) of one frame at full, reduced (scale 1 and ½) and again
    /// full quality, and the session's tet counts, on `ranks` thread ranks.
    fn frames(ranks: usize) -> (Pixels, Pixels, Pixels, (i64, i64), (u64, u64)) {
        let argv = ["tessera", "render", "synthetic:32", "--size", "96x64"];
        let crate::cli::Cmd::Render { mesh, render } =
            crate::cli::Cli::try_parse_from(argv).expect("args").command
        else {
            panic!("render arguments")
        };
        let run = comm::threads::run_ok(ranks, |c| {
            let mut s = Session::prepare(c, &mesh, &render, None).expect("prepare");
            s.prepare_lod(crate::lod::INTERACTIVE_TETS).expect("lod");
            let cam = s.base_camera();
            let px = |o: Vec<compositor::TileOutput>| -> Option<(Pixels, Rect)> {
                o.first().map(|t| (t.image.to_rgba_f32(), t.image.rect))
            };
            let full = px(s.frame(&cam).expect("full").0);
            let reduced = px(s
                .frame_at(&cam, Detail::Reduced { scale: 1.0 })
                .expect("lod")
                .0);
            let half = px(s
                .frame_at(&cam, Detail::Reduced { scale: 0.5 })
                .expect("½")
                .0);
            assert!(s.frame_at(&cam, Detail::Reduced { scale: 0.0 }).is_err());
            let again = px(s.frame(&cam).expect("full again").0);
            (full, reduced, half, again, (s.tets_partitioned, s.lod_tets))
        });
        let (full, reduced, half, again, tets) = run.into_iter().next().expect("rank 0");
        let (full, reduced, half, again) = (
            full.expect("tile"),
            reduced.expect("tile"),
            half.expect("tile"),
            again.expect("tile"),
        );
        assert_eq!(full.1, reduced.1);
        (full.0, reduced.0, again.0, (half.1.w, half.1.h), tets)
    }

    #[test]
    fn isosurfaces_take_the_colours_of_a_new_transfer_function() {
        let argv = [
            "tessera",
            "render",
            "synthetic:8",
            "--size",
            "16x16",
            "--isosurface",
            "0.5",
        ];
        let crate::cli::Cmd::Render { mesh, render } =
            crate::cli::Cli::try_parse_from(argv).expect("args").command
        else {
            panic!("render arguments")
        };
        let run = comm::threads::run_ok(1, |c| {
            let mut s = Session::prepare(c, &mesh, &render, None).expect("prepare");
            let before = s.scene.opaque.colors.clone();
            s.set_preset(3).expect("preset");
            let want = s.transfer_function().color_at(0.5).map(|x| x as f32);
            let after = s.scene.opaque.colors.clone();
            let mut tf = s.transfer_function().clone();
            tf.rescale(0.0, 0.25);
            let edge = tf.color_at(0.5).map(|x| x as f32);
            s.set_transfer_function(tf).expect("tf");
            (before, want, after, edge, s.scene.opaque.colors.clone())
        });
        let (before, want, after, edge, last) = run.into_iter().next().expect("rank 0");
        assert!(!after.is_empty(), "no isosurface at 0.5");
        assert_ne!(
            before[0], want,
            "preset 3 colours 0.5 as the default map does"
        );
        assert!(
            after.iter().all(|&c| c == want),
            "{:?} vs {want:?}",
            after[0]
        );
        assert!(last.iter().all(|&c| c == edge), "{:?} vs {edge:?}", last[0]);
        assert_ne!(edge, want);
    }

    #[test]
    fn reduced_frames_draw_the_stand_in_small_and_full_frames_stay_the_same() {
        let (full, reduced, again, half, (tets, lod_tets)) = frames(2);
        assert_eq!(full, again, "a reduced frame left the full scene changed");
        assert_eq!(half, (48, 32));
        assert!(lod_tets > 0 && lod_tets < tets / 2, "{lod_tets} of {tets}");
        // The stand-in looks like the piece: close on average (0.0019 when written), though not
        // the same picture.
        let diff: Vec<f32> = full
            .iter()
            .zip(&reduced)
            .flat_map(|(a, b)| (0..4).map(move |c| (a[c] - b[c]).abs()))
            .collect();
        let mean = diff.iter().sum::<f32>() / diff.len() as f32;
        let max = diff.iter().copied().fold(0.0, f32::max);
        assert!(mean < 0.01, "mean channel difference {mean}");
        assert!(max > 0.0, "the stand-in was not drawn");
    }
}
