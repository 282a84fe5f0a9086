//! A small dense primal–dual interior-point solver for the reduced QP of the conic frame step:
//!
//! ```text
//!     min ½ uᵀ P u + qᵀ u    s.t.   s = h − G u ∈ K,   K = ℝ₊ˡ × Q³ × … × Q³
//! ```
//!
//! (`Q³` the 3-D second-order cone `s₀ ≥ ‖(s₁, s₂)‖`). It is the algorithm of CVXOPT's
//! `coneqp` (Vandenberghe 2010, "The CVXOPT linear and quadratic cone program solvers",
//! sec. 5–7 and 9): Nesterov–Todd scaling `W` with `λ = W z = W⁻¹ s`, Mehrotra's
//! predictor–corrector with centring `σ = (1 − α_aff)³`, the KKT system reduced to the normal
//! equations `(P + G̃ᵀG̃) Δu = …`, `G̃ = W⁻¹ G`, and CVXOPT's starting point (the least-squares
//! point with `W = I`, shifted into the cone).
//!
//! Why not Clarabel for every frame: for 12 unknowns and ~20 cone rows Clarabel's generic
//! sparse machinery (equilibration, sparse LDLᵀ, allocation in `solve`) costs ~190 µs per frame;
//! this dense solver exploits that each constraint row touches only its own contact's six
//! unknowns (so `G̃ᵀG̃` is block diagonal), allocates nothing per call and runs a frame in a few
//! microseconds. Clarabel stays the fallback when this solver does not converge, and the tests
//! compare both with Clarabel on the unreduced problem.
//!
//! **Warm start.** The previous frame's solution (same contacts and row layout) is the
//! starting `u`, with `s = h − G u` and the previous `z` shifted into the interior of `K`
//! (a frame later the active set rarely changes). Cold and warm iteration counts are
//! reported by the benchmarks.

// Dense kernels on small matrices index rows and columns explicitly.
#![allow(clippy::needless_range_loop)]

/// How a solve ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum IpmStatus {
    /// Residuals and gap within the tolerance.
    Solved,
    /// Iteration limit or a stall with residuals and gap within 1e3 times the tolerance.
    AlmostSolved,
    /// No usable solution (non-finite data, a failed factorisation, no convergence).
    Failed,
}

/// NT scaling of one second-order cone: `W = η [w₀, w₁ᵀ; w₁, I + w₁w₁ᵀ/(1 + w₀)]`,
/// `w₀² − ‖w₁‖² = 1`.
#[derive(Clone, Copy, Debug, Default)]
struct SocScaling {
    eta: f64,
    w: [f64; 3],
}

impl SocScaling {
    const IDENTITY: SocScaling = SocScaling {
        eta: 1.0,
        w: [1.0, 0.0, 0.0],
    };

    /// `W v`.
    #[inline]
    fn apply(&self, v: &[f64]) -> [f64; 3] {
        let [w0, w1, w2] = self.w;
        let d = w1 * v[1] + w2 * v[2];
        let c = v[0] + d / (1.0 + w0);
        [
            self.eta * (w0 * v[0] + d),
            self.eta * (v[1] + c * w1),
            self.eta * (v[2] + c * w2),
        ]
    }

    /// `W⁻¹ v = (1/η) [w₀, −w₁ᵀ; −w₁, I + w₁w₁ᵀ/(1 + w₀)] v`.
    #[inline]
    fn apply_inverse(&self, v: &[f64]) -> [f64; 3] {
        let [w0, w1, w2] = self.w;
        let d = w1 * v[1] + w2 * v[2];
        let c = -v[0] + d / (1.0 + w0);
        let e = 1.0 / self.eta;
        [
            e * (w0 * v[0] - d),
            e * (v[1] + c * w1),
            e * (v[2] + c * w2),
        ]
    }

    /// The NT scaling of interior points `s`, `z` (Vandenberghe 2010, sec. 4.3), or `None`
    /// if either is not strictly inside the cone.
    fn nesterov_todd(s: &[f64], z: &[f64]) -> Option<SocScaling> {
        let ns = j_norm(s)?;
        let nz = j_norm(z)?;
        let sb = [s[0] / ns, s[1] / ns, s[2] / ns];
        let zb = [z[0] / nz, z[1] / nz, z[2] / nz];
        let gamma = ((1.0 + sb[0] * zb[0] + sb[1] * zb[1] + sb[2] * zb[2]) / 2.0).sqrt();
        let w = [
            (sb[0] + zb[0]) / (2.0 * gamma),
            (sb[1] - zb[1]) / (2.0 * gamma),
            (sb[2] - zb[2]) / (2.0 * gamma),
        ];
        let eta = (ns / nz).sqrt();
        (eta.is_finite() && w.iter().all(|v| v.is_finite())).then_some(SocScaling { eta, w })
    }
}

/// `√(a² + b²)` (no overflow guard: the data are forces in newtons, far from 1e154; `hypot`'s
/// guard costs ~20 ns per call).
#[inline]
fn norm2(a: f64, b: f64) -> f64 {
    (a * a + b * b).sqrt()
}

/// `√(v₀² − ‖v₁‖²)` for `v` strictly inside the cone, else `None`.
#[inline]
fn j_norm(v: &[f64]) -> Option<f64> {
    let r = norm2(v[1], v[2]);
    let d = (v[0] - r) * (v[0] + r);
    (v[0] > r && d > 0.0 && d.is_finite()).then(|| d.sqrt())
}

/// Largest `α ≥ 0` with `v + α d` in the 3-D cone (`f64::INFINITY` if unbounded), for `v`
/// strictly inside: the first positive root of `(v₀+αd₀)² − ‖v₁+αd₁‖² = 0`.
fn soc_step(v: &[f64], d: &[f64]) -> f64 {
    let a = d[0] * d[0] - d[1] * d[1] - d[2] * d[2];
    let b = 2.0 * (v[0] * d[0] - v[1] * d[1] - v[2] * d[2]);
    let r = norm2(v[1], v[2]);
    let c = (v[0] - r) * (v[0] + r);
    // The apex line: with d inside the cone the ray never leaves it.
    if d[0] >= norm2(d[1], d[2]) {
        return f64::INFINITY;
    }
    if a.abs() < 1e-300 {
        return if b < 0.0 {
            (-c / b).min(apex_bound(v, d))
        } else {
            apex_bound(v, d)
        };
    }
    // The cone lies in v₀ ≥ 0: a ray through (or, in round-off, next to) the apex leaves it
    // where v₀ + α d₀ = 0 even when the quadratic has no real root.
    let apex = apex_bound(v, d);
    let disc = b * b - 4.0 * a * c;
    if disc < 0.0 {
        return apex;
    }
    let qq = -0.5 * (b + b.signum() * disc.sqrt());
    let (r1, r2) = (qq / a, if qq != 0.0 { c / qq } else { f64::INFINITY });
    let mut best = apex;
    for r in [r1, r2] {
        if r > 0.0 && r < best {
            best = r;
        }
    }
    best
}

/// `−v₀/d₀` if `d₀ < 0` (where the ray leaves the half-space `v₀ ≥ 0`), else infinity.
#[inline]
fn apex_bound(v: &[f64], d: &[f64]) -> f64 {
    if d[0] < 0.0 {
        -v[0] / d[0]
    } else {
        f64::INFINITY
    }
}

/// Problem data, iterates and workspace, sized once for at most `n_max` unknowns and
/// `m_max` cone rows; nothing is allocated by [`DenseIpm::solve`].
#[derive(Debug)]
pub(super) struct DenseIpm {
    /// Unknowns `n` (a multiple of 6: six per contact) of the current problem.
    n: usize,
    /// Nonnegative rows `l` (first) and 3-D cones `k` (after them).
    l: usize,
    k: usize,
    /// P (n x n, column-major, both triangles).
    pub p: Vec<f64>,
    /// q (n).
    pub q: Vec<f64>,
    /// G by rows (m), each row's six coefficients on its contact's unknowns `6 b .. 6 b + 6`.
    pub g: Vec<[f64; 6]>,
    /// Contact (block) of each row (m).
    pub block: Vec<usize>,
    /// h (m).
    pub h: Vec<f64>,
    x: Vec<f64>,
    s: Vec<f64>,
    z: Vec<f64>,
    lambda: Vec<f64>,
    /// NT scaling: `√(s/z)` per nonnegative row, one [`SocScaling`] per cone.
    wl: Vec<f64>,
    soc: Vec<SocScaling>,
    /// `G̃ = W⁻¹ G` by rows.
    gt: Vec<[f64; 6]>,
    /// Cholesky factor of `P + G̃ᵀG̃` (lower, column-major) and its diagonal's reciprocals.
    kkt: Vec<f64>,
    kinv: Vec<f64>,
    rx: Vec<f64>,
    rz: Vec<f64>,
    dx: Vec<f64>,
    dz: Vec<f64>,
    ds: Vec<f64>,
    dsa: Vec<f64>,
    dza: Vec<f64>,
    t: Vec<f64>,
    t2: Vec<f64>,
    /// Right-hand sides and refinement buffers of the Newton system.
    bx: Vec<f64>,
    bz: Vec<f64>,
    ex: Vec<f64>,
    ez: Vec<f64>,
    et: Vec<f64>,
    cx: Vec<f64>,
    cz: Vec<f64>,
    cs: Vec<f64>,
    /// Warm start: the last solution and its shape `(n, l, k)`.
    prev_x: Vec<f64>,
    prev_z: Vec<f64>,
    prev_shape: Option<(usize, usize, usize)>,
}

/// Centrality margin of a warm start: `s` and `z` are shifted so that their smallest cone
/// "eigenvalue" is at least this fraction of their largest entry (rea's choice; 1e-3 keeps
/// the start close to the previous solution yet far enough from the boundary for full
/// Newton steps).
const WARM_MARGIN: f64 = 1e-3;

/// Relative gap below which the corrector direction is refined (rea's choice: above it the
/// normal equations are accurate to far better than the progress of one iteration).
const REFINE_BELOW: f64 = 1e-6;

impl DenseIpm {
    /// Workspace for at most `n_max` unknowns and `m_max` rows.
    pub fn new(n_max: usize, m_max: usize) -> Self {
        let v = |k: usize| vec![0.0; k];
        Self {
            n: 0,
            l: 0,
            k: 0,
            p: v(n_max * n_max),
            q: v(n_max),
            g: vec![[0.0; 6]; m_max],
            block: vec![0; m_max],
            h: v(m_max),
            x: v(n_max),
            s: v(m_max),
            z: v(m_max),
            lambda: v(m_max),
            wl: v(m_max),
            soc: vec![SocScaling::IDENTITY; m_max / 3 + 1],
            gt: vec![[0.0; 6]; m_max],
            kkt: v(n_max * n_max),
            kinv: v(n_max),
            rx: v(n_max),
            rz: v(m_max),
            dx: v(n_max),
            dz: v(m_max),
            ds: v(m_max),
            dsa: v(m_max),
            dza: v(m_max),
            t: v(m_max),
            t2: v(m_max),
            bx: v(n_max),
            bz: v(m_max),
            ex: v(n_max),
            ez: v(m_max),
            et: v(m_max),
            cx: v(n_max),
            cz: v(m_max),
            cs: v(m_max),
            prev_x: v(n_max),
            prev_z: v(m_max),
            prev_shape: None,
        }
    }

    /// Sets the shape of the next problem: `n` unknowns, `l` nonnegative rows then `k` cones
    /// (rows `l + 3c .. l + 3c + 3`). The caller then fills `p`, `q`, `g`, `block`, `h`.
    pub fn set_shape(&mut self, n: usize, l: usize, k: usize) {
        assert!(n * n <= self.p.len() && l + 3 * k <= self.h.len());
        self.n = n;
        self.l = l;
        self.k = k;
    }

    /// Forgets the warm start (the next solve starts cold).
    pub fn forget(&mut self) {
        self.prev_shape = None;
    }

    fn m(&self) -> usize {
        self.l + 3 * self.k
    }

    /// The solution of the last solve (n).
    pub fn solution(&self) -> &[f64] {
        &self.x[..self.n]
    }

    /// Solves the problem set with [`Self::set_shape`] to relative tolerance `tol` in at most
    /// `max_iter` iterations. Returns the status and the iterations taken.
    pub fn solve(&mut self, tol: f64, max_iter: u32, warm: bool) -> (IpmStatus, u32) {
        let (n, m) = (self.n, self.m());
        let finite = self.p[..n * n].iter().all(|v| v.is_finite())
            && self.q[..n].iter().all(|v| v.is_finite())
            && self.h[..m].iter().all(|v| v.is_finite())
            && self.g[..m].iter().flatten().all(|v| v.is_finite());
        if !finite {
            return (IpmStatus::Failed, 0);
        }
        let shape = (n, self.l, self.k);
        let started = if warm && self.prev_shape == Some(shape) {
            self.warm_start()
        } else {
            false
        };
        if !started && !self.cold_start() {
            return (IpmStatus::Failed, 0);
        }
        let deg = (self.l + self.k).max(1) as f64;
        let mut best = IpmStatus::Failed;
        let mut taken = 0;
        for it in 0..=max_iter {
            taken = it;
            // Residuals r_x = P x + q + Gᵀ z, r_z = G x + s − h.
            let (pobj, dscale, pscale) = self.residuals();
            let pres = self.rz[..m].iter().fold(0.0f64, |a, v| a.max(v.abs())) / pscale;
            let dres = self.rx[..n].iter().fold(0.0f64, |a, v| a.max(v.abs())) / dscale;
            let gap: f64 = (0..m).map(|i| self.s[i] * self.z[i]).sum();
            let rgap = gap / pobj.abs().max(1.0);
            if pres <= tol && dres <= tol && rgap <= tol {
                self.remember();
                return (IpmStatus::Solved, it);
            }
            best = if pres <= 1e3 * tol && dres <= 1e3 * tol && rgap <= 1e3 * tol {
                IpmStatus::AlmostSolved
            } else {
                IpmStatus::Failed
            };
            if it == max_iter {
                break;
            }
            let mu = gap / deg;
            if !self.scaling() || !self.factor() {
                break;
            }
            // Predictor (affine scaling): d_s = −λ∘λ, i.e. λ◊d_s = −λ.
            for i in 0..m {
                self.t[i] = -self.lambda[i];
            }
            // The affine direction only sets σ and the second-order term: no refinement.
            self.newton(false);
            let alpha_aff = self.max_step().min(1.0);
            let sigma = (1.0 - alpha_aff).powi(3);
            // Corrector: d_s = −λ∘λ − (W⁻¹Δs_a)∘(WΔz_a) + σμe; the scaled affine directions
            // are kept in dsa and dza.
            self.scaled_affine();
            self.corrector_t(sigma * mu);
            // Refinement only pays near the solution, where W is ill-conditioned.
            self.newton(rgap < REFINE_BELOW);
            let alpha = (0.99 * self.max_step()).min(1.0);
            if alpha.is_nan() || alpha <= 1e-12 {
                break;
            }
            for i in 0..n {
                self.x[i] += alpha * self.dx[i];
            }
            for i in 0..m {
                self.s[i] += alpha * self.ds[i];
                self.z[i] += alpha * self.dz[i];
            }
        }
        if best == IpmStatus::AlmostSolved {
            self.remember();
        } else {
            self.prev_shape = None;
        }
        (best, taken)
    }

    fn remember(&mut self) {
        let (n, m) = (self.n, self.m());
        self.prev_x[..n].copy_from_slice(&self.x[..n]);
        self.prev_z[..m].copy_from_slice(&self.z[..m]);
        self.prev_shape = Some((n, self.l, self.k));
    }

    /// Residuals `r_x = P x + q + Gᵀ z` (in `rx`, with `Gᵀz` in `ex`) and
    /// `r_z = G x + s − h` (in `rz`). Returns the objective `½ xᵀ P x + qᵀ x` and the scales
    /// of the two residuals: the largest term of each, `max(1, ‖Px‖, ‖q‖, ‖Gᵀz‖)` and
    /// `max(1, ‖Gx‖, ‖s‖, ‖h‖)` (∞-norms; Clarabel normalises its residuals the same way).
    fn residuals(&mut self) -> (f64, f64, f64) {
        let (n, m) = (self.n, self.m());
        let mut obj = 0.0;
        let mut dscale = 1.0f64;
        for i in 0..n {
            let row = &self.p[n * i..n * i + n]; // P is symmetric: column i = row i.
            let px: f64 = row.iter().zip(&self.x[..n]).map(|(a, b)| a * b).sum();
            obj += self.x[i] * (0.5 * px + self.q[i]);
            self.rx[i] = px + self.q[i];
            self.ex[i] = 0.0;
            dscale = dscale.max(px.abs()).max(self.q[i].abs());
        }
        let mut pscale = 1.0f64;
        for i in 0..m {
            let b = 6 * self.block[i];
            let g = &self.g[i];
            let x = &self.x[b..b + 6];
            let gx: f64 = g.iter().zip(x).map(|(a, b)| a * b).sum();
            self.rz[i] = gx + self.s[i] - self.h[i];
            pscale = pscale
                .max(gx.abs())
                .max(self.s[i].abs())
                .max(self.h[i].abs());
            let z = self.z[i];
            for (r, gc) in self.ex[b..b + 6].iter_mut().zip(g) {
                *r += gc * z;
            }
        }
        for i in 0..n {
            self.rx[i] += self.ex[i];
            dscale = dscale.max(self.ex[i].abs());
        }
        (obj, dscale, pscale)
    }

    /// Shifts `v` (the first `m` rows, per cone) into the interior: by `(1 + α) e` if
    /// `α = min{α : v + α e ∈ K} ≥ 0` (CVXOPT's rule) or, with `margin > 0`, so that every
    /// cone's smallest eigenvalue is at least `margin` times `v`'s largest entry.
    fn shift_into_cone(&self, v: &mut [f64], margin: f64) {
        let (l, k) = (self.l, self.k);
        let mut alpha = f64::NEG_INFINITY;
        for i in 0..l {
            alpha = alpha.max(-v[i]);
        }
        for c in 0..k {
            let r = l + 3 * c;
            alpha = alpha.max(norm2(v[r + 1], v[r + 2]) - v[r]);
        }
        if margin > 0.0 {
            let scale = v[..l + 3 * k].iter().fold(1.0f64, |a, x| a.max(x.abs()));
            let shift = alpha + margin * scale;
            if shift > 0.0 {
                add_identity(v, l, k, shift);
            }
        } else if alpha >= 0.0 {
            add_identity(v, l, k, 1.0 + alpha);
        }
    }

    /// CVXOPT's starting point: `x` minimising `½xᵀPx + qᵀx + ½‖Gx − h‖²`, `s = h − Gx`,
    /// `z = Gx − h`, each shifted into the cone.
    fn cold_start(&mut self) -> bool {
        let (n, m) = (self.n, self.m());
        for i in 0..self.l {
            self.wl[i] = 1.0;
        }
        for c in 0..self.k {
            self.soc[c] = SocScaling::IDENTITY;
        }
        if !self.factor() {
            return false;
        }
        // Δx = (P + GᵀG)⁻¹ (−q + Gᵀh).
        for i in 0..n {
            self.dx[i] = -self.q[i];
        }
        for i in 0..m {
            let b = 6 * self.block[i];
            for c in 0..6 {
                self.dx[b + c] += self.g[i][c] * self.h[i];
            }
        }
        self.solve_kkt();
        self.x[..n].copy_from_slice(&self.dx[..n]);
        self.slack_at_x();
        for i in 0..m {
            self.z[i] = -self.s[i];
        }
        self.shift_iterates(0.0);
        true
    }

    /// `s = h − G x` at the current `x`.
    fn slack_at_x(&mut self) {
        for i in 0..self.m() {
            let b = 6 * self.block[i];
            let gx: f64 = (0..6).map(|c| self.g[i][c] * self.x[b + c]).sum();
            self.s[i] = self.h[i] - gx;
        }
    }

    /// [`Self::shift_into_cone`] on `s` and on `z`.
    fn shift_iterates(&mut self, margin: f64) {
        let mut s = std::mem::take(&mut self.s);
        let mut z = std::mem::take(&mut self.z);
        self.shift_into_cone(&mut s, margin);
        self.shift_into_cone(&mut z, margin);
        self.s = s;
        self.z = z;
    }

    /// The previous solution as the start, `s` and `z` pushed into the interior.
    fn warm_start(&mut self) -> bool {
        let (n, m) = (self.n, self.m());
        self.x[..n].copy_from_slice(&self.prev_x[..n]);
        self.slack_at_x();
        self.z[..m].copy_from_slice(&self.prev_z[..m]);
        self.shift_iterates(WARM_MARGIN);
        true
    }

    /// NT scaling and `λ = W z` at the current `s`, `z`; false if they left the cone.
    fn scaling(&mut self) -> bool {
        let l = self.l;
        for i in 0..l {
            let (s, z) = (self.s[i], self.z[i]);
            if !(s > 0.0 && z > 0.0) {
                return false;
            }
            self.wl[i] = (s / z).sqrt();
            self.lambda[i] = (s * z).sqrt();
        }
        for c in 0..self.k {
            let r = l + 3 * c;
            let Some(w) = SocScaling::nesterov_todd(&self.s[r..r + 3], &self.z[r..r + 3]) else {
                return false;
            };
            self.soc[c] = w;
            let lam = w.apply(&self.z[r..r + 3]);
            self.lambda[r..r + 3].copy_from_slice(&lam);
        }
        true
    }

    /// `G̃ = W⁻¹ G` and the Cholesky factor of `P + G̃ᵀG̃` (block diagonal update).
    fn factor(&mut self) -> bool {
        let (n, l) = (self.n, self.l);
        for i in 0..l {
            let w = self.wl[i];
            for c in 0..6 {
                self.gt[i][c] = self.g[i][c] / w;
            }
        }
        for cone in 0..self.k {
            let r = l + 3 * cone;
            for c in 0..6 {
                let col = [self.g[r][c], self.g[r + 1][c], self.g[r + 2][c]];
                let o = self.soc[cone].apply_inverse(&col);
                for k in 0..3 {
                    self.gt[r + k][c] = o[k];
                }
            }
        }
        self.kkt[..n * n].copy_from_slice(&self.p[..n * n]);
        for i in 0..self.m() {
            let b = 6 * self.block[i];
            let g = &self.gt[i];
            for cj in 0..6 {
                for ci in cj..6 {
                    self.kkt[(b + ci) + n * (b + cj)] += g[ci] * g[cj];
                }
            }
        }
        // In-place lower Cholesky (column-major).
        for j in 0..n {
            let mut d = self.kkt[j + n * j];
            for k in 0..j {
                d -= self.kkt[j + n * k] * self.kkt[j + n * k];
            }
            if !(d > 0.0 && d.is_finite()) {
                return false;
            }
            let d = d.sqrt();
            self.kkt[j + n * j] = d;
            self.kinv[j] = 1.0 / d;
            for i in j + 1..n {
                let mut v = self.kkt[i + n * j];
                for k in 0..j {
                    v -= self.kkt[i + n * k] * self.kkt[j + n * k];
                }
                self.kkt[i + n * j] = v / d;
            }
        }
        true
    }

    /// `dx ← (P + G̃ᵀG̃)⁻¹ dx` with the factor (`kkt` lower, column-major, and the
    /// reciprocals of its diagonal in `kinv`).
    fn solve_kkt(&mut self) {
        let n = self.n;
        let l = &self.kkt[..n * n];
        let kinv = &self.kinv[..n];
        let x = &mut self.dx[..n];
        // L y = b, column-oriented: once y_j is known, subtract it from the rows below.
        for j in 0..n {
            let yj = x[j] * kinv[j];
            x[j] = yj;
            let col = &l[n * j..n * j + n];
            for i in j + 1..n {
                x[i] -= col[i] * yj;
            }
        }
        // Lᵀ x = y, row i of Lᵀ is column i of L.
        for i in (0..n).rev() {
            let col = &l[n * i..n * i + n];
            let mut v = x[i];
            for k in i + 1..n {
                v -= col[k] * x[k];
            }
            x[i] = v * kinv[i];
        }
    }

    /// `W⁻¹ v` into `out` (rows `0..m`).
    fn apply_w_inverse(&self, v: &[f64], out: &mut [f64]) {
        let l = self.l;
        for i in 0..l {
            out[i] = v[i] / self.wl[i];
        }
        for c in 0..self.k {
            let r = l + 3 * c;
            out[r..r + 3].copy_from_slice(&self.soc[c].apply_inverse(&v[r..r + 3]));
        }
    }

    /// `W v` into `out`.
    fn apply_w(&self, v: &[f64], out: &mut [f64]) {
        let l = self.l;
        for i in 0..l {
            out[i] = v[i] * self.wl[i];
        }
        for c in 0..self.k {
            let r = l + 3 * c;
            out[r..r + 3].copy_from_slice(&self.soc[c].apply(&v[r..r + 3]));
        }
    }

    /// One solve of the linearised KKT system for the right-hand sides in `bx` (n), `bz` (m)
    /// and `t = λ◊d_s` (m):
    ///
    /// ```text
    ///     P Δx + Gᵀ Δz = b_x,   G Δx + Δs = b_z,   W Δz + W⁻¹ Δs = t
    /// ```
    ///
    /// by `(P + G̃ᵀG̃) Δx = b_x + G̃ᵀ(W⁻¹b_z − t)`, `WΔz = G̃Δx − (W⁻¹b_z − t)`,
    /// `Δs = W(t − WΔz)`. Writes `dx`, `dz`, `ds`.
    fn newton_once(&mut self) {
        let (n, m) = (self.n, self.m());
        let mut t2 = std::mem::take(&mut self.t2);
        self.apply_w_inverse(&self.bz, &mut t2);
        for i in 0..m {
            t2[i] -= self.t[i];
        }
        self.dx[..n].copy_from_slice(&self.bx[..n]);
        for i in 0..m {
            let b = 6 * self.block[i];
            for c in 0..6 {
                self.dx[b + c] += self.gt[i][c] * t2[i];
            }
        }
        self.solve_kkt();
        // t2 ← WΔz = G̃Δx − t2.
        for i in 0..m {
            let b = 6 * self.block[i];
            let g: f64 = (0..6).map(|c| self.gt[i][c] * self.dx[b + c]).sum();
            t2[i] = g - t2[i];
        }
        let mut dz = std::mem::take(&mut self.dz);
        self.apply_w_inverse(&t2, &mut dz);
        self.dz = dz;
        for i in 0..m {
            t2[i] = self.t[i] - t2[i];
        }
        let mut ds = std::mem::take(&mut self.ds);
        self.apply_w(&t2, &mut ds);
        self.ds = ds;
        self.t2 = t2;
    }

    /// The Newton direction for `b_x = −r_x`, `b_z = −r_z` and `t` (in `self.t`), with (if
    /// `refine`) one step of iterative refinement on the unreduced linear equations (the normal equations
    /// lose accuracy as `W` becomes ill-conditioned near the solution; CVXOPT refines the
    /// same way). Writes `dx`, `dz`, `ds`.
    fn newton(&mut self, refine: bool) {
        let (n, m) = (self.n, self.m());
        for i in 0..n {
            self.bx[i] = -self.rx[i];
        }
        for i in 0..m {
            self.bz[i] = -self.rz[i];
        }
        self.newton_once();
        if !refine {
            return;
        }
        // Residuals of the three equations at (Δx, Δz, Δs).
        for i in 0..n {
            let mut r = self.bx[i];
            for j in 0..n {
                r -= self.p[i + n * j] * self.dx[j];
            }
            self.ex[i] = r;
        }
        let mut wz = std::mem::take(&mut self.t2);
        let mut wis = std::mem::take(&mut self.dsa);
        self.apply_w(&self.dz, &mut wz);
        self.apply_w_inverse(&self.ds, &mut wis);
        for i in 0..m {
            let b = 6 * self.block[i];
            let gx: f64 = (0..6).map(|c| self.g[i][c] * self.dx[b + c]).sum();
            for c in 0..6 {
                self.ex[b + c] -= self.g[i][c] * self.dz[i];
            }
            self.ez[i] = self.bz[i] - gx - self.ds[i];
            self.et[i] = self.t[i] - wz[i] - wis[i];
        }
        self.t2 = wz;
        self.dsa = wis;
        // Correction for the residuals, added to the direction.
        self.cx[..n].copy_from_slice(&self.dx[..n]);
        self.cz[..m].copy_from_slice(&self.dz[..m]);
        self.cs[..m].copy_from_slice(&self.ds[..m]);
        std::mem::swap(&mut self.bx, &mut self.ex);
        std::mem::swap(&mut self.bz, &mut self.ez);
        std::mem::swap(&mut self.t, &mut self.et);
        self.newton_once();
        std::mem::swap(&mut self.bx, &mut self.ex);
        std::mem::swap(&mut self.bz, &mut self.ez);
        std::mem::swap(&mut self.t, &mut self.et);
        for i in 0..n {
            self.dx[i] += self.cx[i];
        }
        for i in 0..m {
            self.dz[i] += self.cz[i];
            self.ds[i] += self.cs[i];
        }
    }

    /// After the affine direction: the scaled directions `dza = WΔz_a`, `dsa = W⁻¹Δs_a`.
    fn scaled_affine(&mut self) {
        let mut dza = std::mem::take(&mut self.dza);
        let mut dsa = std::mem::take(&mut self.dsa);
        self.apply_w(&self.dz, &mut dza);
        self.apply_w_inverse(&self.ds, &mut dsa);
        self.dza = dza;
        self.dsa = dsa;
    }

    /// `t = λ◊(−λ∘λ − dsa∘dza + σμ e)`.
    fn corrector_t(&mut self, sigma_mu: f64) {
        let l = self.l;
        for i in 0..l {
            let v = -self.lambda[i] * self.lambda[i] - self.dsa[i] * self.dza[i] + sigma_mu;
            self.t[i] = v / self.lambda[i];
        }
        for c in 0..self.k {
            let r = l + 3 * c;
            let lam = [self.lambda[r], self.lambda[r + 1], self.lambda[r + 2]];
            let ll = jordan(&lam, &lam);
            let sz = jordan(&self.dsa[r..r + 3], &self.dza[r..r + 3]);
            let v = [-ll[0] - sz[0] + sigma_mu, -ll[1] - sz[1], -ll[2] - sz[2]];
            let x = jordan_divide(&lam, &v);
            self.t[r..r + 3].copy_from_slice(&x);
        }
    }

    /// Largest step in [0, ∞) keeping `s + αΔs` and `z + αΔz` in the cone.
    fn max_step(&self) -> f64 {
        let l = self.l;
        let mut a = f64::INFINITY;
        for i in 0..l {
            if self.ds[i] < 0.0 {
                a = a.min(-self.s[i] / self.ds[i]);
            }
            if self.dz[i] < 0.0 {
                a = a.min(-self.z[i] / self.dz[i]);
            }
        }
        for c in 0..self.k {
            let r = l + 3 * c;
            a = a.min(soc_step(&self.s[r..r + 3], &self.ds[r..r + 3]));
            a = a.min(soc_step(&self.z[r..r + 3], &self.dz[r..r + 3]));
        }
        a
    }
}

/// `v += shift e` on every cone (`e` = 1 on nonnegative rows, (1, 0, 0) on a 3-D cone).
fn add_identity(v: &mut [f64], l: usize, k: usize, shift: f64) {
    for x in v.iter_mut().take(l) {
        *x += shift;
    }
    for c in 0..k {
        v[l + 3 * c] += shift;
    }
}

/// Jordan product of the 3-D cone: `(a·b, a₀b₁ + b₀a₁)`.
#[inline]
fn jordan(a: &[f64], b: &[f64]) -> [f64; 3] {
    [
        a[0] * b[0] + a[1] * b[1] + a[2] * b[2],
        a[0] * b[1] + b[0] * a[1],
        a[0] * b[2] + b[0] * a[2],
    ]
}

/// The `x` with `λ∘x = v`: `x₀ = (λ₀v₀ − λ₁ᵀv₁)/(λ₀² − ‖λ₁‖²)`, `x₁ = (v₁ − x₀λ₁)/λ₀`.
#[inline]
fn jordan_divide(lam: &[f64; 3], v: &[f64; 3]) -> [f64; 3] {
    let r = norm2(lam[1], lam[2]);
    let det = (lam[0] - r) * (lam[0] + r);
    let x0 = (lam[0] * v[0] - lam[1] * v[1] - lam[2] * v[2]) / det;
    [
        x0,
        (v[1] - x0 * lam[1]) / lam[0],
        (v[2] - x0 * lam[2]) / lam[0],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    #[test]
    fn nt_scaling_maps_z_and_s_to_the_same_lambda() {
        let s = [2.0, 0.5, -1.2];
        let z = [1.5, -0.7, 0.3];
        let w = SocScaling::nesterov_todd(&s, &z).expect("interior");
        let a = w.apply(&z);
        let b = w.apply_inverse(&s);
        for i in 0..3 {
            assert!((a[i] - b[i]).abs() < 1e-13, "{a:?} {b:?}");
        }
        let v = [0.3, -2.0, 0.9];
        let back = w.apply(&w.apply_inverse(&v));
        for i in 0..3 {
            assert!((back[i] - v[i]).abs() < 1e-13);
        }
        let x = jordan_divide(&a, &v);
        let y = jordan(&a, &x);
        for i in 0..3 {
            assert!((y[i] - v[i]).abs() < 1e-12, "{y:?} {v:?}");
        }
    }

    #[test]
    fn step_to_the_cone_boundary() {
        let v = [1.0, 0.0, 0.0];
        // Towards (0, 1, 0): boundary where 1 − α = α → α = 0.5.
        let a = soc_step(&v, &[-1.0, 1.0, 0.0]);
        assert!((a - 0.5).abs() < 1e-14, "{a}");
        assert_eq!(soc_step(&v, &[1.0, 0.5, 0.0]), f64::INFINITY);
        // Through the apex: v + α(−1, 0, 0) leaves at α = 1 (the quadratic has a double
        // root there, which round-off can turn into none: the v₀ ≥ 0 bound catches it).
        let a = soc_step(&v, &[-1.0, 0.0, 0.0]);
        assert!((a - 1.0).abs() < 1e-14, "{a}");
        let a = soc_step(&[300.0, 1e-16, 3e-16], &[-560.0, -2e-16, 1e-16]);
        assert!((a - 300.0 / 560.0).abs() < 1e-12, "{a}");
    }

    /// Random problems with one contact block, checked against the KKT conditions written
    /// out here: stationarity, primal and dual feasibility, complementarity.
    #[test]
    fn random_problems_meet_the_kkt_conditions() {
        let mut rng = Rng::new(5);
        for trial in 0..50 {
            let (n, l, k) = (12, 9, 2);
            let m = l + 3 * k;
            let mut ipm = DenseIpm::new(n, m);
            ipm.set_shape(n, l, k);
            // P = 2 (I + CᵀC).
            let c: Vec<f64> = (0..6 * n).map(|_| rng.normal()).collect();
            for i in 0..n {
                for j in 0..n {
                    let mut v = if i == j { 2.0 } else { 0.0 };
                    for r in 0..6 {
                        v += 2.0 * c[r * n + i] * c[r * n + j];
                    }
                    ipm.p[i + n * j] = v;
                }
                ipm.q[i] = 10.0 * rng.normal();
            }
            for i in 0..m {
                // Cones: rows l.. in blocks of 3, each cone within one contact.
                let b = if i < l { i % 2 } else { (i - l) / 3 };
                ipm.block[i] = b;
                for cc in 0..6 {
                    ipm.g[i][cc] = rng.normal();
                }
                ipm.h[i] = if i < l || (i - l) % 3 == 0 { 3.0 } else { 0.5 };
            }
            let (st, it) = ipm.solve(1e-10, 100, trial % 2 == 1);
            assert_eq!(st, IpmStatus::Solved, "trial {trial} after {it} iterations");
            let x = ipm.solution().to_vec();
            // s = h − Gx in K, z in K, Px + q + Gᵀz = 0, sᵀz ≈ 0.
            let mut grad: Vec<f64> = (0..n)
                .map(|i| ipm.q[i] + (0..n).map(|j| ipm.p[i + n * j] * x[j]).sum::<f64>())
                .collect();
            let mut s = vec![0.0; m];
            for i in 0..m {
                let b = 6 * ipm.block[i];
                s[i] = ipm.h[i] - (0..6).map(|cc| ipm.g[i][cc] * x[b + cc]).sum::<f64>();
                for cc in 0..6 {
                    grad[b + cc] += ipm.g[i][cc] * ipm.z[i];
                }
            }
            let scale = ipm.q.iter().fold(1.0f64, |a, v| a.max(v.abs()));
            assert!(grad.iter().all(|g| g.abs() < 1e-8 * scale), "{grad:?}");
            for i in 0..l {
                assert!(s[i] > -1e-9 && ipm.z[i] > -1e-12);
                assert!((s[i] * ipm.z[i]).abs() < 1e-8 * scale);
            }
            for cc in 0..k {
                let r = l + 3 * cc;
                assert!(s[r] + 1e-9 >= s[r + 1].hypot(s[r + 2]));
                assert!(ipm.z[r] + 1e-12 >= ipm.z[r + 1].hypot(ipm.z[r + 2]));
                let sz: f64 = (0..3).map(|j| s[r + j] * ipm.z[r + j]).sum();
                assert!(sz.abs() < 1e-8 * scale);
            }
        }
    }
}
