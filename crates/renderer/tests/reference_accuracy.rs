//! The accuracy cases on `synthetic:30` at 128×128: the reference against its committed renders
//! (premultiplied RGBA8 PNGs in `tests/data/accuracy/`), which other backends compare with too.
//!
//! Remake with `TESSERA_BLESS=1 cargo test -p renderer --test reference_accuracy`.
//! Thresholds: max channel error 2/255, mean 0.05/255.

use renderer::imagecmp::{check_reference, Rgba8Image, Thresholds};
use renderer::reference::cases::accuracy_cases;
use renderer::reference::ReferenceBackend;
use renderer::Backend;
use std::path::PathBuf;

#[test]
fn synthetic_30_cases_match_committed_renders() {
    let m = mesh::synthetic::synthetic(30);
    let arr = m
        .point_arrays
        .first()
        .expect("synthetic has a point scalar");
    let s: Vec<f64> = (0..arr.len()).map(|i| arr.magnitude(i)).collect();
    let cases = accuracy_cases("synthetic30", &m, &s, 128, 128).unwrap();
    let names: Vec<&str> = cases.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "synthetic30-iso",
            "synthetic30-smooth",
            "synthetic30-sharp",
            "synthetic30-opaque"
        ]
    );
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/accuracy");
    let mut backend = ReferenceBackend::new();
    for c in &cases {
        let t = std::time::Instant::now();
        let (tiles, _) = backend.render(&c.scene, &c.view).unwrap();
        eprintln!("{}: {:.2} s", c.name, t.elapsed().as_secs_f64());
        let img = Rgba8Image::from_premultiplied(128, 128, &tiles[0].color);
        let covered = tiles[0].color.iter().filter(|p| p[3] > 0.01).count();
        assert!(covered > 1500, "{}: only {covered} pixels drawn", c.name);
        check_reference(
            &img,
            &dir.join(format!("{}.png", c.name)),
            Thresholds { max: 2, mean: 0.05 },
        )
        .unwrap_or_else(|e| panic!("{e}"));
    }
}
