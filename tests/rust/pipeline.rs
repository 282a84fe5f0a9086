//! The lab pipeline on a synthetic trial made by the project's own generator: noisy markers
//! and exact reactions -> IK -> filter -> REA. Residuals vanish after REA; the analysed
//! window is cut from a longer trial; windows and bad input are handled.

#![allow(clippy::unwrap_used)] // tests: a failed unwrap is a failed test

use rea_core::builtin::full_body;
use rea_core::pipeline::{PipelineSettings, Window, run};
use rea_core::rea::solve::no_observer;
use rea_core::synth::{SynthSettings, synthesize};

#[test]
fn noisy_synthetic_trial_comes_out_residual_free() {
    let model = full_body(1.75, 72.0).expect("model");
    let trial = synthesize(
        &model,
        &SynthSettings {
            noise_sd: 0.006,
            seed: 5,
            duration: 2.2,
            ..Default::default()
        },
    )
    .expect("synth");
    let lab = trial.lab_trial();
    let settings = PipelineSettings {
        window: Window::Cycle,
        ..Default::default()
    };
    let res = run(&model, &lab, None, &settings, &mut no_observer()).expect("pipeline");
    let [a, b] = res.window;
    assert!(a > 0 && b > a + 100, "cycle window {a}..{b}");
    let before = res
        .rea
        .residual_before
        .iter()
        .map(|r| (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]).sqrt())
        .fold(0.0, f64::max);
    let after = res
        .rea
        .residual_after
        .iter()
        .flat_map(|r| r.iter())
        .fold(0.0f64, |m, v| m.max(v.abs()));
    eprintln!(
        "window {a}..{b}; residual force before max {before:.2} N, after {after:.2e}; REA {:.2} s, {} evaluations",
        res.timings[2], res.rea.optimizer.evaluations
    );
    assert!(
        before > 1.0,
        "noisy input should leave residuals, got {before}"
    );
    assert!(after < 1e-6, "after REA {after:e}");
    assert!(res.warnings.is_empty(), "{:?}", res.warnings);
}

#[test]
fn time_range_window_and_errors() {
    let model = full_body(1.75, 72.0).expect("model");
    let trial = synthesize(
        &model,
        &SynthSettings {
            duration: 1.0,
            ..Default::default()
        },
    )
    .expect("synth");
    let lab = trial.lab_trial();
    let mut settings = PipelineSettings {
        window: Window::Range {
            start: 0.2,
            end: 0.6,
        },
        ..Default::default()
    };
    settings.rea.optimize = rea_core::rea::OptimizeMode::None;
    let res = run(&model, &lab, None, &settings, &mut no_observer()).expect("pipeline");
    assert_eq!(
        res.rea.time.first().copied(),
        Some(trial.time[res.window[0]])
    );
    assert!((res.rea.time[0] - 0.2).abs() < 1.0 / 120.0 + 1e-9);
    // Empty window.
    settings.window = Window::Range {
        start: 5.0,
        end: 6.0,
    };
    let e = run(&model, &lab, None, &settings, &mut no_observer()).unwrap_err();
    assert!(e.to_string().contains("window"), "{e}");
    // Two markers that never appear (one warning naming both), and a model marker absent
    // from the data: warnings.
    let mut lab2 = lab.clone();
    let nm = lab2.marker_names.len();
    for k in 0..lab2.time.len() {
        for m in [3, 4] {
            for c in 0..3 {
                lab2.markers[(k * nm + m) * 3 + c] = f64::NAN;
            }
        }
    }
    lab2.marker_names[5] = "NotInModel".into();
    settings.window = Window::All;
    let res = run(&model, &lab2, None, &settings, &mut no_observer()).expect("pipeline");
    let never: Vec<&String> = res
        .warnings
        .iter()
        .filter(|w| w.contains("never measured"))
        .collect();
    assert_eq!(never.len(), 1, "{:?}", res.warnings);
    assert!(
        never[0].starts_with("2 markers are never measured")
            && never[0].contains(&lab2.marker_names[3])
            && never[0].contains(&lab2.marker_names[4]),
        "{never:?}"
    );
    assert!(
        res.warnings
            .iter()
            .any(|w| w.contains("not in the marker data")),
        "{:?}",
        res.warnings
    );
    assert!(
        res.warnings.iter().any(|w| w.contains("NotInModel")),
        "{:?}",
        res.warnings
    );
}

#[test]
fn rounded_time_stamps_are_put_on_the_uniform_grid_and_dropped_frames_are_an_error() {
    let model = full_body(1.75, 72.0).expect("model");
    let trial = synthesize(
        &model,
        &SynthSettings {
            noise_sd: 0.0,
            seed: 2,
            duration: 1.2,
            ..Default::default()
        },
    )
    .expect("synth");
    let mut settings = PipelineSettings::default();
    settings.rea.optimize = rea_core::rea::OptimizeMode::None;
    let exact = run(
        &model,
        &trial.lab_trial(),
        None,
        &settings,
        &mut no_observer(),
    )
    .expect("run");
    // Times written to 1 ms, as TRC files often are (120 Hz: up to 0.42 ms off the grid).
    let mut rounded = trial.lab_trial();
    rounded
        .time
        .iter_mut()
        .for_each(|t| *t = (*t * 1e3).round() / 1e3);
    assert!(rounded.time != trial.time);
    let res = run(&model, &rounded, None, &settings, &mut no_observer()).expect("run");
    assert!(
        res.warnings.iter().any(|w| w.contains("uniform")),
        "{:?}",
        res.warnings
    );
    // Same accelerations as with the exact times: the rounding is not differentiated.
    let d = exact
        .qdd_filtered
        .iter()
        .zip(&res.qdd_filtered)
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    assert!(d < 1e-6, "q̈ differs by {d}");
    // A dropped frame (a gap of two steps) is not a rounding: clear error.
    let mut dropped = trial.lab_trial();
    let nm = dropped.marker_names.len();
    dropped.time.remove(40);
    dropped.markers.drain(40 * nm * 3..41 * nm * 3);
    let err = run(&model, &dropped, None, &settings, &mut no_observer()).unwrap_err();
    let msg = err.to_string();
    assert!(
        msg.contains("uniformly sampled") && msg.contains("frame"),
        "{msg}"
    );
}

#[test]
fn force_plates_are_assigned_to_the_feet_and_summed_per_foot() {
    use rea_core::contact::GroundReaction;
    let model = full_body(1.75, 72.0).expect("model");
    let trial = synthesize(
        &model,
        &SynthSettings {
            noise_sd: 0.002,
            seed: 9,
            duration: 2.2,
            ..Default::default()
        },
    )
    .expect("synth");
    let mapped = trial.lab_trial();
    let mut settings = PipelineSettings {
        window: Window::Cycle,
        ..Default::default()
    };
    settings.rea.optimize = rea_core::rea::OptimizeMode::None;
    let reference = run(&model, &mapped, None, &settings, &mut no_observer()).expect("run");
    // The same reactions as anonymous plates, in swapped order, and the first foot's load
    // split between two plates at an arbitrary sample (its wrench sums back exactly), plus
    // an unloaded plate and a plate loaded far from both feet (reported, not applied).
    let mut unassigned = mapped.clone();
    let r = std::mem::take(&mut unassigned.reactions);
    let n = r[0].time.len();
    let split = |keep: &dyn Fn(usize) -> bool, src: &GroundReaction, name: &str| {
        GroundReaction::from_samples(
            name.into(),
            (),
            src.time.clone(),
            (0..n)
                .map(|k| if keep(k) { src.force[k] } else { [0.0; 3] })
                .collect(),
            src.point.clone(),
            (0..n)
                .map(|k| if keep(k) { src.moment[k] } else { [0.0; 3] })
                .collect(),
        )
    };
    let cut = n / 3;
    let mut far = split(&|_| false, &r[0], "far");
    for k in 10..40 {
        far.force[k] = [0.0, 300.0, 0.0];
        far.point[k] = [5.0, 0.0, 5.0];
    }
    unassigned.plates = vec![
        split(&|_| true, &r[1], "plate_b"),
        split(&|k| k < cut, &r[0], "plate_a1"),
        split(&|k| k >= cut, &r[0], "plate_a2"),
        split(&|_| false, &r[0], "empty"),
        far,
    ];
    let res = run(&model, &unassigned, None, &settings, &mut no_observer()).expect("run");
    let foot0 = model.segments()[r[0].segment.0].name.clone();
    let foot1 = model.segments()[r[1].segment.0].name.clone();
    for a in &res.assignments {
        let expect = match a.plate.as_str() {
            "plate_a1" | "plate_a2" => Some(foot0.clone()),
            "plate_b" => Some(foot1.clone()),
            "far" => None,
            other => panic!("unexpected stance on '{other}'"),
        };
        assert_eq!(a.foot, expect, "{a:?}");
    }
    assert!(res.assignments.iter().any(|a| a.plate == "plate_a2"));
    assert!(
        res.warnings
            .iter()
            .any(|w| w.contains("'far'") && w.contains("not applied")),
        "{:?}",
        res.warnings
    );
    // Same standard inverse dynamics as with the mapping (the split sums back).
    let d = reference
        .rea
        .residual_before
        .iter()
        .zip(&res.rea.residual_before)
        .flat_map(|(a, b)| a.iter().zip(b).map(|(x, y)| (x - y).abs()))
        .fold(0.0f64, f64::max);
    assert!(d < 1e-6, "residuals differ by {d}");
}

#[test]
fn reactions_at_another_rate_and_span_and_markers_missing_for_a_stretch() {
    use rea_core::signal::resample_linear;
    let model = full_body(1.75, 72.0).expect("model");
    let trial = synthesize(
        &model,
        &SynthSettings {
            noise_sd: 0.0,
            seed: 3,
            duration: 2.2,
            ..Default::default()
        },
    )
    .expect("synth");
    let mut settings = PipelineSettings {
        window: Window::Cycle,
        ..Default::default()
    };
    settings.rea.optimize = rea_core::rea::OptimizeMode::None;
    let reference = run(
        &model,
        &trial.lab_trial(),
        None,
        &settings,
        &mut no_observer(),
    )
    .expect("run");
    // Reactions at 600 Hz (markers 120 Hz), linearly interpolated from the 120 Hz ones, so the
    // same signal: the standard inverse dynamics barely changes.
    let mut lab = trial.lab_trial();
    let t_hi: Vec<f64> = (0..(2.2 * 600.0) as usize)
        .map(|k| k as f64 / 600.0)
        .filter(|t| *t <= lab.time[lab.time.len() - 1])
        .collect();
    for r in &mut lab.reactions {
        let flat = |v: &[[f64; 3]]| v.iter().flatten().copied().collect::<Vec<f64>>();
        let tri = |v: Vec<f64>| {
            v.chunks_exact(3)
                .map(|c| [c[0], c[1], c[2]])
                .collect::<Vec<_>>()
        };
        r.force = tri(resample_linear(&r.time, &flat(&r.force), 3, &t_hi).expect("force"));
        r.point = tri(resample_linear(&r.time, &flat(&r.point), 3, &t_hi).expect("point"));
        r.moment = tri(resample_linear(&r.time, &flat(&r.moment), 3, &t_hi).expect("moment"));
        r.time = t_hi.clone();
        r.on = vec![true; t_hi.len()];
    }
    let res = run(&model, &lab, None, &settings, &mut no_observer()).expect("run");
    assert_eq!(res.window, reference.window);
    let scale = reference
        .rea
        .moments_before
        .iter()
        .fold(0.0f64, |m, v| m.max(v.abs()));
    let d = res
        .rea
        .moments_before
        .iter()
        .zip(&reference.rea.moments_before)
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    assert!(d < 0.05 * scale, "moments differ by {d} (scale {scale})");
    // A shorter reaction span: reported, not silent.
    for r in &mut lab.reactions {
        let keep = r.time.iter().filter(|t| **t <= 1.8).count();
        r.time.truncate(keep);
        r.on.truncate(keep);
        r.force.truncate(keep);
        r.point.truncate(keep);
        r.moment.truncate(keep);
    }
    settings.window = Window::Range {
        start: 0.2,
        end: 1.7,
    };
    let res = run(&model, &lab, None, &settings, &mut no_observer()).expect("run");
    assert!(
        res.warnings.iter().any(|w| w.contains("outside its span")),
        "{:?}",
        res.warnings
    );
    // A window reaching past the reactions' end is an input error naming the reaction and
    // its span (issue 12 symptom 5: it used to warn, then return a result 102 mm off).
    settings.window = Window::Range {
        start: 0.2,
        end: 2.0,
    };
    let e = run(&model, &lab, None, &settings, &mut no_observer()).unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains("reaction '") && msg.contains("whole analysed window") && msg.contains("1.8"),
        "{msg}"
    );
    // Every marker missing for 0.25 s: the pose is carried over and reported; the result
    // stays finite.
    let mut lab = trial.lab_trial();
    let nm = lab.marker_names.len();
    for k in 100..130 {
        lab.markers[k * nm * 3..(k + 1) * nm * 3].fill(f64::NAN);
    }
    settings.window = Window::All;
    let res = run(&model, &lab, None, &settings, &mut no_observer()).expect("run");
    assert!(
        res.warnings
            .iter()
            .any(|w| w.contains("fewer than 3 markers")),
        "{:?}",
        res.warnings
    );
    assert!(res.rea.q.iter().all(|v| v.is_finite()));
    assert!(
        res.rea
            .residual_after
            .iter()
            .flatten()
            .all(|v| v.abs() < 1e-6)
    );
}

#[test]
fn long_windows_are_solved_in_segments_and_concatenated() {
    let model = full_body(1.75, 72.0).expect("model");
    let trial = synthesize(
        &model,
        &SynthSettings {
            noise_sd: 0.003,
            seed: 11,
            duration: 7.0,
            ..Default::default()
        },
    )
    .expect("synth");
    let settings = PipelineSettings::default(); // segment_seconds 1.5: 7 s -> 5 segments
    let res = run(
        &model,
        &trial.lab_trial(),
        None,
        &settings,
        &mut no_observer(),
    )
    .expect("run");
    let r = &res.rea;
    let nf = trial.time.len();
    assert_eq!(r.time.len(), nf);
    assert_eq!(r.segments.len(), 5, "{:?}", r.segments);
    assert_eq!(r.segments[0].frames[0], 0);
    assert_eq!(r.segments[1].frames[0], r.segments[0].frames[1] + 1);
    assert_eq!(r.segments[4].frames[1], nf - 1);
    assert!(
        r.segments
            .windows(2)
            .all(|s| s[1].frames[0] == s[0].frames[1] + 1)
    );
    assert!(
        res.warnings.iter().any(|w| w.contains("segments")),
        "{:?}",
        res.warnings
    );
    assert!(r.time.windows(2).all(|w| w[1] > w[0]));
    assert_eq!(r.q.len(), nf * model.nq());
    let after = r
        .residual_after
        .iter()
        .flatten()
        .fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(after < 1e-6, "residual after {after:e}");
    assert!(r.diverged_at.is_none());
    // The motion stays close to the measured one in every segment (3 mm noise). Measured
    // with 3 s segments instead: the first converged to a start 14 deg off in pelvis tilt
    // and drifted 26 rad, residual-free all the same.
    let nq = model.nq();
    for s in &r.segments {
        let [a, b] = s.frames;
        let worst = (a..=b)
            .flat_map(|k| (0..nq).map(move |i| (k, i)))
            .map(|(k, i)| (r.q[k * nq + i] - res.q_filtered[(res.window[0] + k) * nq + i]).abs())
            .fold(0.0f64, f64::max);
        assert!(
            worst < 0.05,
            "segment {:?}: largest change {worst}",
            s.frames
        );
    }
    // Issue 12: long windows as faithful as short ones. Against the truth, beyond what the
    // filtered IK (what REA tracks) keeps of the 3 mm noise: every angle within 1 deg RMS
    // and 3 deg max; the pelvis translations within 3 mm RMS beyond the filtered IK's.
    let a0 = res.window[0];
    let mut worst = (0.0f64, 0.0f64, String::new(), String::new());
    for (i, c) in model.coordinates().iter().enumerate() {
        let stat = |q: &[f64], k0: usize| {
            let d: Vec<f64> = (0..nf)
                .map(|k| q[(k0 + k) * nq + i] - trial.q[(a0 + k) * nq + i])
                .collect();
            let rms = (d.iter().map(|v| v * v).sum::<f64>() / nf as f64).sqrt();
            (rms, d.iter().fold(0.0f64, |m, v| m.max(v.abs())))
        };
        let (rr, rm) = stat(&r.q, 0);
        let (fr, fm) = stat(&res.q_filtered, a0);
        let k = if c.kind == rea_core::model::CoordinateKind::Rotational {
            1f64.to_degrees()
        } else {
            1e3
        };
        eprintln!(
            "{:20} REA - truth RMS {:.3} max {:.3}; filtered IK - truth RMS {:.3} max {:.3}",
            c.name,
            rr * k,
            rm * k,
            fr * k,
            fm * k
        );
        if c.kind == rea_core::model::CoordinateKind::Translational {
            assert!(rr * k < 3.0, "{}: {} mm RMS from the truth", c.name, rr * k);
        } else {
            if (rr - fr) * k > worst.0 {
                worst.0 = (rr - fr) * k;
                worst.2 = c.name.clone();
            }
            if (rm - fm) * k > worst.1 {
                worst.1 = (rm - fm) * k;
                worst.3 = c.name.clone();
            }
        }
    }
    // Measured: 0.009 deg RMS (pelvis_rotation), 0.041 deg max (pelvis_list); pelvis
    // translations 0.16-0.47 mm RMS from the truth.
    eprintln!(
        "worst angle beyond the filtered IK: RMS {:.3} deg ({}), max {:.3} deg ({})",
        worst.0, worst.2, worst.1, worst.3
    );
    assert!(worst.0 < 1.0 && worst.1 < 3.0, "{worst:?}");
}

#[test]
fn long_stages_report_progress() {
    use rea_core::optimize::{Observer, Progress};
    use std::ops::ControlFlow;
    struct Rec(Vec<(String, usize, usize)>, usize);
    impl Observer for Rec {
        fn observe(&mut self, _: &Progress) -> ControlFlow<()> {
            self.1 += 1;
            ControlFlow::Continue(())
        }
        fn stage(&mut self, name: &str, done: usize, total: usize) {
            self.0.push((name.into(), done, total));
        }
    }
    let model = full_body(1.75, 72.0).expect("model");
    let trial = synthesize(
        &model,
        &SynthSettings {
            duration: 3.5,
            ..Default::default()
        },
    )
    .expect("synth");
    let mut rec = Rec(Vec::new(), 0);
    let res = run(
        &model,
        &trial.lab_trial(),
        None,
        &PipelineSettings::default(),
        &mut rec,
    )
    .expect("run");
    let nf = trial.time.len();
    let ik: Vec<_> = rec.0.iter().filter(|s| s.0 == "IK").collect();
    assert!(ik.len() >= 50, "{} IK reports", ik.len());
    assert!(ik.windows(2).all(|w| w[1].1 > w[0].1));
    assert_eq!(ik.last().map(|s| (s.1, s.2)), Some((nf, nf)));
    let segs: Vec<_> = rec.0.iter().filter(|s| s.0 == "REA segment").collect();
    assert_eq!(segs.len(), res.rea.segments.len());
    assert!(segs.len() >= 2);
    assert!(rec.1 > 0, "optimiser iterations reported too");
}

/// A root with a coordinate locked in the model (here pelvis_list: a root that cannot roll)
/// has fewer than six free coordinates: the pipeline says so, REA holds the whole-body
/// equations along the free directions only (the roll moment is the root joint's
/// constraint load), and the joints keep the measured motion. Oracle: RNEA's generalized
/// forces of the root's free coordinates on REA's motion and reactions (what OpenSim's ID
/// reports as such a model's residuals) vanish. Before, the roll moment was pushed into
/// the joints (subject01 with a planar pelvis: lumbar bending 23.7 deg off, fidelity fail).
#[test]
fn a_root_with_fewer_than_six_free_coordinates_holds_only_its_free_directions() {
    let model = full_body(1.75, 72.0).expect("model");
    let trial = synthesize(
        &model,
        &SynthSettings {
            duration: 1.2,
            ..Default::default()
        },
    )
    .expect("synth");
    let mut builder = model.to_builder();
    let out_of_plane = ["pelvis_list", "pelvis_rotation", "pelvis_tz"]
        .map(|n| model.coordinate_id(n).expect("root coordinate"));
    for c in out_of_plane {
        builder.coordinate_mut(c).expect("coordinate").locked = true;
    }
    let locked = builder.build().expect("model");
    let mut settings = PipelineSettings::default();
    settings.rea.optimize = rea_core::rea::OptimizeMode::Pelvis;
    let lab = trial.lab_trial();
    let root_warning = |w: &[String]| {
        w.iter()
            .filter(|w| w.contains("free coordinates, not 6"))
            .cloned()
            .collect::<Vec<_>>()
    };
    let res = run(&locked, &lab, None, &settings, &mut no_observer()).expect("pipeline");
    let w = root_warning(&res.warnings);
    assert_eq!(w.len(), 1, "{w:?}");
    assert!(
        w[0].contains("root has 3 free coordinates")
            && w[0].contains("locked in the model: pelvis_list, pelvis_rotation, pelvis_tz"),
        "{w:?}"
    );
    let nq = locked.nq();
    let root = locked.root_coordinates();
    // Per frame: RNEA's generalized forces of the free root coordinates, and the reported
    // residual (its part along the free directions).
    let (mut worst_root, mut after) = (0.0f64, 0.0f64);
    for (k, reported) in res.rea.residual_after.iter().enumerate() {
        for &c in root
            .iter()
            .filter(|c| out_of_plane.iter().all(|o| o.0 != **c))
        {
            worst_root = worst_root.max(res.rea.moments[k * nq + c].abs());
        }
        after = reported.iter().map(|v| v.abs()).fold(after, f64::max);
    }
    assert!(worst_root < 1e-6, "root generalized force {worst_root:e}");
    assert!(after < 1e-6, "reported residual {after:e}");
    // The pelvis cannot move sideways: no lateral change, whatever the estimated offset.
    assert!(
        res.rea.root_change_net_of_offset[2] < 1e-9,
        "{:?}, offset {:?}",
        res.rea.root_change_net_of_offset,
        res.rea.offset
    );
    // Faithful: no angle far from the filtered measurement.
    let worst_angle = res
        .fidelity
        .changes
        .iter()
        .filter(|c| matches!(c.unit, rea_core::fidelity::Unit::Rad))
        .map(|c| c.max.to_degrees())
        .fold(0.0f64, f64::max);
    let worst_rms = res
        .fidelity
        .changes
        .iter()
        .filter(|c| matches!(c.unit, rea_core::fidelity::Unit::Rad))
        .map(|c| c.rms.to_degrees())
        .fold(0.0f64, f64::max);
    eprintln!(
        "largest angle change {worst_angle} deg, RMS {worst_rms} deg, verdict {:?}",
        res.fidelity.verdict
    );
    assert!(worst_angle < 3.0, "largest angle change {worst_angle} deg");
    // The reactions say nothing about the centre of mass along the axis the joint holds:
    // no COM misfit there (it was computed and reported before, 9 mm on subject01).
    let misfit = |r: &rea_core::pipeline::PipelineResult| {
        r.fidelity
            .consistency
            .as_ref()
            .expect("reaction consistency")
            .measured
            .map(|v| v.is_some())
    };
    assert_eq!(misfit(&res), [true, true, false]);
    let free = run(&model, &lab, None, &settings, &mut no_observer()).expect("pipeline");
    assert!(root_warning(&free.warnings).is_empty());
    assert_eq!(misfit(&free), [true, true, true]);
}
