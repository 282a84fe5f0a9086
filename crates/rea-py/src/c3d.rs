//! C3D files: `rea.read_c3d`, `rea.write_c3d` and the C3D-to-OpenSim conversion of
//! `rea.C3dData.to_grf` (the core's `grf_table` / `grf_external_loads`, as `rea convert`).
//!
//! Reading returns a dict of float64 arrays (the facade makes a `rea.C3dData` of it).
//! Writing and the conversion read the attributes of a `rea.C3dData`-like object back into a
//! core `C3dData`, so what is written is what the Python object holds (edited or built
//! from arrays), checked by the core writer (`c3d_bytes`).

use std::path::PathBuf;

use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use rea_core::Error;
use rea_core::io::c3d::{
    Analogs, C3dData, Event, ForcePlate, ForcePlateSettings, PlateOutput, PointStorage, Processor,
    WriteOptions, force_plate_outputs_with, grf_external_loads, grf_table, read_c3d,
    write_c3d_with,
};
use rea_core::io::trc::Markers;

use crate::convert::{self, fmt_shape};
use crate::errors::to_py;
use crate::files::{loads_to_dict, table_to_dict};
use crate::model::guard;

fn plate_dict<'py>(py: Python<'py>, p: &ForcePlate) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("plate_type", p.plate_type)?;
    d.set_item(
        "corners",
        convert::array(py, &[4, 3], p.corners.iter().flatten().copied().collect())?,
    )?;
    d.set_item("origin", convert::vector(py, p.origin.to_vec()))?;
    d.set_item("channels", p.channels.clone())?;
    match &p.cal_matrix {
        Some(c) => d.set_item(
            "cal_matrix",
            convert::array(py, &[6, 6], c.iter().flatten().copied().collect())?,
        )?,
        None => d.set_item("cal_matrix", py.None())?,
    }
    match &p.cop_poly {
        Some(c) => d.set_item("cop_poly", convert::vector(py, c.to_vec()))?,
        None => d.set_item("cop_poly", py.None())?,
    }
    Ok(d)
}

fn output_into<'py>(py: Python<'py>, d: &Bound<'py, PyDict>, o: &PlateOutput) -> PyResult<()> {
    let n = o.n_samples();
    d.set_item("time", convert::vector(py, o.time.clone()))?;
    for (key, v) in [
        ("force", &o.force),
        ("moment_at_centre", &o.moment_at_centre),
        ("moment_at_lab_origin", &o.moment_at_lab_origin),
        ("cop", &o.cop),
        ("free_moment", &o.free_moment),
    ] {
        d.set_item(key, convert::array(py, &[n, 3], v.clone())?)?;
    }
    d.set_item("centre", convert::vector(py, o.centre.to_vec()))?;
    d.set_item(
        "lab_from_plate",
        convert::array(
            py,
            &[3, 3],
            o.lab_from_plate.iter().flatten().copied().collect(),
        )?,
    )?;
    Ok(())
}

/// `rea.read_c3d`: everything of [`C3dData`] plus, with `force_plates`, the lab-frame
/// outputs of each plate (merged into its dict).
#[pyfunction]
#[pyo3(signature = (path, force_plates = true, cop_min_force = 10.0))]
pub fn _read_c3d<'py>(
    py: Python<'py>,
    path: PathBuf,
    force_plates: bool,
    cop_min_force: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let settings = ForcePlateSettings { cop_min_force };
    let (c, outputs) = py.detach(|| {
        guard(|| {
            settings.validate()?;
            let c = read_c3d(&path)?;
            let outputs = if force_plates {
                Some(force_plate_outputs_with(&c, &settings)?)
            } else {
                None
            };
            Ok((c, outputs))
        })
    })?;
    let m = &c.markers;
    let (nf, np) = (m.n_frames(), m.n_markers());
    let d = PyDict::new(py);
    d.set_item(
        "points",
        convert::array(py, &[nf, np, 3], m.positions.clone())?,
    )?;
    d.set_item(
        "residuals",
        convert::array(py, &[nf, np], c.residuals.clone())?,
    )?;
    d.set_item("point_labels", m.names.clone())?;
    d.set_item("point_rate", m.rate)?;
    d.set_item("point_time", convert::vector(py, m.time.clone()))?;
    d.set_item("first_frame", m.frame_numbers.first().copied().unwrap_or(1))?;
    d.set_item("point_units", &m.original_units)?;
    let a = &c.analog;
    d.set_item(
        "analogs",
        convert::array(py, &[a.n_samples(), a.n_channels()], a.data.clone())?,
    )?;
    d.set_item("analog_labels", a.labels.clone())?;
    d.set_item("analog_units", a.units.clone())?;
    d.set_item("analog_descriptions", a.descriptions.clone())?;
    d.set_item("analog_rate", a.rate)?;
    d.set_item("analog_time", convert::vector(py, a.time.clone()))?;
    let plates = PyList::empty(py);
    for (k, p) in c.force_plates.iter().enumerate() {
        let pd = plate_dict(py, p)?;
        if let Some(o) = outputs.as_ref().and_then(|o| o.get(k)) {
            output_into(py, &pd, o)?;
        }
        plates.append(pd)?;
    }
    d.set_item("force_plates", plates)?;
    let events = PyList::empty(py);
    for e in &c.events {
        let ed = PyDict::new(py);
        ed.set_item("context", &e.context)?;
        ed.set_item("label", &e.label)?;
        ed.set_item("time", e.time)?;
        events.append(ed)?;
    }
    d.set_item("events", events)?;
    Ok(d)
}

fn attr<'py>(obj: &Bound<'py, PyAny>, name: &str) -> PyResult<Bound<'py, PyAny>> {
    obj.getattr(name).map_err(|_| {
        PyTypeError::new_err(format!(
            "expected a rea.C3dData (an object with attribute '{name}'), got {}",
            obj.get_type()
                .name()
                .map(|n| n.to_string())
                .unwrap_or_default()
        ))
    })
}

/// An optional list of strings: `None` is empty.
fn strings(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec<String>> {
    let v = attr(obj, name)?;
    if v.is_none() {
        return Ok(Vec::new());
    }
    v.extract()
        .map_err(|_| PyTypeError::new_err(format!("C3dData.{name} must be a list of str")))
}

fn array_of(
    obj: &Bound<'_, PyAny>,
    name: &str,
    shape: &[Option<usize>],
) -> PyResult<convert::Input> {
    let a = convert::read(&attr(obj, name)?, name)?;
    let ok = a.shape.len() == shape.len()
        && a.shape
            .iter()
            .zip(shape)
            .all(|(got, want)| want.is_none_or(|w| w == *got));
    if !ok {
        let want: Vec<String> = shape
            .iter()
            .map(|s| s.map_or("n".to_string(), |v| v.to_string()))
            .collect();
        return Err(to_py(Error::shape(
            format!("C3dData.{name}"),
            format!("shape ({})", want.join(", ")),
            format!("shape {}", fmt_shape(&a.shape)),
        )));
    }
    Ok(a)
}

fn plate_from_py(p: &Bound<'_, PyAny>, k: usize) -> PyResult<ForcePlate> {
    let what = |f: &str| format!("force_plates[{k}].{f}");
    let plate_type: i32 = attr(p, "plate_type")?
        .extract()
        .map_err(|_| PyTypeError::new_err(format!("{} must be an int", what("plate_type"))))?;
    let c = convert::read(&attr(p, "corners")?, &what("corners"))?;
    if c.shape != [4, 3] {
        return Err(to_py(Error::shape(
            what("corners"),
            "shape (4, 3) (m, lab frame)",
            format!("shape {}", fmt_shape(&c.shape)),
        )));
    }
    let mut corners = [[0.0; 3]; 4];
    for (i, row) in corners.iter_mut().enumerate() {
        row.copy_from_slice(&c.values[3 * i..3 * i + 3]);
    }
    let o = convert::read_vec(&attr(p, "origin")?, &what("origin"), 3)?;
    let channels: Vec<usize> = attr(p, "channels")?.extract().map_err(|_| {
        PyTypeError::new_err(format!(
            "{} must be a list of 0-based analog channel indices",
            what("channels")
        ))
    })?;
    let cal = attr(p, "cal_matrix")?;
    let cal_matrix = if cal.is_none() {
        None
    } else {
        let a = convert::read(&cal, &what("cal_matrix"))?;
        if a.shape != [6, 6] {
            return Err(to_py(Error::shape(
                what("cal_matrix"),
                "shape (6, 6) or None",
                format!("shape {}", fmt_shape(&a.shape)),
            )));
        }
        let mut m = [[0.0; 6]; 6];
        for (i, row) in m.iter_mut().enumerate() {
            row.copy_from_slice(&a.values[6 * i..6 * i + 6]);
        }
        Some(m)
    };
    // Optional, so that objects made before the attribute existed still write.
    let cop_poly = match p.getattr("cop_poly") {
        Ok(c) if !c.is_none() => {
            let v = convert::read_vec(&c, &what("cop_poly"), 12)?;
            Some(std::array::from_fn(|i| v[i]))
        }
        _ => None,
    };
    Ok(ForcePlate {
        plate_type,
        corners,
        origin: [o[0], o[1], o[2]],
        channels,
        cal_matrix,
        cop_poly,
    })
}

/// A core [`C3dData`] from the attributes of a `rea.C3dData`.
fn c3d_from_py(obj: &Bound<'_, PyAny>) -> PyResult<C3dData> {
    let labels = strings(obj, "point_labels")?;
    let np = labels.len();
    let points = array_of(obj, "points", &[None, Some(np), Some(3)])?;
    let nf = points.shape[0];
    let rate: f64 = attr(obj, "point_rate")?.extract()?;
    let first_frame: i64 = attr(obj, "first_frame")?.extract()?;
    let units: String = attr(obj, "point_units")?.extract()?;
    let residuals = {
        let r = attr(obj, "residuals")?;
        if r.is_none() {
            Vec::new()
        } else {
            array_of(obj, "residuals", &[Some(nf), Some(np)])?.values
        }
    };
    // C3D stores no time: frame f is at (f - 1) / rate (what the reader computes).
    let frame_numbers: Vec<i64> = (0..nf as i64).map(|k| first_frame + k).collect();
    let time: Vec<f64> = frame_numbers
        .iter()
        .map(|f| (*f - 1) as f64 / rate)
        .collect();
    let markers = Markers {
        names: labels,
        rate,
        camera_rate: rate,
        time,
        frame_numbers,
        positions: points.values,
        original_units: units,
        orig_data_rate: rate,
        orig_data_start_frame: first_frame,
        orig_num_frames: nf as i64,
        file_name: String::new(),
    };
    let analog_labels = strings(obj, "analog_labels")?;
    let nc = analog_labels.len();
    let analog_rate: f64 = attr(obj, "analog_rate")?.extract()?;
    let analog = if nc == 0 {
        Analogs::empty(analog_rate)
    } else {
        let a = array_of(obj, "analogs", &[None, Some(nc)])?;
        let ns = a.shape[0];
        let t0 = (first_frame - 1) as f64 / rate;
        Analogs {
            labels: analog_labels,
            units: strings(obj, "analog_units")?,
            descriptions: strings(obj, "analog_descriptions")?,
            rate: analog_rate,
            time: (0..ns).map(|k| t0 + k as f64 / analog_rate).collect(),
            data: a.values,
        }
    };
    let mut force_plates = Vec::new();
    for (k, p) in attr(obj, "force_plates")?.try_iter()?.enumerate() {
        force_plates.push(plate_from_py(&p?, k)?);
    }
    let mut events = Vec::new();
    for (k, e) in attr(obj, "events")?.try_iter()?.enumerate() {
        let e = e?;
        let s = |f: &str| -> PyResult<String> {
            attr(&e, f)?
                .extract()
                .map_err(|_| PyTypeError::new_err(format!("events[{k}].{f} must be a str")))
        };
        events.push(Event {
            context: s("context")?,
            label: s("label")?,
            time: attr(&e, "time")?.extract()?,
        });
    }
    Ok(C3dData {
        markers,
        residuals,
        analog,
        force_plates,
        events,
    })
}

/// `rea.write_c3d`: writes a `rea.C3dData` (atomically).
#[pyfunction]
#[pyo3(signature = (path, data, processor = "intel", integer = false))]
pub fn _write_c3d(
    py: Python<'_>,
    path: PathBuf,
    data: &Bound<'_, PyAny>,
    processor: &str,
    integer: bool,
) -> PyResult<()> {
    let processor = match processor.to_ascii_lowercase().as_str() {
        "intel" => Processor::Intel,
        "dec" => Processor::Dec,
        "mips" => Processor::Mips,
        _ => {
            return Err(to_py(Error::invalid(
                "processor",
                "'intel', 'dec' or 'mips'",
                format!("'{processor}'"),
            )));
        }
    };
    let options = WriteOptions {
        processor,
        storage: if integer {
            PointStorage::Integer
        } else {
            PointStorage::Float
        },
    };
    let c = c3d_from_py(data)?;
    Ok(py.detach(|| guard(|| Ok(write_c3d_with(&path, &c, &options)?)))?)
}

/// `rea.C3dData.to_grf`: the plates as an OpenSim GRF table and the ExternalLoads naming
/// its columns (`bodies[k]` for plate k + 1, `None` = placeholder `plate{k+1}`).
#[pyfunction]
#[pyo3(signature = (data, bodies, cop_min_force = 10.0, datafile = None))]
pub fn _c3d_grf<'py>(
    py: Python<'py>,
    data: &Bound<'py, PyAny>,
    bodies: Vec<Option<String>>,
    cop_min_force: f64,
    datafile: Option<String>,
) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyDict>)> {
    let c = c3d_from_py(data)?;
    if bodies.len() > c.force_plates.len() {
        return Err(to_py(Error::shape(
            "bodies",
            format!(
                "at most one body per force plate ({})",
                c.force_plates.len()
            ),
            format!("{} bodies", bodies.len()),
        )));
    }
    let settings = ForcePlateSettings { cop_min_force };
    let (table, loads) = py.detach(|| {
        guard(|| {
            let outputs = force_plate_outputs_with(&c, &settings)?;
            let table = grf_table(&outputs)?;
            let loads = grf_external_loads(&outputs, &bodies, datafile.as_deref());
            Ok((table, loads))
        })
    })?;
    Ok((table_to_dict(py, &table)?, loads_to_dict(py, &loads)?))
}
