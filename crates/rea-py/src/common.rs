//! Helpers shared by the function bindings: settings through serde (JSON text made by the
//! Python facade), JSON values to Python objects, per-frame 3-vectors, array arguments of a
//! fixed shape.

use numpy::{PyArray1, PyArrayDyn};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::PyModule;
use rea_core::Error;
use rea_core::model::{Model, SegmentId};
use serde::de::DeserializeOwned;

use crate::convert::{self, fmt_shape};
use crate::errors::{IntoPyResult, to_py};

static JSON: PyOnceLock<Py<PyModule>> = PyOnceLock::new();

/// Deserializes settings from a JSON object. An unknown key or a value of the wrong type is
/// [`Error::Settings`] naming the key (found by deserializing the keys one at a time).
pub fn settings_from_json<T: DeserializeOwned>(json: &str, what: &str) -> rea_core::Result<T> {
    let value: serde_json::Value = serde_json::from_str(json).map_err(|e| Error::Settings {
        name: what.into(),
        msg: format!("not valid JSON: {e}"),
    })?;
    let serde_json::Value::Object(map) = value else {
        return Err(Error::Settings {
            name: what.into(),
            msg: "must be a mapping of setting names to values".into(),
        });
    };
    match serde_json::from_value::<T>(serde_json::Value::Object(map.clone())) {
        Ok(v) => Ok(v),
        Err(err) => {
            for (k, v) in &map {
                let mut one = serde_json::Map::new();
                one.insert(k.clone(), v.clone());
                if let Err(e) = serde_json::from_value::<T>(serde_json::Value::Object(one)) {
                    return Err(Error::Settings {
                        name: k.clone(),
                        msg: e.to_string(),
                    });
                }
            }
            Err(Error::Settings {
                name: what.into(),
                msg: err.to_string(),
            })
        }
    }
}

/// A JSON value as the Python object `json.loads` makes of it (NaN was written as null).
pub fn json_to_py<'py>(py: Python<'py>, value: &serde_json::Value) -> PyResult<Bound<'py, PyAny>> {
    let json = JSON
        .get_or_try_init(py, || py.import("json").map(Bound::unbind))?
        .bind(py);
    let text = serde_json::to_string(value).map_err(|e| {
        to_py(Error::invalid(
            "result",
            "serializable values",
            e.to_string(),
        ))
    })?;
    json.call_method1("loads", (text,))
}

/// Serializes `value` to a Python object through JSON.
pub fn to_py_object<'py, T: serde::Serialize>(
    py: Python<'py>,
    value: &T,
) -> PyResult<Bound<'py, PyAny>> {
    let v = serde_json::to_value(value).map_err(|e| {
        to_py(Error::invalid(
            "result",
            "serializable values",
            e.to_string(),
        ))
    })?;
    json_to_py(py, &v)
}

/// (n, 3) array of per-frame 3-vectors.
pub fn vec3s<'py>(py: Python<'py>, v: &[[f64; 3]]) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    convert::array(py, &[v.len(), 3], v.iter().flatten().copied().collect())
}

/// (n, 6) array of per-frame 6-vectors.
pub fn vec6s<'py>(py: Python<'py>, v: &[[f64; 6]]) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    convert::array(py, &[v.len(), 6], v.iter().flatten().copied().collect())
}

/// A bool vector as a numpy bool array.
pub fn bools<'py>(py: Python<'py>, v: &[bool]) -> Bound<'py, PyArray1<bool>> {
    PyArray1::from_vec(py, v.to_vec())
}

/// Reads an array of exactly `shape` (any values, NaN allowed).
pub fn read_shape(
    obj: &Bound<'_, PyAny>,
    what: &str,
    shape: &[usize],
    desc: &str,
) -> PyResult<Vec<f64>> {
    let a = convert::read(obj, what)?;
    if a.shape != shape {
        return Err(to_py(Error::shape(
            what,
            format!("shape {} ({desc})", fmt_shape(shape)),
            format!("shape {}", fmt_shape(&a.shape)),
        )));
    }
    Ok(a.values)
}

/// Reads (n, 3) per-frame 3-vectors.
pub fn read_vec3s(obj: &Bound<'_, PyAny>, what: &str, n: usize) -> PyResult<Vec<[f64; 3]>> {
    let v = read_shape(obj, what, &[n, 3], "n_frames x 3")?;
    Ok(v.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect())
}

/// A segment given by name or index.
pub fn segment_arg(model: &Model, obj: &Bound<'_, PyAny>) -> PyResult<SegmentId> {
    if let Ok(name) = obj.extract::<String>() {
        return model.segment_id(&name).py();
    }
    let i: usize = obj.extract().map_err(|_| {
        pyo3::exceptions::PyTypeError::new_err("a segment is given by name (str) or index (int)")
    })?;
    if i >= model.n_segments() {
        return Err(pyo3::exceptions::PyIndexError::new_err(format!(
            "segment index {i} out of range (the model has {} segments)",
            model.n_segments()
        )));
    }
    Ok(SegmentId(i))
}
