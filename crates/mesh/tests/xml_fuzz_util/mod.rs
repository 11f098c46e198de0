//! Shared by xml_fuzz.rs and exodus_fuzz.rs: the mutation driver, the allocation gauge and
//! the validity checks. `FUZZ_CASES=N` overrides the case count and `FUZZ_TRACE=1` prints
//! each case with its read time (for hunting slow inputs).

use std::alloc::{GlobalAlloc, Layout, System};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use proptest::prelude::*;
use proptest::sample::Index;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};

/// Records the largest single allocation while armed.
pub struct Gauge;

static LARGEST: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Gauge {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        LARGEST.fetch_max(l.size(), Ordering::Relaxed);
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, new: usize) -> *mut u8 {
        LARGEST.fetch_max(new, Ordering::Relaxed);
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.realloc(p, l, new) }
    }
}

#[global_allocator]
static GAUGE: Gauge = Gauge;

/// One edit of a file.
#[derive(Clone, Debug)]
pub enum Edit {
    Byte(Index, u8),
    /// Overwrite 4 or 8 bytes with a number, big- or little-endian.
    Word(Index, u64, bool, bool),
    Insert(Index, Vec<u8>),
    Delete(Index, usize),
    /// Replace a byte with an ASCII digit (hits XML counts and offsets).
    Digit(Index, u8),
}

fn edit() -> impl Strategy<Value = Edit> {
    let num = prop_oneof![
        Just(0u64),
        Just(1),
        Just(0xFFFF_FFFF),
        Just(u64::MAX),
        Just(1 << 31),
        0..70_000u64,
        any::<u64>()
    ];
    prop_oneof![
        (any::<Index>(), any::<u8>()).prop_map(|(i, b)| Edit::Byte(i, b)),
        (any::<Index>(), num, any::<bool>(), any::<bool>())
            .prop_map(|(i, v, w, be)| Edit::Word(i, v, w, be)),
        (any::<Index>(), prop::collection::vec(any::<u8>(), 1..6))
            .prop_map(|(i, b)| Edit::Insert(i, b)),
        (any::<Index>(), 1..40usize).prop_map(|(i, n)| Edit::Delete(i, n)),
        (any::<Index>(), 0..10u8).prop_map(|(i, d)| Edit::Digit(i, b'0' + d)),
    ]
}

fn apply(mut b: Vec<u8>, edits: &[Edit], cut: Option<Index>) -> Vec<u8> {
    for e in edits {
        if b.is_empty() {
            break;
        }
        match e {
            Edit::Byte(i, v) => {
                let i = i.index(b.len());
                b[i] = *v;
            }
            Edit::Digit(i, d) => {
                let i = i.index(b.len());
                b[i] = *d;
            }
            Edit::Word(i, v, wide, be) => {
                let bytes = match (wide, be) {
                    (true, true) => v.to_be_bytes().to_vec(),
                    (true, false) => v.to_le_bytes().to_vec(),
                    (false, true) => (*v as u32).to_be_bytes().to_vec(),
                    (false, false) => (*v as u32).to_le_bytes().to_vec(),
                };
                let i = i.index(b.len());
                let n = bytes.len().min(b.len() - i);
                b[i..i + n].copy_from_slice(&bytes[..n]);
            }
            Edit::Insert(i, ins) => {
                let i = i.index(b.len() + 1);
                b.splice(i..i, ins.iter().copied());
            }
            Edit::Delete(i, n) => {
                let i = i.index(b.len());
                let end = (i + n).min(b.len());
                b.drain(i..end);
            }
        }
    }
    if let Some(c) = cut {
        let len = c.index(b.len() + 1);
        b.truncate(len);
    }
    b
}

/// A successful read must be a consistent mesh.
pub fn check_tets(m: &mesh::TetMesh) {
    let n = m.points.len();
    assert!(m.tets.iter().all(|t| t.iter().all(|&i| (i as usize) < n)));
    assert!(m
        .point_arrays
        .iter()
        .all(|a| a.values.len() == n * a.components));
    assert!(m
        .cell_arrays
        .iter()
        .all(|a| a.values.len() == m.tets.len() * a.components));
}

/// A successful read must be a consistent surface.
#[allow(dead_code)] // exodus_fuzz reads no surfaces
pub fn check_surface(s: &mesh::Surface) {
    let n = s.points.len();
    assert!(s
        .triangles
        .iter()
        .flatten()
        .chain(s.lines.iter().flatten())
        .all(|&i| (i as usize) < n));
    assert!(s.scalars.as_ref().is_none_or(|v| v.len() == n));
    assert!(s.colors.as_ref().is_none_or(|v| v.len() == n));
}

/// Runs `cases` mutations of the files in `dir` through `read`, from a fixed seed.
pub fn fuzz(
    dir: &Path,
    tag: &str,
    cases: u32,
    read: impl Fn(&Path) -> Result<(), mesh::MeshError>,
) {
    let mut files: Vec<(PathBuf, Vec<u8>)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .map(|p| {
            let b = std::fs::read(&p).unwrap();
            (p, b)
        })
        .collect();
    files.sort();
    assert!(files.len() >= 2, "fixtures missing in {}", dir.display());
    // Every fixture reads as it is.
    for (p, _) in &files {
        read(p).unwrap_or_else(|e| panic!("{e}"));
    }
    let out = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("fuzz-{tag}"));
    std::fs::create_dir_all(&out).unwrap();
    // FUZZ_CASES overrides the count (for a quick local run).
    let cases = std::env::var("FUZZ_CASES")
        .ok()
        .and_then(|c| c.parse().ok())
        .unwrap_or(cases);
    let config = Config {
        cases,
        failure_persistence: None,
        max_shrink_iters: 200,
        ..Config::default()
    };
    let mut runner =
        TestRunner::new_with_rng(config, TestRng::from_seed(RngAlgorithm::ChaCha, &[7; 32]));
    let strategy = (
        any::<Index>(),
        prop::collection::vec(edit(), 0..5),
        prop::option::of(any::<Index>()),
    );
    let (errors, oks) = (AtomicUsize::new(0), AtomicUsize::new(0));
    runner
        .run(&strategy, |(which, edits, cut)| {
            let (src, bytes) = &files[which.index(files.len())];
            let mutated = apply(bytes.clone(), &edits, cut);
            let path = out.join(src.file_name().unwrap());
            std::fs::write(&path, &mutated).unwrap();
            LARGEST.store(0, Ordering::Relaxed);
            let t0 = std::time::Instant::now();
            let r = read(&path);
            if std::env::var_os("FUZZ_TRACE").is_some() {
                eprintln!("{:?} {} {edits:?} {cut:?}", t0.elapsed(), src.display());
            }
            let largest = LARGEST.load(Ordering::Relaxed);
            let bound = 300 * mutated.len() + (1 << 20);
            prop_assert!(
                largest <= bound,
                "allocated {largest} bytes at once for a {}-byte file",
                mutated.len()
            );
            match r {
                Ok(()) => oks.fetch_add(1, Ordering::Relaxed),
                Err(e) => {
                    let text = e.to_string();
                    prop_assert!(
                        text.contains(&*path.to_string_lossy()),
                        "error does not name the file: {text}"
                    );
                    prop_assert!(!text.contains('\n'), "error spans lines: {text:?}");
                    errors.fetch_add(1, Ordering::Relaxed)
                }
            };
            Ok(())
        })
        .unwrap();
    let (e, o) = (errors.into_inner(), oks.into_inner());
    println!("{tag}: {cases} cases, {e} errors, {o} valid meshes");
    // The mutations must reach the parsers' error paths, not just the happy path.
    assert!(e > cases as usize / 4 && o > 0, "{e} errors / {o} ok");
}
