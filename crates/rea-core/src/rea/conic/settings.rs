//! Settings of the feasible frame step: which constraints hold, the solver, prescribed
//! accelerations (`[rea.feasible]` of the CLI's `--config`).

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::spatial::Vec3;

/// The inequality constraints of one contact.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ConstraintKind {
    /// `n·F ≥ 0`: the floor pushes, never pulls.
    Unilateral,
    /// `‖F_t‖ ≤ μ n·F`.
    Friction,
    /// Centre of pressure inside the support polygon.
    CenterOfPressure,
    /// `|n·M| ≤ c n·F`.
    FreeMoment,
}

impl ConstraintKind {
    /// All kinds, in report order.
    pub const ALL: [ConstraintKind; 4] = [
        ConstraintKind::Unilateral,
        ConstraintKind::Friction,
        ConstraintKind::CenterOfPressure,
        ConstraintKind::FreeMoment,
    ];
    /// snake_case name (summary keys).
    pub fn name(self) -> &'static str {
        match self {
            ConstraintKind::Unilateral => "unilateral",
            ConstraintKind::Friction => "friction",
            ConstraintKind::CenterOfPressure => "center_of_pressure",
            ConstraintKind::FreeMoment => "free_moment",
        }
    }
}

/// The solver of the reduced QP on frames whose free step violates a constraint.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ConicSolver {
    /// rea's dense interior-point solver (CVXOPT's `coneqp` algorithm on the 6 N_contacts
    /// reaction unknowns; a few µs per frame, allocation-free); Clarabel if it fails.
    Dense,
    /// Clarabel (Goulart & Chen 2024) on every such frame (~0.2 ms per frame; the reference).
    Clarabel,
}

/// Settings of the feasible (conic) frame step. Every field with unit, default and source.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ConicSettings {
    /// Normal force ≥ 0. Default true.
    pub unilateral: bool,
    /// Coulomb friction cone. Default true.
    pub friction: bool,
    /// Friction coefficient μ (static, shoe–floor). Default 0.8: dry shoe–floor combinations
    /// measure about 0.5–1.0 (Chang et al. 2001, Ergonomics 44(13):1217–1232), while walking
    /// requires about 0.2–0.3 (Redfern et al. 2001, Ergonomics 44(13):1138–1166), so 0.8 only
    /// removes reactions no shoe could produce.
    pub friction_coefficient: f64,
    /// Centre of pressure inside the support polygon. Default true.
    pub center_of_pressure: bool,
    /// Outward margin of the support polygon, m. Default 0.02 (rea's choice: markers sit on
    /// the skin inside the shoe's outline, and force-plate centres of pressure are accurate
    /// to a few mm).
    pub support_margin: f64,
    /// Support polygons by contact segment name: vertices (m) in the segment frame, in order
    /// around the sole. Default empty: from the markers of the segment and its descendants.
    pub support_polygons: BTreeMap<String, Vec<[f64; 3]>>,
    /// Foot breadth / length for a polygon from collinear markers. Default 0.37 (US Army
    /// ANSUR 1988, Gordon et al. 1989: male mean foot length 270 mm, breadth 101 mm).
    pub foot_breadth_ratio: f64,
    /// Torsional-friction bound on the free moment. Default false (no agreed coefficient).
    pub free_moment: bool,
    /// `c` of `|n·M| ≤ c n·F`, m. Default 0.03: a uniformly loaded disc of radius R resists
    /// `(2/3) μ R F_n`; R = 5 cm (heel or forefoot patch), μ = 0.8 give 0.027.
    pub free_moment_coefficient: f64,
    /// Unit surface normal (world axes). Default none: against gravity (OpenSim's +Y).
    pub surface_normal: Option<[f64; 3]>,
    /// Surface normals of single contacts by contact segment name (a foot on a ramp, a hand
    /// on a wall), world axes; the others use `surface_normal`. Default empty.
    pub surface_normals: BTreeMap<String, [f64; 3]>,
    /// The free step counts as feasible if it violates no inequality by more than this, N or
    /// N m. Default 1e-9.
    pub violation_tolerance: f64,
    /// Which solver runs the frames that need one. Default [`ConicSolver::Dense`] (with
    /// Clarabel as its fallback).
    pub solver: ConicSolver,
    /// Start the dense solver from the previous frame's solution. Default true.
    pub warm_start: bool,
    /// Feasibility and relative gap tolerances of either solver. Default 1e-10.
    pub solver_tolerance: f64,
    /// Iteration limit of either solver. Default 100.
    pub max_iterations: u32,
    /// Call Clarabel on every frame, even when the free step is feasible (for tests and
    /// benchmarks). Default false.
    pub always_solve: bool,
}

impl Default for ConicSettings {
    fn default() -> Self {
        Self {
            unilateral: true,
            friction: true,
            friction_coefficient: 0.8,
            center_of_pressure: true,
            support_margin: 0.02,
            support_polygons: BTreeMap::new(),
            foot_breadth_ratio: 0.37,
            free_moment: false,
            free_moment_coefficient: 0.03,
            surface_normal: None,
            surface_normals: BTreeMap::new(),
            violation_tolerance: 1e-9,
            solver: ConicSolver::Dense,
            warm_start: true,
            solver_tolerance: 1e-10,
            max_iterations: 100,
            always_solve: false,
        }
    }
}

fn setting_err(name: &str, msg: String) -> Error {
    Error::Settings {
        name: format!("feasible.{name}"),
        msg,
    }
}

impl ConicSettings {
    /// Checks every field.
    pub fn validate(&self) -> Result<()> {
        let pos = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(setting_err(
                    name,
                    format!("must be a finite number > 0, got {v}"),
                ))
            }
        };
        let nonneg = |name: &str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(setting_err(
                    name,
                    format!("must be a finite number >= 0, got {v}"),
                ))
            }
        };
        pos("friction_coefficient", self.friction_coefficient)?;
        nonneg("support_margin", self.support_margin)?;
        pos("foot_breadth_ratio", self.foot_breadth_ratio)?;
        nonneg("free_moment_coefficient", self.free_moment_coefficient)?;
        nonneg("violation_tolerance", self.violation_tolerance)?;
        pos("solver_tolerance", self.solver_tolerance)?;
        if self.max_iterations == 0 {
            return Err(setting_err("max_iterations", "must be >= 1".into()));
        }
        let normals = self
            .surface_normal
            .iter()
            .map(|n| ("surface_normal".to_string(), n))
            .chain(
                self.surface_normals
                    .iter()
                    .map(|(s, n)| (format!("surface_normals.{s}"), n)),
            );
        for (name, n) in normals {
            let v = Vec3::from(*n);
            if !v.iter().all(|x| x.is_finite()) || v.norm() < 1e-9 {
                return Err(setting_err(
                    &name,
                    format!("must be a finite non-zero vector, got {n:?}"),
                ));
            }
        }
        for (seg, poly) in &self.support_polygons {
            if poly.len() < 3 || poly.iter().flatten().any(|x| !x.is_finite()) {
                return Err(setting_err(
                    &format!("support_polygons.{seg}"),
                    format!("needs at least 3 finite vertices, got {}", poly.len()),
                ));
            }
        }
        Ok(())
    }

    pub(super) fn any_inequality(&self) -> bool {
        self.unilateral || self.friction || self.center_of_pressure || self.free_moment
    }
}

/// A prescribed Cartesian acceleration of a segment point (paper Appendix, eq. 22), world
/// axes, held at every frame (a hand on a rail, a foot on a treadmill belt).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PrescribedAcceleration {
    /// Segment name.
    pub segment: String,
    /// Point in the segment frame, m. Default the origin.
    #[serde(default)]
    pub point: [f64; 3],
    /// Angular acceleration of the segment, rad/s² (none = free).
    #[serde(default)]
    pub angular: Option<[f64; 3]>,
    /// Acceleration of the point, m/s² (none = free).
    #[serde(default)]
    pub linear: Option<[f64; 3]>,
}

impl PrescribedAcceleration {
    /// Number of equations (3 per given vector).
    pub fn n_rows(&self) -> usize {
        3 * (self.angular.is_some() as usize + self.linear.is_some() as usize)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate_and_bad_values_are_named() {
        ConicSettings::default().validate().expect("defaults");
        let s = ConicSettings {
            friction_coefficient: -1.0,
            ..Default::default()
        };
        let e = s.validate().expect_err("negative μ").to_string();
        assert!(e.contains("feasible.friction_coefficient"), "{e}");
    }
}
