//! MPI self-check of the `partition` crate: every case on the world communicator.
//!
//! Run under `mpirun -np N` (or alone). For each case every rank takes its share of a mesh that
//! all ranks generate alike, partitions it, and checks the result with
//! `partition::verify::check_partition` (pieces inside the boxes, volume and scalar integrals,
//! equal boxes everywhere, input cells within 1, rays in view order); the tets summed over
//! ranks must equal a one-process run for the same number of regions. Prints
//! `partition_check: CASE ok` on rank 0 per case and
//! `partition_check rank R of N: all K cases passed` on every rank; a failure prints its message
//! and aborts the job with status 2.
//!
//! `partition_check --memory N` instead measures memory: every rank makes its z-slab of
//! `synthetic:N`, resets its peak resident set (`/proc/self/clear_refs`), partitions, and
//! prints its input and output sizes and the peak above its resident set before the partition.

use std::process::ExitCode;

use comm::Communicator;
use geom::DVec3;
use mesh::{Surface, TetMesh};
use partition::fixtures::{jittered_grid, random_tets, share, take, Layout};
use partition::verify::check_partition;
use partition::{partition, table_row, CutRule, PartitionError, PartitionOptions};

struct Case {
    name: &'static str,
    mesh: TetMesh,
    layout: Layout,
    rule: CutRule,
    surface: bool,
}

fn cases() -> Vec<Case> {
    let case = |name, mesh, layout, rule, surface| Case {
        name,
        mesh,
        layout,
        rule,
        surface,
    };
    let mut degenerate = random_tets(60, 0.3, 4);
    let n = degenerate.points.len() as u32;
    degenerate
        .tets
        .extend([[0, 0, 1, 2], [n - 1, n - 1, n - 1, n - 1]]);
    degenerate.cell_arrays[0].values.extend([60.0, 61.0]);
    vec![
        case(
            "jittered grid",
            jittered_grid([8, 8, 8], 0.3, 1),
            Layout::Even,
            CutRule::Median,
            true,
        ),
        case(
            "grid on rank 0",
            jittered_grid([6, 5, 4], 0.3, 2),
            Layout::AllOnFirst,
            CutRule::Median,
            false,
        ),
        case(
            "gappy layout",
            jittered_grid([5, 6, 7], 0.3, 3),
            Layout::Gappy,
            CutRule::Median,
            false,
        ),
        case(
            "axis-aligned grid",
            jittered_grid([6, 6, 6], 0.0, 4),
            Layout::Even,
            CutRule::Median,
            false,
        ),
        case(
            "random tets",
            random_tets(400, 0.2, 5),
            Layout::Gappy,
            CutRule::Median,
            false,
        ),
        case(
            "zero-volume tets",
            degenerate,
            Layout::Even,
            CutRule::Median,
            false,
        ),
        case(
            "fewer cells than ranks",
            random_tets(2, 0.3, 6),
            Layout::Even,
            CutRule::Median,
            false,
        ),
        case(
            "fewest crossings",
            jittered_grid([8, 8, 8], 0.3, 7),
            Layout::Even,
            CutRule::FewestCrossings,
            false,
        ),
    ]
}

fn surface_for(rank: usize) -> Surface {
    if rank != 0 {
        return Surface::default();
    }
    Surface {
        points: vec![
            DVec3::new(0.0, 0.0, 0.3),
            DVec3::new(1.0, 0.0, 0.6),
            DVec3::new(1.0, 1.0, 0.3),
            DVec3::new(0.0, 1.0, 0.6),
        ],
        triangles: vec![[0, 1, 2], [0, 2, 3]],
        lines: vec![[1, 3]],
        scalars: Some(vec![0.0, 1.0, 2.0, 3.0]),
        colors: None,
    }
}

fn run_case(world: &dyn Communicator, me: &dyn Communicator, case: &Case) -> Result<(), String> {
    let (rank, size) = (world.rank(), world.size());
    let input = take(
        &case.mesh,
        share(case.mesh.tets.len(), size, rank, case.layout),
    );
    let surface = if case.surface {
        surface_for(rank)
    } else {
        Surface::default()
    };
    let opts = PartitionOptions { rule: case.rule };
    let out = partition(world, input.clone(), surface, &opts).map_err(|e| e.to_string())?;
    check_partition(world, &input, &out, case.rule == CutRule::Median)?;
    let single = table_row(me, &case.mesh, &[size], case.rule).map_err(|e| e.to_string())?;
    if single[0].tets != out.stats.tets_total {
        return Err(format!(
            "{} tets over ranks, {} in one process",
            out.stats.tets_total, single[0].tets
        ));
    }
    Ok(())
}

/// NaN coordinates on the last rank: every rank must return the same input error.
fn nan_case(world: &dyn Communicator) -> Result<(), String> {
    let full = random_tets(20, 0.2, 9);
    let last = world.size() - 1;
    let mut input = take(&full, share(20, world.size(), world.rank(), Layout::Even));
    if world.rank() == last {
        if let Some(p) = input.points.first_mut() {
            p.x = f64::NAN;
        }
    }
    match partition(
        world,
        input,
        Surface::default(),
        &PartitionOptions::default(),
    ) {
        Err(PartitionError::Input { rank, message })
            if rank == last && message.contains("non-finite") =>
        {
            Ok(())
        }
        Err(e) => Err(format!("unexpected error: {e}")),
        Ok(_) => Err("NaN coordinates were accepted".into()),
    }
}

/// Heap bytes of a mesh's points, tets and arrays.
fn mesh_bytes(m: &TetMesh) -> u64 {
    let arrays: usize = m
        .point_arrays
        .iter()
        .chain(&m.cell_arrays)
        .map(|a| a.values.len())
        .sum();
    (24 * m.points.len() + 16 * m.tets.len() + 8 * arrays) as u64
}

/// A `kB` field of `/proc/self/status`, in bytes (0 where unreadable).
fn status_bytes(field: &str) -> u64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    status
        .lines()
        .find_map(|l| l.strip_prefix(field))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<u64>().ok())
        .map_or(0, |kb| kb * 1024)
}

/// `--memory N`: the peak memory of one partition of `synthetic:N` on every rank.
fn memory(world: &dyn Communicator, n: usize) -> Result<(), String> {
    let (rank, size) = (world.rank(), world.size());
    let input = mesh::synthetic::synthetic_share(n, rank, size);
    let input_bytes = mesh_bytes(&input);
    // Linux: "5" resets VmHWM to the current resident set.
    std::fs::write("/proc/self/clear_refs", "5").map_err(|e| format!("clear_refs: {e}"))?;
    let before = status_bytes("VmRSS:");
    let out = partition(
        world,
        input,
        Surface::default(),
        &PartitionOptions::default(),
    )
    .map_err(|e| e.to_string())?;
    let peak = status_bytes("VmHWM:");
    let share = mesh_bytes(&out.mesh);
    let mib = |b: u64| b as f64 / (1u64 << 20) as f64;
    let above = peak.saturating_sub(before);
    println!(
        "partition_check memory rank {rank} of {size}: input {:.1} MiB, share {:.1} MiB, peak \
         above the resident input {:.1} MiB; peak / (input + 2 share) = {:.2}",
        mib(input_bytes),
        mib(share),
        mib(above),
        (input_bytes + above) as f64 / (input_bytes + 2 * share) as f64
    );
    Ok(())
}

fn main() -> ExitCode {
    let Some(world) = tests::init_world() else {
        return ExitCode::FAILURE;
    };
    let (rank, size) = (world.rank(), world.size());
    let args: Vec<String> = std::env::args().skip(1).collect();
    if let Some(i) = args.iter().position(|a| a == "--memory") {
        let n = args.get(i + 1).and_then(|v| v.parse().ok()).unwrap_or(40);
        if let Err(e) = memory(&world, n) {
            eprintln!("partition_check rank {rank} of {size}: memory FAILED: {e}");
            world.abort(2);
        }
        drop(world);
        return ExitCode::SUCCESS;
    }
    let me = match world.split(Some(rank as u32), 0) {
        Ok(Some(c)) => c,
        Ok(None) => {
            eprintln!("partition_check rank {rank}: split gave no self communicator");
            world.abort(2);
        }
        Err(e) => {
            eprintln!("partition_check rank {rank}: cannot make a self communicator: {e}");
            world.abort(2);
        }
    };
    let cases = cases();
    let mut passed = 0;
    for case in &cases {
        if let Err(e) = run_case(&world, me.as_ref(), case) {
            eprintln!(
                "partition_check rank {rank} of {size}: {} FAILED: {e}",
                case.name
            );
            world.abort(2);
        }
        if rank == 0 {
            println!("partition_check: {} ok", case.name);
        }
        passed += 1;
    }
    if let Err(e) = nan_case(&world) {
        eprintln!("partition_check rank {rank} of {size}: NaN coordinates FAILED: {e}");
        world.abort(2);
    }
    passed += 1;
    if rank == 0 {
        println!("partition_check: NaN coordinates ok");
    }
    println!("partition_check rank {rank} of {size}: all {passed} cases passed");
    drop(me);
    drop(world);
    ExitCode::SUCCESS
}
