//! Compiles the Vulkan backend's GLSL shaders (`shaders/*.vert|frag`) to SPIR-V in `OUT_DIR`
//! with `glslc` (Debian package `glslc`), for `include_bytes!` in `src/vulkan`.
//!
//! Without `glslc` on the machine the shaders are left empty (with a build warning) so that
//! `cargo xtask setup`, which depends on this crate, can still build and install it; the build
//! script then runs again once `glslc` appears, and until then the Vulkan backend refuses to
//! start with an error naming the package. A shader that fails to compile is a build error.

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
    let mut warned = false;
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
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                if !std::mem::replace(&mut warned, true) {
                    println!(
                        "cargo:warning=no GLSL compiler `{}`: the Vulkan shaders are left empty \
                     until the Debian package `glslc` is installed (cargo xtask setup)",
                        glslc.to_string_lossy()
                    );
                }
                std::fs::write(&dst, b"").expect("write an empty shader to OUT_DIR");
                // A path that never exists makes cargo run this script on every build, until
                // glslc is there and the shaders are compiled.
                println!(
                    "cargo:rerun-if-changed={}",
                    out.join("until-glslc-is-installed").display()
                );
            }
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
