//! Idempotent machine set-up: installs the Debian packages Tessera needs, only when missing.

use anyhow::{bail, Context, Result};
use std::process::Command;

/// Debian packages the build, the tests and the demo need.
pub const PACKAGES: &[&str] = &[
    "mesa-vulkan-drivers",
    "libvulkan1",
    "glslc",
    "openmpi-bin",
    "libopenmpi-dev",
    "libclang-dev",
    "libglfw3-dev",
    "xvfb",
    "x11-apps",
    "x11-utils",
    "imagemagick",
    "chromium",
    "fonts-dejavu-core",
];

fn installed(pkg: &str) -> bool {
    Command::new("dpkg-query")
        .args(["-W", "-f=${Status}", pkg])
        .output()
        .map(|o| String::from_utf8_lossy(&o.stdout).contains("install ok installed"))
        .unwrap_or(false)
}

fn is_root() -> bool {
    Command::new("id")
        .arg("-u")
        .output()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim() == "0")
        .unwrap_or(false)
}

/// Install every missing package with apt-get (through sudo when not root). Takes well under a
/// second when nothing is missing.
pub fn ensure_packages() -> Result<()> {
    let missing: Vec<&str> = PACKAGES.iter().copied().filter(|p| !installed(p)).collect();
    if missing.is_empty() {
        return Ok(());
    }
    eprintln!("xtask: installing {}", missing.join(" "));
    let apt = |args: &[&str]| -> Result<()> {
        let mut cmd = if is_root() {
            Command::new("apt-get")
        } else {
            let mut c = Command::new("sudo");
            c.arg("apt-get");
            c
        };
        cmd.args(args).env("DEBIAN_FRONTEND", "noninteractive");
        let st = cmd.status().context("cannot run apt-get")?;
        if !st.success() {
            bail!("apt-get {} failed: {st}", args.join(" "));
        }
        Ok(())
    };
    apt(&["update", "-q"])?;
    let mut args = vec!["install", "-y", "-q", "--no-install-recommends"];
    args.extend(&missing);
    apt(&args)
}
