//! Force platforms (types 2, 3 and 4) to lab-frame force, centre of pressure and free moment.
//!
//! Plate frame (C3D user guide, "FORCE_PLATFORM:CORNERS"; ezc3d `ForcePlatform`): corners
//! 1..4 lie in the +x+y, -x+y, -x-y, +x-y quadrants, so `x = c1 - c2`, `y = c1 - c4`,
//! `z = x × y` (pointing into the plate for the usual numbering), then `y = z × x`; the
//! three normalised are the columns of `lab_from_plate`. The working-surface centre is the
//! mean of the corners.
//!
//! Per analog sample, in the plate frame (`f`, `m`), with `o` = `FORCE_PLATFORM:ORIGIN`
//! negated when its z is positive (the guide requires z <= 0; ezc3d and Visual3D flip
//! files that store it positive):
//! - type 2: channels `Fx Fy Fz Mx My Mz` are `f` and the moment about the sensor origin;
//!   type 4: the same after the 6x6 `CAL_MATRIX` (`[f; m] = CAL · channels`). The moment
//!   about the surface centre is `m_c = m + f × o` (`o` points from the sensor origin to
//!   the surface centre);
//! - type 3 (Kistler, 8 channels `fx12 fx34 fy14 fy23 fz1 fz2 fz3 fz4`, `o = (a, b, az0)`):
//!   `f = (fx12 + fx34, fy14 + fy23, fz1 + fz2 + fz3 + fz4)`,
//!   `m = (b (fz1 + fz2 - fz3 - fz4), a (fz2 + fz3 - fz1 - fz4), b (fx34 - fx12) + a (fy14 - fy23))`,
//!   `m_c = m + f × (0, 0, az0)`;
//! - centre of pressure on the surface `cop = (x, y, 0)` with `(x, y) = (-m_c.y / f.z,
//!   m_c.x / f.z)`; for type 3 with a polynomial (`FORCE_PLATFORM:FPCOPPOLY`, coefficients
//!   `P0..P11` of the plate, Kistler's correction of the sensors' COP error, as ezc3d 1.7.2
//!   applies it) `cop = (x - dx, y - dy, 0)` with
//!   `dx = (P0 y^4 + P1 y^2 + P2) x^3 + (P3 y^4 + P4 y^2 + P5) x` and
//!   `dy = (P6 x^4 + P7 x^2 + P8) y^3 + (P9 x^4 + P10 x^2 + P11) y`, `x`, `y` in
//!   `POINT:UNITS` (ezc3d's rule; mm in the one file seen; the reader converts the
//!   coefficients so that rea evaluates them in metres);
//! - free moment `t = (0, 0, m_c.z + f.x cop.y - f.y cop.x)`: the moment about the COP, normal
//!   component only (Kistler's `Tz`). Where the correction moves the COP, ezc3d's `Tz` is the
//!   whole `m_c + f × cop`, whose tangential part `f.z (dy, -dx, 0)` is the sensors' moment
//!   error the correction removes (0.4 N m on `FP_Type3.c3d` of the shared samples); rea
//!   leaves it out, as for types 2 and 4 (where it is zero).
//!
//! Lab frame: `F = R f`, `M_centre = R m_c`, `COP = R cop + centre`, `T = R t`,
//! `M_lab_origin = M_centre + centre × F`. These are ezc3d's `force`, `moment`,
//! `center_of_pressure` and `Tz`, in SI units. The force is as the plate reports it (for the
//! usual z-down plates with `Fz < 0` under load, the reaction on the subject, upward in a
//! z-up lab); no sign is changed.
//!
//! Units: forces N; moment channels of type 2 in the unit their `ANALOG:UNITS` names (`Nmm`,
//! `Ncm`, `Nm`), otherwise in N x `POINT:UNITS` (ezc3d's assumption), as are the moment rows
//! of a type-4 calibration; lengths of `ORIGIN` in `POINT:UNITS`.

use serde::{Deserialize, Serialize};

use super::groups::channels_needed;
use super::{C3dData, ForcePlate, per_metre};
use crate::contact::GroundReaction;
use crate::error::{Error, Result};

/// Settings of [`force_plate_outputs_with`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ForcePlateSettings {
    /// Smallest normal force |f.z| (plate frame), N, at which the centre of pressure and the
    /// free moment are computed; below it both are NaN (the COP of a nearly unloaded plate
    /// is noise divided by noise). Default 10 N: above the noise of lab plates (about 1-2 N)
    /// and below the load of a foot contact. ezc3d applies no threshold (it divides by any
    /// f.z), so comparisons with ezc3d use samples above it.
    pub cop_min_force: f64,
}

impl Default for ForcePlateSettings {
    fn default() -> Self {
        ForcePlateSettings {
            cop_min_force: 10.0,
        }
    }
}

impl ForcePlateSettings {
    /// Checks that `cop_min_force` is finite and non-negative.
    pub fn validate(&self) -> Result<()> {
        if !(self.cop_min_force.is_finite() && self.cop_min_force >= 0.0) {
            return Err(Error::Settings {
                name: "cop_min_force".into(),
                msg: format!("must be a finite force >= 0 N, got {}", self.cop_min_force),
            });
        }
        Ok(())
    }
}

/// Force, moments, centre of pressure and free moment of one plate, lab frame, SI units, at
/// the analog rate.
#[derive(Debug, Clone, PartialEq)]
pub struct PlateOutput {
    /// Plate number, 1-based, in `FORCE_PLATFORM` order.
    pub plate: usize,
    /// `FORCE_PLATFORM:TYPE` (2, 3 or 4).
    pub plate_type: i32,
    /// Time of each sample, s (`n_samples`, the analog time).
    pub time: Vec<f64>,
    /// Force, `n_samples x 3`, N, lab frame.
    pub force: Vec<f64>,
    /// Moment about the centre of the working surface, `n_samples x 3`, N m, lab frame
    /// (ezc3d's `moment`).
    pub moment_at_centre: Vec<f64>,
    /// Moment about the lab origin, `n_samples x 3`, N m, lab frame
    /// (`moment_at_centre + centre × force`).
    pub moment_at_lab_origin: Vec<f64>,
    /// Centre of pressure on the working surface, `n_samples x 3`, m, lab frame; NaN where
    /// |f.z| < [`ForcePlateSettings::cop_min_force`].
    pub cop: Vec<f64>,
    /// Free moment (moment about the COP; along the plate normal only), `n_samples x 3`,
    /// N m, lab frame; NaN where the COP is.
    pub free_moment: Vec<f64>,
    /// Centre of the working surface (mean of the corners), m, lab frame.
    pub centre: [f64; 3],
    /// Rotation from plate to lab frame: `lab_from_plate[i][j]` is lab component `i` of
    /// plate axis `j`.
    pub lab_from_plate: [[f64; 3]; 3],
}

impl PlateOutput {
    /// Number of samples.
    pub fn n_samples(&self) -> usize {
        self.time.len()
    }

    /// The plate as a ground reaction not yet assigned to a foot, named `plate<n>`: force,
    /// centre of pressure and free moment (NaN where unloaded, so no data there), lab frame.
    pub fn reaction(&self) -> GroundReaction<()> {
        let tri = |v: &[f64]| -> Vec<[f64; 3]> {
            v.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect()
        };
        GroundReaction::from_samples(
            format!("plate{}", self.plate),
            (),
            self.time.clone(),
            tri(&self.force),
            tri(&self.cop),
            tri(&self.free_moment),
        )
    }
}

/// [`force_plate_outputs_with`] with default settings (COP threshold 10 N).
pub fn force_plate_outputs(data: &C3dData) -> Result<Vec<PlateOutput>> {
    force_plate_outputs_with(data, &ForcePlateSettings::default())
}

/// Lab-frame force, moments, centre of pressure and free moment of every plate (see the
/// [module docs](self) for the definitions), one [`PlateOutput`] per plate.
///
/// Errors: a plate of a type other than 2, 3 and 4 ([`Error::Unsupported`], naming the plate
/// and type); a type-4 plate without `CAL_MATRIX`, corners that do not span a plane, a
/// channel index outside the analog channels ([`Error::InvalidValue`]); analog data of the
/// wrong size ([`Error::ShapeMismatch`]); invalid settings.
///
/// Checked against ezc3d 1.7.2's force-platform filter on files it wrote
/// (`tests/python/test_c3d_ezc3d.py`) and on other labs' files, the Kistler correction
/// included (`tests/python/test_c3d_samples_ezc3d.py`), and against closed forms
/// (`tests/rust/c3d.rs`, `io::c3d::tests`).
pub fn force_plate_outputs_with(
    data: &C3dData,
    settings: &ForcePlateSettings,
) -> Result<Vec<PlateOutput>> {
    settings.validate()?;
    let a = &data.analog;
    let nc = a.n_channels();
    let ns = a.n_samples();
    if Some(a.data.len()) != ns.checked_mul(nc) {
        return Err(Error::shape(
            "analog data",
            format!("{ns} samples x {nc} channels"),
            format!("{} values", a.data.len()),
        ));
    }
    let point_per_metre = per_metre(&data.markers.original_units).unwrap_or(1000.0);
    data.force_plates
        .iter()
        .enumerate()
        .map(|(k, plate)| plate_output(data, k + 1, plate, point_per_metre, settings))
        .collect()
}

type V3 = [f64; 3];

fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn add(a: V3, b: V3) -> V3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

fn normalized(a: V3) -> Option<V3> {
    let n = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
    (n.is_finite() && n > 1e-12).then(|| [a[0] / n, a[1] / n, a[2] / n])
}

/// `R v` with `r[i][j]` = lab component `i` of plate axis `j`.
fn rotate(r: &[[f64; 3]; 3], v: V3) -> V3 {
    [
        r[0][0] * v[0] + r[0][1] * v[1] + r[0][2] * v[2],
        r[1][0] * v[0] + r[1][1] * v[1] + r[1][2] * v[2],
        r[2][0] * v[0] + r[2][1] * v[1] + r[2][2] * v[2],
    ]
}

/// Plate-to-lab rotation and surface centre from the corners.
fn plate_frame(k: usize, corners: &[[f64; 3]; 4]) -> Result<([[f64; 3]; 3], V3)> {
    let [c1, c2, c3, c4] = *corners;
    let degenerate = || {
        Error::invalid(
            format!("force plate {k} CORNERS"),
            "four corners spanning a plane (corner 1 in the +x+y quadrant, then -x+y, -x-y, +x-y)",
            format!("{corners:?}"),
        )
    };
    let x = sub(c1, c2);
    let y0 = sub(c1, c4);
    let z = cross(x, y0);
    let y = cross(z, x);
    let (x, y, z) = match (normalized(x), normalized(y), normalized(z)) {
        (Some(x), Some(y), Some(z)) => (x, y, z),
        _ => return Err(degenerate()),
    };
    let r = [[x[0], y[0], z[0]], [x[1], y[1], z[1]], [x[2], y[2], z[2]]];
    let mut centre = [0.0; 3];
    for c in [c1, c2, c3, c4] {
        for (m, v) in centre.iter_mut().zip(c) {
            *m += v / 4.0;
        }
    }
    Ok((r, centre))
}

/// Factor from a moment channel's unit to N m (`None`: not a unit rea recognises).
fn moment_unit_to_si(unit: &str) -> Option<f64> {
    let u: String = unit
        .chars()
        .filter(|c| !matches!(c, ' ' | '.' | '*' | '·' | '-' | '_'))
        .collect::<String>()
        .to_ascii_lowercase();
    match u.as_str() {
        "nmm" | "mmn" => Some(1e-3),
        "ncm" | "cmn" => Some(1e-2),
        "nm" | "mn" => Some(1.0),
        _ => None,
    }
}

/// Plate `k`'s (1-based) output: its checked set-up ([`plate_setup`]) applied to every
/// analog sample ([`PlateSetup::sample`]).
fn plate_output(
    data: &C3dData,
    k: usize,
    plate: &ForcePlate,
    point_per_metre: f64,
    settings: &ForcePlateSettings,
) -> Result<PlateOutput> {
    let setup = plate_setup(data, k, plate, point_per_metre)?;
    let a = &data.analog;
    let nc = a.n_channels();
    let ns = a.n_samples();
    let mut out = PlateOutput {
        plate: k,
        plate_type: plate.plate_type,
        time: a.time.clone(),
        force: Vec::with_capacity(3 * ns),
        moment_at_centre: Vec::with_capacity(3 * ns),
        moment_at_lab_origin: Vec::with_capacity(3 * ns),
        cop: Vec::with_capacity(3 * ns),
        free_moment: Vec::with_capacity(3 * ns),
        centre: setup.centre,
        lab_from_plate: setup.r,
    };
    let mut ch = [0.0f64; 8];
    for row in a.data.chunks_exact(nc.max(1)).take(ns) {
        for (slot, &c) in ch.iter_mut().zip(&plate.channels) {
            *slot = row.get(c).copied().unwrap_or(f64::NAN);
        }
        setup.sample(&ch, settings.cop_min_force, &mut out);
    }
    Ok(out)
}

/// What turns one plate's channels into lab-frame outputs.
struct PlateSetup {
    plate_type: i32,
    /// Plate-to-lab rotation and the surface centre (lab frame, m).
    r: [[f64; 3]; 3],
    centre: V3,
    /// The sensor origin relative to the surface centre, plate axes (z down into the
    /// plate: an ORIGIN with positive z is flipped).
    o: V3,
    /// Type 4's calibration matrix.
    cal: Option<[[f64; 6]; 6]>,
    /// Moment channels to N m.
    moment_scale: [f64; 3],
    /// Type 3's COP correction (coefficients for lengths in metres).
    cop_poly: Option<[f64; 12]>,
}

/// Checks plate `k` (a type rea computes, enough channels, all of them analog channels,
/// type 4 with a calibration matrix, corners spanning a plane, a finite origin) and
/// gathers its set-up; moment channels of type 2 are scaled to N m by their own units
/// when named, else by the point unit (`point_per_metre`).
fn plate_setup(
    data: &C3dData,
    k: usize,
    plate: &ForcePlate,
    point_per_metre: f64,
) -> Result<PlateSetup> {
    let Some(n_signals) = channels_needed(plate.plate_type).filter(|_| plate.plate_type != 1)
    else {
        return Err(Error::Unsupported {
            what: format!(
                "force plate {k}: FORCE_PLATFORM:TYPE {} (rea computes types 2, 3 and 4)",
                plate.plate_type
            ),
        });
    };
    let a = &data.analog;
    let nc = a.n_channels();
    if plate.channels.len() < n_signals {
        return Err(Error::invalid(
            format!("force plate {k} channels"),
            format!("{n_signals} analog channels for type {}", plate.plate_type),
            plate.channels.len(),
        ));
    }
    if let Some(&bad) = plate.channels.iter().find(|&&c| c >= nc) {
        return Err(Error::invalid(
            format!("force plate {k} channels"),
            format!("0-based indices below the {nc} analog channels"),
            bad,
        ));
    }
    let cal = match (plate.plate_type, plate.cal_matrix) {
        (4, None) => {
            return Err(Error::invalid(
                format!("force plate {k} CAL_MATRIX"),
                "a 6x6 calibration matrix (type 4 needs one)",
                "none in the file",
            ));
        }
        (_, c) => c,
    };
    let (r, centre) = plate_frame(k, &plate.corners)?;
    let mut o = plate.origin;
    if o[2] > 0.0 {
        o = [-o[0], -o[1], -o[2]];
    }
    if o.iter().any(|v| !v.is_finite()) {
        return Err(Error::invalid(
            format!("force plate {k} ORIGIN"),
            "finite numbers",
            format!("{:?}", plate.origin),
        ));
    }
    let default_moment = 1.0 / point_per_metre;
    let moment_scale: [f64; 3] = std::array::from_fn(|i| {
        if plate.plate_type == 2 {
            plate
                .channels
                .get(3 + i)
                .and_then(|&c| a.units.get(c))
                .and_then(|u| moment_unit_to_si(u))
                .unwrap_or(default_moment)
        } else {
            default_moment
        }
    });
    Ok(PlateSetup {
        plate_type: plate.plate_type,
        r,
        centre,
        o,
        cal,
        moment_scale,
        cop_poly: plate.cop_poly.filter(|_| plate.plate_type == 3),
    })
}

/// Kistler's COP correction `(dx, dy)` at the uncorrected COP `(x, y)` (plate frame) for
/// the coefficients `p` (see the [module docs](self)); the corrected COP is `(x - dx, y - dy)`.
fn cop_correction(p: &[f64; 12], x: f64, y: f64) -> (f64, f64) {
    let (x2, y2) = (x * x, y * y);
    let (x4, y4) = (x2 * x2, y2 * y2);
    let dx = (p[0] * y4 + p[1] * y2 + p[2]) * x2 * x + (p[3] * y4 + p[4] * y2 + p[5]) * x;
    let dy = (p[6] * x4 + p[7] * x2 + p[8]) * y2 * y + (p[9] * x4 + p[10] * x2 + p[11]) * y;
    (dx, dy)
}

impl PlateSetup {
    /// One sample `ch` (the plate's channels in order): force and moment about the
    /// surface centre in plate axes (type 3 from its eight signals, types 2 and 4 from
    /// six, type 4 through its calibration), appended to `out` in the lab frame with the
    /// moment about the lab origin and, where |Fz| >= `thr`, the centre of pressure and
    /// free moment (NaN otherwise).
    fn sample(&self, ch: &[f64; 8], thr: f64, out: &mut PlateOutput) {
        let (r, centre, o) = (&self.r, self.centre, self.o);
        let (f, m_c) = if self.plate_type == 3 {
            let [fx12, fx34, fy14, fy23, fz1, fz2, fz3, fz4] = *ch;
            let (a_, b_, az0) = (o[0], o[1], o[2]);
            let f = [fx12 + fx34, fy14 + fy23, fz1 + fz2 + fz3 + fz4];
            let m = [
                b_ * (fz1 + fz2 - fz3 - fz4),
                a_ * (fz2 + fz3 - fz1 - fz4),
                b_ * (fx34 - fx12) + a_ * (fy14 - fy23),
            ];
            (f, add(m, cross(f, [0.0, 0.0, az0])))
        } else {
            let mut v = [ch[0], ch[1], ch[2], ch[3], ch[4], ch[5]];
            if let (4, Some(c)) = (self.plate_type, self.cal.as_ref()) {
                let raw = v;
                for (vi, row) in v.iter_mut().zip(c) {
                    *vi = row.iter().zip(&raw).map(|(a, b)| a * b).sum();
                }
            }
            let f = [v[0], v[1], v[2]];
            let m = [
                v[3] * self.moment_scale[0],
                v[4] * self.moment_scale[1],
                v[5] * self.moment_scale[2],
            ];
            (f, add(m, cross(f, o)))
        };
        let force = rotate(r, f);
        let mc = rotate(r, m_c);
        out.force.extend_from_slice(&force);
        out.moment_at_centre.extend_from_slice(&mc);
        out.moment_at_lab_origin
            .extend_from_slice(&add(mc, cross(centre, force)));
        if f[2].abs() >= thr && f[2] != 0.0 {
            let (x, y) = (-m_c[1] / f[2], m_c[0] / f[2]);
            let (dx, dy) = self
                .cop_poly
                .as_ref()
                .map_or((0.0, 0.0), |p| cop_correction(p, x, y));
            let cop = [x - dx, y - dy, 0.0];
            let tz = m_c[2] + f[0] * cop[1] - f[1] * cop[0];
            out.cop.extend_from_slice(&add(rotate(r, cop), centre));
            out.free_moment
                .extend_from_slice(&rotate(r, [0.0, 0.0, tz]));
        } else {
            out.cop.extend_from_slice(&[f64::NAN; 3]);
            out.free_moment.extend_from_slice(&[f64::NAN; 3]);
        }
    }
}
