//! Model adjustment on real data (issue 16): OpenSim's Gait2354 subject01 (`../shared/data`,
//! skipped with a visible reason when absent), rea's total-mass and torso-COM estimate beside
//! OpenSim 4.6 RRA's (its log's recommended mass change -0.414 kg and
//! `subject01_simbody_adjusted.osim`), with the standard residuals and REA's kinematic
//! change on each model. The numbers printed are docs/subject01.md's "Model adjustment".

#![allow(clippy::unwrap_used)] // tests: a failed unwrap is a failed test

use rea_core::adjust::{AdjustMode, AdjustSettings, Estimate, adjust_from_observations};
use rea_core::io::external_loads::ExternalLoads;
use rea_core::io::osim::read_osim;
use rea_core::model::{CoordinateKind, Model};
use rea_core::pipeline::load::{read_coordinates, read_lab_trial, with_coordinates};
use rea_core::pipeline::{PipelineResult, PipelineSettings, Window, run};
use rea_core::rea::OptimizeMode;
use rea_core::rea::solve::no_observer;

#[path = "common/shared.rs"]
mod shared;
use shared::shared_dir;

/// RRA's recommended mass change in its log for this set-up (README of the shared data).
const RRA_MASS_CHANGE_KG: f64 = -0.414;

fn rms(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x * x, n + 1));
    (s / n.max(1) as f64).sqrt()
}

fn settings(mode: AdjustMode) -> PipelineSettings {
    // RRA's window (subject01_Setup_RRA.xml), the settings of tests/rust/subject01.rs.
    let mut s = PipelineSettings {
        window: Window::Range {
            start: 0.75,
            end: 1.25,
        },
        ..Default::default()
    };
    s.rea.optimize = OptimizeMode::Pelvis;
    s.rea.estimate_offset = false;
    s.rea.adjust_model = AdjustSettings {
        mode,
        ..Default::default()
    };
    s
}

fn residual_rms(r: &[[f64; 6]]) -> [f64; 6] {
    std::array::from_fn(|j| rms(r.iter().map(|x| x[j])))
}

/// RMS kinematic change of REA (deg over the rotational coordinates, mm over the pelvis
/// translations).
fn change(model: &Model, res: &PipelineResult) -> (f64, f64) {
    let c = &res.rea.rms_change;
    let rot = rms((0..model.nq())
        .filter(|&i| model.coordinates()[i].kind == CoordinateKind::Rotational)
        .map(|i| c[i].to_degrees()));
    let tr = rms((0..model.nq())
        .filter(|&i| model.coordinates()[i].kind == CoordinateKind::Translational)
        .map(|i| c[i] * 1e3));
    (rot, tr)
}

fn torso(m: &Model) -> rea_core::spatial::Vec3 {
    m.segments()[m.segment_id("torso").unwrap().0].com
}

#[test]
fn subject01_rea_estimate_beside_rra() {
    let Some(d) = shared_dir() else { return };
    let model = read_osim(&d.join("subject01_simbody.osim")).unwrap().model;
    let rra = read_osim(&d.join("subject01_simbody_adjusted.osim"))
        .unwrap()
        .model;
    let loads = ExternalLoads::read(&d.join("subject01_walk1_grf.xml")).unwrap();
    let lab = read_lab_trial(
        &model,
        &d.join("subject01_walk1.trc"),
        &d.join("subject01_walk1_grf.mot"),
        &loads,
    )
    .unwrap();
    let ik = read_coordinates(&model, &d.join("subject01_walk1_ik.mot")).unwrap();
    let lab = with_coordinates(lab, &ik);
    let plain = run(
        &model,
        &lab,
        None,
        &settings(AdjustMode::None),
        &mut no_observer(),
    )
    .unwrap();
    let obs = rea_core::pipeline::adjust::observations_from_result(
        &model,
        &plain,
        &lab.time,
        &settings(AdjustMode::None),
    )
    .unwrap();
    // The standard residuals with RRA's model: its estimate's "before".
    let with_model = |m: &Model, mode: AdjustMode| -> Estimate {
        let s = AdjustSettings {
            mode,
            ..Default::default()
        };
        adjust_from_observations(m, &obs, &s, &mut Vec::new())
            .unwrap()
            .0
            .estimate
    };
    let rra_res = with_model(&rra, AdjustMode::Com).residual_before;
    let t0 = torso(&model);
    let tr = torso(&rra);
    let dm_rea = rea_core::adjust::rra_mass_change(
        &model,
        &with_model(&model, AdjustMode::Com).residual_before,
    );
    eprintln!(
        "model: total mass {:.3} kg, torso COM ({:.1}, {:.1}, {:.1}) mm",
        model.total_mass(),
        t0.x * 1e3,
        t0.y * 1e3,
        t0.z * 1e3
    );
    eprintln!(
        "RRA: recommended mass change {RRA_MASS_CHANGE_KG} kg (rea's mean FY residual / g on this window: {dm_rea:.3} kg); torso COM change ({:.1}, {:.1}, {:.1}) mm",
        (tr.x - t0.x) * 1e3,
        (tr.y - t0.y) * 1e3,
        (tr.z - t0.z) * 1e3
    );
    let fmt = |r: [f64; 6]| {
        r.iter()
            .map(|v| format!("{v:6.2}"))
            .collect::<Vec<_>>()
            .join(" ")
    };
    let before = residual_rms(&with_model(&model, AdjustMode::Com).residual_before);
    eprintln!("standard residual RMS FX FY FZ (N) MX MY MZ (N m), pelvis origin");
    eprintln!("  model            {}", fmt(before));
    eprintln!("  RRA-adjusted     {}", fmt(residual_rms(&rra_res)));
    let (c0r, c0t) = change(&model, &plain);
    let rra_run = run(
        &rra,
        &lab,
        None,
        &settings(AdjustMode::None),
        &mut no_observer(),
    )
    .unwrap();
    let (cr_r, cr_t) = change(&rra, &rra_run);
    eprintln!(
        "REA kinematic change RMS: model {c0r:.3} deg / {c0t:.2} mm; RRA-adjusted {cr_r:.3} deg / {cr_t:.2} mm"
    );
    for mode in [AdjustMode::Com, AdjustMode::MassCom, AdjustMode::Mass] {
        let res = run(&model, &lab, None, &settings(mode), &mut no_observer()).unwrap();
        let adj = res.model_adjustment.as_ref().unwrap();
        let j = adj.to_json(&model);
        let m = &j["total_mass_kg"];
        let adjusted = res.adjusted_model.as_ref().unwrap();
        let c = torso(adjusted);
        let se = &j["segments"]["torso"]["com_m"]["se"];
        let se_mm = |i: usize| se[i].as_f64().map_or(f64::NAN, |v| v * 1e3);
        let after = residual_rms(&adj.estimate.residual_after);
        let (cr, ct) = change(adjusted, &res);
        eprintln!(
            "rea {}: total mass {:.3} -> {:.3} kg (SE {:.3}); torso COM change ({:.1}, {:.1}, {:.1}) mm, SE ({:.1}, {:.1}, {:.1}); residual RMS {}; REA change {cr:.3} deg / {ct:.2} mm; {} unidentifiable; {:.1} ms",
            mode.as_str(),
            m["before"].as_f64().unwrap(),
            m["after"].as_f64().unwrap(),
            m["se"].as_f64().unwrap(),
            (c.x - t0.x) * 1e3,
            (c.y - t0.y) * 1e3,
            (c.z - t0.z) * 1e3,
            se_mm(0),
            se_mm(1),
            se_mm(2),
            fmt(after),
            adj.estimate.unidentifiable.len(),
            adj.seconds * 1e3,
        );
        // The weighted least squares never leaves a larger weighted residual of the rows it
        // fits (the integral form's interval means) than the model. The frame-by-frame
        // residual printed above is not what is fitted: it may grow a little (FY, FZ here).
        let [rss0, rss1] = adj.estimate.fit_rss;
        assert!(
            rss1 <= rss0 * (1.0 + 1e-9),
            "{}: fitted rows' weighted RSS {rss1} vs {rss0} at the model",
            mode.as_str()
        );
        let _ = before;
        assert!(adj.applied);
    }
}
