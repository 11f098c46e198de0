//! The command line of `tessera`, exactly as DESIGN.md's contract fixes it.

use clap::{Args, Parser, Subcommand, ValueEnum};
use std::path::PathBuf;

#[derive(Parser, Debug)]
#[command(
    name = "tessera",
    version,
    about = "Parallel unstructured volume rendering for display walls",
    long_about = "Renders tetrahedral meshes as translucent volumes with opaque surfaces on many MPI ranks \
                  and composites the pieces into the tiles of a display wall. Every subcommand runs as one \
                  process or under `mpirun -np P` (all ranks get the same arguments).",
    after_long_help = "Environment:\n  \
                       TESSERA_THREADS=auto|share|cores|N  worker threads per rank (auto: every core \
                       while the host has no more ranks than cores, else one each)\n  \
                       TESSERA_MPI_WAIT=auto|sleep|block   how a rank waits for MPI (sleep: gives its \
                       core away; auto sleeps when a host's ranks run more threads than it has cores)\n  \
                       TESSERA_MPI_SHM=off                 no shared-memory transport between ranks on \
                       one host\n  \
                       TESSERA_BIND=auto|keep              auto: a rank the MPI launcher bound so that \
                       the host's cores sit idle runs on all of them; keep: leave the binding"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Cmd,
}

#[derive(Subcommand, Debug)]
pub enum Cmd {
    /// Print what a mesh holds: points, cells per type, tets, arrays and ranges, bounds.
    Info {
        /// A mesh path (.vtk .vtu .pvtu .vtp .ex2/.exo/.e, PLOT3D) or synthetic:N.
        mesh: String,
        #[command(flatten)]
        input: InputArgs,
        /// Print tessera.info/1 JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Write the paper's synthetic mesh synthetic:N to a .vtu file.
    Generate {
        /// synthetic:N
        mesh: String,
        #[arg(long)]
        out: PathBuf,
        #[command(flatten)]
        write: WriteArgs,
    },
    /// Convert a mesh to .vtu (or a surface to .vtp).
    Convert {
        input: String,
        output: PathBuf,
        #[command(flatten)]
        inputs: InputArgs,
        #[command(flatten)]
        write: WriteArgs,
    },
    /// Build the kd-tree partition for several region counts and report the paper's Table 1 row.
    Partition {
        mesh: String,
        #[command(flatten)]
        input: InputArgs,
        /// Region counts, e.g. 1,2,4,8.
        #[arg(long, value_delimiter = ',', required = true)]
        regions: Vec<usize>,
        /// The cut rule: the paper's median, or the plane near it whose heavier side, clipped
        /// tets counted, is lightest.
        #[arg(long, value_enum, default_value_t = CutRule::Median)]
        cut: CutRule,
        /// Print tessera.partition/1 JSON.
        #[arg(long)]
        json: bool,
        /// Save the pieces (one per rank) as a .pvtu plus the boxes, for `tessera render`.
        #[arg(long)]
        write: Option<PathBuf>,
    },
    /// Render a mesh to tile PNGs (offscreen), under mpirun or as one process.
    Render {
        mesh: String,
        #[command(flatten)]
        render: RenderArgs,
    },
    /// The built-in demo: a synthetic volume with an opaque isosurface on a 2x2 wall.
    Demo {
        #[arg(long, default_value = "out/demo")]
        out: PathBuf,
    },
    /// Drive a display wall: one window per display rank.
    Display {
        mesh: String,
        #[command(flatten)]
        render: RenderArgs,
        #[command(flatten)]
        interactive: InteractiveArgs,
    },
    /// One window on this machine, for a user at a desk.
    View {
        mesh: String,
        #[command(flatten)]
        render: RenderArgs,
        #[command(flatten)]
        interactive: InteractiveArgs,
    },
    /// Check a wall layout, write a rankfile, or draw a preview.
    Wall {
        #[command(subcommand)]
        command: WallCmd,
    },
}

#[derive(Subcommand, Debug)]
pub enum WallCmd {
    /// Print the resolved layout as a table and a small sketch.
    Check { wall: PathBuf },
    /// Write an Open MPI rankfile placing each display rank on its host.
    Rankfile {
        wall: PathBuf,
        #[arg(long)]
        ranks: usize,
    },
    /// Draw the layout with tile ids, ranks, hosts and mullions.
    Preview {
        wall: PathBuf,
        #[arg(long)]
        out: PathBuf,
    },
}

#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum CutRule {
    Median,
    FewestCrossings,
}

impl From<CutRule> for partition::CutRule {
    fn from(c: CutRule) -> Self {
        match c {
            CutRule::Median => partition::CutRule::Median,
            CutRule::FewestCrossings => partition::CutRule::FewestCrossings,
        }
    }
}

/// Options of every command that reads a mesh.
#[derive(Args, Debug, Clone, Default)]
pub struct InputArgs {
    /// PLOT3D solution (Q) file for a PLOT3D grid.
    #[arg(long)]
    pub q: Option<PathBuf>,
}

#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Encoding {
    Raw,
    Base64,
    Binary,
    Ascii,
}

#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Compress {
    None,
    Zlib,
    Lz4,
}

/// How a .vtu is written.
#[derive(Args, Debug, Clone)]
pub struct WriteArgs {
    #[arg(long, value_enum, default_value_t = Encoding::Raw)]
    pub encoding: Encoding,
    #[arg(long, value_enum, default_value_t = Compress::None)]
    pub compress: Compress,
}

#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    Auto,
    Over,
    Z,
}

#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Strategy {
    Sequential,
    Direct,
    Reduce,
}

#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum SiStrategy {
    Auto,
    Direct,
    Bswap,
    BswapFold,
    Radixk,
    Tree,
}

#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum OnOff {
    On,
    Off,
}

/// Options of `render`, `display` and `view`.
#[derive(Args, Debug, Clone)]
pub struct RenderArgs {
    #[arg(long)]
    pub q: Option<PathBuf>,
    /// Point or cell array to render; a vector renders its magnitude, NAME:k its component k.
    #[arg(long)]
    pub array: Option<String>,
    /// Exodus time step index.
    #[arg(long, default_value_t = 0)]
    pub time: usize,
    /// Wall layout (TOML); without it one tile of --size.
    #[arg(long, conflicts_with = "size")]
    pub wall: Option<PathBuf>,
    /// One tile of WxH pixels.
    #[arg(long)]
    pub size: Option<String>,
    /// Colour-map preset name.
    #[arg(long, default_value = "Cool to Warm", conflicts_with = "tf")]
    pub preset: String,
    /// Transfer function file: TOML, or a ParaView preset .json.
    #[arg(long)]
    pub tf: Option<PathBuf>,
    /// Scalar range MIN,MAX (default: the array's global range, or the `range` of a --tf TOML
    /// file that gives one).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub range: Option<Vec<f64>>,
    /// Opacity unit distance (default ParaView's: diagonal / cbrt(input cells)).
    #[arg(long, allow_negative_numbers = true)]
    pub unit_distance: Option<f64>,
    /// Background R,G,B in 0..1 (default black; with --wall, the wall file's background).
    #[arg(long, value_delimiter = ',')]
    pub background: Option<Vec<f64>>,
    /// Camera file: Tessera's TOML or a ParaView camera file (.pvcc, what ParaView's Adjust
    /// Camera dialog saves); otherwise ParaView's reset camera, then the moves below in order.
    #[arg(long)]
    pub camera: Option<PathBuf>,
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub azimuth: f64,
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub elevation: f64,
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub roll: f64,
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    pub dolly: f64,
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    pub zoom: f64,
    /// Opaque surface file (repeatable).
    #[arg(long)]
    pub surface: Vec<PathBuf>,
    /// Opaque isosurface at VALUE (repeatable), coloured by the colour map.
    #[arg(long, allow_negative_numbers = true)]
    pub isosurface: Vec<f64>,
    /// Colour of file surfaces without colours of their own.
    #[arg(long, value_delimiter = ',', default_value = "1,1,1")]
    pub surface_color: Vec<f64>,
    #[arg(long, value_enum, default_value_t = OnOff::On)]
    pub volume: OnOff,
    #[arg(long, value_enum, default_value_t = Mode::Auto)]
    pub mode: Mode,
    /// Multi-tile strategy (default sequential for one tile, reduce otherwise).
    #[arg(long, value_enum)]
    pub strategy: Option<Strategy>,
    #[arg(long, value_enum, default_value_t = SiStrategy::Auto)]
    pub si_strategy: SiStrategy,
    #[arg(long)]
    pub radix_k: Option<usize>,
    /// The kd-tree's cut rule for the ranks' pieces: fewest-crossings (fewer clipped tets and
    /// closer balance on the real meshes) or the paper's median.
    #[arg(long, value_enum, default_value_t = CutRule::FewestCrossings)]
    pub cut: CutRule,
    /// Rendering backend; `--backend help` lists them.
    #[arg(long, default_value = "auto")]
    pub backend: String,
    /// Frames to render, the camera turning 360/F degrees of azimuth each; the last is written.
    #[arg(long, default_value_t = 1)]
    pub frames: usize,
    /// Output folder: tile-<id>.png on display ranks, wall.png on rank 0.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Write tessera.stats/1 JSON here.
    #[arg(long)]
    pub stats: Option<PathBuf>,
    /// `render`: write the camera of the frame written to --out (the last) here, a ParaView
    /// camera file for a name ending in .pvcc (ParaView's Adjust Camera dialog loads it),
    /// Tessera's TOML otherwise (for --camera).
    #[arg(long)]
    pub save_camera: Option<PathBuf>,
}

/// Options of the interactive commands.
#[derive(Args, Debug, Clone)]
pub struct InteractiveArgs {
    /// Timed input events that drive the controller.
    #[arg(long)]
    pub script: Option<PathBuf>,
    /// Serve the browser control panel; prints `panel: http://ADDR:PORT/?token=TOKEN`.
    #[arg(long)]
    pub panel: bool,
    /// The panel's ADDR:PORT (implies --panel; default 127.0.0.1 and a free port).
    #[arg(long, value_name = "ADDR:PORT")]
    pub panel_addr: Option<String>,
}
