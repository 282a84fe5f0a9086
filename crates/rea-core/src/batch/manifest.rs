//! The study manifest: one row per trial, as CSV or TOML (issue 17).
//!
//! CSV: a header naming some of the [`COLUMNS`] (`trial` is required, the others may be left
//! out), then one row per trial; an empty cell is `rea run`'s default. Fields may be quoted
//! (`"a, b"`, `""` for a quote); blank lines and lines starting with `#` are skipped.
//!
//! ```text
//! trial,subject,model,markers,grf,external_loads,cycle,optimize
//! s01_walk1,s01,models/s01.osim,s01/walk1.trc,s01/walk1_grf.mot,s01/walk1_grf.xml,true,pelvis
//! s01_walk2,s01,models/s01.osim,s01/walk2.trc,s01/walk2_grf.mot,,true,
//! ```
//!
//! TOML: an optional `[defaults]` table with any of the columns except `trial`, applied to
//! every trial, and one `[[trial]]` table per trial (`trial = "name"` plus any columns;
//! `start`/`end` numbers, `cycle` a boolean).
//!
//! Paths are relative to the manifest's folder unless absolute. Trial names are folder names
//! of the study's output (`DIR/<trial>/`): letters, digits, `.`, `_` and `-`, not starting
//! with `.`, unique. Every error names the manifest, the line and column and what was
//! expected.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::trial::{TrialSpec, line_column};
use crate::error::{Error, Result};
use crate::rea::OptimizeMode;

/// The manifest's columns (the names are a contract, issue 17; `scale_setup` is
/// `rea run --scale-setup`, issue 20).
pub const COLUMNS: [&str; 15] = [
    "trial",
    "subject",
    "model",
    "marker_set",
    "markers",
    "c3d",
    "grf",
    "external_loads",
    "ik_tasks",
    "start",
    "end",
    "cycle",
    "optimize",
    "config",
    "scale_setup",
];

/// One trial of a study.
#[derive(Clone, Debug, PartialEq)]
pub struct StudyTrial {
    /// The trial's name: its folder `DIR/<trial>/`.
    pub trial: String,
    /// The subject (free text, may be empty).
    pub subject: String,
    /// Files and options, paths resolved against the manifest's folder.
    pub spec: TrialSpec,
    /// Where the trial is defined: the manifest and its line (1-based).
    pub source: String,
}

/// Reads a manifest: `.toml` as TOML, anything else as CSV.
pub fn read(path: &Path) -> Result<Vec<StudyTrial>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let is_toml = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("toml"));
    if is_toml {
        from_toml(&text, path)
    } else {
        from_csv(&text, path)
    }
}

/// A field of a CSV row with the column (1-based) where it starts.
struct Field {
    text: String,
    column: usize,
}

/// Splits one CSV record starting at line `line` of `lines`; returns the fields and the
/// number of lines used (a quoted field may hold line breaks).
fn csv_record(lines: &[&str], start: usize, path: &Path) -> Result<(Vec<Field>, usize)> {
    let mut fields = Vec::new();
    let mut used = 1;
    let mut line = lines[start];
    let mut chars: Vec<char> = line.chars().collect();
    let mut i = 0;
    loop {
        let column = i + 1;
        let mut text = String::new();
        if chars.get(i) == Some(&'"') {
            i += 1;
            loop {
                match chars.get(i) {
                    Some('"') if chars.get(i + 1) == Some(&'"') => {
                        text.push('"');
                        i += 2;
                    }
                    Some('"') => {
                        i += 1;
                        break;
                    }
                    Some(c) => {
                        text.push(*c);
                        i += 1;
                    }
                    None => {
                        if start + used >= lines.len() {
                            return Err(Error::parse(
                                path,
                                start + 1,
                                column,
                                "a quoted field is not closed (expected a closing '\"')",
                            ));
                        }
                        text.push('\n');
                        line = lines[start + used];
                        used += 1;
                        chars = line.chars().collect();
                        i = 0;
                    }
                }
            }
            match chars.get(i) {
                None | Some(',') => {}
                Some(c) => {
                    return Err(Error::parse(
                        path,
                        start + used,
                        i + 1,
                        format!("'{c}' after a quoted field (expected ',' or the end of the line)"),
                    ));
                }
            }
        } else {
            while let Some(c) = chars.get(i) {
                if *c == ',' {
                    break;
                }
                text.push(*c);
                i += 1;
            }
        }
        fields.push(Field {
            text: text.trim().to_string(),
            column,
        });
        if chars.get(i) == Some(&',') {
            i += 1;
        } else {
            return Ok((fields, used));
        }
    }
}

fn check_trial_name(name: &str, path: &Path, line: usize, column: usize) -> Result<()> {
    let ok = !name.is_empty()
        && !name.starts_with('.')
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-'));
    if ok {
        Ok(())
    } else {
        Err(Error::parse(
            path,
            line,
            column,
            format!(
                "trial name '{name}': expected a folder name of letters, digits, '.', '_' and '-', not starting with '.'"
            ),
        ))
    }
}

fn resolve(dir: &Path, value: &str) -> PathBuf {
    let p = PathBuf::from(value);
    if p.is_absolute() { p } else { dir.join(p) }
}

fn parse_optimize(v: &str) -> Option<OptimizeMode> {
    match v.to_ascii_lowercase().as_str() {
        "full" => Some(OptimizeMode::Full),
        "pelvis" => Some(OptimizeMode::Pelvis),
        "none" => Some(OptimizeMode::None),
        _ => None,
    }
}

fn parse_bool(v: &str) -> Option<bool> {
    match v.to_ascii_lowercase().as_str() {
        "true" | "yes" | "1" => Some(true),
        "false" | "no" | "0" => Some(false),
        _ => None,
    }
}

/// Sets `column` of `t` from the text `value` (non-empty); `Err(expected)` when it does not
/// parse.
fn set_column(
    t: &mut StudyTrial,
    column: &str,
    value: &str,
    dir: &Path,
) -> std::result::Result<(), &'static str> {
    let s = &mut t.spec;
    let path = || Some(resolve(dir, value));
    match column {
        "trial" => t.trial = value.to_string(),
        "subject" => t.subject = value.to_string(),
        "model" => s.model = path(),
        "marker_set" => s.marker_set = path(),
        "markers" => s.files.markers = path(),
        "c3d" => s.files.c3d = path(),
        "grf" => s.files.grf = path(),
        "external_loads" => s.files.external_loads = path(),
        "ik_tasks" => s.ik_tasks = path(),
        "config" => s.config = path(),
        "scale_setup" => s.scale_setup = path(),
        "start" | "end" => {
            let x: f64 = value
                .parse()
                .ok()
                .filter(|x: &f64| x.is_finite())
                .ok_or("a time in seconds (a finite number)")?;
            if column == "start" {
                s.start = Some(x);
            } else {
                s.end = Some(x);
            }
        }
        "cycle" => s.cycle = parse_bool(value).ok_or("true or false (also yes/no, 1/0)")?,
        "optimize" => s.optimize = Some(parse_optimize(value).ok_or("full, pelvis or none")?),
        _ => return Err("a known column"),
    }
    Ok(())
}

fn check_unique(trials: &[StudyTrial], path: &Path, line: usize, column: usize) -> Result<()> {
    let Some((last, rest)) = trials.split_last() else {
        return Ok(());
    };
    if let Some(first) = rest.iter().find(|t| t.trial == last.trial) {
        return Err(Error::parse(
            path,
            line,
            column,
            format!(
                "trial '{}' is already defined at {} (trial names must be unique: each is a folder of the output)",
                last.trial, first.source
            ),
        ));
    }
    Ok(())
}

fn manifest_dir(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// Parses a CSV manifest (module doc); `path` names it in errors and is the base of
/// relative paths.
pub fn from_csv(text: &str, path: &Path) -> Result<Vec<StudyTrial>> {
    let dir = manifest_dir(path);
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let lines: Vec<&str> = text.lines().collect();
    let skip = |l: &str| l.trim().is_empty() || l.trim_start().starts_with('#');
    let mut k = 0;
    while k < lines.len() && skip(lines[k]) {
        k += 1;
    }
    if k == lines.len() {
        return Err(Error::parse(
            path,
            0,
            0,
            format!(
                "no header (expected a first line naming the columns, of: {})",
                COLUMNS.join(", ")
            ),
        ));
    }
    let header_line = k + 1;
    let (header, used) = csv_record(&lines, k, path)?;
    k += used;
    let columns = csv_columns(&header, header_line, path)?;
    let mut trials = Vec::new();
    while k < lines.len() {
        if skip(lines[k]) {
            k += 1;
            continue;
        }
        let line = k + 1;
        let (fields, used) = csv_record(&lines, k, path)?;
        k += used;
        if fields.len() != columns.len() {
            return Err(Error::parse(
                path,
                line,
                fields.last().map_or(1, |f| f.column),
                format!(
                    "{} fields (expected {}, one per column of the header: {})",
                    fields.len(),
                    columns.len(),
                    columns.join(", ")
                ),
            ));
        }
        let (t, trial_column) = csv_trial(&columns, &fields, (path, line), &dir)?;
        check_trial_name(&t.trial, path, line, trial_column)?;
        trials.push(t);
        check_unique(&trials, path, line, trial_column)?;
    }
    if trials.is_empty() {
        return Err(Error::parse(
            path,
            header_line,
            0,
            "no trials (expected one row per trial after the header)",
        ));
    }
    Ok(trials)
}

/// The column names of the CSV header `header` (on line `header_line`): each one of
/// [`COLUMNS`], none twice, `trial` among them.
fn csv_columns(header: &[Field], header_line: usize, path: &Path) -> Result<Vec<String>> {
    let mut columns = Vec::new();
    for f in header {
        if !COLUMNS.contains(&f.text.as_str()) {
            return Err(Error::parse(
                path,
                header_line,
                f.column,
                format!(
                    "unknown column '{}' (expected one of: {})",
                    f.text,
                    COLUMNS.join(", ")
                ),
            ));
        }
        if columns.contains(&f.text) {
            return Err(Error::parse(
                path,
                header_line,
                f.column,
                format!("column '{}' appears twice", f.text),
            ));
        }
        columns.push(f.text.clone());
    }
    if !columns.iter().any(|c| c == "trial") {
        return Err(Error::parse(
            path,
            header_line,
            1,
            "no 'trial' column (expected the trial names: the output folders)",
        ));
    }
    Ok(columns)
}

/// The trial of one CSV row (`fields` under `columns`, at `line` of `path`; relative paths
/// from `dir`) and the column of its `trial` field (for messages).
fn csv_trial(
    columns: &[String],
    fields: &[Field],
    (path, line): (&Path, usize),
    dir: &Path,
) -> Result<(StudyTrial, usize)> {
    let mut t = StudyTrial {
        trial: String::new(),
        subject: String::new(),
        spec: TrialSpec::default(),
        source: format!("{}:{line}", path.display()),
    };
    let mut trial_column = 1;
    for (c, f) in columns.iter().zip(fields) {
        if c == "trial" {
            trial_column = f.column;
        }
        if f.text.is_empty() {
            continue;
        }
        set_column(&mut t, c, &f.text, dir).map_err(|expected| {
            Error::parse(
                path,
                line,
                f.column,
                format!("column '{c}': '{}' (expected {expected})", f.text),
            )
        })?;
    }
    Ok((t, trial_column))
}

/// A TOML value of a manifest column.
#[derive(Deserialize)]
#[serde(untagged)]
enum TomlValue {
    Bool(bool),
    Number(f64),
    Text(String),
}

/// A TOML table of columns (a `[[trial]]` or `[defaults]`).
type TomlRow = std::collections::BTreeMap<toml::Spanned<String>, toml::Spanned<TomlValue>>;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TomlManifest {
    #[serde(default)]
    defaults: Option<TomlRow>,
    #[serde(default)]
    trial: Vec<toml::Spanned<TomlRow>>,
}

/// The text of a TOML manifest, its path (for errors) and its folder (relative paths).
struct TomlSource<'a> {
    text: &'a str,
    path: &'a Path,
    dir: PathBuf,
}

impl TomlSource<'_> {
    /// Line and column (1-based) of a byte offset in the text.
    fn at(&self, offset: usize) -> (usize, usize) {
        line_column(self.text, offset)
    }

    /// Sets the columns of `row` (a `[[trial]]`, or `[defaults]` when `defaults`) on `t`;
    /// empty values leave a column unset.
    ///
    /// # Errors
    /// [`Error::Parse`] at the key or value for an unknown column, a value of the wrong TOML
    /// type or one the column does not accept.
    fn apply(&self, t: &mut StudyTrial, row: &TomlRow, defaults: bool) -> Result<()> {
        let path = self.path;
        for (k, v) in row {
            let (line, column) = self.at(k.span().start);
            let key = k.get_ref().as_str();
            if !COLUMNS.contains(&key) || (defaults && key == "trial") {
                return Err(Error::parse(
                    path,
                    line,
                    column,
                    format!(
                        "unknown column '{key}' (expected one of: {})",
                        COLUMNS[usize::from(defaults)..].join(", ")
                    ),
                ));
            }
            let text_value = self.column_text(key, v)?;
            if text_value.is_empty() {
                continue;
            }
            set_column(t, key, &text_value, &self.dir).map_err(|expected| {
                let (line, column) = self.at(v.span().start);
                Error::parse(
                    path,
                    line,
                    column,
                    format!("column '{key}': '{text_value}' (expected {expected})"),
                )
            })?;
        }
        Ok(())
    }

    /// The value of column `key` as the text a CSV manifest would hold: `cycle` a boolean,
    /// `start`/`end` numbers, every other column a string.
    ///
    /// # Errors
    /// [`Error::Parse`] at the value when its TOML type is not the column's.
    fn column_text(&self, key: &str, v: &toml::Spanned<TomlValue>) -> Result<String> {
        Ok(match v.get_ref() {
            TomlValue::Bool(b) if key == "cycle" => b.to_string(),
            TomlValue::Number(x) if key == "start" || key == "end" => x.to_string(),
            TomlValue::Text(s) if !matches!(key, "start" | "end" | "cycle") => s.clone(),
            _ => {
                let expected = match key {
                    "cycle" => "a boolean",
                    "start" | "end" => "a number of seconds",
                    _ => "a string",
                };
                let (line, column) = self.at(v.span().start);
                return Err(Error::parse(
                    self.path,
                    line,
                    column,
                    format!("column '{key}': expected {expected}"),
                ));
            }
        })
    }
}

/// Parses a TOML manifest (module doc).
pub fn from_toml(text: &str, path: &Path) -> Result<Vec<StudyTrial>> {
    let dir = manifest_dir(path);
    let m: TomlManifest =
        toml::from_str(text).map_err(|e| super::trial::toml_error(path, text, &e))?;
    let at = |offset: usize| line_column(text, offset);
    let source = TomlSource { text, path, dir };
    let apply = |t: &mut StudyTrial, row: &TomlRow, defaults: bool| source.apply(t, row, defaults);
    let mut trials = Vec::new();
    for row in &m.trial {
        let (line, column) = at(row.span().start);
        let mut t = StudyTrial {
            trial: String::new(),
            subject: String::new(),
            spec: TrialSpec::default(),
            source: format!("{}:{line}", path.display()),
        };
        if let Some(d) = &m.defaults {
            apply(&mut t, d, true)?;
        }
        apply(&mut t, row.get_ref(), false)?;
        let (line, column) = row
            .get_ref()
            .keys()
            .find(|k| k.get_ref() == "trial")
            .map_or((line, column), |k| at(k.span().start));
        check_trial_name(&t.trial, path, line, column)?;
        trials.push(t);
        check_unique(&trials, path, line, column)?;
    }
    if trials.is_empty() {
        return Err(Error::parse(
            path,
            0,
            0,
            "no trials (expected one [[trial]] table per trial, each with trial = \"name\")",
        ));
    }
    Ok(trials)
}
