//! `rea run` (lab files -> residual-free results) and `rea demo` (the built-in synthetic
//! walking trial written as lab files, then the same pipeline).

use std::io::IsTerminal;
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

use rea_core::batch::result_set::Target;
use rea_core::batch::trial::{
    LogEvent, RunOutcome, TrialSpec, input_paths, load_and_run_to_folder, run_staged,
};
use rea_core::io::external_loads::{ExternalForce, ExternalLoads};
use rea_core::io::storage::Table;
use rea_core::io::trc::Markers;
use rea_core::model::Model;
use rea_core::optimize::{Observer, Progress};
use rea_core::pipeline::PipelineSettings;
use rea_core::pipeline::load::TrialFiles;
use rea_core::rea::OptimizeMode;

use crate::Failure;

/// The lab-file flags of `rea run` (`--markers` ... `--z-up-to-y-up`), parsed into
/// rea-core's [`TrialFiles`].
#[derive(clap::Args, Debug)]
pub(crate) struct TrialFileArgs {
    /// Marker trajectories (.trc). Optional with --kinematics.
    #[arg(long)]
    pub markers: Option<PathBuf>,
    /// Coordinates computed elsewhere (e.g. OpenSim's IK .mot), mapped by name: rea's IK
    /// is skipped and these are filtered and used as the measured motion (as RRA's
    /// desired kinematics). With --markers REA still tracks the markers, without it the
    /// coordinates.
    #[arg(long)]
    pub kinematics: Option<PathBuf>,
    /// Ground reactions (OpenSim .mot). Without --external-loads, its force plates
    /// (`ground_force_v*`, `1_ground_force_v*`, ... columns) are assigned to the feet
    /// automatically from the kinematics.
    #[arg(long)]
    pub grf: Option<PathBuf>,
    /// OpenSim ExternalLoads XML mapping GRF columns to bodies.
    #[arg(long)]
    pub external_loads: Option<PathBuf>,
    /// A C3D trial: its points are the markers and its force plates the reactions,
    /// assigned to the feet automatically (with --grf, the GRF file's reactions are
    /// used instead of the plates).
    #[arg(long)]
    pub c3d: Option<PathBuf>,
    /// The C3D lab is z-up: turn it into OpenSim's y-up axes (x kept, y = z, z = -y).
    #[arg(long)]
    pub z_up_to_y_up: bool,
}

impl From<TrialFileArgs> for TrialFiles {
    fn from(a: TrialFileArgs) -> Self {
        TrialFiles {
            markers: a.markers,
            kinematics: a.kinematics,
            grf: a.grf,
            external_loads: a.external_loads,
            c3d: a.c3d,
            z_up_to_y_up: a.z_up_to_y_up,
        }
    }
}

/// Arguments of `rea run` after parsing.
pub(crate) struct RunArgs {
    /// The trial as rea-core's run path takes it (the model is loaded by the caller, so
    /// `spec.model`, `marker_set` and `scale_setup` stay `None`).
    pub spec: TrialSpec,
    pub out: PathBuf,
    /// Replace an `--out` holding files rea did not write (kept aside, see
    /// [`crate::result_set`]).
    pub force: bool,
    pub quiet: bool,
}

/// The settings of a `--config` TOML file (the defaults without one).
pub(crate) fn read_config(config: Option<&Path>) -> Result<PipelineSettings, Failure> {
    Ok(rea_core::batch::trial::read_config(config)?)
}

/// Progress on a terminal: IK frames, REA segments, optimiser iterations (one line,
/// rewritten in place).
struct Terminal {
    show: bool,
}

impl Observer for Terminal {
    fn observe(&mut self, p: &Progress) -> ControlFlow<()> {
        if self.show {
            eprint!(
                "\r  iteration {:>4}  evaluations {:>6}  cost {:.6e}   ",
                p.iteration, p.evaluations, p.best_cost
            );
        }
        ControlFlow::Continue(())
    }

    fn stage(&mut self, name: &str, done: usize, total: usize) {
        if self.show {
            eprint!("\r  {name} {done}/{total}                                        ");
            if name == "IK" && done == total {
                eprintln!();
            }
        }
    }
}

/// `rea run`: returns the summary. The results go into `args.out` as one atomic set
/// (`rea_core::batch::result_set`); a failed run leaves `args.out` as it was.
pub(crate) fn run(
    model_path: Option<&Path>,
    marker_set: Option<&Path>,
    args: &RunArgs,
) -> Result<serde_json::Value, Failure> {
    let show = !args.quiet && std::io::stderr().is_terminal();
    let mut observer = Terminal { show };
    // The model loaded while the trial's files are parsed.
    let outcome = load_and_run_to_folder(
        || crate::load_default_model(model_path, marker_set),
        model_path,
        &args.spec,
        (&args.out, args.force),
        &mut observer,
        &mut |e| log(e, args.quiet, show),
    )?;
    finish(outcome, args)
}

/// `rea run --scale-setup`: scales `generic` (or the set-up's model_file) with `setup` into
/// the staging folder (`scaled_model.osim` and its scale factors, markers and static pose:
/// files of the one result set, replaced with it) and runs on the scaled model.
pub(crate) fn run_scaled(
    setup: &Path,
    generic: Option<&Path>,
    marker_set: Option<&Path>,
    args: &RunArgs,
) -> Result<serde_json::Value, Failure> {
    let spec = &args.spec;
    let mut inputs = input_paths(spec, generic);
    inputs.push(setup);
    let staging = Target::prepare(&args.out, args.force, &inputs)?.stage()?;
    let scaled = staging.write(|dir| crate::scale_cmd::scale_for_run(setup, generic, dir))?;
    let model = crate::load_default_model(Some(&scaled), marker_set)?;
    let show = !args.quiet && std::io::stderr().is_terminal();
    let mut observer = Terminal { show };
    let outcome = run_staged(
        &model,
        Some(&scaled),
        spec,
        staging,
        &mut observer,
        &mut |e| log(e, args.quiet, show),
    )?;
    finish(outcome, args)
}

/// What the run path tells the user, on stderr.
fn log(e: LogEvent, quiet: bool, show: bool) {
    if quiet {
        return;
    }
    match e {
        LogEvent::InputNote(n) => eprintln!("rea: warning: {n}"),
        LogEvent::Loaded {
            frames,
            markers,
            reactions,
            optimize,
        } => eprintln!(
            "rea: {frames} frames, {markers} markers, {reactions} reactions; optimising {optimize:?}"
        ),
        LogEvent::Solved => {
            if show {
                eprintln!();
            }
        }
        LogEvent::AdjustedModel(p) => eprintln!("rea: adjusted model written to {p}"),
    }
}

/// Prints the warnings and the summary of a finished run.
fn finish(outcome: RunOutcome, args: &RunArgs) -> Result<serde_json::Value, Failure> {
    if let Some(k) = &outcome.kept {
        eprintln!(
            "rea: warning: --force: the previous content of {} (files rea did not write) is kept as {}",
            args.out.display(),
            k.display()
        );
    }
    if !args.quiet {
        for w in &outcome.warnings {
            eprintln!("rea: warning: {w}");
        }
        print_summary(&outcome.summary, &args.out);
    }
    Ok(outcome.summary)
}

fn print_summary(s: &serde_json::Value, out: &Path) {
    let row = |v: &serde_json::Value| {
        ["FX", "FY", "FZ", "MX", "MY", "MZ"]
            .iter()
            .map(|c| format!("{:>10.3e}", v[c]["rms"].as_f64().unwrap_or(f64::NAN)))
            .collect::<Vec<_>>()
            .join(" ")
    };
    eprintln!(
        "pelvis residual RMS      {:>10} {:>10} {:>10} {:>10} {:>10} {:>10}",
        "FX N", "FY N", "FZ N", "MX Nm", "MY Nm", "MZ Nm"
    );
    eprintln!("  standard ID            {}", row(&s["residuals_before"]));
    eprintln!("  REA                    {}", row(&s["residuals_after"]));
    if let Some(m) = s["marker_error_rea"].as_object() {
        eprintln!(
            "marker RMS error (tracked markers): IK {:.1} mm, REA {:.1} mm",
            s["marker_error_ik"]["mean_rms_mm"]
                .as_f64()
                .unwrap_or(f64::NAN),
            m["mean_rms_mm"].as_f64().unwrap_or(f64::NAN)
        );
    }
    let o = &s["offset_m"];
    eprintln!(
        "estimated mocap/force-plate offset: ({:.1}, {:.1}, {:.1}) mm",
        o[0].as_f64().unwrap_or(0.0) * 1e3,
        o[1].as_f64().unwrap_or(0.0) * 1e3,
        o[2].as_f64().unwrap_or(0.0) * 1e3
    );
    eprintln!(
        "optimiser stopped: {} after {} simulations (its own stopping test, not fidelity); REA time {:.2} s",
        s["optimizer"]["status"].as_str().unwrap_or("?"),
        s["optimizer"]["evaluations"],
        s["timings_s"]["rea"].as_f64().unwrap_or(f64::NAN)
    );
    crate::verdict::print(s);
    let r = &s["reactions"];
    if r["mode"] == "feasible" {
        eprintln!(
            "feasible reactions: constrained step on {} frames (Clarabel fallback {}, failed {})",
            r["conic_frames"], r["conic_fallbacks"], r["conic_failures"]
        );
        for c in r["contacts"].as_array().into_iter().flatten() {
            let part = |k: &str| {
                format!(
                    "{k} {:.0} % (free step off by {:.3e} {})",
                    100.0 * c[k]["active_fraction"].as_f64().unwrap_or(0.0),
                    c[k]["max_free_violation"].as_f64().unwrap_or(0.0),
                    c[k]["unit"].as_str().unwrap_or("")
                )
            };
            eprintln!(
                "  {}: active {}, {}, {}",
                c["name"].as_str().unwrap_or("?"),
                part("unilateral"),
                part("friction"),
                part("center_of_pressure")
            );
        }
    }
    eprintln!("results in {}", out.display());
}

/// `rea demo`: writes the built-in synthetic trial as lab files into `out/input` and runs
/// the pipeline on them into `out`.
pub(crate) fn demo(
    out: &Path,
    noise_mm: f64,
    seed: u64,
    optimize: OptimizeMode,
    force: bool,
    quiet: bool,
) -> Result<serde_json::Value, Failure> {
    use rea_core::synth::{SynthSettings, synthesize};
    let model = rea_core::builtin::full_body(
        rea_core::builtin::DEFAULT_HEIGHT,
        rea_core::builtin::DEFAULT_MASS,
    )?;
    if !(noise_mm.is_finite() && noise_mm >= 0.0) {
        return Err(Failure::input(format!(
            "--noise-mm must be >= 0, got {noise_mm}"
        )));
    }
    let trial = synthesize(
        &model,
        &SynthSettings {
            noise_sd: noise_mm * 1e-3,
            seed,
            duration: 2.2,
            ..Default::default()
        },
    )?;
    // The inputs are part of the result set: written into its staging folder.
    let staging = Target::prepare(out, force, &[])?.stage()?;
    let input = staging.dir().join("input");
    staging
        .write(|_| std::fs::create_dir_all(&input))
        .map_err(|e| Failure::input(format!("{}: {e}", input.display())))?;
    staging.write(|_| write_demo_inputs(&model, &trial, &input))?;
    if !quiet {
        eprintln!(
            "rea demo: built-in 12-segment, 27-DOF model (1.75 m, 72 kg), built-in gait, 2.2 s at 120 Hz, marker noise {noise_mm} mm (seed {seed}); inputs in {}",
            out.join("input").display()
        );
    }
    let args = RunArgs {
        spec: TrialSpec {
            files: TrialFiles {
                markers: Some(input.join("demo_walk.trc")),
                grf: Some(input.join("demo_walk_grf.mot")),
                external_loads: Some(input.join("demo_walk_grf.xml")),
                ..TrialFiles::default()
            },
            optimize: Some(optimize),
            cycle: true,
            ..TrialSpec::default()
        },
        out: out.to_path_buf(),
        force,
        quiet,
    };
    let show = !quiet && std::io::stderr().is_terminal();
    let mut observer = Terminal { show };
    let outcome = run_staged(&model, None, &args.spec, staging, &mut observer, &mut |e| {
        log(e, quiet, show)
    })?;
    finish(outcome, &args)
}

/// The demo trial as lab files in `input`: TRC, GRF .mot + ExternalLoads, the model as
/// .osim and its marker weights as an IK task set.
pub(crate) fn write_demo_inputs(
    model: &Model,
    trial: &rea_core::synth::SyntheticTrial,
    input: &Path,
) -> Result<(), Failure> {
    // Markers as TRC (mm, like OpenSim's examples).
    let nf = trial.n_frames();
    let markers = Markers {
        names: trial.marker_names.clone(),
        rate: 120.0,
        camera_rate: 120.0,
        time: trial.time.clone(),
        frame_numbers: (1..=nf as i64).collect(),
        positions: trial.markers.clone(),
        original_units: "mm".into(),
        orig_data_rate: 120.0,
        orig_data_start_frame: 1,
        orig_num_frames: nf as i64,
        file_name: "demo_walk.trc".into(),
    };
    markers.write_in(&input.join("demo_walk.trc"), "mm")?;
    // Reactions as an OpenSim GRF .mot with an ExternalLoads file (one force per foot).
    let mut labels = Vec::new();
    let mut forces = Vec::new();
    for c in &trial.contacts {
        let p = if c.name.ends_with("_l") || c.name.contains("left") || c.name.contains("calcn_l") {
            "1_"
        } else {
            ""
        };
        for id in ["ground_force_v", "ground_force_p", "ground_torque_"] {
            for ax in ["x", "y", "z"] {
                labels.push(format!("{p}{id}{ax}"));
            }
        }
        forces.push(ExternalForce {
            name: c.name.clone(),
            applies_force: true,
            applied_to_body: model.segments()[c.segment.0].name.clone(),
            force_expressed_in_body: "ground".into(),
            point_expressed_in_body: "ground".into(),
            force_identifier: Some(format!("{p}ground_force_v")),
            point_identifier: Some(format!("{p}ground_force_p")),
            torque_identifier: Some(format!("{p}ground_torque_")),
            data_source_name: Some("demo_walk_grf.mot".into()),
        });
    }
    let mut data = Vec::with_capacity(nf * labels.len());
    for k in 0..nf {
        for c in &trial.contacts {
            let on = c.on[k];
            data.extend_from_slice(&if on { c.force[k] } else { [0.0; 3] });
            data.extend_from_slice(&c.point[k]);
            data.extend_from_slice(&if on { c.moment[k] } else { [0.0; 3] });
        }
    }
    Table::new("demo_walk_grf", labels, trial.time.clone(), data, false)?
        .write(&input.join("demo_walk_grf.mot"))?;
    ExternalLoads {
        name: "externalloads".into(),
        forces,
        datafile: Some("demo_walk_grf.mot".into()),
        external_loads_model_kinematics_file: None,
        lowpass_cutoff_frequency_for_load_kinematics: None,
    }
    .write(&input.join("demo_walk_grf.xml"))?;
    // The model the trial was made with, so that the inputs are a complete trial that any
    // tool (rea run --model, OpenSim) can be run on.
    rea_core::io::osim::write_osim(model, &input.join("demo_model.osim"))?;
    // Its marker weights, which an .osim MarkerSet cannot carry (`rea run --ik-tasks`).
    crate::model_cmd::marker_weight_tasks(model).write(&input.join("demo_ik_tasks.xml"))?;
    Ok(())
}
