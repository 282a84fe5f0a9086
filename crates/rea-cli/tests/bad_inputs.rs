//! Issue 15's catalogue of inputs that parse but are wrong, and of unclear messages: each is
//! refused with exit code 2 and a message naming the file, what was found and what was
//! expected, and `--out` keeps the previous complete set (nothing new, no temporary file).
//! The demo's own lab files are edited into each case (no shared data needed).
#![allow(clippy::unwrap_used)]

mod common;

use std::path::{Path, PathBuf};

use common::{
    assert_complete_set, assert_only, demo, rea, run_args, stderr, temp_dir, with_previous_set,
};

/// The TRC's lines with every marker value multiplied by `k` and, if given, the header's
/// `Units` replaced.
fn scaled_trc(text: &str, k: f64, units: Option<&str>) -> String {
    let mut out = Vec::new();
    for (i, l) in text.lines().enumerate() {
        let mut f: Vec<String> = l.split('\t').map(str::to_string).collect();
        if i == 2
            && let Some(u) = units
        {
            f[4] = u.to_string();
        }
        if i >= 6 && !l.trim().is_empty() {
            for v in f.iter_mut().skip(2) {
                if let Ok(x) = v.parse::<f64>() {
                    *v = format!("{}", x * k);
                }
            }
        }
        out.push(f.join("\t"));
    }
    out.join("\n") + "\n"
}

/// `text` with field `col` (0-based, tab-separated) of the given lines (0-based) set to `v`.
fn set_fields(text: &str, lines: impl IntoIterator<Item = usize>, col: usize, v: &str) -> String {
    let mut ls: Vec<String> = text.lines().map(str::to_string).collect();
    for i in lines {
        let mut f: Vec<String> = ls[i].split('\t').map(str::to_string).collect();
        f[col] = v.to_string();
        ls[i] = f.join("\t");
    }
    ls.join("\n") + "\n"
}

/// The 0-based line of `endheader` + 2 (the first data row) and the column labels of a
/// storage file.
fn storage_layout(text: &str) -> (usize, Vec<String>) {
    let h = text.lines().position(|l| l.trim() == "endheader").unwrap();
    let labels = text.lines().nth(h + 1).unwrap();
    (h + 2, labels.split('\t').map(str::to_string).collect())
}

struct Case {
    name: &'static str,
    /// Files of the run: (markers, grf, external loads).
    files: (PathBuf, PathBuf, PathBuf),
    extra: Vec<String>,
    /// Fragments the error message must hold.
    says: Vec<String>,
}

#[test]
fn wrong_but_well_formed_inputs_are_refused_with_clear_messages() {
    let (d, inp, out, before) = with_previous_set("bad", &[], 0);
    let cases_dir = d.join("cases");
    std::fs::create_dir_all(&cases_dir).unwrap();
    let put = |name: &str, text: &str| -> PathBuf {
        let p = cases_dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    };
    let trc = std::fs::read_to_string(&inp.trc).unwrap();
    let grf = std::fs::read_to_string(&inp.grf).unwrap();
    let xml = std::fs::read_to_string(&inp.xml).unwrap();
    let osim = std::fs::read_to_string(&inp.osim).unwrap();
    let (row0, labels) = storage_layout(&grf);
    let col = |l: &str| labels.iter().position(|x| x == l).unwrap();
    let s = |v: &[&str]| v.iter().map(|x| x.to_string()).collect::<Vec<_>>();
    let std_files = || (inp.trc.clone(), inp.grf.clone(), inp.xml.clone());
    let with_trc = |p: PathBuf| (p, inp.grf.clone(), inp.xml.clone());
    let with_grf = |p: PathBuf| (inp.trc.clone(), p, inp.xml.clone());
    let trc_path = |p: &Path| p.display().to_string();
    let mut cases = Vec::new();

    // Units: metres labelled mm, mm labelled m, a factor of 10.
    let p = put("metres_as_mm.trc", &scaled_trc(&trc, 1e-3, None));
    cases.push(Case {
        name: "TRC in metres with Units mm",
        says: s(&[
            "metres_as_mm.trc",
            "units problem",
            "look like m ",
            "Units mm",
        ]),
        files: with_trc(p),
        extra: vec![],
    });
    let p = put("mm_as_metres.trc", &scaled_trc(&trc, 1.0, Some("m")));
    cases.push(Case {
        name: "TRC in mm with Units m",
        says: s(&[
            "mm_as_metres.trc",
            "units problem",
            "look like mm",
            "Units m",
        ]),
        files: with_trc(p),
        extra: vec![],
    });
    let p = put("times_ten.trc", &scaled_trc(&trc, 10.0, None));
    cases.push(Case {
        name: "TRC off by a factor of 10",
        says: s(&["times_ten.trc", "factor of 10", "Units mm"]),
        files: with_trc(p),
        extra: vec![],
    });
    // A model whose masses and inertias are all zero, and one with zero inertias only.
    let massless = regex_free_replace(&osim, "<mass>", "</mass>", "0");
    let massless = regex_free_replace(&massless, "<inertia>", "</inertia>", "0 0 0 0 0 0");
    let p = put("massless.osim", &massless);
    cases.push(Case {
        name: "model with zero masses and inertias",
        says: s(&["total mass", "0 kg", "positive mass"]),
        files: std_files(),
        extra: vec!["--model".into(), p.display().to_string()],
    });
    let p = put(
        "no_inertia.osim",
        &regex_free_replace(&osim, "<inertia>", "</inertia>", "0 0 0 0 0 0"),
    );
    cases.push(Case {
        name: "model with zero inertias",
        says: s(&["inertias", "every segment's inertia is zero"]),
        files: std_files(),
        extra: vec!["--model".into(), p.display().to_string()],
    });
    // NaN / inf in the reactions.
    let p = put(
        "grf_nan.mot",
        &set_fields(&grf, row0 + 40..row0 + 46, col("ground_force_vy"), "NaN"),
    );
    cases.push(Case {
        name: "NaN in stance forces",
        says: s(&[
            "grf_nan.mot",
            "column 'ground_force_vy'",
            "data rows 41-46",
            "finite",
        ]),
        files: with_grf(p),
        extra: vec![],
    });
    let p = put(
        "grf_inf.mot",
        &set_fields(&grf, [row0 + 100], col("1_ground_force_vy"), "inf"),
    );
    cases.push(Case {
        name: "inf in stance forces",
        says: s(&["grf_inf.mot", "column '1_ground_force_vy'", "data row 101"]),
        files: with_grf(p),
        extra: vec![],
    });
    // Header rate vs time column.
    let p = put("rate60.trc", &set_fields(&trc, [2], 0, "60"));
    cases.push(Case {
        name: "DataRate 60 with a 120 Hz time column",
        says: s(&["rate60.trc", "DataRate 60 Hz", "120.0000 Hz"]),
        files: with_trc(p),
        extra: vec![],
    });
    // The last row cut: fewer fields, and in the middle of a number.
    let rows: Vec<&str> = trc.lines().filter(|l| !l.trim().is_empty()).collect();
    let last = rows[rows.len() - 1];
    let cut = rows[..rows.len() - 1].join("\n") + "\n" + &last[..last.len() / 2];
    let p = put("cut_row.trc", &cut);
    cases.push(Case {
        name: "last row cut (fewer fields)",
        says: s(&["cut_row.trc:", "truncated", "no final newline"]),
        files: with_trc(p),
        extra: vec![],
    });
    let cut = rows[..rows.len() - 1].join("\n") + "\n" + &last[..last.len() - 8];
    let p = put("cut_number.trc", &cut);
    cases.push(Case {
        name: "last row cut mid-number",
        says: s(&["cut_number.trc:", "cut in the middle of a number"]),
        files: with_trc(p),
        extra: vec![],
    });
    // Reactions that do not cover the window.
    let short: String = grf
        .lines()
        .take(row0 + 130)
        .collect::<Vec<_>>()
        .join("\n")
        .replace("nRows=265", "nRows=130")
        + "\n";
    let p = put("short_grf.mot", &short);
    cases.push(Case {
        name: "reactions not covering the window",
        says: s(&[
            "reaction 'calcn_r'",
            "data only over 0.000-1.075 s",
            "whole analysed window",
        ]),
        files: with_grf(p.clone()),
        extra: s(&["--start", "0.5", "--end", "2.0"]),
    });
    cases.push(Case {
        name: "reactions too short for --cycle",
        says: s(&[
            "--cycle",
            "'calcn_r' 1 strike(s)",
            "two strikes of the same foot",
        ]),
        files: with_grf(p),
        extra: vec![],
    });
    // A static trial (every frame the first one's markers) with the walking reactions.
    let first: Vec<&str> = trc.lines().nth(6).unwrap().split('\t').collect();
    let mut st: Vec<String> = Vec::new();
    for (i, l) in trc.lines().enumerate() {
        if i >= 6 && !l.trim().is_empty() {
            let f: Vec<&str> = l.split('\t').collect();
            st.push([&f[..2], &first[2..]].concat().join("\t"));
        } else {
            st.push(l.to_string());
        }
    }
    let p = put("static.trc", &(st.join("\n") + "\n"));
    cases.push(Case {
        name: "static trial",
        says: s(&["static.trc", "a static trial", "movement trial"]),
        files: with_trc(p),
        extra: vec![],
    });
    // Huge values: a marker at 1e12, a force of 1e12 N.
    let p = put("huge_marker.trc", &set_fields(&trc, [50], 5, "1e15"));
    cases.push(Case {
        name: "marker at 1e12 m",
        says: s(&[
            "huge_marker.trc",
            "marker 'L.ASIS' at frame 45",
            "within 100 m",
        ]),
        files: with_trc(p),
        extra: vec![],
    });
    let p = put(
        "huge_force.mot",
        &set_fields(&grf, [row0 + 60], col("ground_force_vy"), "1e12"),
    );
    cases.push(Case {
        name: "force of 1e12 N",
        says: s(&["huge_force.mot", "1.0000e12 N", "body weights", "72.0 kg"]),
        files: with_grf(p),
        extra: vec![],
    });
    // No marker matches the model.
    let renamed = {
        let mut ls: Vec<String> = trc.lines().map(str::to_string).collect();
        ls[3] = ls[3]
            .split('\t')
            .enumerate()
            .map(|(j, v)| {
                if j < 2 || v.is_empty() {
                    v.to_string()
                } else {
                    format!("lab_{v}")
                }
            })
            .collect::<Vec<_>>()
            .join("\t");
        ls.join("\n") + "\n"
    };
    let p = put("renamed.trc", &renamed);
    cases.push(Case {
        name: "no marker matches the model",
        says: vec![
            trc_path(&p),
            "0 matching".into(),
            "lab_R.ASIS".into(),
            "R.ASIS, L.ASIS".into(),
            "--marker-set".into(),
        ],
        files: with_trc(p),
        extra: vec![],
    });
    // ExternalLoads with no ExternalForce.
    let a = xml.find("<objects>").unwrap();
    let b = xml.find("</objects>").unwrap() + "</objects>".len();
    let p = put(
        "no_force.xml",
        &format!("{}<objects />{}", &xml[..a], &xml[b..]),
    );
    cases.push(Case {
        name: "ExternalLoads without ExternalForce",
        says: s(&[
            "no_force.xml",
            "no ExternalForce",
            "at least one ExternalForce",
        ]),
        files: (inp.trc.clone(), inp.grf.clone(), p),
        extra: vec![],
    });

    let mut failures = Vec::new();
    for c in &cases {
        let (m, g, x) = &c.files;
        let extra: Vec<&str> = c.extra.iter().map(String::as_str).collect();
        let mut args = run_args(m, g, x, &out, &extra);
        if c.extra.iter().any(|a| a == "--start") {
            args.retain(|a| a != "--cycle");
        }
        let o = rea(&args);
        let e = stderr(&o);
        let missing: Vec<&String> = c.says.iter().filter(|f| !e.contains(f.as_str())).collect();
        if o.status.code() != Some(2) || !missing.is_empty() || e.contains("panicked") {
            failures.push(format!(
                "{}: exit {:?}, missing {missing:?} in: {e}",
                c.name,
                o.status.code()
            ));
        }
        assert_eq!(
            assert_complete_set(&out),
            before,
            "{}: --out changed",
            c.name
        );
        assert_only(&d, &["demo", "out", "cases"]);
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    std::fs::remove_dir_all(&d).unwrap();
}

/// `text` with the content of every `open`...`close` element replaced by `value`.
fn regex_free_replace(text: &str, open: &str, close: &str, value: &str) -> String {
    let mut out = String::new();
    let mut rest = text;
    while let Some(a) = rest.find(open) {
        let Some(b) = rest[a..].find(close) else {
            break;
        };
        out.push_str(&rest[..a + open.len()]);
        out.push_str(value);
        rest = &rest[a + b..];
    }
    out.push_str(rest);
    out
}

/// `--start -1` (a negative number as the option's own value) is accepted, as `--start=-1`
/// was: the window starts at the trial's first frame.
#[test]
fn negative_numbers_are_option_values() {
    let d = temp_dir("negative");
    let inp = demo(&d);
    let out = d.join("out");
    let mut args = run_args(
        &inp.trc,
        &inp.grf,
        &inp.xml,
        &out,
        &["--start", "-1", "--end", "1.2", "--optimize", "none"],
    );
    args.retain(|a| a != "--cycle");
    let o = rea(&args);
    // Exit 4 is the fidelity verdict of this short, unoptimised window: it ran.
    assert!(matches!(o.status.code(), Some(0 | 4)), "{}", stderr(&o));
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["window"]["start_s"], 0.0);
    assert_complete_set(&out);
    std::fs::remove_dir_all(&d).unwrap();
}
