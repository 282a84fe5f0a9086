//! The fidelity verdict through the binary (issue 12 point 2): the demo passes; the demo's
//! files with markers scaled by 1/1000 or a force plate shifted by 0.3 m fail with exit 4
//! and a message naming the failing checks, after every output is written and the summary
//! marked; the limits come from `[rea.fidelity]` of --config.
#![allow(clippy::unwrap_used)]

mod common;

use common::{rea, stderr, temp_dir};
use std::path::{Path, PathBuf};
use std::process::Output;

fn summary(out: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap()
}

/// The demo's lab files in `d/demo/input`.
fn demo(d: &Path) -> PathBuf {
    let demo = d.join("demo");
    let o = rea(&["demo", "--out", demo.to_str().unwrap(), "--quiet"]);
    assert!(o.status.success(), "{}", stderr(&o));
    demo
}

/// `rea run --cycle` on the given files (markers, GRF, ExternalLoads) into `out`.
fn run_cycle(trc: &Path, grf: &Path, xml: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut args = vec![
        "run",
        "--markers",
        trc.to_str().unwrap(),
        "--grf",
        grf.to_str().unwrap(),
        "--external-loads",
        xml.to_str().unwrap(),
        "--cycle",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    rea(&args)
}

fn checks(s: &serde_json::Value) -> &Vec<serde_json::Value> {
    s["fidelity"]["checks"].as_array().unwrap()
}

fn status_of<'a>(s: &'a serde_json::Value, name: &str) -> &'a str {
    checks(s)
        .iter()
        .find(|c| c["name"] == name)
        .unwrap_or_else(|| panic!("no check {name}: {}", s["fidelity"]))["status"]
        .as_str()
        .unwrap()
}

/// A failing run: exit 4, the message, every failing check named, every output written.
fn assert_fails_with_every_output(o: &Output, out: &Path) -> serde_json::Value {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(4), "{err}");
    assert!(
        err.contains("result does not track the measurement"),
        "{err}"
    );
    for f in [
        "kinematics.mot",
        "speeds.sto",
        "accelerations.sto",
        "moments.sto",
        "grf.mot",
        "grf.xml",
        "standard/ik.mot",
        "standard/moments.sto",
        "standard/residuals.sto",
        "summary.json",
        "report.html",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let s = summary(out);
    assert_eq!(s["fidelity"]["verdict"], "fail");
    let failing: Vec<&str> = checks(&s)
        .iter()
        .filter(|c| c["status"] == "fail")
        .map(|c| c["name"].as_str().unwrap())
        .collect();
    assert!(!failing.is_empty());
    let message = err
        .lines()
        .find(|l| l.contains("result does not track the measurement"))
        .unwrap();
    for name in &failing {
        assert!(message.contains(name), "{name} not named in: {message}");
    }
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(html.contains("FAIL: the result does not track the measurement"));
    s
}

#[test]
fn the_demo_passes_with_the_contract_keys() {
    let d = temp_dir("demo");
    let demo = d.join("demo");
    let o = rea(&["demo", "--out", demo.to_str().unwrap()]);
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("fidelity: PASS"), "{err}");
    let s = summary(&demo);
    let o = rea(&["demo", "--out", d.join("json").to_str().unwrap(), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let printed: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(printed["fidelity"]["verdict"], "pass");
    assert_eq!(printed["fidelity"]["checks"], s["fidelity"]["checks"]);
    assert_eq!(s["fidelity"]["verdict"], "pass", "{}", s["fidelity"]);
    let names: Vec<&str> = checks(&s)
        .iter()
        .map(|c| c["name"].as_str().unwrap())
        .collect();
    for want in [
        "marker_rms",
        "marker_rms_increase",
        "rotation_rms_change",
        "rotation_max_change",
        "rotation_end_change",
        "translation_rms_change",
        "translation_max_change",
        "translation_end_change",
        "offset_at_bound",
        "calibration_at_bound",
        "optimizer_not_converged",
        "diverged",
        "residual_after",
    ] {
        assert!(names.contains(&want), "{want} missing from {names:?}");
    }
    for c in checks(&s) {
        for k in ["name", "value", "threshold", "unit", "status"] {
            assert!(c.get(k).is_some(), "{k} missing in {c}");
        }
        assert_eq!(c["status"], "pass", "{c}");
    }
    let rot = checks(&s)
        .iter()
        .find(|c| c["name"] == "rotation_rms_change")
        .unwrap();
    assert_eq!(rot["unit"], "deg");
    assert!(
        (rot["threshold"].as_f64().unwrap() - 1.0).abs() < 1e-9,
        "{rot}"
    );
    // Marker errors: tracked and untracked separately (the demo tracks every marker).
    assert_eq!(s["marker_error_rea"]["n_markers"], 38);
    assert!(s["marker_error_rea"]["untracked"].is_null());
    // The report shows the verdict before anything else.
    let html = std::fs::read_to_string(demo.join("report.html")).unwrap();
    let (v, r) = (
        html.find("PASS: the result tracks").unwrap(),
        html.find("Pelvis residuals").unwrap(),
    );
    assert!(v < r);
    let _ = std::fs::remove_dir_all(&d);
}

/// Issue 12 caught this trial only after the solve (fidelity verdict "fail", exit 4); since
/// issue 15 the input's plausibility check refuses it first, as the units problem it is
/// (exit 2, nothing written). The exit-4 path stays covered by the shifted-plate test.
#[test]
fn markers_scaled_by_a_thousandth_are_refused_as_a_units_problem() {
    let d = temp_dir("scaled");
    let input = demo(&d).join("input");
    let (trc, grf, xml) = (
        input.join("demo_walk.trc"),
        input.join("demo_walk_grf.mot"),
        input.join("demo_walk_grf.xml"),
    );
    // The control: the same files unscaled do not fail.
    let ok = d.join("ok");
    let o = run_cycle(&trc, &grf, &xml, &ok, &["--quiet"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_ne!(summary(&ok)["fidelity"]["verdict"], "fail");
    // Every marker coordinate / 1000 (header and layout kept).
    let text = std::fs::read_to_string(&trc).unwrap();
    let mut lines: Vec<String> = Vec::new();
    for (i, l) in text.lines().enumerate() {
        if i < 6 || l.trim().is_empty() {
            lines.push(l.to_string());
            continue;
        }
        let f: Vec<String> = l
            .split('\t')
            .enumerate()
            .map(|(j, v)| match (j, v.parse::<f64>()) {
                (0 | 1, _) | (_, Err(_)) => v.to_string(),
                (_, Ok(x)) => format!("{}", x / 1000.0),
            })
            .collect();
        lines.push(f.join("\t"));
    }
    let scaled = d.join("scaled.trc");
    std::fs::write(&scaled, lines.join("\n") + "\n").unwrap();
    let out = d.join("out");
    let o = run_cycle(&scaled, &grf, &xml, &out, &[]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("units problem") && stderr(&o).contains("Units mm"),
        "{}",
        stderr(&o)
    );
    assert!(!out.exists());
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_force_plate_shifted_by_30_cm_fails_with_exit_4() {
    let d = temp_dir("shifted");
    let input = demo(&d).join("input");
    let grf = std::fs::read_to_string(input.join("demo_walk_grf.mot")).unwrap();
    // The first plate's centre of pressure 0.3 m further along x.
    let mut header = true;
    let mut col = None;
    let mut lines = Vec::new();
    for l in grf.lines() {
        if header {
            if l.starts_with("time") {
                col = l.split('\t').position(|c| c == "ground_force_px");
                header = false;
            }
            lines.push(l.to_string());
            continue;
        }
        let c = col.unwrap();
        let f: Vec<String> = l
            .split('\t')
            .enumerate()
            .map(|(j, v)| {
                if j == c {
                    format!("{}", v.parse::<f64>().unwrap() + 0.3)
                } else {
                    v.to_string()
                }
            })
            .collect();
        lines.push(f.join("\t"));
    }
    std::fs::write(d.join("shifted.mot"), lines.join("\n") + "\n").unwrap();
    let xml = std::fs::read_to_string(input.join("demo_walk_grf.xml"))
        .unwrap()
        .replace("demo_walk_grf.mot", "shifted.mot");
    std::fs::write(d.join("shifted.xml"), xml).unwrap();
    let out = d.join("out");
    let o = run_cycle(
        &input.join("demo_walk.trc"),
        &d.join("shifted.mot"),
        &d.join("shifted.xml"),
        &out,
        &["--quiet"],
    );
    let s = assert_fails_with_every_output(&o, &out);
    // The plate moment arm can only be matched by bending the motion.
    assert_eq!(status_of(&s, "rotation_rms_change"), "fail");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn limits_come_from_the_config() {
    let d = temp_dir("config");
    let input = demo(&d).join("input");
    let (trc, grf, xml) = (
        input.join("demo_walk.trc"),
        input.join("demo_walk_grf.mot"),
        input.join("demo_walk_grf.xml"),
    );
    let loose = "rotation_rms_change = { warn = inf, fail = inf }\n\
        rotation_max_change = { warn = inf, fail = inf }\n\
        rotation_end_change = { warn = inf, fail = inf }\n\
        translation_rms_change = { warn = inf, fail = inf }\n\
        translation_max_change = { warn = inf, fail = inf }\n\
        translation_end_change = { warn = inf, fail = inf }\n\
        marker_rms = { warn = inf, fail = inf }\n\
        marker_rms_increase = { warn = inf, fail = inf }\n\
        offset_at_bound = \"ignore\"\n\
        optimizer_not_converged = \"ignore\"\n";
    let run = |tag: &str, toml: &str| {
        let cfg = d.join(format!("{tag}.toml"));
        std::fs::write(&cfg, toml).unwrap();
        let out = d.join(tag);
        let o = run_cycle(&trc, &grf, &xml, &out, &["--config", cfg.to_str().unwrap()]);
        (o, out)
    };
    // Everything loosened: pass.
    let (o, out) = run("loose", &format!("[rea.fidelity]\n{loose}"));
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(summary(&out)["fidelity"]["verdict"], "pass");
    // The rotation RMS tightened to a warning only: exit 0, verdict warn.
    let warn_only = loose.replace(
        "rotation_rms_change = { warn = inf, fail = inf }",
        "rotation_rms_change = { warn = 1e-9, fail = inf }",
    );
    let (o, out) = run("warn", &format!("[rea.fidelity]\n{warn_only}"));
    assert!(o.status.success(), "{}", stderr(&o));
    let s = summary(&out);
    assert_eq!(s["fidelity"]["verdict"], "warn");
    assert_eq!(status_of(&s, "rotation_rms_change"), "warn");
    assert!(
        stderr(&o).contains("warn: rotation_rms_change"),
        "{}",
        stderr(&o)
    );
    // ... and to a failure: exit 4 naming it.
    let fail = loose.replace(
        "rotation_rms_change = { warn = inf, fail = inf }",
        "rotation_rms_change = { warn = 1e-9, fail = 1e-9 }",
    );
    let (o, out) = run("fail", &format!("[rea.fidelity]\n{fail}"));
    let s = assert_fails_with_every_output(&o, &out);
    assert_eq!(status_of(&s, "rotation_rms_change"), "fail");
    // Bad limits are bad input: exit 2, nothing written.
    let (o, out) = run(
        "bad",
        "[rea.fidelity]\nrotation_rms_change = { warn = 0.1, fail = 0.01 }\n",
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("fidelity.rotation_rms_change"),
        "{}",
        stderr(&o)
    );
    assert!(!out.exists());
    let (o, _) = run("unknown", "[rea.fidelity]\nbogus = 1\n");
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let _ = std::fs::remove_dir_all(&d);
}
