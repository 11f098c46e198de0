//! Compiles the Vulkan backend's GLSL shaders (`shaders/*.vert|frag`) to SPIR-V in `OUT_DIR`
//! with `glslc` (Debian package `glslc`), for `include_bytes!` in `src/vulkan`.

use std::path::{Path, PathBuf};
use std::process::Command;

const SHADERS: &[&str] = &[
    "opaque.vert",
    "opaque.frag",
    "line.frag",
    "volume.vert",
    "volume.frag",
];

fn main() {
    let out = PathBuf::from(std::env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    let dir = Path::new("shaders");
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-env-changed=GLSLC");
    let glslc = std::env::var_os("GLSLC").unwrap_or_else(|| "glslc".into());
    for name in SHADERS {
        let src = dir.join(name);
        println!("cargo:rerun-if-changed={}", src.display());
        let dst = out.join(format!("{name}.spv"));
        let result = Command::new(&glslc)
            .arg("-O")
            .arg("--target-env=vulkan1.0")
            .arg("-Werror")
            .arg(&src)
            .arg("-o")
            .arg(&dst)
            .output();
        match result {
            Err(e) => panic!(
                "cannot run the GLSL compiler `{}` ({e}): install the Debian package `glslc` \
                 (apt-get install glslc), or set GLSLC to its path",
                glslc.to_string_lossy()
            ),
            Ok(o) if !o.status.success() => panic!(
                "glslc failed on {}:\n{}{}",
                src.display(),
                String::from_utf8_lossy(&o.stdout),
                String::from_utf8_lossy(&o.stderr)
            ),
            Ok(_) => {}
        }
    }
}
