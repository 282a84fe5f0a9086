//! Pickling `rea.Model` (issue 17): so that a model travels to a worker process
//! (`ProcessPoolExecutor`, `multiprocessing`, Dask) and through `copy.deepcopy`.
//!
//! Representation: the model's *description* (its `Model::to_builder`: segments, joints
//! with their transform axes and functions, coordinates, markers, coupled coordinates,
//! gravity; plus the .osim import's warnings and couplers), serialised with
//! serde as CBOR (RFC 8949; the `ciborium` crate, already in the build for criterion).
//! Unpickling builds the model again through `ModelBuilder::build`, so a blob is validated
//! like any model input (a damaged one is an error, never an invalid model), and the
//! rebuilt model is the same bit for bit (`build` keeps unit axes as they are:
//! `rea_core::model::normalized_axis`; tests/python/test_pickle.py compares dynamics with
//! `array_equal`). Why not the source file: a model need not have one (`Model.builtin`,
//! `Model.random`, `from_opensim`, a scaled or adjusted model), and a file would be read
//! again through the importer of the unpickling rea. Why not the internal flattened tree:
//! it is derived, and rebuilding it keeps one source of truth. CBOR rather than JSON:
//! binary doubles come back exactly (and infinite coordinate ranges survive).
//!
//! Versioned: the blob starts with its format name and the rea version that wrote it; a
//! blob of another rea version is refused with `rea.UnsupportedError` naming both
//! versions, before its model is decoded.

use pyo3::prelude::*;
use pyo3::types::PyBytes;
use rea_core::Error;
use rea_core::function::Function;
use rea_core::io::osim::Coupler;
use rea_core::model::{CoordinateId, Model, ModelBuilder};
use serde::{Deserialize, Serialize};

/// The format name at the start of a pickled model.
const MODEL_FORMAT: &str = "rea.Model";

/// The rea version of this build (the version a blob must have).
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

/// What every blob starts with (read first, so that a blob of another version is refused
/// with a clear error whatever the rest holds).
#[derive(Deserialize)]
struct Header {
    format: String,
    rea_version: String,
}

#[derive(Serialize, Deserialize)]
struct ModelBlob {
    format: String,
    rea_version: String,
    model: ModelState,
}

/// A coupler of the .osim import (`rea_core::io::osim::Coupler`).
#[derive(Serialize, Deserialize)]
struct CouplerState {
    name: String,
    dependent: String,
    independent: usize,
    function: Function,
}

/// A model's description (see the module doc): its builder.
#[derive(Serialize, Deserialize)]
struct ModelState {
    builder: ModelBuilder,
    import_warnings: Vec<String>,
    couplers: Vec<CouplerState>,
}

/// The pickle blob of a model with its import warnings and couplers.
pub fn model_to_blob(
    model: &Model,
    import_warnings: &[String],
    couplers: &[Coupler],
) -> Result<Vec<u8>, Error> {
    let blob = ModelBlob {
        format: MODEL_FORMAT.into(),
        rea_version: VERSION.into(),
        model: ModelState {
            builder: model.to_builder(),
            import_warnings: import_warnings.to_vec(),
            couplers: couplers
                .iter()
                .map(|c| CouplerState {
                    name: c.name.clone(),
                    dependent: c.dependent.clone(),
                    independent: c.independent.0,
                    function: c.function.clone(),
                })
                .collect(),
        },
    };
    let mut out = Vec::new();
    ciborium::into_writer(&blob, &mut out).map_err(|e| Error::Output {
        msg: format!("pickling a rea.Model: {e}"),
    })?;
    Ok(out)
}

/// The error for a blob that is not a pickled `format` of this rea version.
pub fn check_header(format: &str, got_format: &str, got_version: &str) -> Result<(), Error> {
    if got_format != format {
        return Err(Error::Unsupported {
            what: format!("unpickling a {format}: the pickle holds a '{got_format}'"),
        });
    }
    if got_version != VERSION {
        return Err(Error::Unsupported {
            what: format!(
                "this {format} was pickled by rea {got_version}; this is rea {VERSION}, which reads only its own pickles: unpickle it with rea {got_version}, or make it again with rea {VERSION} (e.g. from its model file)"
            ),
        });
    }
    Ok(())
}

fn damaged(e: impl std::fmt::Display) -> Error {
    Error::Unsupported {
        what: format!("unpickling a {MODEL_FORMAT}: the pickle is damaged or not rea's ({e})"),
    }
}

/// The model (with its import warnings and couplers) of a pickle blob: header checked,
/// then built and validated by `ModelBuilder::build`.
pub fn model_from_blob(bytes: &[u8]) -> Result<(Model, Vec<String>, Vec<Coupler>), Error> {
    let header: Header = ciborium::from_reader(bytes).map_err(damaged)?;
    check_header(MODEL_FORMAT, &header.format, &header.rea_version)?;
    let blob: ModelBlob = ciborium::from_reader(bytes).map_err(damaged)?;
    let s = blob.model;
    let model = s.builder.build()?;
    let nq = model.nq();
    let couplers = s
        .couplers
        .into_iter()
        .map(|c| {
            if c.independent >= nq {
                return Err(damaged(format!(
                    "coupler '{}' names coordinate #{} of {nq}",
                    c.name, c.independent
                )));
            }
            Ok(Coupler {
                name: c.name,
                dependent: c.dependent,
                independent: CoordinateId(c.independent),
                function: c.function,
            })
        })
        .collect::<Result<Vec<_>, Error>>()?;
    Ok((model, s.import_warnings, couplers))
}

/// The function that unpickles a model: `rea._pickle._model` (pure Python, so that pickle
/// finds it by its module and name in any process that imports rea).
pub fn reconstructor(py: Python<'_>) -> PyResult<Bound<'_, PyAny>> {
    py.import("rea._pickle")?.getattr("_model")
}

/// `bytes` of a blob for the reduce tuple.
pub fn py_bytes<'py>(py: Python<'py>, blob: &[u8]) -> Bound<'py, PyBytes> {
    PyBytes::new(py, blob)
}
