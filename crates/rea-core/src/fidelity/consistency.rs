//! Do the reactions and the markers agree? The whole-body centre of mass (COM) of the
//! measured motion against the COM path the reactions allow.
//!
//! REA holds the six whole-body equations exactly while the reactions stay (almost) as
//! measured (`force_sd` 1e-7 N, the paper's), so the COM of its motion is the double integral
//! of `ΣF / m + g` from an initial position and velocity. Where the measured motion's COM
//! does not follow that path, no residual-free motion with these reactions can be the
//! measured motion: REA has to move the body, usually the pelvis, by about the difference.
//! [`reaction_consistency`] measures it before anything is blamed on REA: per world axis,
//! the RMS distance between the measured COM and the best such path (initial position and
//! velocity fitted by least squares). It is a property of the data (model mass
//! distribution, plate calibration, marker placement, soft tissue), not of the solve.
//!
//! Measured (see docs/fidelity.md): Gait2354 subject01 0.5-2.0 s 3.7 / 2.8 / 2.0 mm (x, y,
//! z) with the measured reactions; the BMClab running trial 0.05-0.75 s 1.8 / 8.4 / 1.4 mm,
//! where REA's pelvis moves 7.0 mm vertically and OpenSim's RRA 10.7 mm.

use serde::Serialize;

use crate::com::center_of_mass;
use crate::data::Data;
use crate::error::{Error, Result};
use crate::kinematics::{forward_kinematics, segment_pose};
use crate::model::Model;
use crate::whole_body::root_translation_axes;

/// The COM distance between a motion and the path its reactions allow, per world axis.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ReactionConsistency {
    /// RMS over the frames, m, of the measured motion's COM minus the best path of the
    /// measured reactions (initial position and velocity fitted), world x, y, z. None along
    /// a world axis the model's root cannot translate (a planar pelvis's z, a locked
    /// translation): the root joint carries whatever force that axis needs, so the reactions
    /// say nothing about the COM there.
    pub measured: [Option<f64>; 3],
    /// The same with REA's reactions (after the estimated plate calibration): the COM change
    /// REA made, net of a constant and a linear drift. None where `measured` is.
    pub rea: [Option<f64>; 3],
    /// RMS over the frames, N, of REA's total reaction force minus the measured one, world
    /// x, y, z: how far REA bent the measured reactions (the plate calibration included; the
    /// paper's `force_sd` of 1e-7 N leaves only the calibration).
    pub force_change_rms: [f64; 3],
    /// The largest |REA's total reaction force minus the measured one| over the frames, N,
    /// world x, y, z.
    pub force_change_max: [f64; 3],
    /// Frames used.
    pub frames: usize,
}

/// The COM path of `force` (total reaction force per frame, N, world axes) on `time`:
/// the trapezoidal double integral of `F / m + g` from rest at the origin.
fn com_path(time: &[f64], force: &[[f64; 3]], mass: f64, gravity: [f64; 3]) -> Vec<[f64; 3]> {
    let n = time.len();
    let mut p = vec![[0.0; 3]; n];
    let mut v = [0.0; 3];
    let acc = |k: usize, a: usize| force[k][a] / mass + gravity[a];
    for k in 1..n {
        let dt = time[k] - time[k - 1];
        for a in 0..3 {
            let v_next = v[a] + 0.5 * (acc(k - 1, a) + acc(k, a)) * dt;
            p[k][a] = p[k - 1][a] + 0.5 * (v[a] + v_next) * dt;
            v[a] = v_next;
        }
    }
    p
}

/// RMS of `r` after removing its least-squares line `α + β t`.
pub(super) fn rms_after_line(time: &[f64], r: &[f64]) -> f64 {
    let n = r.len() as f64;
    let tm = time.iter().sum::<f64>() / n;
    let rm = r.iter().sum::<f64>() / n;
    let (mut stt, mut str_) = (0.0, 0.0);
    for (t, v) in time.iter().zip(r) {
        stt += (t - tm) * (t - tm);
        str_ += (t - tm) * (v - rm);
    }
    let beta = if stt > 0.0 { str_ / stt } else { 0.0 };
    let ss: f64 = time
        .iter()
        .zip(r)
        .map(|(t, v)| {
            let e = v - rm - beta * (t - tm);
            e * e
        })
        .sum();
    (ss / n).sqrt()
}

/// The consistency of the measured coordinates `measured_q` (n_frames x nq, the filtered
/// coordinates REA tracks) with the total measured reaction force `measured_force` and with
/// REA's `rea_force` (each n_frames, N, world axes; zero where no foot is loaded), on
/// `time` (s). Needs at least 3 frames and a model with mass.
pub fn reaction_consistency(
    model: &Model,
    time: &[f64],
    measured_q: &[f64],
    measured_force: &[[f64; 3]],
    rea_force: &[[f64; 3]],
) -> Result<ReactionConsistency> {
    let nf = time.len();
    let nq = model.nq();
    if measured_q.len() != nf * nq || measured_force.len() != nf || rea_force.len() != nf {
        return Err(Error::shape(
            "reaction consistency: coordinates and forces",
            format!("{nf} frames x {nq} coordinates and {nf} forces"),
            format!(
                "{} coordinates, {} and {} forces",
                measured_q.len(),
                measured_force.len(),
                rea_force.len()
            ),
        ));
    }
    let mass = model.total_mass();
    if nf < 3 || mass <= 0.0 {
        return Err(Error::invalid(
            "reaction consistency: frames and model mass",
            "at least 3 frames and a positive mass",
            format!("{nf} frames and {mass} kg"),
        ));
    }
    let g = model.gravity();
    let gravity = [g[0], g[1], g[2]];
    let mut data = Data::new(model);
    // The root's translation directions are those of its joint, the same at every frame of
    // a model whose root translations are ground-fixed (OpenSim's pelvis); taken at the first.
    forward_kinematics(model, &mut data, &measured_q[..nq]);
    let root_origin = segment_pose(model, &data, super::root_segment(model)).trans;
    let free = root_translation_axes(model, &data, root_origin);
    let com: Vec<[f64; 3]> = (0..nf)
        .map(|k| {
            forward_kinematics(model, &mut data, &measured_q[k * nq..(k + 1) * nq]);
            let c = center_of_mass(model, &data).1;
            [c[0], c[1], c[2]]
        })
        .collect();
    let misfit = |force: &[[f64; 3]]| {
        let path = com_path(time, force, mass, gravity);
        [0, 1, 2].map(|a| {
            (free[a] > 0.0).then(|| {
                let r: Vec<f64> = (0..nf).map(|k| com[k][a] - path[k][a]).collect();
                rms_after_line(time, &r)
            })
        })
    };
    let (mut force_change_rms, mut force_change_max) = ([0.0; 3], [0.0; 3]);
    for (m, r) in measured_force.iter().zip(rea_force) {
        for a in 0..3 {
            let d = r[a] - m[a];
            force_change_rms[a] += d * d / nf as f64;
            force_change_max[a] = f64::max(force_change_max[a], d.abs());
        }
    }
    Ok(ReactionConsistency {
        measured: misfit(measured_force),
        rea: misfit(rea_force),
        force_change_rms: force_change_rms.map(f64::sqrt),
        force_change_max,
        frames: nf,
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests: a failed unwrap is a failed test
mod tests {
    use super::*;

    /// A parabola from a constant force is integrated exactly by the trapezoid rule.
    #[test]
    fn com_path_of_a_constant_force_is_a_parabola() {
        let time: Vec<f64> = (0..101).map(|k| k as f64 * 0.01).collect();
        let p = com_path(&time, &vec![[2.0, 0.0, -1.0]; 101], 2.0, [0.0, -9.0, 0.0]);
        for (t, p) in time.iter().zip(&p) {
            assert!((p[0] - 0.5 * t * t).abs() < 1e-12);
            assert!((p[1] + 4.5 * t * t).abs() < 1e-12);
            assert!((p[2] + 0.25 * t * t).abs() < 1e-12);
        }
    }

    /// The built-in model translating with fixed joints: its COM follows the pelvis, so
    /// reactions `m (p̈ − g)` agree exactly, and a constant lateral bias `b` leaves the
    /// parabola `b t² / 2m` less its best line: `b T² / (12 √5 m)` RMS over [0, T] (the
    /// continuum value; the grid here is fine enough for 1 %).
    #[test]
    fn consistent_reactions_agree_and_a_bias_shows_as_its_parabola() {
        let model = crate::builtin::full_body(1.75, 72.0).unwrap();
        let nq = model.nq();
        let m = model.total_mass();
        let g = model.gravity();
        let [tx, ty, tz] =
            ["pelvis_tx", "pelvis_ty", "pelvis_tz"].map(|n| model.coordinate_id(n).unwrap().0);
        let (n, dt) = (241, 1.0 / 120.0);
        let time: Vec<f64> = (0..n).map(|k| k as f64 * dt).collect();
        let w = 2.0 * std::f64::consts::PI * 1.8;
        let mut q = Vec::with_capacity(n * nq);
        let mut force = Vec::with_capacity(n);
        for &t in &time {
            let mut row = model.default_q();
            row[tx] += 1.2 * t;
            row[ty] += 0.03 * (w * t).sin();
            row[tz] += 0.02 * (0.5 * w * t).cos();
            q.extend_from_slice(&row);
            let acc = [
                0.0,
                -0.03 * w * w * (w * t).sin(),
                -0.02 * 0.25 * w * w * (0.5 * w * t).cos(),
            ];
            force.push([0, 1, 2].map(|a| m * (acc[a] - g[a])));
        }
        let bias = 4.0;
        let biased: Vec<[f64; 3]> = force.iter().map(|f| [f[0], f[1], f[2] + bias]).collect();
        let c = reaction_consistency(&model, &time, &q, &force, &biased).unwrap();
        // The trapezoid's error on the sine is O(dt²): well under 0.05 mm here.
        let measured = c.measured.map(Option::unwrap);
        let rea = c.rea.map(Option::unwrap);
        for a in 0..3 {
            assert!(measured[a] < 5e-5, "axis {a}: {measured:?}");
        }
        let t_end = time[n - 1];
        let expected = bias * t_end * t_end / (12.0 * 5f64.sqrt() * m);
        assert!(
            (rea[2] - expected).abs() < 0.01 * expected,
            "{} vs {expected}",
            rea[2]
        );
        assert!(rea[0] < 1e-9 && rea[1] < 5e-5, "{rea:?}");
        // The force change is the bias on z, nothing elsewhere.
        assert_eq!(c.force_change_rms[0], 0.0);
        assert_eq!(c.force_change_max[1], 0.0);
        assert!(
            (c.force_change_rms[2] - bias).abs() < 1e-9,
            "{:?}",
            c.force_change_rms
        );
        assert!(
            (c.force_change_max[2] - bias).abs() < 1e-9,
            "{:?}",
            c.force_change_max
        );
        assert_eq!(c.frames, n);
        // Shapes are checked.
        assert!(reaction_consistency(&model, &time, &q[nq..], &force, &force).is_err());
    }

    #[test]
    fn a_line_is_removed_and_a_parabola_is_not() {
        // The residual of t² on [0, 1] after its best line is t² − t + 1/6: RMS 1/(6 √5).
        let time: Vec<f64> = (0..1001).map(|k| k as f64 * 0.001).collect();
        let line: Vec<f64> = time.iter().map(|t| 3.0 - 2.0 * t).collect();
        assert!(rms_after_line(&time, &line) < 1e-14);
        let par: Vec<f64> = time.iter().map(|t| t * t).collect();
        let r = rms_after_line(&time, &par);
        assert!((r - 1.0 / (6.0 * 5f64.sqrt())).abs() < 5e-4, "{r}");
    }
}
