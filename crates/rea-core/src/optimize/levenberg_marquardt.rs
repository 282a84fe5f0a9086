//! Levenberg-Marquardt for least-squares problems.
//!
//! Plain (geodesic-free) LM as in Madsen, Nielsen & Tingleff (2004), "Methods for non-linear
//! least squares problems", algorithm 3.16, with Marquardt's scaling:
//!
//! - Cost `F(x) = Σ r_i(x)²`, gradient `2 Jᵀr`.
//! - Jacobian from the problem when it provides one ([`LeastSquaresProblem::jacobian`],
//!   one evaluation), otherwise by forward differences, `h_j = sqrt(eps) max(|x_j|, step_j)` (backward where the
//!   forward point leaves the box), the `n` perturbed points evaluated as one batch (parallel
//!   with [`super::ParallelLeastSquares`]). A column with a non-finite entry is tried once more
//!   with the opposite sign; if still non-finite it is set to zero, freezing that variable
//!   for the iteration.
//! - Step: `(JᵀJ + λ D) h = -Jᵀr`, `D = diag(JᵀJ)` (floored at `1e-12 max diag`), solved by
//!   Cholesky (faer `llt`), falling back to an SVD pseudo-inverse when Cholesky fails.
//! - Gain ratio `ρ = (F(x) - F(x+h)) / (F(x) - ‖r + J h‖²)`; Nielsen's (1999) update: accept
//!   if `ρ > 0` and `λ ← λ max(d, 1 - (2ρ - 1)³)` (`d` =
//!   [`OptimizeSettings::lm_damping_decrease`], Nielsen's 1/3 by default), `ν ← 2`; else
//!   `λ ← ν λ`, `ν ← 2ν`.
//!   `λ0 = τ` = [`OptimizeSettings::lm_initial_damping`], relative to `D` (Madsen et al.'s
//!   `τ max diag(JᵀJ)` is for `D = I`; with Marquardt's `D` it is the same relative damping
//!   on every scale of the problem).
//! - Bounds by projection: variables at a bound whose descent direction points out of the box
//!   are held fixed for the iteration (their rows/columns removed), the step of the others is
//!   projected into the box, and the predicted reduction uses the projected step.
//! - Stops (converged) when the projected, scaled gradient `‖2 Jᵀr ∘ step‖∞ <= g_tol`, when
//!   the scaled step `‖h / step‖∞ <= x_tol`, when an accepted step reduces the cost by at most
//!   `f_tol F`, or when `F = 0`. `Stalled` when `λ` exceeds `1e16` without an
//!   acceptable step, or the start point has non-finite residuals (nothing to linearise).
//! - One iteration = one Jacobian; non-finite trial residuals are rejected steps.

use std::ops::ControlFlow;

use faer::linalg::solvers::Solve;
use faer::{Mat, MatRef, Side};

use super::{LeastSquaresProblem, Observer, Setup, Status, Tracker};

fn all_finite(r: &[f64]) -> bool {
    r.iter().all(|v| v.is_finite())
}

/// Raw sum of squares, NaN if any residual is non-finite.
fn sum_sq(r: &[f64]) -> f64 {
    if all_finite(r) {
        r.iter().map(|v| v * v).sum()
    } else {
        f64::NAN
    }
}

/// Solves `a x = b` (symmetric `a`, `nf × nf`): Cholesky, else SVD pseudo-inverse.
fn solve_spd(a: &Mat<f64>, b: &[f64]) -> Option<Vec<f64>> {
    let nf = b.len();
    let rhs = Mat::from_fn(nf, 1, |i, _| b[i]);
    let x = match a.llt(Side::Lower) {
        Ok(llt) => llt.solve(&rhs),
        Err(_) => {
            let svd = a.svd().ok()?;
            svd.pseudoinverse() * &rhs
        }
    };
    let out: Vec<f64> = (0..nf).map(|i| x[(i, 0)]).collect();
    all_finite(&out).then_some(out)
}

/// Runs Levenberg-Marquardt; returns the status and the number of iterations.
pub(crate) fn run<P: LeastSquaresProblem + ?Sized, O: Observer + ?Sized>(
    problem: &mut P,
    setup: &Setup<'_>,
    tracker: &mut Tracker<'_, O>,
) -> (Status, usize) {
    let settings = setup.settings;
    let mut it = Iterate::start(problem, setup, tracker);
    if !it.f.is_finite() {
        let _ = tracker.report(0, 0.0);
        return (Status::Stalled, 0);
    }
    let mut iteration = 0usize;

    loop {
        if it.f == 0.0 {
            let _ = tracker.report(iteration, it.last_step);
            return (Status::Converged, iteration);
        }
        if settings.max_iterations.is_some_and(|mi| iteration >= mi) {
            let _ = tracker.report(iteration, it.last_step);
            return (Status::MaxIterations, iteration);
        }
        if !it.linearise(problem, setup, tracker) {
            let _ = tracker.report(iteration, it.last_step);
            return (Status::MaxEvaluations, iteration);
        }
        iteration += 1;

        let (a, g) = normal_equations(&it.jac, &it.r, setup.n);
        let free = free_variables(setup, &it.x, &g);
        let gnorm = free
            .iter()
            .map(|&j| (2.0 * g[j] * setup.scale[j]).abs())
            .fold(0.0, f64::max);
        if let ControlFlow::Break(()) = tracker.report(iteration, it.last_step) {
            return (Status::Cancelled, iteration);
        }
        if gnorm <= settings.g_tol {
            return (Status::Converged, iteration);
        }
        if let Some(status) = it.search_damping(problem, setup, tracker, (&a, &g, &free), iteration)
        {
            return (status, iteration);
        }
    }
}

/// The current point, its residuals and Jacobian, the trial buffers and the damping state of
/// one run (allocated once).
struct Iterate {
    x: Vec<f64>,
    /// Residuals at `x` (m).
    r: Vec<f64>,
    /// Raw sum of squares at `x`.
    f: f64,
    /// Jacobian at `x`, column-major: `jac[j * m + i] = dr_i/dx_j`.
    jac: Vec<f64>,
    fd: Differences,
    x_new: Vec<f64>,
    r_new: Vec<f64>,
    /// Work for the predicted decrease (m).
    jh: Vec<f64>,
    /// Damping λ relative to `diag(JᵀJ)` (NaN until the first Jacobian sets `τ`).
    lambda: f64,
    /// Damping growth factor ν.
    nu: f64,
    /// Scaled length of the last trial step (reported as progress).
    last_step: f64,
}

/// How one trial step ended.
enum Trial {
    /// Accepted: the iterate moved.
    Accepted,
    /// Rejected (not positive definite, non-finite or no decrease): raise the damping.
    Rejected,
    /// The run ends.
    Done(Status),
}

impl Iterate {
    /// The buffers and the residuals at `setup.x0` (one recorded evaluation).
    fn start<P, O>(problem: &mut P, setup: &Setup<'_>, tracker: &mut Tracker<'_, O>) -> Self
    where
        P: LeastSquaresProblem + ?Sized,
        O: Observer + ?Sized,
    {
        let n = setup.n;
        let m = problem.n_residuals();
        let x = setup.x0.clone();
        let mut r = vec![0.0; m];
        problem.residuals(&x, &mut r);
        let f = sum_sq(&r);
        tracker.record(&x, f);
        Self {
            x,
            r,
            f,
            jac: vec![0.0; m * n],
            fd: Differences::new(n, m),
            x_new: vec![0.0; n],
            r_new: vec![0.0; m],
            jh: vec![0.0; m],
            lambda: f64::NAN,
            nu: 2.0,
            last_step: 0.0,
        }
    }

    /// The Jacobian at `x`: from the problem when it provides a finite one (one counted
    /// evaluation), else by forward differences (one batch of `n` points). `false` when the
    /// budget cannot pay for it.
    fn linearise<P, O>(
        &mut self,
        problem: &mut P,
        setup: &Setup<'_>,
        tracker: &mut Tracker<'_, O>,
    ) -> bool
    where
        P: LeastSquaresProblem + ?Sized,
        O: Observer + ?Sized,
    {
        let provided = tracker.remaining() > 0
            && problem.jacobian(&self.x, &mut self.jac)
            && all_finite(&self.jac);
        if provided {
            tracker.count();
        } else if tracker.remaining() < setup.n {
            return false;
        }
        if !provided {
            self.fd
                .jacobian(problem, setup, tracker, &self.x, &self.r, &mut self.jac);
        }
        true
    }

    /// The inner loop of one iteration: raises the damping (`λ ← ν λ`, `ν ← 2ν`) until a
    /// trial step is accepted (`None`) or the run ends (`Some(status)`: converged on the
    /// step or the cost change, out of evaluations, or stalled when `λ` passes
    /// `1e16`).
    fn search_damping<P, O>(
        &mut self,
        problem: &mut P,
        setup: &Setup<'_>,
        tracker: &mut Tracker<'_, O>,
        (a, g, free): (&[f64], &[f64], &[usize]),
        iteration: usize,
    ) -> Option<Status>
    where
        P: LeastSquaresProblem + ?Sized,
        O: Observer + ?Sized,
    {
        let n = setup.n;
        let max_diag = (0..n).map(|j| a[j * n + j]).fold(0.0, f64::max);
        if self.lambda.is_nan() {
            // Relative to `D = diag(JᵀJ)` (Marquardt's scaling), so dimensionless: Madsen's
            // `τ max diag(JᵀJ)` belongs to `D = I`, and with `D = diag` it made the damping
            // grow with the problem's scale (a longer REA horizon: max diag x6e4 from 0.5 to
            // 3 s, i.e. 4e-3 relative damping where 1e-6 was asked, and Gauss-Newton steps
            // reached only after several shortened ones).
            self.lambda = setup.settings.lm_initial_damping;
        }
        let floor = (1e-12 * max_diag).max(f64::MIN_POSITIVE);
        loop {
            match self.try_step(problem, setup, tracker, (a, g, free), floor, iteration) {
                Trial::Accepted => return None,
                Trial::Done(status) => return Some(status),
                Trial::Rejected => {}
            }
            self.lambda *= self.nu;
            self.nu *= 2.0;
            let limit = 1e16;
            if self.lambda.is_nan() || self.lambda > limit || !self.nu.is_finite() {
                return Some(Status::Stalled);
            }
        }
    }

    /// One trial step at the current damping: solve, test the step length, evaluate, and
    /// accept by the gain ratio with Nielsen's damping update (see the module doc).
    fn try_step<P, O>(
        &mut self,
        problem: &mut P,
        setup: &Setup<'_>,
        tracker: &mut Tracker<'_, O>,
        (a, g, free): (&[f64], &[f64], &[usize]),
        floor: f64,
        iteration: usize,
    ) -> Trial
    where
        P: LeastSquaresProblem + ?Sized,
        O: Observer + ?Sized,
    {
        let settings = setup.settings;
        let n = setup.n;
        if !damped_step(
            setup,
            (a, g),
            free,
            self.lambda,
            floor,
            &self.x,
            &mut self.x_new,
        ) {
            return Trial::Rejected;
        }
        let step = (0..n)
            .map(|j| (self.x_new[j] - self.x[j]).abs() / setup.scale[j])
            .fold(0.0, f64::max);
        self.last_step = step;
        if step <= settings.x_tol {
            return Trial::Done(Status::Converged);
        }
        if tracker.remaining() == 0 {
            return Trial::Done(Status::MaxEvaluations);
        }
        problem.residuals(&self.x_new, &mut self.r_new);
        let f_new = sum_sq(&self.r_new);
        tracker.record(&self.x_new, f_new);
        let predicted = predicted_decrease(
            &self.r,
            &self.jac,
            &self.x,
            &self.x_new,
            self.f,
            &mut self.jh,
        );
        let actual = self.f - f_new;
        if !(f_new.is_finite() && actual > 0.0) {
            return Trial::Rejected;
        }
        let rho = if predicted > 0.0 {
            actual / predicted
        } else {
            1.0
        };
        self.lambda *= (1.0 - (2.0 * rho - 1.0).powi(3)).max(settings.lm_damping_decrease);
        self.nu = 2.0;
        let f_old = self.f;
        std::mem::swap(&mut self.x, &mut self.x_new);
        std::mem::swap(&mut self.r, &mut self.r_new);
        self.f = f_new;
        if actual <= settings.f_tol * f_old {
            let _ = tracker.report(iteration, self.last_step);
            return Trial::Done(Status::Converged);
        }
        Trial::Accepted
    }
}

/// Buffers of the finite-difference Jacobian: one point and residual vector per variable
/// and the steps taken.
struct Differences {
    points: Vec<Vec<f64>>,
    outs: Vec<Vec<f64>>,
    steps: Vec<f64>,
}

impl Differences {
    fn new(n: usize, m: usize) -> Self {
        Self {
            points: vec![vec![0.0; n]; n],
            outs: vec![vec![0.0; m]; n],
            steps: vec![0.0; n],
        }
    }

    /// One-sided differences of the residuals `r` at `x` into `jac` (column-major m x n):
    /// steps `sqrt(eps) max(|x_j|, scale_j)` inside the box (the other side, or the wider
    /// one, at a bound), evaluated in one batch; a column whose residuals are not finite is
    /// retried once on the other side, else zero.
    fn jacobian<P, O>(
        &mut self,
        problem: &mut P,
        setup: &Setup<'_>,
        tracker: &mut Tracker<'_, O>,
        x: &[f64],
        r: &[f64],
        jac: &mut [f64],
    ) where
        P: LeastSquaresProblem + ?Sized,
        O: Observer + ?Sized,
    {
        let n = setup.n;
        let m = r.len();
        let sqrt_eps = f64::EPSILON.sqrt();
        let Self {
            points,
            outs,
            steps,
        } = self;
        for j in 0..n {
            let mut h = sqrt_eps * x[j].abs().max(setup.scale[j]);
            if x[j] + h > setup.upper[j] {
                h = -h;
                if x[j] + h < setup.lower[j] {
                    // Box narrower than the step: use the wider side (0 for a fixed variable).
                    let (up, down) = (setup.upper[j] - x[j], x[j] - setup.lower[j]);
                    h = if up >= down { up } else { -down };
                }
            }
            steps[j] = h;
            points[j].copy_from_slice(x);
            points[j][j] = x[j] + h;
        }
        problem.residuals_batch(points, outs);
        for j in 0..n {
            let s = sum_sq(&outs[j]);
            tracker.record(&points[j], s);
        }
        for j in 0..n {
            if steps[j] != 0.0 && !all_finite(&outs[j]) && tracker.remaining() > 0 {
                // Retry the other side once.
                let h = -steps[j];
                if x[j] + h >= setup.lower[j] && x[j] + h <= setup.upper[j] {
                    steps[j] = h;
                    points[j][j] = x[j] + h;
                    problem.residuals(&points[j], &mut outs[j]);
                    let s = sum_sq(&outs[j]);
                    tracker.record(&points[j], s);
                }
            }
            let col = &mut jac[j * m..(j + 1) * m];
            if steps[j] != 0.0 && all_finite(&outs[j]) {
                for i in 0..m {
                    col[i] = (outs[j][i] - r[i]) / steps[j];
                }
            } else {
                col.fill(0.0);
            }
        }
    }
}

/// The normal equations of the Jacobian `jac` (column-major m x n) at residuals `r`:
/// `JᵀJ` (row-major n x n, symmetrised) and `g = Jᵀr`.
fn normal_equations(jac: &[f64], r: &[f64], n: usize) -> (Vec<f64>, Vec<f64>) {
    let m = r.len();
    // JᵀJ and Jᵀr with faer's matrix product (SIMD; the scalar loops took 14 % of a
    // subject01 `full` run with m = 7300 residuals).
    let jm = MatRef::from_column_major_slice(jac, m, n);
    let rm = MatRef::from_column_major_slice(r, m, 1);
    let jtj = jm.transpose() * jm;
    let jtr = jm.transpose() * rm;
    let g: Vec<f64> = (0..n).map(|j| jtr[(j, 0)]).collect();
    let mut a = vec![0.0; n * n];
    for j in 0..n {
        for k in 0..=j {
            let v = 0.5 * (jtj[(j, k)] + jtj[(k, j)]);
            a[j * n + k] = v;
            a[k * n + j] = v;
        }
    }
    (a, g)
}

/// The free variables at `x` with gradient `g`: those not held at a bound by a descent
/// direction pointing outwards.
fn free_variables(setup: &Setup<'_>, x: &[f64], g: &[f64]) -> Vec<usize> {
    (0..setup.n)
        .filter(|&j| {
            let at_lo = x[j] <= setup.lower[j];
            let at_hi = x[j] >= setup.upper[j];
            let held = match (at_lo, at_hi) {
                (true, true) => true,
                (true, false) => g[j] > 0.0,
                (false, true) => g[j] < 0.0,
                (false, false) => false,
            };
            !held
        })
        .collect()
}

/// The damped Gauss-Newton step on the `free` variables, `(JᵀJ + λ diag(max(JᵀJ_jj,
/// floor))) h = −g`, from `x` into `x_new` (clamped to the box; the held variables keep
/// their values). False if the damped matrix is not positive definite.
fn damped_step(
    setup: &Setup<'_>,
    (a, g): (&[f64], &[f64]),
    free: &[usize],
    lambda: f64,
    floor: f64,
    x: &[f64],
    x_new: &mut [f64],
) -> bool {
    let n = setup.n;
    let nf = free.len();
    let mut mat = Mat::from_fn(nf, nf, |p, q| a[free[p] * n + free[q]]);
    for (p, &j) in free.iter().enumerate() {
        mat[(p, p)] += lambda * a[j * n + j].max(floor);
    }
    let rhs: Vec<f64> = free.iter().map(|&j| -g[j]).collect();
    match solve_spd(&mat, &rhs) {
        Some(h) => {
            x_new.copy_from_slice(x);
            for (p, &j) in free.iter().enumerate() {
                x_new[j] = x[j] + h[p];
            }
            setup.clamp(x_new);
            true
        }
        None => false,
    }
}

/// The decrease of the cost `f` the linear model `r + J (x_new − x)` predicts at the
/// projected step (`jh`: work, m).
fn predicted_decrease(
    r: &[f64],
    jac: &[f64],
    x: &[f64],
    x_new: &[f64],
    f: f64,
    jh: &mut [f64],
) -> f64 {
    let m = r.len();
    jh.copy_from_slice(r);
    for j in 0..x.len() {
        let d = x_new[j] - x[j];
        if d != 0.0 {
            for (v, c) in jh.iter_mut().zip(&jac[j * m..(j + 1) * m]) {
                *v += c * d;
            }
        }
    }
    f - jh.iter().map(|v| v * v).sum::<f64>()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solve_falls_back_to_pseudo_inverse_on_singular_matrix() {
        // [[1, 1], [1, 1]] is singular: Cholesky fails, the SVD gives the minimum-norm
        // solution of x0 + x1 = 2, i.e. (1, 1).
        let a = Mat::from_fn(2, 2, |_, _| 1.0);
        assert!(a.llt(Side::Lower).is_err());
        let x = solve_spd(&a, &[2.0, 2.0]).expect("pseudo-inverse solution");
        assert!(
            (x[0] - 1.0).abs() < 1e-12 && (x[1] - 1.0).abs() < 1e-12,
            "{x:?}"
        );
        // The regular path.
        let b = Mat::from_fn(2, 2, |i, j| if i == j { 2.0 } else { 0.5 });
        let y = solve_spd(&b, &[2.5, 2.5]).expect("solution");
        assert!(
            (y[0] - 1.0).abs() < 1e-12 && (y[1] - 1.0).abs() < 1e-12,
            "{y:?}"
        );
    }
}
