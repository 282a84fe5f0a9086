//! One flat settings struct for REA: every field with its unit, default and the source of
//! the default. The same struct is read from the CLI's TOML and from Python keyword
//! arguments (serde).

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::conic::{ConicSettings, PrescribedAcceleration};
mod fidelity;

pub use fidelity::{FidelitySettings, Limits, Severity, Verdict};

use crate::error::{Error, Result};
use crate::model::{CoordinateKind, Model};
use crate::optimize::Method;

/// What the outer optimisation varies (paper section 2.8).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum OptimizeMode {
    /// All initial coordinates and speeds (+ offset): 2 nq + 3 variables (57 on the
    /// built-in model).
    Full,
    /// The root ("pelvis") coordinates and speeds (+ offset): 15 variables on a 6-DOF root;
    /// the rest start at the measured values.
    Pelvis,
    /// No optimisation: start at the measured state with the given offset.
    None,
}

/// What the cost tracks (paper eq. 18–20).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CostKind {
    /// Markers when the inputs have them, otherwise coordinates.
    Auto,
    /// Weighted squared marker distances (eq. 19).
    Markers,
    /// Weighted squared coordinate errors (eq. 18).
    Coordinates,
    /// Both.
    Both,
}

/// How the frame step treats the reactions (issue 6).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ReactionMode {
    /// The paper's closed-form least-squares step (eq. 17): reactions may become physically
    /// impossible (pulling, outside the friction cone, centre of pressure off the foot).
    Free,
    /// The same step as a convex program that keeps every adjusted reaction physically
    /// possible ([`super::conic`]).
    Feasible,
}

/// How the outer Levenberg–Marquardt search gets its Jacobian (issue 19).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum JacobianKind {
    /// Tangent-linear sensitivities propagated through one simulation (RK4, PD law, the
    /// frame step's minimum-norm solve, the cost): one simulation per Jacobian. Where they
    /// are not available (feasible reactions, prescribed accelerations, a full acceleration
    /// covariance, a rank-revealing frame step) that Jacobian falls back to finite
    /// differences.
    Tangent,
    /// Forward differences, one simulation per search variable (evaluated in parallel).
    FiniteDifference,
}

/// REA settings. Defaults follow Remy & Thelen (2009) section 2.8 unless said otherwise.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ReaSettings {
    /// SD of measured reaction forces, N. Default 1e-7 (paper 2.8: "negligible").
    pub force_sd: f64,
    /// SD of measured reaction moments (free moments), Nm. Default 1e-7 (paper 2.8).
    pub moment_sd: f64,
    /// SD of the vertical (anti-gravity) component of the reaction moments, N m, replacing
    /// `moment_sd` for that axis (the diagonal of the covariance `moment_sd² I + (v² −
    /// moment_sd²) up upᵀ` in world axes: exact when gravity is along a world axis).
    /// Default 20 N m: rea's choice and a deviation from the paper's 1e-7. With exact
    /// reactions the whole-body yaw is integrated open loop, and the vertical free moment
    /// is where a model without arms or with lumped segments (Gait2354) cannot follow the
    /// subject's transverse-plane angular momentum (arm swing): measured on subject01, the
    /// pelvis rotation drifted 3.5-8.7 deg RMS (11.9-21.6 deg at the window ends) with 1e-7
    /// and stays within 1 deg RMS / 2 deg with 20, every frame residual-free
    /// (docs/fidelity.md has the sweep). The free moment of walking is a small, biphasic
    /// signal of a few N m (Almosnino, Kajaks & Costigan 2009, BMC Sports Sci Med Rehabil
    /// 1:19), so the reactions' horizontal forces and moments keep the paper's SDs.
    pub vertical_moment_sd: f64,
    /// SD of measured joint accelerations (non-root rotational coordinates), rad/s².
    /// Default 1 (paper 2.8).
    pub joint_acceleration_sd: f64,
    /// SD of non-root translational coordinate accelerations, m/s². Default 1 (rea's choice:
    /// the paper's model has none; same value as the pelvis translations).
    pub joint_translation_acceleration_sd: f64,
    /// SD of root ("pelvis") rotational accelerations, rad/s². Default 10 (paper 2.8).
    pub root_rotation_acceleration_sd: f64,
    /// SD of root translational accelerations, m/s². Default 1 (paper 2.8).
    pub root_translation_acceleration_sd: f64,
    /// Per-coordinate acceleration SD overrides by name (rad/s² or m/s²).
    pub acceleration_sd: BTreeMap<String, f64>,
    /// Optional full covariance of the accelerations (nq x nq, row-major, symmetric positive
    /// definite), replacing the diagonal (paper Discussion). Empty = diagonal.
    pub acceleration_covariance: Vec<f64>,
    /// Position feedback gain kp of eq. 13, 1/s². Default 100 (paper 2.8).
    pub kp: f64,
    /// Velocity feedback gain kv of eq. 13, 1/s. Default 20 (paper 2.8).
    pub kv: f64,
    /// RK4 steps per frame interval. Default 1 (integration on the frame grid).
    pub substeps: usize,
    /// What the cost tracks. Default auto (markers if given, as in the paper).
    pub cost: CostKind,
    /// Marker weight overrides by name (the model's weights otherwise; paper Fig. 2 uses
    /// 5 for pelvis/lower-limb anatomical markers and 1 for the rest).
    pub marker_weights: BTreeMap<String, f64>,
    /// Coordinate tasks added to the marker cost, `weight (q - value)²` per frame next to
    /// the weighted *sum* of squared marker errors (IK weighs the same task against their
    /// weighted mean, as OpenSim does, i.e. 2 Σw times more strongly: see
    /// `ik::IkSettings::coordinate_tasks`). Default none; the lab pipeline copies its IK's
    /// tasks here when this is empty, so that REA does not move coordinates the IK held (e.g. subtalar and mtp of
    /// the gait models, which no marker constrains: measured on subject01, `full` moved
    /// mtp 35 deg without them).
    pub coordinate_tasks: Vec<crate::ik::CoordinateTask>,
    /// Coordinate cost weight for rotational coordinates, 1/rad². Default 1/(1 deg)²
    /// (rea's choice: 1 deg weighs like 1 cm of a translational coordinate).
    pub rotation_weight: f64,
    /// Coordinate cost weight for translational coordinates, 1/m². Default 1/(1 cm)².
    pub translation_weight: f64,
    /// Per-coordinate cost weight overrides by name.
    pub coordinate_weights: BTreeMap<String, f64>,
    /// Outer optimisation mode. Default pelvis (paper: nearly the accuracy of full at a
    /// fraction of the cost).
    pub optimize: OptimizeMode,
    /// Estimate the constant mocap/force-plate offset (section 2.7). Default true when
    /// markers are tracked.
    pub estimate_offset: bool,
    /// Initial (or, with estimate_offset = false, fixed) offset added to the measured
    /// markers, m. It also shifts the measured coordinates the PD law tracks and the
    /// initial state along the root's world translations (the measured motion in the
    /// plates' frame, where the reactions act; the paper's section 2.7 shifts only the
    /// markers of the cost, docs/fidelity.md).
    pub offset: [f64; 3],
    /// Bound on each offset component (x, y, z), m; a component with bound 0 is not
    /// estimated (held at `offset`). Default (0.05, 0, 0.05): horizontal components within
    /// 5 cm (rea's choice: calibration errors of a working lab are well below 5 cm;
    /// METHOD-NOTES item 5: unbounded offsets ran away), the vertical one not estimated —
    /// a deviation from the paper, which estimates all three: the vertical offset is barely
    /// observable (it trades with pelvis height; only the horizontal moment arms of the
    /// reactions separate them, METHOD-NOTES item 4), and on real data (subject01) it ran
    /// to its 5 cm bound and moved the pelvis 54 mm. Set (0.05, 0.05, 0.05) to estimate it
    /// as the paper does (`rea bench paper` does).
    pub offset_bound: [f64; 3],
    /// Outer optimiser. Default Levenberg–Marquardt (the cost is a sum of squares).
    pub method: Method,
    /// Jacobian of the Levenberg–Marquardt search: "tangent" (sensitivities of one
    /// simulation) or "finite-difference" (one simulation per variable). Default tangent:
    /// measured on subject01 0.4-1.6 s it needs far less work per Jacobian with the same
    /// result (benches/BENCHMARKS.md, "Exact sensitivities"); a tangent Jacobian counts as
    /// one simulation in `max_evaluations` and the reports.
    pub jacobian: JacobianKind,
    /// Maximum number of simulations in the outer optimisation. Default 4000.
    pub max_evaluations: usize,
    /// Relative cost-reduction tolerance for stopping. Default 1e-10.
    pub f_tol: f64,
    /// Step-size tolerance (in scaled variables). Default 1e-8.
    pub x_tol: f64,
    /// Scale of initial coordinates in the search: rotational rad, translational m.
    /// Default 1 deg and 5 mm.
    pub q_scale: [f64; 2],
    /// Scale of initial speeds in the search: rad/s, m/s. Default 10 deg/s and 5 cm/s.
    pub qd_scale: [f64; 2],
    /// Scale of the offset in the search, m. Default 5 mm.
    pub offset_scale: f64,
    /// Bounds of the force-plate calibration estimated with the offset
    /// ([`super::simulate::PlateCalibration`]: vertical gain, tilts about x and z in rad,
    /// free-moment torsion in m); a component with bound 0 is not estimated. Default
    /// (0.05, 0.035, 0.035, 0.05): a 5 % gain (a 3.6 kg mass mismatch at 72 kg), 2 deg of
    /// tilt of the plates' vertical axis and 5 cm of torsion arm (35 N m of free moment at
    /// body weight); rea's choice, an extension of the paper's section 2.7. The tilts carry
    /// a prior ([`ReaSettings::calibration_sd`]). The bounds guard the search, they are not
    /// a prior: a component at its bound is flagged by the fidelity check
    /// `calibration_at_bound`. Measured (docs/fidelity.md): on a model without arms
    /// (subject01's Gait2354) the torsion settles at 2.5-3.9 cm, taking up the yaw moment
    /// of the missing arm swing; held at a 2 cm bound it pushed the lateral tilt to
    /// compensate and the lateral pelvis path off by 3.0-3.1 mm (0.5-2.0 s).
    pub calibration_bound: [f64; 4],
    /// Scales of those components in the search. Default (0.005, 0.002, 0.002, 0.002).
    pub calibration_scale: [f64; 4],
    /// SDs of a prior pulling each estimated calibration component toward 0, weighted like
    /// the initial-state prior ([`ReaSettings::prior_weight`]); 0 = no prior on that
    /// component. Default (0, 0.25 deg, 0.25 deg, 0): the tilts are held near 0 unless the
    /// data insist. Measured (docs/fidelity.md): without a prior the tilt estimates absorbed
    /// marker noise (`rea bench paper --quick`, 9 mm: ankle moment error +48-69 %); with
    /// 0.5 deg the pelvis arm still failed its ankle claim (-35.7 % vs -30 %); with 0.25 deg
    /// every claim holds (ankle -9.9 % full, -18.6 % pelvis) and subject01 stays within
    /// 1 deg RMS / 2 deg of its IK in every angle.
    pub calibration_sd: [f64; 4],
    /// SDs of the prior that ties the optimised initial state to the measured one
    /// (issue 12): rotational coordinates rad, translational coordinates m, rotational
    /// speeds rad/s, translational speeds m/s. Default 2 deg, 1 cm, 20 deg/s, 10 cm/s (rea's
    /// choice: 2 deg and 2 cm are the "good" limits of kinematic change of OpenSim's RRA
    /// guidance, Hicks et al. 2015, taken as one SD for the start; the speeds as the
    /// positions over 0.1 s, the PD loop's time constant 1/√kp). The prior keeps a weakly
    /// observed coordinate from starting far from its measurement (measured on subject01,
    /// `full`: lumbar rotation started 35 deg off without it and decayed over 0.4 s). Root
    /// translations carry no positional prior: the offset shifts them with the markers.
    pub initial_state_sd: [f64; 4],
    /// Weight of that prior: a deviation of one SD in one initial-state variable costs as much
    /// as every tracked marker (or coordinate) being one reference unit off (1 cm; 1 deg or
    /// 1 cm for coordinates) during `prior_weight` seconds. Default 1/12 s (rea's choice: one
    /// independent sample of data low-passed at 6 Hz, 1/(2 fc)); 0 disables the prior.
    pub prior_weight: f64,
    /// Horizon continuation of the outer search (issue 12): windows longer than 4/3 of this
    /// are first solved on their first `continuation_seconds`, then on the whole window,
    /// starting from the head's solution (until session 12 also on 2x, 4x, ... the head:
    /// the same optima in more iterations, see `solve::horizons`). Default 0.5 s
    /// (rea's choice: over half a second the simulation is nearly linear in its initial
    /// state; measured on the demo's 2.2 s trial, one search over the whole window wandered
    /// 3199 simulations through a valley before finding the optimum). 0 = one search.
    pub continuation_seconds: f64,
    /// A simulation whose coordinates or speeds leave this bound (rad or m, rad/s or m/s) is
    /// treated as diverged. Default 1e3.
    pub divergence_bound: f64,
    /// Free (the paper's step) or feasible reactions. Default free (the paper).
    pub reactions: ReactionMode,
    /// Constraints of the feasible step (used when `reactions = feasible`).
    pub feasible: ConicSettings,
    /// Prescribed Cartesian segment accelerations (paper Appendix, eq. 22), in either mode.
    /// Default none.
    pub prescribed_accelerations: Vec<PrescribedAcceleration>,
    /// Limits of the fidelity verdict on the result (`[rea.fidelity]`,
    /// [`crate::fidelity`]).
    pub fidelity: FidelitySettings,
    /// Model adjustment (`[rea.adjust_model]`, [`crate::adjust`]): estimated and reported
    /// by the lab pipeline always, applied when `mode` asks. Not used by [`crate::rea::solve`].
    pub adjust_model: crate::adjust::AdjustSettings,
}

impl Default for ReaSettings {
    fn default() -> Self {
        Self {
            force_sd: 1e-7,
            moment_sd: 1e-7,
            vertical_moment_sd: 20.0,
            joint_acceleration_sd: 1.0,
            joint_translation_acceleration_sd: 1.0,
            root_rotation_acceleration_sd: 10.0,
            root_translation_acceleration_sd: 1.0,
            acceleration_sd: BTreeMap::new(),
            acceleration_covariance: Vec::new(),
            kp: 100.0,
            kv: 20.0,
            substeps: 1,
            cost: CostKind::Auto,
            marker_weights: BTreeMap::new(),
            coordinate_tasks: Vec::new(),
            rotation_weight: 1.0 / (1f64.to_radians() * 1f64.to_radians()),
            translation_weight: 1.0 / (0.01 * 0.01),
            coordinate_weights: BTreeMap::new(),
            optimize: OptimizeMode::Pelvis,
            estimate_offset: true,
            offset: [0.0; 3],
            offset_bound: [0.05, 0.0, 0.05],
            method: Method::LevenbergMarquardt,
            jacobian: JacobianKind::Tangent,
            max_evaluations: 4000,
            f_tol: 1e-10,
            x_tol: 1e-8,
            q_scale: [1f64.to_radians(), 0.005],
            qd_scale: [10f64.to_radians(), 0.05],
            offset_scale: 0.005,
            calibration_bound: [0.05, 0.035, 0.035, 0.05],
            calibration_scale: [0.005, 0.002, 0.002, 0.002],
            calibration_sd: [0.0, 0.25f64.to_radians(), 0.25f64.to_radians(), 0.0],
            initial_state_sd: [2f64.to_radians(), 0.01, 20f64.to_radians(), 0.1],
            prior_weight: 1.0 / 12.0,
            continuation_seconds: 0.5,
            divergence_bound: 1e3,
            reactions: ReactionMode::Free,
            feasible: ConicSettings::default(),
            prescribed_accelerations: Vec::new(),
            fidelity: FidelitySettings::default(),
            adjust_model: crate::adjust::AdjustSettings::default(),
        }
    }
}

fn positive(name: &str, v: f64) -> Result<()> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(Error::Settings {
            name: name.to_string(),
            msg: format!("must be a finite number > 0, got {v}"),
        })
    }
}

fn non_negative(name: &str, v: f64) -> Result<()> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(Error::Settings {
            name: name.to_string(),
            msg: format!("must be a finite number >= 0, got {v}"),
        })
    }
}

impl ReaSettings {
    /// Checks every field (model-independent part).
    pub fn validate(&self) -> Result<()> {
        self.validate_frame_step()?;
        self.validate_tracking()?;
        self.validate_search()?;
        self.feasible.validate()?;
        self.fidelity.validate()?;
        self.adjust_model.validate()?;
        self.validate_prescribed_accelerations()
    }

    /// The frame step's standard deviations, feedback gains and substeps.
    fn validate_frame_step(&self) -> Result<()> {
        positive("force_sd", self.force_sd)?;
        positive("moment_sd", self.moment_sd)?;
        positive("vertical_moment_sd", self.vertical_moment_sd)?;
        positive("joint_acceleration_sd", self.joint_acceleration_sd)?;
        positive(
            "joint_translation_acceleration_sd",
            self.joint_translation_acceleration_sd,
        )?;
        positive(
            "root_rotation_acceleration_sd",
            self.root_rotation_acceleration_sd,
        )?;
        positive(
            "root_translation_acceleration_sd",
            self.root_translation_acceleration_sd,
        )?;
        for (k, v) in &self.acceleration_sd {
            positive(&format!("acceleration_sd.{k}"), *v)?;
        }
        non_negative("kp", self.kp)?;
        non_negative("kv", self.kv)?;
        if self.substeps == 0 || self.substeps > 1000 {
            return Err(Error::Settings {
                name: "substeps".into(),
                msg: format!("must be 1..=1000, got {}", self.substeps),
            });
        }
        Ok(())
    }

    /// The weights of the tracking cost: coordinate tasks, markers, frame parts, coordinates.
    fn validate_tracking(&self) -> Result<()> {
        for t in &self.coordinate_tasks {
            non_negative(
                &format!("coordinate_tasks.{}.weight", t.coordinate),
                t.weight,
            )?;
            if t.value.is_some_and(|v| !v.is_finite()) {
                return Err(Error::Settings {
                    name: format!("coordinate_tasks.{}.value", t.coordinate),
                    msg: format!("must be finite, got {:?}", t.value),
                });
            }
        }
        for (k, v) in &self.marker_weights {
            non_negative(&format!("marker_weights.{k}"), *v)?;
        }
        non_negative("rotation_weight", self.rotation_weight)?;
        non_negative("translation_weight", self.translation_weight)?;
        for (k, v) in &self.coordinate_weights {
            non_negative(&format!("coordinate_weights.{k}"), *v)?;
        }
        Ok(())
    }

    /// The outer search: offset and its bound, budget, tolerances, scales, calibration,
    /// initial-state prior, continuation and divergence bound.
    fn validate_search(&self) -> Result<()> {
        for k in 0..3 {
            if !self.offset[k].is_finite() {
                return Err(Error::Settings {
                    name: "offset".into(),
                    msg: format!("component {k} is not finite"),
                });
            }
            non_negative("offset_bound", self.offset_bound[k])?;
        }
        if self.max_evaluations == 0 {
            return Err(Error::Settings {
                name: "max_evaluations".into(),
                msg: "must be >= 1".into(),
            });
        }
        non_negative("f_tol", self.f_tol)?;
        non_negative("x_tol", self.x_tol)?;
        for v in self.q_scale.iter().chain(&self.qd_scale) {
            positive("q_scale/qd_scale", *v)?;
        }
        positive("offset_scale", self.offset_scale)?;
        for i in 0..4 {
            non_negative(
                &format!("calibration_bound[{i}]"),
                self.calibration_bound[i],
            )?;
            positive(
                &format!("calibration_scale[{i}]"),
                self.calibration_scale[i],
            )?;
            non_negative(&format!("calibration_sd[{i}]"), self.calibration_sd[i])?;
        }
        for (i, v) in self.initial_state_sd.iter().enumerate() {
            positive(&format!("initial_state_sd[{i}]"), *v)?;
        }
        non_negative("prior_weight", self.prior_weight)?;
        non_negative("continuation_seconds", self.continuation_seconds)?;
        positive("divergence_bound", self.divergence_bound)?;
        Ok(())
    }

    /// Each prescribed acceleration has finite values and at least one of angular, linear.
    fn validate_prescribed_accelerations(&self) -> Result<()> {
        for (k, p) in self.prescribed_accelerations.iter().enumerate() {
            let name = format!("prescribed_accelerations[{k}] ({})", p.segment);
            let finite = p
                .point
                .iter()
                .chain(p.angular.iter().flatten())
                .chain(p.linear.iter().flatten())
                .all(|v| v.is_finite());
            if !finite || p.n_rows() == 0 {
                return Err(Error::Settings {
                    name,
                    msg: "needs finite values and at least one of angular, linear".into(),
                });
            }
        }
        Ok(())
    }

    /// Checks the model-dependent parts (names, covariance size) and returns the variances
    /// of the acceleration unknowns (nq), (rad/s²)² or (m/s²)². Locked coordinates get 0
    /// (whatever `acceleration_sd` says): the frame step does not move them.
    pub fn acceleration_variances(&self, model: &Model) -> Result<Vec<f64>> {
        self.validate()?;
        let roots = model.root_coordinates();
        for name in self
            .acceleration_sd
            .keys()
            .chain(self.coordinate_weights.keys())
            .chain(self.coordinate_tasks.iter().map(|t| &t.coordinate))
        {
            model.coordinate_id(name)?;
        }
        for name in self.marker_weights.keys() {
            model.marker_id(name)?;
        }
        for name in self
            .feasible
            .support_polygons
            .keys()
            .chain(self.prescribed_accelerations.iter().map(|p| &p.segment))
        {
            model.segment_id(name)?;
        }
        let nq = model.nq();
        if !self.acceleration_covariance.is_empty() && self.acceleration_covariance.len() != nq * nq
        {
            return Err(Error::shape(
                "acceleration_covariance",
                format!("{nq} x {nq} = {}", nq * nq),
                self.acceleration_covariance.len(),
            ));
        }
        Ok(model
            .coordinates()
            .iter()
            .enumerate()
            .map(|(i, c)| {
                // A locked coordinate is not a degree of freedom: variance 0 leaves its
                // acceleration at the PD target of its (constant) measured value, i.e. 0.
                if c.locked {
                    return 0.0;
                }
                let root = roots.contains(&i);
                let sd =
                    self.acceleration_sd
                        .get(&c.name)
                        .copied()
                        .unwrap_or(match (root, c.kind) {
                            (true, CoordinateKind::Rotational) => {
                                self.root_rotation_acceleration_sd
                            }
                            (true, CoordinateKind::Translational) => {
                                self.root_translation_acceleration_sd
                            }
                            (false, CoordinateKind::Rotational) => self.joint_acceleration_sd,
                            (false, CoordinateKind::Translational) => {
                                self.joint_translation_acceleration_sd
                            }
                        });
                sd * sd
            })
            .collect())
    }

    /// Coordinate-cost weights (nq) after overrides.
    pub fn coordinate_cost_weights(&self, model: &Model) -> Vec<f64> {
        model
            .coordinates()
            .iter()
            .map(|c| {
                self.coordinate_weights
                    .get(&c.name)
                    .copied()
                    .unwrap_or(match c.kind {
                        CoordinateKind::Rotational => self.rotation_weight,
                        CoordinateKind::Translational => self.translation_weight,
                    })
            })
            .collect()
    }

    /// Marker-cost weights (n_markers) after overrides.
    pub fn marker_cost_weights(&self, model: &Model) -> Vec<f64> {
        model
            .markers()
            .iter()
            .map(|m| {
                self.marker_weights
                    .get(&m.name)
                    .copied()
                    .unwrap_or(m.weight)
            })
            .collect()
    }
}
