//! The inertial-parameter regressor of the whole-body equations: the wrench the ground must
//! supply (paper eq. 1-2, world axes, moment about the world origin) is linear in every
//! segment's ten standard inertial parameters (Atkeson, An & Hollerbach 1986; Khalil &
//! Dombre 2002 sec. 12.4), `W(q, q̇, q̈) = Σ_s Y_s(q, q̇, q̈) π_s`.
//!
//! Parameter order of `π_s`, in the segment's own frame (as in the model file):
//! `[m, m c_x, m c_y, m c_z, I_xx, I_yy, I_zz, I_xy, I_xz, I_yz]`, the rotational inertia
//! about the segment's origin (`I = I_c + m ([c]ₓᵀ[c]ₓ)`, the parallel-axis theorem).
//!
//! Checked (tests/rust/adjust.rs): `Σ_s Y_s π_s` equals the ground wrench of RNEA
//! ([`crate::dynamics::ground_wrench`]) and the columns equal finite differences of RNEA
//! under changed masses; tests/python/test_adjust_pinocchio.py compares with Pinocchio's
//! `rnea` root wrench.

use crate::data::Data;
use crate::dynamics::world_pass;
use crate::model::Model;
use crate::spatial::{Inertia, Mat3, Vec3};

/// Number of standard inertial parameters of one segment.
pub const N_PARAMS: usize = 10;

/// One segment's regressor: rows `[F_x, F_y, F_z, M_x, M_y, M_z]` (world axes, moment
/// about the world origin), columns the parameters in the module's order.
pub type SegmentRegressor = [[f64; N_PARAMS]; 6];

/// The six entries of a symmetric inertia in OpenSim's order `xx, yy, zz, xy, xz, yz`.
pub fn inertia_entries(i: &Mat3) -> [f64; 6] {
    [(0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)].map(|rc| i[rc])
}

/// The ten standard parameters of a segment from its mass, centre of mass and inertia about
/// the centre of mass (segment frame).
pub fn standard_parameters(mass: f64, com: &Vec3, inertia_com: &Mat3) -> [f64; N_PARAMS] {
    let i = inertia_entries(&Inertia::from_com(mass, com, inertia_com).ibar);
    let mut out = [0.0; N_PARAMS];
    out[0] = mass;
    for a in 0..3 {
        out[1 + a] = mass * com[a];
    }
    out[4..].copy_from_slice(&i);
    out
}

/// The inertia (segment frame) of basis parameter `j` (all others zero).
fn basis(j: usize) -> Inertia {
    let mut b = Inertia::zero();
    match j {
        0 => b.m = 1.0,
        1..=3 => b.h[j - 1] = 1.0,
        4..=6 => b.ibar[(j - 4, j - 4)] = 1.0,
        _ => {
            let (r, c) = [(0, 1), (0, 2), (1, 2)][j - 7];
            b.ibar[(r, c)] = 1.0;
            b.ibar[(c, r)] = 1.0;
        }
    }
    b
}

/// Fills `out` (one [`SegmentRegressor`] per segment, `model.n_segments()`) at state
/// (`q`, `qd`, `qdd`). Runs the world-frame kinematics ([`world_pass`]); gravity enters as
/// the base acceleration. Each column is `f = I a + v ×* I v` of the basis inertia moved to
/// world axes (Featherstone 2008 eq. 2.71); massless segments get their columns too.
pub fn segment_regressors(
    model: &Model,
    data: &mut Data,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
    out: &mut [SegmentRegressor],
) {
    world_pass::<false>(model, data, q, qd, Some(qdd));
    for (s, y) in out.iter_mut().enumerate().take(model.n_segments()) {
        let (node, node_from_segment) = model.segment_node[s];
        let world = data.node_world[node].compose(&node_from_segment);
        let v = data.vw[node];
        let a = data.aw[node];
        for j in 0..N_PARAMS {
            let iw = world.apply_inertia(&basis(j));
            let f = iw.mul_motion(&a).add(&v.cross_force(&iw.mul_motion(&v)));
            for r in 0..3 {
                y[r][j] = f.f[r];
                y[3 + r][j] = f.n[r];
            }
        }
    }
}

/// `Y π` of one segment: the wrench (rows as [`SegmentRegressor`]).
pub fn apply(y: &SegmentRegressor, pi: &[f64; N_PARAMS]) -> [f64; 6] {
    let mut w = [0.0; 6];
    for r in 0..6 {
        w[r] = (0..N_PARAMS).map(|j| y[r][j] * pi[j]).sum();
    }
    w
}

/// Fills `momentum` and `gravity` (one [`SegmentRegressor`] each per segment,
/// `model.n_segments()`) at (`q`, `qd`): the columns of each segment's spatial momentum
/// `h_s = I_s v_s` (rows: linear momentum, then angular momentum about the world origin;
/// world axes) and of the wrench `−I_s a_g` that holds it against gravity (`a_g` the
/// gravitational acceleration as a spatial motion). The two give the regressor of
/// [`segment_regressors`] without accelerations: `Y_s(q, q̇, q̈) π_s = d/dt (H_s π_s) +
/// G_s π_s` (Featherstone 2008 eq. 2.71, `f = d(I v)/dt` in a fixed frame, and gravity as
/// the base acceleration); checked against finite differences of the momentum in
/// tests/rust/adjust.rs. Runs the world-frame kinematics ([`world_pass`]) without
/// accelerations.
pub fn segment_momentum_regressors(
    model: &Model,
    data: &mut Data,
    q: &[f64],
    qd: &[f64],
    momentum: &mut [SegmentRegressor],
    gravity: &mut [SegmentRegressor],
) {
    world_pass::<false>(model, data, q, qd, None);
    let a0 = crate::spatial::Motion::new(Vec3::zeros(), -model.gravity());
    let outs = momentum.iter_mut().zip(gravity.iter_mut());
    for (s, (h, g)) in outs.enumerate().take(model.n_segments()) {
        let (node, node_from_segment) = model.segment_node[s];
        let world = data.node_world[node].compose(&node_from_segment);
        let v = data.vw[node];
        for j in 0..N_PARAMS {
            let iw = world.apply_inertia(&basis(j));
            let fh = iw.mul_motion(&v);
            let fg = iw.mul_motion(&a0);
            for r in 0..3 {
                h[r][j] = fh.f[r];
                h[3 + r][j] = fh.n[r];
                g[r][j] = fg.f[r];
                g[3 + r][j] = fg.n[r];
            }
        }
    }
}
