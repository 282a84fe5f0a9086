//! One Python exception per `rea_core::Error` variant, all under `rea.ReaError`.
//!
//! The classes are made at module import with `type(name, bases, dict)` so that they can
//! subclass both `ReaError` and a builtin (`ValueError`, `KeyError`), which pyo3's
//! `create_exception!` cannot. `ReaError.__str__` is `BaseException.__str__`, so that
//! `UnknownNameError` (also a `KeyError`) prints its message without `KeyError`'s quotes.
//! I/O errors become the builtin `OSError` subclass for their errno (`FileNotFoundError`,
//! `PermissionError`, ...) with `filename` set.

use pyo3::exceptions::{PyBaseException, PyException, PyKeyError, PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PyTuple, PyType};
use rea_core::Error;

/// The exception classes (made once per interpreter).
pub struct Exceptions {
    pub base: Py<PyType>,
    pub shape: Py<PyType>,
    pub unknown_name: Py<PyType>,
    pub duplicate_name: Py<PyType>,
    pub invalid_value: Py<PyType>,
    pub model: Py<PyType>,
    pub parse: Py<PyType>,
    pub xml: Py<PyType>,
    pub unsupported: Py<PyType>,
    pub settings: Py<PyType>,
    pub numerical: Py<PyType>,
}

static EXCEPTIONS: PyOnceLock<Exceptions> = PyOnceLock::new();

fn make_class(
    py: Python<'_>,
    name: &str,
    bases: Vec<Bound<'_, PyType>>,
    doc: &str,
    extra: &[(&str, Bound<'_, PyAny>)],
) -> PyResult<Py<PyType>> {
    let dict = PyDict::new(py);
    dict.set_item("__module__", "rea")?;
    dict.set_item("__doc__", doc)?;
    for (k, v) in extra {
        dict.set_item(*k, v)?;
    }
    let bases = PyTuple::new(py, bases)?;
    let class = py.get_type::<PyType>().call1((name, bases, dict))?;
    Ok(class.cast_into::<PyType>()?.unbind())
}

fn build(py: Python<'_>) -> PyResult<Exceptions> {
    let exc = py.get_type::<PyException>();
    let value = py.get_type::<PyValueError>();
    let key = py.get_type::<PyKeyError>();
    let plain_str = py.get_type::<PyBaseException>().getattr("__str__")?;
    let base = make_class(
        py,
        "ReaError",
        vec![exc],
        "Base class of every error raised by rea (except I/O errors, which are OSError).",
        &[("__str__", plain_str)],
    )?;
    let b = base.bind(py).clone();
    let sub = |name: &str, also: Option<&Bound<'_, PyType>>, doc: &str| {
        let mut bases = vec![b.clone()];
        if let Some(t) = also {
            bases.push(t.clone());
        }
        make_class(py, name, bases, doc, &[])
    };
    Ok(Exceptions {
        shape: sub(
            "ShapeError",
            Some(&value),
            "An array had the wrong shape. Attributes: what, expected, got.",
        )?,
        unknown_name: sub(
            "UnknownNameError",
            Some(&key),
            "A segment, coordinate, marker, joint or column name was not found. \
             Attributes: kind, name.",
        )?,
        duplicate_name: sub(
            "DuplicateNameError",
            Some(&value),
            "A name appeared twice where names must be unique. Attributes: kind, name.",
        )?,
        invalid_value: sub(
            "InvalidValueError",
            Some(&value),
            "A number was NaN, infinite or out of range. Attributes: what, expected, got.",
        )?,
        model: sub(
            "ModelError",
            Some(&value),
            "A model could not be built (bad tree, bad inertia, ...).",
        )?,
        parse: sub(
            "ParseError",
            Some(&value),
            "A text file could not be parsed. Attributes: path, line, column (1-based, 0 = unknown).",
        )?,
        xml: sub(
            "XmlError",
            Some(&value),
            "An XML element could not be used. Attributes: path, element (element path).",
        )?,
        unsupported: sub(
            "UnsupportedError",
            Some(&value),
            "A feature rea does not support was requested (e.g. a URDF floating joint).",
        )?,
        settings: sub(
            "SettingsError",
            Some(&value),
            "Invalid settings. Attribute: name.",
        )?,
        numerical: sub(
            "NumericalError",
            None,
            "A numerical method failed (e.g. a mass matrix that is not positive definite).",
        )?,
        base,
    })
}

/// The exception classes, made on first use.
pub fn exceptions(py: Python<'_>) -> PyResult<&Exceptions> {
    EXCEPTIONS.get_or_try_init(py, || build(py))
}

/// Adds the classes to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    let e = exceptions(py)?;
    for class in [
        &e.base,
        &e.shape,
        &e.unknown_name,
        &e.duplicate_name,
        &e.invalid_value,
        &e.model,
        &e.parse,
        &e.xml,
        &e.unsupported,
        &e.settings,
        &e.numerical,
    ] {
        let class = class.bind(py);
        m.add(class.name()?, class)?;
    }
    Ok(())
}

fn raise(
    py: Python<'_>,
    class: &Py<PyType>,
    msg: String,
    attrs: &[(&str, Bound<'_, PyAny>)],
) -> PyResult<PyErr> {
    let value = class.bind(py).call1((msg,))?;
    for (k, v) in attrs {
        value.setattr(*k, v)?;
    }
    Ok(PyErr::from_value(value))
}

fn os_error(py: Python<'_>, path: &std::path::Path, source: &std::io::Error) -> PyResult<PyErr> {
    let filename = path.display().to_string();
    let errno = match source.raw_os_error() {
        Some(n) => n,
        None => match source.kind() {
            std::io::ErrorKind::NotFound => 2,          // ENOENT
            std::io::ErrorKind::PermissionDenied => 13, // EACCES
            std::io::ErrorKind::AlreadyExists => 17,    // EEXIST
            _ => 0,
        },
    };
    // OSError(errno, strerror, filename) returns the subclass for errno.
    // Rust appends " (os error N)" to the OS message; Python shows errno itself.
    let text = source.to_string();
    let msg = match source.raw_os_error() {
        Some(n) => text
            .strip_suffix(&format!(" (os error {n})"))
            .unwrap_or(&text)
            .to_string(),
        None => text,
    };
    let value = if errno != 0 {
        py.get_type::<PyOSError>().call1((errno, msg, filename))?
    } else {
        py.get_type::<PyOSError>()
            .call1((format!("{filename}: {msg}"),))?
    };
    Ok(PyErr::from_value(value))
}

fn convert(py: Python<'_>, err: &Error) -> PyResult<PyErr> {
    let e = exceptions(py)?;
    let msg = err.to_string();
    let s = |v: &str| v.into_pyobject(py).map(|o| o.into_any());
    match err {
        Error::ShapeMismatch {
            what,
            expected,
            got,
        } => raise(
            py,
            &e.shape,
            msg,
            &[
                ("what", s(what)?),
                ("expected", s(expected)?),
                ("got", s(got)?),
            ],
        ),
        Error::UnknownName { kind, name, .. } => raise(
            py,
            &e.unknown_name,
            msg,
            &[("kind", s(kind)?), ("name", s(name)?)],
        ),
        Error::DuplicateName { kind, name } => raise(
            py,
            &e.duplicate_name,
            msg,
            &[("kind", s(kind)?), ("name", s(name)?)],
        ),
        Error::InvalidValue {
            what,
            expected,
            got,
        } => raise(
            py,
            &e.invalid_value,
            msg,
            &[
                ("what", s(what)?),
                ("expected", s(expected)?),
                ("got", s(got)?),
            ],
        ),
        Error::Model { .. } => raise(py, &e.model, msg, &[]),
        Error::Parse {
            path, line, column, ..
        } => raise(
            py,
            &e.parse,
            msg,
            &[
                ("path", s(&path.display().to_string())?),
                ("line", line.into_pyobject(py)?.into_any()),
                ("column", column.into_pyobject(py)?.into_any()),
            ],
        ),
        Error::Xml { path, element, .. } => raise(
            py,
            &e.xml,
            msg,
            &[
                ("path", s(&path.display().to_string())?),
                ("element", s(element)?),
            ],
        ),
        Error::Unsupported { .. } => raise(py, &e.unsupported, msg, &[]),
        Error::Settings { name, .. } => raise(py, &e.settings, msg, &[("name", s(name)?)]),
        Error::Numerical { .. } => raise(py, &e.numerical, msg, &[]),
        Error::Io { path, source } => os_error(py, path, source),
        // `Error` is non-exhaustive: a future variant is still a ReaError.
        #[allow(unreachable_patterns)]
        _ => raise(py, &e.base, msg, &[]),
    }
}

/// Converts a core error into the matching Python exception.
pub fn to_py(err: Error) -> PyErr {
    Python::attach(|py| convert(py, &err).unwrap_or_else(|e| e))
}

/// `Result<T, rea_core::Error>` -> `PyResult<T>`.
pub trait IntoPyResult<T> {
    fn py(self) -> PyResult<T>;
}

impl<T> IntoPyResult<T> for rea_core::Result<T> {
    fn py(self) -> PyResult<T> {
        self.map_err(to_py)
    }
}
