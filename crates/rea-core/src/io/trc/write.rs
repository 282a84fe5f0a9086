//! The TRC writer (split from `trc.rs` by operation).

use std::path::Path;

use super::{LengthUnit, Markers};
use crate::error::{Error, Result};
use crate::io::text::format_number;

impl Markers {
    /// The markers as TRC text in their original units (see [`Markers::to_trc_string_in`]).
    pub fn to_trc_string(&self) -> Result<String> {
        self.to_trc_string_in(&self.original_units)
    }

    /// The markers as TRC text in `units` (`mm`, `cm` or `m`), in the layout OpenSim writes:
    /// five header lines, a blank line, then one tab-separated row per frame ending in a
    /// tab; missing markers are empty fields (OpenSim 4 reads them as NaN). Each value is
    /// the shortest decimal that reads back to the same metres, so read -> write -> read
    /// gives identical data.
    pub fn to_trc_string_in(&self, units: &str) -> Result<String> {
        self.validate()?;
        let unit = LengthUnit::parse(units)
            .ok_or_else(|| Error::invalid("TRC units", "mm, cm or m", units))?;
        let nm = self.n_markers();
        let mut s = String::new();
        s.push_str(&format!("PathFileType\t4\t(X/Y/Z)\t{}\n", self.file_name));
        s.push_str("DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames\n");
        s.push_str(&format!(
            "{}\t{}\t{}\t{}\t{}\t{}\t{}\t{}\n",
            format_number(self.rate),
            format_number(self.camera_rate),
            self.n_frames(),
            nm,
            if LengthUnit::parse(&self.original_units) == Some(unit) {
                self.original_units.trim()
            } else {
                unit.symbol()
            },
            format_number(self.orig_data_rate),
            self.orig_data_start_frame,
            self.orig_num_frames
        ));
        s.push_str("Frame#\tTime");
        for n in &self.names {
            s.push_str(&format!("\t{n}\t\t"));
        }
        s.push_str("\n\t");
        for i in 1..=nm {
            s.push_str(&format!("\tX{i}\tY{i}\tZ{i}"));
        }
        s.push_str("\n\n");
        let per_metre = unit.per_metre();
        for f in 0..self.n_frames() {
            let frame = self.frame_numbers.get(f).copied().unwrap_or(0);
            let t = self.time.get(f).copied().unwrap_or(f64::NAN);
            s.push_str(&format!("{frame}\t{}", format_number(t)));
            for m in 0..nm {
                match self.position(f, m) {
                    Some(p) if p.iter().all(|v| v.is_finite()) => {
                        for v in p {
                            s.push('\t');
                            s.push_str(&format_number(to_file_units(v, per_metre)));
                        }
                    }
                    _ => s.push_str("\t\t\t"),
                }
            }
            // A trailing tab, as OpenSim writes: its reader drops the empty field after the
            // last tab, so without it a row ending in a missing marker is one field short.
            s.push_str("\t\n");
        }
        Ok(s)
    }

    /// Writes the markers in their original units atomically to `path`.
    pub fn write(&self, path: &Path) -> Result<()> {
        crate::io::write_atomic(path, self.to_trc_string()?.as_bytes())
    }

    /// Writes the markers in `units` (`mm`, `cm` or `m`) atomically to `path`.
    pub fn write_in(&self, path: &Path, units: &str) -> Result<()> {
        crate::io::write_atomic(path, self.to_trc_string_in(units)?.as_bytes())
    }
}

/// `m` metres in a unit with `per_metre` units per metre, chosen among the floats nearest
/// `m * per_metre` so that reading it back (`value / per_metre`) gives exactly `m` when
/// possible (it is whenever `m` was read from a file in that unit).
pub(super) fn to_file_units(m: f64, per_metre: f64) -> f64 {
    let y = m * per_metre;
    if per_metre == 1.0 || !y.is_finite() || y / per_metre == m {
        return y;
    }
    let (mut up, mut down) = (y, y);
    for _ in 0..4 {
        up = up.next_up();
        if up / per_metre == m {
            return up;
        }
        down = down.next_down();
        if down / per_metre == m {
            return down;
        }
    }
    y
}
