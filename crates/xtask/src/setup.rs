//! Idempotent machine set-up: installs the Debian packages Tessera needs, only when missing,
//! and the panel's end-to-end test driver (`npm ci` in crates/panel/e2e: playwright-core, which
//! drives Debian's chromium and never downloads a browser).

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
    "nodejs",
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

/// Install every missing package with apt-get (through sudo when not root), then the panel's
/// test driver. Takes well under a second when nothing is missing.
pub fn ensure_packages() -> Result<()> {
    let mut missing: Vec<&str> = PACKAGES.iter().copied().filter(|p| !installed(p)).collect();
    // NodeSource's nodejs brings npm; Debian's needs its own package.
    if !runs("npm", &["--version"]) && !installed("npm") {
        missing.push("npm");
    }
    if !missing.is_empty() {
        install(&missing)?;
    }
    ensure_panel_e2e()
}

fn runs(prog: &str, args: &[&str]) -> bool {
    Command::new(prog)
        .args(args)
        .output()
        .is_ok_and(|o| o.status.success())
}

/// The folder of the panel's Playwright script.
fn panel_e2e_dir() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../panel/e2e")
}

/// `npm ci` in crates/panel/e2e when its node_modules lacks playwright-core (the lock file pins
/// the version; PLAYWRIGHT_SKIP_BROWSER_DOWNLOAD keeps it from fetching a browser).
pub fn ensure_panel_e2e() -> Result<()> {
    let dir = panel_e2e_dir();
    if dir
        .join("node_modules/playwright-core/package.json")
        .is_file()
    {
        return Ok(());
    }
    eprintln!("xtask: npm ci in {}", dir.display());
    let st = Command::new("npm")
        .args(["ci", "--no-audit", "--no-fund"])
        .current_dir(&dir)
        .env("PLAYWRIGHT_SKIP_BROWSER_DOWNLOAD", "1")
        .status()
        .context("cannot run npm (apt-get install nodejs npm)")?;
    if !st.success() {
        bail!("npm ci in {} failed: {st}", dir.display());
    }
    Ok(())
}

fn install(missing: &[&str]) -> Result<()> {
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
    args.extend(missing);
    apt(&args)
}
