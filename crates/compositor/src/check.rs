//! The one test body for every strategy and mode: generated cases (random images, orders,
//! footprints, tile layouts, display ranks, and IceT's edge cases), run collectively and
//! compared with the serial reference. Used by the thread tests and the `mpirun` program.

use crate::image::{ColorFormat, Image};
use crate::reference::{max_difference, reference_tile, tolerance};
use crate::{
    composite, CompositeError, Contribution, Mode, MultiTile, Options, SingleImage, TileSpec,
    FAR_DEPTH,
};
use comm::Communicator;
use geom::Rect;

/// A small deterministic generator (SplitMix64), so every rank derives the same case.
#[derive(Clone, Debug)]
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng(seed)
    }
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    /// Uniform in `0..n` (n ≥ 1).
    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n.max(1) as u64) as usize
    }
    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 / (1u64 << 24) as f32
    }
}

/// How a contribution's pixels are drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Fill {
    /// Random premultiplied colours, about `active` percent of them non-empty.
    Random { active: u8 },
    /// Every pixel transparent (alpha 0, depth at the far plane).
    Transparent,
}

/// One compositing case, identical on every rank.
#[derive(Clone, Debug)]
pub struct Case {
    pub name: String,
    pub seed: u64,
    pub tiles: Vec<TileSpec>,
    /// `footprints[rank][tile index]`.
    pub footprints: Vec<Vec<Option<Rect>>>,
    pub fill: Fill,
    pub opts: Options,
}

impl Case {
    /// Whether the strategy must refuse this case.
    pub fn must_refuse(&self) -> bool {
        matches!(self.opts.mode, Mode::Over { .. }) && !self.opts.single.honours_order()
    }

    /// The image of `rank` for tile index `t`, if it has one.
    pub fn image(&self, rank: usize, t: usize) -> Option<Image> {
        let rect = self.footprints[rank][t]?;
        let mut rng = Rng::new(self.seed ^ ((rank as u64) << 32) ^ ((t as u64) << 48) ^ 0x5eed);
        let z = self.opts.mode == Mode::Z;
        let n = rect.area() as usize;
        let (mut px, mut depth) = (Vec::with_capacity(n), Vec::with_capacity(n));
        for _ in 0..n {
            let on = match self.fill {
                Fill::Random { active } => rng.below(100) < active as usize,
                Fill::Transparent => false,
            };
            let a = if !on {
                0.0
            } else if z {
                1.0
            } else {
                0.05 + 0.95 * rng.unit()
            };
            px.push([a * rng.unit(), a * rng.unit(), a * rng.unit(), a]);
            depth.push(if on { 0.999 * rng.unit() } else { FAR_DEPTH });
        }
        Image::from_rgba_f32(rect, self.opts.format, &px, z.then_some(depth)).ok()
    }

    /// This rank's contributions.
    pub fn contributions(&self, rank: usize) -> Vec<Contribution> {
        (0..self.tiles.len())
            .filter_map(|t| {
                self.image(rank, t).map(|image| Contribution {
                    tile: self.tiles[t].id,
                    image,
                })
            })
            .collect()
    }

    /// The serial reference for tile index `t`.
    pub fn reference(&self, t: usize) -> Image {
        let p = self.footprints.len();
        let order: Vec<usize> = match &self.opts.mode {
            Mode::Over { order } => order.clone(),
            Mode::Z => (0..p).collect(),
        };
        let imgs: Vec<Image> = order.iter().filter_map(|&r| self.image(r, t)).collect();
        let refs: Vec<&Image> = imgs.iter().collect();
        reference_tile(
            self.tiles[t].rect,
            &refs,
            self.opts.mode == Mode::Z,
            self.opts.background,
            self.opts.format,
        )
    }
}

/// Knobs for [`random_case`].
#[derive(Clone, Copy, Debug)]
pub struct Shape {
    /// Largest tile side (≤ 64 in the acceptance tests).
    pub max_side: usize,
    /// Largest grid side (1 to 4).
    pub max_grid: usize,
}

/// A random case for `p` ranks: grid layout, tile sizes, gaps, display ranks, footprints,
/// order, format, background, compression, interlacing and k.
pub fn random_case(
    p: usize,
    seed: u64,
    strategy: MultiTile,
    single: SingleImage,
    z: bool,
    shape: Shape,
) -> Case {
    let mut rng = Rng::new(seed);
    let (cols, rows) = (1 + rng.below(shape.max_grid), 1 + rng.below(shape.max_grid));
    let widths: Vec<usize> = (0..cols).map(|_| 1 + rng.below(shape.max_side)).collect();
    let heights: Vec<usize> = (0..rows).map(|_| 1 + rng.below(shape.max_side)).collect();
    let gap = rng.below(3) as i64;
    let mut tiles = Vec::new();
    let mut y = 0i64;
    for &h in &heights {
        let mut x = 0i64;
        for &w in &widths {
            let id = tiles.len() * 3 + 1;
            tiles.push(TileSpec {
                id,
                rect: Rect::new(x, y, w as i64, h as i64),
                display_rank: rng.below(p),
            });
            x += w as i64 + gap;
        }
        y += h as i64 + gap;
    }
    let footprints = (0..p)
        .map(|_| {
            tiles
                .iter()
                .map(|t| (rng.below(3) > 0).then(|| random_subrect(&mut rng, t.rect)))
                .collect()
        })
        .collect();
    let mut opts = random_options(&mut rng, p, z);
    opts.strategy = strategy;
    opts.single = single;
    let name = format!(
        "random p={p} {} {} {} seed={seed}",
        strategy.name(),
        single.name(),
        if z { "z" } else { "over" }
    );
    Case {
        name,
        seed,
        tiles,
        footprints,
        fill: Fill::Random {
            active: (20 + rng.below(81)) as u8,
        },
        opts,
    }
}

fn random_subrect(rng: &mut Rng, r: Rect) -> Rect {
    let (w, h) = (1 + rng.below(r.w as usize), 1 + rng.below(r.h as usize));
    let (x, y) = (
        rng.below(r.w as usize - w + 1),
        rng.below(r.h as usize - h + 1),
    );
    Rect::new(r.x + x as i64, r.y + y as i64, w as i64, h as i64)
}

fn random_options(rng: &mut Rng, p: usize, z: bool) -> Options {
    let mode = if z {
        Mode::Z
    } else {
        let mut order: Vec<usize> = (0..p).collect();
        for i in (1..p).rev() {
            order.swap(i, rng.below(i + 1));
        }
        Mode::Over { order }
    };
    let bg = if rng.below(2) == 0 {
        [0.0; 4]
    } else {
        [rng.unit(), rng.unit(), rng.unit(), 1.0]
    };
    Options {
        mode,
        strategy: MultiTile::Sequential,
        single: SingleImage::Auto,
        radix_k: (rng.below(2) == 0).then(|| 2 + rng.below(7)),
        background: bg,
        compress: rng.below(2) == 0,
        format: ColorFormat::ALL[rng.below(3)],
        interlace: rng.below(4) > 0,
    }
}

/// Every (multi-tile, single-image, mode) combination, one random case each.
pub fn strategy_cases(p: usize, seed: u64, shape: Shape) -> Vec<Case> {
    let mut out = Vec::new();
    for (i, m) in MultiTile::ALL.into_iter().enumerate() {
        for (j, s) in SingleImage::ALL.into_iter().enumerate() {
            for z in [false, true] {
                let seed = seed ^ ((i * 100 + j * 2 + z as usize) as u64).wrapping_mul(0x9e37_79b9);
                out.push(random_case(p, seed, m, s, z, shape));
            }
        }
    }
    out
}

/// IceT's edge cases, each under every multi-tile strategy and both modes: blank tiles, a rank
/// contributing nothing, a rank whose box is behind the viewer, a display rank with no data, all-transparent images, a coloured
/// background in over mode, a strategy refusing ordered over, and dense images read in place.
pub fn edge_cases(p: usize, seed: u64) -> Vec<Case> {
    let mut out = Vec::new();
    for (i, m) in MultiTile::ALL.into_iter().enumerate() {
        for z in [false, true] {
            let base = |k: u64, single: SingleImage| {
                let shape = Shape {
                    max_side: 24,
                    max_grid: 2,
                };
                random_case(
                    p,
                    seed ^ (k * 1000 + i as u64 * 10 + z as u64),
                    m,
                    single,
                    z,
                    shape,
                )
            };
            let mut c = base(1, SingleImage::Bswap);
            for fp in &mut c.footprints {
                fp.iter_mut().skip(1).step_by(2).for_each(|f| *f = None);
            }
            c.name = format!("blank tiles: {}", c.name);
            out.push(c);
            let mut c = base(2, SingleImage::RadixK);
            let quiet = p / 2;
            c.footprints[quiet].iter_mut().for_each(|f| *f = None);
            c.name = format!("rank {quiet} contributes nothing: {}", c.name);
            out.push(c);
            // The last rank's box lies behind the eye: culling gives it no footprint.
            let mut c = base(7, SingleImage::Auto);
            let cam = geom::camera::Camera::default();
            let behind = geom::Aabb::new(
                geom::DVec3::new(-1.0, -1.0, 2.0),
                geom::DVec3::new(1.0, 1.0, 3.0),
            );
            let wall = c
                .tiles
                .iter()
                .fold(Rect::default(), |a, t| a.union(&t.rect));
            let fp = crate::box_footprint(
                &cam,
                wall.right() as u32,
                wall.bottom() as u32,
                &behind,
                0.01,
            );
            let touched = crate::tiles_touched(fp, &c.tiles);
            for (t, f) in c.footprints[p - 1].iter_mut().enumerate() {
                *f = touched.iter().find(|x| x.0 == t).map(|x| x.1);
            }
            c.name = format!("footprint behind the viewer: {}", c.name);
            out.push(c);
            let mut c = base(3, SingleImage::BswapFold);
            let d = c.tiles[0].display_rank;
            c.footprints[d][0] = None;
            if p > 1 {
                let other = (d + 1) % p;
                c.footprints[other][0] = Some(c.tiles[0].rect);
            }
            c.name = format!("display rank without data: {}", c.name);
            out.push(c);
            let mut c = base(4, SingleImage::Tree);
            c.fill = Fill::Transparent;
            c.name = format!("all transparent: {}", c.name);
            out.push(c);
            if !z {
                let mut c = base(5, SingleImage::Direct);
                c.opts.background = [0.2, 0.4, 0.6, 1.0];
                c.name = format!("coloured background: {}", c.name);
                out.push(c);
            }
            let mut c = base(6, SingleImage::TreeBalanced);
            c.name = format!("order-refusing strategy: {}", c.name);
            out.push(c);
            // Every rank covers every tile with every pixel active, in RGBA32F: the images are
            // read in place and the tiles laid out row-major; tiles up to 64 × 64 pixels, so
            // that messages reach the MPI transport's shared-memory size.
            let single = [SingleImage::Bswap, SingleImage::RadixK][i % 2];
            let shape = Shape {
                max_side: 64,
                max_grid: 2,
            };
            let mut c = random_case(
                p,
                seed ^ (8000 + i as u64 * 10 + z as u64),
                m,
                single,
                z,
                shape,
            );
            for fp in &mut c.footprints {
                for (f, t) in fp.iter_mut().zip(&c.tiles) {
                    *f = Some(t.rect);
                }
            }
            c.fill = Fill::Random { active: 100 };
            c.opts.format = ColorFormat::Rgba32F;
            c.opts.interlace = true;
            c.name = format!("dense images read in place: {}", c.name);
            out.push(c);
        }
    }
    out
}

/// One tile of `w × h` pixels with random footprints, under every single-image strategy
/// (sequential), direct and reduce; both modes (for tiles over 10 000 pixels, alternately).
pub fn odd_size_cases(p: usize, w: usize, h: usize, seed: u64) -> Vec<Case> {
    let mut out = Vec::new();
    let combos = SingleImage::ALL
        .into_iter()
        .map(|s| (MultiTile::Sequential, s))
        .chain([
            (MultiTile::Direct, SingleImage::Auto),
            (MultiTile::Reduce, SingleImage::Bswap),
        ]);
    let big = w * h > 10_000;
    for (k, (m, s)) in combos.enumerate() {
        // Large tiles: one mode per strategy, alternating, to keep the suite inside CI's budget.
        let modes: &[bool] = if !big {
            &[false, true]
        } else if k % 2 == 0 {
            &[false]
        } else {
            &[true]
        };
        for &z in modes {
            let mut rng = Rng::new(seed ^ (k as u64 * 7 + z as u64));
            let rect = Rect::new(3, 5, w as i64, h as i64);
            let tiles = vec![TileSpec {
                id: 0,
                rect,
                display_rank: rng.below(p),
            }];
            let footprints = (0..p)
                .map(|_| vec![Some(random_subrect(&mut rng, rect))])
                .collect();
            let mut opts = random_options(&mut rng, p, z);
            opts.strategy = m;
            opts.single = s;
            let name = format!(
                "odd size {w}x{h} p={p} {} {} {}",
                m.name(),
                s.name(),
                if z { "z" } else { "over" }
            );
            out.push(Case {
                name,
                seed,
                tiles,
                footprints,
                fill: Fill::Random { active: 60 },
                opts,
            });
        }
    }
    out
}

/// The outcome of running cases.
#[derive(Clone, Debug, Default)]
pub struct Report {
    pub cases: usize,
    pub failures: Vec<String>,
    /// Largest difference from the reference seen, per format (RGBA32F, RGBA16F, RGBA8).
    pub max_error: [f32; 3],
}

/// Run every case collectively (every rank calls this with the same cases) and check this
/// rank's displayed tiles. A mismatch is recorded and the loop goes on, so ranks stay in step;
/// a communication failure stops it.
pub fn run_cases(comm: &dyn Communicator, cases: &[Case]) -> Result<Report, CompositeError> {
    let me = comm.rank();
    let mut rep = Report::default();
    for case in cases {
        rep.cases += 1;
        let got = composite(comm, &case.tiles, case.contributions(me), &case.opts);
        match (got, case.must_refuse()) {
            (Err(CompositeError::OrderUnsupported(_)), true) => {}
            (Err(e @ CompositeError::Comm(_)), _) => return Err(e),
            (Err(e), _) => rep.failures.push(format!("{}: rank {me}: {e}", case.name)),
            (Ok(_), true) => rep
                .failures
                .push(format!("{}: rank {me}: accepted ordered over", case.name)),
            (Ok((out, _)), false) => check_outputs(case, me, &out, &mut rep),
        }
    }
    Ok(rep)
}

fn check_outputs(case: &Case, me: usize, out: &[crate::TileOutput], rep: &mut Report) {
    let mine: Vec<usize> = (0..case.tiles.len())
        .filter(|&t| case.tiles[t].display_rank == me)
        .collect();
    if out.len() != mine.len()
        || out
            .iter()
            .zip(&mine)
            .any(|(o, &t)| o.id != case.tiles[t].id)
    {
        rep.failures.push(format!(
            "{}: rank {me}: got {} tiles, displays {}",
            case.name,
            out.len(),
            mine.len()
        ));
        return;
    }
    let fi = ColorFormat::ALL
        .iter()
        .position(|f| *f == case.opts.format)
        .unwrap_or(0);
    for (o, &t) in out.iter().zip(&mine) {
        let want = case.reference(t);
        match max_difference(&o.image, &want) {
            Some(d)
                if d <= tolerance(case.opts.format)
                    && o.image.depth == want.depth
                    && o.image.format == want.format =>
            {
                rep.max_error[fi] = rep.max_error[fi].max(d);
            }
            d => rep.failures.push(format!(
                "{}: rank {me}: tile {}: difference {d:?} (depth equal: {})",
                case.name,
                o.id,
                o.image.depth == want.depth
            )),
        }
    }
}
