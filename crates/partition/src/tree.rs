//! The kd-tree of convex boxes: its nodes, every leaf's box, leaf lookup and view order.
//!
//! Leaves are numbered left to right (an in-order walk visiting the lower side of every cut
//! first); in a tree made by [`crate::partition`] leaf `i` is rank `i`'s box. The tree is small
//! (2·leaves − 1 nodes) and every rank holds all of it, so view order costs one walk per frame.

use geom::{Aabb, DVec3};
use serde::{Deserialize, Serialize};

/// A node of the kd-tree.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Node {
    /// A leaf and its number.
    Leaf(usize),
    /// A cut `p[axis] = value`; `left` holds the lower side.
    Split {
        axis: usize,
        value: f64,
        left: usize,
        right: usize,
    },
}

/// A kd-tree of `leaves()` convex boxes that tile its root box.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct KdTree {
    nodes: Vec<Node>,
    boxes: Vec<Aabb>,
    root: Aabb,
}

impl KdTree {
    /// A tree from its nodes (node 0 is the root) and root box; leaf boxes are derived.
    /// Returns `None` unless the nodes form a tree whose leaves are numbered `0..leaves` in
    /// left-to-right order, with finite cuts.
    pub fn from_nodes(nodes: Vec<Node>, root: Aabb) -> Option<KdTree> {
        let mut boxes = Vec::new();
        let mut seen = vec![false; nodes.len()];
        let mut stack = vec![(0usize, root)];
        while let Some((i, b)) = stack.pop() {
            let node = nodes.get(i)?;
            if std::mem::replace(seen.get_mut(i)?, true) {
                return None;
            }
            match *node {
                Node::Leaf(l) => {
                    if l != boxes.len() {
                        return None;
                    }
                    boxes.push(b);
                }
                Node::Split {
                    axis,
                    value,
                    left,
                    right,
                } => {
                    if axis > 2 || !value.is_finite() {
                        return None;
                    }
                    let (lb, rb) = split_box(&b, axis, value);
                    stack.push((right, rb));
                    stack.push((left, lb));
                }
            }
        }
        (!boxes.is_empty()).then_some(KdTree { nodes, boxes, root })
    }

    /// A tree of one leaf covering `root`.
    pub fn single(root: Aabb) -> KdTree {
        KdTree {
            nodes: vec![Node::Leaf(0)],
            boxes: vec![root],
            root,
        }
    }

    pub fn nodes(&self) -> &[Node] {
        &self.nodes
    }
    /// Number of leaves (ranks, for a tree from [`crate::partition`]).
    pub fn leaves(&self) -> usize {
        self.boxes.len()
    }
    /// Every leaf's box, by leaf number.
    pub fn boxes(&self) -> &[Aabb] {
        &self.boxes
    }
    /// The box all leaves tile.
    pub fn root_box(&self) -> Aabb {
        self.root
    }

    /// The leaf whose box holds `p` (points on a cut go to the upper side).
    pub fn leaf_of(&self, p: DVec3) -> usize {
        let mut i = 0;
        loop {
            match self.nodes[i] {
                Node::Leaf(l) => return l,
                Node::Split {
                    axis,
                    value,
                    left,
                    right,
                } => i = if p[axis] < value { left } else { right },
            }
        }
    }

    /// Front-to-back order of the leaves for a perspective camera at `eye`: an in-order walk
    /// visiting first the side of each cut that holds the eye.
    pub fn view_order(&self, eye: DVec3) -> Vec<usize> {
        self.walk(|axis, value| eye[axis] < value)
    }

    /// Front-to-back order for a parallel projection looking along `dir` (from the eye into
    /// the scene): the lower side of a cut comes first when `dir` points up its axis.
    pub fn view_order_parallel(&self, dir: DVec3) -> Vec<usize> {
        self.walk(|axis, _| dir[axis] > 0.0)
    }

    /// In-order walk; `lower_first(axis, value)` says which child to visit first.
    fn walk(&self, lower_first: impl Fn(usize, f64) -> bool) -> Vec<usize> {
        let mut out = Vec::with_capacity(self.boxes.len());
        let mut stack = vec![0usize];
        while let Some(i) = stack.pop() {
            match self.nodes[i] {
                Node::Leaf(l) => out.push(l),
                Node::Split {
                    axis,
                    value,
                    left,
                    right,
                } => {
                    if lower_first(axis, value) {
                        stack.push(right);
                        stack.push(left);
                    } else {
                        stack.push(left);
                        stack.push(right);
                    }
                }
            }
        }
        out
    }
}

/// The two halves of `b` cut at `p[axis] = value`.
pub(crate) fn split_box(b: &Aabb, axis: usize, value: f64) -> (Aabb, Aabb) {
    let mut lo = *b;
    let mut hi = *b;
    lo.max[axis] = value;
    hi.min[axis] = value;
    (lo, hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn two_level() -> KdTree {
        // x < 1 | x ≥ 1, then the left half cut at y = 0.5, the right at z = 2.
        let nodes = vec![
            Node::Split {
                axis: 0,
                value: 1.0,
                left: 1,
                right: 2,
            },
            Node::Split {
                axis: 1,
                value: 0.5,
                left: 3,
                right: 4,
            },
            Node::Split {
                axis: 2,
                value: 2.0,
                left: 5,
                right: 6,
            },
            Node::Leaf(0),
            Node::Leaf(1),
            Node::Leaf(2),
            Node::Leaf(3),
        ];
        KdTree::from_nodes(nodes, Aabb::new(DVec3::ZERO, DVec3::new(2.0, 1.0, 3.0))).unwrap()
    }

    #[test]
    fn boxes_and_orders() {
        let t = two_level();
        assert_eq!(t.leaves(), 4);
        assert_eq!(
            t.boxes()[1],
            Aabb::new(DVec3::new(0.0, 0.5, 0.0), DVec3::new(1.0, 1.0, 3.0))
        );
        assert_eq!(
            t.boxes()[2],
            Aabb::new(DVec3::new(1.0, 0.0, 0.0), DVec3::new(2.0, 1.0, 2.0))
        );
        assert_eq!(t.view_order(DVec3::new(5.0, 0.0, 0.0)), vec![2, 3, 0, 1]);
        assert_eq!(t.view_order(DVec3::new(-1.0, 2.0, 9.0)), vec![1, 0, 3, 2]);
        assert_eq!(
            t.view_order_parallel(DVec3::new(-1.0, 1.0, 1.0)),
            vec![2, 3, 0, 1]
        );
        assert_eq!(t.leaf_of(DVec3::new(1.5, 0.2, 2.5)), 3);
        assert_eq!(t.leaf_of(DVec3::new(0.5, 0.5, 0.0)), 1);
    }

    #[test]
    fn malformed_trees_are_rejected() {
        let b = Aabb::new(DVec3::ZERO, DVec3::ONE);
        assert!(KdTree::from_nodes(vec![], b).is_none());
        assert!(KdTree::from_nodes(vec![Node::Leaf(1)], b).is_none());
        let cyclic = vec![Node::Split {
            axis: 0,
            value: 0.5,
            left: 0,
            right: 0,
        }];
        assert!(KdTree::from_nodes(cyclic, b).is_none());
        let bad_axis = vec![
            Node::Split {
                axis: 3,
                value: 0.5,
                left: 1,
                right: 2,
            },
            Node::Leaf(0),
            Node::Leaf(1),
        ];
        assert!(KdTree::from_nodes(bad_axis, b).is_none());
    }
}
