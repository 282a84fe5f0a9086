//! Derivative-free and least-squares minimisers for the outer optimisation of REA.
//!
//! REA's outer loop searches the initial state (`q0`, `qd0`) and a 3-D offset: 15 to ~60
//! variables, each cost evaluation a whole forward simulation (~1-3 ms) that may diverge and
//! return NaN or infinity. The minimisers here are built for that case:
//!
//! - **Non-finite costs are data, not failures.** NaN, `+inf` and `-inf` costs (and residual
//!   vectors with a non-finite entry) are replaced by [`COST_BARRIER`] (1e30, PRIMA's
//!   `FUNCMAX`), finite costs above it are clamped to it, and the solver goes on. A run that
//!   never saw a finite cost ends with [`Status::Stalled`] and `cost = +inf`.
//! - **Problem and solver are separate** (argmin's design): the cost is a closure or a
//!   [`CostFunction`] / [`LeastSquaresProblem`]; the method and its tolerances are one flat
//!   [`OptimizeSettings`]; how a run ended is a [`Status`], not an error; progress goes to an
//!   [`Observer`], which can also cancel. Nothing here prints.
//! - **The result is always the best point evaluated**, whatever the status.
//! - **Parallel, deterministic evaluation.** Points that a method needs together (the initial
//!   simplex and shrink steps of Nelder-Mead, the finite-difference Jacobian of
//!   Levenberg-Marquardt) go through one batch call ([`CostFunction::cost_batch`],
//!   [`LeastSquaresProblem::residuals_batch`]). The adapters [`ParallelCost`] and
//!   [`ParallelLeastSquares`] evaluate a batch with rayon and the solver then reduces the
//!   results sequentially in index order, so the result is bit-identical for any thread count
//!   (provided the cost itself is deterministic).
//!
//! # Which method
//!
//! | method | needs | evaluations | use when |
//! |---|---|---|---|
//! | [`Method::LevenbergMarquardt`] | residual vector | `n` per Jacobian (parallel) + 1 per trial step | the cost is a sum of squares (REA's is): usually fewest iterations, and each Jacobian parallelises |
//! | [`Method::Bobyqa`] (default) | scalar cost, box bounds | `2n+1` to start, then ~1 per iteration (sequential) | smooth scalar cost, expensive evaluations, one thread |
//! | [`Method::NelderMead`] | scalar cost | `n+1` to start, then 1-2 per iteration, `n` per shrink | rough or noisy costs; robust but slow for `n` above ~10 |
//!
//! Variables are scaled by [`OptimizeSettings::initial_step`] throughout: `x_tol`, the BOBYQA
//! trust-region radius and the reported step sizes are in units of the initial step of each
//! variable, so set per-variable steps when the variables have different units (radians,
//! radians per second, metres).

use std::ops::ControlFlow;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

mod bobyqa;
mod levenberg_marquardt;
mod nelder_mead;

/// The value that replaces a non-finite cost (and the ceiling of finite ones): 1e30, PRIMA's
/// `FUNCMAX` (moderated extreme barrier, `consts.F90`), also used by the `bobyqa` crate.
pub const COST_BARRIER: f64 = 1.0e30;

/// Maps a raw cost to the value the solvers use: NaN and ±inf become [`COST_BARRIER`], finite
/// values are clamped to at most [`COST_BARRIER`] and at least `-COST_BARRIER`.
#[inline]
pub fn sanitize_cost(f: f64) -> f64 {
    if f.is_finite() {
        f.clamp(-COST_BARRIER, COST_BARRIER)
    } else {
        COST_BARRIER
    }
}

/// How a minimisation ended. Not converging is an outcome, not an error.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Status {
    /// The method's convergence test passed (see each method for the test).
    Converged,
    /// [`OptimizeSettings::max_evaluations`] was reached (never exceeded).
    MaxEvaluations,
    /// [`OptimizeSettings::max_iterations`] was reached.
    MaxIterations,
    /// The method could not make progress: no finite cost was ever seen, the damping of
    /// Levenberg-Marquardt grew without an acceptable step, or BOBYQA's interpolation model
    /// degenerated beyond rescue.
    Stalled,
    /// The observer returned `ControlFlow::Break`.
    Cancelled,
}

/// A snapshot of a run, handed to the [`Observer`] and kept in [`OptimizeResult::history`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Progress {
    /// Iterations done so far (see each method for what one iteration is).
    pub iteration: usize,
    /// Cost evaluations done so far (one evaluation = one point, whether or not batched).
    pub evaluations: usize,
    /// Best (sanitised, see [`sanitize_cost`]) cost so far.
    pub best_cost: f64,
    /// Nelder-Mead: simplex size; BOBYQA: trust-region radius; Levenberg-Marquardt: length of
    /// the last step. All as the max-norm in units of [`OptimizeSettings::initial_step`].
    pub step_size_or_radius: f64,
}

/// Receives [`Progress`] once per iteration; returning `ControlFlow::Break(())` cancels the run
/// (it then ends with [`Status::Cancelled`] and the best point so far).
pub trait Observer {
    /// Called once per iteration.
    fn observe(&mut self, progress: &Progress) -> ControlFlow<()>;
}

impl<F: FnMut(&Progress) -> ControlFlow<()>> Observer for F {
    fn observe(&mut self, progress: &Progress) -> ControlFlow<()> {
        self(progress)
    }
}

/// An observer that does nothing and never cancels.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoObserver;

impl Observer for NoObserver {
    fn observe(&mut self, _progress: &Progress) -> ControlFlow<()> {
        ControlFlow::Continue(())
    }
}

/// The minimisation method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Method {
    /// Nelder-Mead simplex (Lagarias et al. 1998), optionally with the adaptive coefficients of
    /// Gao & Han (2012). See [`OptimizeSettings::adaptive`].
    NelderMead,
    /// Powell's BOBYQA (2009) through the `bobyqa` crate (a port of PRIMA).
    Bobyqa,
    /// Levenberg-Marquardt with Marquardt's diagonal scaling and Nielsen's (1999) damping
    /// update; least-squares problems only.
    LevenbergMarquardt,
}

/// The initial step of each variable, which also sets its scale.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum InitialStep {
    /// The same absolute step for every variable (units of the variables).
    Uniform(f64),
    /// One absolute step per variable (length `n`).
    PerVariable(Vec<f64>),
}

/// Settings of [`minimize`] and [`minimize_least_squares`]. One flat struct for all methods;
/// fields a method does not use are ignored by it. TOML example:
///
/// ```toml
/// method = "LevenbergMarquardt"
/// max_evaluations = 5000
/// initial_step = [0.05, 0.05, 0.5, 0.01]
/// bounds = [[-1.0, -1.0, -10.0, -0.1], [1.0, 1.0, 10.0, 0.1]]
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OptimizeSettings {
    /// The method. Default [`Method::Bobyqa`]: for a smooth scalar cost with expensive
    /// evaluations a model-based trust-region method needs the fewest evaluations among
    /// derivative-free solvers (Powell 2009; Rios & Sahinidis 2013, J. Glob. Optim. 56:1247).
    /// Use [`Method::LevenbergMarquardt`] with [`minimize_least_squares`] when residuals are
    /// available.
    pub method: Method,
    /// Largest number of cost evaluations (points), never exceeded. Default 3000: 3-9 s of
    /// simulation at 1-3 ms per evaluation, room for BOBYQA's `2n+1` start plus ~40
    /// iterations per variable at `n = 60`. Nelder-Mead above ~20 variables usually needs more.
    pub max_evaluations: usize,
    /// Largest number of iterations; `None` (default) = no limit besides `max_evaluations`.
    pub max_iterations: Option<usize>,
    /// Cost tolerance (dimensionless), a mixed absolute/relative test
    /// `Δf <= f_tol * (1 + |f|)`. Nelder-Mead: `Δf` is the spread of the simplex values (both
    /// this and `x_tol` must hold, as in MATLAB's `fminsearch`); Levenberg-Marquardt: the
    /// reduction of an accepted step, relative (`Δf <= f_tol * f`); BOBYQA: the improvement over
    /// one trust-region stage (the crate's `ftol_rel` and `ftol_abs`). Default 1e-10: well below
    /// the squared residuals that matter in REA (1e-6 rad² per frame), above round-off.
    pub f_tol: f64,
    /// Step tolerance in units of `initial_step` (dimensionless). Nelder-Mead: simplex size
    /// (max-norm distance of every vertex from the best); BOBYQA: final trust-region radius
    /// `rho_end`; Levenberg-Marquardt: max-norm of the step. Default 1e-6: PRIMA's default
    /// `rho_end / rho_begin` (1e-6 / 1).
    pub x_tol: f64,
    /// Gradient tolerance for Levenberg-Marquardt: stop when the max-norm of the projected
    /// gradient of the cost with respect to the scaled variables (`2 Jᵀr ∘ initial_step`) is at
    /// most `g_tol`. Units of the cost. Default 1e-10 (the noise-free fits reach it; noisy
    /// fits usually stop on `f_tol` first).
    pub g_tol: f64,
    /// Initial step per variable (absolute, units of the variables); also the variable scale
    /// used by `x_tol`, the finite-difference step and BOBYQA's scaling. Default
    /// `Uniform(0.1)`: 0.1 rad ≈ 6° suits joint angles; set per-variable steps for velocities
    /// (~0.5 rad/s) and offsets (~0.01 m).
    pub initial_step: InitialStep,
    /// Box bounds `(lower, upper)`, each of length `n`; ±inf allowed, `lower == upper` fixes a
    /// variable. A start point outside the box is projected into it. Default `None`. BOBYQA
    /// needs bounds: without them it uses `x0 ± 10 * initial_step`.
    pub bounds: Option<(Vec<f64>, Vec<f64>)>,
    /// Nelder-Mead: use the dimension-dependent coefficients of Gao & Han (2012, Comput.
    /// Optim. Appl. 51:259) instead of the standard ones (reflection 1, expansion 2,
    /// contraction 1/2, shrink 1/2; Lagarias et al. 1998). Default `true`: they equal the
    /// standard ones at `n = 2` and converge far more reliably for `n >= 10` (Gao & Han,
    /// tables 3-4).
    pub adaptive: bool,
    /// Nelder-Mead: how many times to rebuild the simplex around the best point once the
    /// convergence test passes (a guard against false convergence of a collapsed simplex;
    /// the run ends when a restart improves the cost by less than `f_tol`). Default 0.
    pub max_restarts: usize,
    /// Levenberg-Marquardt: initial damping `λ0 = τ * max(diag(JᵀJ))`, this field being `τ`
    /// (dimensionless). Default 1e-3 (Madsen, Nielsen & Tingleff 2004, "Methods for
    /// non-linear least squares problems", section 3.2: 1e-6 for a good start, up to 1).
    pub lm_initial_damping: f64,
}

impl Default for OptimizeSettings {
    fn default() -> Self {
        Self {
            method: Method::Bobyqa,
            max_evaluations: 3000,
            max_iterations: None,
            f_tol: 1e-10,
            x_tol: 1e-6,
            g_tol: 1e-10,
            initial_step: InitialStep::Uniform(0.1),
            bounds: None,
            adaptive: true,
            max_restarts: 0,
            lm_initial_damping: 1e-3,
        }
    }
}

fn setting(name: &str, msg: impl Into<String>) -> Error {
    Error::Settings {
        name: name.to_string(),
        msg: msg.into(),
    }
}

impl OptimizeSettings {
    /// Checks the settings that do not depend on the number of variables.
    pub fn validate(&self) -> Result<()> {
        if self.max_evaluations == 0 {
            return Err(setting("max_evaluations", "must be at least 1"));
        }
        if self.max_iterations == Some(0) {
            return Err(setting("max_iterations", "must be at least 1 (or absent)"));
        }
        for (name, v) in [
            ("f_tol", self.f_tol),
            ("x_tol", self.x_tol),
            ("g_tol", self.g_tol),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(setting(
                    name,
                    format!("must be a finite number >= 0, got {v}"),
                ));
            }
        }
        if !(self.lm_initial_damping.is_finite() && self.lm_initial_damping > 0.0) {
            return Err(setting(
                "lm_initial_damping",
                format!(
                    "must be a finite number > 0, got {}",
                    self.lm_initial_damping
                ),
            ));
        }
        let steps: &[f64] = match &self.initial_step {
            InitialStep::Uniform(s) => std::slice::from_ref(s),
            InitialStep::PerVariable(v) => v,
        };
        if let Some((i, s)) = steps
            .iter()
            .enumerate()
            .find(|(_, s)| !(s.is_finite() && **s > 0.0))
        {
            return Err(setting(
                "initial_step",
                format!("every step must be finite and > 0, got {s} at index {i}"),
            ));
        }
        if let Some((lo, hi)) = &self.bounds {
            if lo.len() != hi.len() {
                return Err(Error::shape("bounds (upper vs lower)", lo.len(), hi.len()));
            }
            for (i, (l, h)) in lo.iter().zip(hi).enumerate() {
                if l.is_nan()
                    || h.is_nan()
                    || l > h
                    || *l == f64::INFINITY
                    || *h == f64::NEG_INFINITY
                {
                    return Err(setting(
                        "bounds",
                        format!("need lower <= upper, not NaN, at index {i}: got [{l}, {h}]"),
                    ));
                }
            }
        }
        Ok(())
    }

    /// [`validate`](Self::validate) plus the checks against the number of variables `n`.
    pub fn validate_for(&self, n: usize) -> Result<()> {
        self.validate()?;
        if n == 0 {
            return Err(Error::shape("x0", "at least 1 variable", 0));
        }
        if let InitialStep::PerVariable(v) = &self.initial_step
            && v.len() != n
        {
            return Err(Error::shape("initial_step", n, v.len()));
        }
        if let Some((lo, _)) = &self.bounds
            && lo.len() != n
        {
            return Err(Error::shape("bounds", n, lo.len()));
        }
        Ok(())
    }
}

/// The outcome of a minimisation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OptimizeResult {
    /// Best point evaluated (inside the bounds).
    pub x: Vec<f64>,
    /// Raw cost at `x` (sum of squares for least-squares problems); `+inf` when no
    /// evaluation gave a finite cost.
    pub cost: f64,
    /// How the run ended.
    pub status: Status,
    /// Cost evaluations (points) used.
    pub evaluations: usize,
    /// Iterations done.
    pub iterations: usize,
    /// Every [`Progress`] handed to the observer, in order.
    pub history: Vec<Progress>,
}

// ------------------------------------------------------------------------------------------
// Problems
// ------------------------------------------------------------------------------------------

/// A scalar cost. Implement [`cost_batch`](Self::cost_batch) to evaluate several independent
/// points at once (e.g. in parallel); the default loops over [`cost`](Self::cost).
pub trait CostFunction {
    /// Cost at `x`; may be NaN or infinite (see [`sanitize_cost`]).
    fn cost(&mut self, x: &[f64]) -> f64;

    /// Costs at every point of `xs` into `out` (same length). Must give the same values as
    /// calling [`cost`](Self::cost) on each point.
    fn cost_batch(&mut self, xs: &[Vec<f64>], out: &mut [f64]) {
        for (x, o) in xs.iter().zip(out.iter_mut()) {
            *o = self.cost(x);
        }
    }
}

/// A least-squares problem: cost = sum of squared residuals.
///
/// The methods take `&mut self` (rather than `&self`) so that a sequential problem can own
/// mutable workspaces without interior mutability; [`ParallelLeastSquares`] needs only a
/// `Fn + Sync` closure.
pub trait LeastSquaresProblem {
    /// Number of residuals `m`.
    fn n_residuals(&self) -> usize;

    /// Residuals at `x` into `out` (length `m`); entries may be NaN or infinite.
    fn residuals(&mut self, x: &[f64], out: &mut [f64]);

    /// Residuals at every point of `xs` into `out` (same length, each of length `m`). Must give
    /// the same values as calling [`residuals`](Self::residuals) on each point.
    fn residuals_batch(&mut self, xs: &[Vec<f64>], out: &mut [Vec<f64>]) {
        for (x, o) in xs.iter().zip(out.iter_mut()) {
            self.residuals(x, o);
        }
    }
}

/// A closure as a sequential [`CostFunction`].
pub struct FnCost<F>(pub F);

impl<F: FnMut(&[f64]) -> f64> CostFunction for FnCost<F> {
    fn cost(&mut self, x: &[f64]) -> f64 {
        (self.0)(x)
    }
}

/// A `Fn + Sync` closure as a [`CostFunction`] whose batches are evaluated in parallel with
/// rayon (in the current thread pool).
pub struct ParallelCost<F>(pub F);

impl<F: Fn(&[f64]) -> f64 + Sync> CostFunction for ParallelCost<F> {
    fn cost(&mut self, x: &[f64]) -> f64 {
        (self.0)(x)
    }

    fn cost_batch(&mut self, xs: &[Vec<f64>], out: &mut [f64]) {
        let f = &self.0;
        out.par_iter_mut()
            .zip(xs.par_iter())
            .for_each(|(o, x)| *o = f(x));
    }
}

/// A closure `r(x, out)` as a sequential [`LeastSquaresProblem`].
pub struct FnLeastSquares<F> {
    /// The residual function.
    pub f: F,
    /// Number of residuals.
    pub n_residuals: usize,
}

impl<F: FnMut(&[f64], &mut [f64])> LeastSquaresProblem for FnLeastSquares<F> {
    fn n_residuals(&self) -> usize {
        self.n_residuals
    }
    fn residuals(&mut self, x: &[f64], out: &mut [f64]) {
        (self.f)(x, out)
    }
}

/// A `Fn + Sync` closure `r(x, out)` as a [`LeastSquaresProblem`] whose batches are evaluated
/// in parallel with rayon (in the current thread pool). The solver reduces the results
/// sequentially, so results do not depend on the number of threads.
pub struct ParallelLeastSquares<F> {
    /// The residual function.
    pub f: F,
    /// Number of residuals.
    pub n_residuals: usize,
}

impl<F: Fn(&[f64], &mut [f64]) + Sync> ParallelLeastSquares<F> {
    /// Wraps `f` with `n_residuals` residuals.
    pub fn new(f: F, n_residuals: usize) -> Self {
        Self { f, n_residuals }
    }
}

impl<F: Fn(&[f64], &mut [f64]) + Sync> LeastSquaresProblem for ParallelLeastSquares<F> {
    fn n_residuals(&self) -> usize {
        self.n_residuals
    }
    fn residuals(&mut self, x: &[f64], out: &mut [f64]) {
        (self.f)(x, out)
    }
    fn residuals_batch(&mut self, xs: &[Vec<f64>], out: &mut [Vec<f64>]) {
        let f = &self.f;
        out.par_iter_mut()
            .zip(xs.par_iter())
            .for_each(|(o, x)| f(x, o));
    }
}

/// Sum of squares of the residuals, summed in index order; non-finite → NaN.
fn sum_of_squares(r: &[f64]) -> f64 {
    r.iter().map(|v| v * v).sum()
}

/// A least-squares problem seen as a scalar cost (for Nelder-Mead and BOBYQA); batches go
/// through [`LeastSquaresProblem::residuals_batch`].
struct SumOfSquares<'a, P: ?Sized> {
    problem: &'a mut P,
    buf: Vec<f64>,
    bufs: Vec<Vec<f64>>,
}

impl<P: LeastSquaresProblem + ?Sized> CostFunction for SumOfSquares<'_, P> {
    fn cost(&mut self, x: &[f64]) -> f64 {
        self.problem.residuals(x, &mut self.buf);
        sum_of_squares(&self.buf)
    }

    fn cost_batch(&mut self, xs: &[Vec<f64>], out: &mut [f64]) {
        let m = self.buf.len();
        self.bufs.resize_with(xs.len(), || vec![0.0; m]);
        self.problem.residuals_batch(xs, &mut self.bufs[..xs.len()]);
        for (o, r) in out.iter_mut().zip(&self.bufs) {
            *o = sum_of_squares(r);
        }
    }
}

// ------------------------------------------------------------------------------------------
// Entry points
// ------------------------------------------------------------------------------------------

/// Minimises the scalar cost `f` from `x0` with `settings.method` (Nelder-Mead or BOBYQA;
/// Levenberg-Marquardt needs [`minimize_least_squares`]).
///
/// # Errors
/// [`Error::Settings`] / [`Error::ShapeMismatch`] for invalid settings, [`Error::InvalidValue`]
/// for a non-finite `x0`. Not converging is not an error (see [`OptimizeResult::status`]).
pub fn minimize<F, O>(
    f: F,
    x0: &[f64],
    settings: &OptimizeSettings,
    observer: &mut O,
) -> Result<OptimizeResult>
where
    F: FnMut(&[f64]) -> f64,
    O: Observer + ?Sized,
{
    minimize_problem(&mut FnCost(f), x0, settings, observer)
}

/// [`minimize`] for a [`CostFunction`] (e.g. [`ParallelCost`]).
pub fn minimize_problem<P, O>(
    problem: &mut P,
    x0: &[f64],
    settings: &OptimizeSettings,
    observer: &mut O,
) -> Result<OptimizeResult>
where
    P: CostFunction + ?Sized,
    O: Observer + ?Sized,
{
    let setup = Setup::new(x0, settings)?;
    let mut tracker = Tracker::new(observer, settings.max_evaluations, &setup.x0);
    let (status, iterations) = match settings.method {
        Method::NelderMead => nelder_mead::run(problem, &setup, settings, &mut tracker),
        Method::Bobyqa => bobyqa::run(problem, &setup, settings, &mut tracker)?,
        Method::LevenbergMarquardt => {
            return Err(setting(
                "method",
                "LevenbergMarquardt needs residuals: use minimize_least_squares",
            ));
        }
    };
    Ok(tracker.finish(status, iterations))
}

/// Minimises the sum of squares of `r(x, out)` (`n_residuals` residuals) from `x0`.
/// Levenberg-Marquardt uses the residual vector; Nelder-Mead and BOBYQA the sum of squares.
///
/// # Errors
/// As [`minimize`], plus [`Error::ShapeMismatch`] for `n_residuals == 0`.
pub fn minimize_least_squares<F, O>(
    r: F,
    n_residuals: usize,
    x0: &[f64],
    settings: &OptimizeSettings,
    observer: &mut O,
) -> Result<OptimizeResult>
where
    F: FnMut(&[f64], &mut [f64]),
    O: Observer + ?Sized,
{
    let mut problem = FnLeastSquares { f: r, n_residuals };
    minimize_least_squares_problem(&mut problem, x0, settings, observer)
}

/// [`minimize_least_squares`] for a [`LeastSquaresProblem`] (e.g. [`ParallelLeastSquares`]).
pub fn minimize_least_squares_problem<P, O>(
    problem: &mut P,
    x0: &[f64],
    settings: &OptimizeSettings,
    observer: &mut O,
) -> Result<OptimizeResult>
where
    P: LeastSquaresProblem + ?Sized,
    O: Observer + ?Sized,
{
    let m = problem.n_residuals();
    if m == 0 {
        return Err(Error::shape("n_residuals", "at least 1", 0));
    }
    let setup = Setup::new(x0, settings)?;
    let mut tracker = Tracker::new(observer, settings.max_evaluations, &setup.x0);
    let (status, iterations) = match settings.method {
        Method::LevenbergMarquardt => {
            levenberg_marquardt::run(problem, &setup, settings, &mut tracker)
        }
        Method::NelderMead | Method::Bobyqa => {
            let mut cost = SumOfSquares {
                problem,
                buf: vec![0.0; m],
                bufs: Vec::new(),
            };
            match settings.method {
                Method::NelderMead => nelder_mead::run(&mut cost, &setup, settings, &mut tracker),
                _ => bobyqa::run(&mut cost, &setup, settings, &mut tracker)?,
            }
        }
    };
    Ok(tracker.finish(status, iterations))
}

// ------------------------------------------------------------------------------------------
// Shared machinery
// ------------------------------------------------------------------------------------------

/// Validated inputs: start point (projected into the box), variable scales and bounds
/// (±inf where unbounded).
pub(crate) struct Setup {
    pub n: usize,
    pub x0: Vec<f64>,
    /// Initial step = scale of each variable (> 0).
    pub scale: Vec<f64>,
    pub lower: Vec<f64>,
    pub upper: Vec<f64>,
    pub has_bounds: bool,
}

impl Setup {
    fn new(x0: &[f64], settings: &OptimizeSettings) -> Result<Self> {
        let n = x0.len();
        settings.validate_for(n)?;
        crate::error::check_finite("x0", x0)?;
        let scale = match &settings.initial_step {
            InitialStep::Uniform(s) => vec![*s; n],
            InitialStep::PerVariable(v) => v.clone(),
        };
        let (lower, upper, has_bounds) = match &settings.bounds {
            Some((lo, hi)) => (lo.clone(), hi.clone(), true),
            None => (vec![f64::NEG_INFINITY; n], vec![f64::INFINITY; n], false),
        };
        let x0 = x0
            .iter()
            .zip(lower.iter().zip(&upper))
            .map(|(x, (l, h))| x.clamp(*l, *h))
            .collect();
        Ok(Self {
            n,
            x0,
            scale,
            lower,
            upper,
            has_bounds,
        })
    }

    /// Clamps `x` into the box.
    pub fn clamp(&self, x: &mut [f64]) {
        for ((v, l), h) in x.iter_mut().zip(&self.lower).zip(&self.upper) {
            *v = v.clamp(*l, *h);
        }
    }
}

/// Counts evaluations, keeps the best point, records progress and talks to the observer.
/// Every evaluation of every method goes through [`Tracker::record`], in a fixed order.
pub(crate) struct Tracker<'a, O: ?Sized> {
    observer: &'a mut O,
    pub max_evaluations: usize,
    pub evaluations: usize,
    /// Best sanitised cost so far (COST_BARRIER until something is evaluated).
    pub best_cost: f64,
    /// Raw cost at `best_x` (finite if `found_finite`).
    best_raw: f64,
    pub best_x: Vec<f64>,
    pub found_finite: bool,
    history: Vec<Progress>,
}

impl<'a, O: Observer + ?Sized> Tracker<'a, O> {
    fn new(observer: &'a mut O, max_evaluations: usize, x0: &[f64]) -> Self {
        Self {
            observer,
            max_evaluations,
            evaluations: 0,
            best_cost: f64::INFINITY,
            best_raw: f64::INFINITY,
            best_x: x0.to_vec(),
            found_finite: false,
            history: Vec::new(),
        }
    }

    /// Evaluations still allowed.
    pub fn remaining(&self) -> usize {
        self.max_evaluations.saturating_sub(self.evaluations)
    }

    /// Records one evaluation of `x` with raw cost `f`; returns the sanitised cost.
    pub fn record(&mut self, x: &[f64], f: f64) -> f64 {
        self.evaluations += 1;
        let s = sanitize_cost(f);
        let finite = f.is_finite();
        if s < self.best_cost || (finite && !self.found_finite) {
            self.best_cost = s;
            self.best_raw = f;
            self.best_x.copy_from_slice(x);
        }
        self.found_finite |= finite;
        s
    }

    /// Records progress and asks the observer; `Break` means cancel.
    pub fn report(&mut self, iteration: usize, step: f64) -> ControlFlow<()> {
        let p = Progress {
            iteration,
            evaluations: self.evaluations,
            best_cost: self.best_cost,
            step_size_or_radius: step,
        };
        self.history.push(p);
        self.observer.observe(&p)
    }

    fn finish(self, status: Status, iterations: usize) -> OptimizeResult {
        let status = if !self.found_finite && status == Status::Converged {
            Status::Stalled
        } else {
            status
        };
        OptimizeResult {
            x: self.best_x,
            cost: if self.found_finite {
                self.best_raw
            } else {
                f64::INFINITY
            },
            status,
            evaluations: self.evaluations,
            iterations,
            history: self.history,
        }
    }
}

/// The mixed absolute/relative tolerance test `delta <= tol * (1 + |f|)`.
#[inline]
pub(crate) fn small_change(delta: f64, f: f64, tol: f64) -> bool {
    delta <= tol * (1.0 + f.abs())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sanitize_maps_non_finite_to_barrier() {
        assert_eq!(sanitize_cost(f64::NAN), COST_BARRIER);
        assert_eq!(sanitize_cost(f64::INFINITY), COST_BARRIER);
        assert_eq!(sanitize_cost(f64::NEG_INFINITY), COST_BARRIER);
        assert_eq!(sanitize_cost(1e40), COST_BARRIER);
        assert_eq!(sanitize_cost(-1e40), -COST_BARRIER);
        assert_eq!(sanitize_cost(2.5), 2.5);
    }

    #[test]
    fn default_settings_validate() {
        OptimizeSettings::default()
            .validate()
            .expect("defaults are valid");
    }

    #[test]
    fn invalid_settings_name_the_field() {
        let s = OptimizeSettings {
            x_tol: -1.0,
            ..Default::default()
        };
        match s.validate() {
            Err(Error::Settings { name, .. }) => assert_eq!(name, "x_tol"),
            other => panic!("expected Settings error, got {other:?}"),
        }
        let s = OptimizeSettings {
            initial_step: InitialStep::PerVariable(vec![0.1, 0.0]),
            ..Default::default()
        };
        assert!(matches!(s.validate(), Err(Error::Settings { .. })));
        let s = OptimizeSettings {
            bounds: Some((vec![0.0, 1.0], vec![1.0, 0.5])),
            ..Default::default()
        };
        assert!(matches!(s.validate(), Err(Error::Settings { .. })));
        let s = OptimizeSettings {
            initial_step: InitialStep::PerVariable(vec![0.1, 0.1]),
            ..Default::default()
        };
        assert!(matches!(
            s.validate_for(3),
            Err(Error::ShapeMismatch { .. })
        ));
    }

    #[test]
    fn settings_toml_round_trip() {
        let s = OptimizeSettings {
            method: Method::LevenbergMarquardt,
            initial_step: InitialStep::PerVariable(vec![0.1, 0.5]),
            bounds: Some((vec![-1.0, -2.0], vec![1.0, 2.0])),
            max_iterations: Some(10),
            ..Default::default()
        };
        let text = toml::to_string(&s).expect("serialise");
        let back: OptimizeSettings = toml::from_str(&text).expect("parse");
        assert_eq!(s, back);
        let partial: OptimizeSettings =
            toml::from_str("method = \"NelderMead\"\ninitial_step = 0.2\n").expect("parse");
        assert_eq!(partial.method, Method::NelderMead);
        assert_eq!(partial.initial_step, InitialStep::Uniform(0.2));
        assert_eq!(partial.max_evaluations, 3000);
    }

    #[test]
    fn lm_refused_for_scalar_cost() {
        let s = OptimizeSettings {
            method: Method::LevenbergMarquardt,
            ..Default::default()
        };
        let r = minimize(|x: &[f64]| x[0] * x[0], &[1.0], &s, &mut NoObserver);
        assert!(matches!(r, Err(Error::Settings { .. })));
    }

    #[test]
    fn non_finite_start_is_an_error() {
        let r = minimize(
            |x: &[f64]| x[0] * x[0],
            &[f64::NAN],
            &OptimizeSettings::default(),
            &mut NoObserver,
        );
        assert!(matches!(r, Err(Error::InvalidValue { .. })));
    }
}
