//! The distributed build on thread ranks, P = 1..17, with the shared self-checks, and
//! degenerate inputs.

use comm::{threads, Communicator};
use geom::DVec3;
use mesh::{Surface, TetMesh};
use partition::fixtures::{jittered_grid, random_tets, share, take, Layout};
use partition::verify::check_partition;
use partition::{partition, table_row, CutRule, PartitionError, PartitionOptions};

/// Runs `f` on `p` thread ranks and returns every rank's value, failing on a panic.
fn on_ranks<T: Send>(p: usize, f: impl Fn(&dyn Communicator) -> T + Sync) -> Vec<T> {
    threads::run(p, f)
        .into_iter()
        .enumerate()
        .map(|(r, x)| x.unwrap_or_else(|_| panic!("rank {r} panicked")))
        .collect()
}

/// Tets after clipping into `regions` regions, computed by one process.
fn single_process_tets(mesh: &TetMesh, regions: usize, rule: CutRule) -> u64 {
    let rows = on_ranks(1, |c| table_row(c, mesh, &[regions], rule).unwrap());
    rows[0][0].tets
}

fn run_case(full: &TetMesh, p: usize, layout: Layout, rule: CutRule) -> u64 {
    let opts = PartitionOptions { rule };
    let totals = on_ranks(p, |c| {
        let input = take(full, share(full.tets.len(), p, c.rank(), layout));
        let out = partition(c, input.clone(), Surface::default(), &opts).unwrap();
        check_partition(c, &input, &out, rule == CutRule::Median)
            .unwrap_or_else(|e| panic!("P = {p}, {layout:?}: {e}"));
        assert_eq!(out.stats.cells_total, full.tets.len() as u64);
        // Each sender sends a point once per destination: with a single sender no two output
        // points share their coordinates.
        let distinct: std::collections::HashSet<[u64; 3]> = out
            .mesh
            .points
            .iter()
            .map(|p| p.to_array().map(f64::to_bits))
            .collect();
        if layout == Layout::AllOnFirst {
            assert_eq!(
                distinct.len(),
                out.mesh.points.len(),
                "P = {p}: duplicate points"
            );
        }
        out.stats.tets_total
    });
    assert!(totals.iter().all(|&t| t == totals[0]));
    totals[0]
}

#[test]
fn thread_ranks_1_to_17() {
    let full = jittered_grid([6, 6, 6], 0.3, 11);
    let layouts = [Layout::Even, Layout::Gappy, Layout::AllOnFirst];
    for p in 1..=17 {
        let layout = layouts[p % 3];
        let total = run_case(&full, p, layout, CutRule::Median);
        assert_eq!(
            total,
            single_process_tets(&full, p, CutRule::Median),
            "P = {p}"
        );
        assert!(total >= full.tets.len() as u64);
        if p == 1 {
            assert_eq!(total, full.tets.len() as u64);
        }
    }
}

#[test]
fn axis_aligned_grid_and_random_tets() {
    // Equal centroid coordinates in long runs: the split must stay exact.
    // Planes between the runs lie on layers of vertices: the cheapest among them is found
    // alike on any number of ranks.
    let grid = jittered_grid([5, 4, 3], 0.0, 1);
    for p in [2, 3, 6, 7] {
        let total = run_case(&grid, p, Layout::Even, CutRule::Median);
        assert_eq!(
            total,
            single_process_tets(&grid, p, CutRule::Median),
            "P = {p}"
        );
    }
    let soup = random_tets(500, 0.2, 5);
    for p in [4, 5] {
        run_case(&soup, p, Layout::Gappy, CutRule::Median);
    }
}

#[test]
fn fewest_crossings_conserves_and_grows_less() {
    let full = jittered_grid([8, 8, 8], 0.3, 2);
    let median = single_process_tets(&full, 8, CutRule::Median);
    let fewest = single_process_tets(&full, 8, CutRule::FewestCrossings);
    assert!(fewest <= median, "{fewest} > {median}");
    run_case(&full, 4, Layout::Even, CutRule::FewestCrossings);
}

#[test]
fn regions_beyond_ranks_match_one_process() {
    let full = jittered_grid([6, 5, 4], 0.3, 9);
    let one = on_ranks(1, |c| {
        table_row(c, &full, &[1, 2, 4, 8, 16], CutRule::Median).unwrap()
    });
    let three = on_ranks(3, |c| {
        let input = take(&full, share(full.tets.len(), 3, c.rank(), Layout::Even));
        table_row(c, &input, &[1, 2, 4, 8, 16], CutRule::Median).unwrap()
    });
    for (a, b) in one[0].iter().zip(&three[0]) {
        assert_eq!((a.regions, a.tets), (b.regions, b.tets));
        assert_eq!(a.straddling_fraction, b.straddling_fraction);
    }
    assert_eq!(one[0][0].tets, full.tets.len() as u64);
    assert_eq!(one[0][0].straddling_fraction, 0.0);
    assert!(one[0].windows(2).all(|w| w[0].tets <= w[1].tets));
    assert!(one[0][4].max_over_mean >= 1.0);
}

#[test]
fn degenerate_inputs() {
    // Zero-volume tets mixed in, all points on one plane, fewer cells than ranks.
    let mut mixed = jittered_grid([3, 3, 3], 0.3, 4);
    let n = mixed.points.len() as u32;
    mixed.points.push(DVec3::new(0.5, 0.5, 0.5));
    mixed.tets.push([0, 1, 2, n]);
    mixed.tets.push([n, n, n, n]);
    let k = mixed.tets.len();
    mixed.cell_arrays[0]
        .values
        .extend([(k - 2) as f64, (k - 1) as f64]);
    for a in &mut mixed.point_arrays {
        let extra: Vec<f64> = match a.components {
            1 => vec![partition::fixtures::linear_field(DVec3::splat(0.5))],
            _ => vec![0.5, 0.25, 0.5],
        };
        a.values.extend(extra);
    }
    run_case(&mixed, 5, Layout::Even, CutRule::Median);

    let mut flat = jittered_grid([4, 4, 1], 0.2, 6);
    for p in &mut flat.points {
        p.z = 0.25;
    }
    for a in &mut flat.point_arrays {
        if a.name == "scalar" {
            for (v, p) in a.values.iter_mut().zip(&flat.points) {
                *v = partition::fixtures::linear_field(*p);
            }
        }
    }
    run_case(&flat, 4, Layout::Even, CutRule::Median);

    let few = random_tets(3, 0.3, 8);
    run_case(&few, 5, Layout::Gappy, CutRule::Median);
    run_case(&few, 7, Layout::AllOnFirst, CutRule::Median);
    let none = TetMesh::default();
    run_case(&none, 3, Layout::Even, CutRule::Median);
}

#[test]
fn nan_coordinates_are_a_clear_error_on_every_rank() {
    let full = random_tets(40, 0.2, 3);
    let errs = on_ranks(4, |c| {
        let mut input = take(&full, share(full.tets.len(), 4, c.rank(), Layout::Even));
        if c.rank() == 2 {
            input.points[3].y = f64::NAN;
        }
        partition(c, input, Surface::default(), &PartitionOptions::default()).unwrap_err()
    });
    for e in errs {
        match &e {
            PartitionError::Input { rank: 2, message } => {
                assert!(
                    message.contains("point 3") && message.contains("non-finite"),
                    "{e}"
                )
            }
            other => panic!("unexpected error {other}"),
        }
    }
}

#[test]
fn surfaces_are_clipped_to_the_boxes() {
    let full = jittered_grid([4, 4, 4], 0.2, 1);
    // A triangle fan and a polyline across the whole cube, all on rank 0.
    let surface = Surface {
        points: vec![
            DVec3::new(0.0, 0.0, 0.5),
            DVec3::new(1.0, 0.0, 0.5),
            DVec3::new(1.0, 1.0, 0.5),
            DVec3::new(0.0, 1.0, 0.5),
        ],
        triangles: vec![[0, 1, 2], [0, 2, 3]],
        lines: vec![[0, 2]],
        scalars: Some(vec![0.0, 1.0, 2.0, 3.0]),
        colors: None,
    };
    let areas = on_ranks(4, |c| {
        let input = take(&full, share(full.tets.len(), 4, c.rank(), Layout::Even));
        let s = if c.rank() == 0 {
            surface.clone()
        } else {
            Surface::default()
        };
        let out = partition(c, input.clone(), s, &PartitionOptions::default()).unwrap();
        check_partition(c, &input, &out, true).unwrap();
        let sf = &out.surface;
        let area: f64 = sf
            .triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| sf.points[i as usize]);
                (b - a).cross(c - a).length() / 2.0
            })
            .sum();
        let len: f64 = sf
            .lines
            .iter()
            .map(|l| (sf.points[l[1] as usize] - sf.points[l[0] as usize]).length())
            .sum();
        // scalars interpolate the bilinear-free field s = x + 2y − xy·0 on each triangle
        let s = sf.scalars.as_ref().unwrap();
        assert_eq!(s.len(), sf.points.len());
        (area, len)
    });
    let area: f64 = areas.iter().map(|a| a.0).sum();
    let len: f64 = areas.iter().map(|a| a.1).sum();
    assert!((area - 1.0).abs() < 1e-12, "{area}");
    assert!((len - 2f64.sqrt()).abs() < 1e-12, "{len}");
}

#[test]
fn the_plan_moves_a_new_time_step_without_repartitioning() {
    let full = jittered_grid([5, 5, 5], 0.3, 21);
    on_ranks(3, |c| {
        let input = take(&full, share(full.tets.len(), 3, c.rank(), Layout::Gappy));
        let out = partition(
            c,
            input.clone(),
            Surface::default(),
            &PartitionOptions::default(),
        )
        .unwrap();
        // A "new time step": another linear field, and the 3-component vector array again.
        let step: Vec<f64> = input.points.iter().map(|p| 4.0 * p.x - p.z + 7.0).collect();
        let moved = out.plan.move_values(c, &step, 1).unwrap();
        assert_eq!(moved.len(), out.mesh.points.len());
        for (v, p) in moved.iter().zip(&out.mesh.points) {
            assert!((v - (4.0 * p.x - p.z + 7.0)).abs() < 1e-12);
        }
        let vector = &input.point_arrays[1].values;
        let moved = out.plan.move_values(c, vector, 3).unwrap();
        assert_eq!(moved, out.mesh.point_arrays[1].values);
        assert!(out.plan.move_values(c, &step[..step.len() / 2], 1).is_err());
    });
}

/// Tets a plane at `p` along `axis` adds to `mesh`, counted directly from every tet's corners
/// strictly below and above it: 3 for 1 + 3, 5 for 2 + 2, 1 for 1 + 1 and 2 for 1 + 2 (the
/// other corners on the plane).
fn added_by_plane(mesh: &TetMesh, axis: usize, p: f64) -> u64 {
    mesh.tets
        .iter()
        .map(|t| {
            let v = t.map(|i| mesh.points[i as usize][axis]);
            let below = v.iter().filter(|&&x| x < p).count();
            let above = v.iter().filter(|&&x| x > p).count();
            match (below, above) {
                (0, _) | (_, 0) => 0,
                (1, 3) | (3, 1) => 3,
                (2, 2) => 5,
                (1, 1) => 1,
                _ => 2,
            }
        })
        .sum()
}

#[test]
fn the_median_cut_takes_the_cheapest_plane_between_the_middle_centroids() {
    let full = jittered_grid([8, 6, 5], 0.1, 12);
    let n = full.tets.len();
    let outs = on_ranks(2, |c| {
        let input = take(&full, share(n, 2, c.rank(), Layout::Even));
        let out = partition(c, input, Surface::default(), &PartitionOptions::default()).unwrap();
        (out.tree, out.stats.tets_total)
    });
    let (tree, tets) = &outs[0];
    let partition::Node::Split { axis, value, .. } = tree.nodes()[0] else {
        panic!("no cut")
    };
    // The two middle centroids along the cut's axis, computed here.
    let mut xs: Vec<f64> = full
        .tets
        .iter()
        .map(|t| {
            t.iter()
                .map(|&i| full.points[i as usize][axis])
                .sum::<f64>()
                * 0.25
        })
        .collect();
    xs.sort_by(f64::total_cmp);
    let (a, b) = (xs[n / 2 - 1], xs[n / 2]);
    assert!(
        a < b && a <= value && value <= b,
        "{value} outside [{a}, {b}]"
    );
    // The cost only changes at corner coordinates: the gap's ends, every corner coordinate
    // inside it and the midpoints between neighbouring ones cover every value it takes.
    let mut stops: Vec<f64> = full
        .points
        .iter()
        .map(|q| q[axis])
        .filter(|&x| a < x && x < b)
        .chain([a, b])
        .collect();
    stops.sort_by(f64::total_cmp);
    stops.dedup();
    let mids: Vec<f64> = stops.windows(2).map(|w| 0.5 * (w[0] + w[1])).collect();
    let best = stops
        .iter()
        .chain(&mids)
        .map(|&p| added_by_plane(&full, axis, p))
        .min()
        .unwrap();
    let mid = added_by_plane(&full, axis, 0.5 * (a + b));
    let got = added_by_plane(&full, axis, value);
    assert_eq!(
        got, best,
        "plane {value} adds {got}, the best in the gap {best}"
    );
    // This mesh is one where the middle of the gap is not the cheapest plane.
    assert!(got < mid, "{got} vs {mid} in the middle");
    assert_eq!(*tets, n as u64 + got);
}
