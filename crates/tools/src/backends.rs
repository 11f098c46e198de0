//! Backend selection for `--backend`: the list, what `auto` picks here, and construction.

use anyhow::{bail, Result};
use renderer::Backend;

/// Every backend: (name, what it is).
pub const BACKENDS: [(&str, &str); 4] = [
    ("vulkan", "projected tetrahedra on the Vulkan graphics pipeline (any Vulkan GPU; lavapipe on CPU nodes)"),
    ("cpu-pt", "native projected tetrahedra on the CPU cores (rayon), exact per-pixel ray segments"),
    ("cpu-ray", "native rays walked tet to tet through shared faces on the CPU cores (rayon)"),
    ("reference", "CPU ray integrator, the ground truth of the image tests (slow)"),
];

/// Tets per sample from which `auto` prefers `cpu-ray` to `cpu-pt` on a CPU node: projected
/// tetrahedra pay a setup per tet and band, the ray walk only per fragment (measured in the
/// bench: see BENCHMARKS.md, "Rendering rate").
///
/// The samples are the whole wall's, not the piece's footprint: the ray walk also pays per
/// pixel of every tile the piece touches. Each rank's own render time under mpirun (the stats'
/// `per_rank`), cpu-ray over cpu-pt, with (tets per footprint pixel, tets per wall sample):
/// synthetic:60 at 800×800 on 1, 2 and 4 ranks (1.9–3.3, 0.45–1.7) 0.79–0.88×; its pieces
/// on a 2×2 wall of 960×540 (1.2–2.4, 0.14–0.15) 1.3–1.5×, synthetic:100's there (5.7–6.9,
/// 0.63–0.66) 0.64–0.72×; blunt fin on 1, 2, 4 ranks (0.5–4.4, 0.08–0.29) 1.15–1.7×; heated
/// disk (0.09–0.25, < 0.07) 1.6–2.6×. No footprint threshold splits these (the 2×2 wall's
/// synthetic:60 pieces lose at more tets per footprint pixel than its 4-rank 800×800 pieces
/// win at); this rule picks the faster backend in every case.
pub const RAY_TETS_PER_SAMPLE: f64 = 0.4;

/// What `auto` picks on this machine for a piece of `tets` tets drawn on `samples` samples:
/// Vulkan on a hardware GPU, else a native CPU backend (which outruns a software Vulkan device
/// on the same cores): `cpu-ray` for many tets per sample, `cpu-pt` otherwise.
pub fn auto_choice(tets: usize, samples: usize) -> &'static str {
    if renderer::vulkan::hardware_gpu_present() {
        "vulkan"
    } else if tets as f64 >= RAY_TETS_PER_SAMPLE * samples.max(1) as f64 {
        "cpu-ray"
    } else {
        "cpu-pt"
    }
}

/// The text `--backend help` prints.
pub fn help() -> String {
    let mut s = String::from("backends:\n");
    for (name, what) in BACKENDS {
        s.push_str(&format!("  {name:<10} {what}\n"));
    }
    let rule = if renderer::vulkan::hardware_gpu_present() {
        "vulkan on this machine (a hardware GPU)".to_string()
    } else {
        format!(
            "cpu-ray on this machine for a rank's piece of at least {RAY_TETS_PER_SAMPLE} tets \
             per sample of the wall, else cpu-pt"
        )
    };
    s.push_str(&format!("  auto       picks {rule}\n"));
    s
}

/// Build the backend named `name` ("auto" resolved here for a piece of `tets` tets drawn on
/// `samples` samples).
pub fn create(name: &str, tets: usize, samples: usize) -> Result<Box<dyn Backend>> {
    let name = if name == "auto" {
        auto_choice(tets, samples)
    } else {
        name
    };
    Ok(match name {
        "vulkan" => Box::new(renderer::vulkan::VulkanBackend::new()?),
        "cpu-pt" => Box::new(renderer::cpu_pt::CpuPtBackend::new()),
        "cpu-ray" => Box::new(renderer::cpu_ray::CpuRayBackend::new()),
        "reference" => Box::new(renderer::reference::ReferenceBackend::new()),
        other => bail!("unknown backend {other:?} (`--backend help` lists them)"),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn auto_picks_the_ray_walk_for_many_tets_per_sample() {
        let samples = 640_000;
        let at = (RAY_TETS_PER_SAMPLE * samples as f64).ceil() as usize;
        let (many, few) = if renderer::vulkan::hardware_gpu_present() {
            ("vulkan", "vulkan")
        } else {
            ("cpu-ray", "cpu-pt")
        };
        assert_eq!(auto_choice(at, samples), many);
        assert_eq!(auto_choice(at - 1, samples), few);
        assert_eq!(auto_choice(0, 0), few);
    }

    #[test]
    fn every_listed_cpu_backend_is_built_under_its_name() {
        for (name, _) in BACKENDS.iter().filter(|(n, _)| *n != "vulkan") {
            assert_eq!(create(name, 1, 1).unwrap().name(), *name);
        }
        assert!(create("cpu-rt", 1, 1).is_err());
        assert!(help().contains("cpu-ray"));
    }
}
