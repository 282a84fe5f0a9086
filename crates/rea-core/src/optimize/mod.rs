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

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

mod bobyqa;
mod levenberg_marquardt;
mod nelder_mead;
mod problem;
mod settings;

use problem::SumOfSquares;
pub use problem::{
    CostFunction, FnCost, FnLeastSquares, LeastSquaresProblem, ParallelCost, ParallelLeastSquares,
};
use settings::setting;
pub use settings::{InitialStep, Method, OptimizeSettings};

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
    /// Progress of a long stage outside the optimisation (the lab pipeline's IK frames, REA
    /// segments): `done` of `total`. Default: ignored.
    fn stage(&mut self, _name: &str, _done: usize, _total: usize) {}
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
    run_method(x0, settings, observer, |setup, tracker| {
        match settings.method {
            Method::NelderMead => Ok(nelder_mead::run(problem, setup, tracker)),
            Method::Bobyqa => bobyqa::run(problem, setup, tracker),
            Method::LevenbergMarquardt => Err(setting(
                "method",
                "LevenbergMarquardt needs residuals: use minimize_least_squares",
            )),
        }
    })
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
// Its argument list is `minimize_problem`'s on purpose (`duplicates` pairs the two
// signatures): the two public entry points differ only in the problem's trait. One generic
// function over both traits would need a third trait with an impl per problem kind (a
// blanket impl for both is not coherent), more code for the reader than the two signatures;
// what they share beyond it is `run_method`.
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
    run_method(x0, settings, observer, |setup, tracker| {
        match settings.method {
            Method::LevenbergMarquardt => Ok(levenberg_marquardt::run(problem, setup, tracker)),
            Method::NelderMead | Method::Bobyqa => {
                let mut cost = SumOfSquares {
                    problem,
                    buf: vec![0.0; m],
                    bufs: Vec::new(),
                };
                match settings.method {
                    Method::NelderMead => Ok(nelder_mead::run(&mut cost, setup, tracker)),
                    _ => bobyqa::run(&mut cost, setup, tracker),
                }
            }
        }
    })
}

/// What every entry point shares: validates `x0` and `settings` ([`Setup::new`]), runs
/// `method` (one method's `run` on the problem) with a [`Tracker`] reporting to `observer`,
/// and makes its outcome.
fn run_method<O: Observer + ?Sized>(
    x0: &[f64],
    settings: &OptimizeSettings,
    observer: &mut O,
    method: impl FnOnce(&Setup<'_>, &mut Tracker<'_, O>) -> Result<(Status, usize)>,
) -> Result<OptimizeResult> {
    let setup = Setup::new(x0, settings)?;
    let mut tracker = Tracker::new(observer, settings.max_evaluations, &setup.x0);
    let (status, iterations) = method(&setup, &mut tracker)?;
    Ok(tracker.finish(status, iterations))
}

// ------------------------------------------------------------------------------------------
// Shared machinery
// ------------------------------------------------------------------------------------------

/// Validated inputs: the settings, start point (projected into the box), variable scales and
/// bounds (±inf where unbounded). What every method's `run` starts from.
pub(crate) struct Setup<'s> {
    /// The settings the rest was derived from (validated for `n` variables).
    pub settings: &'s OptimizeSettings,
    pub n: usize,
    pub x0: Vec<f64>,
    /// Initial step = scale of each variable (> 0).
    pub scale: Vec<f64>,
    pub lower: Vec<f64>,
    pub upper: Vec<f64>,
    pub has_bounds: bool,
}

impl<'s> Setup<'s> {
    fn new(x0: &[f64], settings: &'s OptimizeSettings) -> Result<Self> {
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
            settings,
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

    /// Counts one evaluation that gave no new point (a Jacobian from sensitivities: one
    /// simulation at the current point).
    pub fn count(&mut self) {
        self.evaluations += 1;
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
