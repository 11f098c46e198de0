//! Self-checks of a partition, shared by the thread tests and the `mpirun` check program: the
//! pieces lie in their boxes, volume and scalar integrals are conserved, the boxes are the
//! same on every rank, the input cells are balanced, and the view order matches rays.

use crate::select::SplitMix;
use crate::{KdTree, Partitioned};
use comm::{Communicator, ReduceOp};
use geom::{Aabb, DVec3};
use mesh::TetMesh;

/// Volume and ∫ of point array 0 (component 0, linear over each tet) of `mesh`.
fn integrals(mesh: &TetMesh) -> [f64; 2] {
    let f = mesh.point_arrays.first();
    let mut out = [0.0; 2];
    for (t, tet) in mesh.tets.iter().enumerate() {
        let v = mesh.tet_volume(t).abs();
        out[0] += v;
        if let Some(a) = f {
            let mean: f64 = tet
                .iter()
                .map(|&p| a.values[p as usize * a.components])
                .sum::<f64>()
                / 4.0;
            out[1] += v * mean;
        }
    }
    out
}

fn fail(msg: String) -> Result<(), String> {
    Err(msg)
}

/// Checks `out` (this rank's result) against `input` (this rank's share of the input).
/// `balanced`: the cut rule promises input cells per rank within 1. Collective: every rank
/// gets the same verdict.
pub fn check_partition(
    comm: &dyn Communicator,
    input: &TetMesh,
    out: &Partitioned,
    balanced: bool,
) -> Result<(), String> {
    let local = check_local(comm, input, out, balanced);
    let msg = local.err().unwrap_or_default();
    let all = comm.allgather(msg.as_bytes()).map_err(|e| e.to_string())?;
    for (r, m) in all.iter().enumerate() {
        if !m.is_empty() {
            return Err(format!("rank {r}: {}", String::from_utf8_lossy(m)));
        }
    }
    Ok(())
}

fn check_local(
    comm: &dyn Communicator,
    input: &TetMesh,
    out: &Partitioned,
    balanced: bool,
) -> Result<(), String> {
    let e = |x: comm::CommError| x.to_string();
    // Integrals.
    let a = integrals(input);
    let b = integrals(&out.mesh);
    let mut v = [a[0], a[1], b[0], b[1]];
    comm.allreduce_f64(&mut v, ReduceOp::Sum).map_err(e)?;
    for (what, x, y) in [("volume", v[0], v[2]), ("scalar integral", v[1], v[3])] {
        let rel = (x - y).abs() / x.abs().max(f64::MIN_POSITIVE);
        if rel > 1e-6 && (x - y).abs() > 1e-300 {
            return fail(format!(
                "{what} {y} after, {x} before (relative error {rel:e})"
            ));
        }
    }
    // Pieces inside the box.
    let root = out.tree.root_box();
    let tol = 1e-6 * root.diagonal().max(f64::MIN_POSITIVE);
    if let Some(p) = out
        .mesh
        .points
        .iter()
        .find(|p| !out.my_box.contains(**p, tol))
    {
        return fail(format!("point {p} outside my box {:?}", out.my_box));
    }
    for p in &out.surface.points {
        if !out.my_box.contains(*p, tol) {
            return fail(format!("surface point {p} outside my box {:?}", out.my_box));
        }
    }
    // Point arrays interpolated: the linear "scalar" must equal the field at every point.
    if let Some(a) = out.mesh.point_array("scalar") {
        for (i, p) in out.mesh.points.iter().enumerate() {
            let want = crate::fixtures::linear_field(*p);
            if (a.values[i] - want).abs() > 1e-9 * want.abs().max(1.0) {
                return fail(format!("scalar {} at {p}, expected {want}", a.values[i]));
            }
        }
    }
    // The same tree everywhere.
    let mine: Vec<u8> = out
        .tree
        .boxes()
        .iter()
        .flat_map(|b| b.min.to_array().into_iter().chain(b.max.to_array()))
        .flat_map(f64::to_le_bytes)
        .collect();
    let all = comm.allgather(&mine).map_err(e)?;
    if all.iter().any(|x| *x != mine) {
        return fail("ranks disagree on the boxes".into());
    }
    if out.tree.leaves() != comm.size() || out.tree.boxes()[comm.rank()] != out.my_box {
        return fail("my box is not leaf <rank> of the tree".into());
    }
    // Balance of the input cells.
    let mut mm = [
        out.stats.cells_assigned,
        u64::MAX - out.stats.cells_assigned,
    ];
    comm.allreduce_u64(&mut mm, ReduceOp::Max).map_err(e)?;
    let (max, min) = (mm[0], u64::MAX - mm[1]);
    if balanced && max > min + 1 {
        return fail(format!("input cells per rank range from {min} to {max}"));
    }
    check_view_order(&out.tree, 0xC0FFEE + comm.rank() as u64, 50)
}

/// For `cameras` random cameras (perspective and parallel), points sampled along random rays
/// must visit the leaf boxes in the order the tree returns.
pub fn check_view_order(tree: &KdTree, seed: u64, cameras: usize) -> Result<(), String> {
    let root = tree.root_box();
    if root.is_empty() {
        return Ok(());
    }
    let mut rng = SplitMix(seed);
    let mut unit = || (rng.next() >> 11) as f64 / (1u64 << 53) as f64;
    let size = root.size().max(DVec3::splat(1e-9));
    for cam in 0..cameras {
        let mut rnd3 = || DVec3::new(unit(), unit(), unit());
        // Eyes inside and around the root box.
        let eye = root.min + (rnd3() * 3.0 - 1.0) * size;
        let parallel = cam % 3 == 2;
        let dir = (rnd3() - 0.5).normalize_or_zero();
        if dir == DVec3::ZERO {
            continue;
        }
        let order = if parallel {
            tree.view_order_parallel(dir)
        } else {
            tree.view_order(eye)
        };
        let mut position = vec![0usize; order.len()];
        for (i, &l) in order.iter().enumerate() {
            position[l] = i;
        }
        for _ in 0..20 {
            let (origin, d) = if parallel {
                // rays of a parallel view start on a plane behind the box
                let o = root.center() - dir * 2.0 * size.length() + (rnd3() - 0.5) * size * 2.0;
                (o, dir)
            } else {
                (eye, (rnd3() - 0.5).normalize_or_zero())
            };
            if d == DVec3::ZERO || (parallel && d != dir) {
                continue;
            }
            ray_visits_in_order(tree, &root, origin, d, &position)?;
        }
    }
    Ok(())
}

fn ray_visits_in_order(
    tree: &KdTree,
    root: &Aabb,
    origin: DVec3,
    d: DVec3,
    position: &[usize],
) -> Result<(), String> {
    let reach = 4.0 * root.size().length() + (origin - root.center()).length();
    let steps = 2000;
    let mut last: Option<usize> = None;
    for s in 0..=steps {
        let p = origin + d * (reach * s as f64 / steps as f64);
        if !root.contains(p, 0.0) {
            continue;
        }
        let leaf = tree.leaf_of(p);
        if let Some(prev) = last {
            if position[leaf] < position[prev] {
                return Err(format!(
                    "ray from {origin} along {d} visits leaf {leaf} after leaf {prev}, against the view order"
                ));
            }
        }
        last = Some(leaf);
    }
    Ok(())
}
