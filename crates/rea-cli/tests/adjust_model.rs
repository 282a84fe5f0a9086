//! Model adjustment through the binary (issue 16): `rea run --adjust-model segments` on a
//! URDF model with a wrong mass writes `model_adjusted.urdf` + `model_adjusted_markers.xml`
//! that rea loads back with the masses and COMs summary.json reports, and summary.json
//! carries the fidelity verdict of the run without the adjustment (checked against a
//! separate `--adjust-model none` run); `rea adjust-model` over one and two trials (outputs,
//! frames, standard errors) and its bad inputs (exit 2, message, nothing written).
//!
//! The wrong model is the built-in body exported at 80 kg (same geometry, every segment
//! 11 % heavy) against the demo's data made with the 72 kg body.
#![allow(clippy::unwrap_used)]

mod common;

use common::{DemoInputs, demo_named, rea, rea_run, stderr, temp_dir};
use std::path::{Path, PathBuf};

const TRUE_MASS: f64 = 72.0;

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// The built-in body at 80 kg as URDF + MarkerSet + IK task set (the marker weights).
struct Heavy {
    urdf: PathBuf,
    markers: PathBuf,
    tasks: PathBuf,
}

fn heavy_model(d: &Path) -> Heavy {
    let h = Heavy {
        urdf: d.join("heavy.urdf"),
        markers: d.join("heavy_markers.xml"),
        tasks: d.join("heavy_tasks.xml"),
    };
    let o = rea(&[
        "model",
        "export",
        "--mass",
        "80",
        "--urdf",
        h.urdf.to_str().unwrap(),
        "--marker-set",
        h.markers.to_str().unwrap(),
        "--ik-tasks",
        h.tasks.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    h
}

fn demo_with_seed(d: &Path, name: &str, seed: &str) -> DemoInputs {
    demo_named(d, name, &["--seed", seed])
}

/// `--model URDF --marker-set MARKERS --ik-tasks TASKS` of `h` with `urdf` and `markers`
/// in place of its own when given (an adjusted model), and the demo's lab files.
fn heavy_flags<'a>(
    h: &'a Heavy,
    model: Option<(&'a Path, &'a Path)>,
    inp: &'a DemoInputs,
) -> Vec<(&'static str, &'a Path)> {
    let (urdf, markers) = model.unwrap_or((&h.urdf, &h.markers));
    let mut f = vec![
        ("--model", urdf),
        ("--marker-set", markers),
        ("--ik-tasks", h.tasks.as_path()),
    ];
    f.extend(inp.lab_flags());
    f
}

/// `rea run --adjust-model MODE` with the heavy model; `code` is the expected exit code.
fn run_heavy(h: &Heavy, inp: &DemoInputs, out: &Path, mode: &str, code: i32) -> serde_json::Value {
    let mut flags = heavy_flags(h, None, inp);
    flags.push(("--out", out));
    let o = rea_run(&flags, &["--cycle", "--quiet", "--adjust-model", mode]);
    assert_eq!(
        o.status.code(),
        Some(code),
        "--adjust-model {mode}: {}",
        stderr(&o)
    );
    json(&out.join("summary.json"))
}

/// `rea model info MODEL [--marker-set M] --json`.
fn model_info(model: &Path, marker_set: Option<&Path>) -> serde_json::Value {
    let mut args = vec!["model", "info", model.to_str().unwrap()];
    if let Some(m) = marker_set {
        args.extend(["--marker-set", m.to_str().unwrap()]);
    }
    args.push("--json");
    let o = rea(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    serde_json::from_slice(&o.stdout).unwrap()
}

fn f(v: &serde_json::Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

#[test]
fn segments_mode_on_a_urdf_writes_the_adjusted_urdf_and_the_unadjusted_verdict() {
    let d = temp_dir("adjust-segments");
    let inp = common::demo(&d);
    let h = heavy_model(&d);
    let out = d.join("out");
    let s = run_heavy(&h, &inp, &out, "segments", 0);
    let adj = &s["model_adjustment"];
    assert_eq!(adj["applied"], true);
    assert_eq!(adj["mode"], "segments");
    // The total mass from the vertical force balance: measured 71.94 kg (SE 0.046) from
    // 80 kg at the demo's 6 mm marker noise.
    let m = &adj["total_mass_kg"];
    assert!((f(&m["before"]) - 80.0).abs() < 1e-9, "{m}");
    let (after, se) = (f(&m["after"]), f(&m["se"]));
    eprintln!("segments mode: total mass {after} kg (SE {se}), truth {TRUE_MASS}");
    assert!(
        (after - TRUE_MASS).abs() < 1.0 && (after - TRUE_MASS).abs() < 3.0 * se,
        "total mass {after} kg (SE {se}), truth {TRUE_MASS}"
    );
    // Segment groups (left/right paired) get their own factors, each with its SE and
    // bound flag; the standard residuals drop.
    let segs = adj["segments"].as_object().unwrap();
    let mut factors: Vec<f64> = Vec::new();
    for (name, v) in segs {
        let mk = &v["mass_kg"];
        assert!(mk["at_bound"].is_boolean(), "{name}: {mk}");
        assert!(f(&mk["se"]) > 0.0, "{name}: {mk}");
        factors.push(f(&mk["after"]) / f(&mk["before"]));
    }
    assert!(segs.len() >= 6, "{:?}", segs.keys());
    factors.sort_by(f64::total_cmp);
    assert!(
        factors[factors.len() - 1] - factors[0] > 0.01,
        "one factor for all: {factors:?}"
    );
    let fy = |k: &str| f(&adj[k]["FY"]["rms"]);
    assert!(
        fy("residuals_after") < 0.5 * fy("residuals_before"),
        "{}",
        adj
    );

    // Written in the input's format: URDF + MarkerSet, no .osim.
    let urdf = out.join("model_adjusted.urdf");
    let ms = out.join("model_adjusted_markers.xml");
    assert!(urdf.is_file() && ms.is_file());
    assert!(!out.join("model_adjusted.osim").exists());
    let manifest = json(&out.join("manifest.json"));
    let listed: Vec<&str> = manifest["files"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x["path"].as_str().unwrap())
        .collect();
    assert!(
        listed.contains(&"model_adjusted.urdf") && listed.contains(&"model_adjusted_markers.xml")
    );
    // rea loads it back with the masses and COMs summary.json reports; the markers are
    // the input model's.
    let back = model_info(&urdf, Some(&ms));
    let given = model_info(&h.urdf, Some(&h.markers));
    assert!((f(&back["total_mass_kg"]) - after).abs() < 1e-9 * after);
    for seg in back["segments"].as_array().unwrap() {
        let name = seg["name"].as_str().unwrap();
        let Some(rep) = segs.get(name) else {
            assert_eq!(
                f(&seg["mass_kg"]),
                0.0,
                "{name} is massive but not reported"
            );
            continue;
        };
        let mass = f(&rep["mass_kg"]["after"]);
        assert!(
            (f(&seg["mass_kg"]) - mass).abs() <= 1e-12 * mass.max(1.0),
            "{name}"
        );
        for a in 0..3 {
            let c = f(&rep["com_m"]["after"][a]);
            assert!((f(&seg["com_m"][a]) - c).abs() < 1e-12, "{name} COM[{a}]");
        }
    }
    assert_eq!(back["markers"], given["markers"]);

    // The verdict without the adjustment is that of a run on the model as given, which
    // fails (exit 4: REA's marker RMS 14.6 mm above the measured coordinates', limit 10 mm)
    // where the adjusted run passes with warnings.
    let plain = run_heavy(&h, &inp, &d.join("plain"), "none", 4);
    assert_eq!(plain["fidelity"]["verdict"], "fail");
    assert_ne!(s["fidelity"]["verdict"], "fail");
    let without = &adj["fidelity_without_adjustment"];
    assert_eq!(
        without["verdict"], plain["fidelity"]["verdict"],
        "{without}"
    );
    let checks = without["checks"].as_array().unwrap();
    let plain_checks = plain["fidelity"]["checks"].as_array().unwrap();
    assert_eq!(checks.len(), plain_checks.len());
    for (a, b) in checks.iter().zip(plain_checks) {
        assert_eq!(a["name"], b["name"]);
        assert_eq!(a["status"], b["status"], "{}", a["name"]);
        match (a["value"].as_f64(), b["value"].as_f64()) {
            (Some(x), Some(y)) => {
                assert!((x - y).abs() <= 1e-9 * y.abs().max(1.0), "{}", a["name"])
            }
            _ => assert_eq!(a["value"], b["value"]),
        }
    }
    assert!(
        adj["fidelity_without_adjustment_note"]
            .as_str()
            .unwrap()
            .contains("model as given")
    );
    // Not applied: no second run, and the note says why.
    let plain_adj = &plain["model_adjustment"];
    assert_eq!(plain_adj["applied"], false);
    assert!(plain_adj["fidelity_without_adjustment"].is_null());
    assert!(
        plain_adj["fidelity_without_adjustment_note"]
            .as_str()
            .unwrap()
            .contains("not applied")
    );
    // report.html shows both verdicts.
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(html.contains("Fidelity verdict without the adjustment"));
    // The adjusted URDF runs: its adjustment starts where the first one ended.
    let again = d.join("again");
    let mut flags = heavy_flags(&h, Some((&urdf, &ms)), &inp);
    flags.push(("--out", &again));
    let o = rea_run(&flags, &["--cycle", "--quiet"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let before =
        f(&json(&again.join("summary.json"))["model_adjustment"]["total_mass_kg"]["before"]);
    assert!((before - after).abs() < 1e-9 * after);
    let _ = std::fs::remove_dir_all(&d);
}

fn trial_spec(inp: &DemoInputs) -> String {
    format!(
        "markers={},grf={},external_loads={}",
        inp.trc.display(),
        inp.grf.display(),
        inp.xml.display()
    )
}

fn adjust_model(model: &[&str], trials: &[&str], out: &Path) -> std::process::Output {
    let mut args: Vec<&str> = vec!["adjust-model", "--quiet"];
    args.extend_from_slice(model);
    for t in trials {
        args.extend(["--trial", t]);
    }
    args.extend(["--out", out.to_str().unwrap()]);
    rea(&args)
}

#[test]
fn adjust_model_command_over_one_and_two_trials() {
    let d = temp_dir("adjust-cmd");
    let a = common::demo(&d);
    let b = demo_with_seed(&d, "demo2", "2");
    let h = heavy_model(&d);
    let (ta, tb) = (trial_spec(&a), trial_spec(&b));
    let urdf_args = [
        "--model",
        h.urdf.to_str().unwrap(),
        "--marker-set",
        h.markers.to_str().unwrap(),
    ];
    let mut results = Vec::new();
    for (name, trials) in [
        ("a", vec![ta.as_str()]),
        ("b", vec![tb.as_str()]),
        ("ab", vec![ta.as_str(), tb.as_str()]),
    ] {
        let out = d.join(format!("adj-{name}"));
        let o = adjust_model(&urdf_args, &trials, &out);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        let j = json(&out.join("adjustment.json"));
        assert_eq!(j["trials"].as_array().unwrap().len(), trials.len());
        assert!(j["warnings"].is_array());
        let adj = &j["model_adjustment"];
        assert_eq!(adj["applied"], true, "{adj}");
        assert_eq!(adj["mode"], "mass+com");
        // URDF in, URDF + MarkerSet out, loadable, with the reported total mass.
        let (urdf, ms) = (
            out.join("model_adjusted.urdf"),
            out.join("model_adjusted_markers.xml"),
        );
        let back = model_info(&urdf, Some(&ms));
        let after = f(&adj["total_mass_kg"]["after"]);
        assert!((f(&back["total_mass_kg"]) - after).abs() < 1e-9 * after);
        results.push((f(&adj["n_frames"]), after, f(&adj["total_mass_kg"]["se"])));
    }
    let [(na, ma, sa), (nb, mb, sb), (nab, mab, sab)] = results[..] else {
        unreachable!()
    };
    // Two trials: the frames of both, one estimate between the two, and a smaller SE.
    assert_eq!(nab, na + nb);
    assert!(
        mab >= ma.min(mb) - 1e-9 && mab <= ma.max(mb) + 1e-9,
        "{ma} {mb} -> {mab}"
    );
    assert!(sab < sa.min(sb), "SE {sa} {sb} -> {sab}");
    for m in [ma, mb, mab] {
        assert!(
            (m - TRUE_MASS).abs() < 1.0,
            "total mass {m} kg, truth {TRUE_MASS}"
        );
    }

    // An .osim model gives model_adjusted.osim, which rea loads with the reported mass.
    let out = d.join("adj-osim");
    let o = adjust_model(&["--model", a.osim.to_str().unwrap()], &[&ta], &out);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let adj = &json(&out.join("adjustment.json"))["model_adjustment"];
    let back = model_info(&out.join("model_adjusted.osim"), None);
    let after = f(&adj["total_mass_kg"]["after"]);
    assert!((f(&back["total_mass_kg"]) - after).abs() < 1e-9 * after);
    assert!(!out.join("model_adjusted.urdf").exists());

    // Bad inputs: exit 2, a message saying what and what was expected, nothing written.
    let missing = d.join("missing.trc");
    let bad_trial = format!("markers={},grf={}", missing.display(), a.grf.display());
    let cases: Vec<(Vec<&str>, Vec<&str>, &str)> = vec![
        (
            vec!["--adjust-model", "none"],
            vec![ta.as_str()],
            "estimates nothing",
        ),
        (
            vec!["--adjust-model", "mass+cmo"],
            vec![ta.as_str()],
            "one of none, com, mass, mass+com, segments",
        ),
        (vec![], vec!["markers"], "is not KEY=PATH"),
        (vec![], vec!["trc=a.trc"], "unknown key 'trc'"),
        (vec![], vec![bad_trial.as_str()], "missing.trc"),
        (
            vec!["--model", h.tasks.to_str().unwrap()],
            vec![ta.as_str()],
            "heavy_tasks.xml",
        ),
    ];
    for (i, (extra, trials, msg)) in cases.iter().enumerate() {
        let out = d.join(format!("bad-{i}"));
        let o = adjust_model(extra, trials, &out);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "case {i}: {e}");
        assert!(e.contains(msg), "case {i}: expected '{msg}' in: {e}");
        assert!(!out.exists(), "case {i}: {} was written", out.display());
    }
    // --trial is required.
    let o = rea(&[
        "adjust-model",
        "--out",
        d.join("bad-none").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--trial"));
    let _ = std::fs::remove_dir_all(&d);
}
