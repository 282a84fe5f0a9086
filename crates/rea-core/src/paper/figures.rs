//! Plots like the paper's Figs. 5–7 as standalone SVG files, drawn with the plotting
//! helpers of `report.html` ([`crate::io::svg`]):
//! - Fig. 5: joint-moment RMS error at 9 mm noise (lumbar, hip, knee, ankle flexion/extension
//!   and all joints), standard pipeline vs REA `full` and `pelvis`, mean ± SD over trials.
//! - Fig. 6: marker, pelvis-position and joint-angle errors vs the noise level, before
//!   (standard: IK + 6 Hz filter) and after REA.
//! - Fig. 7: errors vs the constant marker offset on 9 mm noise (marker error, as the
//!   paper's, and the all-joint moment error), and the recovered offset's RMS error per axis.

use std::fmt::Write as _;

use super::tables::{arm, group, mean, sd};
use super::{ArmMetrics, TrialMetrics, Truth};
use crate::io::svg::{PlotSize, bar_chart, line_plot};

const COLORS: [(&str, &str); 4] = [
    ("standard", "#1f77b4"),
    ("full", "#ff7f0e"),
    ("pelvis", "#2ca02c"),
    (super::NO_OFFSET_ARM, "#7f7f7f"),
];
const PANEL: PlotSize = PlotSize { w: 420.0, h: 200.0 };

/// Panels stacked vertically in one SVG document.
fn stack(panels: &[String]) -> String {
    let mut s = String::new();
    let h = PANEL.h * panels.len() as f64;
    let _ = write!(
        s,
        "<svg xmlns='http://www.w3.org/2000/svg' width='{}' height='{h}' viewBox='0 0 {} {h}'><rect width='100%' height='100%' fill='white'/>",
        PANEL.w, PANEL.w
    );
    for (k, p) in panels.iter().enumerate() {
        let _ = write!(
            s,
            "<g transform='translate(0,{})'>{p}</g>",
            PANEL.h * k as f64
        );
    }
    s.push_str("</svg>\n");
    s
}

/// Mean over trials of `f` for each arm, at each x (group key), as line-plot series.
fn series_over<'a>(
    results: &[TrialMetrics],
    keys: &[(f64, f64)],
    f: &dyn Fn(&ArmMetrics) -> f64,
) -> Vec<(&'a str, Vec<f64>, &'a str)> {
    COLORS
        .iter()
        .map(|&(name, color)| {
            let ys = keys
                .iter()
                .map(|&(n, o)| {
                    let a = arm(&group(results, Truth::Gait, n, o), name);
                    if a.is_empty() {
                        f64::NAN
                    } else {
                        mean(&a.iter().map(|x| f(x)).collect::<Vec<_>>())
                    }
                })
                .collect();
            (name, ys, color)
        })
        .collect()
}

/// The figures `(file name, caption, SVG)` the results support (a figure needs at least two
/// x values, or the 9 mm group for Fig. 5).
pub fn figures(results: &[TrialMetrics]) -> Vec<(String, String, String)> {
    let mut out = Vec::new();
    let g9 = group(results, Truth::Gait, 9.0, 0.0);
    if !g9.is_empty() {
        let cats = ["back", "hip", "knee", "ankle", "all joints"];
        let series: Vec<(&str, Vec<f64>, Vec<f64>, &str)> = COLORS
            .iter()
            .map(|&(name, color)| {
                let a = arm(&g9, name);
                let col = |j: usize| a.iter().map(|x| x.moment_rms[j]).collect::<Vec<_>>();
                (
                    name,
                    (0..5).map(|j| mean(&col(j))).collect(),
                    (0..5).map(|j| sd(&col(j))).collect(),
                    color,
                )
            })
            .collect();
        let title = format!(
            "Fig. 5: joint-moment RMS error, 9 mm noise ({} trials)",
            g9.len()
        );
        out.push((
            "fig5_moment_errors.svg".to_string(),
            "Fig. 5: joint-moment errors at 9 mm noise".to_string(),
            stack(&[bar_chart(PANEL, &title, "Nm", &cats, &series)]),
        ));
    }
    let mut noise: Vec<f64> = results
        .iter()
        .filter(|r| r.truth == Truth::Gait && r.offset_mm == 0.0 && r.noise_mm > 0.0)
        .map(|r| r.noise_mm)
        .collect();
    noise.sort_by(f64::total_cmp);
    noise.dedup();
    if noise.len() >= 2 {
        let keys: Vec<(f64, f64)> = noise.iter().map(|&n| (n, 0.0)).collect();
        let panels: Vec<String> = [
            (
                "Fig. 6: marker error vs truth",
                "mm",
                &(|x: &ArmMetrics| 1e3 * x.marker_rms) as &dyn Fn(&ArmMetrics) -> f64,
            ),
            ("pelvis position error", "mm", &|x| 1e3 * x.pelvis_rms),
            ("joint angle error", "deg", &|x| x.angle_rms.to_degrees()),
        ]
        .iter()
        .map(|(title, unit, f)| {
            line_plot(
                PANEL,
                title,
                unit,
                "mm noise",
                &noise,
                &series_over(results, &keys, *f),
                true,
            )
        })
        .collect();
        out.push((
            "fig6_kinematic_errors.svg".to_string(),
            "Fig. 6: kinematic errors vs noise".to_string(),
            stack(&panels),
        ));
    }
    let mut offsets: Vec<f64> = results
        .iter()
        .filter(|r| r.truth == Truth::Gait && r.noise_mm == 9.0)
        .map(|r| r.offset_mm)
        .collect();
    offsets.sort_by(f64::total_cmp);
    offsets.dedup();
    if offsets.len() >= 2 {
        let keys: Vec<(f64, f64)> = offsets.iter().map(|&o| (9.0, o)).collect();
        let mut panels: Vec<String> = [
            (
                "Fig. 7: marker error vs truth, 9 mm noise",
                "mm",
                &(|x: &ArmMetrics| 1e3 * x.marker_rms) as &dyn Fn(&ArmMetrics) -> f64,
            ),
            ("all-joint moment error", "Nm", &|x| x.moment_rms[4]),
        ]
        .iter()
        .map(|(title, unit, f)| {
            line_plot(
                PANEL,
                title,
                unit,
                "mm offset",
                &offsets,
                &series_over(results, &keys, *f),
                true,
            )
        })
        .collect();
        // Recovered offset error per axis, REA full: RMS over trials (bias and scatter
        // together; the vertical component is unbiased but scatters, RESULTS.md).
        let axes: Vec<(&str, Vec<f64>, &str)> =
            [("X", "#d62728"), ("Y (up)", "#9467bd"), ("Z", "#8c564b")]
                .iter()
                .enumerate()
                .map(|(c, &(name, color))| {
                    let ys = keys
                        .iter()
                        .map(|&(n, o)| {
                            let a = arm(&group(results, Truth::Gait, n, o), "full");
                            let sq: Vec<f64> = a
                                .iter()
                                .map(|x| (1e3 * x.offset_error_xyz[c]).powi(2))
                                .collect();
                            mean(&sq).sqrt()
                        })
                        .collect();
                    (name, ys, color)
                })
                .collect();
        panels.push(line_plot(
            PANEL,
            "REA full: RMS of offset estimate − truth per axis",
            "mm",
            "mm offset",
            &offsets,
            &axes,
            true,
        ));
        out.push((
            "fig7_offsets.svg".to_string(),
            "Fig. 7: errors vs offset".to_string(),
            stack(&panels),
        ));
    }
    out
}
