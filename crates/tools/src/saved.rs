//! Saved partitions: `tessera partition --write DIR` stores each rank's clipped piece as
//! `piece-<r>.vtu`, a `partition.pvtu` index and `partition.json` (the kd-tree and the input's
//! cell count); `tessera render DIR` (or `DIR/partition.pvtu`) on the same number of ranks
//! loads them instead of partitioning again.

use anyhow::{bail, Context, Result};
use comm::Communicator;
use geom::Aabb;
use mesh::TetMesh;
use partition::{KdTree, Node};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The index file's name.
pub const INDEX: &str = "partition.json";
const SCHEMA: &str = "tessera.saved-partition/1";

#[derive(Serialize, Deserialize)]
struct Index {
    schema: String,
    ranks: usize,
    /// Cells of the input before tetrahedralization, over all ranks (for the unit distance).
    source_cells: u64,
    /// Tets of the input before the partition clipped any, over all ranks (a render's
    /// `tets_in`); absent in partitions saved before it was recorded.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    input_tets: Option<u64>,
    root: Aabb,
    nodes: Vec<Node>,
}

/// Write this rank's piece and, on rank 0, the index (`input_tets`: the input's tets before
/// the partition, over all ranks). Collective only through the caller's phase check.
pub fn save(
    comm: &dyn Communicator,
    dir: &Path,
    mesh: &TetMesh,
    tree: &KdTree,
    input_tets: u64,
) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let r = comm.rank();
    mesh::xml::write_vtu(
        dir.join(format!("piece-{r}.vtu")),
        mesh,
        mesh::xml::Encoding::Raw,
        mesh::xml::Compression::None,
    )?;
    if r == 0 {
        let pieces: Vec<String> = (0..comm.size()).map(|i| format!("piece-{i}.vtu")).collect();
        mesh::xml::write_pvtu(dir.join("partition.pvtu"), &pieces, mesh)?;
        let index = Index {
            schema: SCHEMA.into(),
            ranks: comm.size(),
            source_cells: mesh.source_cells,
            input_tets: Some(input_tets),
            root: tree.root_box(),
            nodes: tree.nodes().to_vec(),
        };
        std::fs::write(dir.join(INDEX), serde_json::to_string_pretty(&index)?)
            .with_context(|| format!("cannot write {}", dir.join(INDEX).display()))?;
    }
    Ok(())
}

/// The folder of a saved partition named by `mesh_arg` (the folder or its `partition.pvtu`), if
/// it is one.
pub fn saved_dir(mesh_arg: &str) -> Option<PathBuf> {
    let p = Path::new(mesh_arg);
    let dir = if p.is_dir() {
        p.to_path_buf()
    } else if p.file_name()? == "partition.pvtu" {
        p.parent()?.to_path_buf()
    } else {
        return None;
    };
    dir.join(INDEX).is_file().then_some(dir)
}

/// What a saved partition gives this job.
pub struct Loaded {
    pub saved: Saved,
    /// The tets of the input it was made from, where the index records them.
    pub input_tets: Option<u64>,
}

/// How a saved partition is used.
pub enum Saved {
    /// Saved for this many ranks: this rank's piece and the tree.
    Piece(TetMesh, KdTree),
    /// Saved for another rank count: read `partition.pvtu` and partition again; the input's
    /// cell count (for the unit distance) is this.
    Other { source_cells: u64 },
}

/// Load rank `comm.rank()`'s piece and the tree when the partition was saved for this many
/// ranks.
pub fn load(comm: &dyn Communicator, dir: &Path) -> Result<Loaded> {
    let ip = dir.join(INDEX);
    let text =
        std::fs::read_to_string(&ip).with_context(|| format!("cannot read {}", ip.display()))?;
    let index: Index = serde_json::from_str(&text)
        .with_context(|| format!("{}: not a saved partition", ip.display()))?;
    if index.schema != SCHEMA {
        bail!(
            "{}: schema {:?}, expected {SCHEMA}",
            ip.display(),
            index.schema
        );
    }
    let input_tets = index.input_tets;
    if index.ranks != comm.size() {
        return Ok(Loaded {
            saved: Saved::Other {
                source_cells: index.source_cells,
            },
            input_tets,
        });
    }
    let tree = KdTree::from_nodes(index.nodes, index.root)
        .with_context(|| format!("{}: the kd-tree is malformed", ip.display()))?;
    if tree.leaves() != comm.size() {
        bail!(
            "{}: the kd-tree has {} leaves for {} ranks",
            ip.display(),
            tree.leaves(),
            comm.size()
        );
    }
    let mut m = mesh::xml::read_vtu(dir.join(format!("piece-{}.vtu", comm.rank())))?;
    m.source_cells = index.source_cells;
    Ok(Loaded {
        saved: Saved::Piece(m, tree),
        input_tets,
    })
}
