//! Compositor benchmark under MPI, for `cargo xtask bench`: one JSON line per strategy and
//! active share on rank 0's stdout.
//!
//! `mpirun -np P composite_bench W H SHARE[,SHARE...] FRAMES [LZ4[,LZ4] [STRATEGY[,STRATEGY]]]`
//! (LZ4: 0 or 1, lz4 on the wire off or on; default 0; STRATEGY: names among direct, bswap,
//! bswap-fold, radixk, tree; default all), on `compositor::bench::noisy_image`s. Each line
//! holds the timed frames' composite times (the first frame, a warm-up, is left out; every
//! frame starts on all ranks at once, after a barrier), the slowest rank's blend and compress
//! times, the bytes sent per frame summed over ranks, the byte bounds for a dense tile, the copy
//! bandwidth of one rank alone and of all ranks at once, and the time bound
//! ([`compositor::bench::time_bound_s`]) from the latter; beside them, to show what the time is
//! made of, the slowest rank's time in the communicator, the rate of one half-tile message
//! between two ranks ([`compositor::bench::transfer_bandwidth`]) and rank 0's single-core kernel
//! rates ([`compositor::kernels::kernel_rates`]).

use std::process::ExitCode;

use comm::mpi_comm::MpiComm;
use comm::Communicator;
use compositor::bench::{
    case_bounds, copy_bandwidth, copy_bandwidth_all, run_workload, time_bound_s,
    transfer_bandwidth, Workload,
};
use compositor::kernels::kernel_rates;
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
    lz4: Vec<bool>,
    strategies: Vec<SingleImage>,
}

/// The median of `v` (0 for none).
fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(0.0)
}

fn parse_args() -> Result<Args, String> {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let usage = "usage: composite_bench W H SHARE[,SHARE...] FRAMES [LZ4[,LZ4] [STRATEGY[,...]]]";
    if !(4..=6).contains(&a.len()) {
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
    let lz4 = a
        .get(4)
        .map_or("0", String::as_str)
        .split(',')
        .map(|s| match s {
            "0" => Ok(false),
            "1" => Ok(true),
            _ => Err(format!("LZ4: expected 0 or 1, got {s:?}")),
        })
        .collect::<Result<Vec<_>, _>>()?;
    let strategies = match a.get(5) {
        None => STRATEGIES.to_vec(),
        Some(list) => list
            .split(',')
            .map(|n| {
                STRATEGIES
                    .into_iter()
                    .find(|s| s.name() == n)
                    .ok_or_else(|| format!("STRATEGY: unknown strategy {n:?}"))
            })
            .collect::<Result<Vec<_>, _>>()?,
    };
    Ok(Args {
        lz4,
        strategies,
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
    let copy_all = match copy_bandwidth_all(&world, args.w * args.h * 16) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("composite_bench rank {rank}: copy bandwidth: {e}");
            return ExitCode::FAILURE;
        }
    };
    // Half a tile, as a binary-swap round sends; then rank 0 alone times the kernels.
    let xfer = transfer_bandwidth(&world, args.w * args.h * 8).and_then(|x| {
        let k = (rank == 0).then(|| kernel_rates(args.w, args.h, 7));
        world.barrier()?;
        Ok((x, k.unwrap_or_default()))
    });
    let (xfer, kernels) = match xfer {
        Ok(x) => x,
        Err(e) => {
            eprintln!("composite_bench rank {rank}: transfer bandwidth: {e}");
            return ExitCode::FAILURE;
        }
    };
    let mut failed = false;
    let cases = args
        .shares
        .iter()
        .flat_map(|&s| args.lz4.iter().map(move |&z| (s, z)));
    for (share, lz4) in cases {
        for &single in &args.strategies {
            let opts = Options {
                mode: Mode::Over {
                    order: (0..p).collect(),
                },
                strategy: MultiTile::Sequential,
                single,
                format: ColorFormat::Rgba32F,
                compress: lz4,
                ..Options::default()
            };
            // Noisy images: lz4 meets colours as a renderer's RGBA32F output has them.
            let work = Workload {
                w: args.w,
                h: args.h,
                share,
                frames: args.frames,
                noisy: true,
            };
            match run_workload(&world, &opts, &work) {
                Ok(frames) if rank == 0 => {
                    let timed = &frames[1..];
                    let runs: Vec<f64> = timed.iter().map(|f| f.total_s).collect();
                    let bytes = timed.iter().map(|f| f.bytes_sent).max().unwrap_or(0);
                    let b = case_bounds(p, args.w, args.h, &opts);
                    let pixel = opts.format.bytes_per_pixel();
                    let bound = time_bound_s(p, args.w * args.h, pixel, share, copy_all);
                    let line = serde_json::json!({
                        "strategy": single.name(),
                        "lz4": lz4,
                        "p": p,
                        "w": args.w,
                        "h": args.h,
                        "share": share,
                        "bytes_per_pixel": opts.format.bytes_per_pixel(),
                        "runs_s": runs,
                        "blend_s": median(timed.iter().map(|f| f.blend_s_max).collect()),
                        "compress_s": median(timed.iter().map(|f| f.compress_s_max).collect()),
                        "comm_s": median(timed.iter().map(|f| f.comm_s_max).collect()),
                        "bytes_sent": bytes,
                        "all_but_one": b.all_but_one,
                        "bswap_collect": b.bswap_collect,
                        "copy_bytes_per_s": copy,
                        "copy_all_bytes_per_s": copy_all,
                        "time_bound_s": bound,
                        "transfer_bytes_per_s": xfer,
                        "kernel_bytes_per_s": kernels,
                    });
                    println!("{line}");
                }
                Ok(_) => {}
                Err(e) => {
                    eprintln!(
                        "composite_bench rank {rank}: {} share {share} lz4 {lz4}: {e}",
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
