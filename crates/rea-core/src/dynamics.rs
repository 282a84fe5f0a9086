//! Inverse dynamics (RNEA), the joint-space mass matrix (CRBA) and forward dynamics
//! (Featherstone 2008, Table 5.1, Table 6.2 and sec. 6.1).
//!
//! Every node is a one-DOF joint with `s = f(q_c)`; generalized forces are mapped back to
//! coordinates with the chain rule, `τ_c = Σ f'_i Sᵢᵀ fᵢ`, and the mass matrix is
//! `M = Gᵀ M_nodes G` with `G = diag(f')` scattered onto coordinates.

use faer::linalg::cholesky::llt;
use faer::{Par, dyn_stack::MemStack};

use crate::data::Data;
use crate::error::{Error, Result};
use crate::joint::{is_moving, motion_subspace};
use crate::kinematics::{forward_kinematics, forward_kinematics_velocity};
use crate::model::{Model, SegmentId};
use crate::spatial::{Force, Motion, Vec3};

/// An external wrench on a segment: a force applied at a world point plus a free moment, all
/// in world axes (N, m, Nm). This is the paper's (ρ, F, M) of one reaction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ExternalWrench {
    pub segment: SegmentId,
    /// Point of application in world coordinates, m.
    pub point: Vec3,
    /// Force in world axes, N.
    pub force: Vec3,
    /// Free moment in world axes, Nm.
    pub moment: Vec3,
}

impl ExternalWrench {
    /// The wrench as a spatial force about the world origin.
    #[inline]
    pub fn spatial(&self) -> Force {
        Force::at_point(&self.force, &self.moment, &self.point)
    }
}

fn load_external(model: &Model, data: &mut Data, wrenches: &[ExternalWrench]) {
    for f in data.f_ext.iter_mut() {
        *f = Force::zero();
    }
    for w in wrenches {
        let n = model.segment_node[w.segment.0].0;
        let local = data.node_world[n].inverse_apply_force(&w.spatial());
        data.f_ext[n] = data.f_ext[n].add(&local);
    }
}

/// Forward pass of RNEA for given `qdd` (gravity included as a base acceleration):
/// writes `data.a` and `data.f` (before the backward accumulation) and the total wrench
/// the ground must supply (`data.root_wrench`, world frame about the origin, excluding
/// external wrenches) if `accumulate`. Requires [`forward_kinematics_velocity`].
pub(crate) fn rnea_forward(
    model: &Model,
    data: &mut Data,
    qd: &[f64],
    qdd: &[f64],
    accumulate: bool,
) {
    let a0 = Motion::new(Vec3::zeros(), -model.gravity);
    let mut root = Force::zero();
    for (i, node) in model.nodes.iter().enumerate() {
        let ap = match node.parent {
            None => data.node_local[i].inverse_apply_motion(&a0),
            Some(p) => data.node_local[i].inverse_apply_motion(&data.a[p]),
        };
        data.a[i] = if is_moving(node) {
            let s = motion_subspace(node);
            let c = node.coordinate;
            let sdd = data.ds[i] * qdd[c] + data.dds[i] * qd[c] * qd[c];
            ap.add(&s.scale(sdd))
                .add(&data.v[i].cross_motion(&s.scale(data.sd[i])))
        } else {
            ap
        };
        let inertia = &node.inertia;
        if !node.massive {
            data.f[i] = Force::zero();
            continue;
        }
        let f = inertia
            .mul_motion(&data.a[i])
            .add(&data.v[i].cross_force(&inertia.mul_motion(&data.v[i])));
        data.f[i] = f;
        if accumulate && node.massive {
            root = root.add(&data.node_world[i].apply_force(&f));
        }
    }
    data.root_wrench = root;
}

/// Recursive Newton–Euler inverse dynamics: the generalized forces `τ` (N or Nm per
/// coordinate) that produce `qdd` at state (`q`, `qd`) under gravity and the external
/// `wrenches`: `τ = M(q) q̈ + h(q, q̇) − Σ Jᵀ w`. Result in `data.tau` (returned).
///
/// Inputs are not checked here (use [`Model::check_q`]); allocation-free.
/// Checked against Pinocchio's `rnea` and against CRBA + bias.
pub fn rnea<'d>(
    model: &Model,
    data: &'d mut Data,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
    wrenches: &[ExternalWrench],
) -> &'d [f64] {
    forward_kinematics_velocity(model, data, q, qd);
    rnea_forward(model, data, qd, qdd, false);
    load_external(model, data, wrenches);
    for i in 0..model.nodes.len() {
        data.f[i] = data.f[i].sub(&data.f_ext[i]);
    }
    data.tau.iter_mut().for_each(|t| *t = 0.0);
    for i in (0..model.nodes.len()).rev() {
        let node = &model.nodes[i];
        if is_moving(node) {
            data.tau[node.coordinate] += data.ds[i] * motion_subspace(node).dot_force(&data.f[i]);
        }
        if let Some(p) = node.parent {
            let fp = data.node_local[i].apply_force(&data.f[i]);
            data.f[p] = data.f[p].add(&fp);
        }
    }
    let mut ground = Force::zero();
    for (i, node) in model.nodes.iter().enumerate() {
        if node.parent.is_none() {
            ground = ground.add(&data.node_world[i].apply_force(&data.f[i]));
        }
    }
    data.root_wrench = ground;
    &data.tau
}

/// The wrench (world axes, moment about the world origin) that the ground transmits into the
/// tree through the root joints in the last [`rnea`] call: for a floating-base model, the
/// residual force and moment of inverse dynamics (zero for dynamically consistent input).
pub fn ground_wrench(data: &Data) -> Force {
    data.root_wrench
}

/// Composite-rigid-body algorithm: the joint-space mass matrix `M(q)` (nq x nq, symmetric,
/// both triangles filled) into `data.mass`. Runs [`forward_kinematics`]. Allocation-free.
/// Checked against Pinocchio's `crba` and against columns of RNEA with unit accelerations.
pub fn crba(model: &Model, data: &mut Data, q: &[f64]) {
    forward_kinematics(model, data, q);
    data.mass.fill(0.0);
    for (i, node) in model.nodes.iter().enumerate() {
        data.ic[i] = node.inertia;
    }
    for i in (0..model.nodes.len()).rev() {
        let node = &model.nodes[i];
        if is_moving(node) {
            let ci = node.coordinate;
            let mut f = data.ic[i].mul_motion(&motion_subspace(node));
            let di = data.ds[i];
            data.mass[(ci, ci)] += di * di * motion_subspace(node).dot_force(&f);
            let mut j = i;
            while let Some(p) = model.nodes[j].parent {
                f = data.node_local[j].apply_force(&f);
                j = p;
                let nj = &model.nodes[j];
                if is_moving(nj) {
                    let cj = nj.coordinate;
                    let val = di * data.ds[j] * motion_subspace(nj).dot_force(&f);
                    data.mass[(ci, cj)] += val;
                    data.mass[(cj, ci)] += val;
                }
            }
        }
        if let Some(p) = node.parent {
            let icp = data.node_local[i].apply_inertia(&data.ic[i]);
            data.ic[p] = data.ic[p].add(&icp);
        }
    }
}

/// Forward dynamics: `q̈ = M⁻¹ (τ − h + Σ Jᵀ w)` via CRBA, RNEA with `q̈ = 0` and a
/// Cholesky factorisation (faer, in place, no allocation). Result in `data.qdd` (returned).
///
/// Errors only if the mass matrix is not positive definite (a model with a massless
/// subtree that carries degrees of freedom).
/// Checked against Pinocchio's `aba` and by `rnea(q, qd, forward_dynamics(..)) == tau`.
pub fn forward_dynamics<'d>(
    model: &Model,
    data: &'d mut Data,
    q: &[f64],
    qd: &[f64],
    tau: &[f64],
    wrenches: &[ExternalWrench],
) -> Result<&'d [f64]> {
    let nq = model.nq();
    // Bias: rnea with zero acceleration (reuse qdd as the zero vector).
    data.qdd.iter_mut().for_each(|v| *v = 0.0);
    let zero = std::mem::take(&mut data.qdd);
    rnea(model, data, q, qd, &zero, wrenches);
    data.qdd = zero;
    for k in 0..nq {
        data.rhs[(k, 0)] = tau[k] - data.tau[k];
    }
    crba(model, data, q);
    data.chol.copy_from(&data.mass);
    let stack = MemStack::new(&mut data.stack);
    llt::factor::cholesky_in_place(data.chol.as_mut(), Default::default(), Par::Seq, stack, Default::default())
        .map_err(|e| Error::Numerical {
            what: "forward dynamics".into(),
            msg: format!("mass matrix is not positive definite ({e:?}); a massless segment carries degrees of freedom"),
        })?;
    let stack = MemStack::new(&mut data.stack);
    llt::solve::solve_in_place(data.chol.as_ref(), data.rhs.as_mut(), Par::Seq, stack);
    for k in 0..nq {
        data.qdd[k] = data.rhs[(k, 0)];
    }
    Ok(&data.qdd)
}
