//! An IceT-class sort-last compositor for tiled display walls, over any [`comm::Communicator`].
//!
//! Every rank hands [`composite`] one premultiplied RGBA image per tile its data touches
//! (covering only its footprint, a sub-rectangle of the tile); each tile's display rank gets the
//! final tile, background applied once underneath. Images travel as sparse run-length images
//! (runs of inactive/active pixel counts, active pixels only, dense fallback, optional lz4).
//!
//! Data movement per frame: a contribution is read once into its sparse form, or not at all
//! when the tile is dense (every contribution covers the tile with every pixel active, RGBA32F:
//! the tile is then laid out row-major and the image read in place); the pieces a strategy
//! splits off borrow its pixels; each message is written once, in one pass (header, runs,
//! pixels), where the communicator sends it from (`Communicator::exchange_written`: a block of
//! the shared segment for a same-host peer); a radix-k member's last blend of full pieces is
//! written straight into its message to the display rank; received RGBA32F messages are
//! blended in place (no decoding copy); the display rank writes each pixel of the final tile
//! once, background included. On a dense over-mode RGBA32F tile the display rank's own input
//! image becomes the final tile: its last radix-k round is blended straight into it, in place
//! (no image in between), before it waits for the other members' pieces.
//!
//! Conventions: colours are premultiplied; over is `C = C_front + (1 − α_front)·C_back`. In
//! over mode a pixel is inactive when its alpha is 0; in z mode when its depth is not nearer
//! than [`FAR_DEPTH`] (nearest depth wins; exact ties go to the larger colour, so the result
//! does not depend on rank order).

mod assemble;
pub mod bench;
pub mod check;
mod cull;
mod finish;
mod frame;
mod image;
pub mod kernels;
mod layout;
mod net;
mod plan;
mod pool;
pub mod reference;
mod runs;
mod single;
mod sparse;
mod stats;
mod wire;

pub use cull::{box_footprint, tiles_touched};
pub use frame::composite;
pub use image::{ColorFormat, Image};
pub use sparse::Sparse;
pub use stats::{bytes_bounds, BytesBounds, FrameStats};
pub use wire::{decode_sparse, encode_sparse, WIRE_HEADER_BYTES};

use geom::Rect;
use thiserror::Error;

/// Depth of the far plane: a z-mode pixel with depth `>= FAR_DEPTH` (or NaN) is inactive.
pub const FAR_DEPTH: f32 = 1.0;

/// One tile of the wall: its viewport in wall pixels and the rank that displays it.
#[derive(Clone, Debug, PartialEq)]
pub struct TileSpec {
    pub id: usize,
    pub rect: Rect,
    pub display_rank: usize,
}

/// This rank's image for one tile: `image.rect` is its footprint, in wall pixels, inside the
/// tile's rect. A rank gives at most one contribution per tile.
#[derive(Clone, Debug)]
pub struct Contribution {
    pub tile: usize,
    pub image: Image,
}

/// How images combine.
#[derive(Clone, Debug, PartialEq)]
pub enum Mode {
    /// Ordered over; `order` lists every rank once, front to back.
    Over { order: Vec<usize> },
    /// Z-buffer: the nearest depth wins; every contribution needs depth.
    Z,
}

/// Multi-tile strategy.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MultiTile {
    /// Every rank takes part in each tile in turn.
    Sequential,
    /// Every contributor sends its image straight to the tile's display rank.
    Direct,
    /// Ranks grouped per tile in proportion to its contributors; single-image inside each group.
    Reduce,
}

/// Single-image strategy (inside the group of ranks that composites one tile).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SingleImage {
    /// Chosen by rank count and image size (see [`SingleImage::resolve`]).
    Auto,
    /// Every rank owns 1/g of the tile; everyone sends each piece to its owner.
    Direct,
    /// Binary swap; non-power-of-two counts by telescoping.
    Bswap,
    /// Binary swap; non-power-of-two counts by folding the extra ranks into partners first.
    BswapFold,
    /// Radix-k, group sizes factored near k (`Options::radix_k`, default 8).
    RadixK,
    /// Binary tree of whole images.
    Tree,
    /// Tree with partners paired by image size (large with small): z mode only, since it
    /// combines images out of view order; refuses ordered over.
    TreeBalanced,
}

impl SingleImage {
    /// Every strategy, `Auto` first.
    pub const ALL: [SingleImage; 7] = [
        SingleImage::Auto,
        SingleImage::Direct,
        SingleImage::Bswap,
        SingleImage::BswapFold,
        SingleImage::RadixK,
        SingleImage::Tree,
        SingleImage::TreeBalanced,
    ];

    /// The command-line name.
    pub fn name(self) -> &'static str {
        match self {
            SingleImage::Auto => "auto",
            SingleImage::Direct => "direct",
            SingleImage::Bswap => "bswap",
            SingleImage::BswapFold => "bswap-fold",
            SingleImage::RadixK => "radixk",
            SingleImage::Tree => "tree",
            SingleImage::TreeBalanced => "tree-balanced",
        }
    }

    /// Whether the strategy keeps view order (so accepts [`Mode::Over`]).
    pub fn honours_order(self) -> bool {
        self != SingleImage::TreeBalanced
    }

    /// What `Auto` means for a group of `ranks` ranks compositing `pixels` pixels: direct send
    /// for 1–3 ranks or tiny images (one round, least latency), otherwise radix-k.
    pub fn resolve(self, ranks: usize, pixels: usize) -> SingleImage {
        match self {
            SingleImage::Auto if ranks <= 3 || pixels.saturating_mul(ranks) < 65_536 => {
                SingleImage::Direct
            }
            SingleImage::Auto => SingleImage::RadixK,
            s => s,
        }
    }
}

impl MultiTile {
    pub const ALL: [MultiTile; 3] = [MultiTile::Sequential, MultiTile::Direct, MultiTile::Reduce];

    /// The command-line name.
    pub fn name(self) -> &'static str {
        match self {
            MultiTile::Sequential => "sequential",
            MultiTile::Direct => "direct",
            MultiTile::Reduce => "reduce",
        }
    }
}

impl std::str::FromStr for SingleImage {
    type Err = CompositeError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        SingleImage::ALL
            .into_iter()
            .find(|v| v.name() == s)
            .ok_or_else(|| CompositeError::UnknownStrategy(s.to_string()))
    }
}

impl std::str::FromStr for MultiTile {
    type Err = CompositeError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        MultiTile::ALL
            .into_iter()
            .find(|v| v.name() == s)
            .ok_or_else(|| CompositeError::UnknownStrategy(s.to_string()))
    }
}

/// Everything that shapes one frame's compositing; identical on every rank.
#[derive(Clone, Debug, PartialEq)]
pub struct Options {
    pub mode: Mode,
    pub strategy: MultiTile,
    pub single: SingleImage,
    /// k for radix-k (`None`: 8, IceT's measured default).
    pub radix_k: Option<usize>,
    /// Premultiplied background, applied once under each final tile.
    pub background: [f32; 4],
    /// lz4 on the wire.
    pub compress: bool,
    /// Colour format on the wire and of the final tiles.
    pub format: ColorFormat,
    /// Reorder image rows so that each rank's share samples the whole tile (IceT's default).
    /// Not applied to a dense tile (every contribution covers it with every pixel active), whose
    /// shares are balanced anyway and whose images are then read in place.
    pub interlace: bool,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            mode: Mode::Z,
            strategy: MultiTile::Sequential,
            single: SingleImage::Auto,
            radix_k: None,
            background: [0.0, 0.0, 0.0, 1.0],
            compress: false,
            format: ColorFormat::Rgba32F,
            interlace: true,
        }
    }
}

/// A displayed tile: its id (from [`TileSpec::id`]) and final image (the tile's full rect).
#[derive(Clone, Debug)]
pub struct TileOutput {
    pub id: usize,
    pub image: Image,
}

/// Why a frame failed. Every rank returns an error when any rank fails.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum CompositeError {
    #[error("compositor: rank {rank}: invalid input: {msg}")]
    Invalid { rank: usize, msg: String },
    #[error(
        "compositor: strategy {0} cannot honour ordered over (use z mode or another strategy)"
    )]
    OrderUnsupported(&'static str),
    #[error("compositor: unknown strategy {0:?}")]
    UnknownStrategy(String),
    #[error("compositor: bad message from rank {from}: {msg}")]
    Decode { from: usize, msg: String },
    #[error("compositor: rank {0} failed during the frame")]
    PeerFailed(usize),
    #[error("compositor: {0}")]
    Comm(#[from] comm::CommError),
}
