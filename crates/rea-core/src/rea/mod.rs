//! The Residual Elimination Algorithm (Remy & Thelen 2009, sections 2.3–2.7).
//!
//! - [`frame`]: the per-frame weighted minimum-norm step (eq. 12–17).
//! - [`conic`]: the same step as a convex program keeping the reactions physically possible
//!   (unilateral, friction cone, centre of pressure, free moment) and taking prescribed
//!   Cartesian accelerations (Appendix eq. 22); [`support`]: the support polygons.
//! - [`simulate`]: desired accelerations with PD feedback (eq. 13) and RK4 integration of
//!   `q̈ = q̈* + δq̈` (section 2.6).
//! - [`cost`]: marker (eq. 19) and coordinate (eq. 18) tracking costs integrated over the
//!   trial (eq. 20), with the mocap/force-plate offset of section 2.7.
//! - [`solve`]: the outer optimisation over the initial state and offset, and the result;
//!   its Levenberg–Marquardt Jacobian comes from the tangent-linear sensitivities of one
//!   simulation (`tangent`, [`ReaSettings::jacobian`]) or from finite differences.
//!
//! Inputs are arrays ([`TrialInputs`]); the lab-file pipeline builds them from files.
//!
//! ```
//! use rea_core::builtin::full_body;
//! use rea_core::rea::{OptimizeMode, QuinticHermiteMotion, ReaSettings, solve, solve::no_observer};
//! use rea_core::synth::{SynthSettings, synthesize};
//!
//! let model = full_body(1.75, 72.0).unwrap();
//! // Synthetic truth (made without REA) with 5 mm marker noise; 0.5 s of it.
//! let truth = synthesize(&model, &SynthSettings { noise_sd: 0.005, duration: 0.5, ..Default::default() }).unwrap();
//! let inputs = truth.trial_inputs(0..truth.n_frames());
//! // The measured motion between frames (here the quintic Hermite of q', q̇', q̈').
//! let motion = QuinticHermiteMotion::new(&inputs.time, &inputs.q, &inputs.qd, &inputs.qdd, model.nq());
//! let settings = ReaSettings { optimize: OptimizeMode::Pelvis, ..Default::default() };
//! let res = solve(&model, &inputs, &motion, &settings, &mut no_observer()).unwrap();
//! // Residual-free: the six whole-body equations hold at every frame.
//! let worst = res.residual_after.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
//! assert!(worst < 1e-6);
//! println!("offset {:?} m after {} simulations", res.offset, res.optimizer.evaluations);
//! ```

pub mod conic;
pub mod cost;
pub mod frame;
pub mod motion;
pub mod settings;
pub mod simulate;
pub mod solve;
pub mod support;
mod tangent;

pub use motion::{MeasuredMotion, QuinticHermiteMotion};
pub use settings::{CostKind, JacobianKind, OptimizeMode, ReaSettings, ReactionMode};
pub use simulate::{PlateCalibration, SimOutput, SimWorkspace, Simulator};
pub use solve::{ReaResult, solve};

pub use crate::contact::GroundReaction;
use crate::error::{Error, Result};
use crate::model::Model;

/// Prepared measured inputs of one trial.
#[derive(Clone, Debug)]
pub struct TrialInputs {
    /// (n_frames) strictly increasing times, s.
    pub time: Vec<f64>,
    /// (n_frames x nq, row-major) measured coordinates q', rad or m.
    pub q: Vec<f64>,
    /// (n_frames x nq) measured speeds q̇'.
    pub qd: Vec<f64>,
    /// (n_frames x nq) measured accelerations q̈'.
    pub qdd: Vec<f64>,
    /// Measured reactions, any number (0 = flight throughout).
    pub contacts: Vec<GroundReaction>,
    /// (n_frames x n_markers x 3) measured marker positions in the model's marker order,
    /// m; NaN where missing. Empty if no markers are tracked.
    pub markers: Vec<f64>,
}

impl TrialInputs {
    /// Number of frames.
    pub fn n_frames(&self) -> usize {
        self.time.len()
    }

    /// The first `n` frames (all of them if `n` is larger).
    pub fn head(&self, n: usize) -> TrialInputs {
        let n = n.min(self.n_frames());
        let nq = self.q.len() / self.n_frames().max(1);
        let nm3 = self.markers.len() / self.n_frames().max(1);
        TrialInputs {
            time: self.time[..n].to_vec(),
            q: self.q[..n * nq].to_vec(),
            qd: self.qd[..n * nq].to_vec(),
            qdd: self.qdd[..n * nq].to_vec(),
            contacts: self.contacts.iter().map(|c| c.frames(0..n)).collect(),
            markers: self.markers[..n * nm3].to_vec(),
        }
    }

    /// Checks shapes, finiteness and monotonic time against a model.
    pub fn validate(&self, model: &Model) -> Result<()> {
        self.validate_time()?;
        self.validate_kinematics(model)?;
        self.validate_contacts(model)?;
        self.validate_markers(model)
    }

    /// At least two finite, strictly increasing times.
    fn validate_time(&self) -> Result<()> {
        let n = self.time.len();
        if n < 2 {
            return Err(Error::shape("trial time", "at least 2 frames", n));
        }
        crate::error::check_finite("time", &self.time)?;
        if let Some(k) = (1..n).find(|&k| self.time[k] <= self.time[k - 1]) {
            return Err(Error::invalid(
                format!("time[{k}]"),
                format!("strictly increasing times (> {})", self.time[k - 1]),
                self.time[k],
            ));
        }
        Ok(())
    }

    /// `q`, `qd` and `qdd` are `n_frames x nq` finite values.
    fn validate_kinematics(&self, model: &Model) -> Result<()> {
        let n = self.time.len();
        let nq = model.nq();
        for (what, v) in [("q", &self.q), ("qd", &self.qd), ("qdd", &self.qdd)] {
            if v.len() != n * nq {
                return Err(Error::shape(
                    format!("measured {what}"),
                    format!("{n} frames x {nq} coordinates = {}", n * nq),
                    v.len(),
                ));
            }
            if let Some(i) = v.iter().position(|x| !x.is_finite()) {
                return Err(Error::invalid(
                    format!(
                        "measured {what} at frame {}, coordinate '{}'",
                        i / nq,
                        model.coordinates()[i % nq].name
                    ),
                    "a finite number",
                    v[i],
                ));
            }
        }
        Ok(())
    }

    /// Each contact names a segment of the model, has one value per frame, and finite force,
    /// point and moment wherever it is on.
    fn validate_contacts(&self, model: &Model) -> Result<()> {
        let n = self.time.len();
        for c in &self.contacts {
            if c.segment.0 >= model.n_segments() {
                return Err(Error::model(format!(
                    "contact '{}' names segment #{} of {}",
                    c.name,
                    c.segment.0,
                    model.n_segments()
                )));
            }
            if let Some((what, len)) = c.wrong_length(n) {
                return Err(Error::shape(
                    format!("contact '{}' {what}", c.name),
                    format!("{n} frames"),
                    len,
                ));
            }
            for k in 0..n {
                if c.on[k] {
                    for (what, v) in [
                        ("force", &c.force[k]),
                        ("point", &c.point[k]),
                        ("moment", &c.moment[k]),
                    ] {
                        if !v.iter().all(|x| x.is_finite()) {
                            return Err(Error::invalid(
                                format!(
                                    "contact '{}' {what} at frame {k} (t = {} s)",
                                    c.name, self.time[k]
                                ),
                                "finite values while in contact",
                                format!("{v:?}"),
                            ));
                        }
                    }
                }
            }
        }
        Ok(())
    }

    /// Markers, if given, are `n_frames x n_markers x 3` values, finite or NaN (missing).
    fn validate_markers(&self, model: &Model) -> Result<()> {
        let n = self.time.len();
        if !self.markers.is_empty() && self.markers.len() != n * model.n_markers() * 3 {
            return Err(Error::shape(
                "measured markers",
                format!(
                    "{n} frames x {} markers x 3 = {}",
                    model.n_markers(),
                    n * model.n_markers() * 3
                ),
                self.markers.len(),
            ));
        }
        if self.markers.iter().any(|v| v.is_infinite()) {
            return Err(Error::invalid(
                "measured markers",
                "finite values or NaN (missing)",
                "inf",
            ));
        }
        Ok(())
    }
}
