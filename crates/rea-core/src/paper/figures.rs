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

/// A figure: file name, caption, SVG document.
type Figure = (String, String, String);

/// One line-plot panel: title, unit, and the per-arm metric it plots.
type Panel<'a> = (&'a str, &'a str, &'a dyn Fn(&ArmMetrics) -> f64);

/// The figures `(file name, caption, SVG)` the results support (a figure needs at least two
/// x values, or the 9 mm group for Fig. 5).
pub fn figures(results: &[TrialMetrics]) -> Vec<Figure> {
    [
        fig5_moment_errors(results),
        fig6_kinematic_errors(results),
        fig7_offsets(results),
    ]
    .into_iter()
    .flatten()
    .collect()
}

/// Fig. 5: joint-moment RMS error per joint group at 9 mm noise, mean ± SD per arm; `None`
/// without 9 mm gait trials.
fn fig5_moment_errors(results: &[TrialMetrics]) -> Option<Figure> {
    let g9 = group(results, Truth::Gait, 9.0, 0.0);
    if g9.is_empty() {
        return None;
    }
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
    Some((
        "fig5_moment_errors.svg".to_string(),
        "Fig. 5: joint-moment errors at 9 mm noise".to_string(),
        stack(&[bar_chart(PANEL, &title, "Nm", &cats, &series)]),
    ))
}

/// The distinct values of `x` over the gait trials that `keep` selects, ascending.
fn gait_levels(
    results: &[TrialMetrics],
    keep: impl Fn(&TrialMetrics) -> bool,
    x: impl Fn(&TrialMetrics) -> f64,
) -> Vec<f64> {
    let mut v: Vec<f64> = results
        .iter()
        .filter(|r| r.truth == Truth::Gait && keep(r))
        .map(x)
        .collect();
    v.sort_by(f64::total_cmp);
    v.dedup();
    v
}

/// One line plot per panel over the x values `xs` (group keys `keys`), every arm a series.
fn metric_panels(
    results: &[TrialMetrics],
    keys: &[(f64, f64)],
    xs: &[f64],
    x_label: &str,
    panels: &[Panel],
) -> Vec<String> {
    panels
        .iter()
        .map(|(title, unit, f)| {
            line_plot(
                PANEL,
                title,
                unit,
                x_label,
                xs,
                &series_over(results, keys, *f),
                true,
            )
        })
        .collect()
}

/// Fig. 6: marker, pelvis-position and joint-angle errors vs the noise level (gait, no
/// offset); `None` with fewer than two noise levels.
fn fig6_kinematic_errors(results: &[TrialMetrics]) -> Option<Figure> {
    let noise = gait_levels(
        results,
        |r| r.offset_mm == 0.0 && r.noise_mm > 0.0,
        |r| r.noise_mm,
    );
    if noise.len() < 2 {
        return None;
    }
    let keys: Vec<(f64, f64)> = noise.iter().map(|&n| (n, 0.0)).collect();
    let panels = metric_panels(
        results,
        &keys,
        &noise,
        "mm noise",
        &[
            ("Fig. 6: marker error vs truth", "mm", &|x| {
                1e3 * x.marker_rms
            }),
            ("pelvis position error", "mm", &|x| 1e3 * x.pelvis_rms),
            ("joint angle error", "deg", &|x| x.angle_rms.to_degrees()),
        ],
    );
    Some((
        "fig6_kinematic_errors.svg".to_string(),
        "Fig. 6: kinematic errors vs noise".to_string(),
        stack(&panels),
    ))
}

/// Fig. 7: marker and all-joint moment errors vs the marker offset at 9 mm noise, and the
/// recovered offset's RMS error per axis; `None` with fewer than two offsets.
fn fig7_offsets(results: &[TrialMetrics]) -> Option<Figure> {
    let offsets = gait_levels(results, |r| r.noise_mm == 9.0, |r| r.offset_mm);
    if offsets.len() < 2 {
        return None;
    }
    let keys: Vec<(f64, f64)> = offsets.iter().map(|&o| (9.0, o)).collect();
    let mut panels = metric_panels(
        results,
        &keys,
        &offsets,
        "mm offset",
        &[
            ("Fig. 7: marker error vs truth, 9 mm noise", "mm", &|x| {
                1e3 * x.marker_rms
            }),
            ("all-joint moment error", "Nm", &|x| x.moment_rms[4]),
        ],
    );
    panels.push(line_plot(
        PANEL,
        "REA full: RMS of offset estimate − truth per axis",
        "mm",
        "mm offset",
        &offsets,
        &offset_error_series(results, &keys),
        true,
    ));
    Some((
        "fig7_offsets.svg".to_string(),
        "Fig. 7: errors vs offset".to_string(),
        stack(&panels),
    ))
}

/// Recovered offset error per axis, REA full: RMS over trials at each group key (bias and
/// scatter together; the vertical component is unbiased but scatters, RESULTS.md).
fn offset_error_series(
    results: &[TrialMetrics],
    keys: &[(f64, f64)],
) -> Vec<(&'static str, Vec<f64>, &'static str)> {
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
        .collect()
}
