//! Does the measured motion conserve its angular momentum in flight? With no reaction the
//! whole-body angular momentum about the centre of mass (COM) cannot change, so REA's
//! residual-free motion keeps it constant through a flight phase. The measured motion often
//! does not: it is the small difference of large, opposite momenta (in running the pelvis
//! and legs turning one way, the trunk and arms the other), and errors of the markers, of
//! the filtered derivatives or of the model's mass distribution leave a net change with
//! nothing to apply it. REA must then turn the body away from the measurement, and the
//! frame step puts the turn where it is cheapest, in the root rotations
//! (`root_rotation_acceleration_sd` 10 rad/s² against 1 for the joints, paper section 2.8).
//!
//! [`flight_momentum`] measures this per flight before anything is blamed on the solve: the
//! measured angular momentum about the COM at the flight's first frame and its change to the
//! last, the moment about the COM that change needs, and the whole-body rotation it implies
//! (`θ(t) = ∫ I(s)⁻¹ (H(s) − H(t₀)) ds`, `I` the locked-shape inertia about the COM: the
//! orientation a motion with the measured joint motion and the take-off momentum differs
//! from the measured by, to first order). Its value at the flight's end, and the least RMS
//! any residual-free motion can reach (a line `α + β t` fitted: any initial orientation and
//! momentum), are properties of the data, not of REA; the fidelity checks quote them
//! ([`super::Fidelity::attach_flight_momentum`]).
//!
//! Measured (docs/fidelity.md): BMClab's running trial, last flight 0.667-0.767 s: the
//! measured vertical angular momentum rises by 1.45 kg m²/s (the pelvis term falls by
//! 5.9, the lumbar one rises by 6.5), a moment of up to 37 N m about the COM with no
//! reaction.

use serde::Serialize;

use crate::com::{center_of_mass, momentum};
use crate::data::Data;
use crate::dynamics::required_ground_wrench;
use crate::error::{Error, Result};
use crate::kinematics::{forward_kinematics_velocity, segment_pose};
use crate::model::{Model, SegmentId};
use crate::spatial::{Mat3, Vec3};

/// The measured motion's angular momentum about its COM over one flight phase (world axes).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FlightMomentum {
    /// First and last frame of the flight (indices into the frames given).
    pub frames: [usize; 2],
    /// Their times, s.
    pub time: [f64; 2],
    /// Angular momentum about the COM at the first frame, kg m²/s.
    pub start: [f64; 3],
    /// Its change from the first to the last frame, kg m²/s (0 for a ballistic body).
    pub change: [f64; 3],
    /// Largest |moment about the COM| the measured motion needs over the flight, N m (the
    /// rate of its angular momentum: there is no reaction to supply it).
    pub moment_max: [f64; 3],
    /// The whole-body rotation at the last frame, rad, by which a motion with the measured
    /// joint motion and the first frame's angular momentum differs from the measured one
    /// (`θ(t₁)` of the module docs).
    pub end_drift: [f64; 3],
    /// The least RMS of that difference over the flight, rad, that any residual-free motion
    /// reaches (initial orientation and angular momentum free: `θ` net of its least-squares
    /// line).
    pub misfit_rms: [f64; 3],
}

/// World inertia of the whole body about its COM `c` with the shape frozen (kg m²), for the
/// poses in `data`.
fn locked_inertia(model: &Model, data: &Data, c: &Vec3) -> Mat3 {
    let mut inertia = Mat3::zeros();
    for (k, s) in model.segments().iter().enumerate() {
        let pose = segment_pose(model, data, SegmentId(k));
        let r = pose.apply_point(&s.com) - c;
        inertia += pose.rot * s.inertia * pose.rot.transpose()
            + (Mat3::identity() * r.norm_squared() - r * r.transpose()) * s.mass;
    }
    inertia
}

/// [`FlightMomentum`] of each flight `[first, last]` (inclusive frame indices into `time`)
/// of the motion `q`, `qd`, `qdd` (n_frames x nq each: the measured, filtered coordinates
/// and their derivatives). Flights under 3 frames are left out (nothing to integrate).
pub fn flight_momentum(
    model: &Model,
    time: &[f64],
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
    flights: &[[usize; 2]],
) -> Result<Vec<FlightMomentum>> {
    let nf = time.len();
    let nq = model.nq();
    if q.len() != nf * nq || qd.len() != nf * nq || qdd.len() != nf * nq {
        return Err(Error::shape(
            "flight momentum: coordinates and their derivatives",
            format!("{nf} frames x {nq} coordinates = {} each", nf * nq),
            format!("{}, {} and {}", q.len(), qd.len(), qdd.len()),
        ));
    }
    if let Some(f) = flights.iter().find(|f| f[0] > f[1] || f[1] >= nf) {
        return Err(Error::invalid(
            "flight momentum: flight frames",
            format!("first <= last < {nf}"),
            format!("{f:?}"),
        ));
    }
    let mut data = Data::new(model);
    let mut out = Vec::new();
    for &[f0, f1] in flights.iter().filter(|f| f[1] >= f[0] + 2) {
        let n = f1 - f0 + 1;
        let mut h = Vec::with_capacity(n);
        let mut inv = Vec::with_capacity(n);
        let mut moment_max = [0.0f64; 3];
        for k in f0..=f1 {
            let rows = k * nq..(k + 1) * nq;
            forward_kinematics_velocity(model, &mut data, &q[rows.clone()], &qd[rows.clone()]);
            let (_, c) = center_of_mass(model, &data);
            let p = momentum(model, &data);
            h.push(p.n - c.cross(&p.f));
            let i = locked_inertia(model, &data, &c);
            inv.push(i.try_inverse().unwrap_or_else(Mat3::zeros));
            let w = required_ground_wrench(
                model,
                &mut data,
                &q[rows.clone()],
                &qd[rows.clone()],
                &qdd[rows],
            );
            let m = w.n - c.cross(&w.f);
            for a in 0..3 {
                moment_max[a] = moment_max[a].max(m[a].abs());
            }
        }
        // θ by the trapezoidal rule of I⁻¹ (H − H₀).
        let mut theta = vec![Vec3::zeros(); n];
        for j in 1..n {
            let dt = time[f0 + j] - time[f0 + j - 1];
            let w0 = inv[j - 1] * (h[j - 1] - h[0]);
            let w1 = inv[j] * (h[j] - h[0]);
            theta[j] = theta[j - 1] + (w0 + w1) * (0.5 * dt);
        }
        let t = &time[f0..=f1];
        let misfit_rms = [0, 1, 2].map(|a| {
            let th: Vec<f64> = theta.iter().map(|v| v[a]).collect();
            super::consistency::rms_after_line(t, &th)
        });
        let (h0, h1, end) = (h[0], h[n - 1], theta[n - 1]);
        out.push(FlightMomentum {
            frames: [f0, f1],
            time: [time[f0], time[f1]],
            start: [h0.x, h0.y, h0.z],
            change: [h1.x - h0.x, h1.y - h0.y, h1.z - h0.z],
            moment_max,
            end_drift: [end.x, end.y, end.z],
            misfit_rms,
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::builtin::{DEFAULT_HEIGHT, DEFAULT_MASS, full_body};

    /// The built-in model in a fixed, asymmetric pose, spinning about the vertical with a
    /// constant angular acceleration `alpha` from rest: q, q̇, q̈ on `n` frames of `h`.
    fn spin(
        model: &Model,
        alpha: f64,
        n: usize,
        h: f64,
    ) -> (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>) {
        let nq = model.nq();
        let id = |name: &str| model.coordinate_id(name).unwrap().0;
        let (rot, ty) = (id("pelvis_rotation"), id("pelvis_ty"));
        let mut pose = vec![0.0; nq];
        pose[ty] = 1.0;
        for (name, v) in [
            ("hip_flexion_r", 0.5),
            ("knee_angle_l", -0.8),
            ("lumbar_bending", 0.1),
        ] {
            if let Ok(c) = model.coordinate_id(name) {
                pose[c.0] = v;
            }
        }
        let time: Vec<f64> = (0..n).map(|k| k as f64 * h).collect();
        let (mut q, mut qd, mut qdd) = (Vec::new(), Vec::new(), Vec::new());
        for t in &time {
            let mut row = pose.clone();
            row[rot] = 0.5 * alpha * t * t;
            q.extend_from_slice(&row);
            let mut v = vec![0.0; nq];
            v[rot] = alpha * t;
            qd.extend_from_slice(&v);
            let mut a = vec![0.0; nq];
            a[rot] = alpha;
            qdd.extend_from_slice(&a);
        }
        (time, q, qd, qdd)
    }

    #[test]
    fn a_rigid_spin_turns_by_its_closed_form() {
        // A rigid body spinning about the vertical: ω = α t, so the rotation a motion with
        // the take-off momentum (rest) differs by is ½ α T², about world y only; net of its
        // least-squares line, ½ α (t² − line) has RMS ½ α T² / (6 √5) (continuous; on the 31
        // samples that of the discrete line). The momentum changes by I_c α T about y
        // (I_c: inertia about the COM, positive), and its rate is not zero: this motion
        // needs a moment, a ballistic body could not do it.
        let model = full_body(DEFAULT_HEIGHT, DEFAULT_MASS).unwrap();
        let (alpha, n, h) = (2.0, 31, 0.1 / 30.0);
        let (time, q, qd, qdd) = spin(&model, alpha, n, h);
        let f = flight_momentum(&model, &time, &q, &qd, &qdd, &[[0, n - 1]]).unwrap();
        assert_eq!(f.len(), 1);
        let f = &f[0];
        let t = time[n - 1];
        let end = 0.5 * alpha * t * t;
        assert!((f.end_drift[1] - end).abs() < 1e-9 * end, "{f:?}");
        assert!(
            f.end_drift[0].abs() < 1e-12 && f.end_drift[2].abs() < 1e-12,
            "{f:?}"
        );
        // The discrete least-squares line through ½ α t_k², by the normal equations.
        let th: Vec<f64> = time.iter().map(|t| 0.5 * alpha * t * t).collect();
        let m = n as f64;
        let (st, sth) = (time.iter().sum::<f64>(), th.iter().sum::<f64>());
        let stt = time.iter().map(|t| t * t).sum::<f64>();
        let stth = time.iter().zip(&th).map(|(t, v)| t * v).sum::<f64>();
        let beta = (m * stth - st * sth) / (m * stt - st * st);
        let a0 = (sth - beta * st) / m;
        let ss: f64 = time
            .iter()
            .zip(&th)
            .map(|(t, v)| (v - a0 - beta * t).powi(2))
            .sum();
        let misfit = (ss / m).sqrt();
        assert!(
            (f.misfit_rms[1] / misfit - 1.0).abs() < 1e-9,
            "{} vs {misfit}",
            f.misfit_rms[1]
        );
        // ... which is near the continuous ½ α T² / (6 √5).
        assert!((misfit / (end / (6.0 * 5f64.sqrt())) - 1.0).abs() < 0.1);
        assert!(f.change[1] > 0.0 && f.moment_max[1] > 0.0, "{f:?}");
        assert!(f.start.iter().all(|v| v.abs() < 1e-12), "{f:?}");
        // The moment about the COM is the rate of the momentum: the change over the flight
        // by the RNEA moments (trapezoid) equals the change of `momentum` (two code paths).
        let mut data = Data::new(&model);
        let nq = model.nq();
        let mut integral = 0.0;
        let mut prev = None;
        for k in 0..n {
            let r = k * nq..(k + 1) * nq;
            let w =
                required_ground_wrench(&model, &mut data, &q[r.clone()], &qd[r.clone()], &qdd[r]);
            let (_, c) = center_of_mass(&model, &data);
            let m = (w.n - c.cross(&w.f)).y;
            if let Some(p) = prev {
                integral += 0.5 * (p + m) * h;
            }
            prev = Some(m);
        }
        assert!(
            (integral - f.change[1]).abs() < 1e-3 * f.change[1],
            "{integral} vs {}",
            f.change[1]
        );
    }

    #[test]
    fn a_motion_at_rest_has_nothing_to_report_and_bad_frames_are_refused() {
        let model = full_body(DEFAULT_HEIGHT, DEFAULT_MASS).unwrap();
        let (time, q, qd, qdd) = spin(&model, 0.0, 10, 0.01);
        let f = flight_momentum(&model, &time, &q, &qd, &qdd, &[[2, 8], [9, 9]]).unwrap();
        assert_eq!(f.len(), 1, "a one-frame flight is left out");
        assert_eq!(f[0].frames, [2, 8]);
        assert!(
            f[0].end_drift
                .iter()
                .chain(&f[0].change)
                .all(|v| v.abs() < 1e-12)
        );
        assert!(flight_momentum(&model, &time, &q, &qd, &qdd, &[[3, 10]]).is_err());
        assert!(flight_momentum(&model, &time, &q[1..], &qd, &qdd, &[]).is_err());
    }
}
