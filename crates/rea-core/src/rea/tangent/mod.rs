//! Tangent-linear (forward-mode) sensitivities of one REA simulation with respect to the
//! variables of the outer search (issue 19): the initial coordinates and speeds, the
//! mocap/force-plate offset (which shifts the initial root translations and the PD law's
//! reference, besides the markers of the cost) and the plate calibration. One simulation with sensitivities
//! gives the whole Levenberg–Marquardt Jacobian instead of one simulation per variable.
//!
//! With `S = ∂(q, q̇)/∂p` (nq x np each) the sensitivities are propagated through every step
//! of the simulation exactly as the simulation computes its state:
//!
//! - **RK4** (classical, as [`super::simulate`]): stage states `Y + c h K` and the update
//!   `Y + h/6 (K₁ + 2K₂ + 2K₃ + K₄)` are linear, so the same formulas hold for `S`.
//! - **PD law** (eq. 13): `dq̈* = −kv dq̇ − kp dq + kp dr`, `dr` the offset's shift of the
//!   reference on the root translations (the measured motion does not depend on `p` otherwise);
//!   the measured reactions depend on the calibration only, linearly (`δF = n (gain up + ...)`).
//! - **Frame step** (eq. 17): with `A x = f` (`x = x* + δ`), `δ = Σ Aᵀ y`, `G y = b`,
//!   `G = A Σ Aᵀ`, differentiating gives `dδ = Σ (dAᵀ y + Aᵀ dy)` with
//!   `G dy = u − A dx* − A Σ dAᵀ y`, `u = d(f − A x)` at fixed `x` (the change of the
//!   required ground wrench of the motion `(q, q̇, q̈)`). `A` and `f` are the (root-shifted)
//!   whole-body equations; the shift is a row operation that leaves `δ` unchanged, so it is
//!   held at its nominal value (any fixed invertible row operation gives the same `dδ`).
//!
//! The partial derivatives of the whole-body equations themselves are analytic
//! ([`partials`]: `∂u/∂q`, `∂u/∂q̇` (6 x nq) and `∂(A_qᵀ y)/∂q` (nq x nq) for all
//! coordinates in one pass over the tree, about the cost of two evaluations of the kernel),
//! after which each search variable costs a few small matrix products (faer, sequential).
//! (Before, they were one-sided differences of the kernel, 2 nq evaluations per stage or
//! one per variable: about half the time of a `full` search, benches/BENCHMARKS.md.)
//!
//! Unsupported, and then left to finite differences by the caller: the feasible (conic)
//! step, prescribed accelerations, a full acceleration covariance, and any stage on the
//! rank-revealing path.

use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, MatMut, MatRef, Par};
use nalgebra::{Cholesky, Matrix6, U6, Vector6};

mod partials;

use super::simulate::{SimWorkspace, Simulator};
use crate::data::Data;
use crate::kinematics::segment_pose;
use crate::model::Model;
use crate::spatial::Vec3;
use partials::WholeBodyPartials;

/// Per-stage scratch of the partial derivatives.
struct Scratch {
    partials: WholeBodyPartials,
    data: Data,
    /// (nq) accelerations of the stage (the step's solution).
    xq: Vec<f64>,
    /// (6 x nq) ∂u/∂q and ∂u/∂q̇, root-shifted rows.
    fq: Mat<f64>,
    fqd: Mat<f64>,
    /// (nq x nq) ∂(A_qᵀ y)/∂q.
    ym: Mat<f64>,
    /// (nq x np) work.
    v: Mat<f64>,
    w: Mat<f64>,
    /// (6 x np) right-hand sides, then dy.
    r: Mat<f64>,
}

/// The parameters that enter a stage directly, not through the state: the calibration
/// columns ([`Tangent::calibration`]) and the PD reference's shift ([`Tangent::reference`]).
type DirectTerms<'a> = (&'a [Option<(usize, f64)>; 4], &'a [(usize, usize, f64)]);

/// Sensitivity buffers of one simulation (one per thread; allocation-free per frame).
pub(crate) struct Tangent {
    nq: usize,
    np: usize,
    /// (coordinate, column, ∂value/∂column) of each optimised initial coordinate and speed.
    pub(crate) init_q: Vec<(usize, usize, f64)>,
    pub(crate) init_qd: Vec<(usize, usize, f64)>,
    /// Per calibration component (gain, tilt_x, tilt_z, torsion): its column and scale.
    pub(crate) calibration: [Option<(usize, f64)>; 4],
    /// (coordinate, column, ∂shift/∂column) of the PD reference's shift by the offset.
    pub(crate) reference: Vec<(usize, usize, f64)>,
    sq: Mat<f64>,
    sqd: Mat<f64>,
    tq: Mat<f64>,
    tqd: Mat<f64>,
    kq: [Mat<f64>; 4],
    kqd: [Mat<f64>; 4],
    /// (n_frames x nq x np) ∂q/∂p at each frame, column-major nq x np per frame.
    pub(crate) frames: Vec<f64>,
    /// False once a stage could not be differentiated (rank-revealing step, unsupported
    /// settings): the sensitivities are then not to be used.
    pub(crate) valid: bool,
    sc: Scratch,
}

impl Tangent {
    /// Buffers for `np` search variables on `model`.
    pub(crate) fn new(model: &Model, np: usize) -> Self {
        let nq = model.nq();
        let m = || Mat::zeros(nq, np);
        Self {
            nq,
            np,
            init_q: Vec::new(),
            init_qd: Vec::new(),
            calibration: [None; 4],
            reference: Vec::new(),
            sq: m(),
            sqd: m(),
            tq: m(),
            tqd: m(),
            kq: [m(), m(), m(), m()],
            kqd: [m(), m(), m(), m()],
            frames: Vec::new(),
            valid: false,
            sc: Scratch {
                partials: WholeBodyPartials::new(model),
                data: Data::new(model),
                xq: vec![0.0; nq],
                fq: Mat::zeros(6, nq),
                fqd: Mat::zeros(6, nq),
                ym: Mat::zeros(nq, nq),
                v: m(),
                w: m(),
                r: Mat::zeros(6, np),
            },
        }
    }

    /// ∂q/∂p at frame `k` (nq x np).
    pub(crate) fn frame(&self, k: usize) -> MatRef<'_, f64> {
        let s = self.nq * self.np;
        MatRef::from_column_major_slice(&self.frames[k * s..(k + 1) * s], self.nq, self.np)
    }

    /// Initial sensitivities (called by the simulation before its first step).
    pub(crate) fn start(&mut self, sim: &Simulator<'_>, n_frames: usize) {
        self.valid = sim.tangent_supported();
        self.sq.fill(0.0);
        self.sqd.fill(0.0);
        for &(c, j, s) in &self.init_q {
            self.sq[(c, j)] = s;
        }
        for &(c, j, s) in &self.init_qd {
            self.sqd[(c, j)] = s;
        }
        self.frames.resize(n_frames * self.nq * self.np, 0.0);
    }

    /// Stores ∂q/∂p of the current state as frame `k`.
    pub(crate) fn record_frame(&mut self, k: usize) {
        let (nq, np) = (self.nq, self.np);
        let base = k * nq * np;
        for j in 0..np {
            self.frames[base + j * nq..base + (j + 1) * nq]
                .copy_from_slice(self.sq.col_as_slice(j));
        }
    }

    /// RK4 stage `stage` (0..4) just evaluated by the simulation in `ws`; `ch` is the stage's
    /// offset `c h` from the step's start (unused for stage 0).
    pub(crate) fn stage(
        &mut self,
        sim: &Simulator<'_>,
        ws: &SimWorkspace,
        stage: usize,
        ch: f64,
        _stage_state: bool,
    ) {
        if !self.valid {
            return;
        }
        let np = self.np;
        let ok = if stage == 0 {
            self.kq[0].copy_from(&self.sqd);
            let (q, qd) = (&ws.yq, &ws.yqd);
            accel_tangent(
                sim,
                ws,
                q,
                qd,
                self.sq.as_ref(),
                self.sqd.as_ref(),
                self.kqd[0].as_mut(),
                &mut self.sc,
                (&self.calibration, &self.reference),
            )
        } else {
            for j in 0..np {
                let (sq, kq) = (self.sq.col_as_slice(j), self.kq[stage - 1].col_as_slice(j));
                for (t, (s, k)) in self
                    .tq
                    .col_as_slice_mut(j)
                    .iter_mut()
                    .zip(sq.iter().zip(kq))
                {
                    *t = s + ch * k;
                }
                let (sqd, kqd) = (
                    self.sqd.col_as_slice(j),
                    self.kqd[stage - 1].col_as_slice(j),
                );
                for (t, (s, k)) in self
                    .tqd
                    .col_as_slice_mut(j)
                    .iter_mut()
                    .zip(sqd.iter().zip(kqd))
                {
                    *t = s + ch * k;
                }
            }
            self.kq[stage].copy_from(&self.tqd);
            let (q, qd) = (&ws.tq, &ws.tqd);
            accel_tangent(
                sim,
                ws,
                q,
                qd,
                self.tq.as_ref(),
                self.tqd.as_ref(),
                self.kqd[stage].as_mut(),
                &mut self.sc,
                (&self.calibration, &self.reference),
            )
        };
        self.valid &= ok;
    }

    /// The RK4 update of the sensitivities over a step of length `h`.
    pub(crate) fn advance(&mut self, h: f64) {
        if !self.valid {
            return;
        }
        for j in 0..self.np {
            rk4_update(self.sq.col_as_slice_mut(j), &self.kq, j, h);
            rk4_update(self.sqd.col_as_slice_mut(j), &self.kqd, j, h);
        }
    }
}

/// `y += h/6 (k₀ + 2 k₁ + 2 k₂ + k₃)` for column `j` of the stage slopes `k`.
fn rk4_update(y: &mut [f64], k: &[Mat<f64>; 4], j: usize, h: f64) {
    let k: [&[f64]; 4] = std::array::from_fn(|s| k[s].col_as_slice(j));
    for (i, y) in y.iter_mut().enumerate() {
        *y += h / 6.0 * (k[0][i] + 2.0 * k[1][i] + 2.0 * k[2][i] + k[3][i]);
    }
}

/// Root shift of the moment rows (as [`super::simulate`] applies it to `A` and `f`).
fn shift(v: [f64; 6], r: &Vec3) -> [f64; 6] {
    let (fx, fy, fz) = (v[0], v[1], v[2]);
    [
        fx,
        fy,
        fz,
        v[3] - (r.y * fz - r.z * fy),
        v[4] - (r.z * fx - r.x * fz),
        v[5] - (r.x * fy - r.y * fx),
    ]
}

/// `∂q̈/∂p` (into `out`, nq x np) at a stage the simulation just solved in `ws` at state
/// (`q`, `qd`) with sensitivities (`sq`, `sqd`). False if it cannot be differentiated.
#[allow(clippy::too_many_arguments)] // stage state, its sensitivities, output and scratch
fn accel_tangent(
    sim: &Simulator<'_>,
    ws: &SimWorkspace,
    q: &[f64],
    qd: &[f64],
    sq: MatRef<'_, f64>,
    sqd: MatRef<'_, f64>,
    mut out: MatMut<'_, f64>,
    sc: &mut Scratch,
    (calibration, reference): DirectTerms<'_>,
) -> bool {
    let nq = sim.model.nq();
    let np = sq.ncols();
    let na = ws.active.len();
    let n = 6 * na + nq;
    let off = 6 * na;
    if ws.last_info.rank_revealing {
        return false;
    }
    stage_partials(sim, ws, q, qd, sc);
    // v = ∂(Aᵀy)/∂q S_q, u = ∂u/∂q S_q + ∂u/∂q̇ S_q̇
    matmul_seq(sc.v.as_mut(), Accum::Replace, sc.ym.as_ref(), sq, 1.0);
    matmul_seq(sc.r.as_mut(), Accum::Replace, sc.fq.as_ref(), sq, 1.0);
    matmul_seq(sc.r.as_mut(), Accum::Add, sc.fqd.as_ref(), sqd, 1.0);
    // G = A Σ Aᵀ of the (shifted) system the step solved, equilibrated.
    let a = ws.a.as_ref().subcols(0, n);
    let Some((chol, d)) = equilibrated_gram(a, &ws.var) else {
        return false;
    };
    let aq = a.subcols(off, nq);
    let (kp, kv) = (sim.settings.kp, sim.settings.kv);
    // dx*_q = −kv S_q̇ − kp S_q; w = dx*_q + Σ_q v.
    for j in 0..np {
        for i in 0..nq {
            let dx = -kv * sqd[(i, j)] - kp * sq[(i, j)];
            out[(i, j)] = dx;
            sc.w[(i, j)] = dx + sim.var_q[i] * sc.v[(i, j)];
        }
    }
    for &(i, j, s) in reference {
        out[(i, j)] += kp * s;
        sc.w[(i, j)] += kp * s;
    }
    // R = u − A_q w − A_c dx*_c
    matmul_seq(sc.r.as_mut(), Accum::Add, aq, sc.w.as_ref(), -1.0);
    subtract_calibration(sim, ws, a, calibration, sc.r.as_mut());
    // dy = G⁻¹ R
    for j in 0..np {
        let rhs = Vector6::from_fn(|i, _| sc.r[(i, j)] * d[i]);
        let z = chol.solve(&rhs);
        for i in 0..6 {
            sc.r[(i, j)] = z[i] * d[i];
        }
    }
    // dq̈ = dx*_q + Σ_q (v + A_qᵀ dy)
    matmul_seq(
        sc.v.as_mut(),
        Accum::Add,
        aq.transpose(),
        sc.r.as_ref(),
        1.0,
    );
    for j in 0..np {
        for i in 0..nq {
            out[(i, j)] += sim.var_q[i] * sc.v[(i, j)];
        }
    }
    true
}

/// `dst = alpha a b` (or `dst += alpha a b` with [`Accum::Add`]), sequential.
fn matmul_seq(
    dst: MatMut<'_, f64>,
    accum: Accum,
    a: MatRef<'_, f64>,
    b: MatRef<'_, f64>,
    alpha: f64,
) {
    matmul(dst, accum, a, b, alpha, Par::Seq);
}

/// The partial derivatives of the stage's whole-body equations into `sc`: `fq`, `fqd`
/// (∂u/∂q, ∂u/∂q̇, rows root-shifted like the rows the step solved) and `ym` (∂(Aᵀy)/∂q with
/// the step's multipliers `y`), at the accelerations the step returned (`xq`).
fn stage_partials(sim: &Simulator<'_>, ws: &SimWorkspace, q: &[f64], qd: &[f64], sc: &mut Scratch) {
    let model = sim.model;
    let nq = model.nq();
    let off = 6 * ws.active.len();
    for i in 0..nq {
        sc.xq[i] = ws.xstar[off + i] + ws.delta[off + i];
    }
    sc.partials.prepare(model, &mut sc.data, q, qd, &sc.xq);
    let r = segment_pose(model, &sc.data, sim.root).trans;
    // Multipliers of the unshifted rows: y'·(T v) = ỹ·v with ỹ = Tᵀ y'.
    let y = ws.step.last_y;
    let yn = Vec3::new(y[3], y[4], y[5]);
    let yf = Vec3::new(y[0], y[1], y[2]) - yn.cross(&r);
    let yt = [yf.x, yf.y, yf.z, y[3], y[4], y[5]];
    // u = f − A x at fixed x is the required ground wrench of (q, q̇, x_q) less the contact
    // columns (constant): its partials, root-shifted like the rows the step solved.
    sc.partials.wrench(
        model,
        &sc.data,
        [q, qd, &sc.xq],
        sc.fq.as_mut(),
        sc.fqd.as_mut(),
    );
    for m in [&mut sc.fq, &mut sc.fqd] {
        for c in 0..nq {
            let d = shift(std::array::from_fn(|i| m[(i, c)]), &r);
            for (i, v) in d.iter().enumerate() {
                m[(i, c)] = *v;
            }
        }
    }
    sc.partials.multiplier(model, &sc.data, &yt, sc.ym.as_mut());
}

/// Cholesky factor of the equilibrated Gram matrix `D A Σ Aᵀ D` of the step's system `a`
/// (6 x n, Σ = diag(`var`)) and the equilibration `D`; `None` if it is not positive definite.
fn equilibrated_gram(a: MatRef<'_, f64>, var: &[f64]) -> Option<(Cholesky<f64, U6>, [f64; 6])> {
    let n = a.ncols();
    let mut g = Matrix6::<f64>::zeros();
    for i in 0..6 {
        for k in 0..=i {
            let mut s = 0.0;
            for j in 0..n {
                s += a[(i, j)] * var[j] * a[(k, j)];
            }
            g[(i, k)] = s;
            g[(k, i)] = s;
        }
    }
    let d: [f64; 6] = std::array::from_fn(|i| {
        let gii = g[(i, i)];
        if gii > 0.0 && gii.is_finite() {
            1.0 / gii.sqrt()
        } else {
            1.0
        }
    });
    let geq = Matrix6::from_fn(|i, k| g[(i, k)] * d[i] * d[k]);
    Some((geq.cholesky()?, d))
}

/// `R −= A_c ∂x*_c/∂p` for the calibration columns: the measured reactions of every active
/// contact change with the plate calibration (gain, tilt_x, tilt_z along the up and
/// horizontal axes, torsion about up) in proportion to its vertical load.
fn subtract_calibration(
    sim: &Simulator<'_>,
    ws: &SimWorkspace,
    a: MatRef<'_, f64>,
    calibration: &[Option<(usize, f64)>; 4],
    mut r: MatMut<'_, f64>,
) {
    let na = ws.active.len();
    let [hx, hz] = sim.horizontal;
    for (k, cal) in calibration.iter().enumerate() {
        let Some((col, scale)) = *cal else { continue };
        let (dir, row0) = match k {
            0 => (sim.up, 0),
            1 => (hx, 0),
            2 => (hz, 0),
            _ => (sim.up, 3),
        };
        for jc in 0..na {
            let v = dir * (ws.vertical_load[jc] * scale);
            for rr in 0..6 {
                let mut s = 0.0;
                for i in 0..3 {
                    s += a[(rr, 6 * jc + row0 + i)] * v[i];
                }
                r[(rr, col)] -= s;
            }
        }
    }
}
