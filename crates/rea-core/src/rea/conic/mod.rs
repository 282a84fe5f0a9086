//! The frame step as a convex program (issue 6): the same weighted minimum-norm change as
//! [`super::frame`] (paper eq. 12–17),
//!
//! ```text
//!     min ‖W⁻¹δ‖²   s.t.   A (x* + δ) = f            (whole-body equations, eq. 15)
//!                          J (q̈* + δq̈) = â − J̇q̇      (prescribed Cartesian accelerations, eq. 22)
//!                          per contact, on F = F* + δF, M = M* + δM:
//!                            n·F ≥ 0                                 (unilateral)
//!                            ‖(t₁·F, t₂·F)‖ ≤ μ n·F                  (Coulomb friction, SOC)
//!                            centre of pressure inside the support polygon (+ margin)
//!                            |n·M| ≤ c n·F                           (torsional friction)
//! ```
//!
//! `F` acts at the contact point `ρ` and `M` is the free moment about `ρ` (the wrench
//! parametrisation of [`crate::whole_body`]). With `t₁ × t₂ = n`, the centre of pressure lies
//! at `ρ + a t₁ + b t₂`, `a = −(M·t₂)/(n·F)`, `b = (M·t₁)/(n·F)`, so "inside the edge from
//! `v_i` to `v_{i+1}`" (polygon counter-clockwise in `(t₁, t₂)` coordinates relative to `ρ`,
//! edge `e`) multiplied by `n·F ≥ 0` is linear in `(F, M)`:
//!
//! ```text
//!     [e_u M·t₁ + e_v M·t₂ + (e_v v_u − e_u v_v) n·F] / |e| + margin n·F ≥ 0     (N m)
//! ```
//!
//! The torsional bound uses the normal moment about `ρ`, not about the centre of pressure (they
//! differ by the bilinear `(d × F_t)·n`, which is not convex); it is off by default.
//!
//! **Reduction.** The accelerations enter only through equalities, so for given reaction
//! changes `δr` the best `δq̈` is the closed-form weighted minimum norm of
//! `H δq̈ = β₀ − B δr` with `H = [A_q; J]`, `B = [A_r; 0]`, `β₀ = [f − A x*; â − J̇q̇ − J q̈*]`,
//! and its cost is `‖T(β₀ − B δr)‖²` with `TᵀT = (H Σ_q Hᵀ)⁻¹` (Cholesky of the equilibrated
//! Gram matrix). What is left is a QP in the `6 N_contacts` reaction unknowns only, whose
//! constraints are all conic: it is always feasible (zero reactions satisfy every cone). rea's
//! dense interior-point solver (module `ipm`, CVXOPT's `coneqp` algorithm) solves it in about ten
//! iterations of a 12 x 12 Cholesky; Clarabel (Goulart & Chen 2024) is the fallback and a
//! selectable reference ([`ConicSolver`]). The accelerations are then recovered in closed
//! form, so the whole-body equations hold to round-off whatever the solver's tolerance.
//! Variables are the reaction changes scaled by `σ_min/σ_j` (whitened up to one constant) so
//! the QP's Hessian is `2(I + CᵀC)`.
//!
//! **Singular or over-determined** `H` (prescriptions that conflict, a singular `J`): the Gram
//! matrix is decomposed by a symmetric eigendecomposition; in the reduced cost its small
//! eigenvalues are floored at [`super::frame::EIG_TOL`] times the largest (a penalty that
//! makes the reactions absorb what the accelerations cannot, as far as the cones allow), and
//! the accelerations are recovered with the pseudo-inverse: the least-squares solution, with
//! the violation left over reported in [`ConicInfo`]. Never an error mid-trial: if the dense
//! solver fails Clarabel runs, and if that fails too the free step is returned and the status
//! says so.
//!
//! **Warm starts.** The cheapest shortcut comes first: the free step (the unconstrained
//! minimiser of the same reduced problem) is computed in closed form and returned directly
//! when it violates no inequality — exactly the "no inequality active ⇒ the closed-form step"
//! property — so a solver runs only on frames that need it. The dense solver then starts from
//! the previous solved frame's solution (same contacts), pushed into the interior of the
//! cones: on a sequence of frames drifting out of the friction cone this takes 22 % fewer
//! iterations than a cold start (tests/rust/frame_conic.rs), and a trial with the solver on
//! every RK4 stage runs 28 % faster (benches/BENCHMARKS.md). Clarabel 0.11 has no warm start
//! of its iterates; [`ConicStep`] keeps one set-up Clarabel solver per set of active contacts
//! and updates its data. rea's part, the dense solver included, is allocation-free; Clarabel's
//! `solve` allocates internally (fallback only).
//!
//! **Files.** `settings.rs`: what the step enforces ([`ConicSettings`], [`ConstraintKind`],
//! [`PrescribedAcceleration`]); this file: the outcomes and [`ConicStep`] (reduction, free
//! step, recovery); `dense.rs`: the small Cholesky and triangular solves of the reduction;
//! `ipm.rs`: the dense interior-point solver; `qp.rs`: the Clarabel fallback.

// Dense kernels on small matrices index rows and columns explicitly, as in `frame`.
#![allow(clippy::needless_range_loop)]

mod dense;
mod ipm;
mod qp;
mod settings;

pub use settings::{ConicSettings, ConicSolver, ConstraintKind, PrescribedAcceleration};

use faer::diag::Diag;
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::evd::{self, ComputeEigenvectors};
use faer::{Mat, MatRef, Par};
use serde::{Deserialize, Serialize};

use super::frame::{EIG_TOL, RCOND_MIN};
use super::support::tangent_basis;
use crate::spatial::Vec3;
use dense::{cholesky, copy_square, solve_lower, solve_upper_t};

/// How a conic frame step ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ConicStatus {
    /// The free step violated nothing and was returned (Clarabel not called).
    Free,
    /// The reduced QP was solved (dense solver or Clarabel).
    Solved,
    /// The solver stopped at reduced tolerances (1e3 times the tolerance for the dense
    /// solver, Clarabel's `reduced_tol_*`).
    AlmostSolved,
    /// Both solvers failed; the free step was returned.
    Failed,
}

/// Outcome of one conic frame step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ConicInfo {
    pub status: ConicStatus,
    /// Interior-point iterations of the solver that produced the step (0 if none ran).
    pub iterations: u32,
    /// True if the dense solver did not converge and Clarabel was run instead.
    pub fallback: bool,
    /// Reciprocal condition estimate of the equilibrated acceleration Gram matrix `H Σ_q Hᵀ`.
    pub rcond: f64,
    /// True if the eigendecomposition (least-squares) path was taken.
    pub rank_deficient: bool,
    /// Rank of `H` used.
    pub rank: usize,
    /// Max |A(x*+δ) − f| left over, N or N m.
    pub violation: f64,
    /// Max |J q̈ + J̇q̇ − â| left over, m/s² or rad/s².
    pub prescribed_violation: f64,
}

/// Per-contact outcome of one step, indexed by [`ConstraintKind`] order.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ContactReport {
    /// Contact index in the trial.
    pub index: usize,
    /// By how much the free step violated each constraint (0 if not): unilateral N,
    /// friction N (‖F_t‖ − μ F_n), centre of pressure N m (normal force times the distance
    /// outside the polygon), free moment N m.
    pub free_violation: [f64; 4],
    /// Whether each constraint is active (tight) at the returned step.
    pub active: [bool; 4],
    /// Each constraint's value at the returned step (≥ 0 when met; +inf if disabled).
    pub value: [f64; 4],
}

/// Per-frame geometry of one active contact.
#[derive(Clone, Debug)]
struct Geometry {
    index: usize,
    normal: Vec3,
    t1: Vec3,
    t2: Vec3,
    /// CCW vertices in (t1, t2) relative to the contact point; empty if degenerate.
    poly: Vec<[f64; 2]>,
}

/// Reusable conic frame step for a trial: sized for `n_contacts` contacts with fixed polygon
/// sizes, `nq` coordinates and `m` prescribed acceleration rows.
pub struct ConicStep {
    settings: ConicSettings,
    nq: usize,
    m: usize,
    poly_sizes: Vec<usize>,
    na: usize,
    geom: Vec<Geometry>,
    reports: Vec<ContactReport>,
    // Gram of the acceleration part and its factor.
    h: Mat<f64>,
    hs: Mat<f64>,
    g: Mat<f64>,
    d: Vec<f64>,
    beta0: Vec<f64>,
    beta: Vec<f64>,
    tmp: Vec<f64>,
    tmp2: Vec<f64>,
    eig_u: Mat<f64>,
    eig_s: Diag<f64>,
    eig_stack: MemBuffer,
    chol_ok: bool,
    // Reduced QP.
    c: Mat<f64>,
    gv: Vec<f64>,
    mm: Mat<f64>,
    mf: Mat<f64>,
    rhs: Vec<f64>,
    u: Vec<f64>,
    scale: Vec<f64>,
    dr: Vec<f64>,
    rows: Vec<[f64; 6]>,
    cache: Vec<qp::CachedSolver>,
    ipm: ipm::DenseIpm,
    /// Active contacts of the dense solver's last problem (its warm start is for them).
    ipm_key: u64,
}

impl std::fmt::Debug for ConicStep {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ConicStep")
            .field("nq", &self.nq)
            .field("m", &self.m)
            .field("polygons", &self.poly_sizes)
            .finish_non_exhaustive()
    }
}

/// The problem data of one step (see the module docs for the symbols).
#[derive(Clone, Copy, Debug)]
pub struct ConicProblem<'a> {
    /// 6 x (6 N_active + nq) whole-body matrix for the active contacts.
    pub a: MatRef<'a, f64>,
    /// `f − A x*` (6).
    pub b: &'a [f64; 6],
    /// `x*` (6 N_active + nq): desired reactions then desired accelerations.
    pub x_star: &'a [f64],
    /// (6 N_active) variances of the reaction unknowns.
    pub reaction_variances: &'a [f64],
    /// (nq) variances of the accelerations (used if `qdd_covariance` is none).
    pub qdd_variances: &'a [f64],
    /// Optional full nq x nq acceleration covariance, column-major.
    pub qdd_covariance: Option<&'a [f64]>,
    /// Prescribed rows: `J` (m x nq) and `â − J̇q̇ − J q̈*` (m); none if m = 0.
    pub prescribed: Option<(MatRef<'a, f64>, &'a [f64])>,
}

impl ConicStep {
    /// A step for a trial whose contact `c` has a support polygon of `poly_sizes[c]` vertices
    /// (0 = no centre-of-pressure constraint), `nq` coordinates and `m` prescribed rows.
    pub fn new(settings: &ConicSettings, nq: usize, poly_sizes: &[usize], m: usize) -> Self {
        let nc = poly_sizes.len();
        let r = 6 + m;
        let nr = 6 * nc;
        let kmax = poly_sizes.iter().copied().max().unwrap_or(0);
        let eig_req = evd::self_adjoint_evd_scratch::<f64>(
            r,
            ComputeEigenvectors::Yes,
            Par::Seq,
            Default::default(),
        );
        // Every buffer sized once here (the per-frame step allocates nothing); `duplicates`
        // pairs runs of these lines by their shape (`Mat::zeros(r, ..)`, `vec![0.0; r]`),
        // distinct buffers with nothing to share.
        Self {
            settings: settings.clone(),
            nq,
            m,
            poly_sizes: poly_sizes.to_vec(),
            na: 0,
            geom: (0..nc)
                .map(|_| Geometry {
                    index: 0,
                    normal: Vec3::y(),
                    t1: Vec3::z(),
                    t2: Vec3::x(),
                    poly: Vec::with_capacity(kmax),
                })
                .collect(),
            reports: vec![ContactReport::default(); nc],
            h: Mat::zeros(r, nq),
            hs: Mat::zeros(r, nq),
            g: Mat::zeros(r, r),
            d: vec![0.0; r],
            beta0: vec![0.0; r],
            beta: vec![0.0; r],
            tmp: vec![0.0; r],
            tmp2: vec![0.0; r],
            eig_u: Mat::zeros(r, r),
            eig_s: Diag::zeros(r),
            eig_stack: MemBuffer::new(eig_req),
            chol_ok: true,
            c: Mat::zeros(r, nr),
            gv: vec![0.0; r],
            mm: Mat::zeros(nr, nr),
            mf: Mat::zeros(nr, nr),
            rhs: vec![0.0; nr],
            u: vec![0.0; nr],
            scale: vec![0.0; nr],
            dr: vec![0.0; nr],
            rows: Vec::with_capacity(nc * (kmax + 6)),
            cache: Vec::new(),
            ipm: ipm::DenseIpm::new(nr, nc * (kmax + 6)),
            ipm_key: u64::MAX,
        }
    }

    /// Starts a new simulation: forgets the dense solver's warm start and the Clarabel
    /// solvers set up on earlier frames (whose equilibration was computed from the data of
    /// the frame that created them), so that a simulation's result does not depend on which
    /// simulation used this step before it (the outer search runs them on a thread pool:
    /// without this, `reactions = "feasible"` gave 124-130 evaluations and different bits
    /// from run to run).
    pub fn restart(&mut self) {
        self.ipm.forget();
        self.ipm_key = u64::MAX;
        self.cache.clear();
    }

    /// Starts a frame with no active contact; call [`Self::add_contact`] for each active one
    /// in the order of the unknowns.
    pub fn begin(&mut self) {
        self.na = 0;
    }

    /// Adds active contact `index` (trial order) acting at `point` with unit surface
    /// `normal`, its support polygon's world vertices `polygon` (exactly `poly_sizes[index]`
    /// of them, in order around the sole; projected onto the surface plane here).
    /// Allocation-free.
    pub fn add_contact(
        &mut self,
        index: usize,
        point: &Vec3,
        normal: &Vec3,
        polygon: impl Iterator<Item = Vec3>,
    ) {
        let j = self.na;
        self.na += 1;
        let (t1, t2) = tangent_basis(normal);
        let g = &mut self.geom[j];
        g.index = index;
        g.normal = *normal;
        g.t1 = t1;
        g.t2 = t2;
        g.poly.clear();
        for v in polygon.take(self.poly_sizes[index]) {
            let d = v - point;
            g.poly.push([d.dot(&t1), d.dot(&t2)]);
        }
        let area = super::support::signed_area(&g.poly);
        if area < 0.0 {
            g.poly.reverse();
        }
        if area.abs() < 1e-6 || g.poly.len() < 3 {
            g.poly.clear();
        }
    }

    /// Per-contact reports of the last step (one per active contact, in order).
    pub fn reports(&self) -> &[ContactReport] {
        &self.reports[..self.na]
    }

    /// The linear rows (coefficients on `[F; M]`) of the nonnegative constraints of active
    /// contact `j` into `self.rows`, and the three SOC rows after them if friction is on.
    /// Returns (number of nonnegative rows, true if SOC rows follow).
    fn constraint_rows(&mut self, j: usize) -> usize {
        let s = &self.settings;
        let g = &self.geom[j];
        let n = g.normal;
        let mut count = 0;
        let row = |f: Vec3, m: Vec3| [f.x, f.y, f.z, m.x, m.y, m.z];
        if s.unilateral && !s.friction {
            self.rows.push(row(n, Vec3::zeros()));
            count += 1;
        }
        if s.center_of_pressure && self.poly_sizes[g.index] > 0 {
            let k = self.poly_sizes[g.index];
            if g.poly.is_empty() {
                // Degenerate polygon this frame: trivially satisfied rows keep the structure.
                for _ in 0..k {
                    self.rows.push([0.0; 6]);
                }
            } else {
                for i in 0..k {
                    let (v, w) = (g.poly[i], g.poly[(i + 1) % k]);
                    let e = [w[0] - v[0], w[1] - v[1]];
                    let len = e[0].hypot(e[1]).max(1e-12);
                    let fn_coef = (e[1] * v[0] - e[0] * v[1]) / len + s.support_margin;
                    self.rows
                        .push(row(n * fn_coef, (g.t1 * e[0] + g.t2 * e[1]) / len));
                }
            }
            count += k;
        }
        if s.free_moment {
            let c = s.free_moment_coefficient;
            self.rows.push(row(n * c, -n));
            self.rows.push(row(n * c, n));
            count += 2;
        }
        if s.friction {
            self.rows
                .push(row(n * s.friction_coefficient, Vec3::zeros()));
            self.rows.push(row(g.t1, Vec3::zeros()));
            self.rows.push(row(g.t2, Vec3::zeros()));
        }
        count
    }

    /// Values of the four constraint kinds of active contact `j` for reactions (F, M).
    fn kind_values(&self, j: usize, f: &Vec3, m: &Vec3) -> [f64; 4] {
        let s = &self.settings;
        let g = &self.geom[j];
        let fnrm = g.normal.dot(f);
        let mut v = [f64::INFINITY; 4];
        if s.unilateral {
            v[0] = fnrm;
        }
        if s.friction {
            v[1] = s.friction_coefficient * fnrm - g.t1.dot(f).hypot(g.t2.dot(f));
        }
        if s.center_of_pressure && !g.poly.is_empty() {
            let k = g.poly.len();
            let mut worst = f64::INFINITY;
            for i in 0..k {
                let (p, w) = (g.poly[i], g.poly[(i + 1) % k]);
                let e = [w[0] - p[0], w[1] - p[1]];
                let len = e[0].hypot(e[1]).max(1e-12);
                let val = (e[0] * m.dot(&g.t1)
                    + e[1] * m.dot(&g.t2)
                    + (e[1] * p[0] - e[0] * p[1]) * fnrm)
                    / len
                    + s.support_margin * fnrm;
                worst = worst.min(val);
            }
            v[2] = worst;
        }
        if s.free_moment {
            v[3] = s.free_moment_coefficient * fnrm - g.normal.dot(m).abs();
        }
        v
    }

    /// T v into `out` (r): `L⁻¹ D v` (Cholesky) or `Λ^{-1/2} Uᵀ D v` with small eigenvalues
    /// floored (`pinv = false`, the reduced cost) or dropped (`pinv = true`, the recovery).
    fn apply_t(&self, v: &[f64], out: &mut [f64], pinv: bool) {
        let r = 6 + self.m;
        for i in 0..r {
            out[i] = v[i] * self.d[i];
        }
        if self.chol_ok {
            solve_lower(&self.g, r, out);
        } else {
            let lmax = (0..r).fold(0.0f64, |a, k| a.max(self.eig_s[k].abs()));
            let mut y = [0.0f64; 64];
            let tmp = &mut y[..r.min(64)];
            // r ≤ 64 is checked in `solve`.
            for k in 0..r {
                let mut s = 0.0;
                for i in 0..r {
                    s += self.eig_u[(i, k)] * out[i];
                }
                let l = self.eig_s[k];
                tmp[k] = if lmax > 0.0 && l > EIG_TOL * lmax {
                    s / l.sqrt()
                } else if pinv || lmax <= 0.0 {
                    0.0
                } else {
                    s / (EIG_TOL * lmax).sqrt()
                };
            }
            out[..r].copy_from_slice(tmp);
        }
    }

    /// `z = D Tcoreᵀ y` (r), so that `z = G⁺ β` for `y = T β` (pinv).
    fn apply_t_transpose(&self, y: &mut [f64], pinv: bool) {
        let r = 6 + self.m;
        if self.chol_ok {
            solve_upper_t(&self.g, r, y);
        } else {
            let lmax = (0..r).fold(0.0f64, |a, k| a.max(self.eig_s[k].abs()));
            let mut z = [0.0f64; 64];
            for k in 0..r {
                let l = self.eig_s[k];
                let w = if lmax > 0.0 && l > EIG_TOL * lmax {
                    y[k] / l.sqrt()
                } else if pinv || lmax <= 0.0 {
                    0.0
                } else {
                    y[k] / (EIG_TOL * lmax).sqrt()
                };
                for i in 0..r {
                    z[i] += self.eig_u[(i, k)] * w;
                }
            }
            y[..r].copy_from_slice(&z[..r]);
        }
        for i in 0..r {
            y[i] *= self.d[i];
        }
    }

    /// Solves one frame into `delta` (6 N_active + nq). The active contacts were set with
    /// [`Self::begin`] / [`Self::add_contact`]. rea's part is allocation-free.
    pub fn solve(&mut self, p: &ConicProblem<'_>, delta: &mut [f64]) -> ConicInfo {
        let r = 6 + self.m;
        assert!(r <= 64, "at most 58 prescribed acceleration rows");
        self.gather_rows(p);
        self.weight_rows(p);
        let degenerate = self.equilibrated_gram();
        let (rcond, rank) = self.factor_gram(degenerate);
        self.reduced_qp(p);
        self.free_step();
        let violated = self.free_step_values(p);
        let (status, iterations, fallback) = self.solve_constrained(p, violated);
        self.recover_step(p, delta);
        let (viol, pviol) = self.left_over_violations(p, delta);
        if status != ConicStatus::Free {
            self.record_activity(p, delta, status);
        }
        ConicInfo {
            status,
            iterations,
            fallback,
            rcond,
            rank_deficient: !self.chol_ok,
            rank,
            violation: viol,
            prescribed_violation: pviol,
        }
    }

    /// `H = [A_q; J]` into `h` and `β₀ = [b; c]` into `beta0` (r = 6 + m rows).
    fn gather_rows(&mut self, p: &ConicProblem<'_>) {
        let (nq, m) = (self.nq, self.m);
        let nr = 6 * self.na;
        for j in 0..nq {
            for i in 0..6 {
                self.h[(i, j)] = p.a[(i, nr + j)];
            }
        }
        for i in 0..6 {
            self.beta0[i] = p.b[i];
        }
        if let Some((jm, c)) = p.prescribed {
            for i in 0..m {
                for j in 0..nq {
                    self.h[(6 + i, j)] = jm[(i, j)];
                }
                self.beta0[6 + i] = c[i];
            }
        }
    }

    /// `HS = H Σ_q` into `hs` (Σ_q diagonal or the full acceleration covariance).
    fn weight_rows(&mut self, p: &ConicProblem<'_>) {
        let nq = self.nq;
        let r = 6 + self.m;
        match p.qdd_covariance {
            None => {
                for j in 0..nq {
                    for i in 0..r {
                        self.hs[(i, j)] = self.h[(i, j)] * p.qdd_variances[j];
                    }
                }
            }
            Some(cq) => {
                for j in 0..nq {
                    for i in 0..r {
                        let mut s = 0.0;
                        for k in 0..nq {
                            s += self.h[(i, k)] * cq[k + nq * j];
                        }
                        self.hs[(i, j)] = s;
                    }
                }
            }
        }
    }

    /// The equilibrated Gram matrix `G~ = D H Σ Hᵀ D` into `g`, `D` into `d`. True when a
    /// diagonal entry is zero or not finite (then `D` is 1 there and no Cholesky is tried).
    fn equilibrated_gram(&mut self) -> bool {
        let nq = self.nq;
        let r = 6 + self.m;
        for i in 0..r {
            for k in 0..=i {
                let mut s = 0.0;
                for j in 0..nq {
                    s += self.hs[(i, j)] * self.h[(k, j)];
                }
                self.g[(i, k)] = s;
                self.g[(k, i)] = s;
            }
        }
        let mut degenerate = false;
        for i in 0..r {
            let gii = self.g[(i, i)];
            self.d[i] = if gii.is_finite() && gii > 0.0 {
                1.0 / gii.sqrt()
            } else {
                degenerate = true;
                1.0
            };
        }
        for i in 0..r {
            for k in 0..r {
                self.g[(i, k)] *= self.d[i] * self.d[k];
            }
        }
        degenerate
    }

    /// Factors `G~`: Cholesky in `g` when well conditioned (`chol_ok`), else a symmetric
    /// eigendecomposition into `eig_u`, `eig_s`. Returns (reciprocal condition, rank).
    fn factor_gram(&mut self, degenerate: bool) -> (f64, usize) {
        let r = 6 + self.m;
        let mut rcond = 0.0;
        let mut rank = r;
        self.chol_ok = false;
        if !degenerate {
            // Keep a copy for the eigen path (the Cholesky overwrites g).
            copy_square(&self.g, &mut self.eig_u, r);
            if let Some(rc) = cholesky(&mut self.g, r) {
                rcond = rc;
                self.chol_ok = rc >= RCOND_MIN;
            }
            if !self.chol_ok {
                copy_square(&self.eig_u, &mut self.g, r);
            }
        }
        if !self.chol_ok {
            let stack = MemStack::new(&mut self.eig_stack);
            let ok = evd::self_adjoint_evd(
                self.g.as_ref().submatrix(0, 0, r, r),
                self.eig_s.as_mut(),
                Some(self.eig_u.as_mut()),
                Par::Seq,
                stack,
                Default::default(),
            )
            .is_ok();
            if !ok {
                for k in 0..r {
                    self.eig_s[k] = 0.0;
                }
            }
            let lmax = (0..r).fold(0.0f64, |a, k| a.max(self.eig_s[k].abs()));
            let lmin = (0..r).fold(f64::INFINITY, |a, k| a.min(self.eig_s[k].abs()));
            rank = (0..r)
                .filter(|&k| lmax > 0.0 && self.eig_s[k] > EIG_TOL * lmax)
                .count();
            rcond = if lmax > 0.0 { lmin / lmax } else { 0.0 };
        }
        (rcond, rank)
    }

    /// The reduced QP's data: `C = T B W_r` (columns) into `c`, the scales `σ_j/σ_min` into
    /// `scale`, `g = σ_min T β₀` into `gv`, `M = I + CᵀC` into `mm` and `rhs = Cᵀ g`.
    fn reduced_qp(&mut self, p: &ConicProblem<'_>) {
        let nr = 6 * self.na;
        let r = 6 + self.m;
        let smin = p.reaction_variances[..nr]
            .iter()
            .fold(f64::INFINITY, |a, v| a.min(v.sqrt()));
        for j in 0..nr {
            let sd = p.reaction_variances[j].sqrt();
            self.scale[j] = sd / smin;
            for i in 0..r {
                self.tmp[i] = if i < 6 { p.a[(i, j)] * sd } else { 0.0 };
            }
            let (tmp, mut out) = (
                std::mem::take(&mut self.tmp),
                std::mem::take(&mut self.tmp2),
            );
            self.apply_t(&tmp, &mut out, false);
            for i in 0..r {
                self.c[(i, j)] = out[i];
            }
            self.tmp = tmp;
            self.tmp2 = out;
        }
        {
            let (b0, mut out) = (
                std::mem::take(&mut self.beta0),
                std::mem::take(&mut self.gv),
            );
            self.apply_t(&b0, &mut out, false);
            for v in out.iter_mut().take(r) {
                *v *= smin;
            }
            self.beta0 = b0;
            self.gv = out;
        }
        for a in 0..nr {
            for b in 0..=a {
                let mut s = if a == b { 1.0 } else { 0.0 };
                for i in 0..r {
                    s += self.c[(i, a)] * self.c[(i, b)];
                }
                self.mm[(a, b)] = s;
                self.mm[(b, a)] = s;
            }
            let mut s = 0.0;
            for i in 0..r {
                s += self.c[(i, a)] * self.gv[i];
            }
            self.rhs[a] = s;
        }
    }

    /// The free step `u = M⁻¹ rhs` into `u` (M ⪰ I, so the Cholesky cannot fail on finite
    /// data; on non-finite data `u = 0`, no reaction change).
    fn free_step(&mut self) {
        let nr = 6 * self.na;
        if nr > 0 {
            copy_square(&self.mm, &mut self.mf, nr);
            self.u[..nr].copy_from_slice(&self.rhs[..nr]);
            if cholesky(&mut self.mf, nr).is_some() {
                solve_lower(&self.mf, nr, &mut self.u);
                solve_upper_t(&self.mf, nr, &mut self.u);
            } else {
                self.u[..nr].iter_mut().for_each(|v| *v = 0.0);
            }
        }
    }

    /// The constraint values of the free step into `reports` (values, violations, nothing
    /// active). True if one is violated by more than the tolerance.
    fn free_step_values(&mut self, p: &ConicProblem<'_>) -> bool {
        let mut violated = false;
        for j in 0..self.na {
            let (f, mo) = self.reaction(p, j);
            let v = self.kind_values(j, &f, &mo);
            let rep = &mut self.reports[j];
            rep.index = self.geom[j].index;
            for k in 0..4 {
                rep.free_violation[k] = if v[k].is_finite() {
                    (-v[k]).max(0.0)
                } else {
                    0.0
                };
                rep.active[k] = false;
                rep.value[k] = v[k];
                if v[k] < -self.settings.violation_tolerance {
                    violated = true;
                }
            }
        }
        violated
    }

    /// Runs the conic solver (dense, then Clarabel) on the reduced QP when the free step
    /// `violated` an inequality (or always, per settings), leaving its solution in `u`.
    /// Returns (status, iterations, whether the dense solver fell back to Clarabel).
    fn solve_constrained(
        &mut self,
        p: &ConicProblem<'_>,
        violated: bool,
    ) -> (ConicStatus, u32, bool) {
        let nr = 6 * self.na;
        let mut status = ConicStatus::Free;
        let mut iterations = 0;
        let mut fallback = false;
        if nr > 0 && self.settings.any_inequality() && (violated || self.settings.always_solve) {
            let dense = match self.settings.solver {
                ConicSolver::Dense => self.solve_dense(p),
                ConicSolver::Clarabel => None,
            };
            fallback = self.settings.solver == ConicSolver::Dense && dense.is_none();
            match dense.or_else(|| self.solve_qp(p)) {
                Some((st, it)) => {
                    status = st;
                    iterations = it;
                }
                None => {
                    status = ConicStatus::Failed;
                }
            }
        }
        (status, iterations, fallback)
    }

    /// `δr = S u` into `delta[..nr]` and `dr`, then the accelerations in closed form into
    /// `delta[nr..]`: `δq̈ = Σ Hᵀ G⁺ β`, `β = β₀ − B δr`, plus one step of iterative
    /// refinement on the residual `β − H δq̈` (brings the equations from ~1e-10 to round-off
    /// when reactions of hundreds of newtons were moved).
    fn recover_step(&mut self, p: &ConicProblem<'_>, delta: &mut [f64]) {
        let nq = self.nq;
        let nr = 6 * self.na;
        let r = 6 + self.m;
        for j in 0..nr {
            self.dr[j] = self.scale[j] * self.u[j];
            delta[j] = self.dr[j];
        }
        for i in 0..r {
            let mut s = self.beta0[i];
            if i < 6 {
                for j in 0..nr {
                    s -= p.a[(i, j)] * self.dr[j];
                }
            }
            self.beta[i] = s;
        }
        delta[nr..nr + nq].iter_mut().for_each(|v| *v = 0.0);
        for pass in 0..2 {
            if pass == 1 {
                for i in 0..r {
                    let mut s = 0.0;
                    for j in 0..nq {
                        s += self.h[(i, j)] * delta[nr + j];
                    }
                    self.beta[i] -= s;
                }
            }
            let (beta, mut y) = (
                std::mem::take(&mut self.beta),
                std::mem::take(&mut self.tmp),
            );
            self.apply_t(&beta, &mut y, true);
            self.apply_t_transpose(&mut y, true);
            for j in 0..nq {
                let mut s = 0.0;
                for i in 0..r {
                    s += self.hs[(i, j)] * y[i];
                }
                delta[nr + j] += s;
            }
            self.beta = beta;
            self.tmp = y;
        }
    }

    /// Largest violations left at `delta` of the whole-body equations and of the prescribed
    /// accelerations.
    fn left_over_violations(&self, p: &ConicProblem<'_>, delta: &[f64]) -> (f64, f64) {
        let nq = self.nq;
        let nr = 6 * self.na;
        let mut viol = 0.0f64;
        for i in 0..6 {
            let mut s = -p.b[i];
            for j in 0..nr + nq {
                s += p.a[(i, j)] * delta[j];
            }
            viol = viol.max(s.abs());
        }
        let mut pviol = 0.0f64;
        for i in 0..self.m {
            let mut s = -self.beta0[6 + i];
            for j in 0..nq {
                s += self.h[(6 + i, j)] * delta[nr + j];
            }
            pviol = pviol.max(s.abs());
        }
        (viol, pviol)
    }

    /// The constraint values and activity at the returned step into `reports` (after a
    /// solver ran: `status` is not free).
    fn record_activity(&mut self, p: &ConicProblem<'_>, delta: &[f64], status: ConicStatus) {
        for j in 0..self.na {
            let (f, mo) = self.final_reaction(p, j, delta);
            let v = self.kind_values(j, &f, &mo);
            let tol = 1e-6 * (1.0 + f.norm());
            let rep = &mut self.reports[j];
            for k in 0..4 {
                rep.value[k] = v[k];
                rep.active[k] = status != ConicStatus::Failed && v[k] <= tol;
            }
        }
    }

    /// (F, M) of active contact `j` at the current `u`.
    fn reaction(&self, p: &ConicProblem<'_>, j: usize) -> (Vec3, Vec3) {
        let x = |i: usize| p.x_star[6 * j + i] + self.scale[6 * j + i] * self.u[6 * j + i];
        (Vec3::new(x(0), x(1), x(2)), Vec3::new(x(3), x(4), x(5)))
    }

    fn final_reaction(&self, p: &ConicProblem<'_>, j: usize, delta: &[f64]) -> (Vec3, Vec3) {
        let x = |i: usize| p.x_star[6 * j + i] + delta[6 * j + i];
        (Vec3::new(x(0), x(1), x(2)), Vec3::new(x(3), x(4), x(5)))
    }
}
