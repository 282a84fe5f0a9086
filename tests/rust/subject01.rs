//! The lab pipeline on real data: OpenSim's Gait2354 subject01 (`../shared/data`, skipped
//! with a visible reason when absent), against OpenSim 4.6's own inverse dynamics: the tests
//! particular to this dataset. IK, ID and REA against OpenSim on every dataset, this one
//! included, are tests/rust/datasets.rs.
//!
//! Oracle: `opensim-outputs/ResultsInverseDynamics/inverse_dynamics.sto`, OpenSim's
//! InverseDynamicsTool run with `subject01_Setup_InverseDynamics.xml` on OpenSim's IK
//! (`subject01_walk1_ik.mot`, 6 Hz). rea gets the same IK through `LabTrial::coordinates`
//! (what `rea run --kinematics` does) and its standard inverse dynamics is compared column
//! by column. The rigid-body dynamics alone agree with OpenSim to ~1e-12 on identical
//! q, q̇, q̈ (tests/python/test_osim_opensim.py); what remains here is the processing of the
//! kinematics (filter, padding, derivatives), so the tolerances are relative to each
//! column's RMS and their reasons are written beside them.

use std::path::Path;

use rea_core::io::external_loads::ExternalLoads;
use rea_core::io::osim::read_osim;
use rea_core::io::storage::Table;
use rea_core::model::Model;
use rea_core::pipeline::load::{
    ik_coordinate_tasks, ik_task_weights, read_coordinates, read_lab_trial, with_coordinates,
};
use rea_core::pipeline::{LabTrial, PipelineSettings, Window, run};
use rea_core::rea::OptimizeMode;
use rea_core::rea::solve::no_observer;

#[path = "common/shared.rs"]
mod shared;
use shared::shared_dir;

fn trial_on_opensim_ik(d: &Path) -> (Model, LabTrial) {
    let (model, lab, _) = trial_with_markers(d);
    let ik = read_coordinates(&model, &d.join("subject01_walk1_ik.mot")).expect("ik");
    assert!(ik.missing.is_empty(), "IK lacks {:?}", ik.missing);
    (model, with_coordinates(lab, &ik))
}

/// The model, the marker trial with its reactions, and the lab's IK set-up file.
fn trial_with_markers(d: &Path) -> (Model, LabTrial, std::path::PathBuf) {
    let model = read_osim(&d.join("subject01_simbody.osim"))
        .expect("osim")
        .model;
    let loads = ExternalLoads::read(&d.join("subject01_walk1_grf.xml")).expect("loads");
    let lab = read_lab_trial(
        &model,
        &d.join("subject01_walk1.trc"),
        &d.join("subject01_walk1_grf.mot"),
        &loads,
    )
    .expect("trial");
    (model, lab, d.join("subject01_Setup_IK.xml"))
}

fn settings(window: (f64, f64)) -> PipelineSettings {
    let mut s = PipelineSettings {
        window: Window::Range {
            start: window.0,
            end: window.1,
        },
        ..Default::default()
    };
    s.rea.optimize = OptimizeMode::Pelvis;
    s.rea.estimate_offset = false;
    s
}

/// OpenSim's ID column `name` at `t` (linear interpolation).
fn opensim_at(id: &Table, name: &str, t: f64) -> f64 {
    let c = id.column(name).expect("column");
    let k = id
        .time
        .partition_point(|x| *x <= t)
        .clamp(1, id.time.len() - 1);
    let w = (t - id.time[k - 1]) / (id.time[k] - id.time[k - 1]);
    c[k - 1] + w * (c[k] - c[k - 1])
}

fn rms(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0), |(s, n), x| (s + x * x, n + 1));
    (s / n as f64).sqrt()
}

#[test]
fn default_pipeline_residuals_are_opensims() {
    // rea's defaults (4th-order filter, 50 Hz reactions, 20 N threshold) on OpenSim's IK:
    // the residual force RMS over RRA's window equals what OpenSim's ID leaves within 12 %
    // (measured 1-8 %); before the uniform time base it was 27-48 N against 11-25 N.
    let Some(d) = shared_dir() else { return };
    let (model, lab) = trial_on_opensim_ik(&d);
    let id = Table::read(&d.join("opensim-outputs/ResultsInverseDynamics/inverse_dynamics.sto"))
        .expect("OpenSim ID");
    let res = run(
        &model,
        &lab,
        None,
        &settings((0.75, 1.25)),
        &mut no_observer(),
    )
    .expect("pipeline");
    let r = &res.rea;
    for (j, name) in ["pelvis_tx_force", "pelvis_ty_force", "pelvis_tz_force"]
        .iter()
        .enumerate()
    {
        let ours = rms(r.residual_before.iter().map(|w| w[j]));
        let theirs = rms(r.time.iter().map(|t| opensim_at(&id, name, *t)));
        eprintln!("{name}: rea {ours:.2} N, OpenSim {theirs:.2} N");
        assert!(
            (ours - theirs).abs() < 0.12 * theirs,
            "{name}: {ours} vs {theirs}"
        );
    }
}

#[test]
fn full_search_keeps_every_initial_joint_angle_near_its_measurement() {
    // Issue 12, symptom 3: `--optimize full` on subject01 started lumbar_rotation 35 deg
    // from OpenSim's IK (a weakly observed coordinate: only the torso markers, weight 1, see
    // it), decaying over 0.4 s. The initial-state prior (ReaSettings::initial_state_sd) ties
    // the start to the measured state. Measured with it: lumbar_rotation 0.05 deg (0.4-1.6 s)
    // and 6.4 deg (0.5-2.0 s) at the first frame. Checked here: every joint angle (the pelvis
    // is the whole-body drift, the open part of the issue) within 10 deg at the first frame.
    let Some(d) = shared_dir() else { return };
    let (model, lab, setup) = trial_with_markers(&d);
    let w = ik_task_weights(&model, &setup).expect("weights");
    let roots = model.root_coordinates();
    let nq = model.nq();
    for window in [(0.4, 1.6), (0.5, 2.0)] {
        let mut s = settings(window);
        s.rea.optimize = OptimizeMode::Full;
        s.rea.estimate_offset = true;
        s.ik.coordinate_tasks = ik_coordinate_tasks(&model, &setup).expect("tasks");
        let res = run(&model, &lab, Some(&w), &s, &mut no_observer()).expect("pipeline");
        let a = res.window[0];
        for (i, c) in model.coordinates().iter().enumerate() {
            if roots.contains(&i) {
                continue;
            }
            let d0 = (res.rea.q[i] - res.q_filtered[a * nq + i]).to_degrees();
            eprintln!("{window:?} {:20} start change {d0:.2} deg", c.name);
            assert!(
                d0.abs() < 10.0,
                "{window:?} {}: {d0} deg at the start",
                c.name
            );
        }
    }
}

#[test]
fn issue_12_windows_track_opensims_ik_in_both_modes() {
    // Issue 12 "Done when": subject01 0.4-1.6 s and 0.5-2.0 s, `pelvis` and `full`, rea's
    // defaults with the lab's IK set-up (marker weights, coordinate tasks): every angle,
    // pelvis included, within 1.0 deg RMS and 3 deg max of OpenSim's IK
    // (`subject01_walk1_ik.mot`, the independent measurement; it covers 0.4-1.6 s, RRA's
    // window: beyond it, of rea's unfiltered IK, which is within 0.015 deg of OpenSim's
    // where both exist, tests/rust/datasets.rs), and the pelvis origin within 3 mm RMS of rea's filtered IK net of
    // the estimated offset, on every axis. Measured (session 8, torsion bound 5 cm): worst
    // angle 0.48 deg RMS / 1.88 deg max (0.4-1.6 s, ankle_angle_r: mostly the 6 Hz filter
    // REA tracks), 0.69 / 1.88 deg (0.5-2.0 s, pelvis_rotation / ankle_angle_r); pelvis
    // origin 1.6 / 1.5 / 2.1 mm and 2.3 / 2.5 / 2.3 mm (`full` within 0.15 mm). With the
    // torsion bound at 2 cm (before) the lateral change at 0.5-2.0 s was 3.01 / 3.06 mm.
    let Some(d) = shared_dir() else { return };
    let (model, lab, setup) = trial_with_markers(&d);
    let osim_ik = read_coordinates(&model, &d.join("subject01_walk1_ik.mot")).expect("ik");
    let w = ik_task_weights(&model, &setup).expect("weights");
    let nq = model.nq();
    let mut failures = Vec::new();
    for window in [(0.4, 1.6), (0.5, 2.0)] {
        for mode in [OptimizeMode::Pelvis, OptimizeMode::Full] {
            let mut s = PipelineSettings {
                window: Window::Range {
                    start: window.0,
                    end: window.1,
                },
                ..Default::default()
            };
            s.rea.optimize = mode;
            s.ik.coordinate_tasks = ik_coordinate_tasks(&model, &setup).expect("tasks");
            let res = run(&model, &lab, Some(&w), &s, &mut no_observer()).expect("pipeline");
            let r = &res.rea;
            let (mut worst_rms, mut worst_max) = ((0.0f64, ""), (0.0f64, ""));
            for (i, c) in model.coordinates().iter().enumerate() {
                if c.locked || c.kind != rea_core::model::CoordinateKind::Rotational {
                    continue;
                }
                let d: Vec<f64> = r
                    .time
                    .iter()
                    .enumerate()
                    .map(|(k, t)| {
                        let reference = match osim_ik.time.iter().position(|s| (s - t).abs() < 1e-3)
                        {
                            Some(j) => osim_ik.q[j * nq + i],
                            None => res.ik.q[(res.window[0] + k) * nq + i],
                        };
                        (r.q[k * nq + i] - reference).to_degrees()
                    })
                    .collect();
                let rms = rms(d.iter().copied());
                let max = d.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                if rms > worst_rms.0 {
                    worst_rms = (rms, &c.name);
                }
                if max > worst_max.0 {
                    worst_max = (max, &c.name);
                }
            }
            let net = r.root_change_net_of_offset.map(|v| v * 1e3);
            eprintln!(
                "{window:?} {mode:?}: worst angle {:.2} deg RMS ({}), {:.2} deg max ({}); pelvis net of the offset {net:.2?} mm; verdict {:?}",
                worst_rms.0, worst_rms.1, worst_max.0, worst_max.1, res.fidelity.verdict
            );
            if worst_rms.0 > 1.0 || worst_max.0 > 3.0 {
                failures.push(format!(
                    "{window:?} {mode:?}: {:.2} deg RMS ({}), {:.2} deg max ({})",
                    worst_rms.0, worst_rms.1, worst_max.0, worst_max.1
                ));
            }
            if net.iter().any(|v| *v > 3.0) {
                failures.push(format!("{window:?} {mode:?}: pelvis {net:.2?} mm"));
            }
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}
