//! From lab data to REA: marker IK, filtering and differentiation, reactions, trial window,
//! standard inverse dynamics and REA (issue "lab pipeline"). File reading and writing are
//! the caller's (CLI, Python); this module works on the parsed data.
//!
//! Steps and defaults (each configurable in [`PipelineSettings`]):
//! 1. Markers are matched to the model's markers by name; model markers absent from the data
//!    and data markers absent from the model are reported as warnings, and a marker never
//!    measured is dropped (weight 0).
//! 2. IK on every frame of the trial ([`crate::ik`]), unless the trial brings its own
//!    coordinates ([`LabTrial::coordinates`]).
//! 3. Coordinates low-pass filtered zero-lag (4th order, 6 Hz, Remy & Thelen 2009 §2.8) over
//!    the whole trial, then an interpolating quintic spline gives q̇' and q̈' analytically; the
//!    same spline is the measured motion REA evaluates between frames.
//! 4. Each ground reaction is filtered (50 Hz, §2.8) as a wrench (force and moment about the
//!    origin, both linear in the measurement, unlike the centre of pressure), sampled onto
//!    the kinematic time base, and turned back into force + free moment at the point on the
//!    plate plane where the horizontal moment vanishes. A contact is on where its vertical
//!    force exceeds the threshold (20 N default).
//! 5. The analysed window (all, a time range, or one gait cycle from the reactions); data
//!    outside it still feed the filters and splines, so its ends carry no end effects.
//! 6. REA on the window (the standard inverse dynamics on the same inputs comes with it).
//!
//! Around [`run`]: [`load`] reads the lab files into a [`LabTrial`] (the format readers of
//! [`crate::io`] put together), [`results`] writes a [`PipelineResult`] as OpenSim files and
//! `summary.json`, [`report`] as `report.html`.

use serde::{Deserialize, Serialize};

pub mod adjust;
pub mod adjusted_model;
pub mod load;
pub mod no_contact;
pub mod plausibility;
pub mod report;
pub mod results;

use crate::contact::{Assignment, GroundReaction, assign_plates, find_feet};
use crate::error::{Error, Result};
use crate::ik::{IkResult, IkSettings, inverse_kinematics_observed, marker_errors};
use crate::model::Model;
use crate::optimize::{Observer, Progress};
use crate::rea::{MeasuredMotion, ReaResult, ReaSettings, TrialInputs, solve};
use crate::signal::{
    CutoffRule, FilterSettings, MultiSpline, SplineKind, ZeroLagLowpass, residual_analysis,
};
use crate::spatial::Vec3;
use crate::time_base::uniform_time_base;

/// Which part of the trial REA analyses.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Window {
    /// The whole trial.
    All,
    /// From `start` to `end`, s (frames inside, inclusive).
    Range { start: f64, end: f64 },
    /// One full gait cycle: a foot strike to the next strike of the same foot (from the
    /// reactions), the first such cycle in the trial.
    Cycle,
}

/// Pipeline settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PipelineSettings {
    pub filter: FilterSettings,
    /// Vertical force above which a contact is on, N. Default 20 N (a common force-plate
    /// threshold; OpenSim's examples use 10–20 N).
    pub contact_threshold: f64,
    /// Filter padding in seconds at each end (odd reflection). Default 0.25 s: longer than
    /// the 6 Hz filter's settling time (about 1.5 periods of the cutoff).
    pub pad_seconds: f64,
    pub window: Window,
    /// Foot segments for the automatic force-plate assignment; empty (default) = found by
    /// name ([`crate::contact::find_feet`]).
    pub feet: Vec<String>,
    /// Windows longer than twice this are solved by REA as consecutive segments of about
    /// this length, s (0 = never cut). Default 1.5 s (rea's choice: about one gait cycle,
    /// the window the paper analysed; measured on the built-in walking with 3-6 mm marker
    /// noise: 1.5 s segments converge in ~140 simulations each and track the measured motion
    /// within 0.05 rad, while 3 s windows starting at the trial's first frame converged to a
    /// wrong start and drifted, and single simulations over 9 s diverged).
    pub segment_seconds: f64,
    /// Lead-in and lead-out of the REA simulation, s: a window with data before (after) it
    /// is simulated from up to this much earlier (until this much later), the extra frames
    /// tracked like the window's and then cut off, so that the window's first and last
    /// frames are inside the simulation, away from the start the search chooses and the
    /// free end (issue 12: the largest changes sat at the window ends). Only frames with
    /// reaction data are used, and long windows solved in segments have none. Default 0
    /// (none). Measured on subject01 with 0.25 s: pelvis rotation change 1.51 instead of
    /// < 1 deg RMS (0.4-1.6 s) and 2.08 instead of 1.59 deg (0.5-2.0 s): a longer
    /// simulation drifts further (the whole-body motion is integrated open loop, see
    /// docs/fidelity.md), which outweighs moving the window's ends inside it.
    pub lead_seconds: f64,
    /// Largest mean horizontal distance from a plate's centre of pressure to a foot for the
    /// stance to be assigned to that foot, m. Default 0.3: one foot length (0.152 x body
    /// height, Winter 2009 Fig. 4.1, 0.27 m at 1.75 m) plus margin, since the centre of
    /// pressure lies under the foot.
    pub plate_foot_distance: f64,
    pub ik: IkSettings,
    pub rea: ReaSettings,
}

impl Default for PipelineSettings {
    fn default() -> Self {
        Self {
            filter: FilterSettings::default(),
            contact_threshold: 20.0,
            pad_seconds: 0.25,
            window: Window::All,
            feet: Vec::new(),
            segment_seconds: 1.5,
            lead_seconds: 0.0,
            plate_foot_distance: 0.3,
            ik: IkSettings::default(),
            rea: ReaSettings::default(),
        }
    }
}

/// Lab data of one trial, parsed (`Default`: no frames, no reactions).
#[derive(Clone, Debug, Default)]
pub struct LabTrial {
    /// (n_frames) marker times, s.
    pub time: Vec<f64>,
    pub marker_names: Vec<String>,
    /// (n_frames x n_data_markers x 3) m, NaN missing.
    pub markers: Vec<f64>,
    pub reactions: Vec<GroundReaction>,
    /// (n_frames x nq) coordinates on `time` (rad, m) computed elsewhere, e.g. OpenSim's
    /// IK: when given, the pipeline's IK is skipped and these are filtered and used as the
    /// measured motion (as OpenSim's RRA takes its desired kinematics). Markers are then
    /// optional: with markers REA tracks them, without it tracks these coordinates.
    pub coordinates: Option<Vec<f64>>,
    /// The frame rate the marker file states (TRC `DataRate`, C3D `POINT:RATE`), Hz;
    /// `None` when unknown. The time base uses it when the time column agrees
    /// ([`crate::time_base`]), and warns naming both rates when it does not.
    pub rate: Option<f64>,
    /// Force plates without an ExternalLoads mapping (a C3D's plates, a GRF file given
    /// alone): assigned to the feet from the kinematics ([`crate::contact`]) and added to
    /// `reactions`.
    pub plates: Vec<GroundReaction<()>>,
}

/// Everything the pipeline produced.
#[derive(Clone, Debug, Serialize)]
pub struct PipelineResult {
    /// Frames of the trial analysed (indices into the marker frames).
    pub window: [usize; 2],
    /// IK over the whole trial.
    pub ik: IkResult,
    /// (n_frames x nq) filtered coordinates and their spline derivatives, whole trial.
    pub q_filtered: Vec<f64>,
    pub qd_filtered: Vec<f64>,
    pub qdd_filtered: Vec<f64>,
    /// The measured reactions on the kinematic time base (whole trial).
    pub reactions: Vec<GroundReaction>,
    /// REA on the window (includes the standard inverse dynamics before).
    pub rea: ReaResult,
    /// How the force plates' stances were assigned to the feet (empty without plates).
    pub assignments: Vec<Assignment>,
    /// Does the REA result still track the measurement ([`crate::fidelity`]; tracked
    /// markers: IK weight > 0).
    pub fidelity: crate::fidelity::Fidelity,
    /// Flight intervals inside the window: runs of frames where no measured contact is on
    /// and the measured centre of mass falls ([`no_contact`]), `[first, last]` (inclusive
    /// indices into the marker frames, like `window`). REA gives these frames no reaction,
    /// so the whole body is ballistic there.
    pub flight: Vec<[usize; 2]>,
    /// Runs of the window with no measured contact on where the measured body is held up
    /// (a foot off the plates, [`no_contact`]): REA has no reaction to give there and cannot
    /// track them; a warning says so.
    pub supported_without_reaction: Vec<[usize; 2]>,
    /// The cutoff the coordinates were low-pass filtered with, and why
    /// ([`crate::signal::CutoffRule`]).
    pub coordinate_cutoff: CoordinateCutoff,
    /// Warnings (marker matching, data handling).
    pub warnings: Vec<String>,
    /// Seconds spent in IK, filtering, REA.
    pub timings: [f64; 3],
    /// The model adjustment estimated over the window (issue 16, [`crate::adjust`]);
    /// `None` when it could not be estimated (a warning says why). summary.json's
    /// `model_adjustment`.
    #[serde(skip)]
    pub model_adjustment: Option<crate::adjust::ModelAdjustment>,
    /// The model REA ran on when the adjustment was applied (`adjust_model.mode` not
    /// `none`); `None` = the model as given.
    #[serde(skip)]
    pub adjusted_model: Option<Model>,
}

/// The measured motion as the quintic spline of the filtered coordinates (see module docs).
pub struct SplineMotion<'a> {
    spline: &'a MultiSpline,
    time: &'a [f64],
}

impl MeasuredMotion for SplineMotion<'_> {
    fn eval(&self, k: usize, tau: f64, q: &mut [f64], qd: &mut [f64], qdd: &mut [f64]) {
        let k = k.min(self.time.len().saturating_sub(2));
        let t = self.time[k] + tau * (self.time[k + 1] - self.time[k]);
        if self.spline.eval_all(t, q, qd, qdd).is_err() {
            q.iter_mut()
                .chain(qd.iter_mut())
                .chain(qdd.iter_mut())
                .for_each(|v| *v = f64::NAN);
        }
    }
}

/// Frames per second of a time vector (median spacing), with a check of regularity.
fn sample_rate(time: &[f64], what: &str) -> Result<f64> {
    if time.len() < 2 {
        return Err(Error::shape(
            format!("{what} time"),
            "at least 2 samples",
            time.len(),
        ));
    }
    let mut d: Vec<f64> = time.windows(2).map(|w| w[1] - w[0]).collect();
    if let Some(i) = d.iter().position(|v| !(*v > 0.0)) {
        return Err(Error::invalid(
            format!("{what} time[{}]", i + 1),
            "strictly increasing times",
            time[i + 1],
        ));
    }
    d.sort_by(f64::total_cmp);
    Ok(1.0 / d[d.len() / 2])
}

fn filter(settings: &PipelineSettings, cutoff: f64, rate: f64, n: usize) -> Result<ZeroLagLowpass> {
    let pad = ((settings.pad_seconds * rate).round() as usize).clamp(1, n.saturating_sub(1).max(1));
    ZeroLagLowpass::new(
        settings.filter.order,
        cutoff,
        rate,
        Some(pad),
        settings.filter.cutoff_correction,
    )
}

/// The low-pass cutoff the coordinates were filtered with, and why.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CoordinateCutoff {
    /// Hz.
    pub hz: f64,
    /// How it was chosen, in words (for the summary and the warning).
    pub source: String,
    /// Per channel analysed (`MARKER.x|y|z`, or a coordinate's name when there are no
    /// markers), the residual-analysis cutoff in Hz, `None` where the data did not determine
    /// one; empty when no residual analysis was made.
    pub residual_analysis: Vec<(String, Option<f64>)>,
}

/// Filtered coordinates: (n_frames x nq) `q'`, `q̇'`, `q̈'` and their quintic spline.
type Filtered = (Vec<f64>, Vec<f64>, Vec<f64>, MultiSpline);

/// Zero-lag filter of the (n_frames x nq) coordinates `q` at `cutoff` Hz, and the quintic
/// spline's first and second derivatives at the frames.
fn filter_coordinates(
    settings: &PipelineSettings,
    cutoff: f64,
    rate: f64,
    time: &[f64],
    q: &[f64],
) -> Result<Filtered> {
    let nf = time.len();
    let nq = q.len() / nf.max(1);
    let q_filtered = filter(settings, cutoff, rate, nf)?.apply_channels(q, nq)?;
    let spline = MultiSpline::new(SplineKind::QuinticNotAKnot, time, &q_filtered, nq)?;
    let mut qd_filtered = vec![0.0; nf * nq];
    let mut qdd_filtered = vec![0.0; nf * nq];
    let mut tmp = vec![0.0; nq];
    for (k, t) in time.iter().enumerate() {
        let (qd, qdd) = (
            &mut qd_filtered[k * nq..(k + 1) * nq],
            &mut qdd_filtered[k * nq..(k + 1) * nq],
        );
        spline.eval_all(*t, &mut tmp, qd, qdd)?;
    }
    Ok((q_filtered, qd_filtered, qdd_filtered, spline))
}

/// The coordinate cutoff by [`CutoffRule`]: Winter's residual analysis (2009, section
/// 3.4.4.3) of the raw data, the median of the cutoffs found, never below
/// `coordinate_cutoff_hz`. Winter's method is for raw marker coordinates, so the channels
/// are the x, y and z of every tracked marker (IK weight > 0) measured in every frame of
/// the trial; with no such marker (coordinates given without markers) the free coordinates.
fn choose_coordinate_cutoff(
    model: &Model,
    data: CutoffData<'_>,
    rate: f64,
    settings: &PipelineSettings,
    flight: &[[usize; 2]],
) -> Result<CoordinateCutoff> {
    let fixed = settings.filter.coordinate_cutoff_hz;
    let analyse = match settings.filter.coordinate_cutoff {
        CutoffRule::Fixed => false,
        CutoffRule::ResidualAnalysis => true,
        CutoffRule::Auto => !flight.is_empty(),
    };
    if !analyse {
        return Ok(CoordinateCutoff {
            hz: fixed,
            source: "coordinate_cutoff_hz".into(),
            residual_analysis: Vec::new(),
        });
    }
    let (values, width, channels, markers) = cutoff_channels(model, &data);
    let nf = data.n_frames;
    let pad =
        ((settings.pad_seconds * rate).round() as usize).clamp(1, nf.saturating_sub(1).max(1));
    let mut per = Vec::with_capacity(channels.len());
    let mut col = vec![0.0; nf];
    for (name, j) in channels {
        for (f, v) in col.iter_mut().enumerate() {
            *v = values[f * width + j];
        }
        let r = residual_analysis(&col, rate, settings.filter.order, Some(pad))?;
        per.push((name, r.map(|r| r.cutoff_hz)));
    }
    let (hz, source) = median_cutoff(&per, fixed, settings.filter.coordinate_cutoff, markers);
    Ok(CoordinateCutoff {
        hz,
        source,
        residual_analysis: per,
    })
}

/// The channels of the residual analysis as (name, column) of a row-major `(n_frames x
/// width)` array, returned with it and whether they are markers: x, y and z of every
/// tracked marker (IK weight > 0) measured in every frame, or without such a marker the
/// free coordinates.
fn cutoff_channels<'a>(
    model: &Model,
    data: &CutoffData<'a>,
) -> (&'a [f64], usize, Vec<(String, usize)>, bool) {
    let nq = model.nq();
    let nm = model.n_markers();
    let tracked: Vec<usize> = (0..nm)
        .filter(|&m| {
            data.weights[m] > 0.0
                && (0..data.n_frames).all(|k| data.markers[(k * nm + m) * 3].is_finite())
        })
        .collect();
    if tracked.is_empty() {
        let free = (0..nq).filter(|&c| !model.coordinates()[c].locked);
        (
            data.q,
            nq,
            free.map(|c| (model.coordinates()[c].name.clone(), c))
                .collect(),
            false,
        )
    } else {
        let axes = tracked.iter().flat_map(|&m| {
            ["x", "y", "z"]
                .iter()
                .enumerate()
                .map(move |(i, a)| (m, i, a))
        });
        (
            data.markers,
            nm * 3,
            axes.map(|(m, i, a)| (format!("{}.{a}", model.markers()[m].name), m * 3 + i))
                .collect(),
            true,
        )
    }
}

/// The cutoff from the per-channel cutoffs `per`: their median, never below `fixed`
/// (kept when none was found), and the sentence saying why (`rule`, whether the channels
/// were marker coordinates).
fn median_cutoff(
    per: &[(String, Option<f64>)],
    fixed: f64,
    rule: CutoffRule,
    markers: bool,
) -> (f64, String) {
    let mut found: Vec<f64> = per.iter().filter_map(|(_, c)| *c).collect();
    found.sort_by(f64::total_cmp);
    let why = match rule {
        CutoffRule::Auto => "the window has flight phases (running), so",
        _ => "coordinate_cutoff = \"residual-analysis\":",
    };
    let what = if markers {
        "marker coordinates (x, y, z of the tracked markers)"
    } else {
        "free coordinates"
    };
    match found.len() {
        0 => (
            fixed,
            format!(
                "{why} residual analysis of the {what} was made but determined no cutoff; coordinate_cutoff_hz kept"
            ),
        ),
        n => {
            let median = if n % 2 == 1 {
                found[n / 2]
            } else {
                0.5 * (found[n / 2 - 1] + found[n / 2])
            };
            (
                median.max(fixed),
                format!(
                    "{why} the cutoff is the median of Winter's residual analysis over {n} of {} {what} ({median:.2} Hz; range {:.2}-{:.2} Hz), never below coordinate_cutoff_hz (set [filter] coordinate_cutoff = \"fixed\" to keep it)",
                    per.len(),
                    found[0],
                    found[n - 1]
                ),
            )
        }
    }
}

/// The raw data [`choose_coordinate_cutoff`] analyses.
struct CutoffData<'a> {
    n_frames: usize,
    /// (n_frames x n_model_markers x 3), NaN missing.
    markers: &'a [f64],
    /// IK weight per model marker (0 = not tracked).
    weights: &'a [f64],
    /// (n_frames x nq) IK coordinates.
    q: &'a [f64],
}

/// Runs the pipeline. `ik_weights` gives a weight per *model* marker (e.g. from an OpenSim
/// IK task set; `None` = the model's marker weights).
///
/// The steps of the module docs, each a function: [`validate_settings`],
/// [`kinematic_time_base`], [`match_markers`], [`trial_kinematics`], [`filter_coordinates`],
/// [`reactions_on_time_base`], [`window_and_runs`], [`refilter_at_chosen_cutoff`] (with
/// [`choose_coordinate_cutoff`]), [`check_reactions_cover_window`] and [`adjust_and_solve`]
/// (the model adjustment, [`segment_bounds`], [`rea_settings_for`], [`solve_window`], then
/// [`crate::fidelity::assess`]).
pub fn run(
    model: &Model,
    trial: &LabTrial,
    ik_weights: Option<&[f64]>,
    settings: &PipelineSettings,
    observer: &mut dyn Observer,
) -> Result<PipelineResult> {
    validate_settings(settings)?;
    let mut warnings = Vec::new();
    // 1.-3. Markers matched, IK, coordinates filtered and differentiated.
    let mut motion = trial_motion(model, trial, ik_weights, settings, observer, &mut warnings)?;

    // 4. Reactions onto the kinematic time base.
    let t1 = std::time::Instant::now();
    let (time, q) = (&motion.time, &motion.q);
    let (contacts, assigned, assignments) =
        reactions_on_time_base(model, trial, time, q, settings, &mut warnings)?;

    // 5. Window.
    let ((a, b), flight, supported_without_reaction) = window_and_runs(
        model,
        settings,
        trial,
        time,
        &contacts,
        (q, &motion.qd),
        &mut warnings,
    )?;

    // 5b. The coordinate cutoff by its rule, filtering again when it differs.
    let coordinate_cutoff =
        refilter_at_chosen_cutoff(model, settings, &mut motion, &flight, &mut warnings)?;
    let t_filter = motion.seconds[1] + t1.elapsed().as_secs_f64();
    let all_reactions = || trial.reactions.iter().chain(&assigned);
    check_reactions_cover_window(all_reactions(), &motion.time, (a, b))?;

    // 6. The model adjustment and REA on the window, in segments when it is long.
    let t2 = std::time::Instant::now();
    let spline = motion.spline.take().expect("trial_motion makes the spline");
    let span = reaction_span(all_reactions(), &motion.time);
    let measured = MeasuredWindow::of(&motion, &contacts, span, (a, b));
    let mut solved = adjust_and_solve(
        model,
        settings,
        &measured,
        spline,
        coordinate_cutoff.hz,
        observer,
        &mut warnings,
    )?;
    let solved_model = solved.adjusted_model.as_ref().unwrap_or(model);
    if let Some(f) = window_flight_momentum(solved_model, &motion, &flight, (a, b), &solved.rea) {
        solved.fidelity.attach_flight_momentum(f, &solved.rea.time);
    }
    let t_rea = t2.elapsed().as_secs_f64();
    Ok(PipelineResult {
        window: [a, b],
        ik: motion.ik,
        q_filtered: motion.q,
        qd_filtered: motion.qd,
        qdd_filtered: motion.qdd,
        reactions: contacts,
        rea: solved.rea,
        assignments,
        fidelity: solved.fidelity,
        flight,
        supported_without_reaction,
        coordinate_cutoff,
        warnings,
        timings: [motion.seconds[0], t_filter, t_rea],
        model_adjustment: solved.model_adjustment,
        adjusted_model: solved.adjusted_model,
    })
}

/// The trial's motion after steps 1 to 3, on the kinematic time base, whole trial.
struct TrialMotion {
    /// (n_frames) s, the nominal frame grid ([`kinematic_time_base`]), and its rate, Hz.
    time: Vec<f64>,
    rate: f64,
    /// (n_frames x n_model_markers x 3) matched markers, and IK's weight per model marker.
    markers: Vec<f64>,
    weights: Vec<f64>,
    ik: IkResult,
    /// (n_frames x nq) filtered `q'`, `q̇'`, `q̈'` and their quintic spline (taken by step 6).
    q: Vec<f64>,
    qd: Vec<f64>,
    qdd: Vec<f64>,
    spline: Option<MultiSpline>,
    /// Seconds spent in IK (step 2) and in filtering (step 3).
    seconds: [f64; 2],
}

/// Steps 1 to 3 of [`run`]: the kinematic time base ([`kinematic_time_base`]), the markers
/// matched ([`match_markers`]), IK ([`trial_kinematics`]) and the coordinates filtered at
/// `coordinate_cutoff_hz` ([`filter_coordinates`]).
fn trial_motion(
    model: &Model,
    trial: &LabTrial,
    ik_weights: Option<&[f64]>,
    settings: &PipelineSettings,
    observer: &mut dyn Observer,
    warnings: &mut Vec<String>,
) -> Result<TrialMotion> {
    let (time, rate) = kinematic_time_base(trial, warnings)?;
    warn_constrained_root(model, warnings);
    let (markers, weights) = match_markers(model, trial, ik_weights, warnings)?;
    let t0 = std::time::Instant::now();
    let ik = trial_kinematics(
        model, trial, &markers, &weights, settings, observer, warnings,
    )?;
    let t_ik = t0.elapsed().as_secs_f64();
    let t1 = std::time::Instant::now();
    let cutoff_hz = settings.filter.coordinate_cutoff_hz;
    let (q, qd, qdd, spline) = filter_coordinates(settings, cutoff_hz, rate, &time, &ik.q)?;
    Ok(TrialMotion {
        time,
        rate,
        markers,
        weights,
        ik,
        q,
        qd,
        qdd,
        spline: Some(spline),
        seconds: [t_ik, t1.elapsed().as_secs_f64()],
    })
}

/// Before step 1: the trial's markers have the shape of its time stamps, which rise
/// strictly; returns the nominal frame grid behind them and its rate (see
/// [`uniform_time_base`]).
fn kinematic_time_base(trial: &LabTrial, warnings: &mut Vec<String>) -> Result<(Vec<f64>, f64)> {
    check_marker_shape(trial)?;
    sample_rate(&trial.time, "marker")?;
    uniform_time_base(&trial.time, trial.rate, "marker", warnings)
}

/// Step 5b: the coordinate cutoff by its rule ([`FilterSettings::coordinate_cutoff`], see
/// [`choose_coordinate_cutoff`]); a window with flight (running) is filtered again at the
/// cutoff the data call for, into `motion`. The plates were assigned to the feet on the
/// first filtering; that needs only where the feet are. Its time goes to `motion.seconds[1]`.
fn refilter_at_chosen_cutoff(
    model: &Model,
    settings: &PipelineSettings,
    motion: &mut TrialMotion,
    flight: &[[usize; 2]],
    warnings: &mut Vec<String>,
) -> Result<CoordinateCutoff> {
    let t0 = std::time::Instant::now();
    let (rate, q) = (motion.rate, &motion.ik.q);
    let data = CutoffData {
        n_frames: motion.time.len(),
        markers: &motion.markers,
        weights: &motion.weights,
        q,
    };
    let cutoff = choose_coordinate_cutoff(model, data, rate, settings, flight)?;
    if let Some(again) = filter_again(settings, &cutoff, rate, &motion.time, q, warnings)? {
        let spline;
        (motion.q, motion.qd, motion.qdd, spline) = again;
        motion.spline = Some(spline);
    }
    motion.seconds[1] += t0.elapsed().as_secs_f64();
    Ok(cutoff)
}

/// What step 6 gives: the inertial estimate and the adjusted model (when REA ran on one),
/// REA's result and its fidelity.
struct Solved {
    model_adjustment: Option<crate::adjust::ModelAdjustment>,
    adjusted_model: Option<Model>,
    rea: ReaResult,
    fidelity: crate::fidelity::Fidelity,
}

/// Step 6: the model adjustment (issue 16: estimated from the filtered kinematics and the
/// reactions of the window; REA runs on the adjusted model when `adjust_model.mode` asks),
/// then REA on the window and its fidelity ([`solve_and_assess`]). `cutoff_hz` is the
/// coordinates' cutoff.
fn adjust_and_solve(
    model: &Model,
    settings: &PipelineSettings,
    measured: &MeasuredWindow,
    spline: MultiSpline,
    cutoff_hz: f64,
    observer: &mut dyn Observer,
    warnings: &mut Vec<String>,
) -> Result<Solved> {
    let f = &measured.filtered;
    let (model_adjustment, adjusted_model) = adjust::adjust_in_pipeline(
        model,
        [f.q, f.qd, f.qdd],
        measured.contacts,
        measured.window,
        (f.rate, cutoff_hz),
        settings,
        warnings,
    )?;
    let model = adjusted_model.as_ref().unwrap_or(model);
    let (rea, fidelity) = solve_and_assess(model, settings, measured, spline, observer, warnings)?;
    Ok(Solved {
        model_adjustment,
        adjusted_model,
        rea,
        fidelity,
    })
}

/// Step 5: the analysed window (the whole trial less support without a reaction at its
/// ends, see [`no_contact::trim_unsupported_ends`]; a range or a gait cycle as asked) and
/// its runs of frames without contact, flight and support (`motion`: the filtered
/// coordinates and their derivatives, whole trial).
fn window_and_runs(
    model: &Model,
    settings: &PipelineSettings,
    trial: &LabTrial,
    time: &[f64],
    contacts: &[GroundReaction],
    motion: (&[f64], &[f64]),
    warnings: &mut Vec<String>,
) -> Result<WindowRuns> {
    let (a, b) = analysed_window(settings, trial, time, contacts)?;
    let (a, b) = match settings.window {
        Window::All => {
            no_contact::trim_unsupported_ends(model, contacts, time, motion, (a, b), warnings)
        }
        _ => (a, b),
    };
    let (flight, supported) =
        no_contact::window_runs(model, contacts, time, motion, (a, b), warnings);
    Ok(((a, b), flight, supported))
}

/// The analysed window `(first, last)`, its flight runs and its runs of support without a
/// reaction, as `[first, last]` frames.
type WindowRuns = ((usize, usize), Vec<[usize; 2]>, Vec<[usize; 2]>);

/// What step 6 solves on: the whole trial's filtered coordinates, reactions and markers on
/// the kinematic time base, and the analysed window.
struct MeasuredWindow<'a> {
    /// The filtered coordinates (`spline` left `None`: [`solve_and_assess`] owns it).
    filtered: FilteredTrial<'a>,
    contacts: &'a [GroundReaction],
    /// The frames every reaction has data for (see [`reaction_span`]).
    reaction_span: (usize, usize),
    /// (n_frames x n_model_markers x 3) matched markers, and IK's weight per model marker.
    markers: &'a [f64],
    weights: &'a [f64],
    /// `(first, last)` frame.
    window: (usize, usize),
}

impl<'a> MeasuredWindow<'a> {
    /// The window `(first, last)` of `motion` (its filtered coordinates, spline left
    /// `None`), with the reactions on the kinematic time base and their `reaction_span`.
    fn of(
        motion: &'a TrialMotion,
        contacts: &'a [GroundReaction],
        reaction_span: (usize, usize),
        window: (usize, usize),
    ) -> Self {
        MeasuredWindow {
            filtered: FilteredTrial {
                time: &motion.time,
                rate: motion.rate,
                q: &motion.q,
                qd: &motion.qd,
                qdd: &motion.qdd,
                spline: None,
            },
            contacts,
            reaction_span,
            markers: &motion.markers,
            weights: &motion.weights,
            window,
        }
    }
}

/// Step 6: REA on the window of `measured` (in segments when it is long; `spline` is the
/// whole trial's, freed when segments make their own) and the fidelity checks of its result.
fn solve_and_assess(
    model: &Model,
    settings: &PipelineSettings,
    measured: &MeasuredWindow,
    spline: MultiSpline,
    observer: &mut dyn Observer,
    warnings: &mut Vec<String>,
) -> Result<(ReaResult, crate::fidelity::Fidelity)> {
    let (a, b) = measured.window;
    let nq = model.nq();
    let bounds = segment_bounds(settings, measured.filtered.time, (a, b), warnings)?;
    let rea_settings = rea_settings_for(model, settings, measured.weights);
    // Cut into segments, each segment's measured motion is a spline of its own frames plus
    // one second on either side (see solve_window), and the whole-trial spline is freed:
    // on 10 minutes at 120 Hz it holds 93 MB.
    let spline = (bounds.len() == 1).then_some(spline);
    let filtered = FilteredTrial {
        spline: spline.as_ref(),
        ..measured.filtered
    };
    let track_markers = measured.weights.iter().any(|w| *w > 0.0);
    let window = WindowInputs {
        contacts: measured.contacts,
        markers: track_markers.then_some(measured.markers),
        n_markers: model.n_markers(),
        lead_frames: lead_frames(settings, filtered.rate)?,
        reaction_span: measured.reaction_span,
    };
    let rea = solve_window(model, &filtered, &window, &bounds, &rea_settings, observer)?;
    let fidelity = assess_window(
        model,
        &filtered.q[a * nq..(b + 1) * nq],
        measured.weights,
        measured.contacts,
        [a, b],
        &rea,
        &rea_settings,
    )?;
    Ok((rea, fidelity))
}

/// The coordinates filtered again at the chosen cutoff when it is not
/// `coordinate_cutoff_hz` (with a warning saying why), else `None`.
fn filter_again(
    settings: &PipelineSettings,
    cutoff: &CoordinateCutoff,
    rate: f64,
    time: &[f64],
    q: &[f64],
    warnings: &mut Vec<String>,
) -> Result<Option<Filtered>> {
    if cutoff.hz == settings.filter.coordinate_cutoff_hz {
        return Ok(None);
    }
    let again = filter_coordinates(settings, cutoff.hz, rate, time, q)?;
    warnings.push(format!(
        "coordinates low-pass filtered at {:.2} Hz, not {} Hz: {}",
        cutoff.hz, settings.filter.coordinate_cutoff_hz, cutoff.source
    ));
    Ok(Some(again))
}

/// The markers hold n_frames x n_data_markers x 3 values.
fn check_marker_shape(trial: &LabTrial) -> Result<()> {
    let nf = trial.time.len();
    let nm_data = trial.marker_names.len();
    if trial.markers.len() != nf * nm_data * 3 {
        return Err(Error::shape(
            "markers",
            format!("{nf} frames x {nm_data} markers x 3"),
            trial.markers.len(),
        ));
    }
    Ok(())
}

/// `lead_seconds` (>= 0) in frames at `rate`.
fn lead_frames(settings: &PipelineSettings, rate: f64) -> Result<usize> {
    let lead = settings.lead_seconds;
    if !(lead.is_finite() && lead >= 0.0) {
        return Err(Error::Settings {
            name: "lead_seconds".into(),
            msg: format!("must be >= 0 s, got {lead}"),
        });
    }
    Ok((lead * rate).round() as usize)
}

/// Step 7: the fidelity verdict of `rea` against the window's filtered coordinates
/// `q_window` and the tracked markers (IK weight > 0), with the reactions' consistency
/// ([`attach_reaction_consistency`]).
fn assess_window(
    model: &Model,
    q_window: &[f64],
    weights: &[f64],
    contacts: &[GroundReaction],
    window: [usize; 2],
    rea: &ReaResult,
    rea_settings: &ReaSettings,
) -> Result<crate::fidelity::Fidelity> {
    let tracked: Vec<bool> = weights.iter().map(|w| *w > 0.0).collect();
    let mut fidelity = crate::fidelity::assess(model, q_window, &tracked, rea, rea_settings)?;
    attach_reaction_consistency(model, contacts, window, q_window, rea, &mut fidelity);
    Ok(fidelity)
}

/// Whether the measured reactions and the measured motion `q_window` (the window's filtered
/// coordinates) agree at all, and how far REA's reactions moved the centre of mass
/// ([`crate::fidelity::consistency`]), attached to `fidelity`. Without reactions there is
/// nothing to compare; a window under 3 frames has no line to fit (a diagnostic only).
fn attach_reaction_consistency(
    model: &Model,
    contacts: &[GroundReaction],
    [a, b]: [usize; 2],
    q_window: &[f64],
    rea: &ReaResult,
    fidelity: &mut crate::fidelity::Fidelity,
) {
    if contacts.is_empty() {
        return;
    }
    let total = |on: &[bool], force: &[[f64; 3]], k: usize| if on[k] { force[k] } else { [0.0; 3] };
    let sum = |forces: Vec<[f64; 3]>| {
        forces
            .into_iter()
            .fold([0.0; 3], |s, f| [s[0] + f[0], s[1] + f[1], s[2] + f[2]])
    };
    let measured: Vec<[f64; 3]> = (a..=b)
        .map(|k| sum(contacts.iter().map(|c| total(&c.on, &c.force, k)).collect()))
        .collect();
    let adjusted: Vec<[f64; 3]> = (0..rea.time.len())
        .map(|k| {
            sum(rea
                .contacts
                .iter()
                .map(|c| total(&c.on, &c.force, k))
                .collect())
        })
        .collect();
    if let Ok(c) =
        crate::fidelity::reaction_consistency(model, &rea.time, q_window, &measured, &adjusted)
    {
        fidelity.attach_consistency(c);
    }
}

/// The measured angular momentum over each flight of the window `(a, b)`
/// ([`crate::fidelity::flight_momentum`]: it cannot change in flight, and where the measured
/// motion's does, REA has to turn the body), on the frames of `rea`; None without flight
/// (or when it cannot be measured: a diagnostic only).
fn window_flight_momentum(
    model: &Model,
    motion: &TrialMotion,
    flight: &[[usize; 2]],
    (a, b): (usize, usize),
    rea: &ReaResult,
) -> Option<Vec<crate::fidelity::FlightMomentum>> {
    let nq = model.nq();
    let rows = a * nq..(b + 1) * nq;
    if flight.is_empty() || rea.time.len() != b + 1 - a {
        return None;
    }
    let local: Vec<[usize; 2]> = flight.iter().map(|f| [f[0] - a, f[1] - a]).collect();
    crate::fidelity::flight_momentum(
        model,
        &rea.time,
        &motion.q[rows.clone()],
        &motion.qd[rows.clone()],
        &motion.qdd[rows],
        &local,
    )
    .ok()
}

/// Warns when the model's root (the joints between the ground and the base segment) has
/// fewer than six free coordinates: a planar pelvis, or root coordinates locked in the
/// model. REA then holds the whole-body equations only along the root's free directions
/// (`whole_body::free_root_basis`); the root's joint takes the rest as a constraint load, and
/// the residuals reported are the part along the free directions, as OpenSim's ID reports
/// residuals only for a model's coordinates.
fn warn_constrained_root(model: &Model, warnings: &mut Vec<String>) {
    let root = model.root_coordinates();
    let free: Vec<&str> = root
        .iter()
        .filter(|&&c| !model.coordinates()[c].locked)
        .map(|&c| model.coordinates()[c].name.as_str())
        .collect();
    if free.len() < 6 {
        let locked: Vec<&str> = root
            .iter()
            .filter(|&&c| model.coordinates()[c].locked)
            .map(|&c| model.coordinates()[c].name.as_str())
            .collect();
        let locked = if locked.is_empty() {
            String::new()
        } else {
            format!("; locked in the model: {}", locked.join(", "))
        };
        warnings.push(format!(
            "the model's root has {} free coordinates, not 6 ({}{locked}): REA holds the whole-body equations along those directions only, the root's joint takes the rest as a constraint load (not a residual), and the pelvis residuals are reported along the free directions",
            free.len(),
            if free.is_empty() { "none".to_string() } else { free.join(", ") },
        ));
    }
}

/// Validates the settings [`run`] checks before it reads the trial: filter, IK and REA
/// settings and the contact threshold (the plate, segment and lead settings are checked
/// where they are used).
fn validate_settings(settings: &PipelineSettings) -> Result<()> {
    settings.filter.validate()?;
    settings.ik.validate()?;
    settings.rea.validate()?;
    if !(settings.contact_threshold.is_finite() && settings.contact_threshold >= 0.0) {
        return Err(Error::Settings {
            name: "contact_threshold".into(),
            msg: format!("must be >= 0 N, got {}", settings.contact_threshold),
        });
    }
    Ok(())
}

/// Step 1: the trial's markers in the model's marker order, (n_frames x n_model_markers x 3)
/// m with NaN where a marker is missing, and the IK weight of each model marker (`ik_weights`
/// or the model's; 0 for a marker the data lack or never measure). Warns about markers of
/// the model not in the data and of the data not in the model; refuses fewer than 3 usable
/// markers when the trial brings no coordinates.
fn match_markers(
    model: &Model,
    trial: &LabTrial,
    ik_weights: Option<&[f64]>,
    warnings: &mut Vec<String>,
) -> Result<(Vec<f64>, Vec<f64>)> {
    let nf = trial.time.len();
    let nm_data = trial.marker_names.len();
    let nm = model.n_markers();
    let mut markers = vec![f64::NAN; nf * nm * 3];
    let mut weights: Vec<f64> = match ik_weights {
        Some(w) => {
            if w.len() != nm {
                return Err(Error::shape(
                    "IK marker weights",
                    format!("{nm} (one per model marker)"),
                    w.len(),
                ));
            }
            w.to_vec()
        }
        None => model.markers().iter().map(|m| m.weight).collect(),
    };
    let mut missing_in_data = Vec::new();
    let mut never_measured = Vec::new();
    for (m, mk) in model.markers().iter().enumerate() {
        match trial.marker_names.iter().position(|n| *n == mk.name) {
            Some(d) => {
                for k in 0..nf {
                    for c in 0..3 {
                        markers[(k * nm + m) * 3 + c] = trial.markers[(k * nm_data + d) * 3 + c];
                    }
                }
                if (0..nf).all(|k| markers[(k * nm + m) * 3].is_nan()) {
                    never_measured.push(mk.name.as_str());
                    weights[m] = 0.0;
                }
            }
            None => {
                missing_in_data.push(mk.name.clone());
                weights[m] = 0.0;
            }
        }
    }
    match never_measured.as_slice() {
        [] => {}
        [one] => warnings.push(format!(
            "marker '{one}' is never measured in the trial: not used"
        )),
        all => warnings.push(format!(
            "{} markers are never measured in the trial (not used): {}",
            all.len(),
            all.join(", ")
        )),
    }
    warn_unmatched_markers(model, trial, &missing_in_data, warnings);
    if trial.coordinates.is_none() && weights.iter().filter(|w| **w > 0.0).count() < 3 {
        return Err(too_few_markers(model, trial, &weights));
    }
    Ok((markers, weights))
}

/// Warns about the model markers not in the data (`missing_in_data`; nothing when the
/// trial has no marker data at all, e.g. `--kinematics` alone) and the data's markers not
/// in the model.
fn warn_unmatched_markers(
    model: &Model,
    trial: &LabTrial,
    missing_in_data: &[String],
    warnings: &mut Vec<String>,
) {
    if !missing_in_data.is_empty() && !trial.marker_names.is_empty() {
        warnings.push(format!(
            "{} model markers are not in the marker data (not used): {}",
            missing_in_data.len(),
            missing_in_data.join(", ")
        ));
    }
    let extra: Vec<&str> = trial
        .marker_names
        .iter()
        .filter(|n| model.markers().iter().all(|m| m.name != **n))
        .map(|s| s.as_str())
        .collect();
    if !extra.is_empty() {
        warnings.push(format!(
            "{} markers in the data are not in the model (ignored): {}",
            extra.len(),
            extra.join(", ")
        ));
    }
}

/// The error for fewer than 3 usable markers (data and weight > 0), naming some of the
/// model's and the data's markers.
fn too_few_markers(model: &Model, trial: &LabTrial, weights: &[f64]) -> Error {
    let sample = |names: Vec<&str>| {
        let n = names.len();
        let mut s = names.into_iter().take(6).collect::<Vec<_>>().join(", ");
        if n > 6 {
            s.push_str(&format!(", ... ({n} in all)"));
        }
        s
    };
    Error::invalid(
        "markers",
        format!(
            "at least 3 model markers with data and weight > 0 (the model's markers: {}; use a model whose marker names match the data, or give coordinates with --kinematics)",
            sample(model.markers().iter().map(|m| m.name.as_str()).collect())
        ),
        format!(
            "{} usable; the data's {} markers: {}",
            weights.iter().filter(|w| **w > 0.0).count(),
            trial.marker_names.len(),
            sample(trial.marker_names.iter().map(String::as_str).collect())
        ),
    )
}

/// Step 2: the coordinates of every frame, by IK on the matched `markers` (progress to
/// `observer`; a warning counts frames with fewer than 3 markers), or the trial's own
/// coordinates (checked for shape and finiteness) with their marker errors.
fn trial_kinematics(
    model: &Model,
    trial: &LabTrial,
    markers: &[f64],
    weights: &[f64],
    settings: &PipelineSettings,
    observer: &mut dyn Observer,
    warnings: &mut Vec<String>,
) -> Result<IkResult> {
    let nf = trial.time.len();
    let nq = model.nq();
    let given = trial.coordinates.as_deref();
    let ik = match given {
        None => inverse_kinematics_observed(
            model,
            markers,
            nf,
            weights,
            &settings.ik,
            None,
            &mut |done, total| observer.stage("IK", done, total),
        )?,
        Some(q) => {
            if q.len() != nf * nq {
                return Err(Error::shape(
                    "trial coordinates",
                    format!("{nf} frames x {nq} coordinates"),
                    q.len(),
                ));
            }
            if let Some(i) = q.iter().position(|v| !v.is_finite()) {
                return Err(Error::invalid(
                    format!(
                        "trial coordinates: frame {}, coordinate '{}'",
                        i / nq + 1,
                        model.coordinates()[i % nq].name
                    ),
                    "a finite value",
                    q[i],
                ));
            }
            marker_errors(model, q, markers, nf, weights)?
        }
    };
    let bad_frames = ik.n_used.iter().filter(|n| **n < 3).count();
    if given.is_none() && bad_frames > 0 {
        warnings.push(format!("{bad_frames} frames have fewer than 3 markers: their pose is carried over from the previous frame"));
    }
    Ok(ik)
}

/// Step 4: every reaction on the kinematic time base `time` as a contact (the trial's
/// reactions, then its force plates assigned to the feet from the filtered coordinates
/// `q_filtered`), the plates' reactions as assigned, and how they were assigned. Warns
/// about frames outside a reaction's time span and reactions that never exceed the contact
/// threshold.
fn reactions_on_time_base(
    model: &Model,
    trial: &LabTrial,
    time: &[f64],
    q_filtered: &[f64],
    settings: &PipelineSettings,
    warnings: &mut Vec<String>,
) -> Result<(Vec<GroundReaction>, Vec<GroundReaction>, Vec<Assignment>)> {
    let nf = time.len();
    let mut assignments = Vec::new();
    let mut assigned = Vec::new();
    if !trial.plates.is_empty() {
        if !(settings.plate_foot_distance.is_finite() && settings.plate_foot_distance > 0.0) {
            return Err(Error::Settings {
                name: "plate_foot_distance".into(),
                msg: format!("must be > 0 m, got {}", settings.plate_foot_distance),
            });
        }
        let feet = find_feet(model, &settings.feet)?;
        let (r, a, w) = assign_plates(
            model,
            &feet,
            time,
            q_filtered,
            &trial.plates,
            settings.contact_threshold,
            settings.plate_foot_distance,
        )?;
        assigned = r;
        assignments = a;
        warnings.extend(w);
    }
    let mut contacts = Vec::new();
    for r in trial.reactions.iter().chain(&assigned) {
        contacts.push(reaction_on_time_base(r, time, settings)?);
        // Reactions are sampled onto the kinematic time base at any rate; frames outside
        // their time span carry no load: say so.
        if let (Some(r0), Some(r1)) = (r.time.first(), r.time.last()) {
            let outside = time
                .iter()
                .filter(|t| **t < r0 - 1e-9 || **t > r1 + 1e-9)
                .count();
            if outside > 0 {
                warnings.push(format!(
                    "reaction '{}' covers {r0:.3}-{r1:.3} s, the kinematics {:.3}-{:.3} s: {outside} frames outside its span carry no load from it",
                    r.name,
                    time[0],
                    time[nf - 1]
                ));
            }
        }
    }
    for c in &contacts {
        if c.on.iter().all(|o| !o) {
            warnings.push(format!(
                "reaction '{}' never exceeds the contact threshold of {} N: no load",
                c.name, settings.contact_threshold
            ));
        }
    }
    Ok((contacts, assigned, assignments))
}

/// Step 5: the first and last frame (inclusive) REA analyses: all frames, the frames inside
/// a time range (by the lab's time stamps), or one gait cycle from the `contacts`.
fn analysed_window(
    settings: &PipelineSettings,
    trial: &LabTrial,
    time: &[f64],
    contacts: &[GroundReaction],
) -> Result<(usize, usize)> {
    let nf = time.len();
    Ok(match &settings.window {
        Window::All => (0, nf - 1),
        Window::Range { start, end } => {
            if !(start < end) {
                return Err(Error::invalid(
                    "trial window",
                    "start < end",
                    format!("{start}..{end}"),
                ));
            }
            // By the lab's time stamps, not the grid (crate::time_base): `start` = 0.717
            // selects the frame the file stamps 0.717 (grid time 0.71666...).
            let a = trial.time.iter().position(|t| *t >= *start - 1e-9);
            let b = trial.time.iter().rposition(|t| *t <= *end + 1e-9);
            match (a, b) {
                (Some(a), Some(b)) if b > a => (a, b),
                _ => {
                    return Err(Error::invalid(
                        "trial window",
                        format!(
                            "a range with at least 2 frames inside the trial ({:.3}..{:.3} s)",
                            time[0],
                            time[nf - 1]
                        ),
                        format!("{start}..{end} s"),
                    ));
                }
            }
        }
        Window::Cycle => gait_cycle(contacts).ok_or_else(|| {
            // Say what each reaction has (issue 15: "fewer" alone was garbled).
            let found = if contacts.is_empty() {
                "no reaction at all".to_string()
            } else {
                contacts
                    .iter()
                    .map(|c| {
                        let n = (1..c.on.len()).filter(|&k| c.on[k] && !c.on[k - 1]).count();
                        format!("'{}' {n} strike(s)", c.name)
                    })
                    .collect::<Vec<_>>()
                    .join(", ")
            };
            Error::invalid(
                "trial window --cycle",
                format!(
                    "two strikes of the same foot (a rise of its reaction above {} N) within {:.3}-{:.3} s; or choose the window with --start/--end",
                    settings.contact_threshold,
                    time[0],
                    time[nf - 1]
                ),
                found,
            )
        })?,
    })
}

/// Refuses a reaction that ends (or starts) inside the analysed window `(a, b)`: it leaves
/// frames of the window with no load from it, and REA would balance a body that seems to
/// lose its support (seen: marker RMS 102 mm, exit 0). That is an input error, not a warning.
fn check_reactions_cover_window<'a>(
    reactions: impl Iterator<Item = &'a GroundReaction>,
    time: &[f64],
    (a, b): (usize, usize),
) -> Result<()> {
    for r in reactions {
        if let (Some(&r0), Some(&r1)) = (r.time.first(), r.time.last())
            && (time[a] < r0 - 1e-9 || time[b] > r1 + 1e-9)
        {
            return Err(Error::invalid(
                format!("reaction '{}'", r.name),
                format!(
                    "data over the whole analysed window {:.3}-{:.3} s (choose --start/--end inside {r0:.3}-{r1:.3} s)",
                    time[a], time[b]
                ),
                format!("data only over {r0:.3}-{r1:.3} s"),
            ));
        }
    }
    Ok(())
}

/// The frames every reaction has data for, `(first, last)` (inclusive indices into
/// `time`; all frames without reactions): the simulation's lead-in and lead-out may not
/// leave them.
fn reaction_span<'a>(
    reactions: impl Iterator<Item = &'a GroundReaction>,
    time: &[f64],
) -> (usize, usize) {
    let nf = time.len();
    let (mut fa, mut fb) = (0, nf - 1);
    for r in reactions {
        if let (Some(&r0), Some(&r1)) = (r.time.first(), r.time.last()) {
            fa = fa.max(time.iter().position(|t| *t >= r0 - 1e-9).unwrap_or(nf - 1));
            fb = fb.min(time.iter().rposition(|t| *t <= r1 + 1e-9).unwrap_or(0));
        }
    }
    (fa, fb)
}

/// The window `(a, b)` cut into the consecutive segments REA solves one by one, as
/// `(first, last)` frames: one segment unless the window is longer than twice
/// `segment_seconds` (then about that long each, with a warning).
fn segment_bounds(
    settings: &PipelineSettings,
    time: &[f64],
    (a, b): (usize, usize),
    warnings: &mut Vec<String>,
) -> Result<Vec<(usize, usize)>> {
    let seg = settings.segment_seconds;
    if !(seg.is_finite() && seg >= 0.0) {
        return Err(Error::Settings {
            name: "segment_seconds".into(),
            msg: format!("must be >= 0 s (0 = never cut), got {seg}"),
        });
    }
    let duration = time[b] - time[a];
    let n_segments = if seg > 0.0 && duration > 2.0 * seg {
        ((duration / seg).round() as usize).max(1)
    } else {
        1
    };
    let frames = b - a + 1;
    let bounds: Vec<(usize, usize)> = (0..n_segments)
        .map(|i| {
            (
                a + i * frames / n_segments,
                a + (i + 1) * frames / n_segments - 1,
            )
        })
        .collect();
    if n_segments > 1 {
        warnings.push(format!(
            "the {duration:.1} s window is solved as {n_segments} consecutive segments of about {seg} s (segment_seconds), each with its own initial state and offset; the state jumps at their boundaries"
        ));
    }
    Ok(bounds)
}

/// The REA settings of the run: `settings.rea`, tracking IK's coordinate tasks when it has
/// none (see [`ReaSettings::coordinate_tasks`]), and weighing the markers as IK did
/// (`weights`, per model marker) except where the REA settings override a marker; markers
/// without data get 0.
fn rea_settings_for(model: &Model, settings: &PipelineSettings, weights: &[f64]) -> ReaSettings {
    let mut rea_settings = settings.rea.clone();
    if rea_settings.coordinate_tasks.is_empty() {
        rea_settings.coordinate_tasks = settings.ik.coordinate_tasks.clone();
    }
    for (m, mk) in model.markers().iter().enumerate() {
        if weights[m] == 0.0 {
            rea_settings.marker_weights.insert(mk.name.clone(), 0.0);
        } else {
            rea_settings
                .marker_weights
                .entry(mk.name.clone())
                .or_insert(weights[m]);
        }
    }
    rea_settings
}

/// The filtered coordinates of the whole trial, on its uniform time base.
struct FilteredTrial<'a> {
    /// (n_frames) s.
    time: &'a [f64],
    /// Frames per second.
    rate: f64,
    /// (n_frames x nq) `q'`, `q̇'`, `q̈'`.
    q: &'a [f64],
    qd: &'a [f64],
    qdd: &'a [f64],
    /// Their quintic spline over the whole trial; `None` when the window is solved in
    /// segments (each gets its own, see [`solve_window`]).
    spline: Option<&'a MultiSpline>,
}

/// What REA tracks besides the coordinates, whole trial.
struct WindowInputs<'a> {
    /// The measured reactions on the kinematic time base.
    contacts: &'a [GroundReaction],
    /// (n_frames x n_markers x 3) matched markers, `None` when no marker is tracked
    /// (coordinates given without markers: REA tracks the coordinates).
    markers: Option<&'a [f64]>,
    n_markers: usize,
    /// Frames of lead-in and lead-out the simulation of a one-segment window runs over
    /// (`lead_seconds`).
    lead_frames: usize,
    /// The frames every reaction has data for (see [`reaction_span`]): the lead-in and
    /// lead-out may not leave them.
    reaction_span: (usize, usize),
}

impl WindowInputs<'_> {
    /// REA's inputs over frames `a..=b`.
    fn trial_inputs(&self, filtered: &FilteredTrial, nq: usize, a: usize, b: usize) -> TrialInputs {
        let w = a..b + 1;
        let nm = self.n_markers;
        TrialInputs {
            time: filtered.time[w.clone()].to_vec(),
            q: filtered.q[a * nq..(b + 1) * nq].to_vec(),
            qd: filtered.qd[a * nq..(b + 1) * nq].to_vec(),
            qdd: filtered.qdd[a * nq..(b + 1) * nq].to_vec(),
            contacts: self.contacts.iter().map(|c| c.frames(w.clone())).collect(),
            markers: match self.markers {
                Some(m) => m[a * nm * 3..(b + 1) * nm * 3].to_vec(),
                None => Vec::new(),
            },
        }
    }
}

/// Step 6: REA on each of the segments `bounds` in turn, appended into one result as each
/// is solved (long trials: only one segment's buffers exist beside the growing result,
/// reserved once). With one segment the simulation runs over the window plus its lead-in
/// and lead-out (where every reaction has data) and the result is cut back to the window;
/// in segments, each segment's measured motion is a spline of its own frames plus one
/// second on either side (the not-a-knot ends are that far from the segment, where their
/// influence has decayed below the filter's noise).
fn solve_window(
    model: &Model,
    filtered: &FilteredTrial,
    window: &WindowInputs,
    bounds: &[(usize, usize)],
    rea_settings: &ReaSettings,
    observer: &mut dyn Observer,
) -> Result<ReaResult> {
    let nq = model.nq();
    let nf = filtered.time.len();
    let n_segments = bounds.len();
    let frames = bounds.last().map_or(0, |l| l.1 + 1) - bounds.first().map_or(0, |f| f.0);
    let margin = filtered.rate.round() as usize;
    let (fa, fb) = window.reaction_span;
    let lead_frames = window.lead_frames;
    let mut rea: Option<ReaResult> = None;
    for (i, &(sa, sb)) in bounds.iter().enumerate() {
        if n_segments > 1 {
            observer.stage("REA segment", i + 1, n_segments);
        }
        let (sa, sb, keep) = if n_segments == 1 {
            let la = sa.saturating_sub(lead_frames).max(fa.min(sa));
            let lb = (sb + lead_frames).min(fb.max(sb));
            (la, lb, Some((sa - la)..(sb - la + 1)))
        } else {
            (sa, sb, None)
        };
        let inputs = window.trial_inputs(filtered, nq, sa, sb);
        let local;
        let spline = match filtered.spline {
            Some(s) => s,
            None => {
                let (pa, pb) = (sa.saturating_sub(margin), (sb + margin).min(nf - 1));
                local = MultiSpline::new(
                    SplineKind::QuinticNotAKnot,
                    &filtered.time[pa..=pb],
                    &filtered.q[pa * nq..(pb + 1) * nq],
                    nq,
                )?;
                &local
            }
        };
        let motion = SplineMotion {
            spline,
            time: &inputs.time,
        };
        let mut obs = |p: &Progress| observer.observe(p);
        let mut part = solve(model, &inputs, &motion, rea_settings, &mut obs)?;
        if let Some(k) = keep.filter(|k| k.len() < inputs.n_frames()) {
            let q = &inputs.q[k.start * nq..k.end * nq];
            part.restrict(model, k, q);
        }
        match rea.as_mut() {
            None => {
                let mut first = part;
                first.reserve_frames(frames);
                rea = Some(first);
            }
            Some(acc) => acc.append(part),
        }
    }
    rea.ok_or_else(|| Error::model("REA: no segment to solve"))
}

/// Filters one reaction as a wrench, samples it at `time`, and returns it as a contact
/// (force, point on the plate plane, free moment), on where Fy > threshold.
fn reaction_on_time_base(
    r: &GroundReaction,
    time: &[f64],
    settings: &PipelineSettings,
) -> Result<GroundReaction> {
    let n = r.time.len();
    if let Some((what, len)) = r.wrong_length(n) {
        return Err(Error::shape(
            format!("reaction '{}' {what}", r.name),
            n,
            len,
        ));
    }
    let what = format!("reaction '{}'", r.name);
    sample_rate(&r.time, &what)?;
    // The filter needs the true rate; the samples stay at their own times.
    let (_, rate) = uniform_time_base(&r.time, None, &what, &mut Vec::new())?;
    let (w, y0) = reaction_wrenches(r, settings.contact_threshold);
    let cutoff = settings.filter.reaction_cutoff_hz;
    let wf = if cutoff < 0.5 * rate {
        filter(settings, cutoff, rate, n)?.apply_channels(&w, 6)?
    } else {
        w
    };
    let mut c = wrenches_on_frames(r, &wf, y0, time, settings.contact_threshold);
    points_off_contact(&mut c);
    Ok(c)
}

/// The reaction's samples as wrenches about the origin, `(n x 6)`: F, N = p x F + M (a
/// sample without data, off or NaN, counts as zero load); and the plate plane's height,
/// the median point height of the samples above `threshold` (0 if never loaded).
fn reaction_wrenches(r: &GroundReaction, threshold: f64) -> (Vec<f64>, f64) {
    let n = r.time.len();
    let mut w = vec![0.0; n * 6];
    let mut plane = Vec::new();
    for k in 0..n {
        if !r.has_data(k) {
            continue;
        }
        let f = Vec3::from(r.force[k]);
        let p = Vec3::from(r.point[k]);
        let m = Vec3::from(r.moment[k]);
        let nn = p.cross(&f) + m;
        w[k * 6..k * 6 + 3].copy_from_slice(f.as_slice());
        w[k * 6 + 3..k * 6 + 6].copy_from_slice(nn.as_slice());
        if f.y > threshold {
            plane.push(p.y);
        }
    }
    plane.sort_by(f64::total_cmp);
    let y0 = plane.get(plane.len() / 2).copied().unwrap_or(0.0);
    (w, y0)
}

/// The (filtered) wrenches `wf` of reaction `r`, linearly interpolated at the frames
/// `time`, as a contact: on where the vertical force exceeds `threshold`, the force at the
/// point of the plane `y = y0` where the horizontal moment vanishes, plus the free moment
/// left; off (zero) outside the reaction's time span.
fn wrenches_on_frames(
    r: &GroundReaction,
    wf: &[f64],
    y0: f64,
    time: &[f64],
    threshold: f64,
) -> GroundReaction {
    let n = r.time.len();
    let nf = time.len();
    let mut c = GroundReaction {
        name: r.name.clone(),
        segment: r.segment,
        time: time.to_vec(),
        on: vec![false; nf],
        force: vec![[0.0; 3]; nf],
        point: vec![[0.0; 3]; nf],
        moment: vec![[0.0; 3]; nf],
    };
    let (t_lo, t_hi) = (r.time[0], r.time[n - 1]);
    let mut j = 0;
    for k in 0..nf {
        let t = time[k];
        if t < t_lo - 1e-9 || t > t_hi + 1e-9 {
            continue; // no reaction data at this time: off
        }
        while j + 2 < n && r.time[j + 1] <= t {
            j += 1;
        }
        let s = ((t - r.time[j]) / (r.time[j + 1] - r.time[j])).clamp(0.0, 1.0);
        let mut v = [0.0; 6];
        for i in 0..6 {
            v[i] = (1.0 - s) * wf[j * 6 + i] + s * wf[(j + 1) * 6 + i];
        }
        let (f, nn) = (Vec3::new(v[0], v[1], v[2]), Vec3::new(v[3], v[4], v[5]));
        if f.y > threshold {
            // Point on the plane y = y0 where the horizontal moment vanishes.
            let x = (nn.z + y0 * f.x) / f.y;
            let z = (y0 * f.z - nn.x) / f.y;
            let p = Vec3::new(x, y0, z);
            let m = nn - p.cross(&f);
            c.on[k] = true;
            c.force[k] = [f.x, f.y, f.z];
            c.point[k] = [p.x, p.y, p.z];
            c.moment[k] = [m.x, m.y, m.z];
        }
    }
    c
}

/// Points of frames off contact: the nearest on-frame point (used only for interpolation).
fn points_off_contact(c: &mut GroundReaction) {
    let nf = c.on.len();
    let on_idx: Vec<usize> = (0..nf).filter(|&k| c.on[k]).collect();
    if !on_idx.is_empty() {
        for k in 0..nf {
            if !c.on[k] {
                let near = on_idx
                    .iter()
                    .min_by_key(|&&i| i.abs_diff(k))
                    .copied()
                    .unwrap_or(k);
                c.point[k] = c.point[near];
            }
        }
    }
}

/// The first full gait cycle: from a strike (off → on) of one contact to its next strike.
fn gait_cycle(contacts: &[GroundReaction]) -> Option<(usize, usize)> {
    let mut best: Option<(usize, usize)> = None;
    for c in contacts {
        let strikes: Vec<usize> = (1..c.on.len())
            .filter(|&k| c.on[k] && !c.on[k - 1])
            .collect();
        if strikes.len() >= 2 {
            let cand = (strikes[0], strikes[1]);
            if best.is_none_or(|b| cand.0 < b.0) {
                best = Some(cand);
            }
        }
    }
    best
}
