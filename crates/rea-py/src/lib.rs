//! pyo3 glue of rea: conversion and error mapping only (the algorithms are in `rea-core`).
//! The module is private (`rea._rea`); users import the facade package `rea`.

mod convert;
mod errors;
mod model;

use pyo3::prelude::*;

#[pymodule]
fn _rea(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    errors::register(m)?;
    m.add_class::<model::PyModel>()?;
    Ok(())
}
