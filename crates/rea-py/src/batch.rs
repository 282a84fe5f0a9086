//! `rea.run_many` (issue 17): the Rust side of one trial of a study, so that a Python
//! worker (a thread, a process, a Dask worker) writes `out/<trial>/` exactly as `rea batch`
//! and `rea run --out` do (`rea_core::batch`), and the study table.

use std::path::{Path, PathBuf};

use pyo3::prelude::*;
use rea_core::batch::manifest::{self, StudyTrial};
use rea_core::batch::study::{COLUMNS, Cell, Kind, Row};

use crate::errors::IntoPyResult;

fn row_json(r: &Row) -> serde_json::Value {
    let mut m = serde_json::Map::new();
    for ((name, kind, _), c) in COLUMNS.iter().zip(&r.0) {
        let v = match (c, kind) {
            (Cell::Text(s), Kind::Flag) => serde_json::Value::from(s == "true"),
            (Cell::Text(s), _) => serde_json::Value::from(s.as_str()),
            (Cell::Number(x), Kind::Integer) if x.fract() == 0.0 && x.abs() < 9.0e15 => {
                serde_json::Value::from(*x as i64)
            }
            (Cell::Number(x), _) => serde_json::Value::from(*x),
            (Cell::Empty, _) => serde_json::Value::Null,
        };
        m.insert(name.to_string(), v);
    }
    serde_json::Value::Object(m)
}

fn row_from_json(v: &serde_json::Value) -> Row {
    Row(COLUMNS
        .iter()
        .map(|(name, _, _)| match &v[*name] {
            serde_json::Value::String(s) => Cell::Text(s.clone()),
            serde_json::Value::Bool(b) => Cell::Text(b.to_string()),
            serde_json::Value::Number(n) => n.as_f64().map_or(Cell::Empty, Cell::Number),
            _ => Cell::Empty,
        })
        .collect())
}

/// The trials of a manifest (`.csv`, `.toml`), or of one CSV made by Python from dicts
/// (`text`, read as if it were the file `path`), as JSON objects of the manifest's columns
/// with paths resolved.
#[pyfunction]
#[pyo3(signature = (path, text=None))]
pub fn _read_manifest(py: Python<'_>, path: PathBuf, text: Option<String>) -> PyResult<String> {
    let trials = py
        .detach(|| match &text {
            Some(t) => manifest::from_csv(t, &path),
            None => manifest::read(&path),
        })
        .py()?;
    Ok(serde_json::Value::Array(trials.iter().map(trial_json).collect()).to_string())
}

fn path_text(p: &Option<PathBuf>) -> serde_json::Value {
    p.as_ref()
        .map_or(serde_json::Value::Null, |p| p.display().to_string().into())
}

fn trial_json(t: &StudyTrial) -> serde_json::Value {
    let s = &t.spec;
    serde_json::json!({
        "trial": t.trial, "subject": t.subject, "source": t.source,
        "model": path_text(&s.model), "marker_set": path_text(&s.marker_set),
        "markers": path_text(&s.files.markers), "c3d": path_text(&s.files.c3d),
        "grf": path_text(&s.files.grf), "external_loads": path_text(&s.files.external_loads), "ik_tasks": path_text(&s.ik_tasks),
        "start": s.start, "end": s.end, "cycle": s.cycle,
        "optimize": s.optimize.map(|o| format!("{o:?}").to_lowercase()),
        "config": path_text(&s.config), "scale_setup": path_text(&s.scale_setup),
    })
}

fn trial_from_json(v: &serde_json::Value) -> StudyTrial {
    let path = |k: &str| v[k].as_str().map(PathBuf::from);
    let spec = rea_core::batch::trial::TrialSpec {
        model: path("model"),
        marker_set: path("marker_set"),
        scale_setup: path("scale_setup"),
        files: rea_core::pipeline::load::TrialFiles {
            markers: path("markers"),
            c3d: path("c3d"),
            grf: path("grf"),
            external_loads: path("external_loads"),
            ..Default::default()
        },
        ik_tasks: path("ik_tasks"),
        config: path("config"),
        start: v["start"].as_f64(),
        end: v["end"].as_f64(),
        cycle: v["cycle"].as_bool().unwrap_or(false),
        optimize: v["optimize"].as_str().and_then(|o| match o {
            "full" => Some(rea_core::rea::OptimizeMode::Full),
            "pelvis" => Some(rea_core::rea::OptimizeMode::Pelvis),
            "none" => Some(rea_core::rea::OptimizeMode::None),
            _ => None,
        }),
        ..Default::default()
    };
    StudyTrial {
        trial: v["trial"].as_str().unwrap_or("").to_string(),
        subject: v["subject"].as_str().unwrap_or("").to_string(),
        spec,
        source: v["source"].as_str().unwrap_or("").to_string(),
    }
}

/// One trial (a JSON object of `_read_manifest`) into `out/<trial>/`, isolated as in
/// `rea batch` (its own one-thread pool unless `threads` says otherwise; an error is the
/// row's `error`); returns its study row as JSON.
#[pyfunction]
#[pyo3(signature = (trial_json, out, index, force=false))]
pub fn _run_trial(
    py: Python<'_>,
    trial_json: &str,
    out: PathBuf,
    index: usize,
    force: bool,
) -> PyResult<String> {
    let v: serde_json::Value = serde_json::from_str(trial_json).map_err(|e| {
        pyo3::exceptions::PyValueError::new_err(format!("trial: not a JSON object: {e}"))
    })?;
    let t = trial_from_json(&v);
    let row = py.detach(|| {
        std::fs::create_dir_all(&out).map(|_| rea_core::batch::run_isolated(&t, index, &out, force))
    });
    let row = row.map_err(|e| rea_core::Error::io(&out, e)).py()?;
    Ok(row_json(&row).to_string())
}

/// Writes `out/study.csv`, `out/study.parquet` and `out/study.html` from the rows (JSON list of `_run_trial`
/// rows), atomically.
#[pyfunction]
pub fn _write_study(py: Python<'_>, out: PathBuf, rows_json: &str) -> PyResult<()> {
    let v: serde_json::Value = serde_json::from_str(rows_json)
        .map_err(|e| pyo3::exceptions::PyValueError::new_err(format!("rows: {e}")))?;
    let rows: Vec<Row> = v
        .as_array()
        .map(|a| a.iter().map(row_from_json).collect())
        .unwrap_or_default();
    py.detach(|| -> rea_core::Result<()> {
        rea_core::batch::study::write_csv(&out.join("study.csv"), &rows)?;
        rea_core::batch::parquet::write_parquet(&out.join("study.parquet"), &rows)?;
        let title = Path::new(&out).file_name().map_or_else(
            || out.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        );
        rea_core::io::write_atomic(
            &out.join("study.html"),
            rea_core::batch::html::study_html(&title, &rows).as_bytes(),
        )
    })
    .py()
}

/// The study table's columns in order.
#[pyfunction]
pub fn _study_columns() -> Vec<&'static str> {
    COLUMNS.iter().map(|c| c.0).collect()
}

/// The kind of each column of the study table (`text`, `number`, `integer`, `flag`: its
/// type in `study.parquet`).
#[pyfunction]
pub fn _study_column_kinds() -> Vec<&'static str> {
    COLUMNS
        .iter()
        .map(|c| match c.1 {
            Kind::Text => "text",
            Kind::Number => "number",
            Kind::Integer => "integer",
            Kind::Flag => "flag",
        })
        .collect()
}
