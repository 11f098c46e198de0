//! Robustness of the Exodus II / netCDF-3 reader: thousands of mutated and truncated versions
//! of the committed fixtures (fixed seed) end in an error or a valid mesh, never a panic, and
//! never allocate more than a bounded multiple of the file's size in one piece.

mod xml_fuzz_util;

use xml_fuzz_util::{check_tets, fuzz};

#[test]
fn mutated_exodus_files_fail_cleanly() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/exodus");
    fuzz(&dir, "exodus", 10_000, |path| {
        mesh::exodus::read_exodus(path, 1).map(|m| check_tets(&m))
    });
}
