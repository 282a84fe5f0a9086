//! C3D motion-capture files: 3-D points, analog channels, force platforms and events.
//!
//! A C3D file is a sequence of 512-byte blocks: a header block, a parameter section
//! ([`params`]) and a data section of frames, each frame holding every point (x, y, z and a
//! residual word) then `n_samples_per_frame` samples of every analog channel, as 16-bit
//! integers (`POINT:SCALE > 0`) or 4-byte floats (`POINT:SCALE < 0`), in the encoding of the
//! file's [`Processor`] (Intel, DEC or MIPS). Reference: the C3D user guide (c3d.org), and
//! ezc3d 1.7.2 (pyomeca) where the guide leaves a choice. rea differs from ezc3d 1.7.2 in
//! two places, both following the guide: the residual is the low byte of a point's fourth
//! word (ezc3d reads the high byte, which the guide gives to the camera mask), and a
//! negative `ANALOG:OFFSET` of signed data is subtracted as it is (ezc3d subtracts its
//! absolute value). Points, their missing flags, analog values with non-negative offsets
//! and force-plate outputs agree with ezc3d.
//!
//! What [`read_c3d`] returns ([`C3dData`]), in SI units:
//! - points as [`Markers`] in metres (`POINT:UNITS` `mm`, `cm` or `m`; `mm` when absent),
//!   a point with a negative residual word is missing (NaN); the residuals themselves in
//!   [`C3dData::residuals`]; the labels as OpenSim marker names (`r asis` is `r_asis`:
//!   `opensim_name`, the one place rea's labels differ from ezc3d's);
//! - analog channels in physical units, `(raw - ANALOG:OFFSET) * ANALOG:SCALE *
//!   ANALOG:GEN_SCALE` ([`Analogs`]), the offset signed unless `ANALOG:FORMAT` is
//!   `UNSIGNED` (then data and offsets are unsigned); a channel without a label, scale or
//!   offset gets `Analog{k}`, 1 and 0 (the layout comes from the header, words 3 and 10);
//! - the `FORCE_PLATFORM` group ([`ForcePlate`]), turned into lab-frame force, centre of
//!   pressure and free moment by [`force_plate_outputs`] (types 2, 3 and 4; type 3 with the
//!   Kistler centre-of-pressure correction `FPCOPPOLY` when the file has it, as ezc3d 1.7.2);
//! - events from the `EVENT` group, or the header's event table when the group is absent.
//!
//! The reader never panics, loops or allocates beyond the file: every count in the header
//! and parameters is checked against the bytes present (a header claiming 10^9 frames in a
//! 10 kB file is a "file truncated" error), every read is bounds-checked, and the parameter
//! records must point forward. [`write_c3d`] writes what the reader reads (Intel floats by
//! default; DEC, MIPS and integer storage on request), and ezc3d reads it.
//!
//! Errors are [`Error::Parse`] with line = 512-byte block number and column = byte within
//! the block (both 1-based) and the parameter named in the message, or
//! [`Error::Unsupported`] for a force-platform type other than 2, 3 and 4.

use std::path::Path;

use super::trc::Markers;

mod bytes;
mod force_plate;
mod grf;
mod groups;
pub mod params;
mod read;
mod write;

pub use bytes::Processor;
pub use force_plate::{
    ForcePlateSettings, PlateOutput, force_plate_outputs, force_plate_outputs_with,
};
pub use grf::{grf_external_loads, grf_table};
pub use params::{Parameter, ParameterData, Parameters};
pub use read::{parse_c3d, parse_c3d_parameters, read_c3d, read_c3d_parameters};
pub use write::{PointStorage, WriteOptions, c3d_bytes, write_c3d, write_c3d_with};

/// Analog channels of a trial.
#[derive(Debug, Clone, PartialEq)]
pub struct Analogs {
    /// Channel labels (`ANALOG:LABELS`, `LABELS2`, ...; `Analog{k}` where missing), unique
    /// (a repeated label gets `_2`, `_3` ... appended).
    pub labels: Vec<String>,
    /// Channel units as written (`ANALOG:UNITS`, e.g. `N`, `Nmm`, `V`; empty where missing).
    pub units: Vec<String>,
    /// Channel descriptions (`ANALOG:DESCRIPTIONS`; empty where missing).
    pub descriptions: Vec<String>,
    /// Sampling rate, Hz (`ANALOG:RATE`; `POINT:RATE x samples per frame` when absent).
    pub rate: f64,
    /// Time of each sample, s (`n_samples`): `(first_frame - 1) / POINT:RATE + k / rate`.
    pub time: Vec<f64>,
    /// Values, row-major `n_samples x n_channels`, in physical units
    /// (`(raw - offset) * scale * gen_scale`).
    pub data: Vec<f64>,
}

impl Analogs {
    /// Number of channels.
    pub fn n_channels(&self) -> usize {
        self.labels.len()
    }

    /// Number of samples per channel.
    pub fn n_samples(&self) -> usize {
        self.time.len()
    }

    /// A copy of channel `j` (`n_samples` values; empty when out of range).
    pub fn channel(&self, j: usize) -> Vec<f64> {
        let n = self.n_channels();
        if j >= n {
            return Vec::new();
        }
        self.data.iter().skip(j).step_by(n).copied().collect()
    }

    /// No channels, no samples, at `rate`.
    pub fn empty(rate: f64) -> Self {
        Analogs {
            labels: Vec::new(),
            units: Vec::new(),
            descriptions: Vec::new(),
            rate,
            time: Vec::new(),
            data: Vec::new(),
        }
    }
}

/// One force platform of the `FORCE_PLATFORM` group, as stored (lengths in metres).
#[derive(Debug, Clone, PartialEq)]
pub struct ForcePlate {
    /// `FORCE_PLATFORM:TYPE` (2, 3 and 4 are turned into forces; others are kept).
    pub plate_type: i32,
    /// `FORCE_PLATFORM:CORNERS`, m, lab frame: corners 1..4 in the plate's +x+y, -x+y,
    /// -x-y, +x-y quadrants.
    pub corners: [[f64; 3]; 4],
    /// `FORCE_PLATFORM:ORIGIN` as written, m, plate frame. Types 2 and 4: the vector from the
    /// sensor origin to the centre of the working surface (z < 0 when the sensor is below
    /// the surface in a z-down plate frame); type 3: (a, b, az0) of the Kistler sensor
    /// layout. See [`force_plate_outputs`] for the sign rule.
    pub origin: [f64; 3],
    /// Analog channel of each plate signal, 0-based indices into [`Analogs`]
    /// (`FORCE_PLATFORM:CHANNEL` minus 1): 6 for types 2 and 4 (Fx Fy Fz Mx My Mz), 8 for
    /// type 3 (Fx12 Fx34 Fy14 Fy23 Fz1 Fz2 Fz3 Fz4); other types keep the non-zero entries.
    pub channels: Vec<usize>,
    /// `FORCE_PLATFORM:CAL_MATRIX` of this plate, row-major (`[row][column]`, the file's
    /// first dimension is the row), when the file has one for this plate (an all-zero block
    /// counts as none). Type 4 needs it.
    pub cal_matrix: Option<[[f64; 6]; 6]>,
    /// Type 3 (Kistler): this plate's 12 coefficients `P0..P11` of the centre-of-pressure
    /// correction polynomial (`FORCE_PLATFORM:FPCOPPOLY`, values `12k..12k+11` for plate
    /// `k`), converted to act on lengths in metres (see [`force_plate_outputs`]); `None`
    /// without the parameter, for an all-zero block (no correction) and for other types.
    pub cop_poly: Option<[f64; 12]>,
}

/// One event (`EVENT` group or the header's event table).
#[derive(Debug, Clone, PartialEq)]
pub struct Event {
    /// `EVENT:CONTEXTS` (e.g. `Left`, `Right`, `General`; empty where missing).
    pub context: String,
    /// `EVENT:LABELS` (e.g. `Foot Strike`).
    pub label: String,
    /// Time, s (`EVENT:TIMES` minutes x 60 + seconds), on the time base of the points.
    pub time: f64,
}

/// Everything rea takes from a C3D file, in SI units.
#[derive(Debug, Clone, PartialEq)]
pub struct C3dData {
    /// The 3-D points (metres, NaN where missing), `POINT:RATE`, frame numbers from the
    /// header's first frame, time `(frame - 1) / rate`; `original_units` is `POINT:UNITS`.
    pub markers: Markers,
    /// Residual of each point, `n_frames x n_markers`, in point units (the low byte of the
    /// point's fourth word times `|POINT:SCALE|`, as the C3D guide defines it); -1 where the
    /// point is missing.
    pub residuals: Vec<f64>,
    /// Analog channels.
    pub analog: Analogs,
    /// Force platforms (`FORCE_PLATFORM:USED` of them).
    pub force_plates: Vec<ForcePlate>,
    /// Events in file order.
    pub events: Vec<Event>,
}

impl C3dData {
    /// Analog samples per point frame (`analog.rate / markers.rate`), when it is a whole
    /// number (1 when there are no analog channels).
    pub fn samples_per_frame(&self) -> Option<usize> {
        if self.analog.n_channels() == 0 {
            return Some(1);
        }
        let r = self.analog.rate / self.markers.rate;
        let k = r.round();
        (r.is_finite() && k >= 1.0 && (r - k).abs() <= 1e-9 * k && k < 65536.0)
            .then_some(k as usize)
    }
}

/// Makes names usable as marker or channel names: trimmed, `{fallback}{k}` (1-based) where
/// empty, and unique (`_2`, `_3`, ... appended to a repeat).
pub(crate) fn unique_names(raw: Vec<String>, fallback: &str) -> Vec<String> {
    let mut out: Vec<String> = Vec::with_capacity(raw.len());
    let mut seen = std::collections::HashSet::new();
    for (k, n) in raw.into_iter().enumerate() {
        let base: String = {
            let t = n.trim().replace(['\t', '\n', '\r'], " ");
            if t.is_empty() {
                format!("{fallback}{}", k + 1)
            } else {
                t
            }
        };
        let mut name = base.clone();
        let mut i = 2;
        while !seen.insert(name.clone()) {
            name = format!("{base}_{i}");
            i += 1;
        }
        out.push(name);
    }
    out
}

/// A point label as a marker name OpenSim accepts: trimmed, and each character OpenSim
/// refuses in a component name (whitespace, `\`, `/`, `*`, `+`: `Component::
/// finalizeFromProperties`) replaced by `_`. BTS writes labels such as `r asis`; a marker
/// named so cannot be in an OpenSim model, nor in a ScaleTool `MarkerPair` (a list of names
/// separated by spaces), so a lab renames them, and rea names them `r_asis`.
pub(crate) fn opensim_name(label: &str) -> String {
    label
        .trim()
        .chars()
        .map(|c| {
            if c.is_whitespace() || matches!(c, '\\' | '/' | '*' | '+') {
                '_'
            } else {
                c
            }
        })
        .collect()
}

/// Lengths per metre of a `POINT:UNITS` value (`mm` 1000, `cm` 100, `m` 1; `mm` when empty).
pub(crate) fn per_metre(units: &str) -> Option<f64> {
    match units.trim().to_ascii_lowercase().as_str() {
        "" | "mm" => Some(1000.0),
        "cm" => Some(100.0),
        "m" => Some(1.0),
        _ => None,
    }
}

/// The `POINT:UNITS` spelling of `per_metre` lengths per metre (`m`, `cm`, else `mm`).
pub(crate) fn unit_symbol(per_metre: f64) -> &'static str {
    if per_metre == 1.0 {
        "m"
    } else if per_metre == 100.0 {
        "cm"
    } else {
        "mm"
    }
}

/// The file name of `path` for [`Markers::file_name`].
pub(crate) fn file_name_of(path: &Path) -> String {
    path.file_name()
        .map(|n| n.to_string_lossy().replace(['\t', '\n'], " "))
        .unwrap_or_default()
}

#[cfg(test)]
mod tests;
