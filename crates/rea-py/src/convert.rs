//! numpy <-> Rust conversion. Inputs: anything numpy can turn into a real array (lists,
//! float32, int, non-contiguous or negative-stride views, pandas objects) is copied into a
//! row-major `Vec<f64>`; complex, boolean, string and object arrays are a `TypeError`.
//! Strides are handled by reading through `as_array()` (never `as_matrix()`, which panics
//! on negative strides). Outputs are fresh C-contiguous float64 arrays.

use numpy::{PyArray1, PyArrayDyn, PyArrayMethods};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::PyModule;
use rea_core::Error;

use crate::errors::to_py;

/// A real array read from Python: shape and row-major values.
pub struct Input {
    pub shape: Vec<usize>,
    pub values: Vec<f64>,
}

static NUMPY: PyOnceLock<Py<PyModule>> = PyOnceLock::new();

fn numpy(py: Python<'_>) -> PyResult<&Bound<'_, PyModule>> {
    NUMPY
        .get_or_try_init(py, || py.import("numpy").map(Bound::unbind))
        .map(|m| m.bind(py))
}

/// numpy-style shape text: `(3,)`, `(2, 3)`, `()`.
pub fn fmt_shape(shape: &[usize]) -> String {
    match shape {
        [n] => format!("({n},)"),
        _ => format!(
            "({})",
            shape
                .iter()
                .map(|n| n.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

fn read_f64(arr: &Bound<'_, PyArrayDyn<f64>>, what: &str) -> PyResult<Input> {
    let ro = arr
        .try_readonly()
        .map_err(|e| PyTypeError::new_err(format!("{what}: cannot read the array: {e}")))?;
    let view = ro.as_array();
    Ok(Input {
        shape: view.shape().to_vec(),
        values: view.iter().copied().collect(),
    })
}

/// Reads any real array-like as float64 (copying; see the module docs).
pub fn read(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Input> {
    if let Ok(arr) = obj.cast::<PyArrayDyn<f64>>() {
        return read_f64(arr, what);
    }
    let py = obj.py();
    let np = numpy(py)?;
    let arr = match np.call_method1("asarray", (obj,)) {
        Ok(a) => a,
        Err(e) if e.is_instance_of::<pyo3::exceptions::PyValueError>(py) => {
            return Err(to_py(Error::shape(
                what,
                "a rectangular array of numbers",
                format!("{} ({})", type_name(obj), e.value(py)),
            )));
        }
        Err(e) => {
            return Err(PyTypeError::new_err(format!(
                "{what} must be an array of real numbers (float64), got {} ({})",
                type_name(obj),
                e.value(py)
            )));
        }
    };
    let dtype = arr.getattr("dtype")?;
    let kind: String = dtype.getattr("kind")?.extract()?;
    if !matches!(kind.as_str(), "f" | "i" | "u") {
        return Err(PyTypeError::new_err(format!(
            "{what} must be an array of real numbers convertible to float64, got {} with dtype {}",
            type_name(obj),
            dtype.str()?
        )));
    }
    let converted = arr.call_method1("astype", ("float64",))?;
    let arr = converted
        .cast::<PyArrayDyn<f64>>()
        .map_err(|e| PyTypeError::new_err(format!("{what}: {e}")))?;
    read_f64(arr, what)
}

fn type_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "object".into())
}

/// Reads a vector of exactly `n` finite values (shape `(n,)`).
pub fn read_vec(obj: &Bound<'_, PyAny>, what: &str, n: usize) -> PyResult<Vec<f64>> {
    let a = read(obj, what)?;
    if a.shape != [n] {
        return Err(to_py(Error::shape(
            what,
            format!("shape ({n},)"),
            format!("shape {}", fmt_shape(&a.shape)),
        )));
    }
    rea_core::error::check_finite(what, &a.values).map_err(to_py)?;
    Ok(a.values)
}

/// Reads a 3-vector.
pub fn read_vec3(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<rea_core::spatial::Vec3> {
    let v = read_vec(obj, what, 3)?;
    Ok(rea_core::spatial::Vec3::new(v[0], v[1], v[2]))
}

/// A new float64 array of `shape` from row-major `values`.
pub fn array<'py>(
    py: Python<'py>,
    shape: &[usize],
    values: Vec<f64>,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    PyArray1::from_vec(py, values).reshape(shape.to_vec())
}

/// A new float64 vector.
pub fn vector<'py>(py: Python<'py>, values: Vec<f64>) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_vec(py, values)
}

/// A faer matrix as a new (rows, cols) float64 array.
pub fn matrix<'py>(
    py: Python<'py>,
    m: faer::MatRef<'_, f64>,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let (r, c) = (m.nrows(), m.ncols());
    let mut v = Vec::with_capacity(r * c);
    for i in 0..r {
        for j in 0..c {
            v.push(m[(i, j)]);
        }
    }
    array(py, &[r, c], v)
}
