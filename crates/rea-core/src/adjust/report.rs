//! The model adjustment's section of report.html (from summary.json's `model_adjustment`).

use std::fmt::Write;

use serde_json::Value;

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

fn num(v: &Value, scale: f64, digits: usize) -> String {
    v.as_f64()
        .map_or("-".into(), |x| format!("{:.*}", digits, x * scale))
}

/// The HTML section for `adj` (summary.json's `model_adjustment`; empty when null).
pub fn html_section(adj: &Value) -> String {
    if adj.is_null() {
        return String::new();
    }
    let mut h = String::new();
    let applied = adj["applied"].as_bool().unwrap_or(false);
    let _ = write!(
        h,
        "<h2>Model adjustment</h2><p>Mode <b>{}</b>: {}.</p>",
        esc(adj["mode"].as_str().unwrap_or("?")),
        if applied {
            "REA ran on the adjusted model (model_adjusted.* next to these results)"
        } else {
            "estimated and reported only; REA ran on the model as given (--adjust-model to apply)"
        }
    );
    if applied {
        let verdict = adj["fidelity_without_adjustment"]["verdict"]
            .as_str()
            .unwrap_or("-");
        let _ = write!(
            h,
            "<p>Fidelity verdict without the adjustment: <b>{}</b> ({}).</p>",
            esc(verdict),
            esc(adj["fidelity_without_adjustment_note"]
                .as_str()
                .unwrap_or(""))
        );
    }
    push_total_mass(&mut h, adj);
    push_segment_table(&mut h, adj);
    push_residual_table(&mut h, adj);
    push_identifiability(&mut h, adj);
    h
}

/// The total mass before and after, its SE and RRA's recommended change.
fn push_total_mass(h: &mut String, adj: &Value) {
    let m = &adj["total_mass_kg"];
    if adj["standard_errors_reliable"].as_bool() == Some(false) {
        let _ = write!(
            h,
            "<p><b>The standard errors below are not meaningful</b>: {}.</p>",
            esc(adj["standard_errors_reliable_note"].as_str().unwrap_or(""))
        );
    }
    let _ = write!(
        h,
        "<p>Total mass {} kg &rarr; {} kg (SE {} kg); RRA's recommended change (mean vertical residual / g) {} kg.</p>",
        num(&m["before"], 1.0, 3),
        num(&m["after"], 1.0, 3),
        num(&m["se"], 1.0, 3),
        num(&adj["rra_mass_change_kg"], 1.0, 3)
    );
}

/// The table of the adjusted segments: mass and COM before, after, SE.
fn push_segment_table(h: &mut String, adj: &Value) {
    h.push_str("<table border='1' cellpadding='3' style='border-collapse:collapse;font-size:13px'><tr><th>segment</th><th>mass kg before</th><th>after</th><th>SE</th><th>at bound</th><th>COM mm before (x, y, z)</th><th>after</th><th>SE</th></tr>");
    if let Some(segs) = adj["segments"].as_object() {
        for (name, s) in segs {
            let v3 = |v: &Value| {
                v.as_array().map_or("-".into(), |a| {
                    a.iter()
                        .map(|x| num(x, 1e3, 1))
                        .collect::<Vec<_>>()
                        .join(", ")
                })
            };
            let _ = write!(
                h,
                "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
                esc(name),
                num(&s["mass_kg"]["before"], 1.0, 3),
                num(&s["mass_kg"]["after"], 1.0, 3),
                num(&s["mass_kg"]["se"], 1.0, 3),
                s["mass_kg"]["at_bound"].as_bool().unwrap_or(false),
                v3(&s["com_m"]["before"]),
                v3(&s["com_m"]["after"]),
                v3(&s["com_m"]["se"]),
            );
        }
    }
    h.push_str("</table>");
}

/// The table of the standard residuals' RMS with the model and with the estimate.
fn push_residual_table(h: &mut String, adj: &Value) {
    h.push_str("<table border='1' cellpadding='3' style='border-collapse:collapse;font-size:13px'><tr><th>standard residual RMS</th><th>FX</th><th>FY</th><th>FZ</th><th>MX</th><th>MY</th><th>MZ</th></tr>");
    for (label, key) in [
        ("with the model", "residuals_before"),
        ("with the estimate", "residuals_after"),
    ] {
        let _ = write!(h, "<tr><td>{label}</td>");
        for c in ["FX", "FY", "FZ", "MX", "MY", "MZ"] {
            let _ = write!(h, "<td>{}</td>", num(&adj[key][c]["rms"], 1.0, 2));
        }
        h.push_str("</tr>");
    }
    h.push_str("</table>");
}

/// The singular values of the whitened regressor and the count of combinations left at
/// the prior.
fn push_identifiability(h: &mut String, adj: &Value) {
    let id = &adj["identifiability"];
    let sv = id["singular_values"].as_array().map_or(String::new(), |a| {
        a.iter()
            .map(|x| num(x, 1.0, 2))
            .collect::<Vec<_>>()
            .join(", ")
    });
    let n_un = id["unidentifiable"].as_array().map_or(0, |a| a.len());
    let _ = write!(
        h,
        "<p>Identifiability: singular values of the whitened regressor {sv} (below 1 the prior dominates); {n_un} parameter combination{} left at the prior. Forces N, moments Nm, world axes about the pelvis origin; COMs in the segment's frame.</p>",
        if n_un == 1 { "" } else { "s" }
    );
}
