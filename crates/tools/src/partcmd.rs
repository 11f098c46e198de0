//! `tessera partition MESH --regions …`: the paper's Table 1 row for a mesh.

use crate::cli::CutRule;
use crate::job::phase;
use anyhow::{bail, Result};
use comm::Communicator;
use serde::Serialize;
use std::path::Path;

#[derive(Serialize)]
struct Report<'a> {
    schema: &'static str,
    mesh: &'a str,
    ranks: usize,
    cut: &'static str,
    rows: Vec<partition::RowStats>,
}

/// Run the partition for every region count and print the rows (text or JSON) on rank 0.
pub fn run(
    mesh_arg: &str,
    q: Option<&Path>,
    regions: &[usize],
    cut: CutRule,
    json: bool,
    write: Option<&Path>,
) -> Result<()> {
    let world = crate::job::start_mpi()?;
    let comm: &dyn Communicator = &world;
    let (rank, size) = (comm.rank(), comm.size());
    let checked = (|| -> Result<_> {
        if regions.contains(&0) {
            bail!("--regions must be positive");
        }
        Ok(mesh::read::MeshSource::parse(
            mesh_arg,
            q.map(Path::to_path_buf),
        )?)
    })();
    let src = phase(comm, checked)?;
    let loaded = phase(
        comm,
        crate::progress::while_busy("reading", || mesh::read::read_share(&src, rank, size)),
    )?;
    let rule = partition::CutRule::from(cut);
    let rows = phase(
        comm,
        crate::progress::while_busy("partitioning", || {
            partition::table_row(comm, &loaded.mesh, regions, rule)
        }),
    )?;
    if let Some(dir) = write {
        // The real partition over this job's ranks, saved for `tessera render DIR`.
        let opts = partition::PartitionOptions { rule };
        let mut input_tets = [loaded.mesh.tets.len() as u64];
        comm.allreduce_u64(&mut input_tets, comm::ReduceOp::Sum)?;
        let parted = phase(
            comm,
            partition::partition(comm, loaded.mesh, loaded.surface, &opts),
        )?;
        phase(
            comm,
            crate::saved::save(comm, dir, &parted.mesh, &parted.tree, input_tets[0]),
        )?;
        if rank == 0 {
            eprintln!(
                "saved the partition for {size} rank(s) in {} (render it with `tessera render {}`)",
                dir.display(),
                dir.display()
            );
        }
    }
    if rank == 0 {
        let cut_name = match cut {
            CutRule::Median => "median",
            CutRule::FewestCrossings => "fewest-crossings",
        };
        if json {
            let r = Report {
                schema: "tessera.partition/1",
                mesh: mesh_arg,
                ranks: size,
                cut: cut_name,
                rows,
            };
            println!("{}", serde_json::to_string_pretty(&r)?);
        } else {
            println!("{mesh_arg} on {size} rank(s), cut rule {cut_name}");
            println!(
                "{:>7} {:>12} {:>10} {:>9} {:>9} {:>9} {:>9} {:>9}",
                "regions",
                "tets",
                "straddle%",
                "max/mean",
                "centr_s",
                "select_s",
                "clip_s",
                "exch_s"
            );
            for r in &rows {
                println!(
                    "{:>7} {:>12} {:>10.3} {:>9.3} {:>9.3} {:>9.3} {:>9.3} {:>9.3}",
                    r.regions,
                    r.tets,
                    100.0 * r.straddling_fraction,
                    r.max_over_mean,
                    r.seconds.centroids,
                    r.seconds.select,
                    r.seconds.clip,
                    r.seconds.exchange
                );
            }
        }
    }
    Ok(())
}
