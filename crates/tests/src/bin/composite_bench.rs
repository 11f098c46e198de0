//! Compositor benchmark under MPI, for `cargo xtask bench`: one JSON line per strategy and
//! active share on rank 0's stdout.
//!
//! `mpirun -np P composite_bench W H SHARE[,SHARE...] FRAMES`. Each line holds the timed
//! frames' composite times (the first frame, a warm-up, is left out), the bytes sent per frame
//! summed over ranks, the byte bounds for a dense tile, and this rank's copy bandwidth.

use std::process::ExitCode;

use comm::mpi_comm::MpiComm;
use comm::Communicator;
use compositor::bench::{case_bounds, copy_bandwidth, run_case};
use compositor::{ColorFormat, Mode, MultiTile, Options, SingleImage};

/// The ordered (over-mode) strategies a volume renderer can use.
const STRATEGIES: [SingleImage; 5] = [
    SingleImage::Direct,
    SingleImage::Bswap,
    SingleImage::BswapFold,
    SingleImage::RadixK,
    SingleImage::Tree,
];

struct Args {
    w: usize,
    h: usize,
    shares: Vec<f64>,
    frames: usize,
}

fn parse_args() -> Result<Args, String> {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let usage = "usage: composite_bench W H SHARE[,SHARE...] FRAMES";
    if a.len() != 4 {
        return Err(usage.into());
    }
    let num = |i: usize, what: &str| -> Result<usize, String> {
        a[i].parse::<usize>()
            .ok()
            .filter(|&v| v > 0 && v <= 16384)
            .ok_or_else(|| format!("{what}: expected 1..=16384, got {:?}", a[i]))
    };
    let shares = a[2]
        .split(',')
        .map(|s| {
            s.parse::<f64>()
                .ok()
                .filter(|v| (0.0..=1.0).contains(v))
                .ok_or_else(|| format!("SHARE: expected numbers in 0..=1, got {s:?}"))
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Args {
        w: num(0, "W")?,
        h: num(1, "H")?,
        shares,
        frames: num(3, "FRAMES")?.max(2),
    })
}

fn main() -> ExitCode {
    let args = match parse_args() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("composite_bench: {e}");
            return ExitCode::FAILURE;
        }
    };
    let world = match MpiComm::init() {
        Ok(w) => w,
        Err(e) => {
            eprintln!("composite_bench: {e}");
            return ExitCode::FAILURE;
        }
    };
    comm::phase::install_panic_abort(world.rank());
    let (rank, p) = (world.rank(), world.size());
    let copy = copy_bandwidth(args.w * args.h * 16);
    let mut failed = false;
    for &share in &args.shares {
        for single in STRATEGIES {
            let opts = Options {
                mode: Mode::Over {
                    order: (0..p).collect(),
                },
                strategy: MultiTile::Sequential,
                single,
                format: ColorFormat::Rgba32F,
                ..Options::default()
            };
            match run_case(&world, &opts, args.w, args.h, share, args.frames) {
                Ok(frames) if rank == 0 => {
                    let timed = &frames[1..];
                    let runs: Vec<f64> = timed.iter().map(|f| f.total_s).collect();
                    let bytes = timed.iter().map(|f| f.bytes_sent).max().unwrap_or(0);
                    let b = case_bounds(p, args.w, args.h, &opts);
                    let line = serde_json::json!({
                        "strategy": single.name(),
                        "p": p,
                        "w": args.w,
                        "h": args.h,
                        "share": share,
                        "bytes_per_pixel": opts.format.bytes_per_pixel(),
                        "runs_s": runs,
                        "bytes_sent": bytes,
                        "all_but_one": b.all_but_one,
                        "bswap_collect": b.bswap_collect,
                        "copy_bytes_per_s": copy,
                    });
                    println!("{line}");
                }
                Ok(_) => {}
                Err(e) => {
                    eprintln!(
                        "composite_bench rank {rank}: {} share {share}: {e}",
                        single.name()
                    );
                    failed = true;
                }
            }
        }
    }
    drop(world);
    if failed {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    }
}
