//! `RESULTS.md` of the paper benchmark: Tables 2–4 and the Fig. 5–7 quantities with the
//! paper's numbers side by side.

use std::fmt::Write as _;

use super::{ArmMetrics, TrialMetrics, Truth};

/// Table 4 of the paper: percent reduction of the joint-moment error (back, hip, knee,
/// ankle, all joints) by noise level.
pub const PAPER_TABLE4: [(f64, [f64; 5]); 5] = [
    (3.0, [60.2, 50.2, 30.6, 0.9, 47.4]),
    (6.0, [59.4, 38.7, 19.2, 2.9, 37.8]),
    (9.0, [59.4, 23.2, 6.6, -4.2, 34.7]),
    (12.0, [51.6, 20.0, 7.2, 2.4, 30.7]),
    (15.0, [52.1, 24.3, 4.5, -3.8, 32.4]),
];

/// Table 3 of the paper: RMS difference between IK and REA kinematics (mean ± SD over five
/// subjects; mm for translations, deg for rotations) and the model coordinates of each row
/// (both sides pooled for bilateral rows).
pub const PAPER_TABLE3: [(&str, &[&str], f64, f64); 18] = [
    ("Pelvic A-P translation", &["pelvis_tx"], 2.68, 3.11),
    ("Pelvic M-L translation", &["pelvis_tz"], 3.00, 3.78),
    ("Pelvic S-I translation", &["pelvis_ty"], 2.87, 2.65),
    ("Pelvic anterior tilt", &["pelvis_tilt"], 0.50, 0.70),
    ("Pelvic obliquity", &["pelvis_list"], 0.36, 0.36),
    (
        "Pelvic transverse rotation",
        &["pelvis_rotation"],
        1.28,
        1.01,
    ),
    ("Lumbar extension", &["lumbar_extension"], 0.49, 0.77),
    ("Lumbar lateral bending", &["lumbar_bending"], 0.33, 0.39),
    ("Lumbar rotation", &["lumbar_rotation"], 0.64, 0.97),
    (
        "Hip flexion",
        &["hip_flexion_r", "hip_flexion_l"],
        0.38,
        0.73,
    ),
    (
        "Hip adduction",
        &["hip_adduction_r", "hip_adduction_l"],
        0.39,
        0.54,
    ),
    (
        "Hip internal rotation",
        &["hip_rotation_r", "hip_rotation_l"],
        0.68,
        0.89,
    ),
    (
        "Knee flexion",
        &["knee_angle_r", "knee_angle_l"],
        0.26,
        0.34,
    ),
    (
        "Ankle dorsiflexion",
        &["ankle_angle_r", "ankle_angle_l"],
        0.31,
        0.38,
    ),
    (
        "Shoulder flexion",
        &["arm_flex_r", "arm_flex_l"],
        0.62,
        0.94,
    ),
    (
        "Shoulder adduction",
        &["arm_add_r", "arm_add_l"],
        0.47,
        0.69,
    ),
    (
        "Shoulder internal rotation",
        &["arm_rot_r", "arm_rot_l"],
        0.60,
        0.97,
    ),
    (
        "Elbow flexion",
        &["elbow_flex_r", "elbow_flex_l"],
        0.36,
        0.57,
    ),
];

pub(crate) fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

/// Sample standard deviation (0 for fewer than two values).
pub(crate) fn sd(v: &[f64]) -> f64 {
    if v.len() < 2 {
        return 0.0;
    }
    let m = mean(v);
    (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt()
}

/// The trials of one group.
pub(crate) fn group(
    results: &[TrialMetrics],
    truth: Truth,
    noise: f64,
    offset: f64,
) -> Vec<&TrialMetrics> {
    results
        .iter()
        .filter(|r| r.truth == truth && r.noise_mm == noise && r.offset_mm == offset)
        .collect()
}

/// One arm of each trial.
pub(crate) fn arm<'a>(trials: &[&'a TrialMetrics], name: &str) -> Vec<&'a ArmMetrics> {
    trials
        .iter()
        .filter_map(|t| t.arms.iter().find(|a| a.arm == name))
        .collect()
}

/// Percent reduction of joint-moment error `j` (index into `moment_rms`) by `arm` against
/// the standard pipeline, per trial.
pub(crate) fn reductions(trials: &[&TrialMetrics], arm_name: &str, j: usize) -> Vec<f64> {
    trials
        .iter()
        .filter_map(|t| {
            let st = t.arms.iter().find(|a| a.arm == "standard")?;
            let re = t.arms.iter().find(|a| a.arm == arm_name)?;
            Some(100.0 * (1.0 - re.moment_rms[j] / st.moment_rms[j]))
        })
        .collect()
}

/// Distinct (truth, noise, offset) groups in order of first appearance.
pub(crate) fn groups(results: &[TrialMetrics]) -> Vec<(Truth, f64, f64)> {
    let mut g: Vec<(Truth, f64, f64)> = Vec::new();
    for r in results {
        let k = (r.truth, r.noise_mm, r.offset_mm);
        if !g.contains(&k) {
            g.push(k);
        }
    }
    g
}

/// Indices of the model coordinates named `names` (unknown names skipped).
fn indices(coordinate_names: &[String], names: &[&str]) -> Vec<usize> {
    names
        .iter()
        .filter_map(|n| coordinate_names.iter().position(|c| c == n))
        .collect()
}

/// Mean ± SD over trials of the per-coordinate RMS `f`, pooled over `idx` (mean of sides),
/// scaled by `scale`.
fn pooled(arms: &[&ArmMetrics], idx: &[usize], scale: f64, f: fn(&ArmMetrics) -> &[f64]) -> String {
    if idx.is_empty() || arms.is_empty() {
        return "–".into();
    }
    let v: Vec<f64> = arms
        .iter()
        .map(|a| scale * idx.iter().map(|&i| f(a)[i]).sum::<f64>() / idx.len() as f64)
        .collect();
    if v.len() > 1 {
        format!("{:.2} ± {:.2}", mean(&v), sd(&v))
    } else {
        format!("{:.2}", v[0])
    }
}

/// Context of a results file.
pub struct ResultsContext<'a> {
    pub command: &'a str,
    pub machine: &'a str,
    /// Date and load line (free text).
    pub when: &'a str,
    /// Model coordinate names (for Table 3).
    pub coordinate_names: &'a [String],
    /// Description of the recorded kinematics, if any (file, mapping, events).
    pub kinematics: Option<&'a str>,
    /// Figure files next to RESULTS.md, with captions.
    pub figures: &'a [(String, String)],
}

/// Markdown results with the paper's numbers side by side.
pub fn results_markdown(results: &[TrialMetrics], ctx: &ResultsContext) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# rea vs Remy & Thelen (2009): the paper's synthetic evaluation\n"
    );
    let _ = writeln!(
        s,
        "Command: `{}`  \nMachine: {}  \nWhen: {}  \nrea {}\n",
        ctx.command,
        ctx.machine,
        ctx.when,
        env!("CARGO_PKG_VERSION")
    );
    let _ = writeln!(
        s,
        "Truth `gait`: built-in 27-DOF model walking the built-in gait (synthetic, made without the REA code path), one gait cycle analysed out of a 2.2 s trial. White marker noise (SD per axis), force plates unaltered; offsets added to all three marker axes. Arms share the same IK, 6 Hz filter and spline derivatives; `standard` is inverse dynamics with the measured reactions on them.\n"
    );
    if let Some(k) = ctx.kinematics {
        let _ = writeln!(s, "Truth `kinematics`: {k}\n");
    }
    if !ctx.figures.is_empty() {
        let _ = writeln!(s, "Figures: {}\n", {
            let v: Vec<String> = ctx
                .figures
                .iter()
                .map(|(f, c)| format!("[{c}]({f})"))
                .collect();
            v.join(" · ")
        });
        for (f, c) in ctx.figures {
            let _ = writeln!(s, "![{c}]({f})\n");
        }
    }
    table4(&mut s, results);
    errors_table(&mut s, results);
    offsets_table(&mut s, results);
    table3(&mut s, results, ctx.coordinate_names);
    s
}

fn table4(s: &mut String, results: &[TrialMetrics]) {
    let _ = writeln!(
        s,
        "## Table 4: percent reduction of the joint-moment RMS error by REA (mean ± SD over trials; paper in brackets)\n"
    );
    let _ = writeln!(
        s,
        "| noise (mm) | arm | back | hip | knee | ankle | all joints | trials |\n|---|---|---|---|---|---|---|---|"
    );
    let mut noise_levels: Vec<f64> = results
        .iter()
        .filter(|r| r.offset_mm == 0.0 && r.truth == Truth::Gait && r.noise_mm > 0.0)
        .map(|r| r.noise_mm)
        .collect();
    noise_levels.sort_by(f64::total_cmp);
    noise_levels.dedup();
    for &n in &noise_levels {
        let trials = group(results, Truth::Gait, n, 0.0);
        for arm_name in ["full", "pelvis"] {
            let cells: Vec<String> = (0..5)
                .map(|j| {
                    let red = reductions(&trials, arm_name, j);
                    let paper = PAPER_TABLE4
                        .iter()
                        .find(|(pn, _)| *pn == n)
                        .filter(|_| arm_name == "full")
                        .map(|(_, v)| format!(" [{:.1}]", v[j]))
                        .unwrap_or_default();
                    format!("{:.1} ± {:.1}{paper}", mean(&red), sd(&red))
                })
                .collect();
            let _ = writeln!(
                s,
                "| {n} | {arm_name} | {} | {} |",
                cells.join(" | "),
                trials.len()
            );
        }
    }
}

/// Writes a section: `heading`, the table head `head` (header and rule lines), then one row
/// per trial group and arm of `arms`: truth, noise, offset, arm, then the cells `cells` makes
/// from the arm's trials (already joined with ` | `).
fn group_arm_table(
    s: &mut String,
    results: &[TrialMetrics],
    heading: &str,
    head: &str,
    arms: &[&str],
    cells: impl Fn(&[&ArmMetrics]) -> String,
) {
    let _ = writeln!(s, "\n## {heading}\n");
    let _ = writeln!(s, "{head}");
    for (truth, n, o) in groups(results) {
        let trials = group(results, truth, n, o);
        for &arm_name in arms {
            let a = arm(&trials, arm_name);
            let _ = writeln!(
                s,
                "| {} | {n} | {o} | {arm_name} | {} |",
                truth_name(truth),
                cells(&a)
            );
        }
    }
}

fn errors_table(s: &mut String, results: &[TrialMetrics]) {
    group_arm_table(
        s,
        results,
        "Errors vs truth (Figs. 5–7), Table 2's residuals and time (means over trials)",
        "| truth | noise (mm) | offset (mm) | arm | moment RMS all (Nm) | residual F RMS (N) | residual M RMS (Nm) | marker RMS (mm) | pelvis pos. RMS (mm) | joint angle RMS (deg) | offset error (mm) | time (s) | trials |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|",
        &super::ARMS,
        |a| {
            let m =
                |f: &dyn Fn(&ArmMetrics) -> f64| mean(&a.iter().map(|x| f(x)).collect::<Vec<_>>());
            format!(
                "{:.2} | {:.2e} | {:.2e} | {:.2} | {:.2} | {:.3} | {:.2} | {:.2} | {}",
                m(&|x| x.moment_rms[4]),
                m(&|x| x.residual_force_rms),
                m(&|x| x.residual_moment_rms),
                m(&|x| x.marker_rms * 1e3),
                m(&|x| x.pelvis_rms * 1e3),
                m(&|x| x.angle_rms.to_degrees()),
                m(&|x| x.offset_error * 1e3),
                m(&|x| x.seconds),
                a.len()
            )
        },
    );
}

pub(crate) fn truth_name(t: Truth) -> &'static str {
    match t {
        Truth::Gait => "gait",
        Truth::Kinematics => "kinematics",
    }
}

fn offsets_table(s: &mut String, results: &[TrialMetrics]) {
    group_arm_table(
        s,
        results,
        "Offset recovery per axis (Fig. 7; estimate − truth, mm, mean ± SD over trials; X anterior, Y up, Z right)",
        "| truth | noise (mm) | offset (mm) | arm | X | Y | Z | pelvis_ty error (mm) |\n|---|---|---|---|---|---|---|---|",
        &["full", "pelvis"],
        |a| {
            let cell = |c: usize| {
                let v: Vec<f64> = a.iter().map(|x| 1e3 * x.offset_error_xyz[c]).collect();
                format!("{:+.2} ± {:.2}", mean(&v), sd(&v))
            };
            // pelvis_ty is coordinate 4 of the built-in model; the error is RMS vs truth.
            let ty: Vec<f64> = a
                .iter()
                .filter_map(|x| x.error_rms.get(4).map(|e| 1e3 * e))
                .collect();
            format!("{} | {} | {} | {:.2}", cell(0), cell(1), cell(2), mean(&ty))
        },
    );
}

fn table3(s: &mut String, results: &[TrialMetrics], names: &[String]) {
    let kin: Vec<(f64, f64)> = groups(results)
        .into_iter()
        .filter(|g| g.0 == Truth::Kinematics)
        .map(|g| (g.1, g.2))
        .collect();
    if kin.is_empty() {
        return;
    }
    let _ = writeln!(
        s,
        "\n## Table 3: RMS difference between the IK kinematics and REA's (recorded-kinematics truth; mm / deg; mean ± SD over trials; both sides pooled)\n"
    );
    let mut head = String::from("| coordinate |");
    let mut rule = String::from("|---|");
    for (n, o) in &kin {
        for arm_name in ["full", "pelvis"] {
            let _ = write!(head, " {n} mm noise, {o} mm offset: {arm_name} |");
            rule.push_str("---|");
        }
    }
    head.push_str(" IK vs truth (9 mm) | paper (5 subjects) |");
    rule.push_str("---|---|");
    let _ = writeln!(s, "{head}\n{rule}");
    for (label, coords, pm, psd) in PAPER_TABLE3 {
        let idx = indices(names, coords);
        let scale = if label.contains("translation") {
            1e3
        } else {
            180.0 / std::f64::consts::PI
        };
        let _ = write!(s, "| {label} |");
        for (n, o) in &kin {
            let trials = group(results, Truth::Kinematics, *n, *o);
            for arm_name in ["full", "pelvis"] {
                let a = arm(&trials, arm_name);
                let _ = write!(s, " {} |", pooled(&a, &idx, scale, |x| &x.change_rms));
            }
        }
        let st = arm(&group(results, Truth::Kinematics, 9.0, 0.0), "standard");
        let _ = writeln!(
            s,
            " {} | {pm:.2} ± {psd:.2} |",
            pooled(&st, &idx, scale, |x| &x.error_rms)
        );
    }
}
