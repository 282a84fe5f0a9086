//! `rea.scale`: OpenSim's ScaleTool (rea_core::scale), results as a dict for the facade.

use std::path::PathBuf;

use pyo3::prelude::*;
use pyo3::types::PyDict;
use rea_core::io::scale_setup::ScaleSetup;
use rea_core::scale::{ScaleOptions, scale, write_outputs};

use crate::convert;
use crate::model::guard;

/// `rea.scale`.
#[pyfunction]
#[pyo3(signature = (setup, out, model = None, static_trial = None, mass = None))]
pub fn _scale<'py>(
    py: Python<'py>,
    setup: PathBuf,
    out: PathBuf,
    model: Option<PathBuf>,
    static_trial: Option<PathBuf>,
    mass: Option<f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let (r, files) = py.detach(|| {
        guard(|| {
            let s = ScaleSetup::read(&setup)?;
            let options = ScaleOptions {
                model,
                static_trial,
                mass,
                ..Default::default()
            };
            let r = scale(&s, &options)?;
            let files = write_outputs(&s, &r, &out)?;
            Ok((r, files))
        })
    })?;
    let d = PyDict::new(py);
    let factors = PyDict::new(py);
    for (b, f) in &r.factors {
        factors.set_item(b, convert::vector(py, f.to_vec()))?;
    }
    d.set_item("factors", factors)?;
    let m = PyDict::new(py);
    for rep in &r.measurements {
        m.set_item(&rep.name, rep.factor)?;
    }
    d.set_item("measurements", m)?;
    let q = PyDict::new(py);
    if let Some(v) = &r.static_q {
        for (n, x) in r.model.coordinate_names().iter().zip(v) {
            q.set_item(n, x)?;
        }
    }
    d.set_item("static_pose", q)?;
    d.set_item("moved", r.moved.clone())?;
    d.set_item("static_errors", r.static_errors)?;
    d.set_item("warnings", r.warnings.clone())?;
    let f = PyDict::new(py);
    f.set_item("model", &files.model)?;
    f.set_item("scale_set", &files.scale_set)?;
    f.set_item("markers", &files.markers)?;
    f.set_item("motion", &files.motion)?;
    d.set_item("files", f)?;
    Ok(d)
}
