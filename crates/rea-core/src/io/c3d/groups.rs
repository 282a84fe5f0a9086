//! The `FORCE_PLATFORM` and `EVENT` groups of the parameter section.

use super::params::{Parameter, Parameters};
use super::{Event, ForcePlate};
use crate::error::{Error, Result};

/// Signals each plate type needs (`None`: a type rea does not turn into forces).
pub(crate) fn channels_needed(plate_type: i32) -> Option<usize> {
    match plate_type {
        1 | 2 | 4 => Some(6),
        3 => Some(8),
        _ => None,
    }
}

/// The plates of the `FORCE_PLATFORM` group: `USED` plates, each with its `TYPE`,
/// `CORNERS` and `ORIGIN` (file units, divided by `per_metre`), its `CHANNEL` column
/// (0-based analog channels, checked against the `n_channels` the file has) and its
/// `CAL_MATRIX` block when there is one. `perr` words an error about a parameter.
pub(crate) fn read_force_plates(
    p: &Parameters,
    n_channels: usize,
    per_metre: f64,
    perr: &dyn Fn(&str, &str, String) -> Error,
) -> Result<Vec<ForcePlate>> {
    let used = p
        .get("FORCE_PLATFORM", "USED")
        .and_then(|x| x.ints().first().copied())
        .unwrap_or(0);
    if used <= 0 {
        return Ok(Vec::new());
    }
    let used = used as usize; // i64 from an int16: at most 32767
    let need = |name: &str, per_plate: usize| -> Result<Vec<f64>> {
        let v = p
            .get("FORCE_PLATFORM", name)
            .map(|x| x.numbers())
            .unwrap_or_default();
        if v.len() < per_plate * used {
            return Err(perr(
                "FORCE_PLATFORM",
                name,
                format!(
                    "has {} values but FORCE_PLATFORM:USED = {used} plates need {}",
                    v.len(),
                    per_plate * used
                ),
            ));
        }
        Ok(v)
    };
    let types = need("TYPE", 1)?;
    let corners = need("CORNERS", 12)?;
    let origins = need("ORIGIN", 3)?;
    let (channel_values, rows) = channel_table(p, used, perr)?;
    let cal = p.get("FORCE_PLATFORM", "CAL_MATRIX");
    let cop_poly = p
        .get("FORCE_PLATFORM", "FPCOPPOLY")
        .map(|x| x.numbers())
        .unwrap_or_default();
    let mut plates = Vec::with_capacity(used);
    for k in 0..used {
        let plate_type = types.get(k).copied().unwrap_or(0.0);
        if plate_type.fract() != 0.0 || plate_type.abs() > 1.0e6 {
            return Err(perr(
                "FORCE_PLATFORM",
                "TYPE",
                format!("plate {}: type {plate_type} is not an integer", k + 1),
            ));
        }
        let plate_type = plate_type as i32;
        let column = channel_values.get(k * rows..(k + 1) * rows).unwrap_or(&[]);
        let channels = plate_channels(k, plate_type, column, rows, n_channels, perr)?;
        let mut c = [[0.0; 3]; 4];
        for (i, corner) in c.iter_mut().enumerate() {
            for (j, v) in corner.iter_mut().enumerate() {
                *v = corners.get(12 * k + 3 * i + j).copied().unwrap_or(f64::NAN) / per_metre;
            }
        }
        let mut origin = [0.0; 3];
        for (j, v) in origin.iter_mut().enumerate() {
            *v = origins.get(3 * k + j).copied().unwrap_or(f64::NAN) / per_metre;
        }
        plates.push(ForcePlate {
            plate_type,
            corners: c,
            origin,
            channels,
            cal_matrix: cal.and_then(|m| calibration_matrix(m, k)),
            cop_poly: if plate_type == 3 {
                cop_polynomial(&cop_poly, k, used, per_metre, perr)?
            } else {
                None
            },
        });
    }
    Ok(plates)
}

/// `FORCE_PLATFORM:CHANNEL` as its values (1-based channels, one column per plate) and
/// the number of rows (signals per plate), checked to hold a column for each of `used`
/// plates.
fn channel_table(
    p: &Parameters,
    used: usize,
    perr: &dyn Fn(&str, &str, String) -> Error,
) -> Result<(Vec<i64>, usize)> {
    let channel_param = p.get("FORCE_PLATFORM", "CHANNEL");
    let channel_values = channel_param.map(|x| x.ints()).unwrap_or_default();
    let rows = match channel_param.map(|x| x.dims.as_slice()) {
        Some([r, _, ..]) => *r,
        _ => channel_values.len() / used,
    };
    if rows == 0 || channel_values.len() < rows * used {
        return Err(perr(
            "FORCE_PLATFORM",
            "CHANNEL",
            format!(
                "has {} values in {rows} rows but FORCE_PLATFORM:USED = {used} plates need one \
                 column each",
                channel_values.len()
            ),
        ));
    }
    Ok((channel_values, rows))
}

/// Plate `k`'s analog channels (0-based) from its `CHANNEL` column: the signals its type
/// needs, each an analog channel of the file; for a type rea does not convert, the valid
/// ones as they are.
fn plate_channels(
    k: usize,
    plate_type: i32,
    column: &[i64],
    rows: usize,
    n_channels: usize,
    perr: &dyn Fn(&str, &str, String) -> Error,
) -> Result<Vec<usize>> {
    let Some(n) = channels_needed(plate_type) else {
        return Ok(column
            .iter()
            .filter(|&&c| c >= 1 && (c as usize) <= n_channels)
            .map(|&c| c as usize - 1)
            .collect());
    };
    if n > rows {
        return Err(perr(
            "FORCE_PLATFORM",
            "CHANNEL",
            format!(
                "plate {} (type {plate_type}) needs {n} channels but the parameter \
                 has {rows} rows",
                k + 1
            ),
        ));
    }
    let mut out = Vec::with_capacity(n);
    for (r, &c) in column.iter().take(n).enumerate() {
        if c < 1 || c as usize > n_channels {
            return Err(perr(
                "FORCE_PLATFORM",
                "CHANNEL",
                format!(
                    "plate {}, signal {}: channel {c} is not an analog channel \
                     (the file has {n_channels})",
                    k + 1,
                    r + 1
                ),
            ));
        }
        out.push(c as usize - 1);
    }
    Ok(out)
}

/// Plate `k`'s 6 x 6 calibration matrix from `CAL_MATRIX` (6 x 6 x plates, column-major);
/// `None` without one or for an all-zero block (writers fill unused plates so).
fn calibration_matrix(m: &Parameter, k: usize) -> Option<[[f64; 6]; 6]> {
    match m.dims.as_slice() {
        [6, 6, ..] => {
            let v = m.numbers();
            let block = v.get(36 * k..36 * (k + 1))?;
            if block.iter().all(|x| *x == 0.0) {
                return None; // a zero block: no calibration (writers fill unused plates so)
            }
            let mut out = [[0.0; 6]; 6];
            for (i, row) in out.iter_mut().enumerate() {
                for (j, x) in row.iter_mut().enumerate() {
                    *x = block.get(i + 6 * j).copied().unwrap_or(0.0);
                }
            }
            Some(out)
        }
        _ => None,
    }
}

/// Powers of the length unit in each `FPCOPPOLY` term: coefficient `i` multiplies a
/// monomial of degree `d` (`y^4 x^3`, `y^2 x^3`, `x^3`, `y^4 x`, `y^2 x`, `x`, then the same
/// with x and y swapped) and gives a length, so it scales with the unit to the power
/// `d - 1` (0 for the linear terms).
pub(crate) const COP_POLY_UNIT_POWER: [i32; 12] = [6, 4, 2, 4, 2, 0, 6, 4, 2, 4, 2, 0];

/// Type-3 plate `k`'s (0-based) correction coefficients from the values of
/// `FORCE_PLATFORM:FPCOPPOLY` (12 per plate, plate `k` at `12k..12k+11`; the dimensions, 6 x
/// 2 x plates as Qualisys writes them or 12 x plates, do not matter), converted from
/// lengths in file units (`per_metre` of them per metre, the unit ezc3d applies them in) to
/// metres. `None` when the parameter is absent or empty (no correction, as ezc3d) or the
/// plate's block is all zero; an error when the parameter is too short for this plate or
/// holds a non-finite coefficient.
fn cop_polynomial(
    values: &[f64],
    k: usize,
    used: usize,
    per_metre: f64,
    perr: &dyn Fn(&str, &str, String) -> Error,
) -> Result<Option<[f64; 12]>> {
    if values.is_empty() {
        return Ok(None);
    }
    let Some(block) = values.get(12 * k..12 * (k + 1)) else {
        return Err(perr(
            "FORCE_PLATFORM",
            "FPCOPPOLY",
            format!(
                "has {} values but plate {} (type 3, Kistler) needs its 12 centre-of-pressure \
                 coefficients at values {}-{} (12 per plate, {} for FORCE_PLATFORM:USED = \
                 {used} plates)",
                values.len(),
                k + 1,
                12 * k + 1,
                12 * (k + 1),
                12 * used
            ),
        ));
    };
    if let Some((i, v)) = block.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(perr(
            "FORCE_PLATFORM",
            "FPCOPPOLY",
            format!(
                "plate {}: coefficient P{i} is {v} (expected a finite number)",
                k + 1
            ),
        ));
    }
    if block.iter().all(|v| *v == 0.0) {
        return Ok(None);
    }
    Ok(Some(std::array::from_fn(|i| {
        block[i] * per_metre.powi(COP_POLY_UNIT_POWER[i])
    })))
}

pub(crate) fn read_events(
    p: &Parameters,
    header_events: Vec<Event>,
    perr: &dyn Fn(&str, &str, String) -> Error,
) -> Result<Vec<Event>> {
    let Some(used) = p
        .get("EVENT", "USED")
        .and_then(|x| x.ints().first().copied())
    else {
        return Ok(header_events);
    };
    let used = used.max(0) as usize;
    let times = p
        .get("EVENT", "TIMES")
        .map(|x| x.numbers())
        .unwrap_or_default();
    if times.len() < 2 * used {
        return Err(perr(
            "EVENT",
            "TIMES",
            format!(
                "has {} values but EVENT:USED = {used} events need {} (minutes, seconds)",
                times.len(),
                2 * used
            ),
        ));
    }
    let labels = p.strings_continued("EVENT", "LABELS");
    let contexts = p.strings_continued("EVENT", "CONTEXTS");
    Ok((0..used)
        .map(|i| Event {
            context: contexts.get(i).map_or("", |s| s.trim()).to_string(),
            label: labels.get(i).map_or("", |s| s.trim()).to_string(),
            time: times.get(2 * i).copied().unwrap_or(0.0) * 60.0
                + times.get(2 * i + 1).copied().unwrap_or(0.0),
        })
        .collect())
}
