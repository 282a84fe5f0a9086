//! The headline claims of the paper benchmark (issue 5, item 5) as pass/fail checks, so
//! that `rea bench paper --quick` fails CI on a regression.
//!
//! Tolerances come from the trial-to-trial spread of the committed full run
//! (`benches/paper/RESULTS.md`, 10–20 trials per group) and are stated beside each check.
//! Claims a group of trials does not cover are skipped, not passed: the report says which
//! were checked.

use super::tables::{arm, group, mean, reductions};
use super::{TrialMetrics, Truth};

/// Outcome of the checks: what was checked (human-readable) and what failed.
#[derive(Clone, Debug, Default)]
pub struct ClaimReport {
    /// One line per check: `ok  `, `FAIL` or `info` (reported only), then what.
    pub checked: Vec<String>,
    pub failed: Vec<String>,
}

impl ClaimReport {
    fn check(&mut self, ok: bool, what: String) {
        if !ok {
            self.failed.push(what.clone());
        }
        self.checked
            .push(format!("{} {what}", if ok { "ok  " } else { "FAIL" }));
    }

    /// A reported, not asserted, quantity.
    fn note(&mut self, what: String) {
        self.checked.push(format!("info {what}"));
    }
}

/// Checks the headline claims on whatever groups `results` hold.
///
/// 1. Residuals below 1e-6 N and Nm in every REA trial (issue target; REA leaves round-off,
///    ~1e-13, so this cannot fail by chance).
/// 2. At 9 mm noise (gait truth, no offset), in every trial: REA's all-joint moment error
///    below the standard pipeline's (full run: 36.9 ± 4.7 % lower, so a tie is 8 SD away);
///    lumbar reduction above 30 % and hip above 0 % on the group mean (full run 53.5 ± 5.7 %
///    and 18.7 ± 8.1 % per trial: with two trials the mean's SD is 4 and 5.7 points, so the
///    bounds are 4 and 3 SDs below; the paper's 59 % / 23 % are the full-run targets,
///    reported, not asserted here); knee and ankle not worse than standard by more than
///    twice the full run's spread (knee −12 %, ankle −30 %: per-trial SDs 6.2 and 15.2).
/// 3. Offsets: with the largest offset (25 mm on 9 mm noise), REA's all-joint moment error
///    within 30 % of its error without offset (full run: 2.42 vs 2.47 Nm, trial SD about
///    0.25 Nm; the standard pipeline's grows 2.2-fold, so a broken offset estimate fails),
///    and the horizontal offset components recovered within 2 mm (the target, met
///    per axis horizontally; the vertical one is reported only: it is barely observable, see
///    RESULTS.md).
/// 4. Recorded kinematics: REA (`full`, `pelvis` and `pelvis` with the offset held) changes
///    each angle by under 1 deg RMS and each pelvis translation by under 3 mm RMS against the
///    IK kinematics (the reading of the paper's Table 3, "generally within 1 deg"),
///    without noise and at 9 mm noise, except the vertical translation at 9 mm noise with the
///    offset estimated: reported only (see the comment at the check).
pub fn check_claims(results: &[TrialMetrics], coordinate_names: &[String]) -> ClaimReport {
    let mut r = ClaimReport::default();
    check_residuals(&mut r, results);
    let g9 = group(results, Truth::Gait, 9.0, 0.0);
    if !g9.is_empty() {
        check_moment_errors(&mut r, &g9);
    }
    check_offsets(&mut r, results, &g9);
    check_recorded_kinematics(&mut r, results, coordinate_names);
    r
}

/// Claim 1: every REA arm of every trial leaves residuals below 1e-6 N and Nm.
fn check_residuals(r: &mut ClaimReport, results: &[TrialMetrics]) {
    for t in results {
        for a in t.arms.iter().filter(|a| a.arm != "standard") {
            r.check(
                a.residual_force_rms < 1e-6 && a.residual_moment_rms < 1e-6,
                format!(
                    "residuals < 1e-6: {} seed {} {} ({:.1e} N, {:.1e} Nm)",
                    super::tables::truth_name(t.truth),
                    t.seed,
                    a.arm,
                    a.residual_force_rms,
                    a.residual_moment_rms
                ),
            );
        }
    }
}

/// Claim 2 on the 9 mm trials without offset `g9`: each REA arm's all-joint moment error
/// below the standard pipeline's per trial, and the mean reductions per joint above their
/// bounds.
fn check_moment_errors(r: &mut ClaimReport, g9: &[&TrialMetrics]) {
    for t in g9 {
        let st = arm(&[t], "standard")[0].moment_rms[4];
        for a in t.arms.iter().filter(|a| a.arm != "standard") {
            r.check(
                a.moment_rms[4] < st,
                format!(
                    "9 mm seed {}: {} all-joint moment error {:.2} Nm < standard {st:.2} Nm",
                    t.seed, a.arm, a.moment_rms[4]
                ),
            );
        }
    }
    for arm_name in ["full", "pelvis"] {
        for (j, name, bound) in [
            (0, "lumbar", 30.0),
            (1, "hip", 0.0),
            (2, "knee", -12.0),
            (3, "ankle", -30.0),
        ] {
            let red = reductions(g9, arm_name, j);
            if red.is_empty() {
                continue;
            }
            let m = mean(&red);
            r.check(
                m > bound,
                format!("9 mm: {arm_name} {name} moment error reduction {m:.1} % > {bound} %"),
            );
        }
    }
}

/// Claim 3: with the largest offset on 9 mm noise, the all-joint moment error within 30 % of
/// the error without offset (`g9`) and the horizontal offset recovered within 2 mm.
fn check_offsets(r: &mut ClaimReport, results: &[TrialMetrics], g9: &[&TrialMetrics]) {
    let mut offsets: Vec<f64> = results
        .iter()
        .filter(|t| t.truth == Truth::Gait && t.noise_mm == 9.0 && t.offset_mm > 0.0)
        .map(|t| t.offset_mm)
        .collect();
    offsets.sort_by(f64::total_cmp);
    if let (Some(&omax), false) = (offsets.last(), g9.is_empty()) {
        let go = group(results, Truth::Gait, 9.0, omax);
        for arm_name in ["full", "pelvis"] {
            let base: Vec<f64> = arm(g9, arm_name).iter().map(|a| a.moment_rms[4]).collect();
            if base.is_empty() {
                continue;
            }
            let base = mean(&base);
            for a in arm(&go, arm_name) {
                r.check(
                    a.moment_rms[4] <= 1.3 * base,
                    format!(
                        "{omax} mm offset: {arm_name} all-joint moment error {:.2} Nm within 30 % of {base:.2} Nm without offset",
                        a.moment_rms[4]
                    ),
                );
                for (c, axis) in [(0, "X"), (2, "Z")] {
                    let e = 1e3 * a.offset_error_xyz[c];
                    r.check(
                        e.abs() < 2.0,
                        format!("{omax} mm offset: {arm_name} offset {axis} recovered within 2 mm ({e:+.2} mm)"),
                    );
                }
            }
        }
    }
}

/// Claim 4: on the recorded kinematics, REA's change of each angle under 1 deg RMS and of
/// each pelvis translation under 3 mm RMS (the free vertical one at 9 mm reported only).
fn check_recorded_kinematics(
    r: &mut ClaimReport,
    results: &[TrialMetrics],
    coordinate_names: &[String],
) {
    let roots: Vec<usize> = ["pelvis_tx", "pelvis_ty", "pelvis_tz"]
        .iter()
        .filter_map(|n| coordinate_names.iter().position(|c| c == n))
        .collect();
    let rot_roots: Vec<usize> = ["pelvis_tilt", "pelvis_list", "pelvis_rotation"]
        .iter()
        .filter_map(|n| coordinate_names.iter().position(|c| c == n))
        .collect();
    for noise in [0.0, 9.0] {
        let kin = group(results, Truth::Kinematics, noise, 0.0);
        for arm_name in ["full", "pelvis", super::NO_OFFSET_ARM] {
            for a in arm(&kin, arm_name) {
                let worst_angle = (0..coordinate_names.len())
                    .filter(|i| !roots.contains(i))
                    .max_by(|&i, &j| a.change_rms[i].total_cmp(&a.change_rms[j]));
                if let Some(i) = worst_angle {
                    let d = a.change_rms[i].to_degrees();
                    r.check(
                        d < 1.0,
                        format!(
                            "recorded kinematics {noise} mm: {arm_name} changes every angle < 1 deg RMS (largest {} {d:.2} deg{})",
                            coordinate_names[i],
                            if rot_roots.contains(&i) { ", pelvis" } else { "" }
                        ),
                    );
                }
                for &i in &roots {
                    let mm = 1e3 * a.change_rms[i];
                    let what = format!(
                        "recorded kinematics {noise} mm: {arm_name} changes {} by {mm:.2} mm RMS",
                        coordinate_names[i]
                    );
                    // The vertical translation trades with the estimated vertical offset,
                    // whose estimate scatters without bias (SD 9 mm at 9 mm noise on this
                    // truth, up to 17 mm change in the committed run; RESULTS.md): with
                    // noise and a free offset it is reported, not asserted. The arm with
                    // the offset held must meet the 3 mm (0.5–0.7 mm measured).
                    let free_vertical = coordinate_names[i] == "pelvis_ty"
                        && noise > 0.0
                        && arm_name != super::NO_OFFSET_ARM;
                    if free_vertical {
                        r.note(what);
                    } else {
                        r.check(mm < 3.0, format!("{what} < 3 mm"));
                    }
                }
            }
        }
    }
}
