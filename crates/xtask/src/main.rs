//! `cargo xtask`: set-up, demo, test and bench.
fn main() {}
