//! Reading one lab trial from its files (markers TRC, GRF storage, ExternalLoads XML, an
//! optional IK task set) into the pipeline's [`LabTrial`], and describing the input files
//! (path and SHA-256) for the results. Shared by the CLI (`rea run`) and the Python
//! bindings (`rea.run`), so both read a trial the same way.

use std::path::{Path, PathBuf};

use super::LabTrial;
use super::plausibility;
use super::results::{InputFiles, file_hash};
use crate::contact::GroundReaction;
use crate::error::{Error, Result};
use crate::ik::CoordinateTask;
use crate::io::c3d::{ForcePlateSettings, PlateOutput, force_plate_outputs_with, read_c3d};
use crate::io::external_loads::{Contacts, ExternalLoads, contacts_from_table, plates_from_table};
use crate::io::ik_tasks::{CoordinateValueType, IkSetup, IkTaskSet};
use crate::io::storage::Table;
use crate::io::trc::Markers;
use crate::model::Model;

/// Reads the markers (`.trc`) and the reactions (a GRF `.mot`/`.sto` with the
/// ExternalLoads that names its columns, see [`read_reactions`]) into a [`LabTrial`].
pub fn read_lab_trial(
    model: &Model,
    markers: &Path,
    grf: &Path,
    loads: &ExternalLoads,
) -> Result<LabTrial> {
    let m = Markers::read(markers)?;
    Ok(LabTrial {
        rate: Some(m.rate),
        time: m.time,
        marker_names: m.names,
        markers: m.positions,
        reactions: read_reactions(model, grf, loads)?,
        ..LabTrial::default()
    })
}

/// Reads the reactions of a GRF `.mot`/`.sto` as the ExternalLoads names its columns. Each
/// ExternalForce must be applied to a segment of `model` ([`Error::UnknownName`] naming
/// the force otherwise).
pub fn read_reactions(
    model: &Model,
    grf: &Path,
    loads: &ExternalLoads,
) -> Result<Vec<GroundReaction>> {
    let table = Table::read(grf)?;
    reactions_on_segments(model, &contacts_from_table(loads, &table)?)
}

/// The reactions of `contacts` on the segments of `model` they name ([`read_reactions`]).
fn reactions_on_segments(model: &Model, contacts: &Contacts) -> Result<Vec<GroundReaction>> {
    let mut reactions = Vec::new();
    for c in &contacts.contacts {
        let seg = model.segment_id(&c.segment).map_err(|e| match e {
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
        reactions.push(c.clone().acting_on(seg));
    }
    Ok(reactions)
}

/// Puts given coordinates into a trial: the trial's time base becomes the coordinates'
/// (markers, when the trial has any, are carried onto it: copied where the times agree to
/// 1e-6 s, linearly interpolated between frames otherwise, NaN (missing) outside the marker
/// time span or next to a missing sample). The pipeline then skips its IK.
pub fn with_coordinates(mut trial: LabTrial, coords: &CoordinateTrajectory) -> LabTrial {
    let nm = trial.marker_names.len();
    if nm > 0 && trial.time != coords.time {
        let src = &trial.time;
        let mut out = vec![f64::NAN; coords.time.len() * nm * 3];
        for (k, &t) in coords.time.iter().enumerate() {
            let i = src.partition_point(|&ts| ts <= t + 1e-6);
            if i == 0 {
                continue; // before the first marker frame
            }
            let i0 = i - 1;
            let row = |j: usize| &trial.markers[j * nm * 3..(j + 1) * nm * 3];
            let dst = &mut out[k * nm * 3..(k + 1) * nm * 3];
            if (src[i0] - t).abs() <= 1e-6 {
                dst.copy_from_slice(row(i0));
            } else if i < src.len() {
                let w = (t - src[i0]) / (src[i] - src[i0]);
                for (d, (a, b)) in dst.iter_mut().zip(row(i0).iter().zip(row(i))) {
                    *d = a + w * (b - a); // NaN if either is missing
                }
            }
        }
        trial.markers = out;
    }
    // The marker file's stated rate describes the new time base only if it is the same.
    let same_times = trial.time.len() == coords.time.len()
        && trial
            .time
            .iter()
            .zip(&coords.time)
            .all(|(a, b)| (a - b).abs() <= 1e-6);
    if !same_times {
        trial.rate = None;
    }
    trial.time = coords.time.clone();
    trial.coordinates = Some(coords.q.clone());
    trial
}

/// IK weights per model marker from an OpenSim IK task set (standalone or inside an
/// InverseKinematicsTool set-up); markers without a task, or with apply = false, get 0.
pub fn ik_task_weights(model: &Model, path: &Path) -> Result<Vec<f64>> {
    Ok(marker_weights_of(model, &read_task_set(path)?))
}

/// An IK task set, standalone or inside an InverseKinematicsTool set-up.
fn read_task_set(path: &Path) -> Result<IkTaskSet> {
    match IkSetup::read(path) {
        Ok(setup) => Ok(setup.tasks),
        Err(_) => IkTaskSet::read(path),
    }
}

fn marker_weights_of(model: &Model, tasks: &IkTaskSet) -> Vec<f64> {
    model
        .markers()
        .iter()
        .map(|m| match tasks.marker_task(&m.name) {
            Some(t) if t.apply => t.weight,
            _ => 0.0,
        })
        .collect()
}

/// The coordinate tasks (IKCoordinateTask with apply = true) of an OpenSim IK task set
/// (standalone or inside an InverseKinematicsTool set-up) for [`crate::ik::IkSettings`].
/// `default_value` targets the model's default, `manual_value` the task's value; a task
/// naming a coordinate the model lacks, or `from_file` (rea takes given coordinates through
/// [`with_coordinates`] instead), is an error naming the task and the file.
pub fn ik_coordinate_tasks(model: &Model, path: &Path) -> Result<Vec<CoordinateTask>> {
    coordinate_tasks_of(model, &read_task_set(path)?, path)
}

fn coordinate_tasks_of(
    model: &Model,
    tasks: &IkTaskSet,
    path: &Path,
) -> Result<Vec<CoordinateTask>> {
    let mut out = Vec::new();
    for t in tasks.coordinate_tasks.iter().filter(|t| t.apply) {
        model.coordinate_id(&t.name).map_err(|_| {
            Error::invalid(
                format!("{}: IKCoordinateTask '{}'", path.display(), t.name),
                "a coordinate of the model",
                format!("'{}', which the model does not have", t.name),
            )
        })?;
        let value = match t.value_type {
            CoordinateValueType::DefaultValue => None,
            CoordinateValueType::ManualValue => Some(t.value),
            CoordinateValueType::FromFile => {
                return Err(Error::invalid(
                    format!(
                        "{}: IKCoordinateTask '{}' value_type",
                        path.display(),
                        t.name
                    ),
                    "default_value or manual_value (give measured coordinates with --kinematics)",
                    "from_file",
                ));
            }
        };
        out.push(CoordinateTask {
            coordinate: t.name.clone(),
            weight: t.weight,
            value,
        });
    }
    Ok(out)
}

/// Both parts of an IK task set: the marker weights ([`ik_task_weights`]) and the
/// coordinate tasks ([`ik_coordinate_tasks`]), the latter appended to `settings`.
pub fn apply_ik_tasks(
    model: &Model,
    path: &Path,
    settings: &mut crate::ik::IkSettings,
) -> Result<Vec<f64>> {
    let tasks = read_task_set(path)?;
    settings
        .coordinate_tasks
        .extend(coordinate_tasks_of(model, &tasks, path)?);
    Ok(marker_weights_of(model, &tasks))
}

/// Checks the columns of a kinematics file against the model (issue 13 point 8).
///
/// - A model coordinate without a column is an error unless it is locked (a constant, held
///   at its default like OpenSim does). OpenSim's tools hold every missing coordinate at
///   its default value with a log line; rea refuses instead, because a free coordinate held
///   still by a misspelt or missing column silently corrupts the motion and every
///   reaction computed from it. (Coupled coordinates such as `knee_angle_r_beta` are not
///   model coordinates in rea: they follow their independent coordinate.)
/// - A column that is not a model coordinate but is close to one (edit distance at most a
///   fifth of the name, or equal ignoring case) is reported with the closest model
///   coordinate names; other unknown columns (speeds, other outputs) are listed once.
fn check_coordinate_columns(
    model: &Model,
    coords: &CoordinateTrajectory,
    path: &Path,
    notes: &mut Vec<String>,
) -> Result<()> {
    let names = model.coordinate_names();
    for col in &coords.ignored {
        let close = closest_names(col, &names);
        if !close.is_empty() {
            notes.push(format!(
                "{}: column '{col}' is not a coordinate of the model (ignored); closest model coordinates: {}",
                path.display(),
                close.join(", ")
            ));
        }
    }
    let (locked, free): (Vec<&String>, Vec<&String>) = coords.missing.iter().partition(|n| {
        model
            .coordinates()
            .iter()
            .any(|c| &c.name == *n && c.locked)
    });
    if !free.is_empty() {
        let hints: Vec<String> = free
            .iter()
            .map(|n| {
                let close = closest_names(n, &coords.ignored);
                if close.is_empty() {
                    n.to_string()
                } else {
                    format!("{n} (columns with a similar name: {})", close.join(", "))
                }
            })
            .collect();
        return Err(Error::invalid(
            format!("{}: coordinate columns", path.display()),
            "a column for every unlocked model coordinate (OpenSim's tools would hold a missing one at its default value, which rea does not assume)",
            format!("no column for {} of them: {}", free.len(), hints.join(", ")),
        ));
    }
    if !locked.is_empty() {
        notes.push(format!(
            "{} has no column for {} locked coordinates (held at their locked values): {}",
            path.display(),
            locked.len(),
            locked
                .iter()
                .map(|s| s.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    Ok(())
}

/// Up to 3 of `candidates` closest to `name` by edit distance (case-insensitive), only
/// those within a fifth of the name's length (at least 1: `hip_flexon_r` finds
/// `hip_flexion_r`; `knee_angle_r_beta`, a coupled coordinate, is not taken for `knee_angle_r`).
fn closest_names<S: AsRef<str>>(name: &str, candidates: &[S]) -> Vec<String> {
    let plain = |s: &str| -> String {
        // "/jointset/hip_r/hip_flexion_r/value" -> "hip_flexion_r"
        let parts: Vec<&str> = s.split('/').filter(|p| !p.is_empty()).collect();
        match parts.as_slice() {
            [.., n, "value" | "speed"] => n.to_ascii_lowercase(),
            _ => s.to_ascii_lowercase(),
        }
    };
    let a = plain(name);
    let limit = (a.chars().count() / 5).max(1);
    let mut scored: Vec<(usize, &str)> = candidates
        .iter()
        .map(|c| (edit_distance(&a, &plain(c.as_ref())), c.as_ref()))
        .filter(|(d, _)| *d <= limit)
        .collect();
    scored.sort();
    scored
        .into_iter()
        .take(3)
        .map(|(_, c)| c.to_string())
        .collect()
}

/// Levenshtein distance (insertions, deletions, substitutions) between two strings.
fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut prev = row[0];
        row[0] = i + 1;
        for (j, cb) in b.iter().enumerate() {
            let cur = row[j + 1];
            row[j + 1] = (prev + usize::from(ca != *cb)).min(row[j] + 1).min(cur + 1);
            prev = cur;
        }
    }
    row[b.len()]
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

/// Generalized coordinates of a trial read from an OpenSim motion (`.mot`/`.sto`, e.g. an IK
/// result), mapped onto `model` by coordinate name.
#[derive(Clone, Debug)]
pub struct CoordinateTrajectory {
    /// (n_frames) times, s.
    pub time: Vec<f64>,
    /// (n_frames x nq) coordinates in model order, SI (rad, m).
    pub q: Vec<f64>,
    /// Model coordinates the file does not have (held at their default values).
    pub missing: Vec<String>,
    /// File columns that are not model coordinates (ignored).
    pub ignored: Vec<String>,
}

/// Reads coordinates from an OpenSim motion or states table. Columns are matched by name,
/// either plain (`hip_flexion_r`, as IK writes them) or as an OpenSim 4 state path
/// (`/jointset/hip_r/hip_flexion_r/value`). Rotational columns are converted from degrees
/// when the header says `inDegrees=yes`. Model coordinates absent from the file hold their
/// default value and are listed in [`CoordinateTrajectory::missing`]; a file that matches
/// no coordinate at all, or holds a non-finite value in a used column, is an error naming
/// the file, row and column.
pub fn read_coordinates(model: &Model, path: &Path) -> Result<CoordinateTrajectory> {
    let table = Table::read(path)?;
    coordinates_from_table(model, &table, path)
}

/// [`read_coordinates`] on a table already read (`path` is for messages).
pub fn coordinates_from_table(
    model: &Model,
    table: &Table,
    path: &Path,
) -> Result<CoordinateTrajectory> {
    use crate::model::CoordinateKind;
    let nq = model.nq();
    let nf = table.n_rows();
    let (col_of, ignored) = coordinate_columns(model, table, path)?;
    let mut q = vec![0.0; nf * nq];
    let mut missing = Vec::new();
    for (i, c) in model.coordinates().iter().enumerate() {
        let scale = if table.in_degrees && c.kind == CoordinateKind::Rotational {
            std::f64::consts::PI / 180.0
        } else {
            1.0
        };
        match col_of[i] {
            Some(j) => {
                for k in 0..nf {
                    let v = table.get(k, j).unwrap_or(f64::NAN);
                    if !v.is_finite() {
                        return Err(Error::invalid(
                            format!(
                                "{}: data row {} (time {}), column '{}'",
                                path.display(),
                                k + 1,
                                table.time[k],
                                table.labels[j]
                            ),
                            "a finite coordinate value",
                            v,
                        ));
                    }
                    q[k * nq + i] = v * scale;
                }
            }
            None => {
                missing.push(c.name.clone());
                for k in 0..nf {
                    q[k * nq + i] = c.default;
                }
            }
        }
    }
    Ok(CoordinateTrajectory {
        time: table.time.clone(),
        q,
        missing,
        ignored,
    })
}

/// The table column of each model coordinate (by name, also as OpenSim 4's
/// `/jointset/<joint>/<coordinate>/value`; `None` when absent) and the labels not used
/// (speeds, unknown names). Errors: a coordinate in two columns, no coordinate at all.
fn coordinate_columns(
    model: &Model,
    table: &Table,
    path: &Path,
) -> Result<(Vec<Option<usize>>, Vec<String>)> {
    let nq = model.nq();
    let plain = |label: &str| -> String {
        // "/jointset/hip_r/hip_flexion_r/value" -> "hip_flexion_r"
        let parts: Vec<&str> = label.split('/').filter(|s| !s.is_empty()).collect();
        match parts.as_slice() {
            [.., name, "value"] if parts.len() >= 2 => name.to_string(),
            _ => label.to_string(),
        }
    };
    let mut col_of = vec![None; nq];
    let mut ignored = Vec::new();
    for (j, label) in table.labels.iter().enumerate() {
        if label.eq_ignore_ascii_case("time") {
            continue;
        }
        if label.ends_with("/speed") {
            ignored.push(label.clone());
            continue;
        }
        match model.coordinate_id(&plain(label)).ok() {
            Some(c) if col_of[c.0].is_none() => col_of[c.0] = Some(j),
            Some(_) => {
                return Err(Error::invalid(
                    format!("{}: column {} '{label}'", path.display(), j + 2),
                    "each coordinate once",
                    "a second column for the same coordinate",
                ));
            }
            None => ignored.push(label.clone()),
        }
    }
    if col_of.iter().all(|c| c.is_none()) {
        return Err(Error::invalid(
            format!("{}: columns", path.display()),
            format!(
                "coordinate columns named as the model's ({})",
                model.coordinate_names()[..nq.min(4)].join(", ")
            ),
            table
                .labels
                .iter()
                .take(4)
                .cloned()
                .collect::<Vec<_>>()
                .join(", "),
        ));
    }
    Ok((col_of, ignored))
}

/// (x, y, z) -> (x, z, -y) in place for a flat list of 3-vectors: a z-up lab (most C3D
/// files) in OpenSim's y-up axes, x kept (a rotation of -90 deg about x).
pub fn z_up_to_y_up(v: &mut [f64]) {
    for p in v.chunks_exact_mut(3) {
        let (y, z) = (p[1], p[2]);
        p[1] = z;
        p[2] = -y;
    }
}

/// A C3D trial as lab data: the points as markers (metres) and every force plate (force,
/// centre of pressure, free moment in the lab frame; unloaded below
/// `plates.cop_min_force`) as an unassigned plate for the automatic foot assignment.
/// `y_up` turns a z-up lab into OpenSim's y-up axes ([`z_up_to_y_up`]).
pub fn read_c3d_trial(path: &Path, plates: &ForcePlateSettings, y_up: bool) -> Result<LabTrial> {
    let data = read_c3d(path)?;
    let mut outputs = force_plate_outputs_with(&data, plates)?;
    let mut m = data.markers;
    if y_up {
        z_up_to_y_up(&mut m.positions);
        for o in &mut outputs {
            z_up_to_y_up(&mut o.force);
            z_up_to_y_up(&mut o.cop);
            z_up_to_y_up(&mut o.free_moment);
        }
    }
    Ok(LabTrial {
        rate: Some(m.rate),
        time: m.time,
        marker_names: m.names,
        markers: m.positions,
        plates: outputs.iter().map(PlateOutput::reaction).collect(),
        ..LabTrial::default()
    })
}

/// The files of one trial, as `rea run` and `rea.run` take them.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TrialFiles {
    /// Markers (`.trc`).
    pub markers: Option<PathBuf>,
    /// Coordinates computed elsewhere (e.g. OpenSim's IK `.mot`), see [`with_coordinates`].
    pub kinematics: Option<PathBuf>,
    /// Ground reactions (OpenSim GRF `.mot`/`.sto`).
    pub grf: Option<PathBuf>,
    /// The ExternalLoads naming the GRF columns; without it the GRF file's plates are
    /// assigned to the feet automatically.
    pub external_loads: Option<PathBuf>,
    /// A C3D trial: points as markers and, without `grf`, force plates assigned to the
    /// feet automatically.
    pub c3d: Option<PathBuf>,
    /// The C3D lab is z-up ([`z_up_to_y_up`]).
    pub z_up_to_y_up: bool,
}

/// The plausibility checks of a trial's markers ([`plausibility`]); the marker names only
/// when the markers are the motion (no kinematics file).
fn check_marker_data(
    model: &Model,
    files: &TrialFiles,
    path: &Path,
    t: &LabTrial,
    units: Option<&str>,
) -> Result<()> {
    plausibility::check_trial_length(path, &t.time)?;
    if files.kinematics.is_none() {
        plausibility::check_marker_names(model, &t.marker_names, path)?;
    }
    plausibility::check_markers(
        model,
        &plausibility::MarkerData {
            path,
            names: &t.marker_names,
            time: &t.time,
            positions: &t.markers,
            header_rate: units.and(t.rate),
            units,
        },
    )
}

fn files_error(expected: &str, got: &str) -> Error {
    Error::invalid("trial files", expected, got)
}

/// Reads the motion (markers from a TRC or a C3D, and/or given coordinates) and the
/// reactions (a GRF file with its ExternalLoads, or force plates to be assigned to the feet
/// by the pipeline: a C3D's plates or a GRF file given alone). Returns the trial, the
/// ExternalLoads when given (its identifiers name the output GRF columns) and notes for the
/// user (model coordinates the kinematics file lacks). [`parse_trial`] then
/// [`read_parsed_trial`].
pub fn read_trial(
    model: &Model,
    files: &TrialFiles,
) -> Result<(LabTrial, Option<ExternalLoads>, Vec<String>)> {
    read_parsed_trial(model, files, parse_trial(files))
}

/// A trial's files parsed, nothing checked against a model yet ([`parse_trial`]): each
/// part keeps its error until [`read_parsed_trial`] reaches it, so that the errors come in
/// the order [`read_trial`] reports them.
pub struct ParsedTrial {
    loads: Result<Option<ExternalLoads>>,
    /// The markers (a C3D's with its plates) and a TRC's units.
    markers: Result<(LabTrial, Option<String>)>,
    /// The GRF file: with the ExternalLoads its reactions by segment name, without them its
    /// force plates; `None` without a GRF file.
    grf: Option<Result<ParsedReactions>>,
}

/// A GRF file's reactions before they are put on the model's segments.
enum ParsedReactions {
    Named(Contacts),
    Plates(Vec<GroundReaction<()>>),
}

/// The model-free part of [`read_trial`]: the ExternalLoads, the markers (TRC or C3D) and
/// the GRF file parsed, the GRF file on a scoped thread while the markers are parsed (the
/// two largest files of a trial; subject01: 12 M and 18 M instructions). Needs no model,
/// so that a caller can load the model meanwhile ([`crate::batch::trial::load_and_run_to_folder`]).
pub fn parse_trial(files: &TrialFiles) -> ParsedTrial {
    let loads = trial_external_loads(files);
    let grf = std::thread::scope(|scope| {
        let grf = scope.spawn(|| {
            let g = files.grf.as_ref()?;
            Some(Table::read(g).and_then(|table| match &loads {
                Ok(Some(l)) => contacts_from_table(l, &table).map(ParsedReactions::Named),
                _ => plates_from_table(&table, g).map(ParsedReactions::Plates),
            }))
        });
        let markers = parse_markers(files);
        (
            markers,
            grf.join().unwrap_or_else(|p| std::panic::resume_unwind(p)),
        )
    });
    let (markers, grf) = grf;
    ParsedTrial {
        loads,
        markers,
        grf,
    }
}

/// [`read_trial`] from the parsed files: checked against `model` and put on its segments.
pub fn read_parsed_trial(
    model: &Model,
    files: &TrialFiles,
    parsed: ParsedTrial,
) -> Result<(LabTrial, Option<ExternalLoads>, Vec<String>)> {
    let mut notes = Vec::new();
    plausibility::check_model(model)?;
    let loads = parsed.loads?;
    if files.c3d.is_none() && files.grf.is_none() {
        return Err(files_error(
            "ground reactions: a GRF file (with or without ExternalLoads) or a C3D",
            "neither",
        ));
    }
    let mut trial = checked_markers(model, files, parsed.markers?)?;
    match parsed.grf.transpose()? {
        Some(ParsedReactions::Named(contacts)) => {
            trial.reactions = reactions_on_segments(model, &contacts)?
        }
        Some(ParsedReactions::Plates(plates)) => trial.plates = plates,
        None => {}
    }
    let reaction_file = files.grf.as_ref().or(files.c3d.as_ref());
    if let Some(g) = reaction_file {
        plausibility::check_reactions(model, &trial.reactions, &trial.plates, loads.as_ref(), g)?;
    }
    match &files.kinematics {
        Some(k) => {
            let coords = read_coordinates(model, k)?;
            check_coordinate_columns(model, &coords, k, &mut notes)?;
            trial = with_coordinates(trial, &coords);
        }
        None if trial.marker_names.is_empty() => {
            return Err(files_error(
                "the motion: markers (TRC or C3D), a kinematics file (e.g. OpenSim's IK .mot), or both",
                "none",
            ));
        }
        None => {}
    }
    Ok((trial, loads, notes))
}

/// The ExternalLoads of the trial, read and checked (it needs a GRF file; `None` without).
fn trial_external_loads(files: &TrialFiles) -> Result<Option<ExternalLoads>> {
    match (&files.external_loads, &files.grf) {
        (Some(x), Some(_)) => {
            let l = ExternalLoads::read(x)?;
            plausibility::check_external_loads(&l, x)?;
            Ok(Some(l))
        }
        (Some(_), None) => Err(files_error(
            "a GRF file with the ExternalLoads (the ExternalLoads name its columns)",
            "ExternalLoads without a GRF file",
        )),
        (None, _) => Ok(None),
    }
}

/// The trial's markers parsed: from a C3D (with its force plates) or a TRC (with its
/// units); an empty trial without either.
fn parse_markers(files: &TrialFiles) -> Result<(LabTrial, Option<String>)> {
    Ok(match (&files.c3d, &files.markers) {
        (Some(_), Some(_)) => {
            return Err(files_error("the markers once: a C3D or a TRC", "both"));
        }
        (Some(c), None) => (
            read_c3d_trial(c, &ForcePlateSettings::default(), files.z_up_to_y_up)?,
            None,
        ),
        (None, Some(m)) => {
            let mk = Markers::read(m)?;
            let t = LabTrial {
                rate: Some(mk.rate),
                time: mk.time,
                marker_names: mk.names,
                markers: mk.positions,
                ..LabTrial::default()
            };
            (t, Some(mk.original_units))
        }
        (None, None) => (LabTrial::default(), None),
    })
}

/// The parsed markers ([`parse_markers`]) checked against `model`; a C3D's force plates
/// dropped when a GRF file gives the reactions, and required when none does.
fn checked_markers(
    model: &Model,
    files: &TrialFiles,
    (mut t, units): (LabTrial, Option<String>),
) -> Result<LabTrial> {
    match (&files.c3d, &files.markers) {
        (Some(c), None) => {
            check_marker_data(model, files, c, &t, None)?;
            if files.grf.is_some() {
                // Reactions from the GRF file instead of the C3D's plates.
                t.plates.clear();
            } else if t.plates.is_empty() {
                return Err(Error::invalid(
                    format!("{}: force plates", c.display()),
                    "FORCE_PLATFORM:USED > 0, or the reactions in a GRF file",
                    "none",
                ));
            }
        }
        (None, Some(m)) => check_marker_data(model, files, m, &t, units.as_deref())?,
        _ => {}
    }
    Ok(t)
}
