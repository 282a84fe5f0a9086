//! The per-node joint kernel (Featherstone's `jcalc`): the transform of a one-DOF node for a
//! node value `s`, and its motion subspace. Every joint of every model is a chain of these
//! (see `model`).

use crate::model::{Node, NodeMotion};
use crate::spatial::{Mat3, Motion, Transform, axis_angle};

/// Sine and cosine with one argument reduction: the `libm` crate's `sincos` (the rust-lang
/// port of musl / FreeBSD msun, within 1 ulp), not `f64::sin_cos`, which calls the platform's
/// `sin` and `cos` separately. Measured in the same run on the built-in model: forward
/// kinematics 614 vs 692 ns with a hand-inlined fdlibm port (equal within noise), both
/// about 18 % below `f64::sin_cos`.
#[inline]
fn sin_cos(x: f64) -> (f64, f64) {
    libm::sincos(x)
}

/// `r * R(e_i, angle)` for a rotation about a coordinate axis, by column operations.
#[inline]
fn rotate_columns(r: &Mat3, i: usize, angle: f64) -> Mat3 {
    let (s, c) = sin_cos(angle);
    rotate_columns_sc(r, i, s, c)
}

/// `r * R(e_i, θ)` given `s = sin θ`, `c = cos θ`: `R(e_i, θ)` maps `e_a -> c e_a + s e_b`
/// and `e_b -> -s e_a + c e_b` (`a, b` the axes cyclically after `i`), so only columns `a`
/// and `b` of `r` change. One branch on `i`, then straight-line code with fixed indices.
#[inline(always)]
fn rotate_columns_sc(r: &Mat3, i: usize, s: f64, c: f64) -> Mat3 {
    #[inline(always)]
    fn cols<const A: usize, const B: usize>(r: &Mat3, s: f64, c: f64) -> Mat3 {
        let mut out = *r;
        for k in 0..3 {
            let (ra, rb) = (r[(k, A)], r[(k, B)]);
            out[(k, A)] = ra * c + rb * s;
            out[(k, B)] = rb * c - ra * s;
        }
        out
    }
    match i {
        0 => cols::<1, 2>(r, s, c),
        1 => cols::<2, 0>(r, s, c),
        _ => cols::<0, 1>(r, s, c),
    }
}

/// Parent-node-from-node transform for node value `s` (`tree * X_J(s)`).
#[inline]
pub(crate) fn node_transform(node: &Node, s: f64) -> Transform {
    match node.motion {
        NodeMotion::Fixed => node.tree,
        NodeMotion::Revolute(axis) => {
            let rot = match node.unit_axis {
                Some((i, sign)) => rotate_columns(&node.tree.rot, i, sign * s),
                None if node.tree_rot_identity => axis_angle(&axis, s),
                None => node.tree.rot * axis_angle(&axis, s),
            };
            Transform {
                rot,
                trans: node.tree.trans,
            }
        }
        NodeMotion::Prismatic(axis) => Transform {
            rot: node.tree.rot,
            trans: if node.tree_rot_identity {
                node.tree.trans + axis * s
            } else {
                node.tree.trans + node.tree.rot * (axis * s)
            },
        },
    }
}

/// Both the parent-from-node transform and the world-from-node transform, given the parent
/// node's world pose (identity for the ground). Cheaper than composing: with an axis-aligned
/// revolute axis and an identity tree rotation the world rotation is a column rotation of the
/// parent's, and the sine and cosine are computed once.
///
/// The two fast paths are inlined into every caller (always: they are the per-node body of
/// the kinematics and dynamics loops, and returning two transforms through memory from a
/// call cost ~15 % of RNEA); everything else goes to an out-of-line general path.
#[inline(always)]
pub(crate) fn node_transforms(
    node: &Node,
    s: f64,
    parent_world: Option<&Transform>,
) -> (Transform, Transform) {
    let Some(pw) = parent_world else {
        return node_transforms_general(node, s, None);
    };
    match (node.motion, node.unit_axis, node.tree_rot_identity) {
        (NodeMotion::Revolute(_), Some((i, sign)), true) => {
            let (sn, cs) = sin_cos(sign * s);
            let local = Transform {
                rot: rotate_columns_sc(&Mat3::identity(), i, sn, cs),
                trans: node.tree.trans,
            };
            let world = Transform {
                rot: rotate_columns_sc(&pw.rot, i, sn, cs),
                trans: pw.rot * node.tree.trans + pw.trans,
            };
            (local, world)
        }
        (NodeMotion::Prismatic(axis), _, true) => {
            let lt = node.tree.trans + axis * s;
            (
                Transform {
                    rot: Mat3::identity(),
                    trans: lt,
                },
                Transform {
                    rot: pw.rot,
                    trans: pw.rot * lt + pw.trans,
                },
            )
        }
        _ => node_transforms_general(node, s, Some(pw)),
    }
}

/// [`node_transforms`] for any node: `tree * X_J(s)` composed with the parent's pose.
#[inline(never)]
fn node_transforms_general(
    node: &Node,
    s: f64,
    parent_world: Option<&Transform>,
) -> (Transform, Transform) {
    let local = node_transform(node, s);
    match parent_world {
        Some(pw) => (local, pw.compose(&local)),
        None => (local, local),
    }
}

/// Motion subspace `S` of the node in its own frame (zero for fixed nodes). Constant in the
/// node frame, so `Ṡ = 0` there.
#[inline]
pub(crate) fn motion_subspace(node: &Node) -> Motion {
    match node.motion {
        NodeMotion::Fixed => Motion::zero(),
        NodeMotion::Revolute(axis) => Motion::new(axis, Default::default()),
        NodeMotion::Prismatic(axis) => Motion::new(Default::default(), axis),
    }
}

/// True if the node has a degree of freedom.
#[inline]
pub(crate) fn is_moving(node: &Node) -> bool {
    !matches!(node.motion, NodeMotion::Fixed)
}

/// Value, first and second derivative of the node's coordinate function at `q`.
#[inline]
pub(crate) fn node_value(node: &Node, q: &[f64]) -> (f64, f64, f64) {
    match node.motion {
        NodeMotion::Fixed => (0.0, 0.0, 0.0),
        _ if node.identity => (q[node.coordinate], 1.0, 0.0),
        _ => node.function.eval(q[node.coordinate]),
    }
}
