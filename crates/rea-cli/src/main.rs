//! `rea`: the command-line tool. Turns arguments into settings, calls rea-core, writes files.
//!
//! Exit codes: 0 done, 2 bad input (files, names, settings), 3 the solve failed, 4 the
//! result does not track the measurement (fidelity verdict `fail`; every output is written
//! and `summary.json` is marked).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use rea_core::Error;
use rea_core::batch::trial::TrialSpec;
use rea_core::model::Model;

mod adjust_cmd;
mod batch_cmd;
mod bench_cmd;
mod convert_cmd;
mod long_cmd;
mod model_cmd;
mod result_set;
mod run_cmd;
mod scale_cmd;
mod scaling_cmd;
mod verdict;

#[derive(Parser, Debug)]
#[command(
    name = "rea",
    version,
    after_help = "Exit codes: 0 done, 2 bad input (files, names, settings), 3 the solve failed, 4 the result does not track the measurement (fidelity verdict \"fail\": every output is written, summary.json is marked; see the README's \"Fidelity checks\").",
    about = "Residual Elimination Algorithm (Remy & Thelen 2009): dynamically consistent, residual-free gait kinematics and kinetics"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Scale a generic OpenSim model and place its markers (OpenSim's ScaleTool set-up).
    Scale(scale_cmd::ScaleArgs),
    /// Inspect or export a model.
    Model {
        #[command(subcommand)]
        command: ModelCommand,
    },
    /// Lab files -> dynamically consistent, residual-free kinematics, reactions and moments.
    ///
    /// After the solve the result is compared with the measurement (fidelity checks, limits
    /// in `[rea.fidelity]` of --config); a failing verdict exits with code 4 after writing
    /// every output.
    #[command(
        after_help = "Exit codes: 0 done, 2 bad input, 3 the solve failed, 4 the result does not track the measurement (every output written, summary.json's fidelity verdict \"fail\")."
    )]
    Run {
        /// Model: .urdf (with --marker-set) or the built-in model when omitted.
        #[arg(long)]
        model: Option<PathBuf>,
        /// OpenSim ScaleTool set-up: --model (or the set-up's model_file) is scaled first and
        /// the scaled model (written to OUT/scaled_model.osim) is run (issue 20).
        #[arg(long)]
        scale_setup: Option<PathBuf>,
        /// OpenSim MarkerSet XML for a URDF model.
        #[arg(long)]
        marker_set: Option<PathBuf>,
        #[command(flatten)]
        files: run_cmd::TrialFileArgs,
        /// OpenSim IK task set (or InverseKinematicsTool set-up) giving marker weights.
        #[arg(long)]
        ik_tasks: Option<PathBuf>,
        /// Settings file (TOML, the fields of PipelineSettings).
        #[arg(long)]
        config: Option<PathBuf>,
        /// What the outer optimisation varies.
        #[arg(long, value_enum)]
        optimize: Option<Optimize>,
        /// Reactions of the frame step: `free` (the paper's least squares) or `feasible`
        /// (kept physically possible: unilateral, friction cone, centre of pressure on the
        /// foot; the `[rea.feasible]` table of --config sets the constraints).
        #[arg(long, value_enum)]
        reactions: Option<Reactions>,
        /// Window start, s (negative values are fine: `--start -1`).
        #[arg(long, allow_negative_numbers = true)]
        start: Option<f64>,
        /// Window end, s.
        #[arg(long, allow_negative_numbers = true)]
        end: Option<f64>,
        /// Analyse one full gait cycle (foot strike to the next strike of the same foot).
        #[arg(long)]
        cycle: bool,
        /// Model adjustment (issue 16): `none` (default: estimated and reported in
        /// summary.json's `model_adjustment`, not applied), `com` (torso COM, as RRA),
        /// `mass` (total mass), `mass+com`, `segments` (segment-group masses + COM). When
        /// applied, REA runs on the adjusted model and it is written as model_adjusted.*;
        /// `[rea.adjust_model]` of --config sets the rest.
        #[arg(long, value_name = "none|com|mass|mass+com|segments")]
        adjust_model: Option<String>,
        /// Output folder, replaced as one set (docs/outputs.md): a reader sees the previous
        /// complete set or the new one, never a mix; a failed run leaves it as it was.
        #[arg(long)]
        out: PathBuf,
        /// Replace an --out holding files rea did not write (its old content is kept as
        /// OUT.replaced-UNIXTIME; nothing is deleted).
        #[arg(long)]
        force: bool,
        /// No progress or summary on stderr.
        #[arg(long)]
        quiet: bool,
        /// Print the summary as JSON on stdout.
        #[arg(long)]
        json: bool,
    },
    /// Estimates one set of mass and centre-of-mass corrections from several trials of one
    /// subject (standard pipeline kinematics and reactions of each) and writes the adjusted
    /// model and adjustment.json (the `model_adjustment` of summary.json).
    AdjustModel {
        /// Model: .osim, .urdf (with --marker-set) or the built-in model when omitted.
        #[arg(long)]
        model: Option<PathBuf>,
        /// OpenSim MarkerSet XML for a URDF model.
        #[arg(long)]
        marker_set: Option<PathBuf>,
        /// One trial, as comma-separated KEY=PATH with keys markers, kinematics, grf,
        /// external_loads, c3d (the files of `rea run`), e.g.
        /// `--trial markers=walk1.trc,grf=walk1_grf.mot,external_loads=walk1_grf.xml`.
        /// Repeat for every trial.
        #[arg(long, required = true)]
        trial: Vec<String>,
        /// What is estimated: com, mass, mass+com (default), segments.
        #[arg(long, default_value = "mass+com")]
        adjust_model: String,
        /// Settings file (TOML, the fields of PipelineSettings; `[rea.adjust_model]`).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        /// No summary on stderr.
        #[arg(long)]
        quiet: bool,
    },
    /// A study: the trials of a manifest (CSV or TOML, one row per trial), each run as
    /// `rea run --out DIR/<trial>`, in parallel; the study table in DIR/study.csv.
    ///
    /// Resumable (a trial whose results are up to date is skipped), failures isolated (a
    /// failed trial's error is in the table; the others go on). The manifest's columns:
    /// trial, subject, model, marker_set, markers, c3d, grf, external_loads, ik_tasks, start,
    /// end, cycle, optimize, config, scale_setup (empty = default; paths relative to the
    /// manifest); docs/batch.md.
    #[command(
        after_help = "Exit codes: 0 every trial ok or skipped, 2 bad manifest or arguments, 4 no trial failed but a result does not track the measurement (fidelity verdict \"fail\" in study.csv), 5 at least one trial failed (study.csv's status and error say which; the other trials' results are complete)."
    )]
    Batch(batch_cmd::BatchArgs),
    /// Benchmarks: `rea bench paper` reproduces the paper's synthetic evaluation.
    Bench {
        #[command(subcommand)]
        command: BenchCommand,
    },
    /// A C3D trial to OpenSim files: markers (.trc), force plates as GRF (.mot) and the
    /// ExternalLoads (.xml) that read them.
    Convert(convert_cmd::ConvertArgs),
    /// Generate the built-in synthetic walking trial (noise included), write it as TRC + GRF
    /// .mot + ExternalLoads, and run the whole pipeline on those files.
    Demo {
        /// Output folder (the inputs in input/, the results beside them), replaced as one
        /// set like `rea run --out`.
        #[arg(long, default_value = "rea-demo")]
        out: PathBuf,
        /// Replace an --out holding files rea did not write (kept as OUT.replaced-UNIXTIME).
        #[arg(long)]
        force: bool,
        /// Marker noise SD, mm.
        #[arg(long, default_value_t = 6.0)]
        noise_mm: f64,
        /// Noise seed.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        #[arg(long, value_enum, default_value = "pelvis")]
        optimize: Optimize,
        #[arg(long)]
        quiet: bool,
        #[arg(long)]
        json: bool,
    },
}

#[derive(Subcommand, Debug)]
enum BenchCommand {
    /// `rea batch` throughput (issue 17): demo-sized trials with --jobs 1 and --jobs 2
    /// against the same trials run alone; overhead per trial and peak memory.
    Batch {
        /// Trials (demo-sized: 2.2 s at 120 Hz, one gait cycle, pelvis search).
        #[arg(long, default_value_t = 20)]
        trials: usize,
        /// Print the figures as JSON on stdout only.
        #[arg(long)]
        json: bool,
    },
    /// A long synthetic trial (built-in walking, 6 mm noise) through the whole pipeline:
    /// stage times and peak memory (10 min at 120 Hz: the 500 MB target).
    Long {
        /// Trial length, minutes.
        #[arg(long, default_value_t = 10.0)]
        minutes: f64,
        /// Frame rate, Hz.
        #[arg(long, default_value_t = 120.0)]
        rate: f64,
        #[arg(long, value_enum, default_value = "pelvis")]
        optimize: Optimize,
        /// Print the figures as JSON on stdout only.
        #[arg(long)]
        json: bool,
    },
    /// Remy & Thelen 2009 section 2.8/3: noise 3-15 mm and offsets 0-25 mm (on 9 mm noise),
    /// standard pipeline vs REA full and pelvis, optionally a recorded trial's kinematics as
    /// truth (Table 3); writes RESULTS.md, results.json and the SVG figures into --out.
    Paper {
        /// Trials per noise level and per offset (paper: 10).
        #[arg(long, default_value_t = 10)]
        trials: usize,
        /// The CI subset (two 9 mm trials, one with a 25 mm offset, one on the recorded
        /// kinematics if given), asserting the headline claims: exit code 3 if one fails.
        #[arg(long)]
        quick: bool,
        /// Output directory (RESULTS.md, results.json, fig*.svg are replaced in it).
        #[arg(long, default_value = "benches/paper")]
        out: PathBuf,
        /// Seed of the first trial (recorded).
        #[arg(long, default_value_t = 2009)]
        seed: u64,
        /// A recorded trial's coordinates (OpenSim .mot/.sto, e.g. subject01's IK) that
        /// drive an extra synthetic truth, mapped onto the built-in model by coordinate name.
        #[arg(long, value_name = "FILE.mot")]
        kinematics: Option<PathBuf>,
        /// Render RESULTS.md and the figures again from a run's results.json (no trials
        /// are run; the run's command, machine and date are kept; --kinematics describes
        /// the recorded kinematics when the file does not).
        #[arg(long, value_name = "results.json", conflicts_with = "quick")]
        from_results: Option<PathBuf>,
    },
    /// Time per trial against its number of frames (0.5-8 s windows at 60/120/240 Hz) and
    /// against the number of trials, `pelvis` and `full`, on the built-in synthetic walking
    /// through the whole pipeline: a table, the fitted exponents, and scaling.csv,
    /// SCALING.md, scaling.json in --out (plot: benches/scaling_plot.py).
    Scaling {
        /// The subset 0.5-2 s at 60/120 Hz, 1 and 2 trials (about 25 s of CPU time on this machine; minutes under load).
        #[arg(long)]
        quick: bool,
        /// Window lengths, s (overrides the grid's or --quick's).
        #[arg(long, value_delimiter = ',')]
        windows: Option<Vec<f64>>,
        /// Frame rates, Hz.
        #[arg(long, value_delimiter = ',')]
        rates: Option<Vec<f64>>,
        /// Optimisation modes.
        #[arg(long, value_enum, value_delimiter = ',')]
        optimize: Option<Vec<Optimize>>,
        /// Numbers of trials (1 s at 120 Hz each, run one after the other); 0 = no trials rows.
        #[arg(long, value_delimiter = ',')]
        trials: Option<Vec<usize>>,
        /// Runs per row (the fastest is kept).
        #[arg(long, default_value_t = 1)]
        repeat: usize,
        /// REA segment length of long windows, s (PipelineSettings::segment_seconds; 0 = one
        /// segment whatever the length).
        #[arg(long, default_value_t = 1.5)]
        segment_seconds: f64,
        /// Output directory (scaling.csv, SCALING.md, scaling.json are replaced in it).
        #[arg(long, default_value = "benches/scaling")]
        out: PathBuf,
        /// No progress on stderr.
        #[arg(long)]
        quiet: bool,
        /// Render SCALING.md and scaling.csv again from a run's scaling.json (nothing is
        /// run; the run's command, machine and date are kept).
        #[arg(long, value_name = "scaling.json", conflicts_with = "quick")]
        from_results: Option<PathBuf>,
    },
}

/// `--reactions` values.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
enum Reactions {
    Free,
    Feasible,
}

impl From<Reactions> for rea_core::rea::ReactionMode {
    fn from(r: Reactions) -> Self {
        match r {
            Reactions::Free => rea_core::rea::ReactionMode::Free,
            Reactions::Feasible => rea_core::rea::ReactionMode::Feasible,
        }
    }
}

/// `--optimize` values.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
enum Optimize {
    Full,
    Pelvis,
    None,
}

impl From<Optimize> for rea_core::rea::OptimizeMode {
    fn from(o: Optimize) -> Self {
        match o {
            Optimize::Full => rea_core::rea::OptimizeMode::Full,
            Optimize::Pelvis => rea_core::rea::OptimizeMode::Pelvis,
            Optimize::None => rea_core::rea::OptimizeMode::None,
        }
    }
}

#[derive(Subcommand, Debug)]
enum ModelCommand {
    /// Print segments, coordinates, mass and markers (the built-in model when no file is given).
    Info {
        /// A .urdf model file (default: the built-in 12-segment, 27-DOF full-body model).
        model: Option<PathBuf>,
        /// OpenSim MarkerSet XML whose markers are attached to the model (URDF models).
        #[arg(long)]
        marker_set: Option<PathBuf>,
        /// Built-in model: body height, m.
        #[arg(long, default_value_t = rea_core::builtin::DEFAULT_HEIGHT)]
        height: f64,
        /// Built-in model: body mass, kg.
        #[arg(long, default_value_t = rea_core::builtin::DEFAULT_MASS)]
        mass: f64,
        /// Print as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Export a model as URDF and/or an OpenSim MarkerSet XML.
    Export {
        /// Source model (default: the built-in model).
        model: Option<PathBuf>,
        #[arg(long)]
        marker_set_in: Option<PathBuf>,
        #[arg(long, default_value_t = rea_core::builtin::DEFAULT_HEIGHT)]
        height: f64,
        #[arg(long, default_value_t = rea_core::builtin::DEFAULT_MASS)]
        mass: f64,
        /// Write the model as URDF here.
        #[arg(long)]
        urdf: Option<PathBuf>,
        /// Write the markers as an OpenSim MarkerSet XML here.
        #[arg(long)]
        marker_set: Option<PathBuf>,
        /// Write the marker weights as an OpenSim IKTaskSet XML here (a MarkerSet has no
        /// weights; give this file to `rea run --ik-tasks` or OpenSim's IK).
        #[arg(long)]
        ik_tasks: Option<PathBuf>,
    },
}

/// A failure with its exit code.
pub(crate) struct Failure {
    code: u8,
    msg: String,
}

impl From<Error> for Failure {
    fn from(e: Error) -> Self {
        // Numerical failures (a solve that failed, a diverged simulation) are exit code 3.
        let code = match e {
            Error::Numerical { .. } => 3,
            _ => 2,
        };
        Failure {
            code,
            msg: e.to_string(),
        }
    }
}

impl Failure {
    pub(crate) fn input(msg: impl Into<String>) -> Self {
        Failure {
            code: 2,
            msg: msg.into(),
        }
    }
}

/// [`load_model`] with the built-in model's default height and mass.
fn load_default_model(path: Option<&Path>, marker_set: Option<&Path>) -> Result<Model, Failure> {
    load_model(
        path,
        marker_set,
        rea_core::builtin::DEFAULT_HEIGHT,
        rea_core::builtin::DEFAULT_MASS,
    )
}

/// Loads a model file by extension, or the built-in model (`rea_core::batch::trial`);
/// prints what an .osim reader read past.
pub(crate) fn load_model(
    path: Option<&Path>,
    marker_set: Option<&Path>,
    height: f64,
    mass: f64,
) -> Result<Model, Failure> {
    let (model, notes) = rea_core::batch::trial::load_model(path, marker_set, height, mass)?;
    for w in &notes {
        eprintln!("rea: note: {w}");
    }
    Ok(model)
}

fn run(cli: Cli) -> Result<(), Failure> {
    match cli.command {
        Command::Convert(a) => convert_cmd::convert(&a),
        Command::Run {
            model,
            marker_set,
            files,
            ik_tasks,
            config,
            optimize,
            reactions,
            start,
            end,
            cycle,
            adjust_model,
            out,
            force,
            quiet,
            json,
            scale_setup,
        } => {
            let args = run_cmd::RunArgs {
                spec: TrialSpec {
                    files: files.into(),
                    ik_tasks,
                    config,
                    optimize: optimize.map(Into::into),
                    reactions: reactions.map(Into::into),
                    start,
                    end,
                    cycle,
                    adjust_model,
                    ..TrialSpec::default()
                },
                out,
                force,
                quiet: quiet || json,
            };
            let s = match &scale_setup {
                // Scaled into the result set's staging folder (the scaled model is one of
                // its files), then run on.
                Some(setup) => {
                    run_cmd::run_scaled(setup, model.as_deref(), marker_set.as_deref(), &args)?
                }
                None => run_cmd::run(model.as_deref(), marker_set.as_deref(), &args)?,
            };
            if json {
                println!(
                    "{}",
                    serde_json::to_string_pretty(&s).map_err(|e| Failure::input(e.to_string()))?
                );
            }
            verdict::check(&s, &args.out)
        }
        Command::AdjustModel {
            model,
            marker_set,
            trial,
            adjust_model,
            config,
            out,
            quiet,
        } => {
            let m = load_default_model(model.as_deref(), marker_set.as_deref())?;
            adjust_cmd::adjust_model(
                &m,
                model.as_deref(),
                &trial,
                &adjust_model,
                config.as_deref(),
                &out,
                quiet,
            )
        }
        Command::Bench {
            command: BenchCommand::Batch { trials, json },
        } => bench_cmd::batch(trials, json),
        Command::Bench {
            command:
                BenchCommand::Long {
                    minutes,
                    rate,
                    optimize,
                    json,
                },
        } => {
            let v = long_cmd::bench_long(minutes, rate, optimize.into(), json)?;
            if json {
                println!("{v}");
            }
            Ok(())
        }
        Command::Bench {
            command:
                BenchCommand::Paper {
                    trials,
                    quick,
                    out,
                    seed,
                    kinematics,
                    from_results,
                },
        } => match from_results {
            Some(file) => bench_cmd::paper_from_results(&file, &out, kinematics.as_deref()),
            None => bench_cmd::paper(trials, quick, &out, seed, kinematics.as_deref()),
        },
        Command::Bench {
            command:
                BenchCommand::Scaling {
                    quick,
                    windows,
                    rates,
                    optimize,
                    trials,
                    repeat,
                    segment_seconds,
                    out,
                    quiet,
                    from_results,
                },
        } => {
            if let Some(file) = from_results {
                return scaling_cmd::scaling_from_results(&file, &out, quiet);
            }
            let mut o = if quick {
                scaling_cmd::ScalingOptions::quick()
            } else {
                scaling_cmd::ScalingOptions::grid()
            };
            let cmd = std::iter::once("rea".to_string())
                .chain(std::env::args().skip(1))
                .collect::<Vec<_>>()
                .join(" ");
            if let Some(w) = windows {
                o.windows = w;
            }
            if let Some(r) = rates {
                o.rates = r;
            }
            if let Some(m) = optimize {
                o.modes = m.into_iter().map(Into::into).collect();
            }
            if let Some(t) = trials {
                o.trials = t.into_iter().filter(|&k| k != 0).collect();
            }
            o.repeat = repeat;
            o.segment_seconds = segment_seconds;
            o.quiet = quiet;
            scaling_cmd::scaling(&o, &out, &cmd)
        }
        Command::Demo {
            out,
            force,
            noise_mm,
            seed,
            optimize,
            quiet,
            json,
        } => {
            let s = run_cmd::demo(&out, noise_mm, seed, optimize.into(), force, quiet || json)?;
            if json {
                println!(
                    "{}",
                    serde_json::to_string_pretty(&s).map_err(|e| Failure::input(e.to_string()))?
                );
            }
            verdict::check(&s, &out)
        }
        Command::Batch(a) => batch_cmd::batch(&a),
        Command::Scale(a) => scale_cmd::run(&a),
        Command::Model { command } => match command {
            ModelCommand::Info {
                model,
                marker_set,
                height,
                mass,
                json,
            } => {
                let m = load_model(model.as_deref(), marker_set.as_deref(), height, mass)?;
                model_cmd::info(&m, json)
            }
            ModelCommand::Export {
                model,
                marker_set_in,
                height,
                mass,
                urdf,
                marker_set,
                ik_tasks,
            } => {
                let m = load_model(model.as_deref(), marker_set_in.as_deref(), height, mass)?;
                model_cmd::export(
                    &m,
                    urdf.as_deref(),
                    marker_set.as_deref(),
                    ik_tasks.as_deref(),
                )
            }
        },
    }
}

fn main() -> ExitCode {
    result_set::install_signal_cleanup();
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(f) => {
            eprintln!("rea: error: {}", f.msg);
            ExitCode::from(f.code)
        }
    }
}
