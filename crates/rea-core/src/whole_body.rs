//! The six whole-body Newton–Euler equations of Remy & Thelen 2009, eq. (1)–(2), in the
//! linear form of eq. (9)–(11):
//!
//! ```text
//!     A(q) [F_1; M_1; ...; F_N; M_N; q̈] = f(q, q̇)
//! ```
//!
//! Rows 0..3 are the force balance (eq. 1), rows 3..6 the moment balance about the world
//! origin (eq. 2), all in world axes. Unknown k (contact k) is the force `F_k` acting at the
//! world point `ρ_k` and the free moment `M_k`; the last `nq` unknowns are the generalized
//! accelerations. This is exactly the paper's basis (not the floating-base rows of the
//! joint-space equations): `A_q = −(d/dq̇) of the spatial momentum about the origin`, i.e. the
//! momentum matrix scattered over coordinates, and `f` is the total wrench the ground would
//! have to supply at `q̈ = 0` (gravity, velocity products and `f''q̇²` terms of coordinate
//! functions), so the equations hold for any model whatever its root joint.

use faer::MatMut;

use crate::data::Data;
use crate::dynamics::world_pass;
use crate::error::{Error, Result};
use crate::joint::is_moving;
use crate::model::Model;
use crate::model::NodeMotion;
use crate::spatial::Vec3;

/// Number of unknowns of the whole-body equations for `n_contacts` reactions.
pub fn n_unknowns(model: &Model, n_contacts: usize) -> usize {
    6 * n_contacts + model.nq()
}

/// Fills `a` (6 x (6N + nq)) and `f` (6) for state (`q`, `qd`) and reactions acting at the
/// world points `points` (N of them; N = 0 is flight). Runs the kinematics; allocation-free.
///
/// Checked: for accelerations from forward dynamics with known wrenches, `A x = f` to 1e-9;
/// against the floating-base rows of Pinocchio's RNEA (tests).
pub fn whole_body_equations(
    model: &Model,
    data: &mut Data,
    q: &[f64],
    qd: &[f64],
    points: &[Vec3],
    mut a: MatMut<'_, f64>,
    f: &mut [f64; 6],
) -> Result<()> {
    let n = n_unknowns(model, points.len());
    if a.nrows() != 6 || a.ncols() != n {
        return Err(Error::shape(
            "whole-body matrix A",
            format!("6 x {n}"),
            format!("{} x {}", a.nrows(), a.ncols()),
        ));
    }
    // f: the wrench the ground supplies at zero generalized acceleration.
    let w = world_pass::<true>(model, data, q, qd, None);
    f[0] = w.f.x;
    f[1] = w.f.y;
    f[2] = w.f.z;
    f[3] = w.n.x;
    f[4] = w.n.y;
    f[5] = w.n.z;

    a.fill(0.0);
    for (k, p) in points.iter().enumerate() {
        let c = 6 * k;
        for r in 0..3 {
            a[(r, c + r)] = 1.0; // Σ F
            a[(3 + r, c + 3 + r)] = 1.0; // Σ M
        }
        // ρ × F
        a[(3, c + 1)] = -p.z;
        a[(3, c + 2)] = p.y;
        a[(4, c)] = p.z;
        a[(4, c + 2)] = -p.x;
        a[(5, c)] = -p.y;
        a[(5, c + 1)] = p.x;
    }
    // A_q: minus the momentum matrix. The world pass left world inertias of the massive
    // nodes in data.ic and S in world axes in data.sw; composite inertias are plain sums in
    // world axes: column c = −Σ f'_i (Ic_i S_i) over nodes driven by c.
    let off = 6 * points.len();
    for i in (0..model.nodes.len()).rev() {
        let node = &model.nodes[i];
        if is_moving(node) {
            let h = data.ic[i].mul_motion(&data.sw[i]);
            let col = off + node.coordinate;
            let ds = data.ds[i];
            for r in 0..3 {
                a[(r, col)] -= ds * h.f[r];
                a[(3 + r, col)] -= ds * h.n[r];
            }
        }
        if let Some(p) = node.parent {
            let ici = data.ic[i];
            data.ic[p] = data.ic[p].add(&ici);
        }
    }
    Ok(())
}

/// An orthonormal basis (its first `m` rows) of the directions in which the root's free
/// coordinates can move the base segment, as 6-vectors pairing with the equations' rows
/// `[ΣF; ΣM about point]` (`[v_point; ω]` per coordinate: power is `F·v + M·ω`), or `None`
/// when the root is free in all six directions (the usual floating base: nothing to do).
///
/// A root with fewer than six free coordinates (a planar pelvis, root coordinates locked in
/// the model) is held by its joint in the other directions. There the whole-body equations
/// are the joint's constraint load, not a residual: only their components along these
/// directions (the generalized forces of the root's free coordinates, what OpenSim's ID
/// reports as the residuals of such a model) must vanish. Needs the poses of `data` (any
/// kinematics pass); allocation-free.
pub fn free_root_basis(model: &Model, data: &Data, point: Vec3) -> Option<([[f64; 6]; 6], usize)> {
    let mut coords = [usize::MAX; 6];
    let mut dirs = [[0.0f64; 6]; 6];
    let mut k = 0;
    let mut cur = Some(model.segment_node[model.base_segment().0].0);
    while let Some(i) = cur {
        let node = &model.nodes[i];
        cur = node.parent;
        if !is_moving(node) || model.coordinates()[node.coordinate].locked {
            continue;
        }
        let slot = match coords[..k].iter().position(|&c| c == node.coordinate) {
            Some(s) => s,
            None if k < 6 => {
                coords[k] = node.coordinate;
                k += 1;
                k - 1
            }
            None => return None,
        };
        let x = &data.node_world[i];
        let ds = data.ds[i];
        let (w, v) = match node.motion {
            NodeMotion::Revolute(axis) => {
                let w = x.rot * axis;
                (w, w.cross(&(point - x.trans)))
            }
            NodeMotion::Prismatic(axis) => (Vec3::zeros(), x.rot * axis),
            NodeMotion::Fixed => continue,
        };
        for r in 0..3 {
            dirs[slot][r] += v[r] * ds;
            dirs[slot][3 + r] += w[r] * ds;
        }
    }
    if k == 6 {
        return None;
    }
    // Gram-Schmidt; a direction dependent on the earlier ones adds no equation.
    let scale = dirs[..k]
        .iter()
        .map(|d| d.iter().map(|x| x * x).sum::<f64>().sqrt())
        .fold(0.0f64, f64::max);
    let mut basis = [[0.0f64; 6]; 6];
    let mut m = 0;
    for d in &dirs[..k] {
        let mut u = *d;
        for b in &basis[..m] {
            let p: f64 = (0..6).map(|r| b[r] * u[r]).sum();
            (0..6).for_each(|r| u[r] -= p * b[r]);
        }
        let norm = u.iter().map(|x| x * x).sum::<f64>().sqrt();
        if norm > 1e-9 * scale {
            basis[m] = u.map(|x| x / norm);
            m += 1;
        }
    }
    Some((basis, m))
}

/// `v` replaced by its coordinates in `basis` (first `m` rows), zero below: the rows of
/// the whole-body equations a constrained root leaves ([`free_root_basis`]).
pub fn onto_free_root(basis: &[[f64; 6]; 6], m: usize, v: &mut [f64; 6]) {
    let mut out = [0.0; 6];
    for (o, b) in out.iter_mut().zip(&basis[..m]) {
        *o = (0..6).map(|r| b[r] * v[r]).sum();
    }
    *v = out;
}

/// The part of `v` (a wrench `[F; M about point]`) along `basis` ([`free_root_basis`]): what
/// the root's free coordinates feel; the rest is the root joint's constraint load.
pub fn free_root_part(basis: &[[f64; 6]; 6], m: usize, v: &[f64; 6]) -> [f64; 6] {
    let mut out = [0.0; 6];
    for b in &basis[..m] {
        let p: f64 = (0..6).map(|r| b[r] * v[r]).sum();
        (0..6).for_each(|r| out[r] += p * b[r]);
    }
    out
}

/// 1 for each world axis the root can translate along at the pose of `data` (all three
/// for a six-direction root), 0 otherwise: the axes along which the root follows a
/// mocap/force-plate offset, so that "net of the offset" means something.
pub fn root_translation_axes(model: &Model, data: &Data, point: Vec3) -> [f64; 3] {
    match free_root_basis(model, data, point) {
        None => [1.0; 3],
        Some((basis, m)) => [0, 1, 2].map(|a| {
            let mut e = [0.0; 6];
            e[a] = 1.0;
            if free_root_part(&basis, m, &e)[a] > 0.999 {
                1.0
            } else {
                0.0
            }
        }),
    }
}

/// For each world axis x, y, z, the free root coordinate that translates the whole model
/// rigidly along that axis by its own change (OpenSim's `pelvis_tx/ty/tz`: ground-fixed
/// identity translations of the first joint), if there is one: what a mocap/force-plate
/// offset shifts when the measured motion is expressed in the plates' frame.
///
/// Found by trying, not by reading joint definitions (a URDF chain, a CustomJoint whose
/// translations follow its rotations): at two poses (the defaults, and the root's
/// rotational coordinates turned by a few tenths of a radian, which exposes a translation
/// expressed in a rotating frame), a change `h` of the coordinate must move every
/// segment with mass by `h` along the axis and leave its orientation unchanged (massless
/// frames are skipped: a URDF spells the free joint as a chain of one-axis joints through
/// them, and the frames before a joint of the chain do not move with it).
pub fn root_world_translations(model: &Model) -> [Option<usize>; 3] {
    use crate::kinematics::{forward_kinematics, segment_pose};
    use crate::model::{CoordinateKind, SegmentId};
    let root = model.root_coordinates();
    let mut data = Data::new(model);
    let mut poses = vec![model.default_q()];
    let mut turned = model.default_q();
    for (j, &c) in root.iter().enumerate() {
        if model.coordinates()[c].kind == CoordinateKind::Rotational
            && !model.coordinates()[c].locked
        {
            turned[c] += [0.4, -0.3, 0.5][j % 3];
        }
    }
    poses.push(turned);
    let n_seg = model.segments().len();
    let h = 0.01;
    let mut out = [None; 3];
    for &c in &root {
        let spec = &model.coordinates()[c];
        if spec.kind != CoordinateKind::Translational || spec.locked {
            continue;
        }
        let mut axis = None;
        let rigid = poses.iter().all(|q0| {
            let mut q1 = q0.clone();
            q1[c] += h;
            forward_kinematics(model, &mut data, q0);
            let before: Vec<_> = (0..n_seg)
                .map(|s| segment_pose(model, &data, SegmentId(s)))
                .collect();
            forward_kinematics(model, &mut data, &q1);
            let mut moved = None;
            for (s, b) in before.iter().enumerate() {
                if model.segments()[s].mass <= 0.0 {
                    continue;
                }
                let a = segment_pose(model, &data, SegmentId(s));
                let d = (a.trans - b.trans) / h;
                if (a.rot - b.rot).amax() > 1e-12 {
                    return false;
                }
                match moved {
                    None => moved = Some(d),
                    Some(m) if (d - m).amax() > 1e-9 => return false,
                    Some(_) => {}
                }
            }
            let Some(d) = moved else { return false };
            let Some(k) = (0..3).find(|&k| (d - Vec3::ith(k, 1.0)).amax() < 1e-9) else {
                return false;
            };
            match axis {
                None => axis = Some(k),
                Some(a) if a != k => return false,
                Some(_) => {}
            }
            true
        });
        if let (true, Some(k)) = (rigid, axis)
            && out[k].is_none()
        {
            out[k] = Some(c);
        }
    }
    out
}
