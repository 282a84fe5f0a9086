//! Reading one lab trial from its files (markers TRC, GRF storage, ExternalLoads XML, an
//! optional IK task set) into the pipeline's [`LabTrial`], and describing the input files
//! (path and SHA-256) for the results. Shared by the CLI (`rea run`) and the Python
//! bindings (`rea.run`), so both read a trial the same way.

use std::path::Path;

use crate::error::{Error, Result};
use crate::io::external_loads::{ExternalLoads, contacts_from_table};
use crate::io::ik_tasks::{IkSetup, IkTaskSet};
use crate::io::results::{InputFiles, file_hash};
use crate::io::storage::Table;
use crate::io::trc::Markers;
use crate::model::Model;
use crate::pipeline::{LabTrial, MeasuredReaction};

/// Reads the markers (`.trc`) and the reactions (a GRF `.mot`/`.sto` with the
/// ExternalLoads that names its columns) into a [`LabTrial`]. Each ExternalForce must be
/// applied to a segment of `model` ([`Error::UnknownName`] naming the force otherwise).
pub fn read_lab_trial(
    model: &Model,
    markers: &Path,
    grf: &Path,
    loads: &ExternalLoads,
) -> Result<LabTrial> {
    let m = Markers::read(markers)?;
    let table = Table::read(grf)?;
    let contacts = contacts_from_table(loads, &table)?;
    let mut reactions = Vec::new();
    for c in &contacts.contacts {
        let seg = model.segment_id(&c.body).map_err(|e| match e {
            Error::UnknownName { kind, name, hint } => Error::UnknownName {
                kind,
                name,
                hint: if hint.is_empty() {
                    format!("ExternalForce '{}' is applied to it", c.name)
                } else {
                    format!("ExternalForce '{}' is applied to it; {hint}", c.name)
                },
            },
            other => other,
        })?;
        let n = contacts.n_frames();
        let tri = |v: &[f64]| {
            (0..n)
                .map(|k| [v[3 * k], v[3 * k + 1], v[3 * k + 2]])
                .collect::<Vec<_>>()
        };
        reactions.push(MeasuredReaction {
            name: c.name.clone(),
            segment: seg,
            time: contacts.time.clone(),
            force: tri(&c.force),
            point: tri(&c.point),
            moment: tri(&c.torque),
        });
    }
    Ok(LabTrial {
        time: m.time,
        marker_names: m.names,
        markers: m.positions,
        reactions,
    })
}

/// IK weights per model marker from an OpenSim IK task set (standalone or inside an
/// InverseKinematicsTool set-up); markers without a task, or with apply = false, get 0.
pub fn ik_task_weights(model: &Model, path: &Path) -> Result<Vec<f64>> {
    let tasks: IkTaskSet = match IkSetup::read(path) {
        Ok(setup) => setup.tasks,
        Err(_) => IkTaskSet::read(path)?,
    };
    Ok(model
        .markers
        .iter()
        .map(|m| match tasks.marker_task(&m.name) {
            Some(t) if t.apply => t.weight,
            _ => 0.0,
        })
        .collect())
}

/// (role, path, SHA-256) of each given input file, in order; `None` paths are skipped.
pub fn input_files(files: &[(&str, Option<&Path>)]) -> Result<InputFiles> {
    let mut inputs: InputFiles = Vec::new();
    for (role, p) in files {
        if let Some(p) = p {
            inputs.push((role.to_string(), p.display().to_string(), file_hash(p)?));
        }
    }
    Ok(inputs)
}
