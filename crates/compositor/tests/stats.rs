//! Statistics: bytes sent against the bounds, shrinking with the active share.

use compositor::bench::{case_bounds, run_case};
use compositor::{ColorFormat, Mode, MultiTile, Options, SingleImage, WIRE_HEADER_BYTES};

fn opts(single: SingleImage, z: bool, p: usize) -> Options {
    Options {
        mode: if z {
            Mode::Z
        } else {
            Mode::Over {
                order: (0..p).rev().collect(),
            }
        },
        strategy: MultiTile::Sequential,
        single,
        radix_k: Some(4),
        background: [0.0, 0.0, 0.0, 1.0],
        compress: false,
        format: ColorFormat::Rgba32F,
        interlace: true,
    }
}

#[test]
fn dense_bytes_meet_the_bswap_bound() {
    for p in [2usize, 4, 8] {
        for single in [SingleImage::Bswap, SingleImage::RadixK] {
            for z in [false, true] {
                let o = opts(single, z, p);
                let sums =
                    comm::threads::run_ok(p, |c| run_case(c, &o, 64, 64, 1.0, 1).unwrap()[0]);
                let s = sums[0];
                let bound = case_bounds(p, 64, 64, &o).bswap_collect;
                let payload =
                    s.bytes_sent as f64 - (s.messages_sent as usize * WIRE_HEADER_BYTES) as f64;
                // Dense images, 64·64 divisible by p: exactly the bound, plus headers.
                assert_eq!(payload, bound, "p={p} {single:?} z={z}");
                assert!(s.bytes_sent as f64 <= 1.05 * bound);
            }
        }
    }
}

#[test]
fn bytes_shrink_with_active_share() {
    for p in [3usize, 4] {
        for z in [false, true] {
            let o = opts(SingleImage::Bswap, z, p);
            let bytes: Vec<u64> = [0.1, 0.5, 1.0]
                .iter()
                .map(|&share| {
                    comm::threads::run_ok(p, |c| {
                        run_case(c, &o, 80, 60, share, 1).unwrap()[0].bytes_sent
                    })[0]
                })
                .collect();
            assert!(
                bytes[0] < bytes[1] && bytes[1] < bytes[2],
                "p={p} z={z}: {bytes:?}"
            );
            // 10 % active: well under a fifth of the dense traffic.
            assert!(bytes[0] * 5 < bytes[2], "p={p} z={z}: {bytes:?}");
        }
    }
}

#[test]
fn lz4_shrinks_dense_synthetic_images() {
    let p = 4;
    let mut o = opts(SingleImage::RadixK, false, p);
    let plain = comm::threads::run_ok(p, |c| {
        run_case(c, &o, 64, 64, 1.0, 1).unwrap()[0].bytes_sent
    })[0];
    o.compress = true;
    let packed = comm::threads::run_ok(p, |c| {
        run_case(c, &o, 64, 64, 1.0, 1).unwrap()[0].bytes_sent
    })[0];
    assert!(packed < plain, "{packed} {plain}");
}

#[test]
fn noisy_images_defeat_lz4_but_not_sparse_encoding() {
    use compositor::bench::{run_workload, Workload};
    let p = 2;
    let mut o = opts(SingleImage::RadixK, false, p);
    let work = |share| Workload {
        w: 64,
        h: 64,
        share,
        frames: 1,
        noisy: true,
    };
    let bytes = |o: &compositor::Options, share| {
        comm::threads::run_ok(p, |c| {
            run_workload(c, o, &work(share)).unwrap()[0].bytes_sent
        })[0]
    };
    let (plain, sparse) = (bytes(&o, 1.0), bytes(&o, 0.25));
    o.compress = true;
    let packed = bytes(&o, 1.0);
    // Dense RGBA32F, no header savings: at P = 2 bswap-and-collect moves (1 + 1/2)·N·16 bytes.
    assert!(plain as f64 >= 1.5 * 4096.0 * 16.0, "{plain}");
    // lz4 saves under a tenth on noisy colours; a quarter active sends well under half.
    assert!(packed as f64 > 0.9 * plain as f64, "{packed} {plain}");
    assert!(sparse * 2 < plain, "{sparse} {plain}");
}

#[test]
fn radix_k_tuning_agrees_across_ranks() {
    let p = 4;
    let o = opts(SingleImage::RadixK, true, p);
    let ks = comm::threads::run_ok(p, |c| {
        compositor::bench::tune_radix_k(c, &o, 32, 32, 0.5, 3).unwrap()
    });
    assert!(
        ks.iter().all(|&k| k == ks[0] && [2, 4].contains(&k)),
        "{ks:?}"
    );
}

#[test]
fn frame_stats_serialize_plainly() {
    let s = compositor::FrameStats {
        total_s: 0.5,
        bytes_sent: 7,
        messages_received: 2,
        ..Default::default()
    };
    let v = serde_json::to_value(s).unwrap();
    assert_eq!(v["total_s"], 0.5);
    assert_eq!(v["bytes_sent"], 7);
    assert_eq!(v["messages_received"], 2);
    assert_eq!(v.as_object().unwrap().len(), 8);
    let back: compositor::FrameStats = serde_json::from_value(v).unwrap();
    assert_eq!(back, s);
}
