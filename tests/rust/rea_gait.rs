//! REA on the built-in model walking the built-in gait cycle (synthetic truth made without
//! the REA code path): noise-free consistent input comes back as the truth (issue 3 item 9:
//! coordinates within 1e-4 rad and 0.1 mm, joint moments within 0.5 % of their peak),
//! residuals vanish, and an added offset is recovered.

use rea_core::builtin::full_body;
use rea_core::model::{CoordinateKind, Model};
use rea_core::rea::solve::no_observer;
use rea_core::rea::{
    ContactInput, OptimizeMode, QuinticHermiteMotion, ReaResult, ReaSettings, TrialInputs, solve,
};
use rea_core::synth::{SynthSettings, SyntheticTrial, synthesize};

fn inputs_from(trial: &SyntheticTrial, frames: std::ops::Range<usize>) -> TrialInputs {
    let nq = trial.nq();
    let nm = trial.n_markers();
    let r = |v: &[f64], w: usize| v[frames.start * w..frames.end * w].to_vec();
    TrialInputs {
        time: trial.time[frames.clone()].to_vec(),
        q: r(&trial.q, nq),
        qd: r(&trial.qd, nq),
        qdd: r(&trial.qdd, nq),
        contacts: trial
            .contacts
            .iter()
            .map(|c| ContactInput {
                name: c.name.clone(),
                segment: c.segment,
                on: c.on[frames.clone()].to_vec(),
                force: c.force[frames.clone()].to_vec(),
                point: c.point[frames.clone()].to_vec(),
                moment: c.moment[frames.clone()].to_vec(),
            })
            .collect(),
        markers: r(&trial.markers, nm * 3),
    }
}

fn run(model: &Model, inputs: &TrialInputs, mode: OptimizeMode) -> ReaResult {
    let motion =
        QuinticHermiteMotion::new(&inputs.time, &inputs.q, &inputs.qd, &inputs.qdd, model.nq());
    let settings = ReaSettings {
        optimize: mode,
        ..Default::default()
    };
    solve(model, inputs, &motion, &settings, &mut no_observer()).expect("solve")
}

fn check_truth(
    model: &Model,
    trial: &SyntheticTrial,
    inputs: &TrialInputs,
    res: &ReaResult,
    frames: std::ops::Range<usize>,
    what: &str,
) {
    let nq = model.nq();
    let nf = inputs.n_frames();
    for (i, c) in model.coordinates.iter().enumerate() {
        let err = (0..nf)
            .map(|k| (res.q[k * nq + i] - inputs.q[k * nq + i]).abs())
            .fold(0.0, f64::max);
        let tol = match c.kind {
            CoordinateKind::Rotational => 1e-4,
            CoordinateKind::Translational => 1e-4,
        };
        assert!(err < tol, "{what}: {} max error {err:e}", c.name);
    }
    // Joint moments vs the truth's, non-root coordinates, 0.5 % of each one's peak.
    let roots = model.root_coordinates();
    for i in (0..nq).filter(|i| !roots.contains(i)) {
        let peak = frames
            .clone()
            .map(|k| trial.tau[k * nq + i].abs())
            .fold(0.0, f64::max);
        let err = (0..nf)
            .map(|k| (res.moments[k * nq + i] - trial.tau[(frames.start + k) * nq + i]).abs())
            .fold(0.0, f64::max);
        assert!(
            err <= 5e-3 * peak.max(1.0),
            "{what}: {} moment error {err:.4} Nm vs peak {peak:.2}",
            model.coordinates[i].name
        );
    }
    let worst = res
        .residual_after
        .iter()
        .flat_map(|r| r.iter())
        .fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(worst < 1e-6, "{what}: residual after {worst:e}");
}

#[test]
fn noise_free_gait_returns_the_truth() {
    let model = full_body(1.75, 72.0).expect("model");
    let trial = synthesize(&model, &SynthSettings::default()).expect("synth");
    let frames = 0..133; // one 1.1 s cycle at 120 Hz
    let inputs = inputs_from(&trial, frames.clone());
    for mode in [OptimizeMode::Pelvis, OptimizeMode::Full] {
        let res = run(&model, &inputs, mode);
        eprintln!(
            "{mode:?}: {} evaluations, {:.3} s optimise, cost {:.3e} -> {:.3e}",
            res.optimizer.evaluations,
            res.timings.optimize,
            res.optimizer.initial_cost,
            res.optimizer.final_cost
        );
        check_truth(
            &model,
            &trial,
            &inputs,
            &res,
            frames.clone(),
            &format!("{mode:?}"),
        );
    }
}

#[test]
fn offset_is_recovered_on_gait() {
    let model = full_body(1.75, 72.0).expect("model");
    let offset = [0.015, 0.0, -0.01];
    let trial = synthesize(
        &model,
        &SynthSettings {
            offset,
            ..Default::default()
        },
    )
    .expect("synth");
    let inputs = inputs_from(&trial, 0..133);
    let res = run(&model, &inputs, OptimizeMode::Pelvis);
    // The synthetic offset is added to the markers; REA estimates the offset to add to the
    // measured markers to put them back: the negative.
    for k in 0..3 {
        assert!(
            (res.offset[k] + offset[k]).abs() < 1e-3,
            "estimated {:?} for a true offset {offset:?}",
            res.offset
        );
    }
}
