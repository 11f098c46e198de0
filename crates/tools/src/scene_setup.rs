//! Turning a rank's mesh share and the render options into what a frame needs: the scalar
//! array, its global range, the transfer function, the opaque geometry and the camera.

use crate::cli::RenderArgs;
use anyhow::{bail, Context, Result};
use comm::{Communicator, ReduceOp};
use geom::camera::Camera;
use geom::{Aabb, DVec3};
use mesh::{DataArray, Surface, TetMesh};
use renderer::transfer::TransferFunction;
use renderer::{OpaqueMesh, Piece};

/// The name the chosen scalar travels under through the partition.
pub const SCALAR: &str = "scalar";

/// `--array NAME` or `NAME:k`.
#[derive(Clone, Debug, PartialEq)]
pub struct ArraySpec {
    pub name: Option<String>,
    pub component: Option<usize>,
}

impl ArraySpec {
    pub fn parse(s: Option<&str>) -> Result<ArraySpec> {
        let Some(s) = s else {
            return Ok(ArraySpec {
                name: None,
                component: None,
            });
        };
        match s.rsplit_once(':') {
            Some((n, k))
                if !n.is_empty() && k.chars().all(|c| c.is_ascii_digit()) && !k.is_empty() =>
            {
                Ok(ArraySpec {
                    name: Some(n.to_string()),
                    component: Some(k.parse().context("--array component")?),
                })
            }
            _ => Ok(ArraySpec {
                name: Some(s.to_string()),
                component: None,
            }),
        }
    }
}

/// The names of the mesh's point arrays, then its cell arrays.
fn array_names(m: &TetMesh) -> Vec<&str> {
    m.point_arrays
        .iter()
        .chain(&m.cell_arrays)
        .map(|a| a.name.as_str())
        .collect()
}

/// The array `spec` picks in `m` (`NAME` or `NAME:k`; the first point array, else the first
/// cell array, by default) and the mesh's other arrays, for messages; None where it has none.
pub fn scalar_names(m: &TetMesh, spec: &ArraySpec) -> Option<(String, Vec<String>)> {
    let all = array_names(m);
    let name = match &spec.name {
        Some(n) => all.iter().find(|&&a| a == n)?.to_string(),
        None => all.first()?.to_string(),
    };
    let others = all
        .iter()
        .filter(|&&a| a != name)
        .map(|a| a.to_string())
        .collect();
    let label = match spec.component {
        Some(k) => format!("{name}:{k}"),
        None => name,
    };
    Some((label, others))
}

/// The warning for a rendered scalar that takes one value over the whole mesh while the range
/// follows the data (no `--range`): the default opacity ramp is then 0 everywhere and the
/// volume transparent, as in ParaView, which says nothing; this says why and what to pick.
pub fn constant_scalar_warning(
    mesh: &str,
    names: Option<&(String, Vec<String>)>,
    range: (f64, f64),
    range_given: bool,
) -> Option<String> {
    if range_given || range.0 != range.1 {
        return None;
    }
    let (what, hint) = match names {
        Some((name, others)) if !others.is_empty() => (
            format!("array {name:?}"),
            format!("; other arrays: {}", others.join(", ")),
        ),
        Some((name, _)) => (format!("array {name:?}"), String::new()),
        None => ("the rendered array".to_string(), String::new()),
    };
    Some(format!(
        "warning: {mesh}: {what} is {} at every point, so the volume is transparent under the \
         default opacity ramp; pick another with --array NAME or set --range MIN,MAX{hint}",
        range.0
    ))
}

/// Keep only the rendered scalar as the one point array named [`SCALAR`]: a vector renders its
/// magnitude (or component k), a cell array is averaged onto the points of this share (as
/// ParaView's Cell Data to Point Data does). A rank holding no points gets an empty array.
pub fn select_scalar(mut m: TetMesh, spec: &ArraySpec, mesh_name: &str) -> Result<TetMesh> {
    if m.points.is_empty() {
        m.point_arrays = vec![DataArray::new(SCALAR, 1, Vec::new())];
        m.cell_arrays.clear();
        return Ok(m);
    }
    let names = || -> String {
        let all = array_names(&m);
        if all.is_empty() {
            "none".into()
        } else {
            all.join(", ")
        }
    };
    let (array, is_cell) = match &spec.name {
        Some(n) => match (m.point_array(n), m.cell_array(n)) {
            (Some(a), _) => (a, false),
            (None, Some(a)) => (a, true),
            (None, None) => bail!("{mesh_name}: no array named {n:?} (arrays: {})", names()),
        },
        None => match (m.point_arrays.first(), m.cell_arrays.first()) {
            (Some(a), _) => (a, false),
            (None, Some(a)) => (a, true),
            (None, None) => bail!("{mesh_name}: the mesh has no point or cell arrays to render"),
        },
    };
    if let Some(k) = spec.component {
        if k >= array.components {
            bail!(
                "{mesh_name}: array {:?} has {} component(s), no component {k}",
                array.name,
                array.components
            );
        }
    }
    let value = |i: usize| match spec.component {
        Some(k) => array.tuple(i)[k],
        None => array.magnitude(i),
    };
    let values: Vec<f64> = if is_cell {
        let mut sum = vec![0.0f64; m.points.len()];
        let mut n = vec![0u32; m.points.len()];
        for (t, tet) in m.tets.iter().enumerate() {
            let v = value(t);
            for &p in tet {
                sum[p as usize] += v;
                n[p as usize] += 1;
            }
        }
        sum.iter()
            .zip(&n)
            .map(|(s, &c)| if c == 0 { 0.0 } else { s / c as f64 })
            .collect()
    } else {
        (0..array.len()).map(value).collect()
    };
    m.point_arrays = vec![DataArray::new(SCALAR, 1, values)];
    m.cell_arrays.clear();
    Ok(m)
}

/// (min, max) of the scalar over all ranks; (0, 1) when no rank has a finite value.
pub fn global_range(comm: &dyn Communicator, m: &TetMesh) -> Result<(f64, f64)> {
    let (lo, hi) = m
        .point_array(SCALAR)
        .and_then(|a| a.range(None))
        .unwrap_or((f64::INFINITY, f64::NEG_INFINITY));
    let mut v = [lo, -hi];
    comm.allreduce_f64(&mut v, ReduceOp::Min)?;
    Ok(if v[0] <= -v[1] {
        (v[0], -v[1])
    } else {
        (0.0, 1.0)
    })
}

/// Bounds of the points over all ranks.
pub fn global_bounds(comm: &dyn Communicator, boxes: &[Aabb]) -> Result<Aabb> {
    let b = boxes.iter().fold(Aabb::EMPTY, |a, b| a.union(b));
    let mut v = [b.min.x, b.min.y, b.min.z, -b.max.x, -b.max.y, -b.max.z];
    comm.allreduce_f64(&mut v, ReduceOp::Min)?;
    Ok(Aabb::new(
        DVec3::new(v[0], v[1], v[2]),
        DVec3::new(-v[3], -v[4], -v[5]),
    ))
}

/// The transfer function of `--tf` or `--preset`, rescaled to `range` (`--range`, else the
/// data range) as ParaView rescales a preset; a `--tf` TOML file that puts its nodes on a
/// `range` of its own keeps it unless `--range` is given.
pub fn transfer_function(a: &RenderArgs, range: (f64, f64)) -> Result<TransferFunction> {
    let (mut tf, own) = match &a.tf {
        Some(p) => TransferFunction::load_with_range(p).context("--tf")?,
        None => (TransferFunction::preset(&a.preset)?, None),
    };
    if a.range.is_some() || own.is_none() {
        tf.rescale(range.0, range.1);
    }
    Ok(tf)
}

/// The range to map: `--range`, else the data's.
pub fn scalar_range(a: &RenderArgs, data: (f64, f64)) -> Result<(f64, f64)> {
    match a.range.as_deref() {
        None => Ok(data),
        Some([lo, hi]) if lo.is_finite() && hi.is_finite() && lo <= hi => Ok((*lo, *hi)),
        Some(v) => bail!("--range needs MIN,MAX with MIN <= MAX, got {v:?}"),
    }
}

/// RGB in 0..1 from a `--background` or `--surface-color` value.
pub fn rgb(v: &[f64], what: &str) -> Result<[f64; 3]> {
    match v {
        [r, g, b] if v.iter().all(|c| (0.0..=1.0).contains(c)) => Ok([*r, *g, *b]),
        _ => bail!("{what} needs R,G,B with each in 0..1, got {v:?}"),
    }
}

/// Opaque geometry read from `--surface` files (rank 0) plus the mesh file's own 2D cells,
/// every point coloured (its own colours, else `--surface-color`).
pub fn file_surfaces(a: &RenderArgs, own: Surface) -> Result<Surface> {
    let color = rgb(&a.surface_color, "--surface-color")?.map(|c| c as f32);
    let mut all = Surface::default();
    let mut add = |mut s: Surface| {
        let colors = s
            .colors
            .take()
            .unwrap_or_else(|| vec![color; s.points.len()]);
        let base = all.points.len() as u32;
        all.points.extend(&s.points);
        all.colors.get_or_insert_with(Vec::new).extend(colors);
        all.triangles
            .extend(s.triangles.iter().map(|t| t.map(|i| i + base)));
        all.lines
            .extend(s.lines.iter().map(|l| l.map(|i| i + base)));
    };
    add(own);
    for p in &a.surface {
        let src = mesh::read::MeshSource::parse(&p.to_string_lossy(), None)?;
        add(mesh::read::read(&src)?.surface);
    }
    Ok(all)
}

/// The renderer's piece: f32 points and the scalar.
pub fn piece(m: &TetMesh) -> Result<Piece> {
    let empty = Vec::new();
    let scalars = m.point_array(SCALAR).map(|a| &a.values).unwrap_or(&empty);
    Ok(Piece::from_mesh(m, scalars)?)
}

/// The opaque pass: this rank's clipped file surfaces (already coloured) and its isosurfaces
/// (coloured by the colour map at their value).
pub fn opaque(
    surface: &Surface,
    piece: &Piece,
    isovalues: &[f64],
    tf: &TransferFunction,
) -> Result<OpaqueMesh> {
    let mut o = OpaqueMesh::from_surface(surface, tf, [1.0; 3])?;
    for &v in isovalues {
        o.append(&renderer::isosurface::piece_isosurface_colored(
            piece, v, tf,
        ));
    }
    Ok(o)
}

/// The camera: `--camera FILE`, or ParaView's reset camera on `bounds` followed by azimuth,
/// elevation, roll, dolly and zoom in that order.
pub fn camera(a: &RenderArgs, bounds: &Aabb, aspect: f64) -> Result<Camera> {
    if let Some(p) = &a.camera {
        let text = std::fs::read_to_string(p)
            .with_context(|| format!("cannot read camera file {}", p.display()))?;
        return Camera::from_file_text(&text)
            .with_context(|| format!("camera file {}", p.display()));
    }
    if !(a.dolly > 0.0 && a.dolly.is_finite()) {
        bail!("--dolly must be positive, got {}", a.dolly);
    }
    if !(a.zoom > 0.0 && a.zoom.is_finite()) {
        bail!("--zoom must be positive, got {}", a.zoom);
    }
    let mut c = Camera::default();
    c.reset(bounds, aspect);
    c.azimuth(a.azimuth);
    c.elevation(a.elevation);
    c.orthogonalize_view_up();
    c.roll(a.roll);
    c.dolly(a.dolly);
    c.zoom(a.zoom);
    Ok(c)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_constant_scalar_with_the_data_range_is_warned_about() {
        let names = (
            "Density".to_string(),
            vec!["Momentum".to_string(), "Pressure".to_string()],
        );
        let w = constant_scalar_warning("post.bin", Some(&names), (1.0, 1.0), false).unwrap();
        assert!(
            w.starts_with("warning: post.bin: array \"Density\" is 1 at every point"),
            "{w}"
        );
        assert!(w.ends_with("other arrays: Momentum, Pressure"), "{w}");
        assert_eq!(
            constant_scalar_warning("m", Some(&names), (0.0, 1.0), false),
            None
        );
        assert_eq!(
            constant_scalar_warning("m", Some(&names), (1.0, 1.0), true),
            None
        );
        let w = constant_scalar_warning("m", None, (2.0, 2.0), false).unwrap();
        assert!(w.contains("the rendered array is 2 at every point"), "{w}");
    }

    #[test]
    fn the_picked_array_is_named_with_its_component() {
        let m = TetMesh {
            point_arrays: vec![
                DataArray::new("Density", 1, vec![1.0]),
                DataArray::new("Momentum", 3, vec![0.0; 3]),
            ],
            ..TetMesh::default()
        };
        let first = ArraySpec::parse(None).unwrap();
        assert_eq!(
            scalar_names(&m, &first),
            Some(("Density".into(), vec!["Momentum".into()]))
        );
        let k = ArraySpec::parse(Some("Momentum:2")).unwrap();
        assert_eq!(scalar_names(&m, &k).unwrap().0, "Momentum:2");
        let nope = ArraySpec::parse(Some("Nope")).unwrap();
        assert_eq!(scalar_names(&m, &nope), None);
    }
}
