//! TRC marker files (Motion Analysis layout, as read and written by OpenSim).
//!
//! ```text
//! PathFileType  4  (X/Y/Z)  subject01_walk1.trc
//! DataRate  CameraRate  NumFrames  NumMarkers  Units  OrigDataRate  OrigDataStartFrame  OrigNumFrames
//! 60.00     60.00       151        41          mm     60.00         1                   151
//! Frame#  Time  R.ASIS        L.ASIS ...
//!               X1  Y1  Z1    X2  Y2  Z2 ...
//!                                            <- optional blank line
//! 1       0.000 617.2 1055.3 170.8 ...
//! ```
//!
//! Lines 4, 5 and the data rows are tab-separated: a missing marker is three empty fields
//! (or `NaN`), and a row may stop early when its last markers are missing. Positions are
//! converted to metres (`mm`, `cm` and `m` are accepted); the writer converts back.
//!
//! Header variants of other labs' exporters are read as OpenSim's `TRCFileAdapter` reads
//! them (it tokenises line 1 on spaces and tabs, and drops the empty fields of lines 2-5):
//! spaces or tabs on lines 1-3 (`PathFileType  4`), repeated and trailing tabs, values
//! padded with spaces, missing `CameraRate`/`OrigData*` fields (OpenSim 4 requires all
//! eight; their defaults here: `DataRate`, 1 and `NumFrames`), names padded with any
//! number of tabs, blank lines before the `X1 Y1 Z1` line or before the data, CRLF, a
//! byte-order mark, no final newline, any first frame number, rows with fewer fields than
//! the labels (trailing markers missing) or with trailing empty fields. Still refused,
//! with line and column: a missing `X1 Y1 Z1` line, `NumMarkers` or `NumFrames`
//! disagreeing with the file (OpenSim ignores `NumFrames`; here a mismatch is taken for a
//! truncated or edited file), more values than names on line 3, non-empty fields beyond
//! the last marker.

use std::collections::HashMap;
use std::path::Path;

use super::text::{numbered_lines, parse_number, snippet, split_fields};
use crate::error::{Error, Result};

/// A length unit a TRC file may use.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LengthUnit {
    /// `m`
    Metre,
    /// `cm`
    Centimetre,
    /// `mm`
    Millimetre,
}

impl LengthUnit {
    /// The unit for a TRC `Units` value (`m`, `cm`, `mm`, any case).
    pub fn parse(s: &str) -> Option<Self> {
        match s.trim().to_ascii_lowercase().as_str() {
            "m" => Some(Self::Metre),
            "cm" => Some(Self::Centimetre),
            "mm" => Some(Self::Millimetre),
            _ => None,
        }
    }

    /// How many of this unit make a metre (1, 100, 1000).
    pub fn per_metre(self) -> f64 {
        match self {
            Self::Metre => 1.0,
            Self::Centimetre => 100.0,
            Self::Millimetre => 1000.0,
        }
    }

    /// The TRC spelling (`m`, `cm`, `mm`).
    pub fn symbol(self) -> &'static str {
        match self {
            Self::Metre => "m",
            Self::Centimetre => "cm",
            Self::Millimetre => "mm",
        }
    }
}

/// Marker trajectories of one trial.
#[derive(Debug, Clone, PartialEq)]
pub struct Markers {
    /// Marker names, unique (`n_markers`).
    pub names: Vec<String>,
    /// `DataRate`, Hz.
    pub rate: f64,
    /// `CameraRate`, Hz.
    pub camera_rate: f64,
    /// Time of each frame, s (`n_frames`), strictly increasing.
    pub time: Vec<f64>,
    /// The file's `Frame#` of each frame (`n_frames`).
    pub frame_numbers: Vec<i64>,
    /// Positions, `n_frames x n_markers x 3`, metres, in the file's (lab) axes; a missing
    /// marker is NaN in all three coordinates.
    pub positions: Vec<f64>,
    /// The file's `Units` as written (`mm`, `m`, `cm`); the default unit of the writer.
    pub original_units: String,
    /// `OrigDataRate`, Hz.
    pub orig_data_rate: f64,
    /// `OrigDataStartFrame`.
    pub orig_data_start_frame: i64,
    /// `OrigNumFrames`.
    pub orig_num_frames: i64,
    /// The file name on line 1 (may be empty).
    pub file_name: String,
}

impl Markers {
    /// Number of frames (time samples).
    pub fn n_frames(&self) -> usize {
        self.time.len()
    }

    /// Number of markers.
    pub fn n_markers(&self) -> usize {
        self.names.len()
    }

    /// Index of the marker called `name`.
    pub fn marker_index(&self, name: &str) -> Result<usize> {
        self.names
            .iter()
            .position(|n| n == name)
            .ok_or_else(|| Error::unknown("marker", name, self.names.iter().map(String::as_str)))
    }

    /// Position of `marker` at `frame`, metres (NaN when missing); `None` if out of range.
    pub fn position(&self, frame: usize, marker: usize) -> Option<[f64; 3]> {
        if marker >= self.n_markers() {
            return None;
        }
        let i = frame
            .checked_mul(self.n_markers())?
            .checked_add(marker)?
            .checked_mul(3)?;
        match self.positions.get(i..i.checked_add(3)?)? {
            [x, y, z] => Some([*x, *y, *z]),
            _ => None,
        }
    }

    /// The trajectory of the marker called `name` (`n_frames` positions, metres).
    pub fn trajectory(&self, name: &str) -> Result<Vec<[f64; 3]>> {
        let m = self.marker_index(name)?;
        Ok((0..self.n_frames())
            .filter_map(|f| self.position(f, m))
            .collect())
    }

    /// Checks the invariants the writer relies on: array sizes, unique names without tabs or
    /// line breaks, positive finite rates, finite strictly increasing time, known units.
    pub fn validate(&self) -> Result<()> {
        let nf = self.n_frames();
        if self.frame_numbers.len() != nf {
            return Err(Error::shape("frame_numbers", nf, self.frame_numbers.len()));
        }
        let expected = nf
            .checked_mul(self.n_markers())
            .and_then(|v| v.checked_mul(3));
        if expected != Some(self.positions.len()) {
            return Err(Error::shape(
                "marker positions",
                format!("{nf} frames x {} markers x 3", self.n_markers()),
                format!("{} values", self.positions.len()),
            ));
        }
        let mut seen = HashMap::new();
        for (i, n) in self.names.iter().enumerate() {
            if n.is_empty() || n.contains(['\t', '\n']) || n.trim() != n {
                return Err(Error::invalid(
                    format!("marker name {}", i + 1),
                    "a non-empty name without tabs, newlines or surrounding spaces",
                    format!("{n:?}"),
                ));
            }
            if seen.insert(n.as_str(), i).is_some() {
                return Err(Error::DuplicateName {
                    kind: "marker",
                    name: n.clone(),
                });
            }
        }
        for (what, r) in [
            ("DataRate", self.rate),
            ("CameraRate", self.camera_rate),
            ("OrigDataRate", self.orig_data_rate),
        ] {
            if !(r.is_finite() && r > 0.0) {
                return Err(Error::invalid(what, "a positive finite rate in Hz", r));
            }
        }
        for (i, t) in self.time.iter().enumerate() {
            let prev = i.checked_sub(1).and_then(|p| self.time.get(p));
            if !t.is_finite() || prev.is_some_and(|p| t <= p) {
                return Err(Error::invalid(
                    format!("time[{i}]"),
                    "finite and greater than the previous time",
                    t,
                ));
            }
        }
        if LengthUnit::parse(&self.original_units).is_none() {
            return Err(Error::invalid(
                "original_units",
                "mm, cm or m",
                &self.original_units,
            ));
        }
        if self.file_name.contains(['\t', '\n']) {
            return Err(Error::invalid(
                "file_name",
                "a name without tabs or newlines",
                format!("{:?}", self.file_name),
            ));
        }
        Ok(())
    }

    /// Reads a TRC file (see [`Markers::from_str`]).
    pub fn read(path: &Path) -> Result<Self> {
        super::read_parsed(path, Self::from_str)
    }

    /// Parses TRC text; `path` is used in error messages only.
    ///
    /// Errors ([`Error::Parse`], 1-based line and field index as column): a missing or
    /// malformed header line, missing `DataRate`/`NumFrames`/`NumMarkers`/`Units`, unknown
    /// units, marker names that are missing, misaligned or duplicated, `NumMarkers` or
    /// `NumFrames` disagreeing with the file (expected and found), a data row with too many
    /// fields, a field that is not a number, non-increasing time, no data rows.
    pub fn from_str(text: &str, path: &Path) -> Result<Self> {
        let mut lines = numbered_lines(text);
        let n_lines = text.split('\n').count();
        let mut next_line = |what: &str| next_line(&mut lines, what, n_lines, path);
        let (l1, raw1) = next_line("PathFileType line")?;
        let file_name = path_file_type_line(raw1, l1, path)?;
        let (l2, raw2) = next_line("header names line (DataRate ...)")?;
        let (l3, raw3) = next_line("header values line")?;
        let header = Header::parse((l2, raw2), (l3, raw3), path)?;
        // Line 4: Frame# Time name1 "" "" name2 ...
        let (l4, raw4) = next_line("marker names line (Frame# Time ...)")?;
        let names = marker_names(raw4, l4, path)?;
        if i64::try_from(names.len()).ok() != Some(header.num_markers) {
            return Err(Error::parse(
                path,
                l3,
                header.num_markers_col,
                format!(
                    "NumMarkers={} but line {l4} names {} markers",
                    header.num_markers,
                    names.len()
                ),
            ));
        }
        // Line 5: X1 Y1 Z1 ... (blank lines before it are skipped, as older OpenSim
        // readers do; the line itself is required, as by every OpenSim reader).
        let l5 = loop {
            let (l5, raw5) = next_line("coordinate labels line (X1 Y1 Z1 ...)")?;
            match split_fields(raw5.trim()).first() {
                None => continue,
                Some(f) if parse_number(f).is_some() => {
                    return Err(Error::parse(
                        path,
                        l5,
                        1,
                        "expected the coordinate labels line (X1 Y1 Z1 ...), got a data row",
                    ));
                }
                Some(_) => break l5,
            }
        };
        let rows = DataRows::parse(lines, &names, header.unit.per_metre(), l5, path)?;
        rows.check_complete(text, &header, l3, l5, path)?;
        Ok(Markers {
            names,
            rate: header.rate,
            camera_rate: header.camera_rate,
            time: rows.time,
            frame_numbers: rows.frame_numbers,
            positions: rows.positions,
            original_units: header.units,
            orig_data_rate: header.orig_data_rate,
            orig_data_start_frame: header.orig_data_start_frame,
            orig_num_frames: header.orig_num_frames,
            file_name,
        })
    }
}

/// The next `(line number, text)` of `lines`, or the error that the file ends before
/// `what` (on the last line `n_lines`: truncated).
fn next_line<'a>(
    lines: &mut impl Iterator<Item = (usize, &'a str)>,
    what: &str,
    n_lines: usize,
    path: &Path,
) -> Result<(usize, &'a str)> {
    lines.next().ok_or_else(|| {
        Error::parse(
            path,
            n_lines,
            0,
            format!("file ends before the {what}: truncated"),
        )
    })
}

/// The file name of line 1, `PathFileType 4 (X/Y/Z) name`: tokens separated by any mix of
/// spaces and tabs (OpenSim's reader splits it on spaces, tabs and CR); the file name is
/// the rest of the line and may hold spaces (tabs inside it become single spaces).
fn path_file_type_line(raw: &str, line: usize, path: &Path) -> Result<String> {
    let (first, rest) = split_token(raw);
    if !first.eq_ignore_ascii_case("PathFileType") {
        return Err(Error::parse(
            path,
            line,
            1,
            format!(
                "expected 'PathFileType' (a TRC file), got '{}'",
                snippet(first)
            ),
        ));
    }
    let (ty, after_ty) = split_token(rest);
    let rest = if parse_number(ty).is_some() {
        after_ty
    } else {
        rest
    };
    let (fmt, after_fmt) = split_token(rest);
    let rest = if fmt.starts_with('(') {
        after_fmt
    } else {
        rest
    };
    Ok(rest
        .split('\t')
        .map(str::trim)
        .filter(|f| !f.is_empty())
        .collect::<Vec<_>>()
        .join(" "))
}

/// The header of lines 2 and 3 (keys and values).
struct Header {
    rate: f64,
    camera_rate: f64,
    orig_data_rate: f64,
    orig_data_start_frame: i64,
    orig_num_frames: i64,
    num_frames: i64,
    /// Field (1-based) of `NumFrames` and `NumMarkers` on line 3, for errors.
    num_frames_col: usize,
    num_markers: i64,
    num_markers_col: usize,
    /// `Units` as written, and parsed.
    units: String,
    unit: LengthUnit,
}

impl Header {
    /// Lines 2 and 3 (`(line number, text)`): header keys and values. Neither holds spaces,
    /// so both are split on any run of spaces and tabs: doubled or trailing tabs and values
    /// padded with spaces (`NumFrames` written as `       123`) are read as OpenSim reads
    /// them (it drops the empty fields). Keys are found by name; only DataRate, NumFrames,
    /// NumMarkers and Units are needed (the OrigData* fields and CameraRate default as
    /// documented).
    fn parse((l2, raw2): (usize, &str), (l3, raw3): (usize, &str), path: &Path) -> Result<Self> {
        let keys: Vec<&str> = raw2.split_whitespace().collect();
        let values: Vec<&str> = raw3.split_whitespace().collect();
        if values.len() > keys.len() {
            return Err(Error::parse(
                path,
                l3,
                keys.len() + 1,
                format!(
                    "line {l3} has {} header values for the {} names on line {l2}",
                    values.len(),
                    keys.len()
                ),
            ));
        }
        let h = HeaderFields {
            keys,
            values,
            l2,
            l3,
            path,
        };
        let rate = h.rate_of("DataRate", h.required("DataRate")?)?;
        let (nf_col, nf_text) = h.required("NumFrames")?;
        let num_frames = h.int_of("NumFrames", (nf_col, nf_text))?;
        let (nm_col, nm_text) = h.required("NumMarkers")?;
        let num_markers = h.int_of("NumMarkers", (nm_col, nm_text))?;
        let (u_col, units) = h.required("Units")?;
        let Some(unit) = LengthUnit::parse(units) else {
            return Err(Error::parse(
                path,
                l3,
                u_col,
                format!("Units: expected mm, cm or m, got '{}'", snippet(units)),
            ));
        };
        let camera_rate = match h.field("CameraRate") {
            Some(f) => h.rate_of("CameraRate", f)?,
            None => rate,
        };
        let orig_data_rate = match h.field("OrigDataRate") {
            Some(f) => h.rate_of("OrigDataRate", f)?,
            None => rate,
        };
        let orig_data_start_frame = match h.field("OrigDataStartFrame") {
            Some(f) => h.int_of("OrigDataStartFrame", f)?,
            None => 1,
        };
        let orig_num_frames = match h.field("OrigNumFrames") {
            Some(f) => h.int_of("OrigNumFrames", f)?,
            None => num_frames,
        };
        Ok(Header {
            rate,
            camera_rate,
            orig_data_rate,
            orig_data_start_frame,
            orig_num_frames,
            num_frames,
            num_frames_col: nf_col,
            num_markers,
            num_markers_col: nm_col,
            units: units.to_string(),
            unit,
        })
    }
}

/// The header's keys (line `l2`) and values (line `l3`), looked up by key.
struct HeaderFields<'a> {
    keys: Vec<&'a str>,
    values: Vec<&'a str>,
    l2: usize,
    l3: usize,
    path: &'a Path,
}

impl<'a> HeaderFields<'a> {
    fn key_index(&self, key: &str) -> Option<usize> {
        self.keys.iter().position(|k| k.eq_ignore_ascii_case(key))
    }

    /// The value of `key` with its field (1-based) on line 3, `None` when absent.
    fn field(&self, key: &str) -> Option<(usize, &'a str)> {
        let k = self.key_index(key)?;
        self.values.get(k).map(|v| (k + 1, *v))
    }

    /// The value of `key`, which must be there.
    fn required(&self, key: &str) -> Result<(usize, &'a str)> {
        let (l2, l3) = (self.l2, self.l3);
        self.field(key).ok_or_else(|| match self.key_index(key) {
            Some(k) => Error::parse(
                self.path,
                l3,
                k + 1,
                format!(
                    "header has no value for {key} (name {} of line {l2}; line {l3} has {} values)",
                    k + 1,
                    self.values.len()
                ),
            ),
            None => Error::parse(
                self.path,
                l2,
                0,
                format!("header has no {key} (names on line {l2}, values on line {l3})"),
            ),
        })
    }

    /// A positive rate in Hz.
    fn rate_of(&self, key: &str, (col, v): (usize, &str)) -> Result<f64> {
        match parse_number(v) {
            Some(r) if r.is_finite() && r > 0.0 => Ok(r),
            _ => Err(Error::parse(
                self.path,
                self.l3,
                col,
                format!(
                    "{key}: expected a positive rate in Hz, got '{}'",
                    snippet(v)
                ),
            )),
        }
    }

    /// An integer.
    fn int_of(&self, key: &str, (col, v): (usize, &str)) -> Result<i64> {
        parse_int(v).ok_or_else(|| {
            Error::parse(
                self.path,
                self.l3,
                col,
                format!("{key}: expected an integer, got '{}'", snippet(v)),
            )
        })
    }
}

/// The data rows after line 5.
struct DataRows<'a> {
    time: Vec<f64>,
    frame_numbers: Vec<i64>,
    /// (n_frames x n_markers x 3) m, NaN missing.
    positions: Vec<f64>,
    /// Line of the last data row (line 5 without any).
    last_data_line: usize,
    /// The last two data rows, for the truncation check.
    tail: [Option<&'a str>; 2],
}

impl<'a> DataRows<'a> {
    /// Reads every non-blank line of `lines` as a data row of `names.len()` markers in
    /// units of `1 / scale` m.
    fn parse(
        lines: impl Iterator<Item = (usize, &'a str)>,
        names: &[String],
        scale: f64,
        l5: usize,
        path: &Path,
    ) -> Result<Self> {
        let mut rows = DataRows {
            time: Vec::new(),
            frame_numbers: Vec::new(),
            positions: Vec::new(),
            last_data_line: l5,
            tail: [None, None],
        };
        for (ln, raw) in lines {
            if raw.trim().is_empty() {
                continue;
            }
            rows.tail = [rows.tail[1], Some(raw)];
            rows.push_row(ln, raw, names, scale, path)?;
            rows.last_data_line = ln;
        }
        Ok(rows)
    }

    /// Line `ln`: `Frame# Time x1 y1 z1 ...` (empty fields are missing coordinates; a
    /// marker with any coordinate missing is missing).
    fn push_row(
        &mut self,
        ln: usize,
        raw: &str,
        names: &[String],
        scale: f64,
        path: &Path,
    ) -> Result<()> {
        let err = |col: usize, msg: String| Error::parse(path, ln, col, msg);
        let n_markers = names.len();
        let n_coords = n_markers.saturating_mul(3);
        let fields = split_fields(raw);
        let used = fields
            .iter()
            .rposition(|f| !f.is_empty())
            .map_or(0, |i| i + 1);
        if used > n_coords + 2 {
            return Err(err(
                used,
                format!(
                    "expected at most {} fields (Frame#, Time and {n_markers} markers x 3), got {used}",
                    n_coords + 2
                ),
            ));
        }
        let (frame, t) = frame_and_time(&fields, (path, ln))?;
        if let Some(&prev) = self.time.last()
            && t <= prev
        {
            return Err(err(
                2,
                format!("time {t} is not greater than the previous frame's time {prev}"),
            ));
        }
        self.time.push(t);
        self.frame_numbers.push(frame);
        for m in 0..n_markers {
            let p = marker_position(&fields, m, (names, scale), (path, ln))?;
            self.positions.extend_from_slice(&p);
        }
        Ok(())
    }

    /// Refuses no data rows, a cut-off last row (a file not ending in a newline whose last
    /// row is shorter than the one before), and a row count other than `NumFrames` (the
    /// field `header.num_frames_col` of line `l3`).
    fn check_complete(
        &self,
        text: &str,
        header: &Header,
        l3: usize,
        l5: usize,
        path: &Path,
    ) -> Result<()> {
        if self.time.is_empty() {
            return Err(Error::parse(
                path,
                l5,
                0,
                "no data rows after the header: file truncated",
            ));
        }
        if let [Some(prev), Some(last)] = self.tail
            && !text.ends_with('\n')
            && let Some(msg) = truncated_row(prev, last)
        {
            return Err(Error::parse(path, self.last_data_line, 0, msg));
        }
        if i64::try_from(self.time.len()).ok() != Some(header.num_frames) {
            return Err(Error::parse(
                path,
                l3,
                header.num_frames_col,
                format!(
                    "NumFrames={} but the file has {} data rows (up to line {})",
                    header.num_frames,
                    self.time.len(),
                    self.last_data_line
                ),
            ));
        }
        Ok(())
    }
}

/// Marker names from line 4 (`Frame#  Time  name  ""  ""  name ...`).
fn marker_names(raw: &str, line: usize, path: &Path) -> Result<Vec<String>> {
    let err = |col: usize, msg: String| Error::parse(path, line, col, msg);
    let fields = split_fields(raw);
    // Empty fields are dropped, as OpenSim does: names are usually 3 tabs apart (one per
    // coordinate), but exporters pad them with any number of tabs. `k` is the field index.
    let mut named = fields.iter().enumerate().filter(|(_, f)| !f.is_empty());
    let first = named.next().map_or("", |(_, f)| *f);
    let second = named.next().map_or("", |(_, f)| *f);
    if !first.eq_ignore_ascii_case("Frame#") || !second.eq_ignore_ascii_case("Time") {
        return Err(err(
            1,
            format!(
                "expected 'Frame#' and 'Time' before the marker names, got '{}' '{}'",
                snippet(first),
                snippet(second)
            ),
        ));
    }
    let mut names: Vec<String> = Vec::new();
    let mut seen: HashMap<&str, usize> = HashMap::new();
    for (k, f) in named {
        if let Some(first) = seen.insert(f, k) {
            return Err(err(
                k + 1,
                format!(
                    "duplicate marker name '{}' (fields {} and {})",
                    snippet(f),
                    first + 1,
                    k + 1
                ),
            ));
        }
        names.push(f.to_string());
    }
    Ok(names)
}

/// The first whitespace-separated token of `s` and the text after it.
fn split_token(s: &str) -> (&str, &str) {
    let s = s.trim_start();
    let end = s.find(char::is_whitespace).unwrap_or(s.len());
    s.split_at(end)
}

/// Fields 1 and 2 of a data row (line `ln` of `path`): the frame number and a finite time.
fn frame_and_time(fields: &[&str], (path, ln): (&Path, usize)) -> Result<(i64, f64)> {
    let err = |col: usize, msg: String| Error::parse(path, ln, col, msg);
    let frame_text = fields.first().copied().unwrap_or("");
    let frame = parse_int(frame_text).ok_or_else(|| {
        err(
            1,
            format!(
                "field 1 (Frame#): expected an integer, got '{}'",
                snippet(frame_text)
            ),
        )
    })?;
    let time_text = fields.get(1).copied().unwrap_or("");
    let t = match parse_number(time_text) {
        Some(t) if t.is_finite() => t,
        _ => {
            return Err(err(
                2,
                format!(
                    "field 2 (Time): expected a finite number, got '{}'",
                    snippet(time_text)
                ),
            ));
        }
    };
    Ok((frame, t))
}

/// Marker `m` of a data row (line `ln` of `path`) in metres (divided by `scale`): NaN for
/// all three coordinates when any is missing (an empty field).
fn marker_position(
    fields: &[&str],
    m: usize,
    (names, scale): (&[String], f64),
    (path, ln): (&Path, usize),
) -> Result<[f64; 3]> {
    let err = |col: usize, msg: String| Error::parse(path, ln, col, msg);
    let mut p = [f64::NAN; 3];
    for (c, slot) in p.iter_mut().enumerate() {
        let k = 2 + 3 * m + c;
        let f = fields.get(k).copied().unwrap_or("");
        if f.is_empty() {
            continue;
        }
        *slot = parse_number(f).ok_or_else(|| {
            err(
                k + 1,
                format!(
                    "field {} (marker '{}' {}): expected a number or an empty field, got '{}'",
                    k + 1,
                    snippet(names.get(m).map_or("", String::as_str)),
                    ["X", "Y", "Z"].get(c).copied().unwrap_or(""),
                    snippet(f)
                ),
            )
        })? / scale;
    }
    if p.iter().any(|v| !v.is_finite()) {
        p = [f64::NAN; 3]; // a marker with any coordinate missing is missing
    }
    Ok(p)
}

/// Why the last data row `last` of a file without a final newline looks cut off, compared
/// with the row before (`prev`): it ends inside a marker's three coordinates, or its last
/// field is much shorter than the same field before (a number of 8 or more characters cut
/// in the middle). A row ending after a whole marker is fine (trailing markers missing) and
/// so is a missing final newline, but these with no final newline are how a copy or a write
/// that stopped early looks (issue 15).
fn truncated_row(prev: &str, last: &str) -> Option<String> {
    let split = |r: &str| -> Vec<String> {
        let f = split_fields(r);
        let used = f.iter().rposition(|x| !x.is_empty()).map_or(0, |i| i + 1);
        f[..used].iter().map(|x| x.to_string()).collect()
    };
    let (p, l) = (split(prev), split(last));
    // Ending inside a marker's X Y Z (a row may end early only after a whole marker).
    if l.len() < p.len() && (l.len().saturating_sub(2)) % 3 != 0 {
        return Some(format!(
            "the last data row ends after field {} (inside a marker's X Y Z) while the row before has {} fields, and the file has no final newline: the file looks truncated (expected complete rows; if the row is complete, end the file with a newline)",
            l.len(),
            p.len()
        ));
    }
    // A number much shorter than the one above it, from a writer of long numbers.
    let k = l.len().checked_sub(1)?;
    let (a, b) = (&l[k], p.get(k)?);
    if b.len() >= 8 && 4 * a.len() < 3 * b.len() {
        return Some(format!(
            "the last data row's field {} is '{a}' where the row before has '{b}', and the file has no final newline: the row looks cut in the middle of a number (file truncated; expected complete rows; if the row is complete, end the file with a newline)",
            k + 1
        ));
    }
    None
}

/// An integer field, also accepting an integral decimal such as `12.0`.
fn parse_int(s: &str) -> Option<i64> {
    if let Ok(v) = s.parse::<i64>() {
        return Some(v);
    }
    let v = parse_number(s)?;
    // The range check keeps the cast exact (no saturation).
    (v.is_finite() && v.fract() == 0.0 && v.abs() < 9.0e15).then_some(v as i64)
}

mod write;

#[cfg(test)]
mod tests;
