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

#[test]
fn tet_clip_conserves_volume_and_integral_and_sides() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for _ in 0..2000 {
        let ps: Vec<DVec3> = (0..4).map(|_| random_point(&mut rng)).collect();
        let cell = corners(&ps);
        let fv: Vec<f64> = ps.iter().map(|&p| field(p)).collect();
        let axis = rng.gen_range(0..3);
        let value = rng.gen_range(0.2..0.8);
        let mut cutter = Cutter::default();
        cutter.reset(4);
        let mut h = Halves::default();
        clip(&cell, axis, value, &mut cutter, &mut h);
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
        let mut c = Cutter::default();
        c.reset(4);
        let mut h = Halves::default();
        clip(&corners(&ps), 0, value, &mut c, &mut h);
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
    let mut c = Cutter::default();
    c.reset(4);
    let mut h = Halves::default();
    clip(&corners(&ps), 0, 0.5, &mut c, &mut h);
    assert_eq!((h.lower.len() / 4, h.upper.len() / 4), (1, 2));
    // Planes through a face or a vertex do not cut.
    for value in [0.0, 1.0] {
        let mut h = Halves::default();
        clip(&corners(&ps), 0, value, &mut c, &mut h);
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
