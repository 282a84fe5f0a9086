//! Jacobians of points on segments and their bias accelerations `J̇q̇`.
//!
//! Layout: 6 x nq, angular rows (0..3) first, then linear rows (3..6), both in world axes.
//! The linear rows give the velocity of the point itself. Columns sum the contributions of
//! every node driven by the coordinate, each scaled by `f'(q)` (chain rule).

use faer::MatMut;

use crate::data::Data;
use crate::joint::{is_moving, motion_subspace};
use crate::model::{MarkerId, Model, NodeMotion, SegmentId};
use crate::spatial::{Motion, Vec3};

/// 6 x nq Jacobian of the segment-frame point `point` of `segment`, written into `out`
/// (zeroed first). Requires [`crate::kinematics::forward_kinematics`].
///
/// Checked against finite differences of [`crate::kinematics::point_position`] and against
/// Pinocchio (`tests/python/test_core_pinocchio.py`).
pub fn point_jacobian(
    model: &Model,
    data: &Data,
    segment: SegmentId,
    point: &Vec3,
    mut out: MatMut<'_, f64>,
) {
    out.fill(0.0);
    let (n, node_from_segment) = model.segment_node[segment.0];
    let p = data.node_world[n].apply_point(&node_from_segment.apply_point(point));
    let mut cur = Some(n);
    while let Some(i) = cur {
        let node = &model.nodes[i];
        if is_moving(node) {
            let x = &data.node_world[i];
            let c = node.coordinate;
            let ds = data.ds[i];
            match node.motion {
                NodeMotion::Revolute(axis) => {
                    let w = x.rot * axis;
                    let lin = w.cross(&(p - x.trans));
                    for k in 0..3 {
                        out[(k, c)] += w[k] * ds;
                        out[(k + 3, c)] += lin[k] * ds;
                    }
                }
                NodeMotion::Prismatic(axis) => {
                    let u = x.rot * axis;
                    for k in 0..3 {
                        out[(k + 3, c)] += u[k] * ds;
                    }
                }
                NodeMotion::Fixed => {}
            }
        }
        cur = node.parent;
    }
}

/// The node a marker's segment hangs on and the marker's world position (requires
/// [`crate::kinematics::forward_kinematics`]).
fn marker_node_and_position(model: &Model, data: &Data, marker: MarkerId) -> (usize, Vec3) {
    let m = &model.markers()[marker.0];
    let (n, node_from_segment) = model.segment_node[m.segment.0];
    let p = data.node_world[n].apply_point(&node_from_segment.apply_point(&m.location));
    (n, p)
}

/// 3 x nq Jacobian of a marker's world position (the linear rows of [`point_jacobian`]).
pub fn marker_jacobian(model: &Model, data: &Data, marker: MarkerId, mut out: MatMut<'_, f64>) {
    out.fill(0.0);
    let (n, p) = marker_node_and_position(model, data, marker);
    let mut cur = Some(n);
    while let Some(i) = cur {
        let node = &model.nodes[i];
        let x = &data.node_world[i];
        let c = node.coordinate;
        let ds = data.ds[i];
        match node.motion {
            NodeMotion::Revolute(axis) => {
                let lin = (x.rot * axis).cross(&(p - x.trans));
                for k in 0..3 {
                    out[(k, c)] += lin[k] * ds;
                }
            }
            NodeMotion::Prismatic(axis) => {
                let u = x.rot * axis;
                for k in 0..3 {
                    out[(k, c)] += u[k] * ds;
                }
            }
            NodeMotion::Fixed => {}
        }
        cur = node.parent;
    }
}

/// The columns of [`marker_jacobian`] of the coordinates selected by `free` (nq) that can
/// be non-zero: those driving the nodes on the marker's chain to the root, each with its 3
/// entries, into `cols` / `vals` (cleared first; no allocation once their capacity is nq).
/// Each entry sums the same contributions in the same order (leaf to root, from 0.0) as the
/// dense routine, so the values are bitwise its columns; a coordinate appears once, in the
/// order the walk first meets it. Columns of the dense routine not listed here are exactly
/// zero or not selected.
pub fn marker_jacobian_columns(
    model: &Model,
    data: &Data,
    marker: MarkerId,
    free: &[bool],
    cols: &mut Vec<usize>,
    vals: &mut Vec<[f64; 3]>,
) {
    cols.clear();
    vals.clear();
    let (n, p) = marker_node_and_position(model, data, marker);
    let mut cur = Some(n);
    while let Some(i) = cur {
        let node = &model.nodes[i];
        cur = node.parent;
        let axis = match node.motion {
            NodeMotion::Revolute(axis) | NodeMotion::Prismatic(axis) => axis,
            NodeMotion::Fixed => continue,
        };
        let c = node.coordinate;
        if !free[c] {
            continue;
        }
        let x = &data.node_world[i];
        let ds = data.ds[i];
        let d = match node.motion {
            NodeMotion::Revolute(_) => (x.rot * axis).cross(&(p - x.trans)),
            _ => x.rot * axis,
        };
        let slot = match cols.iter().position(|&k| k == c) {
            Some(s) => s,
            None => {
                cols.push(c);
                vals.push([0.0; 3]);
                cols.len() - 1
            }
        };
        for k in 0..3 {
            vals[slot][k] += d[k] * ds;
        }
    }
}

/// Bias acceleration `J̇q̇` of a segment point: angular acceleration and the classical
/// acceleration of the point (world axes) when `q̈ = 0`, as `[α; a]` (same row order as
/// [`point_jacobian`]). Requires [`crate::kinematics::forward_kinematics_velocity`].
/// Writes `data.a` (velocity-product accelerations, no gravity).
///
/// Checked against finite differences of `J(q + h q̇) q̇` and against Pinocchio.
pub fn point_bias_acceleration(
    model: &Model,
    data: &mut Data,
    segment: SegmentId,
    point: &Vec3,
    qd: &[f64],
) -> [f64; 6] {
    velocity_product_accelerations(model, data, qd);
    let (n, node_from_segment) = model.segment_node[segment.0];
    let p = node_from_segment.apply_point(point);
    let a = &data.a[n];
    let v = &data.v[n];
    let r = data.node_world[n].rot;
    let alpha = r * a.w;
    let lin = r * (a.v + a.w.cross(&p) + v.w.cross(&(v.v + v.w.cross(&p))));
    [alpha.x, alpha.y, alpha.z, lin.x, lin.y, lin.z]
}

/// Node spatial accelerations for `q̈ = 0` and no gravity: `a_i = X a_p + S f'' q̇² + v × S ṡ`.
/// Requires [`crate::kinematics::forward_kinematics_velocity`]; writes `data.a`.
pub(crate) fn velocity_product_accelerations(model: &Model, data: &mut Data, qd: &[f64]) {
    for (i, node) in model.nodes.iter().enumerate() {
        let ap = match node.parent {
            None => Motion::zero(),
            Some(p) => data.node_local[i].inverse_apply_motion(&data.a[p]),
        };
        if is_moving(node) {
            let s = motion_subspace(node);
            let qdc = qd[node.coordinate];
            let sdd = data.dds[i] * qdc * qdc;
            data.a[i] = ap
                .add(&s.scale(sdd))
                .add(&data.v[i].cross_motion(&s.scale(data.sd[i])));
        } else {
            data.a[i] = ap;
        }
    }
}
