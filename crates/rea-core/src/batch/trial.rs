//! One trial from its lab files to a result folder: what `rea run --out OUT` does, shared by
//! the CLI (`rea run`, `rea demo`, `rea batch`) and the Python bindings (`rea.run_many`), so
//! that a trial of a batch is written exactly as a lone run writes it.
//!
//! Nothing here prints: what a terminal shows (input notes, the trial's size, warnings) is
//! handed to the caller's [`Log`].

use std::path::{Path, PathBuf};

use serde_json::Value;

use super::result_set::{Staging, Target};
use crate::error::{Error, Result};
use crate::model::Model;
use crate::optimize::Observer;
use crate::pipeline::load::{
    ParsedTrial, TrialFiles, apply_ik_tasks, input_files, parse_trial, read_parsed_trial,
};
use crate::pipeline::results::{InputFiles, save, summary};
use crate::pipeline::{PipelineSettings, Window};
use crate::rea::{OptimizeMode, ReactionMode};

/// The inputs and options of one trial: the files and flags of `rea run` (each `None` /
/// `false` is `rea run`'s default).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TrialSpec {
    /// Model file (`.osim`, `.urdf`); the built-in model when `None`.
    pub model: Option<PathBuf>,
    /// OpenSim MarkerSet XML (for a URDF model, or replacing an .osim's markers).
    pub marker_set: Option<PathBuf>,
    /// OpenSim ScaleTool set-up: the model is scaled first (`rea run --scale-setup`).
    pub scale_setup: Option<PathBuf>,
    /// The trial's lab files (markers, kinematics, reactions, C3D).
    pub files: TrialFiles,
    pub ik_tasks: Option<PathBuf>,
    /// Settings file (TOML, the fields of [`PipelineSettings`]).
    pub config: Option<PathBuf>,
    pub optimize: Option<OptimizeMode>,
    pub reactions: Option<ReactionMode>,
    /// Window start and end, s.
    pub start: Option<f64>,
    pub end: Option<f64>,
    /// One gait cycle (`--cycle`).
    pub cycle: bool,
    /// `--adjust-model` (none|com|mass|mass+com|segments).
    pub adjust_model: Option<String>,
}

impl TrialSpec {
    /// The input files in the order and with the roles that `manifest.json` and
    /// `summary.json` record (the model as given, before any scaling).
    pub fn input_roles(&self, model_path: Option<&Path>) -> Vec<(&'static str, Option<PathBuf>)> {
        vec![
            ("model", model_path.map(Path::to_path_buf)),
            ("markers", self.files.markers.clone()),
            ("kinematics", self.files.kinematics.clone()),
            ("c3d", self.files.c3d.clone()),
            ("grf", self.files.grf.clone()),
            ("external_loads", self.files.external_loads.clone()),
            ("ik_tasks", self.ik_tasks.clone()),
            ("config", self.config.clone()),
        ]
    }

    /// The run's settings: `--config` (or the defaults) with the flags applied.
    pub fn settings(&self) -> Result<PipelineSettings> {
        let mut s = read_config(self.config.as_deref())?;
        if let Some(m) = self.optimize {
            s.rea.optimize = m;
        }
        if let Some(r) = self.reactions {
            s.rea.reactions = r;
        }
        if let Some(a) = &self.adjust_model {
            s.rea.adjust_model.mode = crate::adjust::AdjustMode::parse(a)?;
        }
        let window_error = || {
            Error::invalid(
                "the window",
                "either --cycle (cycle) or --start/--end (start, end), not both",
                "both",
            )
        };
        match (self.start, self.end, self.cycle) {
            (_, _, true) if self.start.is_some() || self.end.is_some() => {
                return Err(window_error());
            }
            (_, _, true) => s.window = Window::Cycle,
            (Some(a), Some(b), false) => s.window = Window::Range { start: a, end: b },
            (Some(a), None, false) => {
                s.window = Window::Range {
                    start: a,
                    end: f64::INFINITY,
                }
            }
            (None, Some(b), false) => {
                s.window = Window::Range {
                    start: f64::NEG_INFINITY,
                    end: b,
                }
            }
            (None, None, false) => {}
        }
        Ok(s)
    }
}

/// The 1-based line and column of byte `offset` in `text`.
pub(crate) fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, column)
}

/// A TOML error as [`Error::Parse`] with its line and column.
pub(crate) fn toml_error(path: &Path, text: &str, e: &toml::de::Error) -> Error {
    let (line, column) = e.span().map_or((0, 0), |s| line_column(text, s.start));
    Error::parse(path, line, column, e.message().trim().to_string())
}

/// The settings of a `--config` TOML file (the defaults without one).
pub fn read_config(config: Option<&Path>) -> Result<PipelineSettings> {
    Ok(match config {
        Some(p) => {
            let text = std::fs::read_to_string(p).map_err(|e| Error::io(p, e))?;
            toml::from_str::<PipelineSettings>(&text).map_err(|e| toml_error(p, &text, &e))?
        }
        None => PipelineSettings::default(),
    })
}

/// Loads a model file by extension (`.osim`, `.urdf`), or the built-in model of `height`
/// and `mass` without a file. Returns the model and notes for the user (what an .osim
/// reader read past).
pub fn load_model(
    path: Option<&Path>,
    marker_set: Option<&Path>,
    height: f64,
    mass: f64,
) -> Result<(Model, Vec<String>)> {
    let markers = match marker_set {
        Some(p) => crate::io::marker_set::read(p)?,
        None => Vec::new(),
    };
    let Some(path) = path else {
        return Ok((crate::builtin::full_body(height, mass)?, Vec::new()));
    };
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    match ext.as_str() {
        "urdf" => {
            let defs: Vec<crate::io::urdf::MarkerDef> = markers
                .iter()
                .map(|m| crate::io::urdf::MarkerDef {
                    name: m.name.clone(),
                    parent: m.parent.clone(),
                    location: m.location,
                    weight: 1.0,
                })
                .collect();
            Ok((
                crate::io::urdf::read_urdf(
                    path,
                    crate::spatial::Vec3::from(crate::model::STANDARD_GRAVITY),
                    &defs,
                )?,
                Vec::new(),
            ))
        }
        "osim" => {
            let o = crate::io::osim::read_osim(path)?;
            if markers.is_empty() {
                Ok((o.model, o.warnings))
            } else {
                // A MarkerSet file replaces the model's own markers.
                let mut ms = Vec::new();
                for m in &markers {
                    let seg = o
                        .model
                        .segment_id(m.parent.strip_prefix("/bodyset/").unwrap_or(&m.parent))?;
                    ms.push(crate::model::Marker {
                        name: m.name.clone(),
                        segment: seg,
                        location: crate::spatial::Vec3::from(m.location),
                        weight: 1.0,
                    });
                }
                Ok((o.model.with_markers(ms)?, o.warnings))
            }
        }
        _ => Err(Error::invalid(
            format!("{}: model format", path.display()),
            ".osim or .urdf",
            format!("'.{ext}'"),
        )),
    }
}

/// `rea run --scale-setup`: scales `model` (or the set-up's model_file) with `setup` and
/// writes the result into `out` as `scaled_model.osim` (with its scale factors, markers and
/// static pose beside it); returns the scaled model's path and the scaling's warnings.
pub fn scale_for_run(
    setup: &Path,
    model: Option<&Path>,
    out: &Path,
) -> Result<(PathBuf, Vec<String>)> {
    use crate::io::scale_setup::ScaleSetup;
    use crate::scale::{ScaleOptions, scale, write_outputs};
    let s = ScaleSetup::read(setup)?;
    let options = ScaleOptions {
        model: model.map(|m| m.to_path_buf()),
        ..Default::default()
    };
    let r = scale(&s, &options)?;
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    let files = write_outputs(&s, &r, &out.join("scaled_model.osim"))?;
    Ok((files.model, r.warnings.clone()))
}

/// What a run tells its user on the way (the CLI prints it; a batch collects it).
#[derive(Clone, Debug, PartialEq)]
pub enum LogEvent {
    /// A note on the inputs (e.g. model coordinates the kinematics file lacks).
    InputNote(String),
    /// The trial is read: frames, markers, reactions (those an ExternalLoads names plus the
    /// force plates to assign to the feet) and what the search varies.
    Loaded {
        frames: usize,
        markers: usize,
        reactions: usize,
        optimize: OptimizeMode,
    },
    /// The solve is done (the terminal's progress line ends).
    Solved,
    /// The adjusted model REA ran on was written here (its final path).
    AdjustedModel(String),
}

/// The caller's log of a run ([`LogEvent`]).
pub type Log<'a> = dyn FnMut(LogEvent) + 'a;

/// A finished run.
#[derive(Clone, Debug)]
pub struct RunOutcome {
    /// `summary.json`.
    pub summary: Value,
    /// The pipeline's warnings (also in `summary["warnings"]`).
    pub warnings: Vec<String>,
    /// With `force` over foreign files: where their old folder is kept.
    pub kept: Option<PathBuf>,
    /// The inputs as recorded (role, path, SHA-256).
    pub inputs: InputFiles,
}

/// The input files of `spec` that must not lie inside the output folder.
pub fn input_paths<'a>(spec: &'a TrialSpec, model_path: Option<&'a Path>) -> Vec<&'a Path> {
    let f = &spec.files;
    [
        model_path,
        f.markers.as_deref(),
        f.kinematics.as_deref(),
        f.grf.as_deref(),
        f.external_loads.as_deref(),
        f.c3d.as_deref(),
        spec.ik_tasks.as_deref(),
        spec.config.as_deref(),
    ]
    .into_iter()
    .flatten()
    .collect()
}

/// `rea run`: runs `spec` on `model` (read from `model_path`, `None` for the built-in) and
/// writes the results into `out` as one atomic set ([`super::result_set`]); a failed run
/// leaves `out` as it was. `force` replaces an `out` holding files rea did not write.
pub fn run_to_folder(
    model: &Model,
    model_path: Option<&Path>,
    spec: &TrialSpec,
    out: &Path,
    force: bool,
    observer: &mut dyn Observer,
    log: &mut Log<'_>,
) -> Result<RunOutcome> {
    let staging = Target::prepare(out, force, &input_paths(spec, model_path))?.stage()?;
    run_staged(model, model_path, spec, staging, observer, log)
}

/// [`run_to_folder`] that loads the model itself: `load` (e.g. [`load_model`], from
/// `model_path`) runs while the trial's files are parsed on a scoped thread
/// ([`parse_trial`]; subject01: the model 22 M instructions, the trial's files 30 M, on the
/// machine's 2 cores at the same time). Errors come in [`run_to_folder`]'s order: the
/// model's, the output folder's, then the trial's.
pub fn load_and_run_to_folder<E: From<Error>>(
    load: impl FnOnce() -> std::result::Result<Model, E>,
    model_path: Option<&Path>,
    spec: &TrialSpec,
    (out, force): (&Path, bool),
    observer: &mut dyn Observer,
    log: &mut Log<'_>,
) -> std::result::Result<RunOutcome, E> {
    let (model, parsed) = std::thread::scope(|scope| {
        let parsed = scope.spawn(|| parse_trial(&spec.files));
        let model = load();
        (
            model,
            parsed
                .join()
                .unwrap_or_else(|p| std::panic::resume_unwind(p)),
        )
    });
    let model = model?;
    let staging = Target::prepare(out, force, &input_paths(spec, model_path))?.stage()?;
    let run = TrialRun {
        model: &model,
        model_path,
        spec,
        parsed: Some(parsed),
    };
    Ok(run_staged_parsed(run, staging, observer, log)?)
}

/// [`run_to_folder`] writing into `staging` (which may already hold files, e.g. the demo's
/// inputs), committed at the end.
pub fn run_staged(
    model: &Model,
    model_path: Option<&Path>,
    spec: &TrialSpec,
    staging: Staging,
    observer: &mut dyn Observer,
    log: &mut Log<'_>,
) -> Result<RunOutcome> {
    let run = TrialRun {
        model,
        model_path,
        spec,
        parsed: None,
    };
    run_staged_parsed(run, staging, observer, log)
}

/// One trial to run: the model (and the file it was read from, `None` for the built-in),
/// the trial's spec and, when already parsed, its files (`None`: parsed when read).
struct TrialRun<'a> {
    model: &'a Model,
    model_path: Option<&'a Path>,
    spec: &'a TrialSpec,
    parsed: Option<ParsedTrial>,
}

/// [`run_staged`] of a [`TrialRun`].
fn run_staged_parsed(
    run: TrialRun<'_>,
    staging: Staging,
    observer: &mut dyn Observer,
    log: &mut Log<'_>,
) -> Result<RunOutcome> {
    // The inputs' SHA-256 (for the summary and manifest) on a second thread while the
    // trial is read and solved: 1.3 MB for subject01, read again and hashed.
    let roles = run.spec.input_roles(run.model_path);
    std::thread::scope(|scope| {
        let hashing = scope.spawn(|| {
            let refs: Vec<(&str, Option<&Path>)> =
                roles.iter().map(|(r, p)| (*r, p.as_deref())).collect();
            input_files(&refs)
        });
        let hashed_inputs = || {
            hashing
                .join()
                .unwrap_or_else(|p| std::panic::resume_unwind(p))
        };
        solve_and_save(run, staging, observer, log, hashed_inputs)
    })
}

/// [`run_staged`] after the inputs' hashing started: `hashed_inputs` waits for it.
fn solve_and_save(
    run: TrialRun<'_>,
    staging: Staging,
    observer: &mut dyn Observer,
    log: &mut Log<'_>,
    hashed_inputs: impl FnOnce() -> Result<InputFiles>,
) -> Result<RunOutcome> {
    let TrialRun {
        model,
        model_path,
        spec,
        parsed,
    } = run;
    let mut settings = spec.settings()?;
    let parsed = parsed.unwrap_or_else(|| parse_trial(&spec.files));
    let (trial, loads, notes) = read_parsed_trial(model, &spec.files, parsed)?;
    for n in notes {
        log(LogEvent::InputNote(n));
    }
    let weights = match &spec.ik_tasks {
        Some(p) => Some(apply_ik_tasks(model, p, &mut settings.ik)?),
        None => None,
    };
    log(LogEvent::Loaded {
        frames: trial.time.len(),
        markers: trial.marker_names.len(),
        // A C3D's plates (and a GRF file's given alone) are reactions too, assigned to
        // the feet later in the pipeline.
        reactions: trial.reactions.len() + trial.plates.len(),
        optimize: settings.rea.optimize,
    });
    // With an applied model adjustment, also the verdict without it (issue 16).
    let res = crate::pipeline::adjust::run_compared(
        model,
        &trial,
        weights.as_deref(),
        &settings,
        observer,
    )?;
    log(LogEvent::Solved);
    let inputs: InputFiles = hashed_inputs()?
        .into_iter()
        .map(|(role, path, hash)| (role, staging.public_path(&path), hash))
        .collect();
    let settings_json = serde_json::to_value(&settings).map_err(|e| Error::Settings {
        name: "settings".into(),
        msg: e.to_string(),
    })?;
    if let Some(d) = res.rea.diverged_at {
        return Err(Error::Numerical {
            what: "the REA simulation".into(),
            msg: format!(
                "diverged at frame {d} of the window; {}",
                crate::pipeline::plausibility::divergence_causes(model, &trial)
            ),
        });
    }
    let mut adjusted_paths = Vec::new();
    staging.write(|dir| -> Result<()> {
        save(dir, model, &res, loads.as_ref(), &settings_json, &inputs)?;
        // The adjusted model REA ran on, in the input's format (issue 16).
        if let Some(adjusted) = &res.adjusted_model {
            adjusted_paths = crate::pipeline::adjusted_model::write_adjusted_model(
                dir, model_path, model, adjusted,
            )?;
        }
        Ok(())
    })?;
    for p in &adjusted_paths {
        log(LogEvent::AdjustedModel(
            staging.public_path(&p.display().to_string()),
        ));
    }
    let kept = staging.commit(&inputs)?;
    let summary = summary(model, &res, &settings_json, &inputs);
    Ok(RunOutcome {
        summary,
        warnings: res.warnings.clone(),
        kept,
        inputs,
    })
}
