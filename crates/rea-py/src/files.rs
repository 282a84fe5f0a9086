//! Lab file readers and writers: TRC markers, OpenSim storage (.mot/.sto), ground reactions
//! through an ExternalLoads file. Returned as dicts; the facade wraps them.

use std::path::PathBuf;

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use rea_core::Error;
use rea_core::io::external_loads::{ExternalLoads, contacts_from_table};
use rea_core::io::storage::Table;
use rea_core::io::trc::Markers;

use crate::convert::{self, fmt_shape};
use crate::errors::to_py;
use crate::model::guard;

/// `rea.read_trc`.
#[pyfunction]
pub fn _read_trc<'py>(py: Python<'py>, path: PathBuf) -> PyResult<Bound<'py, PyDict>> {
    let m = py.detach(|| guard(|| Ok(Markers::read(&path)?)))?;
    let (n, nm) = (m.n_frames(), m.n_markers());
    let d = PyDict::new(py);
    d.set_item("names", m.names.clone())?;
    d.set_item("rate", m.rate)?;
    d.set_item("camera_rate", m.camera_rate)?;
    d.set_item("time", convert::vector(py, m.time.clone()))?;
    d.set_item("frame_numbers", m.frame_numbers.clone())?;
    d.set_item("positions", convert::array(py, &[n, nm, 3], m.positions)?)?;
    d.set_item("units", m.original_units)?;
    d.set_item("file_name", m.file_name)?;
    Ok(d)
}

/// `rea.read_storage`.
#[pyfunction]
pub fn _read_storage<'py>(py: Python<'py>, path: PathBuf) -> PyResult<Bound<'py, PyDict>> {
    let t = py.detach(|| guard(|| Ok(Table::read(&path)?)))?;
    let (n, c) = (t.n_rows(), t.n_cols());
    let d = PyDict::new(py);
    d.set_item("name", &t.name)?;
    d.set_item("labels", t.labels.clone())?;
    d.set_item("time", convert::vector(py, t.time.clone()))?;
    d.set_item("data", convert::array(py, &[n, c], t.data.clone())?)?;
    d.set_item("in_degrees", t.in_degrees)?;
    d.set_item("metadata", t.metadata.clone())?;
    Ok(d)
}

/// `rea.read_grf`.
#[pyfunction]
pub fn _read_grf<'py>(
    py: Python<'py>,
    mot: PathBuf,
    external_loads: PathBuf,
) -> PyResult<Bound<'py, PyList>> {
    let c = py.detach(|| {
        guard(|| {
            let loads = ExternalLoads::read(&external_loads)?;
            let table = Table::read(&mot)?;
            Ok(contacts_from_table(&loads, &table)?)
        })
    })?;
    let n = c.n_frames();
    let out = PyList::empty(py);
    for k in &c.contacts {
        let d = PyDict::new(py);
        d.set_item("name", &k.name)?;
        d.set_item("body", &k.body)?;
        d.set_item("time", convert::vector(py, c.time.clone()))?;
        d.set_item("force", convert::array(py, &[n, 3], k.force.clone())?)?;
        d.set_item("point", convert::array(py, &[n, 3], k.point.clone())?)?;
        d.set_item("torque", convert::array(py, &[n, 3], k.torque.clone())?)?;
        out.append(d)?;
    }
    Ok(out)
}

/// `rea.write_trc`: positions (n_frames, n_markers, 3) in metres (NaN = missing), written
/// in `units`.
#[pyfunction]
#[pyo3(signature = (path, positions, names, rate, units = "mm", time = None))]
pub fn _write_trc(
    py: Python<'_>,
    path: PathBuf,
    positions: &Bound<'_, PyAny>,
    names: Vec<String>,
    rate: f64,
    units: &str,
    time: Option<&Bound<'_, PyAny>>,
) -> PyResult<()> {
    let a = convert::read(positions, "positions")?;
    let nm = names.len();
    if a.shape.len() != 3 || a.shape[1] != nm || a.shape[2] != 3 {
        return Err(to_py(Error::shape(
            "positions",
            format!("shape (n_frames, {nm}, 3) (one column per name)"),
            format!("shape {}", fmt_shape(&a.shape)),
        )));
    }
    let n = a.shape[0];
    let time = match time.filter(|t| !t.is_none()) {
        Some(t) => convert::read_vec(t, "time", n)?,
        None => (0..n).map(|k| k as f64 / rate).collect(),
    };
    let file_name = path
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let m = Markers {
        names,
        rate,
        camera_rate: rate,
        time,
        frame_numbers: (1..=n as i64).collect(),
        positions: a.values,
        original_units: units.to_string(),
        orig_data_rate: rate,
        orig_data_start_frame: 1,
        orig_num_frames: n as i64,
        file_name,
    };
    let units = units.to_string();
    Ok(py.detach(|| guard(|| Ok(m.write_in(&path, &units)?)))?)
}

/// `rea.write_storage`: a table (n, len(labels)) with its time column.
#[pyfunction]
#[pyo3(signature = (path, time, data, labels, in_degrees = false, name = ""))]
pub fn _write_storage(
    py: Python<'_>,
    path: PathBuf,
    time: &Bound<'_, PyAny>,
    data: &Bound<'_, PyAny>,
    labels: Vec<String>,
    in_degrees: bool,
    name: &str,
) -> PyResult<()> {
    let t = convert::read(time, "time")?;
    if t.shape.len() != 1 {
        return Err(to_py(Error::shape(
            "time",
            "shape (n,)",
            format!("shape {}", fmt_shape(&t.shape)),
        )));
    }
    let n = t.shape[0];
    let d = convert::read(data, "data")?;
    if d.shape != [n, labels.len()] {
        return Err(to_py(Error::shape(
            "data",
            format!("shape ({n}, {}) (len(time), len(labels))", labels.len()),
            format!("shape {}", fmt_shape(&d.shape)),
        )));
    }
    let name = if name.is_empty() {
        path.file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "table".into())
    } else {
        name.to_string()
    };
    let table = Table::new(name, labels, t.values, d.values, in_degrees).map_err(to_py)?;
    Ok(py.detach(|| guard(|| Ok(table.write(&path)?)))?)
}
