//! The evaluation protocol of Remy & Thelen (2009), sections 2.8 and 3 (Tables 2–4,
//! Figs. 5–7), as a reusable benchmark: synthetic truth from [`crate::synth`] (never the REA
//! code path) on the built-in model, white marker noise of several SDs (force plates
//! unaltered), constant marker offsets on top of 9 mm noise, and three arms run through the
//! same pipeline a user runs: the standard pipeline (IK, 6 Hz low-pass, spline derivatives,
//! inverse dynamics with the measured reactions), REA `full` and REA `pelvis`.
//!
//! | need | use |
//! |---|---|
//! | the trials of a protocol | [`Protocol`] ([`Protocol::paper`], [`Protocol::quick`]), [`run_protocol`] |
//! | truth driven by a recorded trial's coordinates | [`kinematics::RealKinematics`] |
//! | the tables with the paper's numbers | [`tables::results_markdown`] |
//! | the plots like Figs. 5–7 | [`figures::figures`] |
//! | the headline claims as pass/fail | [`claims::check_claims`] |

pub mod claims;
pub mod figures;
pub mod kinematics;
pub mod tables;

use serde::{Deserialize, Serialize};

use crate::builtin::full_body;
use crate::error::Result;
use crate::model::{CoordinateKind, Model};
use crate::pipeline::{PipelineResult, PipelineSettings, Window, run};
use crate::rea::OptimizeMode;
use crate::rea::solve::no_observer;
use crate::synth::{SynthSettings, SyntheticTrial, synthesize};

use kinematics::RealKinematics;

/// The flexion/extension coordinates of Table 4 (lumbar, hip, knee, ankle; both sides).
pub const TABLE4_COORDINATES: [(&str, &[&str]); 4] = [
    ("back", &["lumbar_extension"]),
    ("hip", &["hip_flexion_r", "hip_flexion_l"]),
    ("knee", &["knee_angle_r", "knee_angle_l"]),
    ("ankle", &["ankle_angle_r", "ankle_angle_l"]),
];

/// The arms of a trial: the standard pipeline, the paper's REA `full` and `pelvis`, and
/// `pelvis` without offset estimation (an analysis arm, not the paper's).
pub const ARMS: [&str; 4] = ["standard", "full", "pelvis", NO_OFFSET_ARM];
/// Name of REA `pelvis` with the offset fixed at zero.
pub const NO_OFFSET_ARM: &str = "pelvis, offset fixed at 0";

/// Metrics of one arm on one trial.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ArmMetrics {
    pub arm: String,
    /// Joint-moment RMS error vs truth, Nm: back, hip, knee, ankle, all non-root joints.
    pub moment_rms: [f64; 5],
    /// Pelvis residual force / moment RMS (norm of the 3 components), N and Nm.
    pub residual_force_rms: f64,
    pub residual_moment_rms: f64,
    /// Marker error vs the true markers (RMS over frames and markers), m.
    pub marker_rms: f64,
    /// Pelvis position error vs truth (RMS of the 3-D translation error), m.
    pub pelvis_rms: f64,
    /// Joint-angle error vs truth (RMS over non-root rotational coordinates), rad.
    pub angle_rms: f64,
    /// Estimated offset error vs the true offset (norm), m; the standard pipeline estimates
    /// none, so its error is the true offset's norm.
    pub offset_error: f64,
    /// The same per axis (estimate − truth; X anterior, Y up, Z right), m.
    pub offset_error_xyz: [f64; 3],
    /// (nq) RMS over the window of this arm's q minus the standard pipeline's (IK, 6 Hz)
    /// q per coordinate, rad or m: the quantity of the paper's Table 3 (zero for `standard`).
    pub change_rms: Vec<f64>,
    /// (nq) RMS error of q vs truth per coordinate, rad or m.
    pub error_rms: Vec<f64>,
    pub seconds: f64,
}

/// One trial of the protocol.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct TrialMetrics {
    /// What drove the truth: `gait` (the built-in gait cycle) or `kinematics` (a file).
    pub truth: Truth,
    pub noise_mm: f64,
    pub offset_mm: f64,
    pub seed: u64,
    pub arms: Vec<ArmMetrics>,
}

fn rms(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x * x, n + 1));
    if n == 0 {
        f64::NAN
    } else {
        (s / n as f64).sqrt()
    }
}

/// The [`ArmMetrics`] of one arm (`standard`: the standard pipeline's IK and inverse
/// dynamics; else REA's result) against the synthetic truth, over the result's window.
fn metrics(
    model: &Model,
    truth: &SyntheticTrial,
    res: &PipelineResult,
    arm: &str,
    standard: bool,
    true_offset: [f64; 3],
    seconds: f64,
) -> ArmMetrics {
    let nq = model.nq();
    let [a, b] = res.window;
    let r = &res.rea;
    let (q, moments): (&[f64], &[f64]) = if standard {
        (&res.q_filtered[a * nq..(b + 1) * nq], &r.moments_before)
    } else {
        (&r.q, &r.moments)
    };
    let nf = b - a + 1;
    let roots = model.root_coordinates();
    let joints: Vec<usize> = (0..nq).filter(|i| !roots.contains(i)).collect();
    let moment_rms = moment_errors(model, truth, moments, (a, nf), &joints);
    let res_src = if standard {
        &r.residual_before
    } else {
        &r.residual_after
    };
    let residual_force_rms = rms(res_src
        .iter()
        .map(|x| (x[0] * x[0] + x[1] * x[1] + x[2] * x[2]).sqrt()));
    let residual_moment_rms = rms(res_src
        .iter()
        .map(|x| (x[3] * x[3] + x[4] * x[4] + x[5] * x[5]).sqrt()));
    let (pelvis_rms, angle_rms) = pose_errors(model, truth, q, (a, nf), (&roots, &joints));
    // The estimate of the true offset is −r.offset: REA adds its offset to the measured
    // markers, the synthetic one was added to them (both as in the paper's section 2.7).
    let offset_error_xyz: [f64; 3] = std::array::from_fn(|c| {
        if standard {
            -true_offset[c]
        } else {
            -r.offset[c] - true_offset[c]
        }
    });
    let offset_error = offset_error_xyz.iter().map(|e| e * e).sum::<f64>().sqrt();
    let q_std = &res.q_filtered[a * nq..(b + 1) * nq];
    let per_coordinate = |reference: &dyn Fn(usize, usize) -> f64| -> Vec<f64> {
        (0..nq)
            .map(|i| rms((0..nf).map(|k| q[k * nq + i] - reference(k, i))))
            .collect()
    };
    let change_rms = per_coordinate(&|k, i| q_std[k * nq + i]);
    let error_rms = per_coordinate(&|k, i| truth.q[(a + k) * nq + i]);
    ArmMetrics {
        arm: arm.into(),
        moment_rms,
        residual_force_rms,
        residual_moment_rms,
        marker_rms: marker_error_rms(model, truth, q, (a, nf)),
        pelvis_rms,
        angle_rms,
        offset_error,
        offset_error_xyz,
        change_rms,
        error_rms,
        seconds,
    }
}

/// The pose errors of `q` (`nf` window frames from frame `a`, `nf x nq`) against the truth:
/// RMS over frames of the root translation error's norm, m, and RMS of the errors of the
/// rotational `joints` coordinates, rad.
fn pose_errors(
    model: &Model,
    truth: &SyntheticTrial,
    q: &[f64],
    (a, nf): (usize, usize),
    (roots, joints): (&[usize], &[usize]),
) -> (f64, f64) {
    let nq = model.nq();
    let of_kind = |coords: &[usize], kind: CoordinateKind| -> Vec<usize> {
        coords
            .iter()
            .copied()
            .filter(|&i| model.coordinates()[i].kind == kind)
            .collect()
    };
    let trans = of_kind(roots, CoordinateKind::Translational);
    let pelvis_rms = rms((0..nf).map(|k| {
        trans
            .iter()
            .map(|&i| (q[k * nq + i] - truth.q[(a + k) * nq + i]).powi(2))
            .sum::<f64>()
            .sqrt()
    }));
    let angles = of_kind(joints, CoordinateKind::Rotational);
    let angle_rms = rms(angles
        .iter()
        .flat_map(|&i| (0..nf).map(move |k| q[k * nq + i] - truth.q[(a + k) * nq + i])));
    (pelvis_rms, angle_rms)
}

/// RMS error of the joint moments `moments` (`nf` window frames from frame `a`, `nf x nq`)
/// against the truth: per joint group of Table 4, then over all `joints`, Nm.
fn moment_errors(
    model: &Model,
    truth: &SyntheticTrial,
    moments: &[f64],
    (a, nf): (usize, usize),
    joints: &[usize],
) -> [f64; 5] {
    let nq = model.nq();
    let idx = |name: &str| model.coordinate_id(name).map(|c| c.0).ok();
    let mom_err = |coords: &[usize]| {
        rms(coords
            .iter()
            .flat_map(|&i| (0..nf).map(move |k| moments[k * nq + i] - truth.tau[(a + k) * nq + i])))
    };
    let mut moment_rms = [0.0; 5];
    for (j, (_, names)) in TABLE4_COORDINATES.iter().enumerate() {
        let c: Vec<usize> = names.iter().filter_map(|n| idx(n)).collect();
        moment_rms[j] = mom_err(&c);
    }
    moment_rms[4] = mom_err(joints);
    moment_rms
}

/// RMS distance between the model's markers at the coordinates `q` (`nf` window frames
/// from frame `a`) and the true marker positions, m.
fn marker_error_rms(
    model: &Model,
    truth: &SyntheticTrial,
    q: &[f64],
    (a, nf): (usize, usize),
) -> f64 {
    let nq = model.nq();
    let nm = model.n_markers();
    // Marker error vs the true markers: model markers at q.
    let mut data = crate::data::Data::new(model);
    let mut pts = vec![crate::spatial::Vec3::zeros(); nm];
    let mut errs = Vec::with_capacity(nf * nm);
    for k in 0..nf {
        crate::kinematics::forward_kinematics(model, &mut data, &q[k * nq..(k + 1) * nq]);
        crate::kinematics::marker_positions(model, &data, &mut pts);
        for m in 0..nm {
            let t = &truth.markers_true[((a + k) * nm + m) * 3..((a + k) * nm + m) * 3 + 3];
            errs.push(
                ((pts[m].x - t[0]).powi(2) + (pts[m].y - t[1]).powi(2) + (pts[m].z - t[2]).powi(2))
                    .sqrt(),
            );
        }
    }
    rms(errs.into_iter())
}

/// Seconds of a recorded-kinematics trial left out of the analysed window at each end.
/// 0.1 s: the filters and splines see the data outside, so the ends carry little end
/// effect, and the window stays as long as possible (1.0 s of subject01's 1.2 s). A longer
/// window matters: the vertical offset is observable only through the moments of the
/// horizontal reactions, and with 0.25 s margins (a 0.7 s window) REA's pelvis height
/// moved 20–28 mm instead of 3–4 mm at 9 mm noise (measured on seed 903009), while the
/// standard pipeline's moment error changed by 2 % (so end effects were not the issue).
pub const KINEMATICS_MARGIN: f64 = 0.1;

/// What drives the synthetic truth of a group of trials.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Truth {
    /// The built-in gait cycle ([`crate::gait::GaitPattern`]).
    Gait,
    /// The recorded coordinates given to [`run_protocol`] ([`RealKinematics`]).
    Kinematics,
}

/// One group of trials: same truth, noise and offset, seeds `seed0 + t`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Group {
    pub truth: Truth,
    pub noise_mm: f64,
    /// Constant marker offset, mm, added to every axis (paper section 2.8, data set 3).
    pub offset_mm: f64,
    pub trials: usize,
    pub seed0: u64,
}

/// The trials of one benchmark run.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Protocol {
    pub groups: Vec<Group>,
}

impl Protocol {
    /// The paper's protocol (section 2.8): noise 3–15 mm × `trials`, offsets 0–25 mm on
    /// 9 mm noise × `trials`; without noise, offsets 0 and 15 mm (one trial each: they are
    /// deterministic; the offset's observability); with recorded kinematics also their
    /// truth at 0 mm (one trial) and 9 mm noise × `trials`. The seeds of trial `t` are
    /// `base_seed + 1000 i + t` for noise level `i` and `base_seed + 500000 + 1000 i + t` for
    /// offset `i` (as in the first committed run), `base_seed + 900000 + ...` for the
    /// recorded-kinematics groups.
    pub fn paper(trials: usize, base_seed: u64, kinematics: bool) -> Self {
        let g = |truth, noise_mm, offset_mm, trials, seed0| Group {
            truth,
            noise_mm,
            offset_mm,
            trials,
            seed0,
        };
        let mut groups = Vec::new();
        for (i, noise) in [3.0, 6.0, 9.0, 12.0, 15.0].into_iter().enumerate() {
            groups.push(g(
                Truth::Gait,
                noise,
                0.0,
                trials,
                base_seed + 1000 * i as u64,
            ));
        }
        for (i, off) in [0.0, 5.0, 10.0, 15.0, 20.0, 25.0].into_iter().enumerate() {
            let seed0 = base_seed + 500_000 + 1000 * i as u64;
            groups.push(g(Truth::Gait, 9.0, off, trials, seed0));
        }
        // Observability of the offset without noise (deterministic: one trial each).
        groups.push(g(Truth::Gait, 0.0, 0.0, 1, base_seed + 800_000));
        groups.push(g(Truth::Gait, 0.0, 15.0, 1, base_seed + 801_000));
        if kinematics {
            groups.push(g(Truth::Kinematics, 0.0, 0.0, 1, base_seed + 900_000));
            groups.push(g(Truth::Kinematics, 9.0, 0.0, trials, base_seed + 901_000));
        }
        Self { groups }
    }

    /// The CI subset: the first two 9 mm trials of [`Self::paper`] (same seeds), one trial
    /// at the largest offset (25 mm on 9 mm noise), and with recorded kinematics their
    /// noise-free trial and one at 9 mm. Enough to check every headline claim of [`claims::check_claims`].
    pub fn quick(base_seed: u64, kinematics: bool) -> Self {
        let mut groups = vec![
            Group {
                truth: Truth::Gait,
                noise_mm: 9.0,
                offset_mm: 0.0,
                trials: 2,
                seed0: base_seed + 2000,
            },
            Group {
                truth: Truth::Gait,
                noise_mm: 9.0,
                offset_mm: 25.0,
                trials: 1,
                seed0: base_seed + 505_000,
            },
        ];
        if kinematics {
            for (noise_mm, seed0) in [(0.0, base_seed + 900_000), (9.0, base_seed + 901_000)] {
                groups.push(Group {
                    truth: Truth::Kinematics,
                    noise_mm,
                    offset_mm: 0.0,
                    trials: 1,
                    seed0,
                });
            }
        }
        Self { groups }
    }

    /// Number of trials.
    pub fn n_trials(&self) -> usize {
        self.groups.iter().map(|g| g.trials).sum()
    }
}

/// Runs one trial with all three arms: truth from `truth` (the built-in gait when `None`).
/// With recorded kinematics the analysed window is their span less [`KINEMATICS_MARGIN`] at
/// each end (a
/// recorded trial rarely holds a whole cycle from strike to strike: subject01's IK spans
/// 0.4–1.6 s, its right strikes are 1.24 s apart); the data outside still feed filters and
/// splines.
pub fn run_trial(
    model: &Model,
    truth_source: Option<&RealKinematics>,
    noise_mm: f64,
    offset_mm: f64,
    seed: u64,
) -> Result<TrialMetrics> {
    let o = offset_mm * 1e-3;
    let offset = [o, o, o];
    let (truth, window) = match truth_source {
        None => (
            synthesize(
                model,
                &SynthSettings {
                    noise_sd: noise_mm * 1e-3,
                    offset,
                    seed,
                    duration: 2.2,
                    ..Default::default()
                },
            )?,
            Window::Cycle,
        ),
        Some(real) => (
            real.synthesize(model, 120.0, noise_mm * 1e-3, offset, seed)?,
            Window::Range {
                start: real.span[0] + KINEMATICS_MARGIN,
                end: real.span[1] - KINEMATICS_MARGIN,
            },
        ),
    };
    let lab = truth.lab_trial();
    let mut arms = Vec::new();
    // The third REA arm is not the paper's: `pelvis` with the offset held at zero (the
    // truth when offset_mm = 0), to show what the weakly observable vertical offset costs
    // (RESULTS.md, offset recovery).
    for (arm, mode, estimate_offset) in [
        ("full", OptimizeMode::Full, true),
        ("pelvis", OptimizeMode::Pelvis, true),
        (NO_OFFSET_ARM, OptimizeMode::Pelvis, false),
    ] {
        let mut s = PipelineSettings {
            window: window.clone(),
            ..Default::default()
        };
        s.rea.optimize = mode;
        s.rea.estimate_offset = estimate_offset;
        // The paper estimates all three offset components (rea's default leaves the
        // vertical one out; see ReaSettings::offset_bound).
        s.rea.offset_bound = [0.05; 3];
        let t0 = std::time::Instant::now();
        let res = run(model, &lab, None, &s, &mut no_observer())?;
        let secs = t0.elapsed().as_secs_f64();
        if arm == "full" {
            // The standard pipeline is the same IK, filter and inverse dynamics (REA's "before").
            let std_secs = res.timings[0] + res.timings[1];
            arms.push(metrics(
                model, &truth, &res, "standard", true, offset, std_secs,
            ));
        }
        arms.push(metrics(model, &truth, &res, arm, false, offset, secs));
    }
    Ok(TrialMetrics {
        truth: if truth_source.is_some() {
            Truth::Kinematics
        } else {
            Truth::Gait
        },
        noise_mm,
        offset_mm,
        seed,
        arms,
    })
}

/// Runs every trial of `protocol` on the built-in model (1.75 m, 72 kg); `kinematics` drives
/// the [`Truth::Kinematics`] groups (an error if such a group has none). `progress` sees
/// each trial as it ends.
pub fn run_protocol(
    protocol: &Protocol,
    kinematics: Option<&RealKinematics>,
    mut progress: impl FnMut(&TrialMetrics),
) -> Result<Vec<TrialMetrics>> {
    let model = full_body(1.75, 72.0)?;
    let mut out = Vec::new();
    for g in &protocol.groups {
        let source = match g.truth {
            Truth::Gait => None,
            Truth::Kinematics => Some(kinematics.ok_or_else(|| crate::error::Error::Settings {
                name: "kinematics".into(),
                msg: "a protocol group is driven by recorded kinematics but none were given".into(),
            })?),
        };
        for t in 0..g.trials {
            let m = run_trial(&model, source, g.noise_mm, g.offset_mm, g.seed0 + t as u64)?;
            progress(&m);
            out.push(m);
        }
    }
    Ok(out)
}
