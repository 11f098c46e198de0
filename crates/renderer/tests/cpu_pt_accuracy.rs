//! The native CPU projected-tetrahedra backend against the CPU reference: the accuracy cases
//! on `synthetic:30` at 128×128 against the reference's committed renders
//! (`tests/data/accuracy/`, made by `TESSERA_BLESS=1 cargo test -p renderer --test
//! reference_accuracy`), and small scenes rendered live by both (camera inside the mesh, near
//! plane crossing it, opaque geometry inside, parallel projection). Thresholds on the RGBA8
//! result: max channel error 8/255 and PSNR ≥ 40 dB (the accuracy goal); a diff PNG is
//! written on failure.

use renderer::cpu_pt::CpuPtBackend;
use renderer::imagecmp::{DiffStats, Thresholds};
use renderer::reference::scenes::{live_accuracy, synthetic30_accuracy};

const TH: Thresholds = Thresholds { max: 8, mean: 1.0 };

fn assert_psnr(cases: Result<Vec<(String, DiffStats)>, String>, n: usize) {
    let cases = cases.unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(cases.len(), n);
    for (name, st) in cases {
        eprintln!(
            "{name}: max {} mean {:.3} psnr {:.1}",
            st.max, st.mean, st.psnr
        );
        assert!(st.psnr >= 40.0, "{name}: PSNR {:.1} dB", st.psnr);
    }
}

#[test]
fn synthetic_30_cases_match_the_reference() {
    assert_psnr(
        synthetic30_accuracy(&mut CpuPtBackend::new(), "cpu-pt", TH),
        4,
    );
}

/// A cube of a smooth blob from outside, from inside, cut by the near plane, with an opaque
/// square inside, and in parallel projection.
#[test]
fn live_scenes_match_the_reference() {
    assert_psnr(live_accuracy(&mut CpuPtBackend::new(), "cpu-pt", TH), 5);
}
