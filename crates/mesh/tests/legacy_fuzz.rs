//! Robustness of the VTK legacy and PLOT3D readers: mutated and truncated versions of the
//! fixtures (all ≤ 64 KB) must end in an error or a valid mesh — never a panic. Fixed seeds;
//! 10,000 legacy and 10,000 PLOT3D cases (the issue asks at least 10,000 per reader).

use std::cell::Cell;
use std::path::Path;

use mesh::legacy::parse_legacy;
use mesh::plot3d::parse_plot3d;
use mesh::tetra::{tetrahedralize, CellSoup};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed, TestRunner};

mod plot3d_writer;

/// Tokens that stress the parsers when spliced in.
const TOKENS: &[&[u8]] = &[
    b" 4294967295 ",
    b" -1 ",
    b" 1e308 ",
    b" nan ",
    b" 99999999999999999999 ",
    b"\n",
    b" 0 ",
    b"OFFSETS vtktypeint64\n",
    b"LOOKUP_TABLE default\n",
    b"METADATA\n",
    b"CELL_DATA 3\n",
    b"POINT_DATA 2\n",
    b"FIELD f 1\na 1 1 double\n",
    b"\xff\xff\xff\x7f",
    b"\0\0\0\x0c",
];

#[derive(Clone, Debug)]
enum Op {
    Flip(usize, u8),
    Set(usize, u8),
    Delete(usize, usize),
    Insert(usize, usize),
    Truncate(usize),
}

fn op() -> impl Strategy<Value = Op> {
    prop_oneof![
        3 => (any::<usize>(), any::<u8>()).prop_map(|(p, b)| Op::Flip(p, b)),
        3 => (any::<usize>(), any::<u8>()).prop_map(|(p, b)| Op::Set(p, b)),
        2 => (any::<usize>(), 1usize..16).prop_map(|(p, n)| Op::Delete(p, n)),
        3 => (any::<usize>(), 0..TOKENS.len()).prop_map(|(p, t)| Op::Insert(p, t)),
        1 => any::<usize>().prop_map(Op::Truncate),
    ]
}

fn mutate(mut b: Vec<u8>, ops: &[Op]) -> Vec<u8> {
    for o in ops {
        let len = b.len().max(1);
        match *o {
            Op::Flip(p, x) if !b.is_empty() => b[p % len] ^= x | 1,
            Op::Set(p, x) if !b.is_empty() => b[p % len] = x,
            Op::Delete(p, n) if !b.is_empty() => {
                let s = p % len;
                b.drain(s..(s + n).min(b.len()));
            }
            Op::Insert(p, t) => {
                let s = p % (b.len() + 1);
                b.splice(s..s, TOKENS[t].iter().copied());
            }
            Op::Truncate(p) => b.truncate(p % len),
            _ => {}
        }
    }
    b
}

/// A soup that parsed must tetrahedralize to a valid mesh or fail cleanly.
fn check_soup(s: CellSoup) {
    if let Ok(t) = tetrahedralize(s) {
        let m = &t.mesh;
        let n = m.points.len() as u32;
        assert!(m.tets.iter().all(|t| t.iter().all(|&v| v < n)));
        for a in &m.point_arrays {
            assert_eq!(a.values.len(), a.components * m.points.len());
        }
        for a in &m.cell_arrays {
            assert_eq!(a.values.len(), a.components * m.tets.len());
        }
        let sp = t.surface.points.len() as u32;
        assert!(t
            .surface
            .triangles
            .iter()
            .all(|t| t.iter().all(|&v| v < sp)));
    }
}

fn runner(cases: u32, seed: u64) -> TestRunner {
    TestRunner::new(Config {
        cases,
        rng_seed: RngSeed::Fixed(seed),
        failure_persistence: None,
        ..Config::default()
    })
}

#[test]
fn mutated_legacy_files_never_panic() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/legacy");
    let mut files: Vec<Vec<u8>> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "vtk"))
        .map(|p| std::fs::read(p).unwrap())
        .collect();
    files.sort();
    assert_eq!(files.len(), 30);
    assert!(files.iter().all(|f| f.len() <= 64 * 1024));
    let files = &files;
    let (cases, parsed) = (Cell::new(0), Cell::new(0));
    runner(10_000, 42)
        .run(
            &(0..files.len(), proptest::collection::vec(op(), 1..4)),
            |(f, ops)| {
                let b = mutate(files[f].clone(), &ops);
                cases.set(cases.get() + 1);
                match parse_legacy(&b, Path::new("fuzz.vtk")) {
                    Ok(s) => {
                        parsed.set(parsed.get() + 1);
                        check_soup(s);
                    }
                    Err(e) => {
                        let text = e.to_string();
                        prop_assert!(!text.contains('\n'), "error spans lines: {text:?}");
                    }
                }
                Ok(())
            },
        )
        .unwrap();
    eprintln!("legacy: {} cases, {} parsed", cases.get(), parsed.get());
    assert_eq!(cases.get(), 10_000);
    // The mutations must leave some files readable, or they test only the first check.
    assert!(parsed.get() > 300, "{}", parsed.get());
}

#[test]
fn mutated_plot3d_files_never_panic() {
    let variants = plot3d_writer::all_variants();
    let files: Vec<(Vec<u8>, Vec<u8>)> = variants
        .iter()
        .map(|&v| (plot3d_writer::write_grid(v), plot3d_writer::write_q(v)))
        .collect();
    let files = &files;
    let names = (Path::new("fuzz.xyz"), Path::new("fuzz.q"));
    let (cases, parsed) = (Cell::new(0), Cell::new(0));
    runner(10_000, 7)
        .run(
            &(
                0..files.len(),
                proptest::collection::vec(op(), 1..4),
                proptest::collection::vec(op(), 0..3),
                1usize..4,
            ),
            |(f, gops, qops, size)| {
                let g = mutate(files[f].0.clone(), &gops);
                let q = mutate(files[f].1.clone(), &qops);
                cases.set(cases.get() + 1);
                for rank in 0..size {
                    if let Ok(s) = parse_plot3d(&g, Some(&q), names, rank, size) {
                        parsed.set(parsed.get() + 1);
                        check_soup(s);
                    }
                }
                Ok(())
            },
        )
        .unwrap();
    eprintln!(
        "plot3d: {} cases, {} shares parsed",
        cases.get(),
        parsed.get()
    );
    assert_eq!(cases.get(), 10_000);
    assert!(parsed.get() > 300, "{}", parsed.get());
}
