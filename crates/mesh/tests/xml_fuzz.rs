//! Robustness of the VTK XML readers: thousands of mutated and truncated versions of the
//! committed fixtures (fixed seed) end in an error or a valid mesh, never a panic, and never
//! allocate more than a bounded multiple of the file's size in one piece.

mod xml_fuzz_util;

use xml_fuzz_util::{check_surface, check_tets, fuzz};

#[test]
fn mutated_vtu_and_vtp_files_fail_cleanly() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/xml");
    fuzz(&dir, "xml", 10_000, |path| {
        if path.extension().is_some_and(|e| e == "vtp") {
            mesh::xml::read_vtp(path).map(|s| check_surface(&s))
        } else {
            mesh::xml::read_vtu(path).map(|m| check_tets(&m))
        }
    });
}
