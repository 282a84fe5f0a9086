//! `report.html`: one self-contained page (inline SVG, no scripts, no external files) with
//! the evidence of a run: first the fidelity verdict, its checks and the worst coordinates
//! REA vs measured ([`crate::fidelity`]), then coordinates IK vs REA, pelvis residuals before/after, reactions
//! measured vs adjusted, joint moments standard vs REA, marker errors.

use std::fmt::Write as _;

use serde_json::Value;

use crate::model::{CoordinateKind, Model};
use crate::pipeline::PipelineResult;

const W: f64 = 300.0;
const H: f64 = 150.0;
const PAD_L: f64 = 44.0;
const PAD_B: f64 = 22.0;

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// Size of a plot, px.
#[derive(Clone, Copy, Debug)]
pub(crate) struct PlotSize {
    pub w: f64,
    pub h: f64,
}

/// The small plots of `report.html`.
pub(crate) const SMALL: PlotSize = PlotSize { w: W, h: H };

/// The `<svg>` opening, title, frame and the y range labels of a plot with y range
/// `[lo, hi]`; returns the SVG so far and the y scale.
fn frame(
    size: PlotSize,
    title: &str,
    unit: &str,
    lo: f64,
    hi: f64,
) -> (String, impl Fn(f64) -> f64) {
    let PlotSize { w, h } = size;
    let sy = move |v: f64| (h - PAD_B) - (v - lo) / (hi - lo) * (h - PAD_B - 18.0);
    let mut s = String::new();
    let _ = write!(
        s,
        "<svg xmlns='http://www.w3.org/2000/svg' width='{w}' height='{h}' viewBox='0 0 {w} {h}'>"
    );
    let _ = write!(
        s,
        "<text x='{PAD_L}' y='12' font-size='11' font-family='sans-serif'>{} [{}]</text>",
        esc(title),
        esc(unit)
    );
    let _ = write!(
        s,
        "<rect x='{PAD_L}' y='16' width='{}' height='{}' fill='none' stroke='#ccc'/>",
        w - PAD_L - 6.0,
        h - PAD_B - 16.0
    );
    for v in [hi, lo] {
        let _ = write!(
            s,
            "<text x='2' y='{}' font-size='9' font-family='sans-serif'>{}</text>",
            sy(v) + if v == hi { 4.0 } else { 0.0 },
            tick(v)
        );
    }
    (s, sy)
}

/// A y-axis label: three decimals, fewer digits for large values.
fn tick(v: f64) -> String {
    if v.abs() >= 100.0 {
        format!("{v:.0}")
    } else {
        format!("{v:.3}")
    }
}

/// The legend: series names stacked in the top right corner of the frame, right-aligned
/// (below the title, which may be long).
fn legend(s: &mut String, size: PlotSize, names: &[(&str, &str)]) {
    for (k, (name, color)) in names.iter().enumerate() {
        let _ = write!(
            s,
            "<text x='{}' y='{}' font-size='9' fill='{color}' text-anchor='end' font-family='sans-serif'>{}</text>",
            size.w - 10.0,
            27.0 + 11.0 * k as f64,
            esc(name)
        );
    }
}

/// The y range of finite values, padded to a non-empty interval; `zero` includes 0.
fn y_range<'a>(values: impl Iterator<Item = &'a f64>, zero: bool) -> (f64, f64) {
    let (mut lo, mut hi) = if zero {
        (0.0, 0.0)
    } else {
        (f64::INFINITY, f64::NEG_INFINITY)
    };
    for y in values.filter(|v| v.is_finite()) {
        lo = lo.min(*y);
        hi = hi.max(*y);
    }
    if !lo.is_finite() {
        lo = 0.0;
        hi = 1.0;
    }
    if hi - lo < 1e-12 {
        hi = lo + 1.0;
    }
    (lo, hi)
}

/// One small line plot against time as inline SVG.
fn plot(title: &str, unit: &str, x: &[f64], series: &[(&str, Vec<f64>, &str)]) -> String {
    line_plot(SMALL, title, unit, "s", x, series, false)
}

/// A line plot as SVG: `series` are (name, y per x, colour); NaN breaks a line; `dots`
/// marks every point (for few points, e.g. one per noise level). The x axis is labelled
/// with its ends in `x_unit`.
pub(crate) fn line_plot(
    size: PlotSize,
    title: &str,
    unit: &str,
    x_unit: &str,
    x: &[f64],
    series: &[(&str, Vec<f64>, &str)],
    dots: bool,
) -> String {
    let PlotSize { w, h } = size;
    let (lo, hi) = y_range(series.iter().flat_map(|(_, ys, _)| ys.iter()), dots);
    let (x0, x1) = (
        x.first().copied().unwrap_or(0.0),
        x.last().copied().unwrap_or(1.0),
    );
    let sx = |v: f64| PAD_L + (v - x0) / (x1 - x0).max(1e-12) * (w - PAD_L - 6.0);
    let (mut s, sy) = frame(size, title, unit, lo, hi);
    let _ = write!(
        s,
        "<text x='{PAD_L}' y='{}' font-size='9' font-family='sans-serif'>{x0:.2} {x_unit}</text>",
        h - 6.0
    );
    let _ = write!(
        s,
        "<text x='{}' y='{}' font-size='9' font-family='sans-serif'>{x1:.2} {x_unit}</text>",
        w - 40.0,
        h - 6.0
    );
    for (_, ys, color) in series {
        let mut d = String::new();
        let mut pen = false;
        for (xi, yi) in x.iter().zip(ys) {
            if yi.is_finite() {
                let _ = write!(
                    d,
                    "{}{:.1},{:.1} ",
                    if pen { "L" } else { "M" },
                    sx(*xi),
                    sy(*yi)
                );
                pen = true;
                if dots {
                    let _ = write!(
                        s,
                        "<circle cx='{:.1}' cy='{:.1}' r='2.5' fill='{color}'/>",
                        sx(*xi),
                        sy(*yi)
                    );
                }
            } else {
                pen = false;
            }
        }
        let _ = write!(
            s,
            "<path d='{d}' fill='none' stroke='{color}' stroke-width='1.2'/>"
        );
    }
    let names: Vec<(&str, &str)> = series.iter().map(|(n, _, c)| (*n, *c)).collect();
    legend(&mut s, size, &names);
    s.push_str("</svg>");
    s
}

/// A grouped bar chart as SVG: one group per category, one bar per series (name, value per
/// category, SD per category or empty for none, colour); SDs are drawn as whiskers.
pub(crate) fn bar_chart(
    size: PlotSize,
    title: &str,
    unit: &str,
    categories: &[&str],
    series: &[(&str, Vec<f64>, Vec<f64>, &str)],
) -> String {
    let PlotSize { w, h } = size;
    // Whisker ends on both sides (bars may be negative).
    let tops: Vec<f64> = series
        .iter()
        .flat_map(|(_, v, e, _)| {
            v.iter().enumerate().flat_map(move |(i, y)| {
                let sd = e.get(i).copied().filter(|x| x.is_finite()).unwrap_or(0.0);
                [y + sd, y - sd]
            })
        })
        .collect();
    let (lo, hi) = y_range(tops.iter(), true);
    let (mut s, sy) = frame(size, title, unit, lo, hi);
    let nc = categories.len().max(1) as f64;
    let group_w = (w - PAD_L - 6.0) / nc;
    let bar_w = group_w * 0.8 / series.len().max(1) as f64;
    for (c, name) in categories.iter().enumerate() {
        let gx = PAD_L + group_w * c as f64;
        let _ = write!(
            s,
            "<text x='{:.1}' y='{}' font-size='9' text-anchor='middle' font-family='sans-serif'>{}</text>",
            gx + group_w / 2.0,
            h - 6.0,
            esc(name)
        );
        for (k, (_, v, e, color)) in series.iter().enumerate() {
            let Some(&y) = v.get(c).filter(|y| y.is_finite()) else {
                continue;
            };
            let x = gx + group_w * 0.1 + bar_w * k as f64;
            let (top, base) = (sy(y.max(0.0)), sy(y.min(0.0)));
            let _ = write!(
                s,
                "<rect x='{x:.1}' y='{top:.1}' width='{:.1}' height='{:.1}' fill='{color}'/>",
                bar_w * 0.9,
                (base - top).max(0.5)
            );
            if let Some(&sd) = e.get(c).filter(|e| e.is_finite() && **e > 0.0) {
                let xm = x + bar_w * 0.45;
                let _ = write!(
                    s,
                    "<path d='M{xm:.1},{:.1} L{xm:.1},{:.1}' stroke='#333' stroke-width='1'/>",
                    sy(y + sd),
                    sy(y - sd)
                );
            }
        }
    }
    let names: Vec<(&str, &str)> = series.iter().map(|(n, _, _, c)| (*n, *c)).collect();
    legend(&mut s, size, &names);
    s.push_str("</svg>");
    s
}

/// The fidelity verdict, its checks (failing and warning ones first) and the 2-4 worst
/// coordinates, REA vs the measured (filtered) motion over the window.
fn fidelity_section(model: &Model, res: &PipelineResult, summary: &Value) -> String {
    let f = &res.fidelity;
    let r = &res.rea;
    let nq = model.nq();
    let nf = r.time.len();
    let [a, _] = res.window;
    let mut h = String::new();
    let (color, word) = match f.verdict {
        crate::fidelity::Verdict::Pass => ("#2a7d2a", "PASS: the result tracks the measurement"),
        crate::fidelity::Verdict::Warn => (
            "#b8860b",
            "WARN: check the flagged items before using the result",
        ),
        crate::fidelity::Verdict::Fail => (
            "#c0392b",
            "FAIL: the result does not track the measurement; do not use it",
        ),
    };
    let _ = write!(
        h,
        "<h2>Fidelity</h2><p style='font-size:18px;font-weight:bold;color:{color}'>{}</p>",
        esc(word)
    );
    h.push_str("<table border='1' cellpadding='3' style='border-collapse:collapse;font-size:13px'><tr><th>check</th><th>status</th><th>value</th><th>threshold</th><th>warn / fail</th><th>worst</th><th>detail</th></tr>");
    let mut checks: Vec<&Value> = summary["fidelity"]["checks"]
        .as_array()
        .map(|v| v.iter().collect())
        .unwrap_or_default();
    let rank = |c: &Value| match c["status"].as_str() {
        Some("fail") => 0,
        Some("warn") => 1,
        _ => 2,
    };
    checks.sort_by_key(|c| rank(c));
    let num = |v: &Value| match v.as_f64() {
        Some(x) if x.abs() >= 1e-3 || x == 0.0 => format!("{x:.3}"),
        Some(x) => format!("{x:.3e}"),
        None => "—".into(),
    };
    for c in checks {
        let st = c["status"].as_str().unwrap_or("?");
        let bg = match st {
            "fail" => "#f8d7da",
            "warn" => "#fff3cd",
            _ => "#ffffff",
        };
        let worst = match c["coordinates"].as_array() {
            Some(v) if v.len() > 1 => v
                .iter()
                .filter_map(|x| x.as_str())
                .collect::<Vec<_>>()
                .join(", "),
            _ => c["coordinate"].as_str().unwrap_or("").to_string(),
        };
        let unit = c["unit"].as_str().unwrap_or("");
        let _ = write!(
            h,
            "<tr style='background:{bg}'><td>{}</td><td><b>{}</b></td><td>{} {}</td><td>{} {}</td><td>{} / {}</td><td>{}</td><td>{}</td></tr>",
            esc(c["name"].as_str().unwrap_or("?")),
            esc(st),
            num(&c["value"]),
            esc(unit),
            num(&c["threshold"]),
            esc(unit),
            num(&c["warn_threshold"]),
            num(&c["fail_threshold"]),
            esc(&worst),
            esc(c["detail"].as_str().unwrap_or(""))
        );
    }
    h.push_str("</table>");
    // The worst coordinates: largest RMS or peak change relative to its warn limit.
    let warn_of = |name: &str| {
        f.checks
            .iter()
            .find(|c| c.name == name)
            .map(|c| c.limits.warn)
            .filter(|w| *w > 0.0 && w.is_finite())
    };
    let mut scored: Vec<(f64, &crate::fidelity::Change)> = f
        .changes
        .iter()
        .map(|c| {
            let (rms, max) = if c.unit == crate::fidelity::Unit::Rad {
                ("rotation_rms_change", "rotation_max_change")
            } else {
                ("translation_rms_change", "translation_max_change")
            };
            let s = |v: f64, l: Option<f64>| l.map(|l| v / l).unwrap_or(0.0);
            let score = s(c.rms, warn_of(rms)).max(s(c.max, warn_of(max)));
            (if score.is_nan() { f64::INFINITY } else { score }, c)
        })
        .collect();
    scored.sort_by(|x, y| y.0.total_cmp(&x.0));
    if !scored.is_empty() {
        h.push_str("<p>The four coordinates that changed most (relative to their warn limits); blue: measured (filtered IK; root origin plus the offset), orange: REA.</p>");
    }
    for (_, c) in scored.iter().take(4) {
        let (meas, rea, unit): (Vec<f64>, Vec<f64>, &str) =
            if let Some(i) = model.coordinates.iter().position(|m| m.name == c.name) {
                let k = if c.unit == crate::fidelity::Unit::Rad {
                    180.0 / std::f64::consts::PI
                } else {
                    1e3
                };
                (
                    (0..nf)
                        .map(|j| res.q_filtered[(a + j) * nq + i] * k)
                        .collect(),
                    (0..nf).map(|j| r.q[j * nq + i] * k).collect(),
                    if c.unit == crate::fidelity::Unit::Rad {
                        "deg"
                    } else {
                        "mm"
                    },
                )
            } else {
                let ax = match c.name.chars().last() {
                    Some('x') => 0,
                    Some('y') => 1,
                    _ => 2,
                };
                (
                    f.root_origin_measured.iter().map(|p| p[ax] * 1e3).collect(),
                    f.root_origin.iter().map(|p| p[ax] * 1e3).collect(),
                    "mm",
                )
            };
        h.push_str(&plot(
            &c.name,
            unit,
            &r.time,
            &[("measured", meas, "#1f77b4"), ("REA", rea, "#ff7f0e")],
        ));
    }
    h
}

/// The report page.
pub fn report_html(model: &Model, res: &PipelineResult, summary: &Value) -> String {
    let r = &res.rea;
    let nq = model.nq();
    let nf = r.time.len();
    let [a, _] = res.window;
    let t = &r.time;
    let col = |v: &[f64], i: usize, n: usize, off: usize| -> Vec<f64> {
        (0..nf).map(|k| v[(off + k) * n + i]).collect()
    };
    let mut h = String::new();
    h.push_str("<!DOCTYPE html><html><head><meta charset='utf-8'><title>rea report</title><style>body{font-family:sans-serif;margin:1em 2em}svg{margin:2px}h2{margin-top:1.2em}pre{background:#f6f6f6;padding:.5em;font-size:12px}</style></head><body>");
    let _ = write!(
        h,
        "<h1>rea: residual elimination report</h1><p>Model <b>{}</b> ({} coordinates, {:.1} kg); window {:.3}–{:.3} s ({} frames). Blue: standard pipeline / measured; orange: REA.</p>",
        esc(&model.name),
        nq,
        model.total_mass(),
        t.first().copied().unwrap_or(0.0),
        t.last().copied().unwrap_or(0.0),
        nf
    );
    h.push_str(&fidelity_section(model, res, summary));
    let before = &summary["residuals_before"];
    let after = &summary["residuals_after"];
    h.push_str("<h2>Pelvis residuals</h2><table border='1' cellpadding='3' style='border-collapse:collapse;font-size:13px'><tr><th></th><th>FX</th><th>FY</th><th>FZ</th><th>MX</th><th>MY</th><th>MZ</th><th>Hicks 2015</th></tr>");
    for (name, v) in [("before (RMS)", before), ("after (RMS)", after)] {
        let _ = write!(h, "<tr><td>{name}</td>");
        for c in ["FX", "FY", "FZ", "MX", "MY", "MZ"] {
            let _ = write!(
                h,
                "<td>{:.3e}</td>",
                v[c]["rms"].as_f64().unwrap_or(f64::NAN)
            );
        }
        let _ = write!(
            h,
            "<td>{}</td></tr>",
            if v["hicks_2015_pass"].as_bool().unwrap_or(false) {
                "pass"
            } else {
                "fail"
            }
        );
    }
    h.push_str("</table><p>Forces N, moments Nm (world axes, about the pelvis origin).</p>");
    for (j, c) in ["FX", "FY", "FZ", "MX", "MY", "MZ"].iter().enumerate() {
        let unit = if j < 3 { "N" } else { "Nm" };
        h.push_str(&plot(
            &format!("residual {c}"),
            unit,
            t,
            &[
                (
                    "standard",
                    r.residual_before.iter().map(|x| x[j]).collect(),
                    "#1f77b4",
                ),
                (
                    "REA",
                    r.residual_after.iter().map(|x| x[j]).collect(),
                    "#ff7f0e",
                ),
            ],
        ));
    }
    h.push_str(&crate::adjust::report::html_section(
        &summary["model_adjustment"],
    ));
    h.push_str("<h2>Coordinates: IK (filtered) vs REA</h2>");
    for (i, c) in model.coordinates.iter().enumerate() {
        let (f, unit) = match c.kind {
            CoordinateKind::Rotational => (180.0 / std::f64::consts::PI, "deg"),
            CoordinateKind::Translational => (1.0, "m"),
        };
        let ik: Vec<f64> = col(&res.q_filtered, i, nq, a)
            .iter()
            .map(|v| v * f)
            .collect();
        let rea: Vec<f64> = col(&r.q, i, nq, 0).iter().map(|v| v * f).collect();
        h.push_str(&plot(
            &c.name,
            unit,
            t,
            &[("IK", ik, "#1f77b4"), ("REA", rea, "#ff7f0e")],
        ));
    }
    h.push_str("<h2>Reactions: measured vs adjusted</h2>");
    for (ci, ct) in r.contacts.iter().enumerate() {
        for (j, ax) in ["x", "y", "z"].iter().enumerate() {
            let meas: Vec<f64> = (0..nf)
                .map(|k| {
                    if res.reactions[ci].on[a + k] {
                        res.reactions[ci].force[a + k][j]
                    } else {
                        0.0
                    }
                })
                .collect();
            let adj: Vec<f64> = (0..nf)
                .map(|k| if ct.on[k] { ct.force[k][j] } else { 0.0 })
                .collect();
            h.push_str(&plot(
                &format!("{} F{ax}", ct.name),
                "N",
                t,
                &[("measured", meas, "#1f77b4"), ("REA", adj, "#ff7f0e")],
            ));
        }
    }
    h.push_str("<h2>Joint moments: standard inverse dynamics vs REA</h2>");
    let roots = model.root_coordinates();
    for (i, c) in model.coordinates.iter().enumerate() {
        if roots.contains(&i) {
            continue;
        }
        let unit = if c.kind == CoordinateKind::Rotational {
            "Nm"
        } else {
            "N"
        };
        h.push_str(&plot(
            &c.name,
            unit,
            t,
            &[
                ("standard", col(&r.moments_before, i, nq, 0), "#1f77b4"),
                ("REA", col(&r.moments, i, nq, 0), "#ff7f0e"),
            ],
        ));
    }
    if !r.marker_errors.is_empty() {
        let nm = model.n_markers();
        let per_frame = |e: &[f64]| -> Vec<f64> {
            e.chunks(nm)
                .map(|row| {
                    let v: Vec<f64> = row.iter().copied().filter(|x| x.is_finite()).collect();
                    if v.is_empty() {
                        f64::NAN
                    } else {
                        1e3 * (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt()
                    }
                })
                .collect()
        };
        h.push_str("<h2>Marker errors (RMS over markers per frame)</h2>");
        h.push_str(&plot(
            "marker RMS error",
            "mm",
            t,
            &[
                ("IK", per_frame(&r.marker_errors_before), "#1f77b4"),
                ("REA", per_frame(&r.marker_errors), "#ff7f0e"),
            ],
        ));
    }
    let _ = write!(
        h,
        "<h2>Summary</h2><pre>{}</pre></body></html>",
        esc(&serde_json::to_string_pretty(summary).unwrap_or_default())
    );
    h
}
