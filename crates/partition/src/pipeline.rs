//! The partition pipeline: collective input checks, centroids, tree, routing with clipping,
//! redistribution; and the Table 1 "regions" mode built from the same steps.

use crate::build::{build, Cells};
use crate::clip::Router;
use crate::exchange::{Emitter, GroupSource, Received, Source};
use crate::{
    CutRule, KdTree, PartitionError, PartitionOptions, PartitionStats, Partitioned, PhaseSeconds,
    RowStats,
};
use comm::{Communicator, ReduceOp};
use geom::{Aabb, DVec3};
use mesh::{DataArray, Surface, TetMesh};
use std::time::Instant;

/// The array layout every rank must share: point and cell arrays (name, components) and which
/// optional surface attributes exist.
#[derive(Clone, Debug, PartialEq)]
struct Schema {
    point: Vec<(String, usize)>,
    cell: Vec<(String, usize)>,
    scalars: bool,
    colors: bool,
}

impl Schema {
    fn of(mesh: &TetMesh, surface: &Surface) -> Schema {
        let names = |a: &[DataArray]| a.iter().map(|x| (x.name.clone(), x.components)).collect();
        Schema {
            point: names(&mesh.point_arrays),
            cell: names(&mesh.cell_arrays),
            scalars: surface.scalars.is_some(),
            colors: surface.colors.is_some(),
        }
    }

    fn encode(&self) -> Vec<u8> {
        let mut s = String::new();
        for (list, tag) in [(&self.point, 'p'), (&self.cell, 'c')] {
            for (name, comps) in list {
                s.push_str(&format!("{tag}{comps}:{name}\u{1f}"));
            }
        }
        s.push(if self.scalars { 'S' } else { 's' });
        s.push(if self.colors { 'C' } else { 'c' });
        s.into_bytes()
    }
}

/// Checks this rank's input: finite coordinates, indices in range, array lengths.
fn check_local(mesh: &TetMesh, surface: &Surface) -> Result<(), String> {
    if mesh.points.len() >= (1 << 31) || surface.points.len() >= (1 << 31) {
        return Err("more than 2^31 points".into());
    }
    for (what, pts) in [("mesh", &mesh.points), ("surface", &surface.points)] {
        if let Some(i) = pts.iter().position(|p| !p.is_finite()) {
            return Err(format!(
                "{what} point {i} has a non-finite coordinate ({}, {}, {})",
                pts[i].x, pts[i].y, pts[i].z
            ));
        }
    }
    let np = mesh.points.len();
    let bad = |cells: &mut dyn Iterator<Item = (usize, &[u32])>, what: &str, n: usize| {
        for (i, c) in cells {
            if let Some(&p) = c.iter().find(|&&p| p as usize >= n) {
                return Err(format!(
                    "{what} {i} refers to point {p}, but there are {n} points"
                ));
            }
        }
        Ok(())
    };
    bad(&mut mesh.tets.iter().map(|t| &t[..]).enumerate(), "tet", np)?;
    let ns = surface.points.len();
    bad(
        &mut surface.triangles.iter().map(|t| &t[..]).enumerate(),
        "triangle",
        ns,
    )?;
    bad(
        &mut surface.lines.iter().map(|t| &t[..]).enumerate(),
        "line",
        ns,
    )?;
    for (arrays, n, what) in [
        (&mesh.point_arrays, np, "point"),
        (&mesh.cell_arrays, mesh.tets.len(), "cell"),
    ] {
        for a in arrays {
            if a.values.len() != n * a.components {
                return Err(format!(
                    "{what} array {:?} has {} values, expected {} ({n} × {} components)",
                    a.name,
                    a.values.len(),
                    n * a.components,
                    a.components
                ));
            }
        }
    }
    if surface.scalars.as_ref().is_some_and(|s| s.len() != ns) {
        return Err(format!("surface scalars do not match its {ns} points"));
    }
    if surface.colors.as_ref().is_some_and(|s| s.len() != ns) {
        return Err(format!("surface colours do not match its {ns} points"));
    }
    Ok(())
}

/// Collective checks: every rank gets the first bad rank's error. Returns the shared schema.
fn check_all(
    comm: &dyn Communicator,
    mesh: &TetMesh,
    surface: &Surface,
) -> Result<Schema, PartitionError> {
    let local = check_local(mesh, surface);
    let msg = match &local {
        Ok(()) => Vec::new(),
        Err(m) => m.clone().into_bytes(),
    };
    let all = comm.allgather(&msg)?;
    if let Some((rank, m)) = all.iter().enumerate().find(|(_, m)| !m.is_empty()) {
        return Err(PartitionError::Input {
            rank,
            message: String::from_utf8_lossy(m).into_owned(),
        });
    }
    let mine = Schema::of(mesh, surface);
    let mut buf = mine.encode();
    let flags = [
        !mesh.tets.is_empty(),
        !surface.triangles.is_empty() || !surface.lines.is_empty(),
    ];
    buf.extend([u8::from(flags[0]), u8::from(flags[1])]);
    let all = comm.allgather(&buf)?;
    let split = |b: &Vec<u8>| {
        let n = b.len().saturating_sub(2);
        (
            b[..n].to_vec(),
            b.get(n) == Some(&1),
            b.get(n + 1) == Some(&1),
        )
    };
    let parts: Vec<_> = all.iter().map(split).collect();
    // The reference: the first rank with tets (mesh arrays) / with surface cells (attributes).
    let mesh_ref = parts.iter().position(|p| p.1).unwrap_or(0);
    let surf_ref = parts.iter().position(|p| p.2).unwrap_or(0);
    for (rank, p) in parts.iter().enumerate() {
        let differs = |reference: usize, part: fn(&str) -> &str| {
            let a = String::from_utf8_lossy(&parts[reference].0).into_owned();
            let b = String::from_utf8_lossy(&p.0).into_owned();
            part(&a) != part(&b)
        };
        if p.1 && differs(mesh_ref, |s| &s[..s.len().saturating_sub(2)]) {
            return Err(PartitionError::Input {
                rank,
                message: format!("its point/cell arrays differ from rank {mesh_ref}'s"),
            });
        }
        if p.2 && differs(surf_ref, |s| &s[s.len().saturating_sub(2)..]) {
            return Err(PartitionError::Input {
                rank,
                message: format!("its surface attributes differ from rank {surf_ref}'s"),
            });
        }
    }
    let decode = |r: usize| decode_schema(&parts[r].0);
    let m = decode(mesh_ref);
    let s = decode(surf_ref);
    Ok(Schema {
        point: m.point,
        cell: m.cell,
        scalars: s.scalars,
        colors: s.colors,
    })
}

fn decode_schema(b: &[u8]) -> Schema {
    let text = String::from_utf8_lossy(b).into_owned();
    let tail: Vec<char> = text.chars().rev().take(2).collect();
    let mut schema = Schema {
        point: Vec::new(),
        cell: Vec::new(),
        scalars: tail.get(1) == Some(&'S'),
        colors: tail.first() == Some(&'C'),
    };
    for item in text.split('\u{1f}') {
        let mut chars = item.chars();
        let tag = chars.next();
        let rest: String = chars.collect();
        if let (Some(tag @ ('p' | 'c')), Some((comps, name))) = (tag, rest.split_once(':')) {
            let comps = comps.parse().unwrap_or(1);
            let list = if tag == 'p' {
                &mut schema.point
            } else {
                &mut schema.cell
            };
            list.push((name.to_string(), comps));
        }
    }
    schema
}

/// Tet centroids and extents, for the builder.
struct TetCells<'a> {
    mesh: &'a TetMesh,
    centroids: Vec<DVec3>,
    /// See [`Cells::reach`].
    reach: DVec3,
}

impl Cells for TetCells<'_> {
    fn len(&self) -> usize {
        self.centroids.len()
    }
    fn centroid(&self, c: u32) -> DVec3 {
        self.centroids[c as usize]
    }
    fn corners(&self, c: u32) -> [DVec3; 4] {
        self.mesh.tets[c as usize].map(|p| self.mesh.points[p as usize])
    }
    fn reach(&self) -> DVec3 {
        self.reach
    }
}

/// Common set-up: centroids, this rank's first global cell index, totals, the root box.
struct Prepared<'a> {
    cells: TetCells<'a>,
    gid_base: u64,
    total: u64,
    root: Aabb,
}

fn prepare<'a>(
    comm: &dyn Communicator,
    mesh: &'a TetMesh,
    surface: &Surface,
) -> Result<Prepared<'a>, PartitionError> {
    let mut reach = DVec3::ZERO;
    let centroids: Vec<DVec3> = mesh
        .tets
        .iter()
        .map(|t| {
            let corners = t.map(|p| mesh.points[p as usize]);
            let c = corners.iter().sum::<DVec3>() * 0.25;
            for p in corners {
                reach = reach.max((p - c).abs());
            }
            c
        })
        .collect();
    let counts = comm.allgather(&(mesh.tets.len() as u64).to_le_bytes())?;
    let counts: Vec<u64> = counts
        .iter()
        .map(|b| b.first_chunk::<8>().map_or(0, |c| u64::from_le_bytes(*c)))
        .collect();
    let gid_base = counts[..comm.rank()].iter().sum();
    let total = counts.iter().sum();
    let b = mesh.bounds().union(&surface.bounds());
    let mut f = [
        b.min.x, b.min.y, b.min.z, -b.max.x, -b.max.y, -b.max.z, -reach.x, -reach.y, -reach.z,
    ];
    comm.allreduce_f64(&mut f, ReduceOp::Min)?;
    // A little more than the farthest corner, so rounding cannot leave a straddler out.
    let reach = DVec3::new(-f[6], -f[7], -f[8]) * (1.0 + 1e-9);
    let root = Aabb::new(
        DVec3::new(f[0], f[1], f[2]),
        DVec3::new(-f[3], -f[4], -f[5]),
    );
    Ok(Prepared {
        cells: TetCells {
            mesh,
            centroids,
            reach,
        },
        gid_base,
        total,
        root,
    })
}

fn source_of<'a>(mesh: &'a TetMesh, schema: &Schema) -> Source<'a> {
    let arrays = |list: &'a [DataArray], want: &[(String, usize)]| -> Vec<(&'a [f64], usize)> {
        want.iter()
            .map(|(name, comps)| {
                let values = list
                    .iter()
                    .find(|a| &a.name == name)
                    .map_or(&[][..], |a| &a.values);
                (values, *comps)
            })
            .collect()
    };
    Source {
        points: &mesh.points,
        point_arrays: arrays(&mesh.point_arrays, &schema.point),
        groups: vec![GroupSource {
            arity: 4,
            cell_arrays: arrays(&mesh.cell_arrays, &schema.cell),
        }],
    }
}

/// Routes every local tet: `leaf_rank` maps leaves to ranks. Returns (pieces per leaf,
/// straddling cells).
fn route_tets(
    tree: &KdTree,
    mesh: &TetMesh,
    emitter: &mut Emitter<'_, '_>,
    leaf_rank: &dyn Fn(usize) -> usize,
) -> (Vec<u64>, u64) {
    let mut per_leaf = vec![0u64; tree.leaves()];
    let mut straddling = 0;
    let mut router = Router::new(tree);
    for (c, t) in mesh.tets.iter().enumerate() {
        let corners = t.map(|p| mesh.points[p as usize]);
        emitter.next_cell();
        let clipped = router.route(&corners, |leaf, piece| {
            per_leaf[leaf] += 1;
            emitter.emit(leaf_rank(leaf), 0, c as u32, t, piece);
        });
        straddling += u64::from(clipped);
    }
    (per_leaf, straddling)
}

/// Surface triangles and lines routed and exchanged like the tets.
fn partition_surface(
    comm: &dyn Communicator,
    tree: &KdTree,
    surface: &Surface,
    schema: &Schema,
) -> Result<Surface, PartitionError> {
    let ns = surface.points.len();
    let scalars = surface.scalars.clone().unwrap_or_default();
    let colors: Vec<f64> = surface
        .colors
        .iter()
        .flatten()
        .flat_map(|c| c.map(f64::from))
        .collect();
    let mut point_arrays = Vec::new();
    if schema.scalars {
        point_arrays.push((
            if scalars.len() == ns {
                &scalars[..]
            } else {
                &[][..]
            },
            1,
        ));
    }
    if schema.colors {
        point_arrays.push((
            if colors.len() == 3 * ns {
                &colors[..]
            } else {
                &[][..]
            },
            3,
        ));
    }
    let source = Source {
        points: &surface.points,
        point_arrays,
        groups: vec![
            GroupSource {
                arity: 3,
                cell_arrays: Vec::new(),
            },
            GroupSource {
                arity: 2,
                cell_arrays: Vec::new(),
            },
        ],
    };
    let mut emitter = Emitter::new(&source, comm.size());
    let mut router = Router::new(tree);
    for (g, cells) in [
        (
            0,
            surface.triangles.iter().map(|t| &t[..]).collect::<Vec<_>>(),
        ),
        (1, surface.lines.iter().map(|l| &l[..]).collect::<Vec<_>>()),
    ] {
        for (c, ids) in cells.into_iter().enumerate() {
            let corners: Vec<DVec3> = ids.iter().map(|&p| surface.points[p as usize]).collect();
            emitter.next_cell();
            router.route(&corners, |leaf, piece| {
                emitter.emit(leaf, g, c as u32, ids, piece);
            });
        }
    }
    let (mut got, _) = emitter.exchange(comm)?;
    let mut arrays = got.point_arrays.drain(..);
    let scalars = schema.scalars.then(|| arrays.next().unwrap_or_default());
    let colors = schema.colors.then(|| {
        arrays
            .next()
            .unwrap_or_default()
            .chunks_exact(3)
            .map(|c| [c[0] as f32, c[1] as f32, c[2] as f32])
            .collect()
    });
    let mut groups = got.groups.into_iter();
    let tris = groups.next().map(|g| g.conn).unwrap_or_default();
    let lines = groups.next().map(|g| g.conn).unwrap_or_default();
    Ok(Surface {
        points: got.points,
        triangles: tris.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect(),
        lines: lines.chunks_exact(2).map(|c| [c[0], c[1]]).collect(),
        scalars,
        colors,
    })
}

fn into_mesh(got: Received, schema: &Schema, source_cells: u64) -> TetMesh {
    let mut groups = got.groups.into_iter();
    let group = groups.next();
    let (conn, cell_values) = group.map_or((Vec::new(), Vec::new()), |g| (g.conn, g.cell_arrays));
    let named = |list: &[(String, usize)], values: Vec<Vec<f64>>| {
        list.iter()
            .zip(values)
            .map(|((name, comps), v)| DataArray::new(name.clone(), *comps, v))
            .collect()
    };
    TetMesh {
        points: got.points,
        tets: conn
            .chunks_exact(4)
            .map(|c| [c[0], c[1], c[2], c[3]])
            .collect(),
        point_arrays: named(&schema.point, got.point_arrays),
        cell_arrays: named(&schema.cell, cell_values),
        source_cells,
    }
}

/// The process's peak resident set from `/proc/self/status` (0 if unavailable).
fn peak_rss_bytes() -> u64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<u64>().ok())
        .map_or(0, |kb| kb * 1024)
}

/// Seconds since `t`, and restarts it.
fn lap(t: &mut Instant) -> f64 {
    let s = t.elapsed().as_secs_f64();
    *t = Instant::now();
    s
}

fn max_seconds(comm: &dyn Communicator, s: PhaseSeconds) -> Result<PhaseSeconds, PartitionError> {
    let mut v = [s.centroids, s.select, s.clip, s.exchange];
    comm.allreduce_f64(&mut v, ReduceOp::Max)?;
    Ok(PhaseSeconds {
        centroids: v[0],
        select: v[1],
        clip: v[2],
        exchange: v[3],
    })
}

/// Partitions the mesh spread over `comm`'s ranks (any layout; a rank may hold nothing) into
/// one convex box per rank: cells straddling a box boundary are clipped, and every rank gets
/// the whole tets (and surface triangles and lines) inside its box. Collective.
pub fn partition(
    comm: &dyn Communicator,
    mesh: TetMesh,
    surface: Surface,
    opts: &PartitionOptions,
) -> Result<Partitioned, PartitionError> {
    let mut t = Instant::now();
    let mut seconds = PhaseSeconds::default();
    let schema = check_all(comm, &mesh, &surface)?;
    let prep = prepare(comm, &mesh, &surface)?;
    let mut sc = [mesh.source_cells];
    comm.allreduce_u64(&mut sc, ReduceOp::Sum)?;
    seconds.centroids = lap(&mut t);
    let built = build(
        comm,
        &prep.cells,
        prep.gid_base,
        prep.root,
        comm.size(),
        opts.rule,
    )?;
    seconds.select = lap(&mut t);
    let total = prep.total;
    // The centroids are not needed past the tree: freed before the pieces are made.
    drop(prep);
    // Cells are counted per leaf where they were, then summed.
    let mut totals = vec![0u64; comm.size() + 2];
    for &l in &built.leaf_of_cell {
        totals[l as usize] += 1;
    }
    let tree = built.tree;
    drop(built.leaf_of_cell);
    let source = source_of(&mesh, &schema);
    let mut emitter = Emitter::new(&source, comm.size());
    let (_, straddling) = route_tets(&tree, &mesh, &mut emitter, &|l| l);
    seconds.clip = lap(&mut t);
    let (got, plan) = emitter.exchange(comm)?;
    drop(source);
    drop(mesh);
    let out_mesh = into_mesh(got, &schema, sc[0]);
    let out_surface = partition_surface(comm, &tree, &surface, &schema)?;
    drop(surface);
    seconds.exchange = lap(&mut t);
    let me = comm.rank();
    totals[comm.size()] = straddling;
    totals[comm.size() + 1] = out_mesh.tets.len() as u64;
    comm.allreduce_u64(&mut totals, ReduceOp::Sum)?;
    let stats = PartitionStats {
        cells_total: total,
        cells_assigned: totals[me],
        tets_out: out_mesh.tets.len() as u64,
        cells_straddling: totals[comm.size()],
        tets_total: totals[comm.size() + 1],
        peak_rss_bytes: peak_rss_bytes(),
        seconds: max_seconds(comm, seconds)?,
    };
    let my_box = tree.boxes()[me];
    Ok(Partitioned {
        mesh: out_mesh,
        surface: out_surface,
        my_box,
        tree,
        stats,
        plan,
    })
}

/// The paper's Table 1 row: for each region count R, the kd-tree of R regions over the mesh
/// spread on `comm` (R may exceed the rank count: region `i` lives on rank `⌊i·P/R⌋`), with
/// tets after clipping summed over regions, the straddling share, the balance and the seconds
/// of each phase (the real exchange to the regions' ranks is done and timed). Collective.
pub fn table_row(
    comm: &dyn Communicator,
    mesh: &TetMesh,
    regions: &[usize],
    rule: CutRule,
) -> Result<Vec<RowStats>, PartitionError> {
    if let Some(bad) = regions.iter().find(|&&r| r == 0) {
        return Err(PartitionError::BadOption(format!(
            "region counts must be at least 1, got {bad}"
        )));
    }
    let surface = Surface::default();
    let p = comm.size();
    let mut rows = Vec::with_capacity(regions.len());
    for &r in regions {
        let mut t = Instant::now();
        let mut seconds = PhaseSeconds::default();
        let schema = check_all(comm, mesh, &surface)?;
        let prep = prepare(comm, mesh, &surface)?;
        seconds.centroids = lap(&mut t);
        let built = build(comm, &prep.cells, prep.gid_base, prep.root, r, rule)?;
        seconds.select = lap(&mut t);
        let source = source_of(mesh, &schema);
        let mut emitter = Emitter::new(&source, p);
        let leaf_rank = |l: usize| ((l as u128 * p as u128) / r as u128) as usize;
        let (mut per_leaf, straddling) = route_tets(&built.tree, mesh, &mut emitter, &leaf_rank);
        seconds.clip = lap(&mut t);
        drop(emitter.exchange(comm)?);
        seconds.exchange = lap(&mut t);
        per_leaf.push(straddling);
        comm.allreduce_u64(&mut per_leaf, ReduceOp::Sum)?;
        let straddling = per_leaf.pop().unwrap_or(0);
        let tets: u64 = per_leaf.iter().sum();
        let max = per_leaf.iter().copied().max().unwrap_or(0);
        let mean = tets as f64 / r as f64;
        rows.push(RowStats {
            regions: r,
            tets,
            straddling_fraction: if prep.total == 0 {
                0.0
            } else {
                straddling as f64 / prep.total as f64
            },
            max_over_mean: if mean > 0.0 { max as f64 / mean } else { 1.0 },
            seconds: max_seconds(comm, seconds)?,
        });
    }
    Ok(rows)
}
