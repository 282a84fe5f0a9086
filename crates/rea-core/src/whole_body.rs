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
