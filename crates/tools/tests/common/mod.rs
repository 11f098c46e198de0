//! Shared by the `tessera` binary's integration tests: run the binary and capture its output.

use std::process::Command;

/// The binary under test.
pub const TESSERA: &str = env!("CARGO_BIN_EXE_tessera");

/// Run `tessera ARGS`: (exit status success, stdout, stderr).
pub fn run(args: &[&str]) -> (bool, String, String) {
    let o = Command::new(TESSERA)
        .args(args)
        .output()
        .expect("run tessera");
    (
        o.status.success(),
        String::from_utf8_lossy(&o.stdout).into(),
        String::from_utf8_lossy(&o.stderr).into(),
    )
}
