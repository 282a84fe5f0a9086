//! `report.html`: one self-contained page (inline SVG, no scripts, no external files) with
//! the evidence of a run: coordinates IK vs REA, pelvis residuals before/after, reactions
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

/// One small line plot as inline SVG.
fn plot(title: &str, unit: &str, x: &[f64], series: &[(&str, Vec<f64>, &str)]) -> String {
    let finite = |v: &f64| v.is_finite();
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for (_, ys, _) in series {
        for y in ys.iter().filter(|v| finite(v)) {
            lo = lo.min(*y);
            hi = hi.max(*y);
        }
    }
    if !lo.is_finite() {
        lo = 0.0;
        hi = 1.0;
    }
    if hi - lo < 1e-12 {
        hi = lo + 1.0;
    }
    let (x0, x1) = (
        x.first().copied().unwrap_or(0.0),
        x.last().copied().unwrap_or(1.0),
    );
    let sx = |v: f64| PAD_L + (v - x0) / (x1 - x0).max(1e-12) * (W - PAD_L - 6.0);
    let sy = |v: f64| (H - PAD_B) - (v - lo) / (hi - lo) * (H - PAD_B - 18.0);
    let mut s = String::new();
    let _ = write!(
        s,
        "<svg xmlns='http://www.w3.org/2000/svg' width='{W}' height='{H}' viewBox='0 0 {W} {H}'>"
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
        W - PAD_L - 6.0,
        H - PAD_B - 16.0
    );
    let _ = write!(
        s,
        "<text x='2' y='{}' font-size='9' font-family='sans-serif'>{:.3}</text>",
        sy(hi) + 4.0,
        hi
    );
    let _ = write!(
        s,
        "<text x='2' y='{}' font-size='9' font-family='sans-serif'>{:.3}</text>",
        sy(lo),
        lo
    );
    let _ = write!(
        s,
        "<text x='{PAD_L}' y='{}' font-size='9' font-family='sans-serif'>{x0:.2} s</text>",
        H - 6.0
    );
    let _ = write!(
        s,
        "<text x='{}' y='{}' font-size='9' font-family='sans-serif'>{x1:.2} s</text>",
        W - 40.0,
        H - 6.0
    );
    for (k, (name, ys, color)) in series.iter().enumerate() {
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
            } else {
                pen = false;
            }
        }
        let _ = write!(
            s,
            "<path d='{d}' fill='none' stroke='{color}' stroke-width='1.2'/>"
        );
        let _ = write!(
            s,
            "<text x='{}' y='12' font-size='9' fill='{color}' font-family='sans-serif'>{}</text>",
            W - 90.0 + 0.0 * k as f64,
            if k == 0 { esc(name) } else { String::new() }
        );
        if k == 1 {
            let _ = write!(
                s,
                "<text x='{}' y='24' font-size='9' fill='{color}' font-family='sans-serif'>{}</text>",
                W - 90.0,
                esc(name)
            );
        }
    }
    s.push_str("</svg>");
    s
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
