//! Backend selection for `--backend`: the list, what `auto` picks here, and construction.

use anyhow::{bail, Result};
use renderer::Backend;

/// Every backend: (name, what it is).
pub const BACKENDS: [(&str, &str); 3] = [
    ("vulkan", "projected tetrahedra on the Vulkan graphics pipeline (any Vulkan GPU; lavapipe on CPU nodes)"),
    ("cpu-pt", "native projected tetrahedra on the CPU cores (rayon), exact per-pixel ray segments"),
    ("reference", "CPU ray integrator, the ground truth of the image tests (slow)"),
];

/// What `auto` picks on this machine: Vulkan on a hardware GPU, else the native CPU backend,
/// which outruns a software Vulkan device on the same cores.
pub fn auto_choice() -> &'static str {
    if renderer::vulkan::hardware_gpu_present() {
        "vulkan"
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
    s.push_str(&format!(
        "  auto       picks {} on this machine\n",
        auto_choice()
    ));
    s
}

/// Build the backend named `name` ("auto" resolved here).
pub fn create(name: &str) -> Result<Box<dyn Backend>> {
    let name = if name == "auto" { auto_choice() } else { name };
    Ok(match name {
        "vulkan" => Box::new(renderer::vulkan::VulkanBackend::new()?),
        "cpu-pt" => Box::new(renderer::cpu_pt::CpuPtBackend::new()),
        "reference" => Box::new(renderer::reference::ReferenceBackend::new()),
        other => bail!("unknown backend {other:?} (`--backend help` lists them)"),
    })
}
