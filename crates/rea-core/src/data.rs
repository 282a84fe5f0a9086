//! Per-evaluation workspace: every buffer the algorithms write, sized once from the model so
//! that nothing allocates per call (Pinocchio's `Data`). One `Data` per thread.

use faer::dyn_stack::{MemBuffer, StackReq};
use faer::linalg::cholesky::llt;
use faer::{Mat, Par};

use crate::model::Model;
use crate::spatial::{Force, Inertia, Motion, Transform};

/// Workspace for one model. Field shapes: `n` = `model.n_nodes()`, `nq` = `model.nq()`.
/// Node quantities are in the node's own frame unless the name says `world`.
pub struct Data {
    /// (n) parent-node (or world) from node, including the node's own motion.
    pub(crate) node_local: Vec<Transform>,
    /// (n) world from node.
    pub(crate) node_world: Vec<Transform>,
    /// (n) value, first and second derivative of the node's coordinate function.
    pub(crate) s: Vec<f64>,
    pub(crate) ds: Vec<f64>,
    pub(crate) dds: Vec<f64>,
    /// (n) node speed ṡ = f' q̇.
    pub(crate) sd: Vec<f64>,
    /// (n) spatial velocity, node frame.
    pub(crate) v: Vec<Motion>,
    /// (n) spatial acceleration, node frame.
    pub(crate) a: Vec<Motion>,
    /// (n) composite or world inertia (CRBA / whole-body equations).
    pub(crate) ic: Vec<Inertia>,
    /// (n) motion subspace in world axes at the world origin (world-frame kernel).
    pub(crate) sw: Vec<Motion>,
    /// (n) spatial velocity and acceleration, world axes at the world origin.
    pub(crate) vw: Vec<Motion>,
    pub(crate) aw: Vec<Motion>,
    /// (n) spatial force across the node's joint, world axes about the world origin.
    pub(crate) fw: Vec<Force>,
    /// (nq) generalized forces (RNEA output).
    pub tau: Vec<f64>,
    /// (nq x nq, column-major) joint-space mass matrix (CRBA output; full, symmetric).
    pub mass: Mat<f64>,
    /// (nq) generalized accelerations (forward dynamics output).
    pub qdd: Vec<f64>,
    /// Cholesky factor storage and scratch for forward dynamics.
    pub(crate) chol: Mat<f64>,
    pub(crate) rhs: Mat<f64>,
    pub(crate) stack: MemBuffer,
    /// Whole-body total wrench (world, about the origin) of the last RNEA-type pass.
    pub(crate) root_wrench: Force,
}

impl Data {
    /// Allocates a workspace for `model`.
    pub fn new(model: &Model) -> Self {
        let n = model.n_nodes();
        let nq = model.nq();
        let req = StackReq::any_of(&[
            llt::factor::cholesky_in_place_scratch::<f64>(nq, Par::Seq, Default::default()),
            llt::solve::solve_in_place_scratch::<f64>(nq, 1, Par::Seq),
        ]);
        Self {
            node_local: vec![Transform::identity(); n],
            node_world: vec![Transform::identity(); n],
            s: vec![0.0; n],
            ds: vec![0.0; n],
            dds: vec![0.0; n],
            sd: vec![0.0; n],
            v: vec![Motion::zero(); n],
            a: vec![Motion::zero(); n],
            ic: vec![Inertia::zero(); n],
            sw: vec![Motion::zero(); n],
            vw: vec![Motion::zero(); n],
            aw: vec![Motion::zero(); n],
            fw: vec![Force::zero(); n],
            tau: vec![0.0; nq],
            mass: Mat::zeros(nq, nq),
            qdd: vec![0.0; nq],
            chol: Mat::zeros(nq, nq),
            rhs: Mat::zeros(nq, 1),
            stack: MemBuffer::new(req),
            root_wrench: Force::zero(),
        }
    }
}

impl std::fmt::Debug for Data {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Data")
            .field("n_nodes", &self.node_local.len())
            .field("nq", &self.tau.len())
            .finish_non_exhaustive()
    }
}
