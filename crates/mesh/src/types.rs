//! The core data types: tetrahedral mesh, data arrays, surfaces.

use geom::{Aabb, DVec3};

/// Where an array's values live.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Association {
    Point,
    Cell,
}

/// A named array of `components` values per tuple, stored tuple-major.
#[derive(Clone, Debug, PartialEq)]
pub struct DataArray {
    pub name: String,
    pub components: usize,
    pub values: Vec<f64>,
}

impl DataArray {
    pub fn new(name: impl Into<String>, components: usize, values: Vec<f64>) -> Self {
        DataArray {
            name: name.into(),
            components: components.max(1),
            values,
        }
    }
    /// Number of tuples.
    pub fn len(&self) -> usize {
        self.values.len() / self.components.max(1)
    }
    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }
    pub fn tuple(&self, i: usize) -> &[f64] {
        &self.values[i * self.components..(i + 1) * self.components]
    }
    /// The scalar that renders for tuple `i`: the value for one component, the magnitude for more.
    pub fn magnitude(&self, i: usize) -> f64 {
        let t = self.tuple(i);
        if t.len() == 1 {
            t[0]
        } else {
            t.iter().map(|v| v * v).sum::<f64>().sqrt()
        }
    }
    /// (min, max) over finite values of component `k`, or of the magnitude when `k` is None.
    pub fn range(&self, k: Option<usize>) -> Option<(f64, f64)> {
        let mut lo = f64::INFINITY;
        let mut hi = f64::NEG_INFINITY;
        for i in 0..self.len() {
            let v = match k {
                Some(k) => self.tuple(i)[k],
                None => self.magnitude(i),
            };
            if v.is_finite() {
                lo = lo.min(v);
                hi = hi.max(v);
            }
        }
        (lo <= hi).then_some((lo, hi))
    }
}

/// A tetrahedral mesh: points, tets as four point indices, named point and cell arrays.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TetMesh {
    pub points: Vec<DVec3>,
    pub tets: Vec<[u32; 4]>,
    /// One tuple per point.
    pub point_arrays: Vec<DataArray>,
    /// One tuple per tet.
    pub cell_arrays: Vec<DataArray>,
    /// Cells of the input data set this mesh came from, before tetrahedralization (and before
    /// clipping): ParaView's opacity unit distance is counted on these.
    pub source_cells: u64,
}

impl TetMesh {
    pub fn bounds(&self) -> Aabb {
        Aabb::from_points(self.points.iter().copied())
    }
    pub fn point_array(&self, name: &str) -> Option<&DataArray> {
        self.point_arrays.iter().find(|a| a.name == name)
    }
    pub fn cell_array(&self, name: &str) -> Option<&DataArray> {
        self.cell_arrays.iter().find(|a| a.name == name)
    }
    /// Signed volume of tet `t` (positive when the fourth point is on the side of the
    /// right-handed normal of the first three, as VTK orders a tetra).
    pub fn tet_volume(&self, t: usize) -> f64 {
        let [a, b, c, d] = self.tets[t].map(|i| self.points[i as usize]);
        (b - a).cross(c - a).dot(d - a) / 6.0
    }
}

/// Opaque geometry: triangles and lines with optional per-vertex scalars or colours.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Surface {
    pub points: Vec<DVec3>,
    pub triangles: Vec<[u32; 3]>,
    pub lines: Vec<[u32; 2]>,
    /// One scalar per point (coloured through the colour map), if any.
    pub scalars: Option<Vec<f64>>,
    /// One RGB colour (0–1) per point, if any; takes precedence over `scalars`.
    pub colors: Option<Vec<[f32; 3]>>,
}

impl Surface {
    pub fn bounds(&self) -> Aabb {
        Aabb::from_points(self.points.iter().copied())
    }
}

/// Where in a file a problem was found.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Location {
    /// The file as a whole.
    None,
    /// A byte offset from the start of the file.
    Byte(u64),
    /// A 1-based line number.
    Line(usize),
    /// An XML element, a netCDF variable or another named part of the file.
    Element(String),
}

impl std::fmt::Display for Location {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Location::None => Ok(()),
            Location::Byte(b) => write!(f, "byte {b}"),
            Location::Line(l) => write!(f, "line {l}"),
            Location::Element(e) => write!(f, "{e}"),
        }
    }
}

/// A reader's or writer's error: the file, where in it, and what is wrong.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub struct MeshError {
    pub path: std::path::PathBuf,
    pub location: Location,
    pub message: String,
}

impl MeshError {
    pub fn new(
        path: impl Into<std::path::PathBuf>,
        location: Location,
        message: impl Into<String>,
    ) -> Self {
        MeshError {
            path: path.into(),
            location,
            // One line, whatever a parser's message quotes of the input.
            message: geom::one_line(&message.into()),
        }
    }
}

impl std::fmt::Display for MeshError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.location {
            Location::None => write!(f, "{}: {}", self.path.display(), self.message),
            _ => write!(
                f,
                "{}: {}: {}",
                self.path.display(),
                self.location,
                self.message
            ),
        }
    }
}
