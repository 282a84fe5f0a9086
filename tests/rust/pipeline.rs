//! The lab pipeline on a synthetic trial made by the project's own generator: noisy markers
//! and exact reactions -> IK -> filter -> REA. Residuals vanish after REA; the analysed
//! window is cut from a longer trial; windows and bad input are handled.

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
    // A marker that never appears, and a model marker absent from the data: warnings.
    let mut lab2 = lab.clone();
    let nm = lab2.marker_names.len();
    for k in 0..lab2.time.len() {
        for c in 0..3 {
            lab2.markers[(k * nm + 3) * 3 + c] = f64::NAN;
        }
    }
    lab2.marker_names[5] = "NotInModel".into();
    settings.window = Window::All;
    let res = run(&model, &lab2, None, &settings, &mut no_observer()).expect("pipeline");
    assert!(
        res.warnings.iter().any(|w| w.contains("never measured")),
        "{:?}",
        res.warnings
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
