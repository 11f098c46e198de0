//! PLOT3D whole-grid binary reader (`*xyz.bin` grids and `*q.bin` solutions), recognised by
//! content: one 3D grid, f32 or f64, big or little endian, with or without IBLANK, with or without
//! Fortran record markers, with or without a leading grid count of 1 — all detected from the
//! header and the file size. Trailing bytes after the data are tolerated.
//!
//! The Q file's five planes (density, momentum x/y/z, stagnation energy) become point arrays
//! with ParaView's names: Density, Momentum (3 components), StagnationEnergy, Pressure
//! ((γ − 1)(E − ½ρ|v|²), γ = 1.4) and VelocityMagnitude. IBLANK is applied as VTK does: cells
//! touching a point with IBLANK 0 (a hole) are left out; other values (1, negative
//! interpolation-boundary or positive overlapping-grid numbers) keep the point.
//!
//! [`read_plot3d_share`] reads only the k-planes of one rank's slab of hex layers (plus the one
//! plane it shares with the next rank), seeking in the files.

use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::Path;

use geom::DVec3;

use crate::synthetic::slab;
use crate::tetra::{CellSoup, Topology, VTK_HEXAHEDRON};
use crate::{DataArray, Location, MeshError};

/// The ratio of specific heats used for Pressure.
pub const GAMMA: f64 = 1.4;

/// Random access to a file's bytes (a file on disk or a buffer).
pub trait ReadAt {
    fn size(&self) -> u64;
    fn read_at(&self, offset: u64, buf: &mut [u8]) -> std::io::Result<()>;
}

/// A file held in memory.
#[derive(Clone, Copy, Debug)]
pub struct Mem<'a>(pub &'a [u8]);

impl ReadAt for Mem<'_> {
    fn size(&self) -> u64 {
        self.0.len() as u64
    }
    fn read_at(&self, offset: u64, buf: &mut [u8]) -> std::io::Result<()> {
        let s = usize::try_from(offset).ok().filter(|&s| s <= self.0.len());
        match s.and_then(|s| self.0.get(s..s.checked_add(buf.len())?)) {
            Some(src) => {
                buf.copy_from_slice(src);
                Ok(())
            }
            None => Err(std::io::ErrorKind::UnexpectedEof.into()),
        }
    }
}

impl ReadAt for File {
    fn size(&self) -> u64 {
        self.metadata().map_or(0, |m| m.len())
    }
    fn read_at(&self, offset: u64, buf: &mut [u8]) -> std::io::Result<()> {
        let mut f = self;
        f.seek(SeekFrom::Start(offset))?;
        f.read_exact(buf)
    }
}

/// Where a grid file's data lie.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct GridLayout {
    pub big_endian: bool,
    pub record_markers: bool,
    pub dims: [usize; 3],
    /// Bytes per coordinate: 4 or 8.
    pub precision: usize,
    pub iblank: bool,
    /// Offset of the first X coordinate.
    pub data_offset: u64,
}

/// Where a solution (Q) file's data lie.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct QLayout {
    pub big_endian: bool,
    pub precision: usize,
    /// fsmach, alpha, re, time.
    pub header: [f64; 4],
    /// Offset of the first density value.
    pub data_offset: u64,
}

fn int_at(src: &dyn ReadAt, off: u64, big: bool) -> Option<u64> {
    let mut b = [0u8; 4];
    src.read_at(off, &mut b).ok()?;
    let v = if big {
        i32::from_be_bytes(b)
    } else {
        i32::from_le_bytes(b)
    };
    u64::try_from(v).ok()
}

fn decode(b: &[u8], precision: usize, big: bool) -> f64 {
    if precision == 8 {
        let a = [b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]];
        if big {
            f64::from_be_bytes(a)
        } else {
            f64::from_le_bytes(a)
        }
    } else {
        let a = [b[0], b[1], b[2], b[3]];
        (if big {
            f32::from_be_bytes(a)
        } else {
            f32::from_le_bytes(a)
        }) as f64
    }
}

/// The header's (dims, offset after the dims record) for one guess of byte order, markers and
/// grid-count prefix.
fn header(src: &dyn ReadAt, big: bool, markers: bool, prefix: bool) -> Option<([usize; 3], u64)> {
    let mut off = 0u64;
    if prefix {
        if markers {
            (int_at(src, 0, big)? == 4 && int_at(src, 8, big)? == 4).then_some(())?;
            off = 4;
        }
        (int_at(src, off, big)? == 1).then_some(())?;
        off += if markers { 8 } else { 4 };
    }
    if markers {
        (int_at(src, off, big)? == 12 && int_at(src, off + 16, big)? == 12).then_some(())?;
        off += 4;
    }
    let mut dims = [0usize; 3];
    for (a, d) in dims.iter_mut().enumerate() {
        *d = usize::try_from(int_at(src, off + 4 * a as u64, big)?).ok()?;
        (*d >= 1).then_some(())?;
    }
    off += if markers { 16 } else { 12 };
    Some((dims, off))
}

fn point_count(dims: [usize; 3]) -> Option<u64> {
    (dims[0] as u64)
        .checked_mul(dims[1] as u64)?
        .checked_mul(dims[2] as u64)
}

/// Trailing bytes tolerated after the data of a file without record markers.
fn trailing_ok(trailing: u64, data: u64) -> bool {
    trailing <= 4096 + data / 16
}

/// Detects a grid file's layout from its header and size.
pub fn detect_grid(src: &dyn ReadAt) -> Option<GridLayout> {
    let len = src.size();
    let mut best: Option<(u64, GridLayout)> = None;
    for big in [true, false] {
        for markers in [false, true] {
            for prefix in [false, true] {
                let Some((dims, off)) = header(src, big, markers, prefix) else {
                    continue;
                };
                let Some(n) = point_count(dims) else { continue };
                for (precision, iblank) in [(4, false), (4, true), (8, false), (8, true)] {
                    let Some(need) = n.checked_mul(3 * precision + 4 * iblank as u64) else {
                        continue;
                    };
                    let (data_offset, trailing) = if markers {
                        if int_at(src, off, big) != Some(need) {
                            continue;
                        }
                        let end = off.saturating_add(4).saturating_add(need);
                        if end.saturating_add(4) > len || int_at(src, end, big) != Some(need) {
                            continue;
                        }
                        (off + 4, len - end - 4)
                    } else {
                        match len.checked_sub(off).and_then(|r| r.checked_sub(need)) {
                            Some(t) if trailing_ok(t, need) => (off, t),
                            _ => continue,
                        }
                    };
                    let layout = GridLayout {
                        big_endian: big,
                        record_markers: markers,
                        dims,
                        precision: precision as usize,
                        iblank,
                        data_offset,
                    };
                    if best.as_ref().is_none_or(|(t, _)| trailing < *t) {
                        best = Some((trailing, layout));
                    }
                }
            }
        }
    }
    best.map(|b| b.1)
}

/// Detects a Q file's layout; its dims must be the grid's.
pub fn detect_q(src: &dyn ReadAt, grid: &GridLayout) -> Option<QLayout> {
    let len = src.size();
    let n = point_count(grid.dims)?;
    let mut best: Option<(u64, QLayout)> = None;
    for big in [grid.big_endian, !grid.big_endian] {
        for markers in [false, true] {
            for prefix in [false, true] {
                let Some((dims, off)) = header(src, big, markers, prefix) else {
                    continue;
                };
                if dims != grid.dims {
                    continue;
                }
                for precision in [4u64, 8] {
                    let data = n.checked_mul(5 * precision)?;
                    let (hdr, data_offset, trailing) = if markers {
                        let m = int_at(src, off, big);
                        if m == Some(4 * precision) {
                            // Separate records for the 4 header values and the 5 planes.
                            let d = off + 8 + 4 * precision;
                            let end = d.saturating_add(4).saturating_add(data);
                            if int_at(src, d - 4, big) != Some(4 * precision)
                                || int_at(src, d, big) != Some(data)
                                || end.saturating_add(4) > len
                                || int_at(src, end, big) != Some(data)
                            {
                                continue;
                            }
                            (off + 4, d + 4, len - d - 8 - data)
                        } else if m == Some(4 * precision + data) {
                            let end = (off + 4 + 4 * precision).saturating_add(data);
                            if end.saturating_add(4) > len || int_at(src, end, big) != m {
                                continue;
                            }
                            (off + 4, off + 4 + 4 * precision, len - end - 4)
                        } else {
                            continue;
                        }
                    } else {
                        let need = data.saturating_add(4 * precision);
                        match len.checked_sub(off).and_then(|r| r.checked_sub(need)) {
                            Some(t) if trailing_ok(t, need) => (off, off + 4 * precision, t),
                            _ => continue,
                        }
                    };
                    let mut hb = vec![0u8; 4 * precision as usize];
                    if src.read_at(hdr, &mut hb).is_err() {
                        continue;
                    }
                    let mut header = [0.0; 4];
                    for (h, b) in header.iter_mut().zip(hb.chunks_exact(precision as usize)) {
                        *h = decode(b, precision as usize, big);
                    }
                    let q = QLayout {
                        big_endian: big,
                        precision: precision as usize,
                        header,
                        data_offset,
                    };
                    if best.as_ref().is_none_or(|(t, _)| trailing < *t) {
                        best = Some((trailing, q));
                    }
                }
            }
        }
    }
    best.map(|b| b.1)
}

/// Whether the file at `path` is a PLOT3D grid file (by content).
pub fn is_plot3d_grid(path: &Path) -> bool {
    File::open(path)
        .ok()
        .and_then(|f| detect_grid(&f))
        .is_some()
}

/// The whole grid (and solution), as a cell soup.
pub fn read_plot3d(xyz: &Path, q: Option<&Path>) -> Result<CellSoup, MeshError> {
    read_plot3d_share(xyz, q, 0, 1)
}

/// Rank `rank`'s slab of `size`: hex layers `synthetic::slab(nk - 1, rank, size)` and their
/// k-planes, read by seeking. Its cells' parity follows the global k, so shares agree with the
/// whole grid.
pub fn read_plot3d_share(
    xyz: &Path,
    q: Option<&Path>,
    rank: usize,
    size: usize,
) -> Result<CellSoup, MeshError> {
    let open = |p: &Path| {
        File::open(p).map_err(|e| MeshError::new(p, Location::None, format!("cannot open: {e}")))
    };
    let gf = open(xyz)?;
    let qf = q.map(open).transpose()?;
    let qsrc = qf.as_ref().map(|f| f as &dyn ReadAt);
    plot3d_share(&gf, xyz, qsrc.zip(q), rank, size)
}

/// [`read_plot3d_share`] over in-memory files (`names` only name them in errors).
pub fn parse_plot3d(
    xyz: &[u8],
    q: Option<&[u8]>,
    names: (&Path, &Path),
    rank: usize,
    size: usize,
) -> Result<CellSoup, MeshError> {
    let q = q.map(Mem);
    let qsrc = q.as_ref().map(|q| (q as &dyn ReadAt, names.1));
    plot3d_share(&Mem(xyz), names.0, qsrc, rank, size)
}

fn plot3d_share(
    grid: &dyn ReadAt,
    gpath: &Path,
    q: Option<(&dyn ReadAt, &Path)>,
    rank: usize,
    size: usize,
) -> Result<CellSoup, MeshError> {
    let g = detect_grid(grid).ok_or_else(|| {
        MeshError::new(
            gpath,
            Location::Byte(0),
            "not a PLOT3D single-grid 3D file: no header and size fit (f32/f64, IBLANK, record markers)",
        )
    })?;
    let [ni, nj, nk] = g.dims;
    let n = ni * nj * nk;
    let plane = ni * nj;
    let (k0, k1) = slab(nk.saturating_sub(1), rank, size);
    let planes = if k1 > k0 { k1 - k0 + 1 } else { 0 };
    let count = planes * plane;
    let read = |src: &dyn ReadAt, path: &Path, start: usize, prec: usize, big: bool, base: u64| {
        let off = base + (start * prec) as u64;
        let mut buf = vec![0u8; count * prec];
        src.read_at(off, &mut buf)
            .map_err(|e| MeshError::new(path, Location::Byte(off), format!("cannot read: {e}")))?;
        Ok::<Vec<f64>, MeshError>(
            buf.chunks_exact(prec)
                .map(|b| decode(b, prec, big))
                .collect(),
        )
    };
    let first = k0 * plane;
    let mut xyz = Vec::with_capacity(3);
    for c in 0..3 {
        xyz.push(read(
            grid,
            gpath,
            c * n + first,
            g.precision,
            g.big_endian,
            g.data_offset,
        )?);
    }
    let points: Vec<DVec3> = (0..count)
        .map(|p| DVec3::new(xyz[0][p], xyz[1][p], xyz[2][p]))
        .collect();
    drop(xyz);
    let mut blank = Vec::new();
    if g.iblank {
        let off = g.data_offset + (3 * n * g.precision + 4 * first) as u64;
        let mut buf = vec![0u8; 4 * count];
        grid.read_at(off, &mut buf).map_err(|e| {
            MeshError::new(
                gpath,
                Location::Byte(off),
                format!("cannot read IBLANK: {e}"),
            )
        })?;
        let is_zero = |b: &[u8]| b == [0, 0, 0, 0];
        if buf.chunks_exact(4).any(is_zero) {
            blank = buf.chunks_exact(4).map(is_zero).collect();
        }
    }
    let mut point_arrays = Vec::new();
    if let Some((qsrc, qpath)) = q {
        let ql = detect_q(qsrc, &g).ok_or_else(|| {
            MeshError::new(
                qpath,
                Location::Byte(0),
                format!("not a PLOT3D solution for a {ni}x{nj}x{nk} grid: no header and size fit"),
            )
        })?;
        let mut f = Vec::with_capacity(5);
        for c in 0..5 {
            f.push(read(
                qsrc,
                qpath,
                c * n + first,
                ql.precision,
                ql.big_endian,
                ql.data_offset,
            )?);
        }
        point_arrays = derived(&f);
    }
    Ok(CellSoup {
        points,
        topology: Topology::Structured {
            dims: [ni, nj, planes],
            origin: [0, 0, k0],
            cell_type: VTK_HEXAHEDRON,
            blank,
        },
        point_arrays,
        cell_arrays: Vec::new(),
    })
}

/// ParaView's PLOT3D arrays from the five Q planes.
fn derived(q: &[Vec<f64>]) -> Vec<DataArray> {
    let (rho, e) = (&q[0], &q[4]);
    let n = rho.len();
    let mut momentum = Vec::with_capacity(3 * n);
    let mut pressure = Vec::with_capacity(n);
    let mut speed = Vec::with_capacity(n);
    for p in 0..n {
        let m = DVec3::new(q[1][p], q[2][p], q[3][p]);
        momentum.extend_from_slice(&m.to_array());
        let m2 = m.length_squared();
        // Zero density: no velocity (rather than infinities).
        let (ke, v) = if rho[p] != 0.0 {
            (0.5 * m2 / rho[p], m2.sqrt() / rho[p].abs())
        } else {
            (0.0, 0.0)
        };
        pressure.push((GAMMA - 1.0) * (e[p] - ke));
        speed.push(v);
    }
    vec![
        DataArray::new("Density", 1, rho.clone()),
        DataArray::new("Momentum", 3, momentum),
        DataArray::new("StagnationEnergy", 1, e.clone()),
        DataArray::new("Pressure", 1, pressure),
        DataArray::new("VelocityMagnitude", 1, speed),
    ]
}
