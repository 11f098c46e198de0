//! Nodal and element variables of an Exodus II file at one time step, for a share's nodes and
//! element parts, glommed into vectors ([`super::glom`]).

use super::glom::{glom, Group};
use super::netcdf::NcFile;
use super::{Block, Nodes, Part};
use crate::{DataArray, MeshError};

/// Names from a text variable, or `<prefix><i>` where it is missing or short.
fn names(nc: &NcFile<'_>, var: &str, count: usize, prefix: &str) -> Result<Vec<String>, MeshError> {
    let mut names = match nc.var(var) {
        Some(v) => nc.read_strings(v)?,
        None => Vec::new(),
    };
    names.truncate(count);
    for i in names.len()..count {
        names.push(format!("{prefix}{}", i + 1));
    }
    for (i, name) in names.iter_mut().enumerate() {
        if name.is_empty() {
            *name = format!("{prefix}{}", i + 1);
        }
    }
    Ok(names)
}

/// The arrays of `groups` from one value list per variable (each `len` tuples long).
fn assemble(groups: Vec<Group>, mut columns: Vec<Vec<f64>>) -> Vec<DataArray> {
    groups
        .into_iter()
        .map(|g| {
            if let [i] = g.members[..] {
                return DataArray::new(g.name, 1, std::mem::take(&mut columns[i]));
            }
            let c = g.members.len();
            let len = columns[g.members[0]].len();
            let mut values = vec![0.0; len * c];
            for (k, &m) in g.members.iter().enumerate() {
                for (t, &v) in columns[m].iter().enumerate() {
                    values[t * c + k] = v;
                }
            }
            DataArray::new(g.name, c, values)
        })
        .collect()
}

/// The nodal variables at record `t` on `nodes` of `n`.
pub(super) fn nodal(
    nc: &NcFile<'_>,
    n: u64,
    t: u64,
    nodes: &Nodes,
) -> Result<Vec<DataArray>, MeshError> {
    let count = nc.dim("num_nod_var").unwrap_or(0);
    if count > nc.vars.len() as u64 + n {
        return Err(nc.error(
            "dimension num_nod_var",
            format!("{count} variables is implausible"),
        ));
    }
    let names = names(nc, "name_nod_var", count as usize, "nod_var")?;
    let (first, span) = nodes.span();
    let mut columns = Vec::with_capacity(names.len());
    if let Some(v) = nc.var("vals_nod_var") {
        // Older files: one (time_step, num_nod_var, num_nodes) variable.
        if !v.is_record || Some(v.count) != count.checked_mul(n) {
            return Err(nc.error(
                "variable vals_nod_var",
                format!("expected (time_step, {count}, {n})"),
            ));
        }
        for i in 0..count {
            columns.push(nodes.pick(nc.read_f64_range(v, t, i * n + first, span)?));
        }
    } else {
        for i in 0..names.len() {
            let vname = format!("vals_nod_var{}", i + 1);
            let v = nc
                .var(&vname)
                .ok_or_else(|| nc.error(format!("variable {vname}"), "missing"))?;
            if !v.is_record || v.count != n {
                return Err(nc.error(
                    format!("variable {vname}"),
                    format!("expected (time_step, {n})"),
                ));
            }
            columns.push(nodes.pick(nc.read_f64_range(v, t, first, span)?));
        }
    }
    Ok(assemble(glom(&names, &|_, _| true), columns))
}

/// The element variables at record `t` on the share's `parts` of the kept `blocks`; where a
/// block does not carry a variable (its truth table says false) the values are NaN.
pub(super) fn element(
    nc: &NcFile<'_>,
    blocks: &[Block<'_>],
    parts: &[Part],
    t: u64,
) -> Result<Vec<DataArray>, MeshError> {
    let count = nc.dim("num_elem_var").unwrap_or(0);
    if count > nc.vars.len() as u64 {
        return Err(nc.error(
            "dimension num_elem_var",
            format!(
                "{count} variables but only {} variables in the file",
                nc.vars.len()
            ),
        ));
    }
    let names = names(nc, "name_elem_var", count as usize, "elem_var")?;
    let total: u64 = parts.iter().map(|p| p.count).sum();
    // Blocks without a variable get NaN: bound what that may cost against the file's size.
    let need = count.saturating_mul(total).saturating_mul(8);
    if need > 64 * nc.file_len() as u64 + (1 << 20) {
        return Err(nc.error(
            "dimension num_elem_var",
            format!("{count} element variables over {total} elements would need {need} bytes"),
        ));
    }
    let kept: Vec<&Block<'_>> = blocks.iter().filter(|b| b.kept.is_some()).collect();
    let var_name = |i: usize, block: usize| format!("vals_elem_var{}eb{block}", i + 1);
    let mut columns = Vec::with_capacity(names.len());
    for i in 0..names.len() {
        let mut values = Vec::with_capacity(total as usize);
        for p in parts {
            let vname = var_name(i, p.index);
            let elements = kept
                .iter()
                .find(|b| b.index == p.index)
                .and_then(|b| b.kept.as_ref())
                .map_or(0, |k| k.elements);
            match nc.var(&vname) {
                Some(v) if v.is_record && v.count == elements => {
                    values.extend(nc.read_f64_range(v, t, p.first, p.count)?)
                }
                Some(_) => {
                    return Err(nc.error(
                        format!("variable {vname}"),
                        format!("expected (time_step, {elements})"),
                    ))
                }
                // Not defined on this block (truth table false): no value there.
                None => values.extend(std::iter::repeat_n(f64::NAN, p.count as usize)),
            }
        }
        columns.push(values);
    }
    // The truth table over all kept blocks (not only this share's), so shares glom alike.
    let same_truth = |i: usize, j: usize| {
        kept.iter().all(|b| {
            nc.var(&var_name(i, b.index)).is_some() == nc.var(&var_name(j, b.index)).is_some()
        })
    };
    Ok(assemble(glom(&names, &same_truth), columns))
}
