//! Model adjustment (issue 16, `rea_core::adjust`): the inertial regressor against RNEA and
//! finite differences; recovery of a wrong torso mass and centre of mass from synthetic
//! truth through the whole lab pipeline, and what the adjustment does to REA's result.

#![allow(clippy::unwrap_used)] // tests: a failed unwrap is a failed test

use rea_core::adjust::regressor::{N_PARAMS, apply, segment_regressors, standard_parameters};
use rea_core::adjust::{AdjustMode, AdjustSettings};
use rea_core::builtin::full_body;
use rea_core::data::Data;
use rea_core::dynamics::{ground_wrench, rnea};
use rea_core::model::{CoordinateKind, Model};
use rea_core::pipeline::{PipelineResult, PipelineSettings, Window, run};
use rea_core::rea::solve::no_observer;
use rea_core::spatial::Vec3;
use rea_core::synth::{SynthSettings, SyntheticTrial, synthesize};
use rea_core::testing::{random_state, random_tree};

fn regressor_wrench(
    model: &Model,
    data: &mut Data,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
) -> [f64; 6] {
    let mut y = vec![[[0.0; N_PARAMS]; 6]; model.n_segments()];
    segment_regressors(model, data, q, qd, qdd, &mut y);
    let mut w = [0.0; 6];
    for (s, ys) in y.iter().enumerate() {
        let sg = &model.segments()[s];
        let pi = standard_parameters(sg.mass, &sg.com, &sg.inertia);
        let ws = apply(ys, &pi);
        for i in 0..6 {
            w[i] += ws[i];
        }
    }
    w
}

/// `Σ Y_s π_s` is RNEA's root wrench (the wrench the ground supplies through the root
/// joints), on random trees and on the built-in model. Tolerance 1e-9 relative: round-off.
#[test]
fn regressor_times_parameters_is_the_rnea_root_wrench() {
    let mut models: Vec<Model> = (0..6)
        .map(|seed| random_tree(seed, 7, seed % 2 == 0, true).unwrap())
        .collect();
    models.push(full_body(1.75, 72.0).unwrap());
    for (i, model) in models.iter().enumerate() {
        let mut data = Data::new(model);
        for seed in 0..4 {
            let (q, qd, qdd) = random_state(model, 100 + seed);
            let w = regressor_wrench(model, &mut data, &q, &qd, &qdd);
            rnea(model, &mut data, &q, &qd, &qdd, &[]);
            let g = ground_wrench(&data);
            let want = [g.f.x, g.f.y, g.f.z, g.n.x, g.n.y, g.n.z];
            let scale = want.iter().map(|v| v.abs()).fold(1.0, f64::max);
            for k in 0..6 {
                assert!(
                    (w[k] - want[k]).abs() < 1e-9 * scale,
                    "model {i} state {seed} row {k}: regressor {} vs rnea {}",
                    w[k],
                    want[k]
                );
            }
        }
    }
}

/// Each mass and COM column of the regressor equals the central finite difference of RNEA's
/// root wrench under a change of that segment's mass (centre of mass and inertia about it
/// kept) or centre of mass. Tolerance 1e-6 relative: O(h²) truncation at h = 1e-4.
#[test]
fn regressor_columns_are_finite_differences_of_rnea() {
    let model = full_body(1.75, 72.0).unwrap();
    let mut data = Data::new(&model);
    let (q, qd, qdd) = random_state(&model, 7);
    let mut y = vec![[[0.0; N_PARAMS]; 6]; model.n_segments()];
    segment_regressors(&model, &mut data, &q, &qd, &qdd, &mut y);
    let root = |m: &Model| {
        let mut d = Data::new(m);
        rnea(m, &mut d, &q, &qd, &qdd, &[]);
        let g = ground_wrench(&d);
        [g.f.x, g.f.y, g.f.z, g.n.x, g.n.y, g.n.z]
    };
    let h = 1e-4;
    let check = |what: &str, wp: [f64; 6], wm: [f64; 6], want: [f64; 6]| {
        for k in 0..6 {
            let fd = (wp[k] - wm[k]) / (2.0 * h);
            assert!(
                (fd - want[k]).abs() < 1e-6 * want[k].abs().max(1.0),
                "{what} row {k}: fd {fd} vs regressor {}",
                want[k]
            );
        }
    };
    for s in [
        model.segment_id("torso").unwrap(),
        model.segment_id("femur_r").unwrap(),
    ] {
        let sg = model.segments()[s.0].clone();
        // Mass (COM and inertia about it fixed).
        let p = model
            .with_segment_inertia(s, sg.mass + h, sg.com, sg.inertia)
            .unwrap();
        let m = model
            .with_segment_inertia(s, sg.mass - h, sg.com, sg.inertia)
            .unwrap();
        let (wp, wm) = (root(&p), root(&m));
        let d0 = standard_parameters(sg.mass, &sg.com, &sg.inertia);
        let d1 = standard_parameters(sg.mass + 1.0, &sg.com, &sg.inertia);
        let dpi: [f64; N_PARAMS] = std::array::from_fn(|j| d1[j] - d0[j]);
        check(&format!("{} mass", sg.name), wp, wm, apply(&y[s.0], &dpi));
        // COM x.
        let dc = Vec3::new(h, 0.0, 0.0);
        let (wp, wm) = (
            root(
                &model
                    .with_segment_inertia(s, sg.mass, sg.com + dc, sg.inertia)
                    .unwrap(),
            ),
            root(
                &model
                    .with_segment_inertia(s, sg.mass, sg.com - dc, sg.inertia)
                    .unwrap(),
            ),
        );
        let pp = standard_parameters(sg.mass, &(sg.com + dc), &sg.inertia);
        let pm = standard_parameters(sg.mass, &(sg.com - dc), &sg.inertia);
        let dpi: [f64; N_PARAMS] = std::array::from_fn(|j| (pp[j] - pm[j]) / (2.0 * h));
        check(&format!("{} com x", sg.name), wp, wm, apply(&y[s.0], &dpi));
    }
}

/// Torso mass (and inertia) +12 %, torso COM 3 cm anterior (+x of the torso frame): the
/// wrong model of issue 16's "Done when".
pub fn wrong_model(truth: &Model) -> Model {
    let s = truth.segment_id("torso").unwrap();
    let sg = &truth.segments()[s.0];
    truth
        .with_segment_inertia(
            s,
            sg.mass * 1.12,
            sg.com + Vec3::new(0.03, 0.0, 0.0),
            sg.inertia * 1.12,
        )
        .unwrap()
}

struct Outcome {
    total_mass: f64,
    torso_com: [f64; 3],
    /// RMS over frames and rotational coordinates of REA's q minus the truth, rad.
    kinematic_error: f64,
    /// RMS over frames and non-root coordinates of REA's moments minus the truth, N m.
    moment_error: f64,
    /// As `kinematic_error`, of the standard pipeline's kinematics (IK, filtered), rad: what
    /// REA starts from.
    standard_kinematic_error: f64,
}

/// The lab pipeline on `trial` with `model` and `settings`.
fn run_on(model: &Model, trial: &SyntheticTrial, settings: &PipelineSettings) -> PipelineResult {
    run(
        model,
        &trial.lab_trial(),
        None,
        settings,
        &mut no_observer(),
    )
    .unwrap()
}

fn analyse(
    model: &Model,
    truth: &Model,
    trial: &SyntheticTrial,
    mode: AdjustMode,
) -> (PipelineResult, Outcome) {
    let mut settings = PipelineSettings {
        window: Window::Cycle,
        ..Default::default()
    };
    settings.rea.adjust_model = AdjustSettings {
        mode,
        ..Default::default()
    };
    let res = run_on(model, trial, &settings);
    let adj = res.model_adjustment.as_ref().unwrap();
    let j = adj.to_json(model);
    let total_mass = j["total_mass_kg"]["after"].as_f64().unwrap();
    let c = &j["segments"]["torso"]["com_m"]["after"];
    let torso_com = [0, 1, 2].map(|i| c[i].as_f64().unwrap());
    let nq = truth.nq();
    let [a, _] = res.window;
    let root = truth.root_coordinates();
    let (mut ek, mut nk, mut em, mut nm, mut es) = (0.0, 0usize, 0.0, 0usize, 0.0);
    for k in 0..res.rea.time.len() {
        for i in 0..nq {
            let t = trial.q[(a + k) * nq + i];
            if truth.coordinates()[i].kind == CoordinateKind::Rotational {
                ek += (res.rea.q[k * nq + i] - t).powi(2);
                es += (res.q_filtered[(a + k) * nq + i] - t).powi(2);
                nk += 1;
            }
            if !root.contains(&i) {
                em += (res.rea.moments[k * nq + i] - trial.tau[(a + k) * nq + i]).powi(2);
                nm += 1;
            }
        }
    }
    let out = Outcome {
        total_mass,
        torso_com,
        kinematic_error: (ek / nk as f64).sqrt(),
        moment_error: (em / nm as f64).sqrt(),
        standard_kinematic_error: (es / nk as f64).sqrt(),
    };
    (res, out)
}

fn recovery(noise_sd: f64, seed: u64) -> (Outcome, Outcome, Model) {
    let truth = full_body(1.75, 72.0).unwrap();
    let trial = synthesize(
        &truth,
        &SynthSettings {
            noise_sd,
            seed,
            duration: 2.2,
            ..Default::default()
        },
    )
    .unwrap();
    let wrong = wrong_model(&truth);
    let (_, without) = analyse(&wrong, &truth, &trial, AdjustMode::None);
    let (res, with) = analyse(&wrong, &truth, &trial, AdjustMode::MassCom);
    assert!(res.adjusted_model.is_some());
    let tc = truth.segments()[truth.segment_id("torso").unwrap().0].com;
    eprintln!(
        "noise {:.0} mm: total mass {:.3} kg (truth {:.3}), torso COM error ({:.2}, {:.2}, {:.2}) mm; kinematic error {:.3} -> {:.3} deg (standard pipeline {:.3}), moment error {:.3} -> {:.3} N m",
        noise_sd * 1e3,
        with.total_mass,
        truth.total_mass(),
        (with.torso_com[0] - tc.x) * 1e3,
        (with.torso_com[1] - tc.y) * 1e3,
        (with.torso_com[2] - tc.z) * 1e3,
        without.kinematic_error.to_degrees(),
        with.kinematic_error.to_degrees(),
        with.standard_kinematic_error.to_degrees(),
        without.moment_error,
        with.moment_error
    );
    (without, with, truth)
}

fn torso_com(m: &Model) -> Vec3 {
    m.segments()[m.segment_id("torso").unwrap().0].com
}

/// From the exact kinematics of the truth (no IK, no filter) the estimate is the truth to
/// the quadrature error of the integral form: the torso mass factor 1/1.12, its COM back
/// at the model's, the rest at 1. Tolerance 1e-4 (m for the COM): Simpson's rule over the
/// intervals (measured 1.2e-5 on the mass factor with the time step recovered from `q`,
/// `q̇`; the acceleration form was exact to round-off, the trapezoid 3e-3 off).
/// Two trials at different frame rates (120 and 60 Hz), pooled with
/// `Observations::append`: the estimate is the truth as for one trial (measured: mass
/// factor 6e-6 off, COM 1e-7 m). Before the observations carried their times, the time step
/// was recovered from `q`, `q̇` as one median over all frames, which cannot be right for
/// both rates (not run against that code: its observations had no times to give).
#[test]
fn trials_at_different_rates_pool_to_the_truth() {
    use rea_core::adjust::{Observations, estimate::estimate};
    let truth = full_body(1.75, 72.0).unwrap();
    let wrong = wrong_model(&truth);
    let mut obs = Observations::default();
    for rate_hz in [120.0, 60.0] {
        let trial = synthesize(
            &truth,
            &SynthSettings {
                rate_hz,
                ..Default::default()
            },
        )
        .unwrap();
        let n = trial.n_frames();
        let inputs = trial.trial_inputs(0..n);
        obs.append(Observations {
            q: inputs.q.clone(),
            qd: inputs.qd.clone(),
            qdd: inputs.qdd.clone(),
            wrench: rea_core::adjust::measured_wrenches(&inputs.contacts, 0..n),
            correlation_frames: rate_hz / 12.0,
            time: inputs.time.clone(),
            trial_starts: Vec::new(),
        });
    }
    assert_eq!(obs.trial_starts.len(), 1);
    let p = AdjustSettings::default()
        .problem(&wrong, AdjustMode::MassCom, &mut Vec::new())
        .unwrap();
    let e = estimate(&wrong, &obs, &p).unwrap();
    let tc = torso_com(&truth);
    let want = [1.0 / 1.12, 1.0, tc.x, tc.z];
    eprintln!(
        "{:?}",
        e.parameters
            .iter()
            .map(|p| (&p.name, p.value))
            .collect::<Vec<_>>()
    );
    for (p, w) in e.parameters.iter().zip(want) {
        assert!((p.value - w).abs() < 1e-3, "{}: {} vs {w}", p.name, p.value);
    }
}

#[test]
fn exact_kinematics_give_the_truth() {
    use rea_core::adjust::{Observations, estimate::estimate};
    let truth = full_body(1.75, 72.0).unwrap();
    let trial = synthesize(&truth, &SynthSettings::default()).unwrap();
    let wrong = wrong_model(&truth);
    let n = trial.n_frames();
    let inputs = trial.trial_inputs(0..n);
    let obs = Observations {
        q: inputs.q.clone(),
        qd: inputs.qd.clone(),
        qdd: inputs.qdd.clone(),
        wrench: rea_core::adjust::measured_wrenches(&inputs.contacts, 0..n),
        correlation_frames: 10.0,
        time: inputs.time.clone(),
        trial_starts: Vec::new(),
    };
    // All three COM components (the default estimates the horizontal ones only).
    let p = AdjustSettings {
        com_axes: "xyz".into(),
        ..Default::default()
    }
    .problem(&wrong, AdjustMode::MassCom, &mut Vec::new())
    .unwrap();
    let e = estimate(&wrong, &obs, &p).unwrap();
    let tc = torso_com(&truth);
    let want = [1.0 / 1.12, 1.0, tc.x, tc.y, tc.z];
    for (p, w) in e.parameters.iter().zip(want) {
        assert!((p.value - w).abs() < 1e-4, "{}: {} vs {w}", p.name, p.value);
    }
    let adjusted = rea_core::adjust::adjusted_model(&wrong, &e).unwrap();
    assert!((adjusted.total_mass() - truth.total_mass()).abs() < 1e-4);
    assert!(e.unidentifiable.is_empty(), "{:?}", e.unidentifiable);
}

/// Issue 16's "Done when" on one recovery: total mass within `mass_tol` kg, the torso COM's
/// anterior (x) and vertical (y) components within `com_tol` m, REA's joint-moment error
/// at least 30 % smaller with the adjustment.
fn check_issue_tolerances(
    without: &Outcome,
    with: &Outcome,
    truth: &Model,
    mass_tol: f64,
    com_tol: f64,
) {
    let tc = torso_com(truth);
    assert!(
        (with.total_mass - truth.total_mass()).abs() < mass_tol,
        "total mass {}",
        with.total_mass
    );
    for a in [0, 1] {
        assert!(
            (with.torso_com[a] - tc[a]).abs() < com_tol,
            "torso COM {:?} vs {tc:?}",
            with.torso_com
        );
    }
    assert!(
        with.moment_error <= 0.7 * without.moment_error,
        "moment error {} vs {} without",
        with.moment_error,
        without.moment_error
    );
}

/// Issue 16, "Done when", without noise, through the whole pipeline (IK, 6 Hz filter,
/// one gait cycle): total mass within 0.05 kg (measured 0.042), torso COM within 0.5 mm
/// anterior (0.19 mm) and vertical (held at the model's value by the default `com_axes =
/// "xz"`, which is the truth's here); REA's joint-moment error against the truth at least
/// 30 % smaller than without adjustment (4.37 -> 1.00 N m). Not met: the kinematic error
/// (see `kinematic_error_at_the_issues_tolerance`).
#[test]
fn wrong_torso_is_recovered_without_noise() {
    let (without, with, truth) = recovery(0.0, 1);
    check_issue_tolerances(&without, &with, &truth, 0.05, 0.5e-3);
}

/// Issue 16, "Done when", at 6 mm marker noise (one cycle): total mass within 0.5 kg
/// (measured 0.005), torso COM within 5 mm anterior (1.9 mm) and vertical (held at the
/// model's, see above), REA's joint-moment error at least 30 % smaller than without
/// adjustment (4.60 -> 1.86 N m) and its kinematic error not larger (0.666 -> 0.656 deg).
///
/// Regression: the estimate used the acceleration form of the whole-body equations, whose
/// regressor and residual both carry the noise of the filtered accelerations (errors in
/// the variables: a bias that more trials do not remove). The torso COM came out 23 mm
/// anterior of the truth here (35 mm for seed 1, 29 mm over 8 pooled cycles, i.e. at the
/// wrong model's value) and the moment error grew (4.6 -> 5.2 N m). Replacing only the
/// accelerations of the noise-free pipeline's observations by the noisy ones reproduced the
/// error (32, 64, 20, 12 mm for seeds 1-4); replacing the coordinates or the speeds did not
/// (below 2 and 3 mm), and IK's mean torso and lumbar angles were within 0.15 deg of the
/// truth (no lean). The integral (momentum) form (`adjust::estimate`) needs no
/// accelerations.
#[test]
fn regression_torso_com_at_6_mm_noise() {
    let (without, with, truth) = recovery(0.006, 3);
    check_issue_tolerances(&without, &with, &truth, 0.5, 5e-3);
    assert!(
        with.kinematic_error <= without.kinematic_error,
        "kinematic error {} vs {} without",
        with.kinematic_error,
        without.kinematic_error
    );
}

/// The part of issue 16's "Done when" that rea does not meet (run with `--ignored`): REA's
/// kinematic error against the truth 30 % smaller with the adjustment. Measured: 0.199 ->
/// 0.185 deg without noise, 0.666 -> 0.656 deg at 6 mm, while the standard pipeline's own
/// kinematics (IK, filtered: REA's input) are 0.185 and 0.655 deg from the truth. The
/// adjusted REA is at that floor: the model error's share of the kinematic error is all
/// removed, but it is 7 % (no noise) and 2 % (6 mm) of the total; the rest is IK and
/// filter error, which no inertial correction changes.
#[test]
#[ignore]
fn kinematic_error_at_the_issues_tolerance() {
    for (noise, seed) in [(0.0, 1), (0.006, 3)] {
        let (without, with, _) = recovery(noise, seed);
        assert!(
            with.kinematic_error <= 0.7 * without.kinematic_error,
            "noise {noise}: kinematic error {} vs {} without (standard pipeline {})",
            with.kinematic_error,
            without.kinematic_error,
            with.standard_kinematic_error
        );
    }
}

/// The standard pipeline's observations (IK, filtered; window: one gait cycle; REA not
/// run) of `trial` analysed with `model`.
fn standard_observations(model: &Model, trial: &SyntheticTrial) -> rea_core::adjust::Observations {
    let mut settings = PipelineSettings {
        window: Window::Cycle,
        ..Default::default()
    };
    // The estimate needs the standard pipeline only.
    settings.rea.optimize = rea_core::rea::OptimizeMode::None;
    let res = run_on(model, trial, &settings);
    rea_core::pipeline::adjust::observations_from_result(model, &res, &trial.time, &settings)
        .unwrap()
}

/// The wrong torso model's observations of the synthetic gait at 6 mm marker noise, one
/// cycle each, noise seeds 1-8 (computed once per test binary: about 2 s).
fn noisy_cycles() -> &'static [rea_core::adjust::Observations] {
    static CYCLES: std::sync::OnceLock<Vec<rea_core::adjust::Observations>> =
        std::sync::OnceLock::new();
    CYCLES.get_or_init(|| {
        let truth = full_body(1.75, 72.0).unwrap();
        let wrong = wrong_model(&truth);
        (1..=8)
            .map(|seed| {
                let trial = synthesize(
                    &truth,
                    &SynthSettings {
                        noise_sd: 0.006,
                        seed,
                        duration: 2.2,
                        ..Default::default()
                    },
                )
                .unwrap();
                standard_observations(&wrong, &trial)
            })
            .collect()
    })
}

/// Mean and sample standard deviation.
fn mean_sd(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, var.sqrt())
}

/// The `mass+com` estimate (defaults) of `obs` with the wrong torso model: (value, SE) of
/// the total mass (kg) and the torso COM x and z (m).
fn mass_com_with_se(wrong: &Model, obs: &rea_core::adjust::Observations) -> [(f64, f64); 3] {
    let s = AdjustSettings {
        mode: AdjustMode::MassCom,
        ..Default::default()
    };
    let (adj, _) =
        rea_core::adjust::adjust_from_observations(wrong, obs, &s, &mut Vec::new()).unwrap();
    let j = adj.to_json(wrong);
    let c = &j["segments"]["torso"]["com_m"];
    let m = &j["total_mass_kg"];
    [
        (&m["after"], &m["se"]),
        (&c["after"][0], &c["se"][0]),
        (&c["after"][2], &c["se"][2]),
    ]
    .map(|(v, e)| (v.as_f64().unwrap(), e.as_f64().unwrap()))
}

/// Per quantity of [`mass_com_with_se`] over `obs`: the seeds' sample SD of the estimate, the
/// RMS of the reported SEs and their range; printed with `label`.
fn spread_and_se(
    wrong: &Model,
    obs: impl Iterator<Item = rea_core::adjust::Observations>,
    label: &str,
) -> [(f64, f64); 3] {
    let runs: Vec<[(f64, f64); 3]> = obs.map(|o| mass_com_with_se(wrong, &o)).collect();
    let names = ["total mass (kg)", "torso COM x (m)", "torso COM z (m)"];
    std::array::from_fn(|i| {
        let est: Vec<f64> = runs.iter().map(|r| r[i].0).collect();
        let se: Vec<f64> = runs.iter().map(|r| r[i].1).collect();
        let (mean, sd) = mean_sd(&est);
        let rms_se = (se.iter().map(|x| x * x).sum::<f64>() / se.len() as f64).sqrt();
        eprintln!(
            "{label}, {}: mean {mean:.5}, seed SD {sd:.3e}, RMS SE {rms_se:.3e} (SE range {:.3e}-{:.3e}), SE / SD {:.2}",
            names[i],
            se.iter().copied().fold(f64::INFINITY, f64::min),
            se.iter().copied().fold(0.0, f64::max),
            rms_se / sd
        );
        (sd, rms_se)
    })
}

/// Frames `frames` of `obs` (one trial).
fn part(
    obs: &rea_core::adjust::Observations,
    frames: std::ops::Range<usize>,
) -> rea_core::adjust::Observations {
    let nq = obs.q.len() / obs.n_frames();
    let (a, b) = (frames.start, frames.end);
    rea_core::adjust::Observations {
        q: obs.q[a * nq..b * nq].to_vec(),
        qd: obs.qd[a * nq..b * nq].to_vec(),
        qdd: obs.qdd[a * nq..b * nq].to_vec(),
        wrench: obs.wrench[a..b].to_vec(),
        correlation_frames: obs.correlation_frames,
        time: obs.time[a..b].to_vec(),
        trial_starts: Vec::new(),
    }
}

/// Both halves of the frames of `obs` (one trial).
fn halves(obs: &rea_core::adjust::Observations) -> [rea_core::adjust::Observations; 2] {
    let n = obs.n_frames();
    [part(obs, 0..n / 2), part(obs, n / 2..n)]
}

/// The reported standard errors are the spread of the estimate over noise seeds (issue 16
/// asks for "the standard error of each estimate"): one `mass+com` estimate (defaults,
/// torso COM `xz`) per window of [`noisy_cycles`] (noise seeds 1-8); the RMS of the
/// reported SEs over the sample SD of the estimates must lie in [0.5, 2] for the total mass
/// and the torso COM x and z, on one cycle per seed, on half cycles (both halves of each
/// cycle, 16 windows of 66 frames: as subject01's 0.75-1.25 s, fewer rows than the HAC's
/// bandwidth) and on the 8 cycles pooled (SE over seed SD / sqrt(8)). The band: a sample SD
/// of 8 values is itself uncertain by about 1/sqrt(2 * 7) = 27 % (its 95 % range 0.66-1.37
/// of the true SD for normal data), and one window's SE uses that window's residuals.
/// Measured (RMS SE / SD; total mass, torso COM x, z): one cycle 1.24, 1.60, 1.86; half
/// cycles 1.96, 1.04, 0.99; pooled 1.01, 1.18, 1.18 (over seeds 1-32 in a scratch run: 1.81,
/// 1.32, 1.65; 1.74, 0.92, 0.91; 1.14, 1.05, 1.05: the mass SE is conservative, see
/// `adjust::estimate`). Regressions: the plain Bartlett HAC (before the fixed-b mean) gave
/// half cycles 1.01, 0.53, 0.51 here (0.90, 0.47, 0.47 over 32 seeds: the COM's SE half
/// the spread); before it the posterior SD with the residual variance inflated by the
/// interval length (13.9 mm for the torso COM x of one cycle against a seed spread of 1.5
/// mm). Also: one sixteenth of a cycle (8 frames, 0.8 correlation lengths) is flagged
/// `standard_errors_reliable: false` (warned, and said in report.html), half a cycle is not. About 2 s (shared with
/// `torso_com_over_several_trials_at_6_mm`).
#[test]
fn standard_errors_match_the_spread_over_noise_seeds() {
    let truth = full_body(1.75, 72.0).unwrap();
    let wrong = wrong_model(&truth);
    let cycles = noisy_cycles();
    let one = spread_and_se(&wrong, cycles.iter().cloned(), "one cycle");
    let half = spread_and_se(&wrong, cycles.iter().flat_map(halves), "half cycle");
    // The 8 cycles pooled: the SE against the SD of a mean of 8 independent estimates.
    let mut pooled = rea_core::adjust::Observations::default();
    for obs in cycles {
        pooled.append(obs.clone());
    }
    let pooled_se = mass_com_with_se(&wrong, &pooled).map(|(_, se)| se);
    for i in 0..3 {
        let ratios = [
            one[i].1 / one[i].0,
            half[i].1 / half[i].0,
            pooled_se[i] / (one[i].0 / 8f64.sqrt()),
        ];
        eprintln!("quantity {i}: SE / SD one cycle, half cycle, 8 pooled {ratios:.2?}");
        for r in ratios {
            assert!((0.5..=2.0).contains(&r), "quantity {i}: {ratios:?}");
        }
    }
    // Too short for any honest SE: flagged (and warned when applied); half a cycle is not.
    let s = AdjustSettings {
        mode: AdjustMode::MassCom,
        ..Default::default()
    };
    for (frames, reliable) in [(8, false), (cycles[0].n_frames() / 2, true)] {
        let mut warnings = Vec::new();
        let obs = part(&cycles[0], 0..frames);
        let (adj, _) =
            rea_core::adjust::adjust_from_observations(&wrong, &obs, &s, &mut warnings).unwrap();
        let j = adj.to_json(&wrong);
        assert_eq!(
            j["standard_errors_reliable"].as_bool(),
            Some(reliable),
            "{frames} frames: {}",
            j["standard_errors_reliable_note"]
        );
        let warned = warnings.iter().any(|w| w.contains("standard errors"));
        assert_eq!(warned, !reliable, "{frames} frames: {warnings:?}");
        let html = rea_core::adjust::report::html_section(&j);
        assert_eq!(
            html.contains("not meaningful"),
            !reliable,
            "{frames} frames"
        );
    }
}

/// [`rea_core::adjust::estimate::fixed_b_mean`] against its definition: the mean of the
/// Bartlett HAC estimate (kernel `1 − l / M`, `M = b T`) of the long-run variance of unit
/// white noise from its demeaned values (the residuals of a fitted mean), by Monte-Carlo
/// (2000 samples of T = 100). Tolerance 6 %: the Monte-Carlo error (about 2 %) and the
/// finite T (the formula is the T → ∞ limit at fixed b).
#[test]
fn fixed_b_mean_is_the_bartlett_hac_mean_on_white_noise() {
    use rea_core::adjust::estimate::fixed_b_mean;
    let t = 100;
    let mut rng = rea_core::rng::Rng::new(5);
    for b in [0.1, 0.5, 0.97, 1.3, 2.0] {
        let m = b * t as f64;
        let mut mean = 0.0;
        let reps = 2000;
        for _ in 0..reps {
            let e: Vec<f64> = (0..t).map(|_| rng.normal()).collect();
            let avg = e.iter().sum::<f64>() / t as f64;
            let u: Vec<f64> = e.iter().map(|x| x - avg).collect();
            let mut s = u.iter().map(|x| x * x).sum::<f64>();
            for h in 1..t {
                let k = 1.0 - h as f64 / m;
                if k <= 0.0 {
                    break;
                }
                s += 2.0 * k * (0..t - h).map(|i| u[i] * u[i + h]).sum::<f64>();
            }
            mean += s / t as f64 / reps as f64;
        }
        let want = fixed_b_mean(b);
        eprintln!("b {b}: Monte-Carlo {mean:.4}, fixed_b_mean {want:.4}");
        assert!((mean / want - 1.0).abs() < 0.06, "b {b}: {mean} vs {want}");
    }
}

/// Issue 16's torso COM at 6 mm marker noise over more data: the standard pipeline's
/// observations of 1, 2, 4 and 8 trials ([`noisy_cycles`]) pooled into one `mass+com`
/// estimate, with the COM's horizontal axes (`xz`, the default) and all three (`xyz`).
/// Checks that the anterior and lateral components are within issue 16's 5 mm (measured
/// with `xz`: 1.4, 1.6, 1.0, 0.4 mm anterior) and within 4 SE of the truth. Whether the
/// SEs are the seeds' spread (one trial and 8 pooled) is checked by
/// `standard_errors_match_the_spread_over_noise_seeds`; one trial's SE is itself noisy
/// (torso COM x 0.9-4.4 mm over the seeds), so the SEs printed here need not fall
/// steadily with more trials. The vertical (`xyz` only) is barely seen by the data and is
/// printed only. About 3 s.
/// `cargo test --release -p rea-core --test adjust -- --nocapture torso_com_over`
#[test]
fn torso_com_over_several_trials_at_6_mm() {
    use rea_core::adjust::{Observations, adjust_from_observations};
    let truth = full_body(1.75, 72.0).unwrap();
    let wrong = wrong_model(&truth);
    let tc = torso_com(&truth);
    let trials = noisy_cycles();
    for axes in ["xz", "xyz"] {
        for n in [1, 2, 4, 8] {
            let mut obs = Observations::default();
            for t in &trials[..n] {
                obs.append(t.clone());
            }
            let s = AdjustSettings {
                mode: AdjustMode::MassCom,
                com_axes: axes.into(),
                ..Default::default()
            };
            let (adj, _) = adjust_from_observations(&wrong, &obs, &s, &mut Vec::new()).unwrap();
            let j = adj.to_json(&wrong);
            let c = &j["segments"]["torso"]["com_m"];
            let err = [0, 1, 2].map(|a| c["after"][a].as_f64().unwrap() - tc[a]);
            let se = [0, 1, 2].map(|a| c["se"][a].as_f64().unwrap());
            let mass = j["total_mass_kg"]["after"].as_f64().unwrap();
            let mass_se = j["total_mass_kg"]["se"].as_f64().unwrap();
            eprintln!(
                "com_axes {axes}, {n} trials ({} frames): torso COM error ({:.1}, {:.1}, {:.1}) mm, SE ({:.1}, {:.1}, {:.1}) mm; total mass {mass:.3} kg (SE {mass_se:.3}, truth {:.3}); singular values {:?}",
                adj.n_frames,
                err[0] * 1e3,
                err[1] * 1e3,
                err[2] * 1e3,
                se[0] * 1e3,
                se[1] * 1e3,
                se[2] * 1e3,
                truth.total_mass(),
                adj.estimate.singular_values,
            );
            for a in [0, 2] {
                assert!(
                    err[a].abs() < 5e-3,
                    "{axes}, {n} trials, axis {a}: error {} m",
                    err[a]
                );
                assert!(
                    err[a].abs() < 4.0 * se[a],
                    "{axes}, {n} trials, axis {a}: error {} m, SE {} m",
                    err[a],
                    se[a]
                );
            }
        }
    }
}

/// Issue 16's "checked on models and trials you have not seen, with other wrong masses":
/// the truth is the built-in model at another size (1.62 m, 58 kg, not the generator's
/// default 1.75 m, 72 kg), the model analysed has every mass 8 % low and the right thigh
/// 20 % heavy on top (total 54.9 kg against 58.0 kg), the trial is a new noise seed (21) at
/// 6 mm. The `mass+com` estimate (the default report) must bring the total mass within
/// 0.5 kg of the truth (issue 16's tolerance) and leave the torso COM, which is right in
/// this model, within 5 mm; `segments` (bounded segment-pair masses) must get the total
/// mass within 0.5 kg too. About 0.5 s. Not asserted against the SEs: the total mass
/// is 0.06 kg (2.7 SE) short with `mass+com`, a bias (the heavy thigh is not one of its
/// parameters; without noise on the default model the pipeline's IK and filter leave 0.04
/// kg too), which a standard error of the noise does not cover.
#[test]
fn other_body_and_other_wrong_masses_are_recovered() {
    use rea_core::adjust::adjust_from_observations;
    let truth = full_body(1.62, 58.0).unwrap();
    let mut wrong = truth.clone();
    for s in 0..truth.n_segments() {
        let sg = &truth.segments()[s];
        let f = if sg.name == "femur_r" {
            0.92 * 1.2
        } else {
            0.92
        };
        let id = rea_core::model::SegmentId(s);
        wrong = wrong
            .with_segment_inertia(id, sg.mass * f, sg.com, sg.inertia * f)
            .unwrap();
    }
    let trial = synthesize(
        &truth,
        &SynthSettings {
            noise_sd: 0.006,
            seed: 21,
            duration: 2.2,
            ..Default::default()
        },
    )
    .unwrap();
    let obs = standard_observations(&wrong, &trial);
    let tc = torso_com(&truth);
    for mode in [AdjustMode::MassCom, AdjustMode::Segments] {
        let s = AdjustSettings {
            mode,
            ..Default::default()
        };
        let (adj, _) = adjust_from_observations(&wrong, &obs, &s, &mut Vec::new()).unwrap();
        let j = adj.to_json(&wrong);
        let m = &j["total_mass_kg"];
        let (mass, mass_se) = (m["after"].as_f64().unwrap(), m["se"].as_f64().unwrap());
        let c = &j["segments"]["torso"]["com_m"];
        let err = [0, 2].map(|a| c["after"][a].as_f64().unwrap() - tc[a]);
        let se = [0, 2].map(|a| c["se"][a].as_f64().unwrap());
        eprintln!(
            "{}: total mass {:.3} -> {mass:.3} kg (SE {mass_se:.3}, truth {:.3}); torso COM error x {:.1} z {:.1} mm (SE {:.1}, {:.1}); {:?}",
            mode.as_str(),
            wrong.total_mass(),
            truth.total_mass(),
            err[0] * 1e3,
            err[1] * 1e3,
            se[0] * 1e3,
            se[1] * 1e3,
            adj.estimate
                .parameters
                .iter()
                .map(|p| (p.name.as_str(), (p.value * 1e3).round() / 1e3))
                .collect::<Vec<_>>()
        );
        let mass_err = (mass - truth.total_mass()).abs();
        assert!(mass_err < 0.5, "{}: total mass {mass}", mode.as_str());
        for a in 0..2 {
            assert!(
                err[a].abs() < 5e-3,
                "{}: torso COM error {err:?} m",
                mode.as_str()
            );
        }
    }
}

/// The momentum regressor: `d/dt (Σ H_s π_s)` along a trajectory (central finite difference
/// of `q(t) = q0 + q̇0 t + q̈0 t²/2`, `q̇(t) = q̇0 + q̈0 t`) plus `Σ G_s π_s` equals RNEA's root
/// wrench at `(q0, q̇0, q̈0)`, on random trees and the built-in model. Tolerance 1e-6
/// relative: O(h²) truncation at h = 1e-5.
#[test]
fn momentum_regressor_rate_plus_gravity_is_the_rnea_root_wrench() {
    use rea_core::adjust::regressor::segment_momentum_regressors;
    let mut models: Vec<Model> = (0..4)
        .map(|seed| random_tree(seed, 7, seed % 2 == 0, true).unwrap())
        .collect();
    models.push(full_body(1.75, 72.0).unwrap());
    for (i, model) in models.iter().enumerate() {
        let mut data = Data::new(model);
        let ns = model.n_segments();
        let params: Vec<[f64; N_PARAMS]> = model
            .segments()
            .iter()
            .map(|sg| standard_parameters(sg.mass, &sg.com, &sg.inertia))
            .collect();
        let sum = |y: &[[[f64; N_PARAMS]; 6]]| {
            let mut w = [0.0; 6];
            for (ys, pi) in y.iter().zip(&params) {
                let ws = apply(ys, pi);
                (0..6).for_each(|k| w[k] += ws[k]);
            }
            w
        };
        for seed in 0..3 {
            let (q0, qd0, qdd0) = random_state(model, 200 + seed);
            let h = 1e-5;
            let mut mom = [[0.0; 6]; 2];
            let (mut hy, mut gy) = (
                vec![[[0.0; N_PARAMS]; 6]; ns],
                vec![[[0.0; N_PARAMS]; 6]; ns],
            );
            for (m, t) in mom.iter_mut().zip([h, -h]) {
                let q: Vec<f64> = (0..q0.len())
                    .map(|j| q0[j] + qd0[j] * t + 0.5 * qdd0[j] * t * t)
                    .collect();
                let qd: Vec<f64> = (0..q0.len()).map(|j| qd0[j] + qdd0[j] * t).collect();
                segment_momentum_regressors(model, &mut data, &q, &qd, &mut hy, &mut gy);
                *m = sum(&hy);
            }
            segment_momentum_regressors(model, &mut data, &q0, &qd0, &mut hy, &mut gy);
            let grav = sum(&gy);
            rnea(model, &mut data, &q0, &qd0, &qdd0, &[]);
            let g = ground_wrench(&data);
            let want = [g.f.x, g.f.y, g.f.z, g.n.x, g.n.y, g.n.z];
            let scale = want.iter().map(|v| v.abs()).fold(1.0, f64::max);
            for k in 0..6 {
                let got = (mom[0][k] - mom[1][k]) / (2.0 * h) + grav[k];
                assert!(
                    (got - want[k]).abs() < 1e-6 * scale,
                    "model {i} state {seed} row {k}: momentum rate + gravity {got} vs rnea {}",
                    want[k]
                );
            }
        }
    }
}
