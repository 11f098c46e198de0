//! Exodus variable names glommed into vectors as ParaView's Exodus reader does: consecutive
//! variables `<p>X`, `<p>Y`, `<p>Z` (the last letter in either case, the prefix `<p>` exactly
//! the same and not empty) become one 3-component array named `<p>`; `<p>X`, `<p>Y` without a
//! `<p>Z` become 2 components. So `VX VY VZ` gives `V` and `V_X V_Y V_Z` gives `V_` (ParaView
//! 5.11 names it so: it keeps the underscore). Element variables glom only where their truth
//! tables (the blocks that carry them) agree. A name that repeats an earlier array's gets `_`
//! appended until it is unique. Tensors (`XX YY ZZ XY YZ ZX`) and integration points are left
//! as scalars.

/// One output array: its name and the indices of the variables that are its components.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Group {
    pub name: String,
    pub members: Vec<usize>,
}

/// The prefix of `name` when its last character is `end` in either case (and something comes
/// before it).
fn prefix_before(name: &str, end: char) -> Option<&str> {
    let (i, last) = name.char_indices().next_back()?;
    (i > 0 && last.to_ascii_lowercase() == end).then(|| &name[..i])
}

/// The vector starting at variable `i` with component letters `ends`, if every one is there.
fn vector_at(
    names: &[String],
    i: usize,
    ends: &[char],
    same_truth: &dyn Fn(usize, usize) -> bool,
) -> Option<Vec<usize>> {
    let prefix = prefix_before(names.get(i)?, ends[0])?;
    let mut members = vec![i];
    for (k, &end) in ends.iter().enumerate().skip(1) {
        let j = i + k;
        let name = names.get(j)?;
        if prefix_before(name, end) != Some(prefix) || !same_truth(i, j) {
            return None;
        }
        members.push(j);
    }
    Some(members)
}

/// Groups `names` (in file order) into scalars and vectors; `same_truth(i, j)` says whether
/// variables `i` and `j` are defined on the same blocks (always true for nodal variables).
pub fn glom(names: &[String], same_truth: &dyn Fn(usize, usize) -> bool) -> Vec<Group> {
    let mut out: Vec<Group> = Vec::new();
    let mut i = 0;
    while i < names.len() {
        let members = vector_at(names, i, &['x', 'y', 'z'], same_truth)
            .or_else(|| vector_at(names, i, &['x', 'y'], same_truth))
            .unwrap_or_else(|| vec![i]);
        let mut name = if members.len() > 1 {
            prefix_before(&names[i], 'x')
                .unwrap_or_default()
                .to_string()
        } else {
            names[i].clone()
        };
        while out.iter().any(|g| g.name == name) {
            name.push('_');
        }
        i += members.len();
        out.push(Group { name, members });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(v: &[&str]) -> Vec<String> {
        v.iter().map(|s| s.to_string()).collect()
    }

    fn groups(v: &[&str]) -> Vec<(String, Vec<usize>)> {
        glom(&names(v), &|_, _| true)
            .into_iter()
            .map(|g| (g.name, g.members))
            .collect()
    }

    #[test]
    fn heated_disk_velocity_is_one_vector() {
        let g = groups(&["Temp", "VX", "VY", "VZ", "Pres"]);
        let want = [("Temp", vec![0]), ("V", vec![1, 2, 3]), ("Pres", vec![4])];
        assert_eq!(g, want.map(|(n, m)| (n.to_string(), m)));
    }

    #[test]
    fn underscore_prefix_case_and_two_components() {
        // As ParaView 5.11 reads them (checked with pvpython on patched copies of the disk).
        let g = groups(&["V_X", "V_Y", "V_z", "AX", "AY", "WZ", "Tx", "q", "TY"]);
        let want = [
            ("V_", vec![0, 1, 2]),
            ("A", vec![3, 4]),
            ("WZ", vec![5]),
            ("Tx", vec![6]),
            ("q", vec![7]),
            ("TY", vec![8]),
        ];
        assert_eq!(g, want.map(|(n, m)| (n.to_string(), m)));
    }

    #[test]
    fn out_of_order_lone_letters_and_prefix_mismatch_stay_scalars() {
        let g = groups(&["X", "Y", "Z", "uY", "uX", "ax", "by", "bz"]);
        assert!(g.iter().all(|(_, m)| m.len() == 1), "{g:?}");
        assert_eq!(g.len(), 8);
    }

    #[test]
    fn repeated_names_are_made_unique() {
        let g = groups(&["V", "VX", "VY", "VZ", "V"]);
        let got: Vec<&str> = g.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(got, ["V", "V_", "V__"]);
    }

    #[test]
    fn different_truth_tables_do_not_glom() {
        let n = names(&["SX", "SY", "SZ"]);
        // SZ lives on other blocks than SX: only SX, SY glom.
        let g = glom(&n, &|i, j| !(i == 0 && j == 2));
        assert_eq!(g.len(), 2);
        assert_eq!(
            g[0],
            Group {
                name: "S".into(),
                members: vec![0, 1]
            }
        );
        assert_eq!(g[1].members, [2]);
    }
}
