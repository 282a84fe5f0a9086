//! The limits of the fidelity checks ([`crate::fidelity`]): part of [`super::ReaSettings`]
//! (`[rea.fidelity]` of the CLI's `--config`), so they live below the checks that use them.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// A check's status, and the verdict (the worst status of the checks).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Verdict {
    Pass,
    Warn,
    Fail,
}

impl Verdict {
    /// `"pass"`, `"warn"` or `"fail"`.
    pub fn name(self) -> &'static str {
        match self {
            Verdict::Pass => "pass",
            Verdict::Warn => "warn",
            Verdict::Fail => "fail",
        }
    }
}

/// Warn and fail limits of a measured check: the status is `fail` above `fail`, `warn`
/// above `warn`, else `pass` (a non-finite value fails). `inf` switches a level off.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Limits {
    pub warn: f64,
    pub fail: f64,
}

impl Limits {
    pub(crate) const fn new(warn: f64, fail: f64) -> Self {
        Self { warn, fail }
    }

    /// The status of `value` and the limit it was compared against (the fail limit when it
    /// fails, else the warn limit).
    pub fn judge(&self, value: f64) -> (Verdict, f64) {
        if !(value <= self.fail) {
            (Verdict::Fail, self.fail)
        } else if value > self.warn {
            (Verdict::Warn, self.warn)
        } else {
            (Verdict::Pass, self.warn)
        }
    }
}

/// What a yes/no check reports when its condition holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Severity {
    /// Reported as `pass` (the check is still listed).
    Ignore,
    Warn,
    Fail,
}

impl Severity {
    pub(crate) fn verdict(self, flagged: bool) -> Verdict {
        match (flagged, self) {
            (false, _) | (true, Severity::Ignore) => Verdict::Pass,
            (true, Severity::Warn) => Verdict::Warn,
            (true, Severity::Fail) => Verdict::Fail,
        }
    }
}

const DEG: f64 = std::f64::consts::PI / 180.0;

/// Limits of the fidelity checks (see the module docs for what each measures). SI units:
/// rad, m, N or Nm. Each default cites its source.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FidelitySettings {
    /// Mean RMS distance of the tracked markers, m. Default warn 20 mm, fail 40 mm:
    /// OpenSim's simulation checklist ("Simulation with OpenSim – Best Practices", the
    /// companion of Hicks et al. 2015, J. Biomech. Eng. 137(2):020905) asks of IK for an
    /// RMS marker error under ~2 cm and a maximum under 4 cm; an RMS above the bound on the
    /// *maximum* means the markers are not tracked at all (e.g. a trial in the wrong units).
    pub marker_rms: Limits,
    /// REA's tracked-marker RMS minus that of the measured (filtered IK) coordinates, m.
    /// Default warn 2 mm, fail 10 mm: Remy & Thelen 2009 (section 3, experimental data)
    /// report REA 2.0 (± 0.9) mm above IK over a gait cycle; 10 mm is five times that, the
    /// size of the marker noise itself (their IK residual is 10.9 mm).
    pub marker_rms_increase: Limits,
    /// Largest per-coordinate RMS change of a rotational coordinate, rad. Default warn
    /// 1 deg, fail 2 deg: the paper's Table 3 (mean changes "generally less than 1 deg",
    /// at most 1.3 deg for pelvic rotation) and the lower end of OpenSim's checklist bound
    /// for RRA ("RMS difference between experimental and simulated joint angles less than
    /// 2-5 deg").
    pub rotation_rms_change: Limits,
    /// Largest change of a rotational coordinate at any frame, rad. Default warn 3 deg,
    /// fail 5 deg: the peak kinematic error bands of Hicks et al. 2015 for RRA (rotations
    /// good < 2 deg, okay 2-5 deg, bad > 5 deg, as quoted by issue 12; the stored OpenSim
    /// checklist confirms the 2-5 deg band), warned at issue 12's acceptance bound of 3 deg.
    pub rotation_max_change: Limits,
    /// Largest change of a rotational coordinate at the first or last frame of the window,
    /// rad. Default the same as `rotation_max_change` (3 and 5 deg): the ends are where REA
    /// went wrong on subject01 (issue 12, 11.5 deg at 0.4 s); this check names them.
    pub rotation_end_change: Limits,
    /// Largest RMS change of a length (non-root translational coordinate, or the root
    /// origin net of the offset), m. Default warn 5 mm, fail 20 mm: the paper's pelvis
    /// translations "generally remaining less than 5 mm" of IK (section 3), and OpenSim's
    /// checklist bound for RRA of 2 cm RMS for translations.
    pub translation_rms_change: Limits,
    /// Largest change of a length at any frame, m. Default warn 20 mm, fail 50 mm: the
    /// peak translational error bands of Hicks et al. 2015 for RRA (good < 2 cm, okay
    /// 2-5 cm, bad > 5 cm, as quoted by issue 12).
    pub translation_max_change: Limits,
    /// Largest change of a length at the first or last frame, m. Default the same as
    /// `translation_max_change` (20 and 50 mm), see `rotation_end_change`.
    pub translation_end_change: Limits,
    /// Largest residual force (N) or moment (Nm) left on the REA motion. Default warn and
    /// fail 1e-6: the promise (residuals < 1e-6, checked independently by OpenSim's
    /// inverse dynamics); REA leaves ~1e-13, anything above means the frame step broke.
    pub residual_after: Limits,
    /// An estimated offset component at its bound (`offset_bound`). Default warn: the
    /// search wanted more; the offset bound (5 cm, ReaSettings::offset_bound) is far above
    /// a working lab's calibration error, so it is a symptom of a wrong basin (issue 12:
    /// whole-trial demo at its 50 mm bounds, 459 mm marker RMS).
    pub offset_at_bound: Severity,
    /// An estimated force-plate calibration component at its bound (`calibration_bound`).
    /// Default warn, as `offset_at_bound`: the bounds guard the search and are not a prior,
    /// so a component held there means the search wanted more and traded the rest for it
    /// (measured on subject01 with a 2 cm torsion bound: the lateral plate tilt took up
    /// the difference and the pelvis path moved 3.0 mm laterally).
    pub calibration_at_bound: Severity,
    /// The outer search stopped other than by its convergence test (budget, stall,
    /// cancel). Default warn: the best point so far is used and may still track; the
    /// measured checks above decide.
    pub optimizer_not_converged: Severity,
    /// The final simulation diverged. Default fail: the motion after that frame is not a
    /// motion.
    pub diverged: Severity,
}

impl Default for FidelitySettings {
    fn default() -> Self {
        Self {
            marker_rms: Limits::new(0.020, 0.040),
            marker_rms_increase: Limits::new(0.002, 0.010),
            rotation_rms_change: Limits::new(1.0 * DEG, 2.0 * DEG),
            rotation_max_change: Limits::new(3.0 * DEG, 5.0 * DEG),
            rotation_end_change: Limits::new(3.0 * DEG, 5.0 * DEG),
            translation_rms_change: Limits::new(0.005, 0.020),
            translation_max_change: Limits::new(0.020, 0.050),
            translation_end_change: Limits::new(0.020, 0.050),
            residual_after: Limits::new(1e-6, 1e-6),
            offset_at_bound: Severity::Warn,
            calibration_at_bound: Severity::Warn,
            optimizer_not_converged: Severity::Warn,
            diverged: Severity::Fail,
        }
    }
}

impl FidelitySettings {
    /// Every limit is a number >= 0 (inf allowed) with warn <= fail.
    pub fn validate(&self) -> Result<()> {
        for (name, l) in self.limits() {
            if !(l.warn >= 0.0 && l.fail >= 0.0 && l.warn <= l.fail) {
                return Err(Error::Settings {
                    name: format!("fidelity.{name}"),
                    msg: format!(
                        "needs 0 <= warn <= fail (inf allowed), got warn {} fail {}",
                        l.warn, l.fail
                    ),
                });
            }
        }
        Ok(())
    }

    fn limits(&self) -> [(&'static str, &Limits); 9] {
        [
            ("marker_rms", &self.marker_rms),
            ("marker_rms_increase", &self.marker_rms_increase),
            ("rotation_rms_change", &self.rotation_rms_change),
            ("rotation_max_change", &self.rotation_max_change),
            ("rotation_end_change", &self.rotation_end_change),
            ("translation_rms_change", &self.translation_rms_change),
            ("translation_max_change", &self.translation_max_change),
            ("translation_end_change", &self.translation_end_change),
            ("residual_after", &self.residual_after),
        ]
    }
}
