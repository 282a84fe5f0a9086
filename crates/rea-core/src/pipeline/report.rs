//! `report.html`: one self-contained page (inline SVG, no scripts, no external files) with
//! the evidence of a run: first the fidelity verdict, its checks and the worst coordinates
//! REA vs measured ([`crate::fidelity`]), then coordinates IK vs REA, pelvis residuals before/after, reactions
//! measured vs adjusted, joint moments standard vs REA, marker errors.

use std::fmt::Write as _;

use serde_json::Value;

use super::PipelineResult;
use crate::contact::GroundReaction;
use crate::fidelity::Fidelity;
use crate::io::svg::{esc, plot};
use crate::model::{CoordinateKind, Model};
use crate::rea::ReaResult;

/// What the report shows, borrowed from a pipeline result ([`report_html`]) or from REA
/// on given inputs (`rea.solve` in Python, [`report_html_of`]).
pub struct ReportData<'a> {
    /// REA over the window.
    pub rea: &'a ReaResult,
    /// (frames x nq) the measured coordinates REA tracked (the pipeline's filtered IK),
    /// frames indexed like `reactions`; the window starts at frame `window[0]`.
    pub measured_q: &'a [f64],
    /// What the measured coordinates are called in the page: the section heading
    /// ("IK (filtered)") and the plots' legend ("IK").
    pub measured_name: &'a str,
    pub measured_legend: &'a str,
    /// The measured reactions, same frames as `measured_q`.
    pub reactions: &'a [GroundReaction],
    /// First and last frame of the window in `measured_q` and `reactions`.
    pub window: [usize; 2],
    /// The fidelity verdict of `rea`.
    pub fidelity: &'a Fidelity,
}

/// The fidelity verdict, its checks (failing and warning ones first) and the 2-4 worst
/// coordinates, REA vs the measured (filtered) motion over the window.
fn fidelity_section(model: &Model, res: &ReportData<'_>, summary: &Value) -> String {
    let f = res.fidelity;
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
    checks_table(&mut h, summary);
    if let Some(c) = &f.consistency {
        // An axis the root cannot translate along has no figure (the joint holds it).
        let mm = |v: [Option<f64>; 3]| {
            let axis = |a: Option<f64>| a.map_or("-".to_string(), |a| format!("{:.1}", a * 1e3));
            format!("{} / {} / {} mm", axis(v[0]), axis(v[1]), axis(v[2]))
        };
        let newton = |v: [f64; 3]| format!("{:.1} / {:.1} / {:.1} N", v[0], v[1], v[2]);
        let _ = write!(
            h,
            "<p style='font-size:13px'>Reactions against markers: the whole-body centre of mass of \
             the measured motion is {} (x / y / z RMS) from the path the measured reactions allow \
             (initial position and velocity fitted), {} from that of REA's reactions. A \
             residual-free motion with these reactions cannot keep the centre of mass much closer \
             to the markers' than the first figure. REA's total reaction force differs from the \
             measured one by {} (x / y / z RMS; largest {}), the plate calibration included.{}</p>",
            esc(&mm(c.measured)),
            esc(&mm(c.rea)),
            esc(&newton(c.force_change_rms)),
            esc(&newton(c.force_change_max)),
            if c.measured.iter().any(Option::is_none) {
                " (-: an axis the model's root cannot translate along; its joint carries that \
                 force.)"
            } else {
                ""
            }
        );
    }
    worst_coordinates(&mut h, model, res);
    h
}

/// The table of the fidelity checks of `summary`, failing and warning ones first.
fn checks_table(h: &mut String, summary: &Value) {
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
}

/// Plots of the four coordinates that changed most relative to their warn limits (the
/// larger of RMS and peak change over its limit), measured vs REA.
fn worst_coordinates(h: &mut String, model: &Model, res: &ReportData<'_>) {
    let f = res.fidelity;
    let r = res.rea;
    let nq = model.nq();
    let nf = r.time.len();
    let [a, _] = res.window;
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
        let _ = write!(
            h,
            "<p>The four coordinates that changed most (relative to their warn limits); blue: measured ({}; root origin plus the offset), orange: REA.</p>",
            esc(res.measured_name)
        );
    }
    for (_, c) in scored.iter().take(4) {
        let (meas, rea, unit): (Vec<f64>, Vec<f64>, &str) =
            if let Some(i) = model.coordinates().iter().position(|m| m.name == c.name) {
                let k = if c.unit == crate::fidelity::Unit::Rad {
                    180.0 / std::f64::consts::PI
                } else {
                    1e3
                };
                (
                    (0..nf)
                        .map(|j| res.measured_q[(a + j) * nq + i] * k)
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
}

/// The report page of a pipeline run.
pub fn report_html(model: &Model, res: &PipelineResult, summary: &Value) -> String {
    report_html_of(
        model,
        &ReportData {
            rea: &res.rea,
            measured_q: &res.q_filtered,
            measured_name: "IK (filtered)",
            measured_legend: "IK",
            reactions: &res.reactions,
            window: res.window,
            fidelity: &res.fidelity,
        },
        summary,
    )
}

/// The report page of `res`; `summary` is its summary.json (`fidelity`,
/// `residuals_before`/`_after`, `model_adjustment` when there is one).
pub fn report_html_of(model: &Model, res: &ReportData<'_>, summary: &Value) -> String {
    let r = res.rea;
    let t = &r.time;
    let mut h = String::new();
    h.push_str("<!DOCTYPE html><html><head><meta charset='utf-8'><title>rea report</title><style>body{font-family:sans-serif;margin:1em 2em}svg{margin:2px}h2{margin-top:1.2em}pre{background:#f6f6f6;padding:.5em;font-size:12px}</style></head><body>");
    let _ = write!(
        h,
        "<h1>rea: residual elimination report</h1><p>Model <b>{}</b> ({} coordinates, {:.1} kg); window {:.3}–{:.3} s ({} frames). Blue: standard pipeline / measured; orange: REA.</p>",
        esc(model.name()),
        model.nq(),
        model.total_mass(),
        t.first().copied().unwrap_or(0.0),
        t.last().copied().unwrap_or(0.0),
        t.len()
    );
    h.push_str(&fidelity_section(model, res, summary));
    residuals_section(&mut h, r, summary);
    h.push_str(&crate::adjust::report::html_section(
        &summary["model_adjustment"],
    ));
    coordinates_section(&mut h, model, res);
    reactions_section(&mut h, res);
    moments_section(&mut h, model, r);
    if !r.marker_errors.is_empty() {
        marker_errors_section(&mut h, model, r);
    }
    let _ = write!(
        h,
        "<h2>Summary</h2><pre>{}</pre></body></html>",
        esc(&serde_json::to_string_pretty(summary).unwrap_or_default())
    );
    h
}

/// Column `i` of the row-major `v` (`n` columns) over the result's `nf` frames, starting
/// at row `off`.
fn column(v: &[f64], i: usize, n: usize, off: usize, nf: usize) -> Vec<f64> {
    (0..nf).map(|k| v[(off + k) * n + i]).collect()
}

/// The pelvis residuals: RMS before and after against Hicks et al. 2015 (from the
/// summary), and each component's plot.
fn residuals_section(h: &mut String, r: &ReaResult, summary: &Value) {
    let t = &r.time;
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
}

/// Every coordinate, measured vs REA (degrees or metres).
fn coordinates_section(h: &mut String, model: &Model, res: &ReportData<'_>) {
    let r = res.rea;
    let (t, nq, nf) = (&r.time, model.nq(), r.time.len());
    let [a, _] = res.window;
    let _ = write!(h, "<h2>Coordinates: {} vs REA</h2>", esc(res.measured_name));
    for (i, c) in model.coordinates().iter().enumerate() {
        let (f, unit) = match c.kind {
            CoordinateKind::Rotational => (180.0 / std::f64::consts::PI, "deg"),
            CoordinateKind::Translational => (1.0, "m"),
        };
        let ik: Vec<f64> = column(res.measured_q, i, nq, a, nf)
            .iter()
            .map(|v| v * f)
            .collect();
        let rea: Vec<f64> = column(&r.q, i, nq, 0, nf).iter().map(|v| v * f).collect();
        h.push_str(&plot(
            &c.name,
            unit,
            t,
            &[
                (res.measured_legend, ik, "#1f77b4"),
                ("REA", rea, "#ff7f0e"),
            ],
        ));
    }
}

/// Each contact's force components, measured vs adjusted (zero off contact).
fn reactions_section(h: &mut String, res: &ReportData<'_>) {
    let r = res.rea;
    let (t, nf) = (&r.time, r.time.len());
    let [a, _] = res.window;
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
}

/// Joint moments of every non-root coordinate, standard inverse dynamics vs REA.
fn moments_section(h: &mut String, model: &Model, r: &ReaResult) {
    let (t, nq, nf) = (&r.time, model.nq(), r.time.len());
    h.push_str("<h2>Joint moments: standard inverse dynamics vs REA</h2>");
    let roots = model.root_coordinates();
    for (i, c) in model.coordinates().iter().enumerate() {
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
                (
                    "standard",
                    column(&r.moments_before, i, nq, 0, nf),
                    "#1f77b4",
                ),
                ("REA", column(&r.moments, i, nq, 0, nf), "#ff7f0e"),
            ],
        ));
    }
}

/// The RMS marker error over markers per frame (mm), IK vs REA.
fn marker_errors_section(h: &mut String, model: &Model, r: &ReaResult) {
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
        &r.time,
        &[
            ("IK", per_frame(&r.marker_errors_before), "#1f77b4"),
            ("REA", per_frame(&r.marker_errors), "#ff7f0e"),
        ],
    ));
}
