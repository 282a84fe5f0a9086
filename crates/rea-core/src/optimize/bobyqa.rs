//! BOBYQA (Powell 2009, "The BOBYQA algorithm for bound constrained optimization without
//! derivatives", Cambridge NA Report NA2009/06) through the `bobyqa` crate 0.3.2, a pure-Rust
//! port of PRIMA's BOBYQA (Zhang 2023) that is trajectory-tested bit for bit against PRIMA.
//!
//! What this wrapper adds:
//! - **Scaling.** The crate has one trust-region radius for all variables; the solve runs in
//!   `z_i = (x_i - x0_i) / step_i`, with `rho_begin = 1` (one initial step; smaller if the box
//!   is narrower than two steps in some variable, which the crate requires) and
//!   `rho_end = x_tol`.
//! - **Bounds** are required: without [`OptimizeSettings::bounds`] the box is
//!   `x0 ± 10 * initial_step`. Fixed variables (`lower == upper`) are removed from the solve.
//! - **Non-finite costs** are mapped by [`super::sanitize_cost`] (the crate would also
//!   moderate them to its `FUNCMAX` = 1e30).
//! - **Progress.** The observer is called once per evaluation after the `2n+1` initial
//!   interpolation points (BOBYQA spends one evaluation per iteration), with the current
//!   trust-region radius `delta` (scaled units). Iteration = evaluations beyond the initial
//!   interpolation set.
//! - **Early stop** (cancellation, `max_evaluations` below the crate's minimum `npt + 1`,
//!   `max_iterations`): the crate has no callback to stop, so the wrapper sets the crate's
//!   `f_target` to `-f64::MAX` and, once it wants to stop, answers the next evaluation with
//!   `-inf` without calling the cost. The crate checks `f <= f_target` after every
//!   evaluation and returns at once, so the stop costs no real evaluation; the result is the
//!   best point the wrapper itself recorded. (A genuine cost of `-f64::MAX` would also stop
//!   the run; sanitised costs are clamped to `-1e30`, so it cannot occur.)
//! - Evaluations are sequential: BOBYQA asks for one point at a time, so the batch hook is
//!   not used.

use std::cell::Cell;
use std::ops::ControlFlow;

use ::bobyqa::{Bobyqa, Config, Status as BStatus};

use super::{CostFunction, Observer, OptimizeSettings, Setup, Status, Tracker};
use crate::error::{Error, Result};

/// Half-width of the default box, in initial steps.
pub(crate) const DEFAULT_BOX_STEPS: f64 = 10.0;

/// Why the wrapper stopped the crate early.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Stop {
    None,
    Cancelled,
    MaxEvaluations,
    MaxIterations,
}

/// Runs BOBYQA through the crate; returns the status and the number of iterations.
///
/// # Errors
/// [`Error::Numerical`] when the crate rejects its set-up or its arguments.
pub(crate) fn run<P: CostFunction + ?Sized, O: Observer + ?Sized>(
    problem: &mut P,
    setup: &Setup<'_>,
    tracker: &mut Tracker<'_, O>,
) -> Result<(Status, usize)> {
    let (lower, upper) = solve_box(setup);
    let free: Vec<usize> = (0..setup.n).filter(|&i| upper[i] > lower[i]).collect();
    let nf = free.len();
    let mut x_full = setup.x0.clone();
    if nf == 0 {
        let f = problem.cost(&x_full);
        tracker.record(&x_full, f);
        let _ = tracker.report(0, 0.0);
        return Ok((Status::Converged, 0));
    }
    let (zl, zu) = scaled_bounds(setup, &free, (&lower, &upper));
    let config = crate_config(setup.settings, nf, (&zl, &zu));
    let npt = config.npt;
    let mut solver = Bobyqa::new(nf, config).map_err(|s| Error::Numerical {
        what: "BOBYQA setup".into(),
        msg: s.to_string(),
    })?;

    let mut z = vec![0.0; nf];
    let stop = Cell::new(Stop::None);
    let max_iterations = setup.settings.max_iterations;
    let outcome = solver.minimize_with_radius(
        |zp: &[f64], radius| {
            if stop.get() != Stop::None {
                return f64::NEG_INFINITY;
            }
            if tracker.remaining() == 0 {
                stop.set(Stop::MaxEvaluations);
                return f64::NEG_INFINITY;
            }
            let iteration = tracker.evaluations.saturating_sub(npt - 1);
            if max_iterations.is_some_and(|m| iteration > m) {
                stop.set(Stop::MaxIterations);
                return f64::NEG_INFINITY;
            }
            for (k, &i) in free.iter().enumerate() {
                x_full[i] = (setup.x0[i] + setup.scale[i] * zp[k]).clamp(lower[i], upper[i]);
            }
            let raw = problem.cost(&x_full);
            let f = tracker.record(&x_full, raw);
            if tracker.evaluations >= npt {
                let it = tracker.evaluations - npt;
                if let ControlFlow::Break(()) = tracker.report(it, radius.delta) {
                    stop.set(Stop::Cancelled);
                }
            }
            f
        },
        &mut z,
        &zl,
        &zu,
    );
    let iterations = tracker.evaluations.saturating_sub(npt);
    Ok((status_of(stop.get(), outcome.status)?, iterations))
}

/// The box of the solve: the settings' bounds, else `x0 ± DEFAULT_BOX_STEPS * step`.
fn solve_box(setup: &Setup<'_>) -> (Vec<f64>, Vec<f64>) {
    let n = setup.n;
    if setup.has_bounds {
        (setup.lower.clone(), setup.upper.clone())
    } else {
        (
            (0..n)
                .map(|i| setup.x0[i] - DEFAULT_BOX_STEPS * setup.scale[i])
                .collect(),
            (0..n)
                .map(|i| setup.x0[i] + DEFAULT_BOX_STEPS * setup.scale[i])
                .collect(),
        )
    }
}

/// The bounds of the `free` variables in the scaled variables `z = (x - x0) / step`;
/// infinite bounds stay infinite (the crate clamps them to ±1e30 itself).
fn scaled_bounds(
    setup: &Setup<'_>,
    free: &[usize],
    (lower, upper): (&[f64], &[f64]),
) -> (Vec<f64>, Vec<f64>) {
    let zl: Vec<f64> = free
        .iter()
        .map(|&i| (lower[i] - setup.x0[i]) / setup.scale[i])
        .collect();
    let zu: Vec<f64> = free
        .iter()
        .map(|&i| (upper[i] - setup.x0[i]) / setup.scale[i])
        .collect();
    (zl, zu)
}

/// The crate's configuration for `nf` free variables in the scaled box `(zl, zu)`:
/// `rho_begin` one step (less where the box is narrower than two), `rho_end = x_tol`, the
/// evaluation budget (at least the crate's `npt + 1`), `f_target = -f64::MAX` (the early-stop
/// signal, see the module doc) and the cost tolerances.
fn crate_config(settings: &OptimizeSettings, nf: usize, (zl, zu): (&[f64], &[f64])) -> Config {
    let narrowest = zl
        .iter()
        .zip(zu)
        .map(|(l, u)| u - l)
        .fold(f64::INFINITY, f64::min);
    // The crate requires upper - lower >= 2 rho_begin; keep a sliver of margin.
    let rho_begin = (0.5 * narrowest * (1.0 - 1e-12)).min(1.0);
    let rho_end = settings.x_tol.max(1e-12 * rho_begin).min(rho_begin);

    let mut config = Config::new(nf);
    let npt = config.npt;
    config.rho_begin = rho_begin;
    config.rho_end = rho_end;
    config.max_fun = settings.max_evaluations.max(npt + 1);
    config.f_target = -f64::MAX;
    config.ftol_rel = Some(settings.f_tol);
    config.ftol_abs = Some(settings.f_tol);
    config
}

/// How the run ended: the wrapper's early stop if there was one, else the crate's status.
///
/// # Errors
/// [`Error::Numerical`] when the crate reports invalid arguments or a failed allocation.
fn status_of(stop: Stop, crate_status: BStatus) -> Result<Status> {
    Ok(match stop {
        Stop::Cancelled => Status::Cancelled,
        Stop::MaxEvaluations => Status::MaxEvaluations,
        Stop::MaxIterations => Status::MaxIterations,
        Stop::None => match crate_status {
            BStatus::Converged | BStatus::FtolReached => Status::Converged,
            BStatus::MaxFunReached => Status::MaxEvaluations,
            // f_target = -f64::MAX is reached only through the stop flag above.
            BStatus::TargetReached | BStatus::ModelDegenerate => Status::Stalled,
            BStatus::InvalidArgs | BStatus::AllocationFailed => {
                return Err(Error::Numerical {
                    what: "BOBYQA".into(),
                    msg: crate_status.to_string(),
                });
            }
        },
    })
}
