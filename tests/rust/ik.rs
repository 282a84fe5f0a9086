//! Marker IK: round trips q -> markers -> IK -> q on the built-in model (the first frame from
//! the pelvis markers' rigid fit, or the global search), missing markers, locked and clamped
//! coordinates, and noise.

#![allow(clippy::unwrap_used)] // tests: a failed unwrap is a failed test

use rea_core::builtin::full_body;
use rea_core::ik::{IkSettings, inverse_kinematics};
use rea_core::model::Model;
use rea_core::synth::{SynthSettings, SyntheticTrial, synthesize};

/// The built-in body (1.75 m, 72 kg) and its synthetic walk of `duration` s, with marker
/// noise (SD m, seed) when given.
fn walk(duration: f64, noise: Option<(f64, u64)>) -> (Model, SyntheticTrial) {
    let model = full_body(1.75, 72.0).expect("model");
    let mut s = SynthSettings {
        duration,
        ..Default::default()
    };
    if let Some((sd, seed)) = noise {
        s.noise_sd = sd;
        s.seed = seed;
    }
    let trial = synthesize(&model, &s).expect("synth");
    (model, trial)
}

/// The model's marker weights, in marker order.
fn weights(model: &Model) -> Vec<f64> {
    model.markers().iter().map(|m| m.weight).collect()
}

#[test]
fn noise_free_markers_give_back_the_coordinates() {
    let (model, trial) = walk(0.5, None);
    let nq = model.nq();
    let w = weights(&model);
    let res = inverse_kinematics(
        &model,
        &trial.markers,
        trial.n_frames(),
        &w,
        &IkSettings::default(),
        None,
    )
    .expect("ik");
    let (mut err, mut at) = (0.0, 0);
    for (i, (a, b)) in res.q.iter().zip(&trial.q).enumerate() {
        if (a - b).abs() > err {
            err = (a - b).abs();
            at = i;
        }
    }
    assert!(
        err < 1e-6,
        "max |q_ik - q| = {err:e} at frame {} coordinate {} (rms {:?})",
        at / nq,
        model.coordinates()[at % nq].name,
        &res.rms[..3]
    );
    let rms = res.rms.iter().cloned().fold(0.0, f64::max);
    assert!(rms < 1e-8, "marker rms {rms:e}");
    assert_eq!(res.q.len(), trial.n_frames() * nq);
}

#[test]
fn missing_markers_drop_out_of_their_frame() {
    let (model, trial) = walk(0.3, None);
    let nm = model.n_markers();
    let mut markers = trial.markers.clone();
    // Knock out a third of the torso/arm markers and one pelvis marker in every other frame.
    for k in (0..trial.n_frames()).step_by(2) {
        for m in [0usize, 20, 25, 30, 35] {
            for c in 0..3 {
                markers[(k * nm + m) * 3 + c] = f64::NAN;
            }
        }
    }
    let w = weights(&model);
    let res = inverse_kinematics(
        &model,
        &markers,
        trial.n_frames(),
        &w,
        &IkSettings::default(),
        None,
    )
    .expect("ik");
    let err = res
        .q
        .iter()
        .zip(&trial.q)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(err < 1e-6, "max error {err:e}");
    assert_eq!(res.n_used[0], nm - 5);
    assert!(res.marker_errors[0].is_nan());
}

#[test]
fn locked_coordinates_stay_and_clamped_stay_in_range() {
    let (model, trial) = walk(0.2, None);
    let ie = model.coordinate_id("elbow_flex_r").expect("c");
    let ik = model.coordinate_id("knee_angle_r").expect("c");
    let mut builder = model.to_builder();
    builder.coordinate_mut(ie).expect("c").locked = true;
    let knee = builder.coordinate_mut(ik).expect("c");
    knee.clamped = true;
    knee.range = [-0.2, 0.0];
    let b = builder.build().expect("model");
    let (ie, ik) = (ie.0, ik.0);
    let w: Vec<f64> = b.markers().iter().map(|m| m.weight).collect();
    let res = inverse_kinematics(
        &b,
        &trial.markers,
        trial.n_frames(),
        &w,
        &IkSettings::default(),
        None,
    )
    .expect("ik");
    let nq = b.nq();
    for k in 0..trial.n_frames() {
        assert_eq!(res.q[k * nq + ie], b.coordinates()[ie].default);
        let v = res.q[k * nq + ik];
        assert!((-0.2..=0.0).contains(&v), "knee {v}");
    }
}

#[test]
fn noisy_markers_fit_to_the_noise_level() {
    let sd = 0.005;
    let (model, trial) = walk(0.3, Some((sd, 11)));
    let w = weights(&model);
    let res = inverse_kinematics(
        &model,
        &trial.markers,
        trial.n_frames(),
        &w,
        &IkSettings::default(),
        None,
    )
    .expect("ik");
    let mean_rms = res.rms.iter().sum::<f64>() / res.rms.len() as f64;
    // 3-D noise of SD s per axis has RMS distance s*sqrt(3) = 8.7 mm; the fit absorbs part.
    assert!(
        mean_rms > 0.5 * sd && mean_rms < sd * 3f64.sqrt(),
        "rms {mean_rms}"
    );
}

#[test]
fn bad_shapes_are_errors() {
    let model = full_body(1.75, 72.0).expect("model");
    let w = vec![1.0; model.n_markers()];
    let e = inverse_kinematics(&model, &[0.0; 5], 1, &w, &IkSettings::default(), None).unwrap_err();
    assert!(e.to_string().contains("markers"), "{e}");
    let e = inverse_kinematics(
        &model,
        &vec![0.0; model.n_markers() * 3],
        1,
        &[1.0],
        &IkSettings::default(),
        None,
    )
    .unwrap_err();
    assert!(e.to_string().contains("weights"), "{e}");
}

#[test]
fn coordinate_tasks_pull_toward_their_targets_at_a_stationary_point_of_the_whole_cost() {
    use rea_core::data::Data;
    use rea_core::ik::CoordinateTask;
    use rea_core::kinematics::{forward_kinematics, marker_positions};
    use rea_core::spatial::Vec3;
    let (model, trial) = walk(0.05, Some((0.01, 4)));
    let (nq, nm) = (model.nq(), model.n_markers());
    let w = weights(&model);
    let one = &trial.markers[..nm * 3];
    let knee = model.coordinate_id("knee_angle_r").expect("knee").0;
    let hip = model.coordinate_id("hip_flexion_l").expect("hip").0;
    let mut s = IkSettings::default();
    let plain = inverse_kinematics(&model, one, 1, &w, &s, None).expect("ik");
    s.coordinate_tasks = vec![
        CoordinateTask {
            coordinate: "knee_angle_r".into(),
            weight: 0.05,
            value: Some(plain.q[knee] + 0.3),
        },
        // No value: the coordinate's default.
        CoordinateTask {
            coordinate: "hip_flexion_l".into(),
            weight: 0.05,
            value: None,
        },
    ];
    let res = inverse_kinematics(&model, one, 1, &w, &s, None).expect("ik");
    let q = &res.q[..nq];
    let dk = q[knee] - plain.q[knee];
    assert!(dk > 0.01 && dk < 0.3, "knee moved {dk} toward +0.3");
    let hip0 = model.coordinates()[hip].default;
    assert!((q[hip] - hip0).abs() < (plain.q[hip] - hip0).abs());
    // Independent check of the optimum: central differences of OpenSim's IK objective
    // (Simbody's Assembler: the markers' weighted mean 1/2 sum w r² / sum w by forward
    // kinematics, plus sum w_c (q - v)² over the tasks) vanish in every free coordinate.
    let meas = &trial.markers[..nm * 3];
    let w_sum: f64 = w.iter().filter(|w| **w > 0.0).sum();
    let mut data = Data::new(&model);
    let mut pts = vec![Vec3::zeros(); nm];
    let mut total = |q: &[f64]| {
        forward_kinematics(&model, &mut data, q);
        marker_positions(&model, &data, &mut pts);
        let mk: f64 = (0..nm)
            .map(|m| {
                w[m] * (pts[m] - Vec3::new(meas[3 * m], meas[3 * m + 1], meas[3 * m + 2]))
                    .norm_squared()
            })
            .sum();
        0.5 * mk / w_sum
            + 0.05 * (q[knee] - (plain.q[knee] + 0.3)).powi(2)
            + 0.05 * (q[hip] - hip0).powi(2)
    };
    let h = 1e-6;
    for i in 0..nq {
        let (mut a, mut b) = (q.to_vec(), q.to_vec());
        a[i] += h;
        b[i] -= h;
        let g = (total(&a) - total(&b)) / (2.0 * h);
        assert!(
            g.abs() < 1e-8,
            "d cost / d {} = {g:e}",
            model.coordinates()[i].name
        );
    }
    // Unknown coordinate: an error naming it.
    s.coordinate_tasks[0].coordinate = "knee_angle_x".into();
    let e = inverse_kinematics(&model, one, 1, &w, &s, None).unwrap_err();
    assert!(e.to_string().contains("knee_angle_x"), "{e}");
}

/// Regression (issue 20, the Rajagopal 2015 static pose): with a clamped coordinate whose
/// optimum lies beyond its bound, the projected Levenberg-Marquardt step was cut by the clamp
/// after it was computed for all coordinates, and the cut steps stalled short of the optimum
/// (on the Rajagopal static trial: cost 0.4 % above OpenSim's converged one, pelvis tilt 8 deg
/// off). Now the bound is an active constraint of the step. Independent check: the same frame
/// solved with the coordinate locked at that bound (no clamping involved) is the constrained
/// optimum; the clamped solve must reach it.
#[test]
fn regression_ik_stalled_at_a_clamped_bound() {
    let (model, trial) = walk(0.05, None);
    let nm = model.n_markers();
    let markers = &trial.markers[..nm * 3];
    let w = weights(&model);
    let mut checked = 0;
    for name in ["knee_angle_r", "hip_flexion_l", "ankle_angle_r"] {
        let id = model.coordinate_id(name).expect("c");
        let truth = trial.q[id.0];
        for bound in [truth - 0.25, truth + 0.25] {
            let mut clamped = model.to_builder();
            let c = clamped.coordinate_mut(id).expect("c");
            c.clamped = true;
            c.range = if bound < truth {
                [bound - 1.0, bound]
            } else {
                [bound, bound + 1.0]
            };
            let clamped = clamped.build().expect("model");
            let mut locked = model.to_builder();
            let c = locked.coordinate_mut(id).expect("c");
            c.locked = true;
            c.default = bound;
            let locked = locked.build().expect("model");
            let s = IkSettings::default();
            let a = inverse_kinematics(&clamped, markers, 1, &w, &s, None).expect("ik");
            let b = inverse_kinematics(&locked, markers, 1, &w, &s, Some(&a.q)).expect("ik");
            assert_eq!(a.q[id.0], bound, "{name}: the bound is active");
            let d =
                a.q.iter()
                    .zip(&b.q)
                    .map(|(x, y)| (x - y).abs())
                    .fold(0.0, f64::max);
            assert!(
                d <= 1e-7,
                "{name} held at {bound}: clamped solve {d:e} off the locked one"
            );
            checked += 1;
        }
    }
    assert_eq!(checked, 6);
}

/// The trial's markers turned by `heading` rad about the vertical (y) and moved by `shift`
/// m: the walk in another direction of the lab.
fn turned(markers: &[f64], heading: f64, shift: [f64; 3]) -> Vec<f64> {
    let (s, c) = heading.sin_cos();
    let mut out = markers.to_vec();
    for p in out.chunks_exact_mut(3) {
        let (x, z) = (p[0], p[2]);
        p[0] = c * x + s * z + shift[0];
        p[1] += shift[1];
        p[2] = -s * x + c * z + shift[2];
    }
    out
}

#[test]
fn rigid_fit_start_finds_the_global_search_minimum() {
    // The first frame's start from the pelvis markers' rigid fit against the global search
    // over 64 root orientations: the same minimum on every frame, for walks in four
    // directions (the last two outside the pelvis rotation's range: the fit falls back to
    // the search, so those agree bitwise).
    let (model, trial) = walk(0.4, Some((0.006, 3)));
    let w = weights(&model);
    let search = IkSettings {
        root_rigid_fit: false,
        ..Default::default()
    };
    for heading in [0.0, 1.0, -2.0, 2.8] {
        let markers = turned(&trial.markers, heading, [0.4, 0.02, -1.3]);
        let nf = trial.n_frames();
        let a = inverse_kinematics(&model, &markers, nf, &w, &IkSettings::default(), None)
            .expect("ik, rigid fit");
        let b = inverse_kinematics(&model, &markers, nf, &w, &search, None).expect("ik, search");
        let d =
            a.q.iter()
                .zip(&b.q)
                .map(|(x, y)| (x - y).abs())
                .fold(0.0, f64::max);
        assert!(d < 1e-7, "heading {heading}: max |q difference| {d:e}");
        let rms = a.rms.iter().zip(&b.rms).map(|(x, y)| (x - y).abs());
        assert!(rms.fold(0.0, f64::max) < 1e-9, "heading {heading}");
        assert!(
            a.rms[0] < 0.02,
            "heading {heading}: frame 0 rms {}",
            a.rms[0]
        );
    }
}

#[test]
fn rigid_fit_start_falls_back_to_the_global_search() {
    // Too few pelvis markers in the first frame (one of the three missing) and a pelvis
    // turned upside down by swapped labels: the global search runs, bitwise the same.
    let (model, trial) = walk(0.2, Some((0.006, 5)));
    let (nm, nf) = (model.n_markers(), trial.n_frames());
    let w = weights(&model);
    let search = IkSettings {
        root_rigid_fit: false,
        ..Default::default()
    };
    let pelvis: Vec<usize> = (0..nm)
        .filter(|&m| model.markers()[m].segment == model.base_segment())
        .collect();
    assert_eq!(pelvis.len(), 3, "the built-in pelvis markers");
    let mut missing = trial.markers.clone();
    missing[3 * pelvis[0]..3 * pelvis[0] + 3].fill(f64::NAN);
    // The pelvis markers turned over (half a turn about the lab's x axis through their
    // centroid), the others left: the rigid fit's pelvis is upside down, outside the tilt
    // and list ranges.
    let mut flipped = trial.markers.clone();
    let centroid = |i: usize| pelvis.iter().map(|&m| flipped[3 * m + i]).sum::<f64>() / 3.0;
    let (cy, cz) = (centroid(1), centroid(2));
    for &m in &pelvis {
        flipped[3 * m + 1] = 2.0 * cy - flipped[3 * m + 1];
        flipped[3 * m + 2] = 2.0 * cz - flipped[3 * m + 2];
    }
    for (what, markers) in [("missing", &missing), ("flipped", &flipped)] {
        let a =
            inverse_kinematics(&model, markers, nf, &w, &IkSettings::default(), None).expect("ik");
        let b = inverse_kinematics(&model, markers, nf, &w, &search, None).expect("ik");
        assert!(
            a.q.iter()
                .zip(&b.q)
                .all(|(x, y)| x.to_bits() == y.to_bits()),
            "{what}: not the global search's result"
        );
    }
}
