//! `rea batch` (issue 17): 8 trials made with the project's generator (`rea demo`'s lab
//! files, different windows, seeds and searches), two of them broken. With `--jobs 2`, and as
//! `--shard 1/2` + `--shard 2/2` + `--summarize`: every good trial's outputs equal those of
//! a lone `rea run` with the same arguments to the last digit, the broken trials are
//! reported with their errors (exit 5), and a rerun skips every finished trial; each
//! `study.csv` (and a shard's) has its `study.parquet` with the same table.
#![allow(clippy::unwrap_used)]

mod common;

use std::path::Path;

use common::{assert_complete_set, rea, shared_dir, stderr, temp_dir};

/// Runs `rea batch STUDY --out OUT EXTRA...` to the end.
fn rea_batch(study: &Path, out: &Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec![
        "batch",
        study.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    rea(&args)
}

/// The good trials: (name, subject, demo seed, start, end, optimize).
const GOOD: [(&str, &str, u64, &str, &str, &str); 6] = [
    ("s1_a", "s1", 1, "0.1", "0.6", "pelvis"),
    ("s1_b", "s1", 1, "0.5", "1.0", "none"),
    ("s1_c", "s1", 1, "0.9", "1.5", "pelvis"),
    ("s2_a", "s2", 2, "0.2", "0.7", "pelvis"),
    ("s2_b", "s2", 2, "1.0", "1.5", "none"),
    ("s2_c", "s2", 2, "0.3", "0.9", ""),
];

/// Two demo trials' inputs (seeds 1 and 2) under `d`, a GRF file that is not one, and the
/// manifest `d/study.csv` (relative paths: resolved against the manifest).
fn make_study(d: &Path) {
    for seed in [1u64, 2] {
        let o = rea(&[
            "demo",
            "--out",
            d.join(format!("demo{seed}")).to_str().unwrap(),
            "--seed",
            &seed.to_string(),
            "--optimize",
            "none",
            "--quiet",
        ]);
        // --optimize none: the verdict fails (exit 4), the inputs are written all the same.
        assert!(matches!(o.status.code(), Some(0 | 4)), "{}", stderr(&o));
    }
    std::fs::write(d.join("broken_grf.mot"), "not a storage file\n").unwrap();
    let mut csv = String::from(
        "# a study of generated trials\ntrial,subject,markers,grf,external_loads,start,end,cycle,optimize\n",
    );
    let input = |seed: u64, f: &str| format!("demo{seed}/input/{f}");
    for (name, subject, seed, start, end, optimize) in GOOD {
        csv.push_str(&format!(
            "{name},{subject},{},{},{},{start},{end},,{optimize}\n",
            input(seed, "demo_walk.trc"),
            input(seed, "demo_walk_grf.mot"),
            input(seed, "demo_walk_grf.xml"),
        ));
    }
    csv.push_str(&format!(
        "bad_missing,s3,demo1/input/no_such.trc,{},{},0.1,0.6,,none\n",
        input(1, "demo_walk_grf.mot"),
        input(1, "demo_walk_grf.xml"),
    ));
    csv.push_str(&format!(
        "bad_grf,s3,{},broken_grf.mot,,0.1,0.6,,none\n",
        input(1, "demo_walk.trc"),
    ));
    std::fs::write(d.join("study.csv"), csv).unwrap();
}

/// `rea run` on good trial `g` into `out`, as a lone run.
fn lone_run(d: &Path, g: &(&str, &str, u64, &str, &str, &str), out: &Path) {
    let (_, _, seed, start, end, optimize) = *g;
    let f = |name: &str| {
        d.join(format!("demo{seed}/input/{name}"))
            .display()
            .to_string()
    };
    let mut args = vec![
        "run".to_string(),
        "--markers".into(),
        f("demo_walk.trc"),
        "--grf".into(),
        f("demo_walk_grf.mot"),
        "--external-loads".into(),
        f("demo_walk_grf.xml"),
        "--start".into(),
        start.into(),
        "--end".into(),
        end.into(),
        "--out".into(),
        out.display().to_string(),
        "--quiet".into(),
    ];
    if !optimize.is_empty() {
        args.extend(["--optimize".into(), optimize.into()]);
    }
    let o = rea(&args);
    assert!(matches!(o.status.code(), Some(0 | 4)), "{}", stderr(&o));
}

/// summary.json without what differs between two runs of the same trial (wall times:
/// `timings_s`, `model_adjustment.seconds`).
fn summary_without_times(dir: &Path) -> serde_json::Value {
    let mut s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    s.as_object_mut().unwrap().remove("timings_s");
    s["model_adjustment"]
        .as_object_mut()
        .unwrap()
        .remove("seconds")
        .unwrap();
    s
}

/// The two result sets hold the same files with the same bytes, summary.json and
/// report.html (which state wall times) aside, and the same summary without its times.
fn assert_same_results(a: &Path, b: &Path) {
    let ma = assert_complete_set(a);
    let mb = assert_complete_set(b);
    let files = |m: &serde_json::Value| -> Vec<(String, String)> {
        m["files"]
            .as_array()
            .unwrap()
            .iter()
            .map(|f| {
                (
                    f["path"].as_str().unwrap().to_string(),
                    f["sha256"].as_str().unwrap().to_string(),
                )
            })
            .filter(|(p, _)| p != "summary.json" && p != "report.html")
            .collect()
    };
    assert!(files(&ma).len() >= 8, "{:?}", files(&ma));
    assert_eq!(files(&ma), files(&mb), "{} vs {}", a.display(), b.display());
    assert_eq!(ma["inputs"], mb["inputs"]);
    assert_eq!(summary_without_times(a), summary_without_times(b));
}

/// The study table as rows of (column -> cell).
fn read_table(path: &Path) -> Vec<std::collections::BTreeMap<String, String>> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    lines
        .map(|l| {
            // Errors may hold commas (quoted): split the quoted field by hand.
            let mut cells = Vec::new();
            let mut cur = String::new();
            let mut quoted = false;
            let mut chars = l.chars().peekable();
            while let Some(c) = chars.next() {
                match c {
                    '"' if quoted && chars.peek() == Some(&'"') => {
                        cur.push('"');
                        chars.next();
                    }
                    '"' => quoted = !quoted,
                    ',' if !quoted => cells.push(std::mem::take(&mut cur)),
                    c => cur.push(c),
                }
            }
            cells.push(cur);
            assert_eq!(cells.len(), header.len(), "{l}");
            header.iter().cloned().zip(cells).collect()
        })
        .collect()
}

/// `study.parquet` (or a shard's) beside the CSV `csv`: the same table, typed (read with
/// the `parquet` crate's row reader; pyarrow's check is tests/python/test_batch.py).
fn assert_parquet_matches_csv(csv: &Path) {
    use parquet::file::reader::{FileReader, SerializedFileReader};
    use parquet::record::Field;
    let table = read_table(csv);
    let file = std::fs::File::open(csv.with_extension("parquet")).unwrap();
    let reader = SerializedFileReader::new(file).unwrap();
    let rows: Vec<parquet::record::Row> = reader
        .get_row_iter(None)
        .unwrap()
        .map(|r| r.unwrap())
        .collect();
    assert_eq!(rows.len(), table.len());
    for (r, t) in rows.iter().zip(&table) {
        assert_eq!(r.get_column_iter().count(), t.len());
        for (name, field) in r.get_column_iter() {
            let cell = &t[name.as_str()];
            match field {
                Field::Null => assert_eq!(cell, "", "{name}"),
                Field::Str(s) => assert_eq!(s, cell, "{name}"),
                Field::Double(x) => assert_eq!(*x, cell.parse::<f64>().unwrap(), "{name}"),
                Field::Long(i) => assert_eq!(*i, cell.parse::<i64>().unwrap(), "{name}"),
                Field::Bool(b) => assert_eq!(b.to_string(), *cell, "{name}"),
                other => panic!("{name}: unexpected {other:?}"),
            }
        }
    }
}

fn without_times(
    rows: &[std::collections::BTreeMap<String, String>],
) -> Vec<std::collections::BTreeMap<String, String>> {
    rows.iter()
        .map(|r| {
            let mut r = r.clone();
            for k in [
                "time_ik_s",
                "time_rea_s",
                "time_total_s",
                "time_cpu_s",
                "status",
            ] {
                r.remove(k);
            }
            r
        })
        .collect()
}

#[test]
fn a_study_runs_in_parallel_and_in_shards_like_lone_runs_and_resumes() {
    let d = temp_dir("batch");
    make_study(&d);
    let study = d.join("study.csv");
    let out = d.join("out");
    let o = rea_batch(&study, &out, &["--jobs", "2"]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(5), "{err}");
    assert!(err.contains("2 of 8 trials failed"), "{err}");
    assert!(err.contains("8/8 done (2 failed, 0 skipped)"), "{err}");
    let rows = read_table(&out.join("study.csv"));
    assert_parquet_matches_csv(&out.join("study.csv"));
    let names: Vec<&str> = rows.iter().map(|r| r["trial"].as_str()).collect();
    assert_eq!(
        names,
        [
            "s1_a",
            "s1_b",
            "s1_c",
            "s2_a",
            "s2_b",
            "s2_c",
            "bad_missing",
            "bad_grf"
        ]
    );
    for r in &rows[..6] {
        assert_eq!(r["status"], "ok", "{r:?}");
        assert_eq!(r["error"], "");
        let after: f64 = r["residual_force_rms_after_n"].parse().unwrap();
        let before: f64 = r["residual_force_rms_before_n"].parse().unwrap();
        assert!(after < 1e-6 && before > 1.0, "{r:?}");
        assert!(!r["fidelity_verdict"].is_empty());
    }
    assert_eq!(rows[6]["status"], "failed");
    assert!(rows[6]["error"].contains("no_such.trc"), "{:?}", rows[6]);
    assert_eq!(rows[7]["status"], "failed");
    assert!(rows[7]["error"].contains("broken_grf.mot"), "{:?}", rows[7]);
    assert!(!out.join("bad_missing").exists() && !out.join("bad_grf").exists());
    let page = std::fs::read_to_string(out.join("study.html")).unwrap();
    assert!(
        page.contains(r#"<a href="s1_a/report.html">s1_a</a>"#),
        "study.html links the reports"
    );
    assert!(
        page.matches("<svg").count() >= 8,
        "study.html has its distributions"
    );
    assert!(page.contains("bad_grf") && page.contains("6 ok, 0 skipped (up to date), 2 failed"));

    // Each good trial as a lone `rea run`: the same results to the last digit.
    for g in &GOOD {
        let lone = d.join("lone").join(g.0);
        lone_run(&d, g, &lone);
        assert_same_results(&out.join(g.0), &lone);
    }

    // A rerun skips every finished trial and leaves their folders untouched.
    let before: Vec<String> = GOOD
        .iter()
        .map(|g| std::fs::read_to_string(out.join(g.0).join("manifest.json")).unwrap())
        .collect();
    let o = rea_batch(&study, &out, &["--jobs", "2"]);
    assert_eq!(o.status.code(), Some(5), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("8/8 done (2 failed, 6 skipped)"),
        "{}",
        stderr(&o)
    );
    let again = read_table(&out.join("study.csv"));
    for (g, m) in GOOD.iter().zip(&before) {
        assert_eq!(
            &std::fs::read_to_string(out.join(g.0).join("manifest.json")).unwrap(),
            m
        );
    }
    assert!(again[..6].iter().all(|r| r["status"] == "skipped"));
    assert_eq!(without_times(&again), without_times(&rows));

    // Two shards into another folder, then --summarize: the same table.
    let sharded = d.join("sharded");
    for k in ["1/2", "2/2"] {
        let o = rea_batch(&study, &sharded, &["--jobs", "1", "--shard", k, "--quiet"]);
        assert_eq!(o.status.code(), Some(5), "{}", stderr(&o));
    }
    assert!(sharded.join("study-shard-1-of-2.csv").exists());
    assert_eq!(read_table(&sharded.join("study-shard-2-of-2.csv")).len(), 4);
    assert_parquet_matches_csv(&sharded.join("study-shard-2-of-2.csv"));
    let o = rea(&["batch", "--summarize", sharded.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(5), "{}", stderr(&o));
    assert!(sharded.join("study.html").exists());
    let merged = read_table(&sharded.join("study.csv"));
    assert_parquet_matches_csv(&sharded.join("study.csv"));
    assert_eq!(without_times(&merged), without_times(&rows));
    for g in &GOOD {
        assert_same_results(&sharded.join(g.0), &out.join(g.0));
    }
}

#[test]
fn manifest_errors_name_the_file_line_and_column() {
    let d = temp_dir("batch-manifest");
    let cases = [
        (
            "trial,markers,colour\na,x.trc,red\n",
            "study.csv:2:",
            "unknown column 'colour'",
        ),
        (
            "trial,optimize\na,fast\n",
            "study.csv:2:3:",
            "column 'optimize': 'fast' (expected full, pelvis or none)",
        ),
        (
            "trial,start\na,0.1\na,0.2\n",
            "study.csv:3:1:",
            "trial 'a' is already defined at",
        ),
        (
            "trial,start\n../up,0.1\n",
            "study.csv:2:1:",
            "trial name '../up'",
        ),
        (
            "trial,start\na,0.1,3\n",
            "study.csv:2:",
            "3 fields (expected 2",
        ),
    ];
    for (text, at, what) in cases {
        let m = d.join("study.csv");
        std::fs::write(&m, text).unwrap();
        let o = rea_batch(&m, &d.join("out"), &[]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{text}: {err}");
        // The unknown-column case points at the header (line 1).
        let at = if what.starts_with("unknown") {
            "study.csv:1:"
        } else {
            at
        };
        assert!(err.contains(at) && err.contains(what), "{text}: {err}");
        assert!(!d.join("out").exists(), "nothing is run on a bad manifest");
    }
    let m = d.join("study.toml");
    std::fs::write(
        &m,
        "[defaults]\noptimize = \"none\"\n\n[[trial]]\ntrial = \"a\"\nstart = \"soon\"\n",
    )
    .unwrap();
    let o = rea_batch(&m, &d.join("out"), &[]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("study.toml:6:9:") && err.contains("column 'start': expected a number"),
        "{err}"
    );
    let o = rea(&["batch", "--summarize", d.join("nothing").to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("no batch records"), "{}", stderr(&o));
}

/// `--discover` on OpenSim's subject01 set-ups (../shared/data, skipped with a visible reason
/// when absent): one trial, IK set-up + RRA set-up, RRA's window; the manifest runs.
#[test]
fn discover_builds_a_manifest_from_opensim_setups() {
    let Some(data) = shared_dir() else {
        return;
    };
    let d = temp_dir("batch-discover");
    let manifest = d.join("study.csv");
    let o = rea(&[
        "batch",
        "--discover",
        data.to_str().unwrap(),
        "--out",
        manifest.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(&manifest).unwrap();
    let rows: Vec<&str> = text.lines().filter(|l| !l.starts_with('#')).collect();
    assert_eq!(rows.len(), 2, "{text}");
    assert!(rows[0].starts_with("trial,subject,model,marker_set,markers,"));
    let cells: Vec<&str> = rows[1].split(',').collect();
    assert_eq!(cells[0], "subject01_walk1");
    assert_eq!(cells[1], "opensim-gait2354-subject01");
    assert!(cells[2].ends_with("subject01_simbody.osim"), "{text}");
    assert!(cells[4].ends_with("subject01_walk1.trc"), "{text}");
    assert!(cells[6].ends_with("subject01_walk1_grf.mot"), "{text}");
    assert!(cells[7].ends_with("subject01_walk1_grf.xml"), "{text}");
    assert!(cells[8].ends_with("subject01_Setup_IK.xml"), "{text}");
    // RRA's window (the one REA replaces), not IK's 0.4-1.6 s.
    assert_eq!((cells[9], cells[10]), ("0.75", "1.25"), "{text}");
    // The ID set-up on the same IK output is used, not reported as a stray.
    assert!(!text.contains("no IK set-up here writes"), "{text}");
    let out = d.join("out");
    let o = rea_batch(&manifest, &out, &["--quiet"]);
    assert!(matches!(o.status.code(), Some(0 | 4)), "{}", stderr(&o));
    let rows = read_table(&out.join("study.csv"));
    assert_eq!(rows[0]["status"], "ok", "{:?}", rows[0]);
    assert_eq!(rows[0]["window_start_s"], "0.75");
}

/// Ctrl-C in the middle of a batch: the finished trials are complete result sets, the one
/// being written leaves nothing (no temporary folder anywhere), exit 130; a rerun skips the
/// finished ones.
#[cfg(unix)]
#[test]
fn an_interrupted_batch_leaves_finished_trials_complete_and_resumes() {
    use std::io::{BufRead, BufReader};
    use std::process::Stdio;
    let d = temp_dir("batch-interrupt");
    make_study(&d);
    let study = d.join("study.csv");
    let out = d.join("out");
    let mut child = common::rea_command(&[
        "batch",
        study.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--jobs",
        "1",
    ])
    .env("REA_TEST_SAVE_DELAY_MS", "400")
    .stderr(Stdio::piped())
    .spawn()
    .unwrap();
    let mut lines = BufReader::new(child.stderr.take().unwrap()).lines();
    let mut seen = Vec::new();
    for l in lines.by_ref() {
        let l = l.unwrap();
        seen.push(l.clone());
        if l.starts_with("  s1_a: ok") {
            break;
        }
    }
    // The next trial is being saved (slowed by the test delay) when the signal lands.
    for l in lines.by_ref() {
        let l = l.unwrap();
        seen.push(l.clone());
        if l.contains("test-delay") {
            break;
        }
    }
    let _ = std::process::Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status();
    let status = child.wait().unwrap();
    let rest: Vec<String> = lines.map_while(Result::ok).collect();
    assert_eq!(status.code(), Some(130), "{seen:?} {rest:?}");
    assert_complete_set(&out.join("s1_a"));
    assert!(!out.join("s1_b").exists(), "{seen:?}");
    for f in common::files_under(&d) {
        assert!(!f.contains(".rea-tmp-"), "temporary file {f}");
    }
    let o = rea_batch(&study, &out, &["--jobs", "2"]);
    assert_eq!(o.status.code(), Some(5), "{}", stderr(&o));
    let rows = read_table(&out.join("study.csv"));
    assert_eq!(rows[0]["status"], "skipped");
    assert!(rows[1..6].iter().all(|r| r["status"] == "ok"), "{rows:?}");
}

/// The `scale_setup` column (issue 20's `rea batch --scale-setup`) on subject01 (shared
/// data, skipped with a visible reason when absent): the scaled model is written outside the
/// trial's result set, recorded as the run's model input, and a rerun skips the trial.
#[test]
fn a_trial_with_a_scale_setup_is_scaled_run_and_resumed() {
    let Some(data) = shared_dir() else {
        return;
    };
    let d = temp_dir("batch-scale");
    let f = |n: &str| data.join(n).display().to_string();
    std::fs::write(
        d.join("study.csv"),
        format!(
            "trial,model,scale_setup,markers,grf,external_loads,start,end,optimize\nw1,{},{},{},{},{},0.6,0.9,none\n",
            f("gait2354_simbody.osim"),
            f("subject01_Setup_Scale.xml"),
            f("subject01_walk1.trc"),
            f("subject01_walk1_grf.mot"),
            f("subject01_walk1_grf.xml")
        ),
    )
    .unwrap();
    let out = d.join("out");
    let study = d.join("study.csv");
    let o = rea_batch(&study, &out, &["--quiet"]);
    assert!(matches!(o.status.code(), Some(0 | 4)), "{}", stderr(&o));
    let m = assert_complete_set(&out.join("w1"));
    let scaled = out.join(".rea-batch/scaled/w1/scaled_model.osim");
    assert!(scaled.exists());
    let model = m["inputs"]
        .as_array()
        .unwrap()
        .iter()
        .find(|i| i["role"] == "model")
        .unwrap();
    assert_eq!(model["path"], scaled.display().to_string());
    let o = rea_batch(&study, &out, &["--quiet"]);
    assert!(matches!(o.status.code(), Some(0 | 4)), "{}", stderr(&o));
    assert_eq!(read_table(&out.join("study.csv"))[0]["status"], "skipped");
}
