//! `.vtu` / `.vtp` / `.pvtu` round trips: a random tet mesh written in every encoding and
//! compression reads back bit for bit.

use std::path::PathBuf;

use geom::DVec3;
use mesh::xml::{
    read_pvtu, read_pvtu_share, read_vtp, read_vtu, write_vtp, write_vtu, Compression, Encoding,
};
use mesh::{DataArray, Surface, TetMesh};
use rand::{Rng, SeedableRng};

fn tmp(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("xml_roundtrip");
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// A random mesh: positive tets over random points, with awkward float values in its arrays.
fn random_mesh(seed: u64, points: usize, tets: usize) -> TetMesh {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let pts: Vec<DVec3> = (0..points)
        .map(|_| DVec3::new(rng.gen(), rng.gen(), rng.gen::<f64>() * 1e-3))
        .collect();
    let mut m = TetMesh {
        points: pts,
        source_cells: tets as u64,
        ..TetMesh::default()
    };
    while m.tets.len() < tets {
        let t: [u32; 4] = std::array::from_fn(|_| rng.gen_range(0..points as u32));
        if (1..4).any(|k| t[..k].contains(&t[k])) {
            continue;
        }
        m.tets.push(t);
        let v = m.tet_volume(m.tets.len() - 1);
        if v == 0.0 {
            m.tets.pop();
        } else if v < 0.0 {
            m.tets.last_mut().unwrap().swap(1, 2);
        }
    }
    let odd = [
        0.0,
        -0.0,
        1e-310,
        -1e300,
        f64::MAX,
        f64::MIN_POSITIVE,
        0.1 + 0.2,
        1.0 / 3.0,
    ];
    let scalar: Vec<f64> = (0..points)
        .map(|i| {
            if i < odd.len() {
                odd[i]
            } else {
                rng.gen::<f64>() * 1e5 - 5e4
            }
        })
        .collect();
    let vector: Vec<f64> = (0..3 * points).map(|_| rng.gen::<f64>() - 0.5).collect();
    let cell: Vec<f64> = (0..tets).map(|i| i as f64 * 0.25 - 3.0).collect();
    m.point_arrays = vec![
        DataArray::new("scalar", 1, scalar),
        DataArray::new("velocity <m/s> & \"v\"", 3, vector),
    ];
    m.cell_arrays = vec![DataArray::new("cell", 1, cell)];
    m
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

fn assert_same(a: &TetMesh, b: &TetMesh, what: &str) {
    assert_eq!(a.points.len(), b.points.len(), "{what}");
    for (p, q) in a.points.iter().zip(&b.points) {
        assert_eq!(bits(&p.to_array()), bits(&q.to_array()), "{what}: point");
    }
    assert_eq!(a.tets, b.tets, "{what}: tets");
    assert_eq!(a.source_cells, b.source_cells, "{what}");
    for (x, y) in [
        (&a.point_arrays, &b.point_arrays),
        (&a.cell_arrays, &b.cell_arrays),
    ] {
        assert_eq!(x.len(), y.len(), "{what}");
        for (p, q) in x.iter().zip(y) {
            assert_eq!((&p.name, p.components), (&q.name, q.components), "{what}");
            assert_eq!(bits(&p.values), bits(&q.values), "{what}: array {}", p.name);
        }
    }
}

const ENCODINGS: [Encoding; 4] = [
    Encoding::Raw,
    Encoding::Base64Appended,
    Encoding::InlineBinary,
    Encoding::Ascii,
];
const COMPRESSIONS: [Compression; 3] = [Compression::None, Compression::Zlib, Compression::Lz4];

#[test]
fn vtu_every_encoding_and_compression_round_trips_bit_for_bit() {
    // 9,000 points make the coordinates span several 32 KiB compression blocks.
    let m = random_mesh(7, 9000, 2500);
    for enc in ENCODINGS {
        for comp in COMPRESSIONS {
            let path = tmp(&format!("rt-{enc:?}-{comp:?}.vtu"));
            write_vtu(&path, &m, enc, comp).unwrap();
            let back = read_vtu(&path).unwrap_or_else(|e| panic!("{enc:?}/{comp:?}: {e}"));
            assert_same(&m, &back, &format!("{enc:?}/{comp:?}"));
        }
    }
}

#[test]
fn compressed_files_are_smaller_and_ascii_is_text() {
    let mut m = random_mesh(3, 2000, 3000);
    m.point_arrays[0].values.iter_mut().for_each(|v| *v = 1.0);
    let size = |enc, comp| {
        let p = tmp(&format!("size-{enc:?}-{comp:?}.vtu"));
        write_vtu(&p, &m, enc, comp).unwrap();
        std::fs::read(&p).unwrap()
    };
    let raw = size(Encoding::Raw, Compression::None);
    assert!(size(Encoding::Raw, Compression::Zlib).len() < raw.len() * 3 / 4);
    assert!(size(Encoding::Raw, Compression::Lz4).len() < raw.len());
    assert!(size(Encoding::Ascii, Compression::Zlib).is_ascii());
    assert!(size(Encoding::InlineBinary, Compression::None).is_ascii());
}

#[test]
fn vtp_round_trips_triangles_lines_scalars_and_colours() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let n = 50;
    let s = Surface {
        points: (0..n)
            .map(|_| DVec3::new(rng.gen(), rng.gen(), rng.gen()))
            .collect(),
        triangles: (0..40).map(|i| [i, (i + 1) % n, (i + 7) % n]).collect(),
        lines: (0..9).map(|i| [i, i + 20]).collect(),
        scalars: Some((0..n).map(|i| i as f64 * 1.5).collect()),
        colors: Some((0..n).map(|i| [i as f32 / 255.0, 1.0, 0.0]).collect()),
    };
    for enc in ENCODINGS {
        for comp in COMPRESSIONS {
            let path = tmp(&format!("rt-{enc:?}-{comp:?}.vtp"));
            write_vtp(&path, &s, enc, comp).unwrap();
            let back = read_vtp(&path).unwrap_or_else(|e| panic!("{enc:?}/{comp:?}: {e}"));
            assert_eq!(back, s, "{enc:?}/{comp:?}");
        }
    }
}

/// Writes `pieces` meshes as `.vtu` files and a `.pvtu` naming them.
fn write_pvtu(name: &str, pieces: &[TetMesh]) -> PathBuf {
    let mut xml = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"PUnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n<PUnstructuredGrid GhostLevel=\"0\">\n<PPointData><PDataArray type=\"Float64\" Name=\"scalar\"/></PPointData>\n<PPoints><PDataArray type=\"Float64\" NumberOfComponents=\"3\"/></PPoints>\n",
    );
    for (i, p) in pieces.iter().enumerate() {
        let file = format!("{name}_{i}.vtu");
        write_vtu(tmp(&file), p, Encoding::Raw, Compression::Zlib).unwrap();
        xml += &format!("<Piece Source=\"{file}\"/>\n");
    }
    xml += "</PUnstructuredGrid>\n</VTKFile>\n";
    let path = tmp(&format!("{name}.pvtu"));
    std::fs::write(&path, xml).unwrap();
    path
}

#[test]
fn pvtu_reads_all_pieces_or_a_contiguous_share() {
    let pieces: Vec<TetMesh> = (0..5)
        .map(|i| random_mesh(100 + i, 20 + i as usize, 10 + i as usize))
        .collect();
    let path = write_pvtu("five", &pieces);
    let all = read_pvtu(&path).unwrap();
    let tets: usize = pieces.iter().map(|p| p.tets.len()).sum();
    let pts: usize = pieces.iter().map(|p| p.points.len()).sum();
    assert_eq!((all.tets.len(), all.points.len()), (tets, pts));
    // Piece 1's first tet, shifted by piece 0's points.
    let shift = pieces[0].points.len() as u32;
    assert_eq!(
        all.tets[pieces[0].tets.len()],
        pieces[1].tets[0].map(|i| i + shift)
    );
    // Rank r of 2 reads pieces [5r/2, 5(r+1)/2): {0, 1} and {2, 3, 4}.
    let r0 = read_pvtu_share(&path, 0, 2).unwrap();
    let r1 = read_pvtu_share(&path, 1, 2).unwrap();
    assert_eq!(r0.tets.len(), pieces[0].tets.len() + pieces[1].tets.len());
    assert_eq!(
        r1.tets.len(),
        pieces[2..].iter().map(|p| p.tets.len()).sum::<usize>()
    );
    assert_eq!(
        r1.point_arrays[0].values[..pieces[2].points.len()],
        pieces[2].point_arrays[0].values[..]
    );
    // More ranks than pieces: some ranks get nothing.
    assert_eq!(read_pvtu_share(&path, 0, 8).unwrap().tets.len(), 0);
    assert!(read_pvtu_share(&path, 2, 2).is_err());
}

/// Read speed (run by hand: `cargo test -p mesh --release --test xml_roundtrip -- --ignored
/// --nocapture read_speed`; `SPEED_TETS` sets the size, default 1,000,000).
#[test]
#[ignore]
fn read_speed() {
    let tets = std::env::var("SPEED_TETS")
        .ok()
        .and_then(|t| t.parse().ok())
        .unwrap_or(1_000_000);
    let m = random_mesh(1, tets / 5, tets);
    for (enc, comp) in [
        (Encoding::Raw, Compression::None),
        (Encoding::Raw, Compression::Zlib),
        (Encoding::Raw, Compression::Lz4),
        (Encoding::Base64Appended, Compression::None),
    ] {
        let path = tmp(&format!("speed-{enc:?}-{comp:?}.vtu"));
        write_vtu(&path, &m, enc, comp).unwrap();
        let bytes = std::fs::metadata(&path).unwrap().len() as f64;
        let t0 = std::time::Instant::now();
        let cells = mesh::xml::read_vtu_cells(&path).unwrap();
        let parse = t0.elapsed().as_secs_f64();
        assert_eq!(cells.len(), tets);
        let t1 = std::time::Instant::now();
        let back = read_vtu(&path).unwrap();
        let whole = t1.elapsed().as_secs_f64();
        assert_eq!(back.tets.len(), tets);
        println!(
            "{enc:?}/{comp:?}: {:.1} MB, cells {:.3} s ({:.0} MB/s), with tetrahedralization {:.3} s ({:.2} Mtets/s)",
            bytes / 1e6,
            parse,
            bytes / 1e6 / parse,
            whole,
            tets as f64 / 1e6 / whole
        );
    }
}
