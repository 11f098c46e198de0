//! Tests of clipping and routing.

use super::*;
use crate::tree::KdTree;
use geom::Aabb;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn random_point(rng: &mut ChaCha8Rng) -> DVec3 {
    DVec3::new(rng.gen(), rng.gen(), rng.gen())
}

fn corners(ps: &[DVec3]) -> Vec<Vert> {
    ps.iter()
        .enumerate()
        .map(|(i, &p)| Vert::corner(i, p))
        .collect()
}

/// The linear field f(p) = 1 + 2x − 3y + 0.5z, from vertex weights and the corner values.
fn field(p: DVec3) -> f64 {
    1.0 + 2.0 * p.x - 3.0 * p.y + 0.5 * p.z
}

fn interp(v: &Vert, corner_values: &[f64]) -> f64 {
    v.w.iter().zip(corner_values).map(|(w, f)| w * f).sum()
}

/// Routes the tet `ps` through a tree of one cut `p[axis] = value`: the pieces below and above.
fn clip_once(ps: &[DVec3], axis: usize, value: f64) -> Halves {
    let nodes = vec![
        Node::Split {
            axis,
            value,
            left: 1,
            right: 2,
        },
        Node::Leaf(0),
        Node::Leaf(1),
    ];
    let tree = KdTree::from_nodes(nodes, Aabb::new(DVec3::splat(-1.0), DVec3::splat(2.0))).unwrap();
    let mut h = Halves::default();
    Router::new(&tree).route(ps, |leaf, piece| {
        if leaf == 0 {
            h.lower.extend_from_slice(piece);
        } else {
            h.upper.extend_from_slice(piece);
        }
    });
    h
}

#[test]
fn tet_clip_conserves_volume_and_integral_and_sides() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for _ in 0..2000 {
        let ps: Vec<DVec3> = (0..4).map(|_| random_point(&mut rng)).collect();
        let cell = corners(&ps);
        let fv: Vec<f64> = ps.iter().map(|&p| field(p)).collect();
        let axis = rng.gen_range(0..3);
        let value = rng.gen_range(0.2..0.8);
        let h = clip_once(&ps, axis, value);
        let vol = vol6(&cell).abs();
        let integral = |pieces: &[Vert]| -> (f64, f64) {
            pieces.chunks_exact(4).fold((0.0, 0.0), |(v, i), t| {
                let pv = vol6(t).abs();
                let mean = t.iter().map(|x| interp(x, &fv)).sum::<f64>() / 4.0;
                // interpolated values must equal the field at the piece's vertices
                for x in t {
                    assert!((interp(x, &fv) - field(x.pos)).abs() < 1e-12);
                }
                (v + pv, i + pv * mean)
            })
        };
        let (vl, il) = integral(&h.lower);
        let (vu, iu) = integral(&h.upper);
        assert!(
            (vl + vu - vol).abs() <= 1e-10 * vol + 1e-15,
            "{vl} + {vu} vs {vol}"
        );
        let whole = vol * fv.iter().sum::<f64>() / 4.0;
        assert!((il + iu - whole).abs() <= 1e-12 * whole.abs().max(1.0));
        let n = (h.lower.len() + h.upper.len()) / 4;
        assert!(n == 1 || n == 4 || n == 6, "{n} pieces");
        for v in &h.lower {
            assert!(v.pos[axis] <= value + 1e-12);
        }
        for v in &h.upper {
            assert!(v.pos[axis] >= value - 1e-12);
        }
    }
}

#[test]
fn vertices_on_the_plane_give_fewer_pieces_and_no_slivers() {
    // (1, 1, 2): one edge cut → 1 + 1.
    let ps = [
        DVec3::new(0.0, 0.0, 0.0),
        DVec3::new(1.0, 0.0, 0.0),
        DVec3::new(0.5, 1.0, 0.0),
        DVec3::new(0.5, 0.0, 1.0),
    ];
    let cases = [(0.5, 2), (0.5 + 1e-9, 2), (0.25, 4)];
    for (value, want) in cases {
        let h = clip_once(&ps, 0, value);
        assert_eq!(
            (h.lower.len() + h.upper.len()) / 4,
            want,
            "plane x = {value}"
        );
    }
    // (1, 2, 1): a vertex on the plane, two edges cut → 1 + 2.
    let ps = [
        DVec3::new(0.0, 0.0, 0.0),
        DVec3::new(1.0, 0.0, 0.0),
        DVec3::new(1.0, 1.0, 0.0),
        DVec3::new(0.5, 0.0, 1.0),
    ];
    let h = clip_once(&ps, 0, 0.5);
    assert_eq!((h.lower.len() / 4, h.upper.len() / 4), (1, 2));
    // Planes through a face or a vertex do not cut.
    for value in [0.0, 1.0] {
        let h = clip_once(&ps, 0, value);
        assert_eq!((h.lower.len() + h.upper.len()) / 4, 1);
    }
}

#[test]
fn triangles_and_segments_clip() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    for _ in 0..500 {
        let ps: Vec<DVec3> = (0..3).map(|_| random_point(&mut rng)).collect();
        let area = |t: &[Vert]| (t[1].pos - t[0].pos).cross(t[2].pos - t[0].pos).length() / 2.0;
        let cell = corners(&ps);
        let mut c = Cutter::default();
        c.reset(3);
        let mut h = Halves::default();
        clip(&cell, 1, 0.5, &mut c, &mut h);
        let total: f64 = h.lower.chunks(3).chain(h.upper.chunks(3)).map(area).sum();
        assert!((total - area(&cell)).abs() < 1e-12);
        let n = (h.lower.len() + h.upper.len()) / 3;
        assert!(n == 1 || n == 3, "{n}");
        let seg = corners(&ps[..2]);
        let mut h = Halves::default();
        c.reset(2);
        clip(&seg, 1, 0.5, &mut c, &mut h);
        let len: f64 = h
            .lower
            .chunks(2)
            .chain(h.upper.chunks(2))
            .map(|s| (s[1].pos - s[0].pos).length())
            .sum();
        assert!((len - (ps[1] - ps[0]).length()).abs() < 1e-12);
    }
}

#[test]
fn routing_puts_pieces_inside_leaf_boxes_and_keeps_orientation() {
    let nodes = vec![
        Node::Split {
            axis: 0,
            value: 0.5,
            left: 1,
            right: 2,
        },
        Node::Split {
            axis: 1,
            value: 0.3,
            left: 3,
            right: 4,
        },
        Node::Split {
            axis: 2,
            value: 0.6,
            left: 5,
            right: 6,
        },
        Node::Leaf(0),
        Node::Leaf(1),
        Node::Leaf(2),
        Node::Leaf(3),
    ];
    let tree = KdTree::from_nodes(nodes, Aabb::new(DVec3::ZERO, DVec3::ONE)).unwrap();
    let mut router = Router::new(&tree);
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut clipped = 0;
    for _ in 0..1000 {
        let mut ps: Vec<DVec3> = (0..4).map(|_| random_point(&mut rng)).collect();
        if vol6(&corners(&ps)) < 0.0 {
            ps.swap(2, 3);
        }
        let vol = vol6(&corners(&ps));
        let mut total = 0.0;
        let was = router.route(&ps, |leaf, piece| {
            let b = tree.boxes()[leaf];
            for v in piece {
                assert!(b.contains(v.pos, 1e-12), "{:?} outside {b:?}", v.pos);
            }
            let pv = vol6(piece);
            assert!(pv >= -1e-15, "inverted piece");
            total += pv;
        });
        clipped += usize::from(was);
        assert!((total - vol).abs() < 1e-12 * vol.max(1e-12));
    }
    assert!(clipped > 100, "{clipped}");
}

/// A tree over the unit cube from `(axis, value)` cuts applied breadth-first: cut `i` splits
/// the `i`-th node made, so `k` cuts give `k + 1` leaves.
fn tree_of(cuts: &[(usize, f64)]) -> KdTree {
    let mut nodes = vec![Node::Leaf(0)];
    for (i, &(axis, value)) in cuts.iter().enumerate() {
        let left = nodes.len();
        nodes[i] = Node::Split {
            axis,
            value,
            left,
            right: left + 1,
        };
        nodes.extend([Node::Leaf(0), Node::Leaf(0)]);
    }
    // Leaves numbered left to right.
    let (mut stack, mut leaf) = (vec![0], 0);
    while let Some(i) = stack.pop() {
        match nodes[i] {
            Node::Leaf(_) => {
                nodes[i] = Node::Leaf(leaf);
                leaf += 1;
            }
            Node::Split { left, right, .. } => stack.extend([right, left]),
        }
    }
    KdTree::from_nodes(nodes, Aabb::new(DVec3::ZERO, DVec3::ONE)).unwrap()
}

#[test]
fn a_cell_cut_twice_is_split_as_one_polyhedron() {
    // z = 0.5 cuts the corner tet 1 + 3: a tet above, a prism below; z = 0.25 then cuts the
    // prism into two prisms, three tets each (its three tets clipped again would give 12).
    let ps = [
        DVec3::new(0.0, 0.0, 0.0),
        DVec3::new(1.0, 0.0, 0.0),
        DVec3::new(0.0, 1.0, 0.0),
        DVec3::new(0.0, 0.0, 1.0),
    ];
    let tree = tree_of(&[(2, 0.5), (2, 0.25)]);
    let mut per_leaf = vec![0; tree.leaves()];
    let mut vol = 0.0;
    Router::new(&tree).route(&ps, |leaf, piece| {
        per_leaf[leaf] += 1;
        vol += vol6(piece);
    });
    // Leaves left to right: below 0.25, between, above 0.5.
    assert_eq!(per_leaf, [3, 3, 1]);
    assert!((vol - 1.0).abs() < 1e-12, "{vol}");
}

#[test]
fn deep_trees_conserve_volume_and_interpolate_exactly() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for _ in 0..200 {
        let cuts: Vec<(usize, f64)> = (0..15)
            .map(|_| (rng.gen_range(0..3), rng.gen_range(0.1..0.9)))
            .collect();
        let tree = tree_of(&cuts);
        let mut ps: Vec<DVec3> = (0..4).map(|_| random_point(&mut rng)).collect();
        if vol6(&corners(&ps)) < 0.0 {
            ps.swap(2, 3);
        }
        let fv: Vec<f64> = ps.iter().map(|&p| field(p)).collect();
        let vol = vol6(&corners(&ps));
        let (mut total, mut integral) = (0.0, 0.0);
        Router::new(&tree).route(&ps, |leaf, piece| {
            let b = tree.boxes()[leaf];
            for v in piece {
                assert!(b.contains(v.pos, 1e-12), "{:?} outside {b:?}", v.pos);
                assert!((interp(v, &fv) - field(v.pos)).abs() < 1e-12);
            }
            let pv = vol6(piece);
            assert!(pv >= -1e-15, "inverted piece");
            total += pv;
            integral += pv * piece.iter().map(|v| interp(v, &fv)).sum::<f64>() / 4.0;
        });
        assert!(
            (total - vol).abs() <= 1e-12 * vol.max(1e-12),
            "{total} vs {vol}"
        );
        let whole = vol * fv.iter().sum::<f64>() / 4.0;
        assert!((integral - whole).abs() <= 1e-12 * whole.abs().max(1e-12));
    }
}

#[test]
fn pieces_of_neighbouring_cells_share_their_faces() {
    // Inside each leaf, a face of an output tet is shared by exactly two tets unless it lies on
    // a cut plane or on the cube's boundary: the pieces of neighbouring cells conform.
    let mesh = crate::fixtures::jittered_grid([5, 4, 4], 0.3, 8);
    let cuts = [
        (0, 0.43),
        (1, 0.57),
        (2, 0.36),
        (2, 0.61),
        (0, 0.22),
        (1, 0.29),
    ];
    let tree = tree_of(&cuts);
    let mut faces: std::collections::HashMap<(usize, [[u64; 3]; 3]), u32> = Default::default();
    let mut router = Router::new(&tree);
    let mut clipped = 0;
    for t in &mesh.tets {
        let ps = t.map(|i| mesh.points[i as usize]);
        clipped += usize::from(router.route(&ps, |leaf, piece| {
            for skip in 0..4 {
                let mut f: Vec<[u64; 3]> = (0..4)
                    .filter(|&k| k != skip)
                    .map(|k| piece[k].pos.to_array().map(f64::to_bits))
                    .collect();
                f.sort_unstable();
                *faces.entry((leaf, [f[0], f[1], f[2]])).or_default() += 1;
            }
        }));
    }
    assert!(clipped > 50, "{clipped}");
    let on_plane = |f: &[[u64; 3]; 3]| {
        (0..3).any(|a| {
            let x = f.map(|p| f64::from_bits(p[a]));
            let planar = x.iter().all(|&v| (v - x[0]).abs() < 1e-12);
            let known = x[0].abs() < 1e-12
                || (x[0] - 1.0).abs() < 1e-12
                || cuts
                    .iter()
                    .any(|&(ca, v)| ca == a && (x[0] - v).abs() < 1e-12);
            planar && known
        })
    };
    for ((leaf, f), count) in &faces {
        assert!(
            *count == 2 || (*count == 1 && on_plane(f)),
            "leaf {leaf}: face {f:?} used {count} times"
        );
    }
}

/// A plane through mesh vertices meets vertices that float noise put just off it (heated
/// disk: x = -4e-7 beside x = 0 at |y| ≈ 3.8). They count as on the plane, so no cut point
/// lands within f32's reach of them and no sliver comes out; a vertex clearly off the plane is
/// still cut.
#[test]
fn vertices_within_f32_noise_of_the_plane_are_on_it() {
    let near = DVec3::new(-4e-7, -3.81, 1.12);
    let ps = [
        near,
        DVec3::new(-0.66, -3.75, 1.72),
        DVec3::new(0.5, -3.6, 1.7),
        DVec3::new(0.2, -3.2, 1.3),
    ];
    let h = clip_once(&ps, 0, 0.0);
    let vol = vol6(&corners(&ps)).abs();
    let pieces = h.lower.chunks_exact(4).chain(h.upper.chunks_exact(4));
    let mut total = 0.0;
    for t in pieces {
        let v = vol6(t).abs();
        assert!(
            v > 1e-3 * vol,
            "a sliver of {v:e} against the tet's {vol:e}"
        );
        total += v;
    }
    assert!((total - vol).abs() <= 1e-12 * vol, "{total} vs {vol}");
    // One cut edge fewer than with `near` moved 1e-4 off the plane: 1 + 2 tets, not 1 + 3 or 3 + 3.
    assert_eq!(h.lower.len() / 4 + h.upper.len() / 4, 3);
    let mut off = ps;
    off[0].x = -1e-4;
    let h = clip_once(&off, 0, 0.0);
    assert!(h.lower.len() / 4 + h.upper.len() / 4 > 3);
}
