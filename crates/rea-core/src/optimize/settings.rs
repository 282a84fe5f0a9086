//! [`OptimizeSettings`]: the one flat settings struct of all methods.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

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

/// Settings of [`minimize`](super::minimize) and [`minimize_least_squares`](super::minimize_least_squares). One flat struct for all methods;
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
    /// Use [`Method::LevenbergMarquardt`] with [`minimize_least_squares`](super::minimize_least_squares) when residuals are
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
    /// Levenberg-Marquardt: initial damping `τ` (dimensionless), relative to each variable's
    /// `diag(JᵀJ)` (the step solves `(JᵀJ + τ diag(JᵀJ)) h = -Jᵀr` at first). Default 1e-3
    /// (Madsen, Nielsen & Tingleff 2004, "Methods for non-linear least squares problems",
    /// section 3.2: 1e-6 for a good start, up to 1; their `τ max diag(JᵀJ)` is the same
    /// relative damping for their unscaled `D = I`).
    pub lm_initial_damping: f64,
    /// Levenberg-Marquardt: the smallest factor by which the damping shrinks after an
    /// accepted step, Nielsen's (1999) update `λ ← λ max(this, 1 − (2ρ − 1)³)`. Default
    /// 1/3 (Nielsen); smaller lets a good model (ρ ≈ 1, e.g. an exact Jacobian) reach the
    /// Gauss-Newton step in fewer iterations. In (0, 1].
    pub lm_damping_decrease: f64,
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
            lm_damping_decrease: 1.0 / 3.0,
        }
    }
}

pub(crate) fn setting(name: &str, msg: impl Into<String>) -> Error {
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
        let f = self.lm_damping_decrease;
        if !(f > 0.0 && f <= 1.0) {
            return Err(setting(
                "lm_damping_decrease",
                format!("must be in (0, 1], got {f}"),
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
