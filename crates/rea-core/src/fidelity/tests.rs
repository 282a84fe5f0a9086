#![allow(clippy::unwrap_used)]
//! Each check's logic on hand-made results of the built-in model: a result equal to the
//! measurement passes everything; one change at a time moves exactly its check.

use super::*;
use crate::builtin::full_body;
use crate::optimize::Status;
use crate::rea::ReactionMode;
use crate::rea::solve::{OptimizerReport, SegmentInfo, Timings};

const NF: usize = 50;

struct Case {
    model: Model,
    measured: Vec<f64>,
    result: ReaResult,
    tracked: Vec<bool>,
    settings: ReaSettings,
}

/// A result identical to the measurement (the model's default pose, pelvis moving along x)
/// with 10 mm error on every marker before and after, converged, offset 0.
fn case() -> Case {
    let model = full_body(1.75, 72.0).unwrap();
    let nq = model.nq();
    let nm = model.n_markers();
    let tx = model.coordinate_id("pelvis_tx").unwrap().0;
    let mut measured = Vec::with_capacity(NF * nq);
    for k in 0..NF {
        let mut q = model.default_q();
        q[tx] = 1.2 * k as f64 / 120.0;
        measured.extend(q);
    }
    let time: Vec<f64> = (0..NF).map(|k| k as f64 / 120.0).collect();
    let result = ReaResult {
        time,
        coordinate_names: model.coordinates().iter().map(|c| c.name.clone()).collect(),
        marker_names: model.markers().iter().map(|m| m.name.clone()).collect(),
        q: measured.clone(),
        qd: vec![0.0; NF * nq],
        qdd: vec![0.0; NF * nq],
        contacts: Vec::new(),
        moments: vec![0.0; NF * nq],
        moments_before: vec![0.0; NF * nq],
        residual_before: vec![[1.0; 6]; NF],
        residual_after: vec![[1e-13; 6]; NF],
        marker_errors: vec![0.010; NF * nm],
        marker_errors_before: vec![0.010; NF * nm],
        rms_change: vec![0.0; nq],
        root_change_net_of_offset: [0.0; 3],
        offset: [0.0; 3],
        plate_calibration: Default::default(),
        optimizer: OptimizerReport {
            mode: OptimizeMode::Pelvis,
            status: Status::Converged,
            n_variables: 14,
            evaluations: 100,
            iterations: 5,
            initial_cost: 1.0,
            final_cost: 0.5,
            history: Vec::new(),
        },
        max_violation: 0.0,
        rank_revealing_frames: 0,
        diverged_at: None,
        reactions: ReactionMode::Free,
        constraint_stats: Vec::new(),
        conic_frames: 0,
        conic_fallbacks: 0,
        conic_failures: 0,
        max_prescribed_violation: 0.0,
        segments: vec![SegmentInfo {
            frames: [0, NF - 1],
            offset: [0.0; 3],
            plate_calibration: Default::default(),
            status: Status::Converged,
            evaluations: 100,
        }],
        timings: Timings::default(),
    };
    Case {
        tracked: vec![true; nm],
        model,
        measured,
        result,
        settings: ReaSettings::default(),
    }
}

impl Case {
    fn assess(&self) -> Fidelity {
        assess(
            &self.model,
            &self.measured,
            &self.tracked,
            &self.result,
            &self.settings,
        )
        .unwrap()
    }

    fn coord(&self, name: &str) -> usize {
        self.model.coordinate_id(name).unwrap().0
    }

    /// Adds `v` to coordinate `name` of the REA result at the frames `frames`.
    fn change(&mut self, name: &str, frames: std::ops::Range<usize>, v: f64) {
        let (i, nq) = (self.coord(name), self.model.nq());
        for k in frames {
            self.result.q[k * nq + i] += v;
        }
    }

    fn set_offset(&mut self, o: [f64; 3]) {
        self.result.offset = o;
        self.result.segments[0].offset = o;
    }
}

fn check<'a>(f: &'a Fidelity, name: &str) -> &'a Check {
    f.checks
        .iter()
        .find(|c| c.name == name)
        .unwrap_or_else(|| panic!("no check {name} in {:?}", f.checks))
}

fn flagged(f: &Fidelity) -> Vec<&'static str> {
    f.flagged().map(|c| c.name).collect()
}

#[test]
fn a_result_equal_to_the_measurement_passes_every_check() {
    let f = case().assess();
    assert_eq!(f.verdict, Verdict::Pass, "{:?}", f.checks);
    let names: Vec<&str> = f.checks.iter().map(|c| c.name).collect();
    assert_eq!(
        names,
        [
            "marker_rms",
            "marker_rms_increase",
            "rotation_rms_change",
            "rotation_max_change",
            "rotation_end_change",
            "translation_rms_change",
            "translation_max_change",
            "translation_end_change",
            "offset_at_bound",
            "optimizer_not_converged",
            "diverged",
            "residual_after",
        ]
    );
    assert!((check(&f, "marker_rms").value - 0.010).abs() < 1e-12);
    assert!(check(&f, "marker_rms_increase").value.abs() < 1e-12);
    // The root translations are replaced by the root origin axes.
    let names: Vec<&str> = f.changes.iter().map(|c| c.name.as_str()).collect();
    assert!(!names.contains(&"pelvis_tx"));
    assert!(names.contains(&"pelvis_origin_x") && names.contains(&"pelvis_origin_z"));
    assert_eq!(f.root_origin.len(), NF);
}

#[test]
fn rotation_rms_change_warns_above_1_deg_and_fails_above_2_naming_the_coordinate() {
    let mut c = case();
    c.change("hip_flexion_r", 0..NF, 1.5f64.to_radians());
    c.change("knee_angle_l", 0..NF, 0.5f64.to_radians());
    let f = c.assess();
    let r = check(&f, "rotation_rms_change");
    assert_eq!(r.status, Verdict::Warn);
    assert_eq!(r.coordinate.as_deref(), Some("hip_flexion_r"));
    assert_eq!(r.coordinates, ["hip_flexion_r"]);
    assert!((r.value - 1.5f64.to_radians()).abs() < 1e-12);
    assert!((r.threshold - 1f64.to_radians()).abs() < 1e-15);
    assert_eq!(f.verdict, Verdict::Warn);
    c.change("hip_flexion_r", 0..NF, 1f64.to_radians());
    let f = c.assess();
    let r = check(&f, "rotation_rms_change");
    assert_eq!(r.status, Verdict::Fail);
    assert!((r.threshold - 2f64.to_radians()).abs() < 1e-15);
    assert_eq!(f.verdict, Verdict::Fail);
}

#[test]
fn a_short_peak_moves_the_max_change_not_the_rms() {
    let mut c = case();
    // 4 deg on 2 of 50 frames: RMS 0.8 deg, max 4 deg.
    c.change("lumbar_rotation", 20..22, 4f64.to_radians());
    let f = c.assess();
    assert_eq!(check(&f, "rotation_rms_change").status, Verdict::Pass);
    let m = check(&f, "rotation_max_change");
    assert_eq!(m.status, Verdict::Warn);
    assert_eq!(m.coordinate.as_deref(), Some("lumbar_rotation"));
    assert!(m.detail.as_deref().unwrap().contains("t = 0.167"), "{m:?}");
    assert_eq!(check(&f, "rotation_end_change").status, Verdict::Pass);
    assert_eq!(flagged(&f), ["rotation_max_change"]);
}

#[test]
fn the_ends_of_the_window_are_checked_and_named() {
    let mut c = case();
    c.change("pelvis_rotation", NF - 1..NF, 6f64.to_radians());
    let f = c.assess();
    let e = check(&f, "rotation_end_change");
    assert_eq!(e.status, Verdict::Fail);
    assert_eq!(e.coordinate.as_deref(), Some("pelvis_rotation"));
    assert!(
        e.detail
            .as_deref()
            .unwrap()
            .contains("6.00 deg at the last")
    );
    // The same change in the middle of the window is not an end change.
    let mut c = case();
    c.change("pelvis_rotation", 25..26, 6f64.to_radians());
    assert_eq!(
        check(&c.assess(), "rotation_end_change").status,
        Verdict::Pass
    );
}

#[test]
fn root_translations_are_judged_net_of_the_offset() {
    // REA moved the body by exactly the estimated offset: nothing changed.
    let mut c = case();
    c.change("pelvis_tx", 0..NF, 0.03);
    c.set_offset([0.03, 0.0, 0.0]);
    let f = c.assess();
    assert_eq!(
        f.verdict,
        Verdict::Pass,
        "{:?}",
        f.flagged().collect::<Vec<_>>()
    );
    // The same shift without the offset is a 30 mm change of the pelvis origin.
    c.set_offset([0.0; 3]);
    let f = c.assess();
    let t = check(&f, "translation_rms_change");
    assert_eq!(t.status, Verdict::Fail);
    assert_eq!(t.coordinate.as_deref(), Some("pelvis_origin_x"));
    assert!((t.value - 0.03).abs() < 1e-9, "{}", t.value);
    assert_eq!(check(&f, "translation_max_change").status, Verdict::Warn);
    // 3 mm: within the paper's 5 mm.
    let mut c = case();
    c.change("pelvis_ty", 0..NF, 0.003);
    assert_eq!(c.assess().verdict, Verdict::Pass);
}

#[test]
fn only_tracked_markers_count() {
    let mut c = case();
    let nm = c.model.n_markers();
    for k in 0..NF {
        c.result.marker_errors[k * nm] = 1.0;
        c.result.marker_errors_before[k * nm] = 1.0;
    }
    c.tracked[0] = false;
    let f = c.assess();
    assert_eq!(f.verdict, Verdict::Pass);
    assert!((check(&f, "marker_rms").value - 0.010).abs() < 1e-12);
    c.tracked[0] = true;
    let f = c.assess();
    assert_eq!(check(&f, "marker_rms").status, Verdict::Fail);
    // Missing markers (NaN) are left out.
    let mut c = case();
    for k in 0..NF {
        c.result.marker_errors[k * nm + 3] = f64::NAN;
    }
    assert_eq!(c.assess().verdict, Verdict::Pass);
}

#[test]
fn marker_rms_increase_over_the_measured_coordinates() {
    let mut c = case();
    c.result.marker_errors.iter_mut().for_each(|e| *e = 0.015);
    let f = c.assess();
    let m = check(&f, "marker_rms_increase");
    assert_eq!(m.status, Verdict::Warn);
    assert!((m.value - 0.005).abs() < 1e-12);
    assert_eq!(check(&f, "marker_rms").status, Verdict::Pass);
    c.result.marker_errors.iter_mut().for_each(|e| *e = 0.025);
    let f = c.assess();
    assert_eq!(check(&f, "marker_rms_increase").status, Verdict::Fail);
    assert_eq!(check(&f, "marker_rms").status, Verdict::Warn);
    // Without markers the marker checks do not apply.
    let mut c = case();
    c.result.marker_errors.clear();
    c.result.marker_errors_before.clear();
    let f = c.assess();
    assert!(f.checks.iter().all(|c| !c.name.starts_with("marker")));
    assert!(f.checks.iter().all(|c| c.name != "offset_at_bound"));
}

#[test]
fn offset_at_its_bound_warns_only_when_estimated() {
    let mut c = case();
    c.change("pelvis_tz", 0..NF, -0.05);
    c.set_offset([0.0, 0.0, -0.05]);
    let f = c.assess();
    let o = check(&f, "offset_at_bound");
    assert_eq!(o.status, Verdict::Warn);
    assert_eq!(o.coordinate.as_deref(), Some("offset_z"));
    assert_eq!(f.verdict, Verdict::Warn);
    c.set_offset([0.0, 0.0, -0.049]);
    assert_eq!(check(&c.assess(), "offset_at_bound").status, Verdict::Pass);
    c.set_offset([0.0, 0.0, -0.05]);
    c.settings.estimate_offset = false;
    assert!(
        c.assess()
            .checks
            .iter()
            .all(|c| c.name != "offset_at_bound")
    );
    c.settings.estimate_offset = true;
    c.settings.fidelity.offset_at_bound = Severity::Fail;
    assert_eq!(c.assess().verdict, Verdict::Fail);
}

#[test]
fn plate_calibration_at_its_bound_warns_only_with_reactions() {
    use crate::contact::GroundReaction;
    use crate::rea::PlateCalibration;
    let mut c = case();
    // No reactions: no calibration was estimated, no check.
    assert!(
        c.assess()
            .checks
            .iter()
            .all(|c| c.name != "calibration_at_bound")
    );
    let time = c.result.time.clone();
    c.result.contacts = vec![GroundReaction::from_samples(
        "right".into(),
        "calcn_r".to_string(),
        time,
        vec![[0.0, 700.0, 0.0]; NF],
        vec![[0.0; 3]; NF],
        vec![[0.0; 3]; NF],
    )];
    let interior = PlateCalibration {
        gain: 0.01,
        tilt_x: 0.001,
        tilt_z: -0.002,
        torsion: -0.03,
    };
    c.result.segments[0].plate_calibration = interior;
    let f = c.assess();
    let k = check(&f, "calibration_at_bound");
    assert_eq!(k.status, Verdict::Pass);
    assert_eq!(k.coordinate.as_deref(), Some("calibration_torsion"));
    assert!((k.value - 0.03 / c.settings.calibration_bound[3]).abs() < 1e-12);
    // The torsion held at its bound (a second segment, as the pipeline's long windows).
    let mut second = c.result.segments[0].clone();
    second.plate_calibration.torsion = -c.settings.calibration_bound[3];
    c.result.segments.push(second);
    let f = c.assess();
    let k = check(&f, "calibration_at_bound");
    assert_eq!(k.status, Verdict::Warn);
    assert_eq!(k.coordinate.as_deref(), Some("calibration_torsion"));
    assert!(
        k.detail.as_deref().unwrap().contains("torsion -50.000 mm"),
        "{k:?}"
    );
    assert_eq!(f.verdict, Verdict::Warn);
    c.settings.fidelity.calibration_at_bound = Severity::Fail;
    assert_eq!(c.assess().verdict, Verdict::Fail);
    // A component that is not estimated (bound 0) never counts.
    c.settings.calibration_bound[3] = 0.0;
    let k = check(&c.assess(), "calibration_at_bound").clone();
    assert_eq!(k.coordinate.as_deref(), Some("calibration_gain"));
    assert_eq!(k.status, Verdict::Pass);
}

#[test]
fn optimizer_budget_divergence_and_residuals() {
    let mut c = case();
    c.result.optimizer.status = Status::MaxEvaluations;
    let f = c.assess();
    assert_eq!(flagged(&f), ["optimizer_not_converged"]);
    assert_eq!(f.verdict, Verdict::Warn);
    c.settings.fidelity.optimizer_not_converged = Severity::Ignore;
    assert_eq!(c.assess().verdict, Verdict::Pass);

    let mut c = case();
    c.result.diverged_at = Some(30);
    let f = c.assess();
    assert_eq!(check(&f, "diverged").status, Verdict::Fail);
    assert!(
        check(&f, "diverged")
            .detail
            .as_deref()
            .unwrap()
            .contains("frame 30")
    );

    let mut c = case();
    c.result.residual_after[10][4] = -2e-6;
    let f = c.assess();
    let r = check(&f, "residual_after");
    assert_eq!((r.status, r.value), (Verdict::Fail, 2e-6));
    c.result.residual_after[10][4] = f64::NAN;
    assert_eq!(check(&c.assess(), "residual_after").status, Verdict::Fail);
}

#[test]
fn a_non_finite_motion_fails() {
    let mut c = case();
    let i = c.coord("knee_angle_r");
    let nq = c.model.nq();
    c.result.q[40 * nq + i] = f64::NAN;
    let f = c.assess();
    assert_eq!(check(&f, "rotation_rms_change").status, Verdict::Fail);
    assert_eq!(
        check(&f, "rotation_max_change").coordinate.as_deref(),
        Some("knee_angle_r")
    );
}

#[test]
fn limits_are_configurable_and_validated() {
    let mut c = case();
    c.change("hip_flexion_r", 0..NF, 0.5f64.to_radians());
    assert_eq!(c.assess().verdict, Verdict::Pass);
    c.settings.fidelity.rotation_rms_change = Limits::new(0.1f64.to_radians(), 0.3f64.to_radians());
    assert_eq!(c.assess().verdict, Verdict::Fail);
    c.settings.fidelity.rotation_rms_change = Limits::new(0.3, 0.1);
    let e = assess(&c.model, &c.measured, &c.tracked, &c.result, &c.settings).unwrap_err();
    assert!(
        e.to_string().contains("fidelity.rotation_rms_change"),
        "{e}"
    );
    assert!(c.settings.validate().is_err());
    // Shapes are checked, not assumed.
    let c = case();
    assert!(
        assess(
            &c.model,
            &c.measured[1..],
            &c.tracked,
            &c.result,
            &c.settings
        )
        .is_err()
    );
    assert!(
        assess(
            &c.model,
            &c.measured,
            &c.tracked[1..],
            &c.result,
            &c.settings
        )
        .is_err()
    );
}

#[test]
fn settings_read_from_toml_with_the_defaults_for_what_is_not_given() {
    let s: crate::pipeline::PipelineSettings = toml::from_str(
        "[rea.fidelity]\nrotation_rms_change = { warn = 0.01, fail = 0.02 }\ndiverged = \"warn\"\n",
    )
    .unwrap();
    let f = &s.rea.fidelity;
    assert_eq!(f.rotation_rms_change, Limits::new(0.01, 0.02));
    assert_eq!(f.diverged, Severity::Warn);
    assert_eq!(f.marker_rms, FidelitySettings::default().marker_rms);
    assert!(
        toml::from_str::<crate::pipeline::PipelineSettings>("[rea.fidelity]\nbogus = 1\n").is_err()
    );
}
