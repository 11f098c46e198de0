//! Redistribution: the pieces routed to each rank are packed per destination and moved with
//! one all-to-all-v per array (positions, each point array, each group's connectivity and each
//! of its cell arrays), so only one array's buffers are alive at a time.
//!
//! Input points are sent once per destination however many cells use them; a point made by
//! clipping is sent once per destination too, found by its exact coordinates (neighbouring
//! cells compute a cut point on a shared edge to the same bits).

use crate::clip::Vert;
use crate::PartitionError;
use comm::{Communicator, ReduceOp};
use geom::DVec3;
use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

/// Tag bit of a connectivity entry that names a new (clipped) point rather than an input one.
const NEW: u32 = 1 << 31;

/// The data of this rank's input that the exchange reads.
#[derive(Debug)]
pub(crate) struct Source<'a> {
    pub points: &'a [DVec3],
    /// Point arrays: values (tuple-major) and components.
    pub point_arrays: Vec<(&'a [f64], usize)>,
    /// Cell groups (tets; or triangles and lines): arity and cell arrays.
    pub groups: Vec<GroupSource<'a>>,
}

#[derive(Debug)]
pub(crate) struct GroupSource<'a> {
    pub arity: usize,
    pub cell_arrays: Vec<(&'a [f64], usize)>,
}

/// A point made by clipping: the input cell's corners and its barycentric weights there.
type Blend = ([u32; 4], [f64; 4]);

/// What one destination gets from this rank.
#[derive(Debug, Default)]
struct Outbox {
    new_pos: Vec<DVec3>,
    new_src: Vec<Blend>,
    /// Per group: connectivity (input point ids, or `NEW | j`) and the source cell of each.
    conn: Vec<Vec<u32>>,
    src: Vec<Vec<u32>>,
    /// Input points sent, after [`Emitter::finish`].
    orig: Vec<u32>,
    /// New points by exact position.
    by_pos: HashMap<[u64; 3], u32, BuildHasherDefault<PosHasher>>,
}

/// A fast hasher for exact coordinates (not DoS-resistant; keys are our own points).
#[derive(Debug, Default)]
struct PosHasher(u64);

impl Hasher for PosHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.write_u64(u64::from(b));
        }
    }
    fn write_u64(&mut self, x: u64) {
        self.0 = (self.0.rotate_left(5) ^ x).wrapping_mul(0x517C_C1B7_2722_0A95);
    }
}

/// Where every point a rank sent came from, kept so that new point data of the same input
/// (a new time step) can be moved without a new tree or new clipping.
#[derive(Clone, Debug, Default)]
pub struct PointPlan {
    /// Per destination: input points sent, then points made by clipping.
    dests: Vec<(Vec<u32>, Vec<Blend>)>,
}

impl PointPlan {
    /// Moves `values` (tuple-major, `comps` per input point of this rank) along the plan: the
    /// result holds one tuple per point of this rank's partitioned piece, in its order.
    /// Collective (one all-to-all-v).
    pub fn move_values(
        &self,
        comm: &dyn Communicator,
        values: &[f64],
        comps: usize,
    ) -> Result<Vec<f64>, PartitionError> {
        let comps = comps.max(1);
        let needed = self
            .dests
            .iter()
            .flat_map(|(o, n)| o.iter().copied().chain(n.iter().flat_map(|b| b.0)))
            .map(|p| p as usize + 1)
            .max()
            .unwrap_or(0);
        // Agreed collectively, so that a short array on one rank fails every rank.
        let mut bad = [u64::from(values.len() < needed * comps)];
        comm.allreduce_u64(&mut bad, ReduceOp::Max)?;
        if bad[0] != 0 {
            return Err(PartitionError::BadOption(format!(
                "point data too short for the partitioned input (this rank: {} values, needs {})",
                values.len(),
                needed * comps
            )));
        }
        let sends: Vec<Vec<u8>> = self
            .dests
            .iter()
            .map(|(orig, blends)| pack_points(orig, blends, values, comps))
            .collect();
        let got = comm.alltoallv(&sends)?;
        let mut all = Vec::new();
        for (r, buf) in got.iter().enumerate() {
            all.extend(f64s(buf, comps, r, "point data")?);
        }
        Ok(all)
    }
}

/// The values of input points `orig` and of the blended points, `comps` each.
fn pack_points(orig: &[u32], blends: &[Blend], values: &[f64], comps: usize) -> Vec<u8> {
    let mut out = Vec::with_capacity(8 * comps * (orig.len() + blends.len()));
    for &p in orig {
        push_f64s(
            &mut out,
            &values[p as usize * comps..(p as usize + 1) * comps],
        );
    }
    for (corners, w) in blends {
        for k in 0..comps {
            let mut x = 0.0;
            for (c, &wc) in corners.iter().zip(w) {
                if wc != 0.0 {
                    x += wc * values[*c as usize * comps + k];
                }
            }
            out.extend_from_slice(&x.to_le_bytes());
        }
    }
    out
}

/// Collects routed pieces into per-destination outboxes.
#[derive(Debug)]
pub(crate) struct Emitter<'s, 'a> {
    source: &'s Source<'a>,
    boxes: Vec<Outbox>,
    /// New points of the current input cell already sent: (vertex id, destination, index).
    made: Vec<(u32, usize, u32)>,
}

impl<'s, 'a> Emitter<'s, 'a> {
    pub(crate) fn new(source: &'s Source<'a>, ranks: usize) -> Self {
        let groups = source.groups.len();
        let boxes = (0..ranks)
            .map(|_| Outbox {
                conn: vec![Vec::new(); groups],
                src: vec![Vec::new(); groups],
                ..Outbox::default()
            })
            .collect();
        Emitter {
            source,
            boxes,
            made: Vec::new(),
        }
    }

    /// Starts a new input cell (new points are not shared across cells).
    pub(crate) fn next_cell(&mut self) {
        self.made.clear();
    }

    /// Sends `piece` of input cell `cell` (of `group`, with input point ids `corners`) to `dest`.
    pub(crate) fn emit(
        &mut self,
        dest: usize,
        group: usize,
        cell: u32,
        corners: &[u32],
        piece: &[Vert],
    ) {
        for v in piece {
            let entry = if (v.id as usize) < corners.len() {
                corners[v.id as usize]
            } else if let Some(m) = self.made.iter().find(|m| m.0 == v.id && m.1 == dest) {
                NEW | m.2
            } else {
                let b = &mut self.boxes[dest];
                let j = b.new_pos.len() as u32;
                let key = v.pos.to_array().map(f64::to_bits);
                let j = *b.by_pos.entry(key).or_insert(j);
                self.made.push((v.id, dest, j));
                if j as usize != b.new_pos.len() {
                    self.boxes[dest].conn[group].push(NEW | j);
                    continue;
                }
                b.new_pos.push(v.pos);
                let mut ids = [corners[0]; 4];
                ids[..corners.len()].copy_from_slice(corners);
                let mut w = v.w;
                for wk in &mut w[corners.len()..] {
                    *wk = 0.0;
                }
                b.new_src.push((ids, w));
                NEW | j
            };
            self.boxes[dest].conn[group].push(entry);
        }
        self.boxes[dest].src[group].push(cell);
    }

    /// Numbers the input points each destination needs: input points first, new ones after.
    fn finish(&mut self) {
        let n = self.source.points.len();
        let mut stamp = vec![u32::MAX; n];
        let mut slot = vec![0u32; n];
        for (d, b) in self.boxes.iter_mut().enumerate() {
            let d = d as u32;
            for conn in &mut b.conn {
                for e in conn.iter_mut() {
                    if *e & NEW == 0 {
                        let p = *e as usize;
                        if stamp[p] != d {
                            stamp[p] = d;
                            slot[p] = b.orig.len() as u32;
                            b.orig.push(*e);
                        }
                        *e = slot[p];
                    }
                }
            }
            let base = b.orig.len() as u32;
            for conn in &mut b.conn {
                for e in conn.iter_mut() {
                    if *e & NEW != 0 {
                        *e = base + (*e & !NEW);
                    }
                }
            }
        }
    }

    /// Moves everything to its destination. Collective.
    pub(crate) fn exchange(
        mut self,
        comm: &dyn Communicator,
    ) -> Result<(Received, PointPlan), PartitionError> {
        self.finish();
        let src = self.source;
        let mut boxes = std::mem::take(&mut self.boxes);
        for b in &mut boxes {
            b.by_pos = HashMap::default();
        }
        // Positions.
        let sends: Vec<Vec<u8>> = boxes
            .iter()
            .map(|b| {
                let mut out = Vec::with_capacity(24 * (b.orig.len() + b.new_pos.len()));
                let pts = b.orig.iter().map(|&p| src.points[p as usize]);
                for p in pts.chain(b.new_pos.iter().copied()) {
                    for x in p.to_array() {
                        out.extend_from_slice(&x.to_le_bytes());
                    }
                }
                out
            })
            .collect();
        let got = comm.alltoallv(&sends)?;
        drop(sends);
        let mut counts = Vec::with_capacity(got.len());
        let mut points = Vec::with_capacity(got.iter().map(|b| b.len() / 24).sum());
        for (r, buf) in got.into_iter().enumerate() {
            let vals = f64s(&buf, 3, r, "positions")?;
            counts.push(vals.len() / 3);
            points.extend(vals.chunks_exact(3).map(|c| DVec3::new(c[0], c[1], c[2])));
        }
        if points.len() > u32::MAX as usize {
            return Err(PartitionError::Input {
                rank: comm.rank(),
                message: format!(
                    "{} points arrived, more than 32-bit indices hold",
                    points.len()
                ),
            });
        }
        // Point arrays.
        let mut point_arrays = Vec::with_capacity(src.point_arrays.len());
        for &(values, comps) in &src.point_arrays {
            let sends: Vec<Vec<u8>> = boxes
                .iter()
                .map(|b| pack_points(&b.orig, &b.new_src, values, comps))
                .collect();
            let got = comm.alltoallv(&sends)?;
            drop(sends);
            let mut all = Vec::with_capacity(points.len() * comps);
            for (r, buf) in got.into_iter().enumerate() {
                let vals = f64s(&buf, comps, r, "point array")?;
                if vals.len() != counts[r] * comps {
                    return Err(short(r, "point array"));
                }
                all.extend(vals);
            }
            point_arrays.push(all);
        }
        // Groups: connectivity, then cell arrays.
        let mut groups = Vec::with_capacity(src.groups.len());
        for (g, gs) in src.groups.iter().enumerate() {
            // Each outbox's connectivity is freed as it is packed.
            let sends: Vec<Vec<u8>> = boxes
                .iter_mut()
                .map(|b| {
                    let conn = std::mem::take(&mut b.conn[g]);
                    conn.iter().flat_map(|x| x.to_le_bytes()).collect()
                })
                .collect();
            let got = comm.alltoallv(&sends)?;
            drop(sends);
            let mut conn = Vec::with_capacity(got.iter().map(|b| b.len() / 4).sum());
            let mut cells_from = Vec::with_capacity(got.len());
            let mut base = 0u32;
            for (r, buf) in got.into_iter().enumerate() {
                if buf.len() % (4 * gs.arity) != 0 {
                    return Err(short(r, "connectivity"));
                }
                cells_from.push(buf.len() / (4 * gs.arity));
                for c in buf.chunks_exact(4) {
                    let i = u32::from_le_bytes([c[0], c[1], c[2], c[3]]);
                    if i as usize >= counts[r] {
                        return Err(PartitionError::Corrupt {
                            rank: r,
                            what: "point index out of range",
                        });
                    }
                    conn.push(base + i);
                }
                base += counts[r] as u32;
            }
            let mut cell_arrays = Vec::with_capacity(gs.cell_arrays.len());
            for &(values, comps) in &gs.cell_arrays {
                let sends: Vec<Vec<u8>> = boxes
                    .iter()
                    .map(|b| {
                        let mut out = Vec::with_capacity(8 * comps * b.src[g].len());
                        for &c in &b.src[g] {
                            let c = c as usize;
                            push_f64s(&mut out, &values[c * comps..(c + 1) * comps]);
                        }
                        out
                    })
                    .collect();
                let got = comm.alltoallv(&sends)?;
                drop(sends);
                let mut all = Vec::new();
                for (r, buf) in got.into_iter().enumerate() {
                    let vals = f64s(&buf, comps, r, "cell array")?;
                    if vals.len() != cells_from[r] * comps {
                        return Err(short(r, "cell array"));
                    }
                    all.extend(vals);
                }
                cell_arrays.push(all);
            }
            groups.push(ReceivedGroup { conn, cell_arrays });
        }
        let plan = PointPlan {
            dests: boxes
                .iter_mut()
                .map(|b| (std::mem::take(&mut b.orig), std::mem::take(&mut b.new_src)))
                .collect(),
        };
        Ok((
            Received {
                points,
                point_arrays,
                groups,
            },
            plan,
        ))
    }
}

/// What arrived at this rank.
#[derive(Debug)]
pub(crate) struct Received {
    pub points: Vec<DVec3>,
    pub point_arrays: Vec<Vec<f64>>,
    pub groups: Vec<ReceivedGroup>,
}

#[derive(Debug)]
pub(crate) struct ReceivedGroup {
    /// Flattened, `arity` entries per cell, indices into `points`.
    pub conn: Vec<u32>,
    pub cell_arrays: Vec<Vec<f64>>,
}

fn push_f64s(out: &mut Vec<u8>, vals: &[f64]) {
    for v in vals {
        out.extend_from_slice(&v.to_le_bytes());
    }
}

fn short(rank: usize, what: &'static str) -> PartitionError {
    PartitionError::Corrupt { rank, what }
}

/// Decodes a buffer of `f64`s whose count is a multiple of `comps`.
fn f64s(
    buf: &[u8],
    comps: usize,
    rank: usize,
    what: &'static str,
) -> Result<Vec<f64>, PartitionError> {
    if !buf.len().is_multiple_of(8 * comps.max(1)) {
        return Err(short(rank, what));
    }
    Ok(buf
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]))
        .collect())
}
