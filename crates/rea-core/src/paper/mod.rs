//! The evaluation protocol of Remy & Thelen (2009), sections 2.8 and 3 (Tables 2–4,
//! Figs. 5–7), as a reusable benchmark: synthetic truth from [`crate::synth`] (never the REA
//! code path) on the built-in model, white marker noise of several SDs (force plates
//! unaltered), constant marker offsets on top of 9 mm noise, and three arms run through the
//! same pipeline a user runs: the standard pipeline (IK, 6 Hz low-pass, spline derivatives,
//! inverse dynamics with the measured reactions), REA `full` and REA `pelvis`.

use serde::Serialize;

use crate::builtin::full_body;
use crate::error::Result;
use crate::model::{CoordinateKind, Model};
use crate::pipeline::{PipelineResult, PipelineSettings, Window, run};
use crate::rea::OptimizeMode;
use crate::rea::solve::no_observer;
use crate::synth::{SynthSettings, SyntheticTrial, synthesize};

/// The flexion/extension coordinates of Table 4 (lumbar, hip, knee, ankle; both sides).
pub const TABLE4_COORDINATES: [(&str, &[&str]); 4] = [
    ("back", &["lumbar_extension"]),
    ("hip", &["hip_flexion_r", "hip_flexion_l"]),
    ("knee", &["knee_angle_r", "knee_angle_l"]),
    ("ankle", &["ankle_angle_r", "ankle_angle_l"]),
];

/// Metrics of one arm on one trial.
#[derive(Clone, Debug, Serialize)]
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
    /// Estimated offset error vs the true offset (norm), m (REA arms with an offset).
    pub offset_error: f64,
    pub seconds: f64,
}

/// One trial of the protocol.
#[derive(Clone, Debug, Serialize)]
pub struct TrialMetrics {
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
    let nm = model.n_markers();
    let [a, b] = res.window;
    let r = &res.rea;
    let (q, moments): (&[f64], &[f64]) = if standard {
        (&res.q_filtered[a * nq..(b + 1) * nq], &r.moments_before)
    } else {
        (&r.q, &r.moments)
    };
    let nf = b - a + 1;
    let roots = model.root_coordinates();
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
    let joints: Vec<usize> = (0..nq).filter(|i| !roots.contains(i)).collect();
    moment_rms[4] = mom_err(&joints);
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
    let trans: Vec<usize> = roots
        .iter()
        .copied()
        .filter(|&i| model.coordinates[i].kind == CoordinateKind::Translational)
        .collect();
    let pelvis_rms = rms((0..nf).map(|k| {
        trans
            .iter()
            .map(|&i| (q[k * nq + i] - truth.q[(a + k) * nq + i]).powi(2))
            .sum::<f64>()
            .sqrt()
    }));
    let angles: Vec<usize> = joints
        .iter()
        .copied()
        .filter(|&i| model.coordinates[i].kind == CoordinateKind::Rotational)
        .collect();
    let angle_rms = rms(angles
        .iter()
        .flat_map(|&i| (0..nf).map(move |k| q[k * nq + i] - truth.q[(a + k) * nq + i])));
    // REA's offset is added to the measured markers; the synthetic one was added to them.
    let offset_error = if standard {
        (true_offset[0].powi(2) + true_offset[1].powi(2) + true_offset[2].powi(2)).sqrt()
    } else {
        ((r.offset[0] + true_offset[0]).powi(2)
            + (r.offset[1] + true_offset[1]).powi(2)
            + (r.offset[2] + true_offset[2]).powi(2))
        .sqrt()
    };
    ArmMetrics {
        arm: arm.into(),
        moment_rms,
        residual_force_rms,
        residual_moment_rms,
        marker_rms: rms(errs.into_iter()),
        pelvis_rms,
        angle_rms,
        offset_error,
        seconds,
    }
}

/// Runs one trial of the protocol with all three arms.
pub fn run_trial(model: &Model, noise_mm: f64, offset_mm: f64, seed: u64) -> Result<TrialMetrics> {
    let o = offset_mm * 1e-3;
    let offset = [o, o, o];
    let truth = synthesize(
        model,
        &SynthSettings {
            noise_sd: noise_mm * 1e-3,
            offset,
            seed,
            duration: 2.2,
            ..Default::default()
        },
    )?;
    let lab = truth.lab_trial();
    let mut arms = Vec::new();
    for (arm, mode) in [
        ("full", OptimizeMode::Full),
        ("pelvis", OptimizeMode::Pelvis),
    ] {
        let mut s = PipelineSettings {
            window: Window::Cycle,
            ..Default::default()
        };
        s.rea.optimize = mode;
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
        noise_mm,
        offset_mm,
        seed,
        arms,
    })
}

/// The whole protocol: noise levels x trials, offsets x trials (on 9 mm noise).
pub fn run_protocol(
    noise_levels: &[f64],
    offsets: &[f64],
    trials: usize,
    base_seed: u64,
    mut progress: impl FnMut(&TrialMetrics),
) -> Result<Vec<TrialMetrics>> {
    let model = full_body(1.75, 72.0)?;
    let mut out = Vec::new();
    for (i, &noise) in noise_levels.iter().enumerate() {
        for t in 0..trials {
            let m = run_trial(&model, noise, 0.0, base_seed + (i * 1000 + t) as u64)?;
            progress(&m);
            out.push(m);
        }
    }
    for (i, &off) in offsets.iter().enumerate() {
        for t in 0..trials {
            let m = run_trial(
                &model,
                9.0,
                off,
                base_seed + 500_000 + (i * 1000 + t) as u64,
            )?;
            progress(&m);
            out.push(m);
        }
    }
    Ok(out)
}

/// Table 4 of the paper: percent reduction of the joint-moment error (back, hip, knee,
/// ankle, all joints) by noise level.
pub const PAPER_TABLE4: [(f64, [f64; 5]); 5] = [
    (3.0, [60.2, 50.2, 30.6, 0.9, 47.4]),
    (6.0, [59.4, 38.7, 19.2, 2.9, 37.8]),
    (9.0, [59.4, 23.2, 6.6, -4.2, 34.7]),
    (12.0, [51.6, 20.0, 7.2, 2.4, 30.7]),
    (15.0, [52.1, 24.3, 4.5, -3.8, 32.4]),
];

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

fn sd(v: &[f64]) -> f64 {
    let m = mean(v);
    (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len().max(2) - 1) as f64).sqrt()
}

/// Markdown results with the paper's numbers side by side.
pub fn results_markdown(results: &[TrialMetrics], machine: &str, command: &str) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# rea vs Remy & Thelen (2009): the paper's synthetic evaluation\n"
    );
    let _ = writeln!(
        s,
        "Command: `{command}`  \nMachine: {machine}  \nrea {}\n",
        env!("CARGO_PKG_VERSION")
    );
    let _ = writeln!(
        s,
        "Truth: built-in 27-DOF model walking the built-in gait (synthetic, made without the REA code path), one gait cycle analysed out of a 2.2 s trial; white marker noise (SD per axis), force plates unaltered. Arms share the same IK, 6 Hz filter and spline derivatives.\n"
    );
    let _ = writeln!(
        s,
        "## Table 4: percent reduction of the joint-moment RMS error by REA (mean over trials; paper in brackets)\n"
    );
    let _ = writeln!(
        s,
        "| noise (mm) | arm | back | hip | knee | ankle | all joints | trials |\n|---|---|---|---|---|---|---|---|"
    );
    let mut noise_levels: Vec<f64> = results
        .iter()
        .filter(|r| r.offset_mm == 0.0)
        .map(|r| r.noise_mm)
        .collect();
    noise_levels.sort_by(f64::total_cmp);
    noise_levels.dedup();
    for &n in &noise_levels {
        let trials: Vec<&TrialMetrics> = results
            .iter()
            .filter(|r| r.offset_mm == 0.0 && r.noise_mm == n)
            .collect();
        for arm in ["full", "pelvis"] {
            let mut cells = Vec::new();
            for j in 0..5 {
                let red: Vec<f64> = trials
                    .iter()
                    .filter_map(|t| {
                        let st = t.arms.iter().find(|a| a.arm == "standard")?;
                        let re = t.arms.iter().find(|a| a.arm == arm)?;
                        Some(100.0 * (1.0 - re.moment_rms[j] / st.moment_rms[j]))
                    })
                    .collect();
                let paper = PAPER_TABLE4
                    .iter()
                    .find(|(pn, _)| *pn == n)
                    .map(|(_, v)| format!(" [{:.1}]", v[j]))
                    .unwrap_or_default();
                cells.push(format!(
                    "{:.1} ± {:.1}{}",
                    mean(&red),
                    sd(&red),
                    if arm == "full" { paper } else { String::new() }
                ));
            }
            let _ = writeln!(
                s,
                "| {n} | {arm} | {} | {} |",
                cells.join(" | "),
                trials.len()
            );
        }
    }
    let _ = writeln!(
        s,
        "\n## Errors vs truth, residuals and time (means over trials)\n"
    );
    let _ = writeln!(
        s,
        "| noise (mm) | offset (mm) | arm | moment RMS all (Nm) | residual F RMS (N) | residual M RMS (Nm) | marker RMS (mm) | pelvis pos. RMS (mm) | joint angle RMS (deg) | offset error (mm) | time (s) |\n|---|---|---|---|---|---|---|---|---|---|---|"
    );
    let mut groups: Vec<(f64, f64)> = Vec::new();
    for r in results {
        if !groups.contains(&(r.noise_mm, r.offset_mm)) {
            groups.push((r.noise_mm, r.offset_mm));
        }
    }
    for (n, o) in groups {
        let trials: Vec<&TrialMetrics> = results
            .iter()
            .filter(|r| r.noise_mm == n && r.offset_mm == o)
            .collect();
        for arm in ["standard", "full", "pelvis"] {
            let a: Vec<&ArmMetrics> = trials
                .iter()
                .filter_map(|t| t.arms.iter().find(|x| x.arm == arm))
                .collect();
            let m =
                |f: &dyn Fn(&ArmMetrics) -> f64| mean(&a.iter().map(|x| f(x)).collect::<Vec<_>>());
            let _ = writeln!(
                s,
                "| {n} | {o} | {arm} | {:.2} | {:.2e} | {:.2e} | {:.2} | {:.2} | {:.3} | {:.2} | {:.2} |",
                m(&|x| x.moment_rms[4]),
                m(&|x| x.residual_force_rms),
                m(&|x| x.residual_moment_rms),
                m(&|x| x.marker_rms * 1e3),
                m(&|x| x.pelvis_rms * 1e3),
                m(&|x| x.angle_rms.to_degrees()),
                m(&|x| x.offset_error * 1e3),
                m(&|x| x.seconds)
            );
        }
    }
    s
}
