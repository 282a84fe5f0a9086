//! `rea demo` and `rea run` end to end through the binary: the demo's own lab files, run
//! again from given coordinates (`--kinematics`, as from OpenSim's IK) with and without
//! markers; residuals vanish; missing motion input exits with code 2 and writes nothing.
#![allow(clippy::unwrap_used)]

mod common;

use common::{demo, rea, rea_run, run_args, shared_dataset, temp_dir};
use std::path::Path;

fn summary(out: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap()
}

fn max_residual_after(s: &serde_json::Value) -> f64 {
    ["FX", "FY", "FZ", "MX", "MY", "MZ"]
        .iter()
        .map(|c| s["residuals_after"][c]["max"].as_f64().unwrap().abs())
        .fold(0.0, f64::max)
}

#[test]
fn run_from_given_kinematics_with_and_without_markers() {
    let d = temp_dir("kin");
    let inp = demo(&d);
    let (trc, grf, xml) = (&inp.trc, &inp.grf, &inp.xml);
    // The demo's IK result (degrees, OpenSim layout) as the given kinematics.
    let ik = inp.dir.join("standard/ik.mot");
    for (tag, with_markers) in [("kin-only", false), ("kin-markers", true)] {
        let out = d.join(tag);
        let mut flags = vec![
            ("--kinematics", ik.as_path()),
            ("--grf", grf),
            ("--external-loads", xml),
            ("--out", &out),
        ];
        if with_markers {
            flags.push(("--markers", trc));
        }
        let o = rea_run(&flags, &["--quiet"]);
        assert!(
            o.status.success(),
            "{tag}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        let s = summary(&out);
        assert!(
            max_residual_after(&s) < 1e-6,
            "{tag}: {}",
            s["residuals_after"]
        );
        // Markers tracked only when given.
        assert_eq!(
            s["marker_error_rea"].is_object(),
            with_markers,
            "{tag}: {}",
            s["marker_error_rea"]
        );
    }
    // The feasible (conic) frame step from the command line: residual-free, with its
    // per-contact statistics in the summary.
    let out = d.join("feasible");
    let o = rea(&run_args(trc, grf, xml, &out, &["--reactions", "feasible"]));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = summary(&out);
    assert!(max_residual_after(&s) < 1e-6);
    assert!(
        s["reactions"].is_object() || s["reactions"].is_array(),
        "{}",
        s["reactions"]
    );
    // No motion at all: exit 2, nothing written.
    let out = d.join("none");
    let o = rea_run(
        &[("--grf", grf), ("--external-loads", xml), ("--out", &out)],
        &[],
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("the motion"));
    assert!(!out.exists());
    let _ = std::fs::remove_dir_all(&d);
}

/// y-up (OpenSim) -> z-up lab: (x, y, z) -> (x, -z, y), the inverse of `--z-up-to-y-up`.
fn z_up(v: [f64; 3]) -> [f64; 3] {
    [v[0], -v[2], v[1]]
}

#[test]
fn run_from_a_c3d_with_plates_assigned_to_the_feet() {
    use rea_core::io::c3d::{Analogs, C3dData, ForcePlate, write_c3d};
    use rea_core::io::external_loads::{ExternalLoads, contacts_from_table};
    use rea_core::io::storage::Table;
    use rea_core::io::trc::Markers;
    let d = temp_dir("c3d");
    let input = demo(&d).dir.join("input");
    // The demo trial as a z-up C3D: its markers, and one type-2 plate per foot whose
    // channels carry that foot's reaction (plate axes = lab axes, sensor origin at the
    // surface centre, moments in N mm about it).
    let mut markers = Markers::read(&input.join("demo_walk.trc")).unwrap();
    for p in markers.positions.chunks_exact_mut(3) {
        let v = z_up([p[0], p[1], p[2]]);
        p.copy_from_slice(&v);
    }
    let loads = ExternalLoads::read(&input.join("demo_walk_grf.xml")).unwrap();
    let grf = Table::read(&input.join("demo_walk_grf.mot")).unwrap();
    let contacts = contacts_from_table(&loads, &grf).unwrap();
    let ns = contacts.n_frames();
    assert_eq!(ns, markers.time.len());
    let mut plates = Vec::new();
    let mut columns: Vec<Vec<f64>> = Vec::new();
    for (i, c) in contacts.contacts.iter().enumerate() {
        let at = |v: &[[f64; 3]], k: usize| z_up(v[k]);
        // Plate centre: the mean loaded centre of pressure.
        let loaded: Vec<usize> = (0..ns).filter(|&k| at(&c.force, k)[2] > 20.0).collect();
        let mut centre = [0.0; 3];
        for &k in &loaded {
            let p = at(&c.point, k);
            for a in 0..2 {
                centre[a] += p[a] / loaded.len() as f64;
            }
        }
        let (a, b) = (0.5, 0.25);
        plates.push(ForcePlate {
            plate_type: 2,
            corners: [
                [centre[0] + a, centre[1] + b, 0.0],
                [centre[0] - a, centre[1] + b, 0.0],
                [centre[0] - a, centre[1] - b, 0.0],
                [centre[0] + a, centre[1] - b, 0.0],
            ],
            origin: [0.0; 3],
            channels: (6 * i..6 * i + 6).collect(),
            cal_matrix: None,
            cop_poly: None,
        });
        let mut ch = vec![Vec::new(); 6];
        for k in 0..ns {
            let (f, p, t) = (at(&c.force, k), at(&c.point, k), at(&c.moment, k));
            let r = [p[0] - centre[0], p[1] - centre[1], p[2] - centre[2]];
            let m = [
                r[1] * f[2] - r[2] * f[1] + t[0],
                r[2] * f[0] - r[0] * f[2] + t[1],
                r[0] * f[1] - r[1] * f[0] + t[2],
            ];
            for j in 0..3 {
                ch[j].push(f[j]);
                ch[3 + j].push(m[j] * 1e3);
            }
        }
        columns.extend(ch);
    }
    let nch = columns.len();
    let data: Vec<f64> = (0..ns)
        .flat_map(|k| columns.iter().map(move |c| c[k]))
        .collect();
    let c3d = d.join("demo.c3d");
    write_c3d(
        &c3d,
        &C3dData {
            markers,
            residuals: Vec::new(),
            analog: Analogs {
                labels: (0..nch).map(|j| format!("ch{j}")).collect(),
                units: (0..nch)
                    .map(|j| if j % 6 < 3 { "N".into() } else { "Nmm".into() })
                    .collect(),
                descriptions: Vec::new(),
                rate: grf.time.len() as f64
                    / (grf.time[grf.time.len() - 1] - grf.time[0] + 1.0 / 120.0),
                time: grf.time.clone(),
                data,
            },
            force_plates: plates,
            events: Vec::new(),
        },
    )
    .unwrap();
    let n_plates = contacts.contacts.len();
    // Not --quiet: the stderr line counting the trial's reactions is checked below.
    let run = |out: &Path, extra: &[&str]| {
        let mut args = vec!["run", "--out", out.to_str().unwrap()];
        args.extend_from_slice(extra);
        let o = rea(&args);
        // These whole-trial runs test the plate assignment and the standard inverse
        // dynamics, not the fidelity of REA on a whole trial (issue 12, symptom 1: today
        // that verdict is `fail`, exit 4, tested in tests/fidelity.rs): every output is
        // written either way, and exit 4 must come with the summary marked.
        assert!(
            matches!(o.status.code(), Some(0) | Some(4)),
            "{extra:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        let s = summary(out);
        assert_eq!(
            o.status.code() == Some(4),
            s["fidelity"]["verdict"] == "fail",
            "{}",
            s["fidelity"]
        );
        (s, String::from_utf8_lossy(&o.stderr).into_owned())
    };
    let reaction_count = |log: &str| -> usize {
        let line = log.lines().find(|l| l.contains(" reactions; ")).unwrap();
        let n = line
            .split(" reactions; ")
            .next()
            .unwrap()
            .rsplit(' ')
            .next();
        n.unwrap().parse().unwrap()
    };
    let (reference, _) = run(
        &d.join("ref"),
        &[
            "--markers",
            input.join("demo_walk.trc").to_str().unwrap(),
            "--grf",
            input.join("demo_walk_grf.mot").to_str().unwrap(),
            "--external-loads",
            input.join("demo_walk_grf.xml").to_str().unwrap(),
        ],
    );
    let (s, log) = run(
        &d.join("c3d"),
        &["--c3d", c3d.to_str().unwrap(), "--z-up-to-y-up"],
    );
    // The C3D's plates are the trial's reactions (was "0 reactions").
    assert_eq!(reaction_count(&log), n_plates, "{log}");
    assert!(max_residual_after(&s) < 1e-6);
    // Every stance went to the foot the ExternalLoads name for that plate's reaction.
    let a = s["plate_assignments"].as_array().unwrap();
    assert!(!a.is_empty());
    for x in a {
        let k: usize = x["plate"]
            .as_str()
            .unwrap()
            .trim_start_matches("plate")
            .parse()
            .unwrap();
        assert_eq!(
            x["foot"].as_str(),
            Some(contacts.contacts[k - 1].segment.as_str()),
            "{x}"
        );
    }
    // Same standard inverse dynamics as the TRC + ExternalLoads run, but for the samples
    // under the C3D reader's 10 N centre-of-pressure threshold.
    for c in ["FX", "FY", "FZ", "MX", "MY", "MZ"] {
        let (x, y) = (
            s["residuals_before"][c]["rms"].as_f64().unwrap(),
            reference["residuals_before"][c]["rms"].as_f64().unwrap(),
        );
        assert!((x - y).abs() < 0.05 * y.max(1.0), "{c}: {x} vs {y}");
    }
    // The GRF file alone: its plates are assigned too.
    let (s, log) = run(
        &d.join("grf-only"),
        &[
            "--markers",
            input.join("demo_walk.trc").to_str().unwrap(),
            "--grf",
            input.join("demo_walk_grf.mot").to_str().unwrap(),
        ],
    );
    assert_eq!(reaction_count(&log), n_plates, "{log}");
    assert!(max_residual_after(&s) < 1e-6);
    for c in ["FX", "FY", "FZ"] {
        let (x, y) = (
            s["residuals_before"][c]["rms"].as_f64().unwrap(),
            reference["residuals_before"][c]["rms"].as_f64().unwrap(),
        );
        assert!((x - y).abs() < 1e-6 * y.max(1.0), "{c}: {x} vs {y}");
    }
    let _ = std::fs::remove_dir_all(&d);
}

/// The data rows of an OpenSim Storage file, columns by header name.
fn storage(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    for l in lines.by_ref() {
        if l.trim().eq_ignore_ascii_case("endheader") {
            break;
        }
    }
    let names: Vec<String> = lines
        .next()
        .unwrap()
        .split('\t')
        .map(str::to_string)
        .collect();
    let rows = lines
        .filter(|l| !l.trim().is_empty())
        .map(|l| l.split('\t').map(|v| v.parse::<f64>().unwrap()).collect())
        .collect();
    (names, rows)
}

/// Issue 12, symptom 4: the built-in model exported as URDF + MarkerSet (+ the IK task set
/// that carries the marker weights a MarkerSet cannot) gives the built-in model's result on
/// the demo to 1e-6, and so does the demo's own model file. Two causes: the weights were
/// lost (all markers weighed 1), and the URDF spells the free joint as a chain of one-axis
/// joints through massless frames, where only the first joint counted as "pelvis" (REA's
/// root SDs and the pelvis search then saw one coordinate of six: 94.9 mm marker RMS).
#[test]
fn exported_builtin_model_gives_the_builtin_result() {
    let d = temp_dir("export");
    let input = demo(&d).dir.join("input");
    let (urdf, set, tasks) = (d.join("m.urdf"), d.join("s.xml"), d.join("t.xml"));
    let o = rea(&[
        "model",
        "export",
        "--urdf",
        urdf.to_str().unwrap(),
        "--marker-set",
        set.to_str().unwrap(),
        "--ik-tasks",
        tasks.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // Both runs converge the outer search tightly, so that what is compared is the model
    // (the search's path differs with the coordinate order of the URDF's root chain, and
    // with the default tolerances the two optima agree to ~1e-6 only).
    let config = d.join("tight.toml");
    std::fs::write(&config, "[rea]\nf_tol = 1e-14\nx_tol = 1e-12\n").unwrap();
    let trial = [
        "--config".to_string(),
        config.display().to_string(),
        "--markers".to_string(),
        input.join("demo_walk.trc").display().to_string(),
        "--grf".into(),
        input.join("demo_walk_grf.mot").display().to_string(),
        "--external-loads".into(),
        input.join("demo_walk_grf.xml").display().to_string(),
        "--cycle".into(),
        "--quiet".into(),
    ];
    let run = |extra: &[String], out: &Path| {
        let mut args: Vec<String> = vec!["run".into()];
        args.extend_from_slice(extra);
        args.extend_from_slice(&trial);
        args.extend(["--out".into(), out.display().to_string()]);
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = rea(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        storage(&out.join("kinematics.mot"))
    };
    let (names, reference) = run(&[], &d.join("builtin"));
    let s = |p: &Path| p.display().to_string();
    for (tag, extra) in [
        (
            "urdf",
            vec![
                "--model".into(),
                s(&urdf),
                "--marker-set".into(),
                s(&set),
                "--ik-tasks".into(),
                s(&tasks),
            ],
        ),
        (
            "osim",
            vec![
                "--model".into(),
                s(&input.join("demo_model.osim")),
                "--ik-tasks".into(),
                s(&input.join("demo_ik_tasks.xml")),
            ],
        ),
    ] {
        let (n2, rows) = run(&extra, &d.join(tag));
        assert_eq!(rows.len(), reference.len(), "{tag}");
        let mut worst = 0.0f64;
        for (j, name) in names.iter().enumerate().skip(1) {
            let j2 = n2.iter().position(|n| n == name).unwrap();
            // SI units: the file has degrees for angles, metres for the pelvis translations.
            let si = if name.starts_with("pelvis_t") {
                1.0
            } else {
                1f64.to_radians()
            };
            for (a, b) in reference.iter().zip(&rows) {
                worst = worst.max((a[j] - b[j2]).abs() * si);
            }
        }
        eprintln!("{tag}: largest difference from the built-in model {worst:e} (rad or m)");
        assert!(worst < 1e-6, "{tag}: {worst}");
    }
}

/// Issue 13 point 8: with `--kinematics` and no markers the summary's warnings listed every
/// model marker as "not in the marker data"; a misspelt coordinate column only warned and
/// held the coordinate at its default. Now: nothing about markers, and a model coordinate
/// without a column is an error naming it and the misspelt column.
#[test]
fn regression_kinematics_only_warnings_and_misspelt_coordinate() {
    let d = temp_dir("kin-names");
    let inp = demo(&d);
    let ik = inp.dir.join("standard/ik.mot");
    let run = |kin: &Path, out: &Path| {
        rea_run(
            &[
                ("--kinematics", kin),
                ("--grf", &inp.grf),
                ("--external-loads", &inp.xml),
                ("--out", out),
            ],
            &[],
        )
    };
    let out = d.join("ok");
    let o = run(&ik, &out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(!stderr.contains("not in the marker data"), "{stderr}");
    let warnings = summary(&out)["warnings"].to_string();
    assert!(!warnings.contains("marker"), "{warnings}");

    let text = std::fs::read_to_string(&ik).unwrap();
    assert!(text.contains("\thip_flexion_r"));
    let bad = d.join("misspelt.mot");
    std::fs::write(&bad, text.replace("\thip_flexion_r", "\thip_flexon_r")).unwrap();
    let out = d.join("bad");
    let o = run(&bad, &out);
    assert_eq!(o.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        stderr.contains("misspelt.mot")
            && stderr.contains(
                "no column for 1 of them: hip_flexion_r (columns with a similar name: hip_flexon_r)"
            ),
        "{stderr}"
    );
    assert!(!out.exists());
    let _ = std::fs::remove_dir_all(&d);
}

/// The C3D samples of other labs' systems (../shared/data/c3d-samples): `rea convert`
/// writes markers and GRF for each; `rea run --c3d` with the built-in model, whose marker
/// names none of them uses, exits 2 with an error naming the data's and the model's markers
/// (BTS' labels read as OpenSim names: `r should` is `r_should`); FP_Type3's 2 frames are
/// refused first, as too short (issue 13).
#[test]
fn c3d_samples_convert_and_refuse_to_run_without_matching_markers() {
    let Some(dir) = shared_dataset("c3d-samples") else {
        return;
    };
    let d = temp_dir("c3d-samples");
    for (name, first_label) in [("BTS", "r_should"), ("Qualisys", "L_IAS"), ("FP_Type3", "")] {
        let c3d = dir.join(format!("{name}.c3d"));
        let (trc, mot) = (d.join(format!("{name}.trc")), d.join(format!("{name}.mot")));
        let o = rea(&[
            "convert",
            c3d.to_str().unwrap(),
            "--markers",
            trc.to_str().unwrap(),
            "--grf",
            mot.to_str().unwrap(),
        ]);
        assert!(
            o.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        let m = rea_core::io::trc::Markers::read(&trc).unwrap();
        assert!(m.n_markers() > 0 && m.n_frames() >= 2, "{name}");
        let g = rea_core::io::storage::Table::read(&mot).unwrap();
        assert!(g.n_rows() > 0, "{name}");
        let out = d.join(format!("run-{name}"));
        let o = rea(&[
            "run",
            "--c3d",
            c3d.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_eq!(o.status.code(), Some(2), "{name}");
        let e = String::from_utf8_lossy(&o.stderr);
        if name == "FP_Type3" {
            assert!(e.contains("too short: 2 frames"), "{name}: {e}");
            continue;
        }
        assert!(
            e.contains("the model's markers") && e.contains("the data's"),
            "{name}: {e}"
        );
        assert!(e.contains(first_label), "{name}: {e}");
    }
    let _ = std::fs::remove_dir_all(&d);
}
