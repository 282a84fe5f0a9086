//! The study table: one row per trial (`DIR/study.csv`), made from each trial's
//! `summary.json` (the column names are a contract, issue 17; documented in
//! docs/batch.md).

use std::path::Path;

use serde_json::Value;

use crate::error::{Error, Result};

/// A trial's status in the study.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Status {
    /// Run now; its outputs are in `DIR/<trial>/`.
    Ok,
    /// Not run: its error is in the row, `DIR/<trial>/` is as it was.
    Failed,
    /// Not run again: `DIR/<trial>/` already holds its results for the same input hashes,
    /// settings and rea version.
    Skipped,
}

impl Status {
    /// `ok`, `failed`, `skipped`.
    pub fn as_str(self) -> &'static str {
        match self {
            Status::Ok => "ok",
            Status::Failed => "failed",
            Status::Skipped => "skipped",
        }
    }

    /// The inverse of [`Status::as_str`].
    pub fn parse(s: &str) -> Option<Status> {
        match s {
            "ok" => Some(Status::Ok),
            "failed" => Some(Status::Failed),
            "skipped" => Some(Status::Skipped),
            _ => None,
        }
    }
}

/// A cell of the study table.
#[derive(Clone, Debug, PartialEq)]
pub enum Cell {
    Text(String),
    Number(f64),
    /// Not available (a failed trial, a figure the run does not have).
    Empty,
}

/// The kind of a column, for typed writers (`study.parquet`: [`super::parquet`]) and the
/// CSV's number format.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// [`Cell::Text`]; empty text is "none" (null in Parquet).
    Text,
    /// [`Cell::Number`].
    Number,
    /// A count: [`Cell::Number`] holding an integer (written without a fraction).
    Integer,
    /// Yes/no: [`Cell::Text`] `true` or `false`.
    Flag,
}

/// The columns of the study table: name, kind, meaning.
pub const COLUMNS: [(&str, Kind, &str); 35] = [
    (
        "trial",
        Kind::Text,
        "the trial's name (its folder DIR/<trial>/)",
    ),
    ("subject", Kind::Text, "the subject of the manifest"),
    ("status", Kind::Text, "ok | failed | skipped"),
    (
        "error",
        Kind::Text,
        "why a failed trial failed (rea run's error message)",
    ),
    (
        "window_start_s",
        Kind::Number,
        "first time of the analysed window, s",
    ),
    (
        "window_end_s",
        Kind::Number,
        "last time of the analysed window, s",
    ),
    ("window_frames", Kind::Integer, "frames in the window"),
    (
        "residual_force_rms_before_n",
        Kind::Number,
        "standard inverse dynamics: largest RMS of the pelvis residual forces FX, FY, FZ, N",
    ),
    (
        "residual_moment_rms_before_nm",
        Kind::Number,
        "standard inverse dynamics: largest RMS of the pelvis residual moments MX, MY, MZ, N m",
    ),
    (
        "residual_force_rms_after_n",
        Kind::Number,
        "REA: largest RMS of the residual forces, N",
    ),
    (
        "residual_moment_rms_after_nm",
        Kind::Number,
        "REA: largest RMS of the residual moments, N m",
    ),
    (
        "fidelity_verdict",
        Kind::Text,
        "pass | warn | fail (summary.json fidelity.verdict)",
    ),
    (
        "fidelity_worst_check",
        Kind::Text,
        "the first check with the verdict's status (empty on pass)",
    ),
    (
        "fidelity_worst_value",
        Kind::Number,
        "its value, in fidelity_worst_unit",
    ),
    (
        "fidelity_worst_unit",
        Kind::Text,
        "the unit of fidelity_worst_value",
    ),
    (
        "fidelity_worst_coordinate",
        Kind::Text,
        "the coordinate that check names, if any",
    ),
    (
        "rotation_rms_change_deg",
        Kind::Number,
        "largest per-coordinate RMS change of a rotation (check rotation_rms_change), deg",
    ),
    (
        "rotation_max_change_deg",
        Kind::Number,
        "largest change of a rotation at any frame, deg",
    ),
    (
        "translation_rms_change_mm",
        Kind::Number,
        "largest RMS change of a length net of the offset, mm",
    ),
    (
        "optimizer_converged",
        Kind::Flag,
        "the outer search converged (false: stopped by its budget or a stall; summary.json optimizer.status)",
    ),
    (
        "offset_x_mm",
        Kind::Number,
        "estimated mocap/force-plate offset x, mm",
    ),
    ("offset_y_mm", Kind::Number, "offset y, mm"),
    ("offset_z_mm", Kind::Number, "offset z, mm"),
    (
        "adjust_mode",
        Kind::Text,
        "model adjustment mode (none: estimated, not applied)",
    ),
    ("mass_before_kg", Kind::Number, "the model's total mass, kg"),
    (
        "mass_estimate_kg",
        Kind::Number,
        "the estimated total mass (model_adjustment.total_mass_kg.after), kg",
    ),
    (
        "mass_estimate_se_kg",
        Kind::Number,
        "its standard error, kg",
    ),
    (
        "torso_com_x_m",
        Kind::Number,
        "estimated torso COM shift x (parameter com_x[torso]), m",
    ),
    (
        "torso_com_z_m",
        Kind::Number,
        "estimated torso COM shift z (parameter com_z[torso]), m",
    ),
    (
        "marker_rms_ik_mm",
        Kind::Number,
        "mean RMS marker error of IK (tracked markers), mm",
    ),
    (
        "marker_rms_rea_mm",
        Kind::Number,
        "mean RMS marker error of the REA motion, mm",
    ),
    ("time_ik_s", Kind::Number, "IK time, s"),
    ("time_rea_s", Kind::Number, "REA time, s"),
    (
        "time_total_s",
        Kind::Number,
        "whole trial in this batch (load, IK, REA, writing; empty when skipped or summarized), s",
    ),
    (
        "time_cpu_s",
        Kind::Number,
        "CPU time of the trial's one thread in this batch (Linux; empty when skipped), s: below time_total_s when the trial waited for a CPU",
    ),
];

/// One row of the study table, cells in the order of [`COLUMNS`].
#[derive(Clone, Debug, PartialEq)]
pub struct Row(pub Vec<Cell>);

impl Row {
    /// The cell of column `name`.
    pub fn get(&self, name: &str) -> Option<&Cell> {
        COLUMNS
            .iter()
            .position(|c| c.0 == name)
            .and_then(|i| self.0.get(i))
    }

    /// The text of column `name` (empty when not text).
    pub fn text(&self, name: &str) -> &str {
        match self.get(name) {
            Some(Cell::Text(s)) => s,
            _ => "",
        }
    }

    /// Sets the cell of column `name` (a name not in [`COLUMNS`] is ignored).
    pub fn set(&mut self, name: &str, cell: Cell) {
        if let Some(c) = COLUMNS
            .iter()
            .position(|c| c.0 == name)
            .and_then(|i| self.0.get_mut(i))
        {
            *c = cell;
        }
    }

    /// The number of column `name`.
    pub fn number(&self, name: &str) -> Option<f64> {
        match self.get(name) {
            Some(Cell::Number(x)) => Some(*x),
            _ => None,
        }
    }
}

fn num(v: &Value) -> Cell {
    v.as_f64().map_or(Cell::Empty, Cell::Number)
}

fn text(v: &Value) -> Cell {
    v.as_str()
        .map_or(Cell::Empty, |s| Cell::Text(s.to_string()))
}

/// Largest of the `rms` of the components `names` of a residual summary.
fn largest_rms(v: &Value, names: [&str; 3]) -> Cell {
    let xs: Vec<f64> = names.iter().filter_map(|n| v[n]["rms"].as_f64()).collect();
    if xs.len() == 3 {
        Cell::Number(xs.into_iter().fold(f64::NEG_INFINITY, f64::max))
    } else {
        Cell::Empty
    }
}

/// The row of a trial: `summary` is its `summary.json` (`None` for a failed trial),
/// `seconds` the time it took in this batch.
pub fn row(
    trial: &str,
    subject: &str,
    status: Status,
    error: &str,
    summary: Option<&Value>,
    seconds: Option<f64>,
) -> Row {
    let null = Value::Null;
    let s = summary.unwrap_or(&null);
    let mut cells = vec![
        Cell::Text(trial.to_string()),
        Cell::Text(subject.to_string()),
        Cell::Text(status.as_str().to_string()),
        Cell::Text(error.to_string()),
    ];
    cells.extend(window_cells(&s["window"]));
    cells.extend(residual_cells(s));
    cells.extend(fidelity_cells(&s["fidelity"]));
    cells.push(s["optimizer"]["status"].as_str().map_or(Cell::Empty, |st| {
        Cell::Text((if st == "Converged" { "true" } else { "false" }).into())
    }));
    cells.extend(std::array::from_fn::<_, 3, _>(|i| {
        s["offset_m"][i]
            .as_f64()
            .map_or(Cell::Empty, |x| Cell::Number(x * 1e3))
    }));
    cells.extend(adjustment_cells(&s["model_adjustment"]));
    cells.extend([
        num(&s["marker_error_ik"]["mean_rms_mm"]),
        num(&s["marker_error_rea"]["mean_rms_mm"]),
        num(&s["timings_s"]["ik"]),
        num(&s["timings_s"]["rea"]),
        seconds.map_or(Cell::Empty, Cell::Number),
        // time_cpu_s: set by the batch that ran the trial (`Row::set`).
        Cell::Empty,
    ]);
    Row(cells)
}

/// Start, end (s) and frame count of the summary's `window`.
fn window_cells(window: &Value) -> [Cell; 3] {
    let frames = match (window["frames"][0].as_f64(), window["frames"][1].as_f64()) {
        (Some(a), Some(b)) => Cell::Number(b - a + 1.0),
        _ => Cell::Empty,
    };
    [num(&window["start_s"]), num(&window["end_s"]), frames]
}

/// The largest force and moment residual RMS before and after REA.
fn residual_cells(s: &Value) -> [Cell; 4] {
    [
        largest_rms(&s["residuals_before"], ["FX", "FY", "FZ"]),
        largest_rms(&s["residuals_before"], ["MX", "MY", "MZ"]),
        largest_rms(&s["residuals_after"], ["FX", "FY", "FZ"]),
        largest_rms(&s["residuals_after"], ["MX", "MY", "MZ"]),
    ]
}

/// The verdict, the worst check (the first with the verdict's status, unless it is a pass:
/// name, value, unit, coordinate) and the values of the three coordinate-change checks.
fn fidelity_cells(fidelity: &Value) -> [Cell; 8] {
    let checks: Vec<&Value> = fidelity["checks"]
        .as_array()
        .map(|v| v.iter().collect())
        .unwrap_or_default();
    let verdict = fidelity["verdict"].as_str().unwrap_or("");
    let worst = checks
        .iter()
        .find(|c| c["status"].as_str() == Some(verdict) && verdict != "pass");
    let check = |name: &str| {
        checks
            .iter()
            .find(|c| c["name"].as_str() == Some(name))
            .map_or(Cell::Empty, |c| num(&c["value"]))
    };
    let worst_cell = |k: &str| worst.map_or(Cell::Empty, |c| text(&c[k]));
    [
        text(&fidelity["verdict"]),
        worst_cell("name"),
        worst.map_or(Cell::Empty, |c| num(&c["value"])),
        worst_cell("unit"),
        worst_cell("coordinate"),
        check("rotation_rms_change"),
        check("rotation_max_change"),
        check("translation_rms_change"),
    ]
}

/// The model adjustment's mode, total mass before, after and its standard error, and the
/// torso COM parameters.
fn adjustment_cells(adj: &Value) -> [Cell; 6] {
    let parameter = |name: &str| {
        adj["parameters"]
            .as_array()
            .and_then(|ps| ps.iter().find(|p| p["name"].as_str() == Some(name)))
            .map_or(Cell::Empty, |p| num(&p["value"]))
    };
    [
        text(&adj["mode"]),
        num(&adj["total_mass_kg"]["before"]),
        num(&adj["total_mass_kg"]["after"]),
        num(&adj["total_mass_kg"]["se"]),
        parameter("com_x[torso]"),
        parameter("com_z[torso]"),
    ]
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// The table as CSV text: a header of [`COLUMNS`], then the rows; numbers in Rust's
/// shortest round-trip form (read back to the last digit), empty cells empty.
pub fn to_csv(rows: &[Row]) -> String {
    let mut out = COLUMNS.iter().map(|c| c.0).collect::<Vec<_>>().join(",");
    out.push('\n');
    for r in rows {
        let cells: Vec<String> =
            r.0.iter()
                .zip(COLUMNS.iter())
                .map(|(c, (_, kind, _))| match c {
                    Cell::Text(s) => csv_field(s),
                    Cell::Number(x) if *kind == Kind::Integer && x.fract() == 0.0 => {
                        format!("{x:.0}")
                    }
                    Cell::Number(x) if x.is_finite() => format!("{x:?}"),
                    Cell::Number(x) => format!("{x}"),
                    Cell::Empty => String::new(),
                })
                .collect();
        out.push_str(&cells.join(","));
        out.push('\n');
    }
    out
}

/// Writes the table to `path` atomically (temp file + rename).
pub fn write_csv(path: &Path, rows: &[Row]) -> Result<()> {
    crate::io::write_atomic(path, to_csv(rows).as_bytes())
}

/// Reads `summary.json` of a result folder.
pub fn read_summary(dir: &Path) -> Result<Value> {
    let p = dir.join("summary.json");
    let text = std::fs::read_to_string(&p).map_err(|e| Error::io(&p, e))?;
    serde_json::from_str(&text).map_err(|e| Error::parse(&p, e.line(), e.column(), e.to_string()))
}
