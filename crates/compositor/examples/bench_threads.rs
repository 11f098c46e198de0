//! Quick compositor benchmark on thread ranks (no MPI): one JSON line per strategy.
//!
//! `cargo run --release -p compositor --example bench_threads -- P W H SHARE FRAMES [over|z]`

use compositor::bench::{case_bounds, copy_bandwidth, run_case};
use compositor::{ColorFormat, Mode, MultiTile, Options, SingleImage};

fn arg<T: std::str::FromStr>(i: usize, default: T) -> T {
    std::env::args()
        .nth(i)
        .and_then(|s| s.parse().ok())
        .unwrap_or(default)
}

fn main() {
    let (p, w, h) = (arg(1, 4usize), arg(2, 800usize), arg(3, 800usize));
    let (share, frames) = (arg(4, 1.0f64), arg(5, 3usize));
    let z = std::env::args().nth(6).as_deref() == Some("z");
    println!(
        "{{\"copy_bytes_per_s\": {:.3e}}}",
        copy_bandwidth(w * h * 16)
    );
    for single in [
        SingleImage::Direct,
        SingleImage::Bswap,
        SingleImage::BswapFold,
        SingleImage::RadixK,
        SingleImage::Tree,
    ] {
        let opts = Options {
            mode: if z {
                Mode::Z
            } else {
                Mode::Over {
                    order: (0..p).collect(),
                }
            },
            strategy: MultiTile::Sequential,
            single,
            radix_k: None,
            background: [0.0, 0.0, 0.0, 1.0],
            compress: false,
            format: ColorFormat::Rgba32F,
            interlace: true,
        };
        let runs = comm::threads::run_ok(p, |c| run_case(c, &opts, w, h, share, frames));
        match &runs[0] {
            Ok(f) => {
                let mut t: Vec<f64> = f.iter().map(|x| x.total_s).collect();
                t.sort_by(f64::total_cmp);
                let b = case_bounds(p, w, h, &opts);
                println!(
                    "{{\"strategy\": \"{}\", \"p\": {p}, \"w\": {w}, \"h\": {h}, \"share\": {share}, \"median_s\": {:.5}, \"blend_s\": {:.5}, \"compress_s\": {:.5}, \"bytes\": {}, \"bswap_bound\": {:.0}, \"all_but_one\": {:.0}}}",
                    single.name(),
                    t[t.len() / 2],
                    f[0].blend_s_max,
                    f[0].compress_s_max,
                    f[0].bytes_sent,
                    b.bswap_collect,
                    b.all_but_one
                );
            }
            Err(e) => eprintln!("{}: {e}", single.name()),
        }
    }
}
