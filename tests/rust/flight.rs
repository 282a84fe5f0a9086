//! Flight phases (issue 13 point 9): frames of the window where no contact is on are
//! reported (a warning and `PipelineResult::flight`), they get no reaction, and REA's motion
//! is ballistic there: the whole-body centre of mass falls with gravity and the momentum
//! about it is constant.
//!
//! Oracles: the six whole-body Newton-Euler equations with no reaction (`dynamics::required_ground_wrench`
//! of REA's q, q̇, q̈ is the rate of whole-body momentum plus the weight, so it vanishes for a
//! ballistic body), and, independently of any acceleration rea computes, central second
//! differences of the centre of mass of REA's output positions (`com::center_of_mass`),
//! which equal gravity for a parabola up to the integrator's error.
//!
//! The synthetic truth is a physical run: a rigid posture (a walking pose, fixed joints and
//! pelvis orientation) whose centre of mass moves forward at a constant 2.7 m/s and
//! vertically as a spring-mass runner: stance 0.25 s with a half-sine vertical force of mean
//! body weight over the cycle, flight 0.10 s with no force (a ballistic parabola). The
//! reaction is the truth's own ground wrench, vertical at the point under the centre of
//! mass, on the right and the left foot in turn. The running trial of `../shared/data` is the
//! second, real case (skipped with a visible reason when the data are absent).

#![allow(clippy::unwrap_used)] // tests: a failed unwrap is a failed test

use std::f64::consts::PI;

use rea_core::builtin::{DEFAULT_HEIGHT, DEFAULT_MASS, full_body};
use rea_core::com::center_of_mass;
use rea_core::contact::GroundReaction;
use rea_core::data::Data;
use rea_core::dynamics::required_ground_wrench;
use rea_core::gait::{GaitParams, GaitPattern};
use rea_core::kinematics::{forward_kinematics, marker_positions};
use rea_core::model::Model;
use rea_core::pipeline::{LabTrial, PipelineResult, PipelineSettings, Window, run};
use rea_core::rea::solve::no_observer;
use rea_core::spatial::Vec3;

#[path = "common/shared.rs"]
#[allow(dead_code, reason = "this binary reads one data set only")]
mod shared;

const STANCE: f64 = 0.25;
const FLIGHT: f64 = 0.10;
const SPEED: f64 = 2.7;
const RATE: f64 = 150.0;

/// Vertical ground force of the spring-mass run at time `t`, as a multiple of body weight
/// (mean 1 over the cycle), and the vertical centre-of-mass position and speed relative to
/// its height at touchdown (closed forms of the integrals, see the module docs).
fn spring_mass(t: f64, g: f64) -> (f64, f64, f64) {
    let cycle = STANCE + FLIGHT;
    let peak = cycle * PI / (2.0 * STANCE); // peak force / body weight
    let tau = t.rem_euclid(cycle);
    let v_td = -g * FLIGHT / 2.0;
    if tau < STANCE {
        let w = PI / STANCE;
        let f = peak * (w * tau).sin();
        let a = peak * g;
        let v = v_td - g * tau + a / w * (1.0 - (w * tau).cos());
        let y = v_td * tau - 0.5 * g * tau * tau + a / w * (tau - (w * tau).sin() / w);
        (f, y, v)
    } else {
        let s = tau - STANCE;
        let v_to = g * FLIGHT / 2.0;
        (0.0, v_to * s - 0.5 * g * s * s, v_to - g * s)
    }
}

/// The run's truth on the built-in model, sampled at `RATE` over `[0, duration]`: the lab
/// trial (markers of the truth, the truth's coordinates, one reaction per foot) and the
/// truth's vertical force / body weight per frame.
fn running_truth(model: &Model, duration: f64) -> (LabTrial, Vec<f64>) {
    let nq = model.nq();
    let g = -model.gravity().y;
    let mut pose = vec![0.0; nq];
    let (mut qd, mut qdd) = (vec![0.0; nq], vec![0.0; nq]);
    GaitPattern::new(model, &GaitParams::default())
        .unwrap()
        .eval(0.3, &mut pose, &mut qd, &mut qdd)
        .unwrap();
    let idx = |name: &str| {
        model
            .coordinates()
            .iter()
            .position(|c| c.name == name)
            .unwrap()
    };
    let (tx, ty, tz) = (idx("pelvis_tx"), idx("pelvis_ty"), idx("pelvis_tz"));
    let mut data = Data::new(model);
    forward_kinematics(model, &mut data, &pose);
    let (mass, com0) = center_of_mass(model, &data);
    let root0 = Vec3::new(pose[tx], pose[ty], pose[tz]);
    let com_height = com0.y + 0.05; // touchdown height of the centre of mass
    let feet = [
        model.segment_id("calcn_r").unwrap(),
        model.segment_id("calcn_l").unwrap(),
    ];
    let n = (duration * RATE).round() as usize + 1;
    let nm = model.n_markers();
    let mut trial = LabTrial {
        time: Vec::with_capacity(n),
        marker_names: model.markers().iter().map(|m| m.name.clone()).collect(),
        markers: Vec::with_capacity(n * nm * 3),
        reactions: ["right", "left"]
            .iter()
            .zip(feet)
            .map(|(name, segment)| GroundReaction::with_capacity(name.to_string(), segment, n))
            .collect(),
        coordinates: Some(Vec::with_capacity(n * nq)),
        rate: Some(RATE),
        plates: Vec::new(),
    };
    let mut force = Vec::with_capacity(n);
    let mut mk = vec![Vec3::zeros(); nm];
    for k in 0..n {
        let t = k as f64 / RATE;
        let (f, y, v) = spring_mass(t, g);
        let com = Vec3::new(0.5 + SPEED * t, com_height + y, com0.z);
        let mut q = pose.clone();
        let root = root0 + (com - com0);
        (q[tx], q[ty], q[tz]) = (root.x, root.y, root.z);
        let mut qd = vec![0.0; nq];
        let mut qdd = vec![0.0; nq];
        (qd[tx], qd[ty]) = (SPEED, v);
        qdd[ty] = (f - 1.0) * g;
        // The truth's own ground wrench: vertical, f * body weight, at the point below the
        // centre of mass, zero in flight (checked).
        let w = required_ground_wrench(model, &mut data, &q, &qd, &qdd);
        assert!((w.f - Vec3::new(0.0, f * mass * g, 0.0)).norm() < 1e-8 * mass * g);
        let point = Vec3::new(com.x, 0.0, com.z);
        let free = w.n - point.cross(&w.f);
        assert!(free.norm() < 1e-8 * mass * g, "free moment {free}");
        let stance = (t / (STANCE + FLIGHT)).floor() as usize % 2;
        for (c, r) in trial.reactions.iter_mut().enumerate() {
            let on = f > 0.0 && c == stance;
            let force = if on { w.f.into() } else { [0.0; 3] };
            // Every sample is data (zero force in flight and on the other foot).
            r.push(t, true, force, point.into(), [0.0; 3]);
        }
        forward_kinematics(model, &mut data, &q);
        marker_positions(model, &data, &mut mk);
        trial
            .markers
            .extend(mk.iter().flat_map(|p| [p.x, p.y, p.z]));
        trial.coordinates.as_mut().unwrap().extend_from_slice(&q);
        trial.time.push(t);
        force.push(f);
    }
    (trial, force)
}

/// Every frame of REA's output inside a flight interval is ballistic: no contact on, the
/// whole-body equations hold with no reaction (the ground wrench of REA's own q, q̇, q̈ is
/// zero: centre-of-mass acceleration = gravity, constant momentum about it), and the
/// centre of mass of REA's positions has second differences equal to gravity. Returns the
/// largest centre-of-mass acceleration error by the equations and by finite differences
/// (m/s²) and the number of frames checked.
fn check_ballistic(model: &Model, res: &PipelineResult) -> (f64, f64, usize) {
    let r = &res.rea;
    let nq = model.nq();
    let a = res.window[0];
    let gravity = model.gravity();
    let mut data = Data::new(model);
    let mass = model.total_mass();
    let weight = mass * gravity.norm();
    let com_at = |k: usize, data: &mut Data| {
        forward_kinematics(model, data, &r.q[k * nq..(k + 1) * nq]);
        center_of_mass(model, data).1
    };
    let h = r.time[1] - r.time[0];
    let (mut by_equations, mut by_differences, mut frames) = (0.0f64, 0.0f64, 0);
    for f in &res.flight {
        let (k0, k1) = (f[0] - a, f[1] - a);
        for k in k0..=k1 {
            // Regression: the last flight frame before a touchdown kept its contact active
            // with zero force and the step gave it a free moment (0.077 N m here).
            for c in &r.contacts {
                assert!(
                    !c.on[k],
                    "contact '{}' on in flight at {:.3} s: force {:?} N, moment {:?} N m",
                    c.name, r.time[k], c.force[k], c.moment[k]
                );
            }
            let row = k * nq..(k + 1) * nq;
            let w = required_ground_wrench(
                model,
                &mut data,
                &r.q[row.clone()],
                &r.qd[row.clone()],
                &r.qdd[row],
            );
            // Moments about the world origin: lever arms of a few metres.
            assert!(
                w.f.norm() < 1e-8 * weight && w.n.norm() < 1e-7 * weight,
                "REA's ground wrench in flight at {:.3} s: force {} N, moment {} N m",
                r.time[k],
                w.f,
                w.n
            );
            by_equations = by_equations.max((w.f / mass).norm());
            frames += 1;
            if k > k0 && k < k1 {
                let c = [k - 1, k, k + 1].map(|j| com_at(j, &mut data));
                let acc = (c[2] - c[1] * 2.0 + c[0]) / (h * h);
                by_differences = by_differences.max((acc - gravity).norm());
            }
        }
    }
    (by_equations, by_differences, frames)
}

/// The largest deviation from gravity of the centre-of-mass acceleration of the *measured*
/// (filtered) motion in the flight frames: what REA had to correct.
fn measured_flight_error(model: &Model, res: &PipelineResult) -> f64 {
    let nq = model.nq();
    let mut data = Data::new(model);
    let mass = model.total_mass();
    let mut worst = 0.0f64;
    for f in &res.flight {
        for k in f[0]..=f[1] {
            let row = k * nq..(k + 1) * nq;
            let w = required_ground_wrench(
                model,
                &mut data,
                &res.q_filtered[row.clone()],
                &res.qd_filtered[row.clone()],
                &res.qdd_filtered[row],
            );
            worst = worst.max((w.f / mass).norm());
        }
    }
    worst
}

#[test]
fn regression_flight_frames_are_reported_and_ballistic_on_a_synthetic_run() {
    let model = full_body(DEFAULT_HEIGHT, DEFAULT_MASS).unwrap();
    let (trial, force) = running_truth(&model, 1.05);
    // The window starts in the first flight (0.25-0.35 s) and holds the second one.
    let (start, end) = (0.28, 0.80);
    let settings = PipelineSettings {
        window: Window::Range { start, end },
        ..Default::default()
    };
    let res = run(&model, &trial, None, &settings, &mut no_observer()).unwrap();
    let [a, b] = res.window;
    eprintln!(
        "flight intervals {:?}; warnings {:?}",
        res.flight, res.warnings
    );

    // Reported: the frames of the truth with less than the contact threshold, within a
    // frame at each edge (the reactions are low-pass filtered at 50 Hz before the
    // threshold), in two intervals, the first at the window's start.
    let threshold = settings.contact_threshold / (model.total_mass() * -model.gravity().y);
    let truth: Vec<usize> = (a..=b).filter(|&k| force[k] <= threshold).collect();
    let reported: Vec<usize> = res.flight.iter().flat_map(|f| f[0]..=f[1]).collect();
    assert_eq!(res.flight.len(), 2, "{:?}", res.flight);
    assert_eq!(res.flight[0][0], a, "the window starts in flight");
    assert!(
        reported.len().abs_diff(truth.len()) <= 4
            && truth.iter().filter(|k| !reported.contains(k)).count() <= 4,
        "flight frames: reported {reported:?}, truth {truth:?}"
    );
    let warning = res
        .warnings
        .iter()
        .find(|w| w.contains("flight"))
        .expect("a flight warning");
    assert!(
        warning.contains(&format!("{} of the window's", reported.len()))
            && warning.contains("starts in flight")
            && warning.contains(&format!("{:.3}-", res.rea.time[0])),
        "{warning}"
    );

    // Ballistic.
    let (by_equations, by_differences, frames) = check_ballistic(&model, &res);
    let measured = measured_flight_error(&model, &res);
    eprintln!(
        "{frames} flight frames: |a_com - g| REA {by_equations:.2e} (equations), {by_differences:.2e} (differences of positions) m/s^2; measured (filtered at {:.2} Hz) motion {measured:.2} m/s^2",
        res.coordinate_cutoff.hz
    );
    assert!(frames == reported.len());
    // Round-off of the step (1e-8 of body weight per kg is 1e-7 m/s²).
    assert!(by_equations < 1e-7, "{by_equations}");
    // Central differences of REA's positions at 150 Hz (measured 3e-11 m/s²: the rigid
    // posture's centre of mass is a parabola, which RK4 integrates exactly and second
    // differences reproduce; round-off of positions ~1e-15 m over h² = 4.4e-5 s²).
    assert!(by_differences < 1e-6, "{by_differences}");
    // Not vacuous: the filtered measurement is not ballistic in flight (measured 2.6 m/s²
    // at 6 Hz; 0.85 m/s² at the residual-analysis cutoff the window's flight now selects).
    assert!(measured > 0.5, "{measured}");
    // Residual-free everywhere.
    let after = res
        .rea
        .residual_after
        .iter()
        .flatten()
        .fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(after < 1e-6, "{after}");
    // The truth's rigid posture does not turn, so its measured flights keep their angular
    // momentum about the centre of mass (zero) up to the filter: nothing for REA to turn,
    // and no rotation check blames a flight.
    let fm = &res.fidelity.flight_momentum;
    eprintln!("flights' measured angular momentum: {fm:?}");
    assert!(!fm.is_empty());
    for f in fm {
        assert!(
            f.end_drift.iter().all(|v| v.abs().to_degrees() < 0.05),
            "{f:?}"
        );
    }
    assert!(
        res.fidelity.checks.iter().all(|c| !c
            .detail
            .as_deref()
            .unwrap_or("")
            .contains("in the flight")),
        "{:?}",
        res.fidelity.checks
    );
}

/// The pipeline's defaults on the window 0.37-0.57 s, inside the synthetic run's second
/// stance (0.35-0.60 s).
fn inside_the_second_stance() -> PipelineSettings {
    PipelineSettings {
        window: Window::Range {
            start: 0.37,
            end: 0.57,
        },
        ..Default::default()
    }
}

#[test]
fn a_window_with_a_contact_on_every_frame_has_no_flight() {
    let model = full_body(DEFAULT_HEIGHT, DEFAULT_MASS).unwrap();
    let (trial, _) = running_truth(&model, 1.05);
    // 0.36-0.58 s: inside the second stance (0.35-0.60 s).
    let settings = inside_the_second_stance();
    let res = run(&model, &trial, None, &settings, &mut no_observer()).unwrap();
    assert!(res.flight.is_empty(), "{:?}", res.flight);
    assert!(
        res.warnings.iter().all(|w| !w.contains("flight")),
        "{:?}",
        res.warnings
    );
}

#[test]
fn regression_a_stance_without_its_reaction_is_support_not_flight() {
    // Session 7 saw a walking window whose first frame had no plate load taken for flight:
    // the warning said "ballistic" and the coordinate filter switched to the running rule.
    // Here the second stance (0.35-0.60 s) of the synthetic run loses its reaction over
    // 0.42-0.52 s (a foot on the floor off the plates): the measured centre of mass is held
    // up there (the truth's mean vertical acceleration over those frames is about +1 g), so the
    // frames are support without a reaction, not flight; the window 0.37-0.57 s has no flight,
    // and the coordinate cutoff stays the fixed 6 Hz (the `auto` rule asks for flight).
    let model = full_body(DEFAULT_HEIGHT, DEFAULT_MASS).unwrap();
    let (mut trial, _) = running_truth(&model, 1.05);
    for r in &mut trial.reactions {
        for (k, t) in r.time.clone().iter().enumerate() {
            if (0.42..=0.52).contains(t) {
                r.force[k] = [0.0; 3];
            }
        }
    }
    let settings = inside_the_second_stance();
    let res = run(&model, &trial, None, &settings, &mut no_observer()).unwrap();
    eprintln!(
        "flight {:?}, supported {:?}; warnings {:?}",
        res.flight, res.supported_without_reaction, res.warnings
    );
    assert!(res.flight.is_empty(), "{:?}", res.flight);
    assert_eq!(res.supported_without_reaction.len(), 1);
    let a = res.window[0];
    let [f0, f1] = res.supported_without_reaction[0];
    let (t0, t1) = (res.rea.time[f0 - a], res.rea.time[f1 - a]);
    // Within two frames of the edges (the reactions are filtered at 50 Hz before the
    // contact threshold).
    assert!(
        (t0 - 0.42).abs() <= 2.0 / RATE + 1e-9 && (t1 - 0.52).abs() <= 2.0 / RATE + 1e-9,
        "{t0:.3}-{t1:.3} s"
    );
    let warning = res
        .warnings
        .iter()
        .find(|w| w.contains("supported"))
        .expect("a warning naming the supported frames");
    assert!(
        warning.contains("not flight") && warning.contains("off the plates"),
        "{warning}"
    );
    assert!(res.warnings.iter().all(|w| !w.contains("(flight)")));
    assert_eq!(
        res.coordinate_cutoff.hz,
        settings.filter.coordinate_cutoff_hz
    );
}

#[test]
fn regression_a_flight_that_lands_off_the_plates_is_split_and_left_out_of_the_whole_trial() {
    // Session 8 saw BMClab's trial end in a flight that lands beside the plates: the one run
    // of frames without a reaction (flight, then a stance on the floor) was judged by its mean
    // vertical acceleration as a whole and called flight, and REA's body, ballistic through the
    // landing, failed the fidelity checks over the whole trial (pelvis_rotation 5.5 deg at the
    // last frame). Here the synthetic run loses its reaction from the third touchdown (0.70 s)
    // to the trial's end (0.85 s): flight 0.60-0.70 s, then 0.15 s of stance off the plates.
    // As one run its mean vertical acceleration is -0.8 m/s² (support): the flight was lost.
    let model = full_body(DEFAULT_HEIGHT, DEFAULT_MASS).unwrap();
    let (mut trial, _) = running_truth(&model, 0.85);
    for r in &mut trial.reactions {
        for (k, t) in r.time.clone().iter().enumerate() {
            if *t >= 0.70 - 1e-9 {
                r.force[k] = [0.0; 3];
            }
        }
    }
    // An explicit window keeps the frames off the plates, split from the flight before them.
    let settings = PipelineSettings {
        window: Window::Range {
            start: 0.40,
            end: 0.85,
        },
        ..Default::default()
    };
    let res = run(&model, &trial, None, &settings, &mut no_observer()).unwrap();
    let a = res.window[0];
    let t = |k: usize| res.rea.time[k - a];
    let span = |r: &[[usize; 2]]| r.iter().map(|f| (t(f[0]), t(f[1]))).collect::<Vec<_>>();
    let (flight, supported) = (span(&res.flight), span(&res.supported_without_reaction));
    eprintln!("flight {flight:?}, supported {supported:?}");
    // The split lies where the filtered centre-of-mass acceleration crosses -g/2, within
    // 0.03 s of the touchdown (the coordinate filter smears the jump; measured below).
    assert_eq!(flight.len(), 1, "{flight:?}");
    assert_eq!(supported.len(), 1, "{supported:?}");
    let (f0, f1) = flight[0];
    let (s0, s1) = supported[0];
    assert!((f0 - 0.60).abs() <= 2.0 / RATE + 1e-9, "{flight:?}");
    assert!(
        (f1 - 0.70).abs() <= 0.03 && (s0 - 0.70).abs() <= 0.03,
        "{flight:?} {supported:?}"
    );
    assert!(0.85 - s1 < 1.0 / RATE, "{supported:?}"); // the last frame at or before 0.85 s
    assert!(
        res.warnings.iter().any(|w| w.contains("(flight)"))
            && res.warnings.iter().any(|w| w.contains("not flight")),
        "{:?}",
        res.warnings
    );

    // The whole trial (the default window) ends before the unmeasured stance, says so, and
    // tracks the measurement.
    let whole = run(
        &model,
        &trial,
        None,
        &PipelineSettings::default(),
        &mut no_observer(),
    )
    .unwrap();
    let end = *whole.rea.time.last().unwrap();
    eprintln!(
        "whole trial: window {:.3}-{end:.3} s, verdict {:?}",
        whole.rea.time[0], whole.fidelity.verdict
    );
    assert!((end - s0).abs() <= 1.0 / RATE + 1e-9, "{end} vs {s0}");
    assert!(whole.supported_without_reaction.is_empty());
    assert!(
        whole
            .warnings
            .iter()
            .any(|w| w.contains("the analysed window is") && w.contains("not the whole trial")),
        "{:?}",
        whole.warnings
    );
    assert_ne!(
        whole.fidelity.verdict,
        rea_core::rea::settings::Verdict::Fail,
        "{:?}",
        whole.fidelity.checks
    );
}

/// The running trial of `../shared/data/bmclab-rajagopal2015-run` (README: flight
/// 0.297-0.403 s and 0.663-~0.755 s by a 20 N threshold on the 300 Hz GRF), 0.05-0.75 s,
/// rea's IK with the lab's IK task set, `--optimize pelvis` (the default): the flight
/// frames are reported and ballistic, the result is residual-free and finite, and what
/// holds of issue 12's fidelity thresholds is asserted (measured values beside each; the
/// rest, and why, in docs/running.md).
#[test]
fn bmclab_running_trial_flight_and_fidelity() {
    use rea_core::io::external_loads::ExternalLoads;
    use rea_core::io::osim::read_osim;
    use rea_core::pipeline::load::{apply_ik_tasks, read_lab_trial};

    let Some(d) = shared::shared_dataset("bmclab-rajagopal2015-run") else {
        return;
    };
    let model = read_osim(&d.join("Rajagopal2015_scaled.osim"))
        .unwrap()
        .model;
    let loads = ExternalLoads::read(&d.join("grf_run.xml")).unwrap();
    let trial = read_lab_trial(
        &model,
        &d.join("motion_capture_run.trc"),
        &d.join("grf_run.mot"),
        &loads,
    )
    .unwrap();
    let mut settings = PipelineSettings {
        window: Window::Range {
            start: 0.05,
            end: 0.75,
        },
        ..Default::default()
    };
    let weights = apply_ik_tasks(&model, &d.join("run_Setup_IK.xml"), &mut settings.ik).unwrap();
    let run_with =
        |s: &PipelineSettings| run(&model, &trial, Some(&weights), s, &mut no_observer()).unwrap();
    let res = run_with(&settings);
    let r = &res.rea;
    let a = res.window[0];

    // Flight: the window's first frame (0.053 s, before the right foot's 0.057 s strike)
    // and the two flights of the README, each within two 150 Hz frames of its edges.
    let t = |k: usize| r.time[k - a];
    let intervals: Vec<(f64, f64)> = res.flight.iter().map(|f| (t(f[0]), t(f[1]))).collect();
    eprintln!("flight {intervals:?}");
    assert_eq!(res.flight.len(), 3, "{intervals:?}");
    assert_eq!(res.flight[0], [a, a]);
    for (k, (t0, t1)) in [(1, (0.297, 0.403)), (2, (0.663, 0.75))] {
        let (s0, s1) = intervals[k];
        assert!(
            (s0 - t0).abs() < 2.0 / 150.0 + 1e-9 && (s1 - t1).abs() < 2.0 / 150.0 + 1e-9,
            "flight {k}: {s0:.3}-{s1:.3} s, README {t0}-{t1} s"
        );
    }
    assert!(res.warnings.iter().any(|w| w.contains("starts in flight")));
    let (by_equations, by_differences, frames) = check_ballistic(&model, &res);
    let measured = measured_flight_error(&model, &res);
    eprintln!(
        "{frames} flight frames: |a_com - g| {by_equations:.1e} (equations), {by_differences:.1e} (differences) m/s^2; measured motion {measured:.2} m/s^2"
    );
    assert!(by_equations < 1e-7, "{by_equations}");
    // Second differences of REA's positions: O(h²) terms of a moving (not rigid) body's
    // centre of mass, measured 1.1e-4 m/s² (g = 9.81); the measured motion is 4.4 m/s² off.
    assert!(by_differences < 0.05, "{by_differences}");
    assert!(measured > 1.0, "{measured}");

    // Residual-free and finite.
    let after = r
        .residual_after
        .iter()
        .flatten()
        .fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(after < 1e-6, "{after}");
    assert!(r.q.iter().chain(&r.qd).chain(&r.qdd).all(|v| v.is_finite()));
    assert!(r.diverged_at.is_none());

    // The window has flight, so the coordinates are filtered at the cutoff Winter's residual
    // analysis of the tracked markers gives (CutoffRule::Auto; measured 15.0 Hz, the lab's
    // RRA set-up uses 15 Hz), not the walking 6 Hz.
    let cut = &res.coordinate_cutoff;
    eprintln!("coordinate cutoff {} Hz: {}", cut.hz, cut.source);
    assert!(cut.hz > 10.0 && cut.hz < 20.0, "{cut:?}");
    assert!(
        cut.residual_analysis.len() > 30,
        "{}",
        cut.residual_analysis.len()
    );

    // Issue 12's thresholds against rea's IK (the measurement, unfiltered): every free angle
    // within 1 deg RMS and 3 deg max; pelvis translations net of the offset.
    let (worst_rms, worst_max) = worst_angle_change(&model, &res, &res.ik.q);
    let net = r.root_change_net_of_offset.map(|v| v * 1e3);
    eprintln!(
        "worst angle change vs IK: RMS {worst_rms:?}, max {worst_max:?} deg; pelvis net of the offset {net:?} mm; offset {:?} m",
        r.offset
    );
    // Measured 0.81 deg RMS (pelvis_tilt), 2.2 deg max (with 6 Hz: 1.84 / 6.73 deg, ankle_l).
    assert!(worst_rms.0 <= 1.0, "{worst_rms:?}");
    assert!(worst_max.0 <= 3.0, "{worst_max:?}");
    // Measured 2.87 / 1.36 mm: x and z within 3 mm. Vertical: 7.03 mm, NOT within 3 mm
    // (docs/running.md); asserted at its measured level so that it cannot grow unseen.
    assert!(net[0] <= 3.0 && net[2] <= 3.0, "{net:?}");
    assert!(net[1] <= 7.5, "{net:?}");
    // Why, said by the result itself: the measured reactions allow no whole-body centre-of-
    // mass path within 8 mm RMS of the markers' vertically (measured 8.35 mm; 1.75 and
    // 1.38 mm horizontally), so the vertical translation check names the data, not REA.
    let c = res
        .fidelity
        .consistency
        .as_ref()
        .expect("reaction consistency");
    let misfit = c.measured.map(|v| v.map_or(f64::NAN, |v| v * 1e3));
    eprintln!(
        "COM vs reactions: measured {misfit:?} mm, REA {:?} m",
        c.rea
    );
    assert!(
        misfit[1] > 6.0 && misfit[0] < 3.0 && misfit[2] < 3.0,
        "{misfit:?}"
    );
    let check = res
        .fidelity
        .checks
        .iter()
        .find(|c| c.name == "translation_rms_change")
        .unwrap();
    assert_eq!(check.coordinate.as_deref(), Some("pelvis_origin_y"));
    let detail = check.detail.as_deref().unwrap_or("");
    assert!(
        detail.contains("the markers and the reactions disagree"),
        "{detail}"
    );

    // The cause, shown: the walking cutoff (6 Hz, coordinate_cutoff = "fixed") removes the
    // running motion above it, and REA, which tracks the filtered motion, is then more than
    // 1 deg RMS from the IK.
    settings.filter.coordinate_cutoff = rea_core::signal::CutoffRule::Fixed;
    let fixed = run_with(&settings);
    assert_eq!(fixed.coordinate_cutoff.hz, 6.0);
    let (fixed_rms, _) = worst_angle_change(&model, &fixed, &fixed.ik.q);
    eprintln!("with 6 Hz: worst angle change vs IK RMS {fixed_rms:?} deg");
    assert!(fixed_rms.0 > 1.2, "{fixed_rms:?}");

    // The whole trial (the default window): its last flight lands beside the plates
    // (README: ~0.755 s); the frames from the landing are support without a reaction, split
    // from the flight and left out of the analysed window, which then tracks the measurement
    // (session 8: one run called flight, verdict fail, pelvis_rotation 5.5 deg at 0.813 s).
    settings.filter.coordinate_cutoff = rea_core::signal::CutoffRule::Auto;
    settings.window = Window::All;
    let whole = run_with(&settings);
    let end = *whole.rea.time.last().unwrap();
    let last_flight = whole
        .flight
        .last()
        .map(|f| whole.rea.time[f[1] - whole.window[0]]);
    eprintln!(
        "whole trial: window {:.3}-{end:.3} s, last flight ends {last_flight:?}, verdict {:?}",
        whole.rea.time[0], whole.fidelity.verdict
    );
    // Measured: window 0.000-0.767 s, verdict warn (marker_rms, pelvis_origin_y as above).
    assert!((0.75..0.78).contains(&end), "{end}");
    assert!(whole.supported_without_reaction.is_empty());
    assert!(
        whole
            .warnings
            .iter()
            .any(|w| w.contains("not the whole trial"))
    );
    assert_ne!(
        whole.fidelity.verdict,
        rea_core::rea::settings::Verdict::Fail,
        "{:?}",
        whole.fidelity.checks
    );

    // Its largest angle change, pelvis_rotation 3.06 deg at the last frame (warn), is the
    // end of the last flight (0.667-0.767 s), and the result says why (fails before
    // session 12: the detail named only the coordinate and the time). In flight the
    // whole-body angular momentum about the centre of mass cannot change, and the measured
    // motion's rises by 1.45 kg m²/s about the vertical (a moment of up to 37 N m with no
    // reaction): leaving with the measured take-off momentum, a residual-free motion turns
    // 2.7 deg away from the measurement by the flight's end, though one with a take-off
    // momentum suited to the flight could stay within 0.15 deg RMS.
    let fm = &whole.fidelity.flight_momentum;
    let last = fm.last().expect("the flights' measured momentum");
    eprintln!("whole trial, flights' measured angular momentum: {fm:?}");
    assert_eq!(fm.len(), 3, "{fm:?}");
    assert!((0.66..0.67).contains(&last.time[0]), "{last:?}");
    assert!(
        last.change[1] > 1.0 && last.end_drift[1].to_degrees() > 2.0,
        "{last:?}"
    );
    assert!(last.misfit_rms[1].to_degrees() < 0.5, "{last:?}");
    let check = whole
        .fidelity
        .checks
        .iter()
        .find(|c| c.name == "rotation_max_change")
        .unwrap();
    eprintln!("rotation_max_change: {check:?}");
    let worst_frame = whole
        .fidelity
        .changes
        .iter()
        .find(|c| Some(&c.name) == check.coordinate.as_ref())
        .map(|c| c.max_frame);
    if check.status != rea_core::rea::settings::Verdict::Pass
        && worst_frame.is_some_and(|k| k + whole.window[0] >= whole.flight[2][0])
    {
        let detail = check.detail.as_deref().unwrap_or("");
        assert!(
            detail.contains("in the flight 0.667-0.767 s")
                && detail.contains("angular momentum")
                && detail.contains("root_rotation_acceleration_sd"),
            "{detail}"
        );
    }
    // The oracle of the measure: REA's own motion is ballistic in flight, so its angular
    // momentum about the centre of mass does not change there (to the integrator's error).
    let local: Vec<[usize; 2]> = whole
        .flight
        .iter()
        .map(|f| [f[0] - whole.window[0], f[1] - whole.window[0]])
        .collect();
    let own = rea_core::fidelity::flight_momentum(
        &model,
        &whole.rea.time,
        &whole.rea.q,
        &whole.rea.qd,
        &whole.rea.qdd,
        &local,
    )
    .unwrap();
    for f in &own {
        eprintln!(
            "REA's flight {:?}: change {:?} kg m2/s, moment {:?} N m",
            f.time, f.change, f.moment_max
        );
        assert!(f.change.iter().all(|v| v.abs() < 1e-3), "{f:?}");
        assert!(f.moment_max.iter().all(|v| v.abs() < 1e-6), "{f:?}");
    }
}

/// The free angle with the largest RMS and the one with the largest max change of REA's
/// kinematics from `q_ref` (n_frames x nq over the whole trial) in the window, deg.
fn worst_angle_change<'m>(
    model: &'m Model,
    res: &PipelineResult,
    q_ref: &[f64],
) -> ((f64, &'m str), (f64, &'m str)) {
    use rea_core::model::CoordinateKind;
    let (r, nq, a, b) = (&res.rea, model.nq(), res.window[0], res.window[1]);
    let mut worst_rms: (f64, &str) = (0.0, "");
    let mut worst_max: (f64, &str) = (0.0, "");
    for (i, c) in model.coordinates().iter().enumerate() {
        if c.kind != CoordinateKind::Rotational || c.locked {
            continue;
        }
        let d: Vec<f64> = (0..=b - a)
            .map(|k| (r.q[k * nq + i] - q_ref[(a + k) * nq + i]).to_degrees())
            .collect();
        let rms = (d.iter().map(|v| v * v).sum::<f64>() / d.len() as f64).sqrt();
        let max = d.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        if rms > worst_rms.0 {
            worst_rms = (rms, &c.name);
        }
        if max > worst_max.0 {
            worst_max = (max, &c.name);
        }
    }
    (worst_rms, worst_max)
}
