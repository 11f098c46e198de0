//! Sort-last data partitioning (seed §4.3–4.4): a kd-tree of one convex box per rank built by
//! distributed recursive coordinate bisection, clipping of the cells (and surface triangles and
//! lines) that straddle its cuts, redistribution, and the boxes' view order.
//!
//! Entry points:
//! - [`partition`]: the distributed build under any communicator. Every rank passes its share of
//!   the mesh (any layout, possibly empty) and gets back whole tets inside its own box.
//! - [`table_row`]: the paper's Table 1 row for a list of region counts, which may exceed the
//!   rank count (leaves beyond it are sub-regions on one rank).
//! - [`KdTree::view_order`] / [`KdTree::view_order_parallel`]: front-to-back ranks per frame.
//!
//! Invariants: partition never touches Vulkan, walls or images; every collective is entered
//! by all ranks in the same order, and input errors are agreed on collectively so that every
//! rank returns the same error instead of some ranks hanging.

mod build;
mod candidates;
pub mod clip;
mod dselect;
mod exchange;
mod fewest;
pub mod fixtures;
mod pipeline;
pub mod select;
mod tree;
pub mod verify;

pub use exchange::PointPlan;
pub use pipeline::{partition, table_row};
pub use tree::{KdTree, Node};

use comm::CommError;
use geom::Aabb;
use mesh::{Surface, TetMesh};
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// How a region's cut is placed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CutRule {
    /// The paper's rule: the median centroid, an exact count split.
    #[default]
    Median,
    /// Among planes on any axis whose split is within 2% of the median's (the median's own
    /// cut among them), the one leaving the more loaded side lightest, the tets its clipping
    /// adds counted: fewer crossings where they outweigh the imbalance.
    FewestCrossings,
}

impl std::str::FromStr for CutRule {
    type Err = PartitionError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "median" => Ok(CutRule::Median),
            "fewest-crossings" => Ok(CutRule::FewestCrossings),
            other => Err(PartitionError::BadOption(format!(
                "unknown cut rule {other:?} (expected median or fewest-crossings)"
            ))),
        }
    }
}

/// Options of [`partition`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PartitionOptions {
    pub rule: CutRule,
}

/// Seconds spent in each phase (the maximum over ranks).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PhaseSeconds {
    /// Validation, centroids, global counts and bounds.
    pub centroids: f64,
    /// Building the kd-tree (the distributed selections).
    pub select: f64,
    /// Routing cells down the tree and clipping the straddling ones.
    pub clip: f64,
    /// The all-to-all-v redistribution and assembly of the pieces.
    pub exchange: f64,
}

/// Statistics of one [`partition`] on this rank.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PartitionStats {
    /// Input cells over all ranks.
    pub cells_total: u64,
    /// Input cells whose centroid fell in this rank's box (⌊N/P⌋ or ⌈N/P⌉ with the median).
    pub cells_assigned: u64,
    /// Tets this rank holds after clipping.
    pub tets_out: u64,
    /// Input cells (over all ranks) that straddled a cut and were clipped.
    pub cells_straddling: u64,
    /// Tets after clipping, summed over all ranks.
    pub tets_total: u64,
    /// This process's peak resident memory (Linux `VmHWM`) after the partition, in bytes;
    /// 0 where unknown. Thread ranks share one process.
    pub peak_rss_bytes: u64,
    pub seconds: PhaseSeconds,
}

/// The result of [`partition`] on one rank.
#[derive(Clone, Debug)]
pub struct Partitioned {
    /// Whole tets inside [`Self::my_box`] (within [`clip::SNAP_REL`] of each cell's size or
    /// [`clip::SNAP_F32`] of its coordinates), with the input's point arrays interpolated and
    /// cell arrays copied. `source_cells` is the sum of the input's `source_cells` over all
    /// ranks (what the opacity unit distance needs).
    pub mesh: TetMesh,
    /// Triangles and lines clipped to [`Self::my_box`].
    pub surface: Surface,
    pub my_box: Aabb,
    /// The whole tree; leaf `r` is rank `r`'s box.
    pub tree: KdTree,
    pub stats: PartitionStats,
    /// How this rank's input points were sent: [`PointPlan::move_values`] moves new point data
    /// of the same input mesh (a new time step) to the pieces without partitioning again.
    pub plan: PointPlan,
}

/// One row of Table 1 (`"tessera.partition/1"`'s `rows`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct RowStats {
    pub regions: usize,
    /// Tets after splitting, summed over regions.
    pub tets: u64,
    /// Share of the input cells that straddled a cut.
    pub straddling_fraction: f64,
    /// Largest region's tets over the mean.
    pub max_over_mean: f64,
    pub seconds: PhaseSeconds,
}

/// What went wrong in a partition. Input errors are found collectively: every rank returns the
/// same error, naming the rank whose input was bad.
#[derive(Debug, Error)]
pub enum PartitionError {
    #[error("rank {rank}: {message}")]
    Input { rank: usize, message: String },
    #[error("rank {rank} sent a corrupt message: {what}")]
    Corrupt { rank: usize, what: &'static str },
    #[error("{0}")]
    BadOption(String),
    #[error(transparent)]
    Comm(#[from] CommError),
}
