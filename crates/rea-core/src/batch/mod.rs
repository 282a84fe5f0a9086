//! Running trials to result folders: one (`rea run`, [`trial`]) or a whole study
//! (`rea batch`, issue 17).
//!
//! A study is a manifest ([`manifest`], CSV or TOML, one row per trial). [`run_study`] runs
//! its trials in parallel, `jobs` at a time, each inside its own one-thread rayon pool, so
//! that a trial computes exactly what a lone `rea run` computes (the parallel parts of the
//! outer search reduce in a fixed order; `tests/rust/batch.rs` checks the outputs to the
//! last digit). Each trial goes to `DIR/<trial>/` through [`trial::run_to_folder`], the
//! path of `rea run --out DIR/<trial>`, as one atomic set ([`result_set`]).
//!
//! - **Failures isolated**: a trial's error (or panic) is its row's `error`; the others go
//!   on.
//! - **Resumable**: a trial whose `DIR/<trial>/` holds a complete set (every file as its
//!   `manifest.json` lists it) made by this rea version from inputs with the same SHA-256s
//!   and the same settings is `skipped`; `force` reruns it.
//! - **Shards**: `shard = (k, n)` runs the trials `i` (0-based manifest order) with
//!   `i % n == k - 1`, so a SLURM array job of `n` tasks needs no other glue.
//! - **Records**: each trial's status is kept in `DIR/.rea-batch/<trial>.json` (trial names
//!   never start with `.`), so that [`summarize`] can rebuild the study table from every
//!   shard's finished trials.

pub mod discover;
pub mod html;
pub mod manifest;
pub mod parquet;
pub mod result_set;
pub mod study;
pub mod trial;

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use serde_json::{Value, json};

use crate::error::{Error, Result};
use crate::model::Model;
use crate::optimize::{Observer, Progress};
use manifest::StudyTrial;
use study::{Row, Status};
use trial::{TrialSpec, load_model, run_to_folder, scale_for_run};

/// The folder of `DIR` holding the batch's own records.
pub const RECORDS: &str = ".rea-batch";

/// How a study is run.
#[derive(Clone, Debug)]
pub struct BatchOptions {
    /// Trials run at once (each single-threaded inside); at least 1.
    pub jobs: usize,
    /// Rerun trials whose results are up to date, and replace result folders holding
    /// files rea did not write (as `rea run --force`).
    pub force: bool,
    /// `(k, n)`: only the k-th (1-based) of n slices of the trials.
    pub shard: Option<(usize, usize)>,
}

/// What the batch reports while it runs.
#[derive(Clone, Debug)]
pub enum BatchEvent<'a> {
    /// A trial starts.
    Started { trial: &'a str },
    /// A trial is done: `row` is its row of the study table.
    Finished {
        trial: &'a str,
        row: &'a Row,
        seconds: f64,
    },
}

/// An observer that lets every run go on (a batch shows progress over trials, not inside).
struct Quiet;

impl Observer for Quiet {
    fn observe(&mut self, _: &Progress) -> std::ops::ControlFlow<()> {
        std::ops::ControlFlow::Continue(())
    }
}

/// The trials of `trials` in shard `shard` (module doc), with their manifest indices.
pub fn shard_of(trials: &[StudyTrial], shard: Option<(usize, usize)>) -> Vec<(usize, &StudyTrial)> {
    trials
        .iter()
        .enumerate()
        .filter(|(i, _)| shard.is_none_or(|(k, n)| i % n == k - 1))
        .collect()
}

/// Parses `K/N` (1 <= K <= N).
pub fn parse_shard(s: &str) -> Result<(usize, usize)> {
    let bad = || Error::invalid("--shard", "K/N with 1 <= K <= N, e.g. 1/4", s);
    let (k, n) = s.split_once('/').ok_or_else(bad)?;
    let k: usize = k.trim().parse().map_err(|_| bad())?;
    let n: usize = n.trim().parse().map_err(|_| bad())?;
    if k == 0 || n == 0 || k > n {
        return Err(bad());
    }
    Ok((k, n))
}

/// The model of a trial: scaled first when it has a ScaleTool set-up (the scaled model is
/// written to `DIR/.rea-batch/scaled/<trial>/`, outside the trial's result set, and is an
/// input of the run like any model file).
fn trial_model(t: &StudyTrial, out: &Path) -> Result<(Model, Option<PathBuf>, Vec<String>)> {
    let mut notes = Vec::new();
    let model_path = match &t.spec.scale_setup {
        Some(setup) => {
            let dir = out.join(RECORDS).join("scaled").join(&t.trial);
            let (p, w) = scale_for_run(setup, t.spec.model.as_deref(), &dir)?;
            notes.extend(w.into_iter().map(|w| format!("scaling: {w}")));
            Some(p)
        }
        None => t.spec.model.clone(),
    };
    let (model, n) = load_model(
        model_path.as_deref(),
        t.spec.marker_set.as_deref(),
        crate::builtin::DEFAULT_HEIGHT,
        crate::builtin::DEFAULT_MASS,
    )?;
    notes.extend(n);
    Ok((model, model_path, notes))
}

/// The settings a run of `spec` records in `summary.json` (`--config` and the flags, the
/// IK task set's coordinate tasks applied).
fn recorded_settings(model: &Model, spec: &TrialSpec) -> Result<Value> {
    let mut s = spec.settings()?;
    if let Some(p) = &spec.ik_tasks {
        crate::pipeline::load::apply_ik_tasks(model, p, &mut s.ik)?;
    }
    serde_json::to_value(&s).map_err(|e| Error::Settings {
        name: "settings".into(),
        msg: e.to_string(),
    })
}

/// Does `dir` hold a complete result set of `spec` made by this rea version from the same
/// inputs (SHA-256) and settings? `Ok(false)` when anything differs or is missing.
pub fn up_to_date(
    model: &Model,
    model_path: Option<&Path>,
    spec: &TrialSpec,
    dir: &Path,
) -> Result<bool> {
    let Ok(text) = std::fs::read_to_string(dir.join(result_set::MANIFEST)) else {
        return Ok(false);
    };
    let Ok(manifest) = serde_json::from_str::<Value>(&text) else {
        return Ok(false);
    };
    if manifest["rea_version"].as_str() != Some(env!("CARGO_PKG_VERSION")) {
        return Ok(false);
    }
    match result_set::foreign_files(dir) {
        Ok(f) if f.is_empty() => {}
        _ => return Ok(false),
    }
    let roles = spec.input_roles(model_path);
    let refs: Vec<(&str, Option<&Path>)> = roles.iter().map(|(r, p)| (*r, p.as_deref())).collect();
    let now: Vec<(String, String)> = crate::pipeline::load::input_files(&refs)?
        .into_iter()
        .map(|(role, _, hash)| (role, hash))
        .collect();
    let recorded: Vec<(String, String)> = manifest["inputs"]
        .as_array()
        .map(|v| {
            v.iter()
                .map(|i| {
                    (
                        i["role"].as_str().unwrap_or("").to_string(),
                        i["sha256"].as_str().unwrap_or("").to_string(),
                    )
                })
                .collect()
        })
        .unwrap_or_default();
    if now != recorded {
        return Ok(false);
    }
    let Ok(summary) = study::read_summary(dir) else {
        return Ok(false);
    };
    Ok(summary["settings"] == recorded_settings(model, spec)?)
}

/// Runs one trial into `out/<trial>` (or finds it up to date): its row, and the notes and
/// warnings of the run.
fn run_trial(t: &StudyTrial, out: &Path, force: bool) -> Result<(Row, Vec<String>)> {
    let started = Instant::now();
    let dir = out.join(&t.trial);
    let (model, model_path, mut notes) = trial_model(t, out)?;
    if !force && up_to_date(&model, model_path.as_deref(), &t.spec, &dir)? {
        let s = study::read_summary(&dir)?;
        let r = study::row(&t.trial, &t.subject, Status::Skipped, "", Some(&s), None);
        return Ok((r, notes));
    }
    let mut log = |e: trial::LogEvent| {
        if let trial::LogEvent::InputNote(n) = e {
            notes.push(n);
        }
    };
    let outcome = run_to_folder(
        &model,
        model_path.as_deref(),
        &t.spec,
        &dir,
        force,
        &mut Quiet,
        &mut log,
    )?;
    notes.extend(outcome.warnings.iter().cloned());
    let seconds = started.elapsed().as_secs_f64();
    let r = study::row(
        &t.trial,
        &t.subject,
        Status::Ok,
        "",
        Some(&outcome.summary),
        Some(seconds),
    );
    Ok((r, notes))
}

/// The text of a panic's payload.
fn panic_text(p: &(dyn std::any::Any + Send)) -> String {
    p.downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| p.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "(no message)".into())
}

/// CPU time of the calling thread so far, s: the first field of Linux's
/// `/proc/thread-self/schedstat` (nanoseconds on a CPU); `None` where it is not readable.
pub fn thread_cpu_seconds() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let ns: f64 = s.split_whitespace().next()?.parse().ok()?;
    Some(ns * 1e-9)
}

/// One trial, isolated: inside its own one-thread rayon pool, errors and panics turned
/// into a `failed` row. Also writes the trial's record (module doc). The row's
/// `time_cpu_s` is the CPU time of the pool's one thread, which does all of the trial's
/// work: against `time_total_s` it tells waiting (a loaded machine, a lock) from work.
pub fn run_isolated(t: &StudyTrial, index: usize, out: &Path, force: bool) -> Row {
    let started = Instant::now();
    let (result, cpu) = run_in_own_pool(t, out, force);
    let seconds = started.elapsed().as_secs_f64();
    let (mut row, notes) = match result {
        Ok(r) => r,
        Err(e) => (
            study::row(
                &t.trial,
                &t.subject,
                Status::Failed,
                &e.to_string(),
                None,
                Some(seconds),
            ),
            Vec::new(),
        ),
    };
    if row.text("status") != "skipped"
        && let Some(c) = cpu
    {
        row.set("time_cpu_s", study::Cell::Number(c));
    }
    match write_record(t, index, out, &row, &notes) {
        Ok(()) => row,
        // The trial's results are written; its record is not: say so in the row.
        Err(e) => {
            row.set(
                "error",
                study::Cell::Text(format!("the batch record could not be written: {e}")),
            );
            row
        }
    }
}

/// Runs the trial in a one-thread rayon pool with panics caught (a panic becomes an
/// [`Error::Numerical`]); returns its result and the CPU time of the pool's thread, s
/// (`None` where unreadable or the pool could not be built).
fn run_in_own_pool(
    t: &StudyTrial,
    out: &Path,
    force: bool,
) -> (Result<(Row, Vec<String>)>, Option<f64>) {
    let result = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .map_err(|e| Error::Numerical {
            what: "the trial's thread pool".into(),
            msg: e.to_string(),
        })
        .map(|pool| {
            pool.install(|| {
                let cpu0 = thread_cpu_seconds();
                let r = catch_unwind(AssertUnwindSafe(|| run_trial(t, out, force))).unwrap_or_else(
                    |p| {
                        Err(Error::Numerical {
                            what: "rea (an internal error: please report it)".into(),
                            msg: format!("panicked: {}", panic_text(p.as_ref())),
                        })
                    },
                );
                let cpu = cpu0.zip(thread_cpu_seconds()).map(|(a, b)| b - a);
                (r, cpu)
            })
        });
    match result {
        Ok((r, cpu)) => (r, cpu),
        Err(e) => (Err(e), None),
    }
}

/// Writes the trial's record (`RECORDS/<trial>.json`, atomically and uninterrupted): its
/// index, names, status, error, times, notes, source and rea's version.
fn write_record(
    t: &StudyTrial,
    index: usize,
    out: &Path,
    row: &Row,
    notes: &[String],
) -> Result<()> {
    let record = json!({
        "index": index,
        "trial": t.trial,
        "subject": t.subject,
        "status": row.text("status"),
        "error": row.text("error"),
        "seconds": row.number("time_total_s"),
        "cpu_seconds": row.number("time_cpu_s"),
        "notes": notes,
        "source": t.source,
        "rea_version": env!("CARGO_PKG_VERSION"),
    });
    let path = out.join(RECORDS).join(format!("{}.json", t.trial));
    std::fs::create_dir_all(out.join(RECORDS))
        .map_err(|e| Error::io(out.join(RECORDS), e))
        .and_then(|_| {
            result_set::uninterrupted(|| {
                crate::io::write_atomic(&path, record.to_string().as_bytes())
            })
        })
}

/// Runs the trials of `trials` (in `options.shard`) into `out`, `options.jobs` at a time;
/// returns their rows in manifest order. `on_event` sees every start and finish (from the
/// worker threads).
pub fn run_study(
    trials: &[StudyTrial],
    out: &Path,
    options: &BatchOptions,
    on_event: &(dyn Fn(BatchEvent<'_>) + Sync),
) -> Result<Vec<Row>> {
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    let todo = shard_of(trials, options.shard);
    let next = AtomicUsize::new(0);
    let rows: Mutex<Vec<Option<Row>>> = Mutex::new(vec![None; todo.len()]);
    let jobs = options.jobs.clamp(1, todo.len().max(1));
    std::thread::scope(|scope| {
        for _ in 0..jobs {
            scope.spawn(|| {
                loop {
                    let k = next.fetch_add(1, Ordering::SeqCst);
                    let Some(&(index, t)) = todo.get(k) else {
                        break;
                    };
                    on_event(BatchEvent::Started { trial: &t.trial });
                    let started = Instant::now();
                    let row = run_isolated(t, index, out, options.force);
                    on_event(BatchEvent::Finished {
                        trial: &t.trial,
                        row: &row,
                        seconds: started.elapsed().as_secs_f64(),
                    });
                    rows.lock().unwrap_or_else(|e| e.into_inner())[k] = Some(row);
                }
            });
        }
    });
    Ok(rows
        .into_inner()
        .unwrap_or_else(|e| e.into_inner())
        .into_iter()
        .flatten()
        .collect())
}

/// The study table of `out` rebuilt from the records of every finished trial (all shards):
/// figures from each trial's `summary.json`, rows in manifest order.
pub fn summarize(out: &Path) -> Result<Vec<Row>> {
    let records = out.join(RECORDS);
    let entries = std::fs::read_dir(&records).map_err(|e| {
        Error::io(
            &records,
            std::io::Error::new(
                e.kind(),
                format!("no batch records ({e}): expected the output folder of `rea batch`"),
            ),
        )
    })?;
    let mut found = Vec::new();
    for e in entries {
        let e = e.map_err(|e| Error::io(&records, e))?;
        let p = e.path();
        if p.extension().is_none_or(|x| x != "json") {
            continue;
        }
        let text = std::fs::read_to_string(&p).map_err(|e| Error::io(&p, e))?;
        let r: Value = serde_json::from_str(&text)
            .map_err(|e| Error::parse(&p, e.line(), e.column(), e.to_string()))?;
        let (Some(index), Some(trial), Some(status)) = (
            r["index"].as_u64(),
            r["trial"].as_str(),
            r["status"].as_str().and_then(Status::parse),
        ) else {
            return Err(Error::parse(
                &p,
                0,
                0,
                "not a batch record (expected index, trial, status)",
            ));
        };
        let subject = r["subject"].as_str().unwrap_or("");
        let error = r["error"].as_str().unwrap_or("");
        let seconds = r["seconds"].as_f64();
        let mut row = match status {
            Status::Failed => study::row(trial, subject, status, error, None, seconds),
            _ => match study::read_summary(&out.join(trial)) {
                Ok(s) => study::row(trial, subject, status, error, Some(&s), seconds),
                Err(e) => study::row(
                    trial,
                    subject,
                    Status::Failed,
                    &format!(
                        "recorded as {} but its results are gone: {e}",
                        status.as_str()
                    ),
                    None,
                    None,
                ),
            },
        };
        if let Some(c) = r["cpu_seconds"].as_f64() {
            row.set("time_cpu_s", study::Cell::Number(c));
        }
        found.push((index, row));
    }
    found.sort_by_key(|(i, _)| *i);
    Ok(found.into_iter().map(|(_, r)| r).collect())
}
