use pyo3::prelude::*;

#[pymodule]
fn _rea(_m: &Bound<'_, PyModule>) -> PyResult<()> {
    Ok(())
}
