//! OpenSim Storage files (`.sto`, `.mot`): a header, then a table of numbers with a `time`
//! column first.
//!
//! Layout read (OpenSim 3 `Storage` and OpenSim 4 `STOFileAdapter` both):
//!
//! ```text
//! Coordinates            <- table name (optional: OpenSim 4 files start with key=value)
//! version=1              <- key=value header lines; inDegrees is used, nRows and nColumns
//! nRows=73                  ignored (absent, or wrong: OpenSim 4.6 reads such files too),
//! nColumns=24               the others kept as metadata
//! inDegrees=yes
//! Units are S.I. ...     <- free text lines are ignored
//! endheader              <- any case (`EndHeader`; OpenSim 4.6 wants lower case)
//!                        <- blank lines anywhere after the header are skipped
//! time  pelvis_tilt ...  <- column labels, tab- or whitespace-separated, padded with spaces
//! 0.4   4.847 ...        <- one row per time, strictly increasing time
//! ```
//!
//! Old-style headers (OpenSim 1/2 and SIMM exports, read by OpenSim 4.6's `Storage` with
//! "Old version storage/motion file encountered") have `name <data source>` as the first line
//! (the table name is the source), and `datacolumns N`, `datarows N`, `range t0 t1`, all
//! ignored like nRows. Trailing tabs on the label line and the rows, and a missing final
//! newline, are accepted (`grf_run.mot` of the BMClab trial has all of these).
//!
//! Values are returned as written: a table with `in_degrees == true` holds its rotational
//! columns in degrees. Which columns are rotational is known only to the model, so
//! conversion is the caller's job ([`to_radians_columns`], [`to_degrees_columns`]).

use std::collections::HashMap;
use std::path::Path;

use super::text::{format_number, numbered_lines, parse_number, snippet, split_fields};
use crate::error::{Error, Result};

/// A Storage table: named columns sampled at increasing times.
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    /// Table name (the first header line; empty when the file starts with `key=value`).
    pub name: String,
    /// Column labels without `time` (`n_cols`).
    pub labels: Vec<String>,
    /// Time of each row, seconds (`n_rows`), finite and strictly increasing.
    pub time: Vec<f64>,
    /// Values, row-major `n_rows x n_cols`, in the file's units (degrees for rotational
    /// columns when `in_degrees`).
    pub data: Vec<f64>,
    /// The header's `inDegrees` flag: rotational columns are in degrees (`false` if absent).
    pub in_degrees: bool,
    /// Other `key=value` header lines in file order. `version`, `nRows`, `nColumns` and
    /// `inDegrees` are not kept: the writer derives them.
    pub metadata: Vec<(String, String)>,
}

impl Table {
    /// Builds and validates a table (see [`Table::validate`]); metadata empty.
    pub fn new(
        name: impl Into<String>,
        labels: Vec<String>,
        time: Vec<f64>,
        data: Vec<f64>,
        in_degrees: bool,
    ) -> Result<Self> {
        let t = Table {
            name: name.into(),
            labels,
            time,
            data,
            in_degrees,
            metadata: Vec::new(),
        };
        t.validate()?;
        Ok(t)
    }

    /// Number of rows (time samples).
    pub fn n_rows(&self) -> usize {
        self.time.len()
    }

    /// Number of data columns (`time` not counted).
    pub fn n_cols(&self) -> usize {
        self.labels.len()
    }

    /// Index of the column called `name` (`time` not counted).
    pub fn column_index(&self, name: &str) -> Result<usize> {
        self.labels
            .iter()
            .position(|l| l == name)
            .ok_or_else(|| Error::unknown("column", name, self.labels.iter().map(String::as_str)))
    }

    /// A copy of the column called `name` (`n_rows` values).
    pub fn column(&self, name: &str) -> Result<Vec<f64>> {
        let j = self.column_index(name)?;
        Ok(self.column_at(j))
    }

    /// A copy of column `j` (`n_rows` values; empty when `j` is out of range).
    pub fn column_at(&self, j: usize) -> Vec<f64> {
        let n = self.n_cols();
        if j >= n {
            return Vec::new();
        }
        self.data.iter().skip(j).step_by(n).copied().collect()
    }

    /// Row `i` (`n_cols` values), `None` when out of range.
    pub fn row(&self, i: usize) -> Option<&[f64]> {
        let n = self.n_cols();
        self.data
            .get(i.checked_mul(n)?..i.checked_add(1)?.checked_mul(n)?)
    }

    /// The value at row `i`, column `j`.
    pub fn get(&self, i: usize, j: usize) -> Option<f64> {
        self.row(i)?.get(j).copied()
    }

    /// Checks the invariants the writer relies on: `data` is `n_rows x n_cols`; labels are
    /// unique, non-empty, not `time` and free of tabs and line breaks; time is finite and
    /// strictly increasing; name and metadata fit on one header line each.
    pub fn validate(&self) -> Result<()> {
        let expected = self.n_rows().checked_mul(self.n_cols());
        if expected != Some(self.data.len()) {
            return Err(Error::shape(
                "table data",
                format!("{} rows x {} columns", self.n_rows(), self.n_cols()),
                format!("{} values", self.data.len()),
            ));
        }
        let mut seen = HashMap::new();
        for (j, l) in self.labels.iter().enumerate() {
            if l.is_empty() || l.contains(['\t', '\n']) || l.trim() != l {
                return Err(Error::invalid(
                    format!("column label {}", j + 1),
                    "a non-empty label without tabs, newlines or surrounding spaces",
                    format!("{l:?}"),
                ));
            }
            if l.eq_ignore_ascii_case("time") {
                return Err(Error::invalid(
                    format!("column label {}", j + 1),
                    "a label other than 'time' (time is stored separately)",
                    l,
                ));
            }
            if seen.insert(l.as_str(), j).is_some() {
                return Err(Error::DuplicateName {
                    kind: "column",
                    name: l.clone(),
                });
            }
        }
        check_time(&self.time)?;
        if self.name.contains(['\n', '=']) || self.name.trim().eq_ignore_ascii_case("endheader") {
            return Err(Error::invalid(
                "table name",
                "one line without '=', not 'endheader'",
                format!("{:?}", self.name),
            ));
        }
        for (k, v) in &self.metadata {
            let reserved = ["version", "nrows", "ncolumns", "indegrees"]
                .contains(&k.trim().to_ascii_lowercase().as_str());
            if k.trim().is_empty() || k.contains(['=', '\n']) || v.contains('\n') || reserved {
                return Err(Error::invalid(
                    "table metadata",
                    "a key other than version/nRows/nColumns/inDegrees, without '=' or \
                     newlines, and a one-line value",
                    format!("{k:?}={v:?}"),
                ));
            }
        }
        Ok(())
    }

    /// Reads a `.sto`/`.mot` file. See [`Table::from_str`] for what is checked.
    pub fn read(path: &Path) -> Result<Self> {
        super::read_parsed(path, Self::from_str)
    }

    /// Parses Storage text; `path` is used in error messages only.
    ///
    /// Errors ([`Error::Parse`] with 1-based line and, for a field, its 1-based field index
    /// as column): no `endheader`; no label line or no data rows; first label not `time`;
    /// empty or duplicate labels; a row with the wrong number of fields; a field that is not
    /// a number; non-finite or non-increasing time; a second header.
    pub fn from_str(text: &str, path: &Path) -> Result<Self> {
        let mut lines = numbered_lines(text);
        let header = StorageHeader::parse(&mut lines, path)?;
        let (label_line, labels) = column_labels(&mut lines, header.last_line, path)?;
        let (time, data) = data_rows(lines, &labels, label_line, path)?;
        Ok(Table {
            name: header.name,
            labels,
            time,
            data,
            in_degrees: header.in_degrees,
            metadata: header.metadata,
        })
    }

    /// The table as Storage text that OpenSim 3 and 4 read: name line (`table` when the
    /// name is empty), `version=1`, `nRows`, `nColumns` (time included), `inDegrees` from
    /// [`Table::in_degrees`] (no conversion is done), the metadata, `endheader`, then
    /// tab-separated labels and rows. Numbers use the shortest digits that parse back to the
    /// same `f64`.
    pub fn to_sto_string(&self) -> Result<String> {
        self.validate()?;
        let mut s = String::new();
        let name = if self.name.trim().is_empty() {
            "table"
        } else {
            self.name.trim()
        };
        s.push_str(name);
        s.push('\n');
        s.push_str("version=1\n");
        s.push_str(&format!("nRows={}\n", self.n_rows()));
        s.push_str(&format!("nColumns={}\n", self.n_cols() + 1));
        s.push_str(if self.in_degrees {
            "inDegrees=yes\n"
        } else {
            "inDegrees=no\n"
        });
        for (k, v) in &self.metadata {
            s.push_str(&format!("{k}={v}\n"));
        }
        s.push_str("endheader\ntime");
        for l in &self.labels {
            s.push('\t');
            s.push_str(l);
        }
        s.push('\n');
        for (i, t) in self.time.iter().enumerate() {
            s.push_str(&format_number(*t));
            for v in self.row(i).unwrap_or(&[]) {
                s.push('\t');
                s.push_str(&format_number(*v));
            }
            s.push('\n');
        }
        Ok(s)
    }

    /// Writes the table (see [`Table::to_sto_string`]) atomically to `path`.
    pub fn write(&self, path: &Path) -> Result<()> {
        super::write_atomic(path, self.to_sto_string()?.as_bytes())
    }
}

/// Time must be finite and strictly increasing.
fn check_time(time: &[f64]) -> Result<()> {
    for (i, t) in time.iter().enumerate() {
        if !t.is_finite() {
            return Err(Error::invalid(format!("time[{i}]"), "a finite number", t));
        }
        if i > 0 && time.get(i - 1).is_some_and(|p| t <= p) {
            return Err(Error::invalid(
                format!("time[{i}]"),
                "a time greater than the previous one",
                t,
            ));
        }
    }
    Ok(())
}

/// Converts the columns flagged in `which` (`n_cols` flags) from radians to degrees and sets
/// `in_degrees`. Errors if the table is already in degrees or `which` has the wrong length.
pub fn to_degrees_columns(table: &mut Table, which: &[bool]) -> Result<()> {
    convert_columns(table, which, true)
}

/// Converts the columns flagged in `which` (`n_cols` flags) from degrees to radians and
/// clears `in_degrees`. Errors if the table is not in degrees or `which` has the wrong length.
pub fn to_radians_columns(table: &mut Table, which: &[bool]) -> Result<()> {
    convert_columns(table, which, false)
}

fn convert_columns(table: &mut Table, which: &[bool], to_degrees: bool) -> Result<()> {
    if which.len() != table.n_cols() {
        return Err(Error::shape(
            "rotational column flags",
            table.n_cols(),
            which.len(),
        ));
    }
    if table.in_degrees == to_degrees {
        let state = if to_degrees { "degrees" } else { "radians" };
        return Err(Error::invalid(
            "table.in_degrees",
            format!("a table not yet in {state}"),
            table.in_degrees,
        ));
    }
    let n = table.n_cols();
    if n > 0 {
        for row in table.data.chunks_mut(n) {
            for (v, &rot) in row.iter_mut().zip(which) {
                if rot {
                    *v = if to_degrees {
                        v.to_degrees()
                    } else {
                        v.to_radians()
                    };
                }
            }
        }
    }
    table.in_degrees = to_degrees;
    Ok(())
}

/// The header of a Storage file, up to and including `endheader`.
struct StorageHeader {
    /// The table's name (line 1, or an old-style `name` line).
    name: String,
    in_degrees: bool,
    /// Other `key=value` lines, in file order.
    metadata: Vec<(String, String)>,
    /// The `endheader` line.
    last_line: usize,
}

impl StorageHeader {
    /// Reads lines up to `endheader`: `key=value` lines (`inDegrees`, `nRows`, `nColumns`,
    /// `version`, metadata) and old-style ones. Errors: no `endheader`, an `inDegrees`
    /// that is not yes or no.
    fn parse<'a>(lines: &mut impl Iterator<Item = (usize, &'a str)>, path: &Path) -> Result<Self> {
        let mut name = String::new();
        let mut in_degrees = false;
        let mut metadata = Vec::new();
        let mut last_line = 0;
        let mut ended = false;
        for (ln, raw) in lines.by_ref() {
            last_line = ln;
            let line = raw.trim();
            if line.eq_ignore_ascii_case("endheader") {
                ended = true;
                break;
            }
            let Some((key, value)) = line.split_once('=') else {
                // Old-style (OpenSim 1/2, SIMM) headers: `name <data source>`, `datacolumns
                // N`, `datarows N`, `range t0 t1`, whitespace-separated.
                // The counts are not used (see nRows below).
                let (word, rest) =
                    line.split_at(line.find(char::is_whitespace).unwrap_or(line.len()));
                if word.eq_ignore_ascii_case("name") && !rest.trim().is_empty() && name.is_empty() {
                    name = rest.trim().to_string();
                } else if ln == 1 {
                    name = line.to_string();
                } // else free text (OpenSim's explanations of units), datarows, range, ...
                continue;
            };
            let (key, value) = (key.trim(), value.trim());
            match key.to_ascii_lowercase().as_str() {
                // nRows and nColumns are not checked: OpenSim 4.6 reads the rows and labels
                // that are there whatever they say (Storage and TimeSeriesTable both), and
                // the writer derives them.
                "nrows" | "ncolumns" => {}
                "indegrees" => {
                    in_degrees = match value.to_ascii_lowercase().as_str() {
                        "yes" | "true" => true,
                        "no" | "false" => false,
                        _ => {
                            return Err(Error::parse(
                                path,
                                ln,
                                0,
                                format!("inDegrees: expected yes or no, got '{}'", snippet(value)),
                            ));
                        }
                    }
                }
                "version" => {}
                "" => {}
                _ => metadata.push((key.to_string(), value.to_string())),
            }
        }
        if !ended {
            return Err(Error::parse(
                path,
                last_line,
                0,
                "no 'endheader' line: file truncated or not an OpenSim Storage file",
            ));
        }

        Ok(StorageHeader {
            name,
            in_degrees,
            metadata,
            last_line,
        })
    }
}

/// The column labels: the first non-blank line after the header (`last_line`), `time`
/// first (not returned), then unique non-empty labels. Returns its line and the labels.
fn column_labels<'a>(
    lines: &mut impl Iterator<Item = (usize, &'a str)>,
    last_line: usize,
    path: &Path,
) -> Result<(usize, Vec<String>)> {
    let Some((label_line, raw)) = lines.by_ref().find(|(_, l)| !l.trim().is_empty()) else {
        return Err(Error::parse(
            path,
            last_line,
            0,
            "no column labels after 'endheader': file truncated",
        ));
    };
    let mut fields = split_fields(raw.trim());
    // Trailing tabs (empty fields after the last label) are not labels.
    while fields.last().is_some_and(|f| f.is_empty()) {
        fields.pop();
    }
    if !fields
        .first()
        .is_some_and(|f| f.eq_ignore_ascii_case("time"))
    {
        return Err(Error::parse(
            path,
            label_line,
            1,
            format!(
                "expected the first column label to be 'time', got '{}'",
                snippet(fields.first().copied().unwrap_or(""))
            ),
        ));
    }
    let mut labels: Vec<String> = Vec::with_capacity(fields.len().saturating_sub(1));
    let mut seen: HashMap<&str, usize> = HashMap::new();
    for (k, f) in fields.iter().enumerate().skip(1) {
        if f.is_empty() {
            return Err(Error::parse(
                path,
                label_line,
                k + 1,
                format!("field {}: empty column label", k + 1),
            ));
        }
        if f.eq_ignore_ascii_case("time") {
            return Err(Error::parse(
                path,
                label_line,
                k + 1,
                format!("field {}: a second 'time' column", k + 1),
            ));
        }
        if let Some(first) = seen.insert(f, k) {
            return Err(Error::parse(
                path,
                label_line,
                k + 1,
                format!(
                    "duplicate column label '{}' (fields {} and {})",
                    snippet(f),
                    first + 1,
                    k + 1
                ),
            ));
        }
        labels.push(f.to_string());
    }
    Ok((label_line, labels))
}

/// The data rows after the labels (line `label_line`): time and one value per label each,
/// time finite and increasing. Returns the times and the row-major values.
fn data_rows<'a>(
    lines: impl Iterator<Item = (usize, &'a str)>,
    labels: &[String],
    label_line: usize,
    path: &Path,
) -> Result<(Vec<f64>, Vec<f64>)> {
    let mut time: Vec<f64> = Vec::new();
    let mut data: Vec<f64> = Vec::new();
    for (ln, raw) in lines {
        let line = raw.trim();
        if line.is_empty() {
            continue;
        }
        data_row(ln, line, labels, &mut time, &mut data, path)?;
    }
    if time.is_empty() {
        return Err(Error::parse(
            path,
            label_line,
            0,
            "no data rows after the column labels: file truncated or empty table",
        ));
    }
    Ok((time, data))
}

/// One data row (line `ln`, trimmed): time, greater than the previous row's, then one
/// number per label, appended to `time` and `data`.
fn data_row(
    ln: usize,
    line: &str,
    labels: &[String],
    time: &mut Vec<f64>,
    data: &mut Vec<f64>,
    path: &Path,
) -> Result<()> {
    let fields = row_fields(ln, line, labels.len(), path)?;
    for (k, f) in fields.iter().enumerate() {
        let Some(v) = parse_number(f) else {
            let label = if k == 0 {
                "time"
            } else {
                labels.get(k - 1).map_or("", String::as_str)
            };
            return Err(Error::parse(
                path,
                ln,
                k + 1,
                format!(
                    "field {} (column '{}'): expected a number, got '{}'",
                    k + 1,
                    snippet(label),
                    snippet(f)
                ),
            ));
        };
        if k == 0 {
            check_row_time(v, time.last().copied(), ln, path)?;
            time.push(v);
        } else {
            data.push(v);
        }
    }
    Ok(())
}

/// The fields of data row `ln`: time and `n_cols` values (trailing empty fields dropped).
///
/// # Errors
/// [`Error::Parse`] for a second `endheader` or another number of fields.
fn row_fields<'l>(ln: usize, line: &'l str, n_cols: usize, path: &Path) -> Result<Vec<&'l str>> {
    let mut fields = split_fields(line);
    // Trailing tabs after the last column are not values.
    while fields.len() > n_cols + 1 && fields.last().is_some_and(|f| f.is_empty()) {
        fields.pop();
    }
    if fields
        .first()
        .is_some_and(|f| f.eq_ignore_ascii_case("endheader"))
    {
        return Err(Error::parse(
            path,
            ln,
            1,
            "a second 'endheader': the file holds two headers (as some OpenSim RRA \
             states files do) and it is unclear which table is meant",
        ));
    }
    if fields.len() != n_cols + 1 {
        return Err(Error::parse(
            path,
            ln,
            0,
            format!(
                "expected {} fields (time and {n_cols} columns), got {}",
                n_cols + 1,
                fields.len()
            ),
        ));
    }
    Ok(fields)
}

/// The time `v` of row `ln` is finite and greater than the previous row's (`prev`).
fn check_row_time(v: f64, prev: Option<f64>, ln: usize, path: &Path) -> Result<()> {
    if !v.is_finite() {
        return Err(Error::parse(
            path,
            ln,
            1,
            format!("time must be finite, got {v}"),
        ));
    }
    if let Some(prev) = prev
        && v <= prev
    {
        return Err(Error::parse(
            path,
            ln,
            1,
            format!(
                "time {v} is not greater than the previous row's time {prev}: time must increase"
            ),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests;
