//! The reader front door: the mesh source (`synthetic:N` or a path), format detection from
//! content and extension, whole and per-rank reads, and the `info` summary. Every reader
//! returns [`MeshError`] (file, location, message).

use std::collections::BTreeMap;
use std::io::Read;
use std::path::{Path, PathBuf};

use rayon::prelude::*;
use serde::Serialize;

use crate::tetra::{cell_type_name, tetrahedralize, CellSoup, Tetrahedralized, VTK_HEXAHEDRON};
use crate::{DataArray, Location, MeshError, Surface, TetMesh};

/// What to read: a file (with a PLOT3D solution file and an Exodus time step) or
/// `synthetic:N`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum MeshSource {
    File {
        path: PathBuf,
        /// PLOT3D solution (`--q FILE`).
        q: Option<PathBuf>,
        /// Exodus time step index (`--time STEP`), 0 by default.
        time: usize,
    },
    Synthetic(usize),
}

impl MeshSource {
    /// `synthetic:N` or a path; `q` is the PLOT3D solution file, if any.
    pub fn parse(s: &str, q: Option<PathBuf>) -> Result<MeshSource, MeshError> {
        if let Some(n) = s.strip_prefix("synthetic:") {
            let n = n
                .parse::<usize>()
                .ok()
                .filter(|&n| (1..=crate::synthetic::MAX_N).contains(&n))
                .ok_or_else(|| {
                    MeshError::new(
                        s,
                        Location::None,
                        format!("synthetic:N needs N from 1 to {}", crate::synthetic::MAX_N),
                    )
                })?;
            return Ok(MeshSource::Synthetic(n));
        }
        Ok(MeshSource::File {
            path: PathBuf::from(s),
            q,
            time: 0,
        })
    }

    /// The same source at Exodus time step `time`.
    pub fn with_time(self, time: usize) -> MeshSource {
        match self {
            MeshSource::File { path, q, .. } => MeshSource::File { path, q, time },
            s => s,
        }
    }

    /// How the source is named in messages and `info`.
    pub fn describe(&self) -> String {
        match self {
            MeshSource::File { path, .. } => path.display().to_string(),
            MeshSource::Synthetic(n) => format!("synthetic:{n}"),
        }
    }
}

/// A file format this crate reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Format {
    Legacy,
    Vtu,
    Pvtu,
    Vtp,
    Exodus,
    Plot3d,
    Synthetic,
}

/// A read mesh: tets with arrays, the opaque surface cells, and the `info` summary.
#[derive(Clone, Debug)]
pub struct Loaded {
    pub mesh: TetMesh,
    pub surface: Surface,
    pub info: Info,
}

/// One array in [`Info`].
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ArrayInfo {
    pub name: String,
    /// "point" or "cell".
    pub association: &'static str,
    pub components: usize,
    /// Range of the value (one component) or of the magnitude; None when no value is finite.
    pub range: Option<[f64; 2]>,
    /// Per-component ranges, for arrays of more than one component.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub component_ranges: Vec<Option<[f64; 2]>>,
}

/// `tessera info`'s summary (DESIGN.md's `tessera.info/1` schema).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Info {
    pub schema: &'static str,
    pub mesh: String,
    pub format: Format,
    pub points: u64,
    /// Input cells per VTK cell type name ("HEXAHEDRON": 37479).
    pub cells: BTreeMap<String, u64>,
    pub tets: u64,
    pub arrays: Vec<ArrayInfo>,
    /// [min xyz], [max xyz]; zeros for an empty mesh.
    pub bounds: [[f64; 3]; 2],
    /// Tets with |volume| ≤ 1e-12 · (longest edge)³.
    pub degenerate_tets: u64,
    /// Tets with volume < −1e-12 · (longest edge)³.
    pub inverted_tets: u64,
    /// Input TETRA cells with negative volume, turned over into positive tets.
    pub reoriented_tets: u64,
    /// Triangles and lines of the surface (2D and 1D input cells).
    pub surface_triangles: u64,
    pub surface_lines: u64,
}

fn array_info(a: &DataArray, association: &'static str) -> ArrayInfo {
    let pair = |r: Option<(f64, f64)>| r.map(|(lo, hi)| [lo, hi]);
    ArrayInfo {
        name: a.name.clone(),
        association,
        components: a.components,
        range: pair(a.range(None)),
        component_ranges: if a.components > 1 {
            (0..a.components).map(|k| pair(a.range(Some(k)))).collect()
        } else {
            Vec::new()
        },
    }
}

/// (degenerate, inverted) tet counts with the tolerance of [`Info`]: a tet is degenerate when
/// |volume| ≤ 1e-12 · (its longest edge)³ (scale-free, so small cells of graded meshes count as
/// sound), inverted when its volume is below that.
pub fn volume_counts(m: &TetMesh) -> (u64, u64) {
    (0..m.tets.len())
        .into_par_iter()
        .map(|t| {
            let p = m.tets[t].map(|i| m.points[i as usize]);
            let l2 = geom::longest_edge_squared(&p);
            let eps = 1e-12 * l2 * l2.sqrt();
            let v = m.tet_volume(t);
            ((v.abs() <= eps) as u64, (v < -eps) as u64)
        })
        .reduce(|| (0, 0), |a, b| (a.0 + b.0, a.1 + b.1))
}

impl Info {
    /// The summary of a mesh read from `mesh` in `format`.
    pub fn new(mesh: &str, format: Format, t: &Tetrahedralized) -> Info {
        let m = &t.mesh;
        let b = if m.points.is_empty() {
            t.surface.bounds()
        } else {
            m.bounds()
        };
        let bounds = if b.is_empty() {
            [[0.0; 3]; 2]
        } else {
            [b.min.to_array(), b.max.to_array()]
        };
        let (degenerate_tets, inverted_tets) = volume_counts(m);
        let points = if m.points.is_empty() {
            t.surface.points.len()
        } else {
            m.points.len()
        };
        Info {
            schema: "tessera.info/1",
            mesh: mesh.to_string(),
            format,
            points: points as u64,
            cells: t
                .cell_counts
                .iter()
                .map(|(&ty, &n)| (cell_type_name(ty), n))
                .collect(),
            tets: m.tets.len() as u64,
            arrays: m
                .point_arrays
                .iter()
                .map(|a| array_info(a, "point"))
                .chain(m.cell_arrays.iter().map(|a| array_info(a, "cell")))
                .collect(),
            bounds,
            degenerate_tets,
            inverted_tets,
            reoriented_tets: t.reoriented,
            surface_triangles: t.surface.triangles.len() as u64,
            surface_lines: t.surface.lines.len() as u64,
        }
    }
}

impl Info {
    /// Folds another rank's share into this summary: counts add up (points on the planes that
    /// neighbouring shares have in common count twice), ranges and bounds join.
    pub fn merge(&mut self, o: &Info) {
        let join = |a: Option<[f64; 2]>, b: Option<[f64; 2]>| match (a, b) {
            (Some(a), Some(b)) => Some([a[0].min(b[0]), a[1].max(b[1])]),
            (a, b) => a.or(b),
        };
        let empty = |i: &Info| i.tets == 0 && i.points == 0;
        if empty(o) {
            return;
        }
        if empty(self) {
            self.bounds = o.bounds;
        } else {
            for a in 0..3 {
                self.bounds[0][a] = self.bounds[0][a].min(o.bounds[0][a]);
                self.bounds[1][a] = self.bounds[1][a].max(o.bounds[1][a]);
            }
        }
        self.points += o.points;
        self.tets += o.tets;
        for (k, v) in &o.cells {
            *self.cells.entry(k.clone()).or_insert(0) += v;
        }
        for a in &o.arrays {
            match self
                .arrays
                .iter_mut()
                .find(|b| b.name == a.name && b.association == a.association)
            {
                Some(b) => {
                    b.range = join(b.range, a.range);
                    for (x, y) in b.component_ranges.iter_mut().zip(&a.component_ranges) {
                        *x = join(*x, *y);
                    }
                }
                None => self.arrays.push(a.clone()),
            }
        }
        self.degenerate_tets += o.degenerate_tets;
        self.inverted_tets += o.inverted_tets;
        self.reoriented_tets += o.reoriented_tets;
        self.surface_triangles += o.surface_triangles;
        self.surface_lines += o.surface_lines;
    }
}

/// Finds a file's format from its first bytes and its extension.
pub fn detect(path: &Path) -> Result<Format, MeshError> {
    let mut head = Vec::new();
    std::fs::File::open(path)
        .and_then(|f| f.take(1024).read_to_end(&mut head))
        .map_err(|e| MeshError::new(path, Location::None, format!("cannot read: {e}")))?;
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase())
        .unwrap_or_default();
    if crate::legacy::is_legacy(&head) {
        return Ok(Format::Legacy);
    }
    let text = String::from_utf8_lossy(&head);
    if text.contains("<VTKFile") || text.trim_start().starts_with("<?xml") {
        return match ext.as_str() {
            "vtu" => Ok(Format::Vtu),
            "pvtu" => Ok(Format::Pvtu),
            "vtp" => Ok(Format::Vtp),
            _ if text.contains("\"PUnstructuredGrid\"") => Ok(Format::Pvtu),
            _ if text.contains("\"UnstructuredGrid\"") => Ok(Format::Vtu),
            _ if text.contains("\"PolyData\"") => Ok(Format::Vtp),
            _ => Err(MeshError::new(
                path,
                Location::None,
                "VTK XML file of a type other than UnstructuredGrid, PUnstructuredGrid or PolyData",
            )),
        };
    }
    if head.starts_with(b"CDF")
        || head.starts_with(b"\x89HDF")
        || matches!(ext.as_str(), "ex2" | "exo" | "e")
    {
        return Ok(Format::Exodus);
    }
    if crate::plot3d::is_plot3d_grid(path) {
        return Ok(Format::Plot3d);
    }
    Err(MeshError::new(
        path,
        Location::None,
        "unrecognised format (expected VTK legacy or XML, Exodus II, PLOT3D, or synthetic:N)",
    ))
}

fn tetra(path: &Path, soup: CellSoup) -> Result<Tetrahedralized, MeshError> {
    tetrahedralize(soup).map_err(|e| MeshError::new(path, Location::None, e.to_string()))
}

/// Reads the whole mesh.
pub fn read(src: &MeshSource) -> Result<Loaded, MeshError> {
    read_share(src, 0, 1)
}

/// Reads rank `rank`'s share of `size`: PLOT3D k-slabs, `synthetic` z-slabs, `.pvtu` pieces and
/// Exodus element runs (see [`crate::exodus`]) are split so each rank reads only its part; for
/// every other format rank 0 reads the whole mesh and the other ranks get an empty one.
pub fn read_share(src: &MeshSource, rank: usize, size: usize) -> Result<Loaded, MeshError> {
    read_share_timed(src, rank, size).map(|(l, _)| l)
}

/// Seconds spent in each step of a read ([`read_share_timed`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct ReadTimes {
    /// Reading and decoding the file(s) into cells (for `synthetic`, generating the mesh,
    /// tets included).
    pub parse_s: f64,
    /// Splitting the cells into tets.
    pub tetra_s: f64,
    /// The [`Info`] summary (ranges, bounds, degenerate and inverted tets).
    pub info_s: f64,
}

/// What a reader hands over: cells to tetrahedralize, or a finished mesh.
enum Parsed {
    Soup(CellSoup),
    Done(Tetrahedralized),
}

fn parse(src: &MeshSource, rank: usize, size: usize) -> Result<(Format, Parsed), MeshError> {
    let (path, q, time) = match src {
        MeshSource::Synthetic(n) => {
            let mesh = crate::synthetic::synthetic_share(*n, rank, size);
            let cells = BTreeMap::from([(VTK_HEXAHEDRON, mesh.source_cells)]);
            let t = Tetrahedralized {
                mesh,
                surface: Surface::default(),
                cell_counts: cells,
                reoriented: 0,
            };
            return Ok((Format::Synthetic, Parsed::Done(t)));
        }
        MeshSource::File { path, q, time } => (path, q, *time),
    };
    let format = if q.is_some() {
        Format::Plot3d
    } else {
        detect(path)?
    };
    let whole_only = !matches!(format, Format::Plot3d | Format::Pvtu | Format::Exodus);
    if whole_only && rank != 0 {
        return Ok((format, Parsed::Done(Tetrahedralized::default())));
    }
    let soup = match format {
        Format::Legacy => crate::legacy::read_legacy(path)?,
        Format::Plot3d => crate::plot3d::read_plot3d_share(path, q.as_deref(), rank, size)?,
        Format::Vtu => crate::xml::read_vtu_cells(path)?.into(),
        Format::Pvtu => crate::xml::read_pvtu_share_cells(path, rank, size)?.into(),
        Format::Exodus => crate::exodus::read_exodus_share_cells(path, time, rank, size)?.into(),
        Format::Vtp => {
            let t = Tetrahedralized {
                surface: crate::xml::read_vtp(path)?,
                ..Tetrahedralized::default()
            };
            return Ok((format, Parsed::Done(t)));
        }
        Format::Synthetic => return Ok((format, Parsed::Done(Tetrahedralized::default()))),
    };
    Ok((format, Parsed::Soup(soup)))
}

/// [`read_share`], with the time each step took.
pub fn read_share_timed(
    src: &MeshSource,
    rank: usize,
    size: usize,
) -> Result<(Loaded, ReadTimes), MeshError> {
    let clock = std::time::Instant::now();
    let (format, parsed) = parse(src, rank, size)?;
    let parse_s = clock.elapsed().as_secs_f64();
    let t = match parsed {
        Parsed::Soup(soup) => {
            let path = match src {
                MeshSource::File { path, .. } => path.clone(),
                MeshSource::Synthetic(_) => PathBuf::from(src.describe()),
            };
            tetra(&path, soup)?
        }
        Parsed::Done(t) => t,
    };
    let tetra_s = clock.elapsed().as_secs_f64() - parse_s;
    let info = Info::new(&src.describe(), format, &t);
    let info_s = clock.elapsed().as_secs_f64() - parse_s - tetra_s;
    let loaded = Loaded {
        mesh: t.mesh,
        surface: t.surface,
        info,
    };
    Ok((
        loaded,
        ReadTimes {
            parse_s,
            tetra_s,
            info_s,
        },
    ))
}
