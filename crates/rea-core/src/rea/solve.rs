//! The outer optimisation of REA (paper section 2.6–2.7, eq. 20) and the result.
//!
//! The search variables are, in scaled form (value − start) / scale: the initial
//! coordinates and speeds of the optimised coordinates (all in `full`, the root ones in
//! `pelvis`) and, when markers are tracked and `estimate_offset` is set, the 3-D
//! mocap/force-plate offset. Each evaluation runs one simulation and returns the residual
//! vector of the tracking cost; Levenberg–Marquardt evaluates its finite-difference
//! Jacobian in parallel (one simulation workspace per thread, taken from a pool), so results
//! do not depend on the thread count. A diverged simulation yields non-finite residuals,
//! which the optimisers treat as a very large cost.

use std::ops::ControlFlow;
use std::sync::Mutex;
use std::time::Instant;

use serde::Serialize;

use super::TrialInputs;
use super::cost::{CostSpec, sum_of_squares};
use super::motion::MeasuredMotion;
use super::settings::ReactionMode;
use super::settings::{OptimizeMode, ReaSettings};
use super::simulate::{ConstraintStats, PlateCalibration, SimOutput, SimWorkspace, Simulator};
use crate::contact::GroundReaction;
use crate::data::Data;
use crate::dynamics::{ExternalWrench, ground_wrench, rnea};
use crate::error::Result;
use crate::kinematics::{forward_kinematics, marker_positions, segment_pose};
use crate::model::{CoordinateKind, Model, SegmentId};
use crate::optimize::{
    self, InitialStep, LeastSquaresProblem, Observer, OptimizeSettings, Progress, Status,
};
use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, MatMut, Par};
use rayon::prelude::*;

use super::settings::JacobianKind;
use super::tangent::Tangent;
use crate::jacobian::marker_jacobian;
use crate::model::MarkerId;
use crate::spatial::{Force, Vec3};

/// What the outer optimisation did.
#[derive(Clone, Debug, Serialize)]
pub struct OptimizerReport {
    pub mode: OptimizeMode,
    pub status: Status,
    pub n_variables: usize,
    pub evaluations: usize,
    pub iterations: usize,
    /// Cost (eq. 20) at the measured initial state and after the search.
    pub initial_cost: f64,
    pub final_cost: f64,
    pub history: Vec<Progress>,
}

/// Wall-clock timings, s.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Timings {
    pub setup: f64,
    pub optimize: f64,
    pub finalize: f64,
    pub total: f64,
}

/// Everything REA produces for one trial. Per-frame arrays are row-major, frame first.
#[derive(Clone, Debug, Serialize)]
pub struct ReaResult {
    pub time: Vec<f64>,
    pub coordinate_names: Vec<String>,
    pub marker_names: Vec<String>,
    /// (n_frames x nq) REA coordinates, speeds and accelerations.
    pub q: Vec<f64>,
    pub qd: Vec<f64>,
    pub qdd: Vec<f64>,
    /// The adjusted reactions on `time`, acting on the segments named.
    pub contacts: Vec<GroundReaction<String>>,
    /// (n_frames x nq) generalized forces from inverse dynamics on the REA motion with the
    /// adjusted reactions: joint moments (Nm) and forces (N); ≈ 0 on root coordinates.
    pub moments: Vec<f64>,
    /// (n_frames x nq) the same from standard inverse dynamics on the measured inputs.
    pub moments_before: Vec<f64>,
    /// (n_frames) residual force (N, world axes) and moment (Nm, world axes, about the root
    /// segment's origin) of standard inverse dynamics on the measured inputs.
    pub residual_before: Vec<[f64; 6]>,
    /// (n_frames) the same on the REA motion with the adjusted reactions.
    pub residual_after: Vec<[f64; 6]>,
    /// (n_frames x n_markers) distance between model and measured (+offset) markers, m; NaN
    /// where missing. Empty without markers.
    pub marker_errors: Vec<f64>,
    /// The same for the measured coordinates (the input's tracking quality).
    pub marker_errors_before: Vec<f64>,
    /// (nq) RMS of q − q' per coordinate (rad or m).
    pub rms_change: Vec<f64>,
    /// (x, y, z) RMS change of the root segment's origin net of the offset,
    /// |p_REA − (p_measured + offset)| per world axis, m: how far REA moved the body
    /// beyond shifting it into the force-plate frame (the root translations in
    /// `rms_change` include that shift).
    pub root_change_net_of_offset: [f64; 3],
    /// Estimated (or fixed) offset added to the measured markers, m.
    pub offset: [f64; 3],
    /// Estimated force-plate calibration applied to the measured reactions (zero when not
    /// estimated); the adjusted reactions in `contacts` include it.
    pub plate_calibration: PlateCalibration,
    pub optimizer: OptimizerReport,
    /// Largest violation of the whole-body equations left by any frame step (N or Nm).
    pub max_violation: f64,
    /// Frames solved by the rank-revealing path.
    pub rank_revealing_frames: usize,
    /// Frame where the final simulation diverged, if it did.
    pub diverged_at: Option<usize>,
    /// How the reactions were treated.
    pub reactions: ReactionMode,
    /// (n_contacts) feasible-step statistics of the final simulation: frames in contact,
    /// frames each constraint was active, the free step's largest violation of each.
    pub constraint_stats: Vec<ConstraintStats>,
    /// Frames of the final simulation at which a solver ran / the dense solver fell back to
    /// Clarabel / both failed (free step kept).
    pub conic_frames: usize,
    pub conic_fallbacks: usize,
    pub conic_failures: usize,
    /// Largest violation of the prescribed accelerations, m/s² or rad/s².
    pub max_prescribed_violation: f64,
    /// The segments solved separately (one, unless a long window was cut, see
    /// [`ReaResult::concatenate`]).
    pub segments: Vec<SegmentInfo>,
    pub timings: Timings,
}

/// One separately solved segment of a result.
#[derive(Clone, Debug, Serialize)]
pub struct SegmentInfo {
    /// First and last frame (indices into the result's frames).
    pub frames: [usize; 2],
    /// Its estimated (or fixed) offset, m.
    pub offset: [f64; 3],
    /// Its estimated force-plate calibration (zero when not estimated).
    pub plate_calibration: PlateCalibration,
    pub status: Status,
    pub evaluations: usize,
}

impl ReaResult {
    /// The results of consecutive segments (solved separately, each with its own initial
    /// state and offset) as one result: per-frame arrays concatenated; `rms_change` and
    /// `root_change_net_of_offset` combined frame-weighted; `offset` the frame-weighted
    /// mean (each segment's in `segments`); the optimizer's evaluations and iterations
    /// summed, its costs summed, its status the first that is not `Converged`; worst cases
    /// (violations, divergence) kept; timings summed. The state jumps at the segment
    /// boundaries (each segment starts from its own optimised state).
    pub fn concatenate(parts: Vec<ReaResult>) -> ReaResult {
        let total: usize = parts.iter().map(|p| p.time.len()).sum();
        let mut it = parts.into_iter();
        let mut r = it.next().expect("at least one segment");
        r.reserve_frames(total);
        for p in it {
            r.append(p);
        }
        r
    }

    /// Reserves room for `total` frames in the per-frame arrays (so that appending
    /// segments does not reallocate).
    pub fn reserve_frames(&mut self, total: usize) {
        let extra = total.saturating_sub(self.time.len());
        for (v, width) in self.per_frame_arrays() {
            v.reserve_exact(extra * width);
        }
        for v in [&mut self.residual_before, &mut self.residual_after] {
            v.reserve_exact(extra);
        }
        for c in &mut self.contacts {
            c.reserve_exact(extra);
        }
    }

    /// Every per-frame array of numbers with its values per frame (`time` 1, the
    /// coordinates' and moments' `nq`, the marker errors' `n_markers`): what
    /// [`ReaResult::reserve_frames`], [`ReaResult::append`] and [`ReaResult::restrict`] treat
    /// alike (the residuals and the reactions, of other element types, apart).
    fn per_frame_arrays(&mut self) -> [(&mut Vec<f64>, usize); 8] {
        let nq = self.coordinate_names.len();
        let nm = self
            .marker_errors
            .len()
            .checked_div(self.time.len())
            .unwrap_or(0);
        [
            (&mut self.time, 1),
            (&mut self.q, nq),
            (&mut self.qd, nq),
            (&mut self.qdd, nq),
            (&mut self.moments, nq),
            (&mut self.moments_before, nq),
            (&mut self.marker_errors, nm),
            (&mut self.marker_errors_before, nm),
        ]
    }

    /// Appends the result of the next segment (see [`ReaResult::concatenate`]).
    pub fn append(&mut self, mut p: ReaResult) {
        let r = self;
        let n = r.time.len() as f64;
        let m = p.time.len() as f64;
        let k0 = r.time.len();
        let comb = |a: f64, b: f64| ((a * a * n + b * b * m) / (n + m)).sqrt();
        for (a, b) in r.rms_change.iter_mut().zip(&p.rms_change) {
            *a = comb(*a, *b);
        }
        for i in 0..3 {
            r.root_change_net_of_offset[i] = comb(
                r.root_change_net_of_offset[i],
                p.root_change_net_of_offset[i],
            );
            r.offset[i] = (r.offset[i] * n + p.offset[i] * m) / (n + m);
        }
        let (a, b) = (
            r.plate_calibration.as_array(),
            p.plate_calibration.as_array(),
        );
        r.plate_calibration =
            PlateCalibration::from_array(std::array::from_fn(|i| (a[i] * n + b[i] * m) / (n + m)));
        for ((v, _), (pv, _)) in r.per_frame_arrays().into_iter().zip(p.per_frame_arrays()) {
            v.append(pv);
        }
        for (c, pc) in r.contacts.iter_mut().zip(std::mem::take(&mut p.contacts)) {
            c.extend(pc);
        }
        r.residual_before.append(&mut p.residual_before);
        r.residual_after.append(&mut p.residual_after);
        let o = &mut r.optimizer;
        if o.status == Status::Converged {
            o.status = p.optimizer.status;
        }
        o.evaluations += p.optimizer.evaluations;
        o.iterations += p.optimizer.iterations;
        o.initial_cost += p.optimizer.initial_cost;
        o.final_cost += p.optimizer.final_cost;
        o.history.extend(p.optimizer.history);
        r.max_violation = r.max_violation.max(p.max_violation);
        r.rank_revealing_frames += p.rank_revealing_frames;
        if r.diverged_at.is_none() {
            r.diverged_at = p.diverged_at.map(|d| d + k0);
        }
        for (a, b) in r.constraint_stats.iter_mut().zip(&p.constraint_stats) {
            a.frames += b.frames;
            for i in 0..4 {
                a.active_frames[i] += b.active_frames[i];
                a.max_free_violation[i] = a.max_free_violation[i].max(b.max_free_violation[i]);
            }
        }
        r.conic_frames += p.conic_frames;
        r.conic_fallbacks += p.conic_fallbacks;
        r.conic_failures += p.conic_failures;
        r.max_prescribed_violation = r.max_prescribed_violation.max(p.max_prescribed_violation);
        r.segments.extend(p.segments.into_iter().map(|mut s| {
            s.frames = [s.frames[0] + k0, s.frames[1] + k0];
            s
        }));
        r.timings.setup += p.timings.setup;
        r.timings.optimize += p.timings.optimize;
        r.timings.finalize += p.timings.finalize;
        r.timings.total += p.timings.total;
    }
}

/// Variable layout of the search.
struct Layout {
    coords: Vec<usize>,
    /// Offset components searched (those with a bound > 0).
    offset_axes: Vec<usize>,
    /// Plate-calibration components searched (those with a bound > 0, with reactions).
    calibration_axes: Vec<usize>,
    /// Per world axis, the root coordinate that translates the model along it
    /// ([`crate::whole_body::root_world_translations`]): the offset moves the measured
    /// motion into the plates' frame along it (initial state and PD reference), so that
    /// the reactions act where the tracked body is. None: the offset enters the marker
    /// cost only (the paper's section 2.7).
    offset_coords: [Option<usize>; 3],
    scale: Vec<f64>,
    lower: Vec<f64>,
    upper: Vec<f64>,
}

impl Layout {
    fn new(model: &Model, settings: &ReaSettings, use_markers: bool, has_contacts: bool) -> Self {
        // Locked coordinates are constants, never variables of the search.
        let coords: Vec<usize> = match settings.optimize {
            OptimizeMode::Full => (0..model.nq()).collect(),
            OptimizeMode::Pelvis => model.root_coordinates(),
            OptimizeMode::None => Vec::new(),
        }
        .into_iter()
        .filter(|&c| !model.coordinates()[c].locked)
        .collect();
        let offset_axes: Vec<usize> =
            if use_markers && settings.estimate_offset && settings.optimize != OptimizeMode::None {
                (0..3).filter(|&k| settings.offset_bound[k] > 0.0).collect()
            } else {
                Vec::new()
            };
        let mut scale = Vec::new();
        let kind_scale = |c: usize, s: &[f64; 2]| match model.coordinates()[c].kind {
            CoordinateKind::Rotational => s[0],
            CoordinateKind::Translational => s[1],
        };
        for &c in &coords {
            scale.push(kind_scale(c, &settings.q_scale));
        }
        for &c in &coords {
            scale.push(kind_scale(c, &settings.qd_scale));
        }
        let n_state = scale.len();
        scale.extend(offset_axes.iter().map(|_| settings.offset_scale));
        let calibration_axes: Vec<usize> =
            if has_contacts && settings.optimize != OptimizeMode::None {
                (0..4)
                    .filter(|&k| settings.calibration_bound[k] > 0.0)
                    .collect()
            } else {
                Vec::new()
            };
        scale.extend(
            calibration_axes
                .iter()
                .map(|&k| settings.calibration_scale[k]),
        );
        // Bounds in scaled units: the state within ±50 scales of the measured start
        // (50 deg / 25 cm; 500 deg/s / 2.5 m/s with the default scales), the offset within
        // its bound around the initial offset.
        let mut lower = vec![-50.0; n_state];
        let mut upper = vec![50.0; n_state];
        for &k in &offset_axes {
            let b = settings.offset_bound[k] / settings.offset_scale;
            let o0 = settings.offset[k] / settings.offset_scale;
            lower.push(-b - o0);
            upper.push(b - o0);
        }
        for &k in &calibration_axes {
            let b = settings.calibration_bound[k] / settings.calibration_scale[k];
            lower.push(-b);
            upper.push(b);
        }
        Self {
            coords,
            offset_axes,
            calibration_axes,
            offset_coords: crate::whole_body::root_world_translations(model),
            scale,
            lower,
            upper,
        }
    }

    fn n(&self) -> usize {
        self.scale.len()
    }

    /// Unscaled initial state and offset for search point `x`.
    #[allow(clippy::too_many_arguments)] // three outputs and the three values they start from
    fn state(
        &self,
        x: &[f64],
        q0: &mut [f64],
        qd0: &mut [f64],
        offset: &mut [f64; 3],
        base_q: &[f64],
        base_qd: &[f64],
        base_offset: &[f64; 3],
    ) {
        q0.copy_from_slice(base_q);
        qd0.copy_from_slice(base_qd);
        *offset = *base_offset;
        let nc = self.coords.len();
        for (j, &c) in self.coords.iter().enumerate() {
            q0[c] += x[j] * self.scale[j];
            qd0[c] += x[nc + j] * self.scale[nc + j];
        }
        for (j, &k) in self.offset_axes.iter().enumerate() {
            offset[k] += x[2 * nc + j] * self.scale[2 * nc + j];
        }
        for (k, c) in self.offset_coords.iter().enumerate() {
            if let Some(c) = *c {
                q0[c] += offset[k];
            }
        }
    }

    /// The PD reference shift of offset `offset` (see `offset_coords`) into `shift` (nq).
    fn reference_shift(&self, offset: &[f64; 3], shift: &mut [f64]) {
        for (k, c) in self.offset_coords.iter().enumerate() {
            if let Some(c) = *c {
                shift[c] = offset[k];
            }
        }
    }

    /// The plate calibration at search point `x`.
    fn calibration(&self, x: &[f64]) -> PlateCalibration {
        let i0 = 2 * self.coords.len() + self.offset_axes.len();
        let mut c = [0.0; 4];
        for (j, &k) in self.calibration_axes.iter().enumerate() {
            c[k] = x[i0 + j] * self.scale[i0 + j];
        }
        PlateCalibration::from_array(c)
    }
}

/// One evaluation's buffers (kept in a pool, one in use per thread).
struct Slot {
    ws: SimWorkspace,
    out: SimOutput,
    q0: Vec<f64>,
    qd0: Vec<f64>,
    markers: Vec<Vec3>,
    data: Data,
}

impl Slot {
    /// Buffers for simulations of `inputs` by `sim`.
    fn new(sim: &Simulator<'_>, model: &Model, inputs: &TrialInputs) -> Self {
        let nq = model.nq();
        Slot {
            ws: sim.workspace(),
            out: SimOutput::new(inputs.n_frames(), nq, inputs.contacts.len()),
            q0: vec![0.0; nq],
            qd0: vec![0.0; nq],
            markers: vec![Vec3::zeros(); model.n_markers()],
            data: Data::new(model),
        }
    }

    /// Sets the initial state (`q0`, `qd0`) and the plate calibration of search point `x`
    /// relative to `base`; returns the marker offset of `x`.
    fn start(&mut self, layout: &Layout, base: &Base, x: &[f64]) -> [f64; 3] {
        let mut offset = [0.0; 3];
        layout.state(
            x,
            &mut self.q0,
            &mut self.qd0,
            &mut offset,
            &base.q,
            &base.qd,
            &base.offset,
        );
        self.ws.calibration = layout.calibration(x);
        layout.reference_shift(&offset, &mut self.ws.reference_shift);
        offset
    }
}

/// Runs REA on a trial: outer optimisation (per `settings.optimize`), final simulation,
/// inverse dynamics before/after and the evidence. `observer` sees the optimiser's
/// progress and may cancel (the best point so far is then used).
///
/// Checked: on consistent input it returns the truth (tests/rust/rea_solve.rs); residuals
/// after are verified by RNEA, an algorithm independent of the frame step, and in pytest by
/// Pinocchio.
pub fn solve(
    model: &Model,
    inputs: &TrialInputs,
    motion: &dyn MeasuredMotion,
    settings: &ReaSettings,
    observer: &mut dyn Observer,
) -> Result<ReaResult> {
    let t_start = Instant::now();
    let sim = Simulator::new(model, inputs, motion, settings)?;
    let (layout, base, prior) = search_variables(model, inputs, settings)?;
    let search = SearchSetup {
        model,
        inputs,
        motion,
        settings,
        layout: &layout,
        base: &base,
        prior: &prior,
    };
    let setup = t_start.elapsed().as_secs_f64();

    // Outer optimisation: horizon continuation over growing heads of the window, then the
    // whole window (see ReaSettings::continuation_seconds).
    let t_opt = Instant::now();
    let (x_best, report) = search.optimize(observer)?;
    let optimize_time = t_opt.elapsed().as_secs_f64();

    // Final simulation and evidence.
    let t_fin = Instant::now();
    let fin = FinalSimulation::run(&sim, model, inputs, &layout, &base, &x_best);
    let evidence = Evidence::of(model, inputs, &fin);
    let finalize = t_fin.elapsed().as_secs_f64();
    let timings = Timings {
        setup,
        optimize: optimize_time,
        finalize,
        total: t_start.elapsed().as_secs_f64(),
    };
    Ok(result_of(
        model, inputs, settings, fin, evidence, report, timings,
    ))
}

/// The simulation from the optimum: its output, marker offset and plate calibration.
struct FinalSimulation {
    out: SimOutput,
    offset: [f64; 3],
    calibration: PlateCalibration,
}

impl FinalSimulation {
    /// Simulates from search point `x_best` (relative to `base`, laid out by `layout`).
    fn run(
        sim: &Simulator<'_>,
        model: &Model,
        inputs: &TrialInputs,
        layout: &Layout,
        base: &Base,
        x_best: &[f64],
    ) -> Self {
        let mut slot = Slot::new(sim, model, inputs);
        let offset = slot.start(layout, base, x_best);
        let calibration = slot.ws.calibration;
        sim.simulate(&mut slot.ws, &slot.q0, &slot.qd0, &mut slot.out);
        Self {
            out: slot.out,
            offset,
            calibration,
        }
    }
}

/// What [`solve`] reports beside the final simulation: inverse dynamics before and after,
/// marker distances (REA's with the offset, the measured motion's without), the kinematic
/// change and the adjusted reactions.
struct Evidence {
    id: InverseDynamics,
    marker_errors: Vec<f64>,
    marker_errors_before: Vec<f64>,
    rms_change: Vec<f64>,
    root_change_net_of_offset: [f64; 3],
    contacts: Vec<GroundReaction<String>>,
}

impl Evidence {
    /// The evidence of the final simulation `fin` of `inputs`.
    fn of(model: &Model, inputs: &TrialInputs, fin: &FinalSimulation) -> Self {
        let (out, offset) = (&fin.out, &fin.offset);
        let mut data = Data::new(model);
        let id = InverseDynamics::before_and_after(model, &mut data, inputs, out);
        let (marker_errors, marker_errors_before) =
            if inputs.markers.is_empty() || model.n_markers() == 0 {
                (Vec::new(), Vec::new())
            } else {
                (
                    marker_distances(model, &mut data, inputs, &out.q, offset),
                    marker_distances(model, &mut data, inputs, &inputs.q, &[0.0; 3]),
                )
            };
        let (rms_change, root_change_net_of_offset) =
            kinematic_change(model, &mut data, &inputs.q, &out.q, offset);
        let contacts = adjusted_reactions(model, inputs, out);
        Self {
            id,
            marker_errors,
            marker_errors_before,
            rms_change,
            root_change_net_of_offset,
            contacts,
        }
    }
}

/// The [`ReaResult`] of one solved trial (one segment) from its parts.
fn result_of(
    model: &Model,
    inputs: &TrialInputs,
    settings: &ReaSettings,
    fin: FinalSimulation,
    evidence: Evidence,
    report: OptimizerReport,
    timings: Timings,
) -> ReaResult {
    let FinalSimulation {
        out,
        offset,
        calibration,
    } = fin;
    let segment = SegmentInfo {
        frames: [0, inputs.n_frames().saturating_sub(1)],
        offset,
        plate_calibration: calibration,
        status: report.status,
        evaluations: report.evaluations,
    };
    ReaResult {
        time: inputs.time.clone(),
        coordinate_names: model.coordinates().iter().map(|c| c.name.clone()).collect(),
        marker_names: model.markers().iter().map(|m| m.name.clone()).collect(),
        q: out.q,
        qd: out.qd,
        qdd: out.qdd,
        contacts: evidence.contacts,
        moments: evidence.id.moments,
        moments_before: evidence.id.moments_before,
        residual_before: evidence.id.residual_before,
        residual_after: evidence.id.residual_after,
        marker_errors: evidence.marker_errors,
        marker_errors_before: evidence.marker_errors_before,
        rms_change: evidence.rms_change,
        root_change_net_of_offset: evidence.root_change_net_of_offset,
        offset,
        plate_calibration: calibration,
        optimizer: report,
        max_violation: out.max_violation,
        rank_revealing_frames: out.rank_revealing_frames,
        diverged_at: out.diverged_at,
        reactions: settings.reactions,
        constraint_stats: out.constraint_stats,
        conic_frames: out.conic_frames,
        conic_fallbacks: out.conic_fallbacks,
        conic_failures: out.conic_failures,
        max_prescribed_violation: out.max_prescribed_violation,
        segments: vec![segment],
        timings,
    }
}

/// The initial-state prior as (search variable, factor), see [`prior_terms`].
type Prior = Vec<(usize, f64)>;

/// The search variables of a trial: their layout, the measured start they are relative to
/// and the initial-state prior.
fn search_variables(
    model: &Model,
    inputs: &TrialInputs,
    settings: &ReaSettings,
) -> Result<(Layout, Base, Prior)> {
    let spec = CostSpec::new(model, inputs, settings)?;
    let layout = Layout::new(
        model,
        settings,
        spec.use_markers,
        !inputs.contacts.is_empty(),
    );
    let base = Base::measured(model, inputs, settings);
    let prior = prior_terms(model, settings, &layout, &spec);
    Ok((layout, base, prior))
}

/// What every search problem of one [`solve`] shares: the trial, the search variables'
/// layout, the measured start and the prior.
#[derive(Clone, Copy)]
struct SearchSetup<'a> {
    model: &'a Model,
    inputs: &'a TrialInputs,
    motion: &'a dyn MeasuredMotion,
    settings: &'a ReaSettings,
    layout: &'a Layout,
    base: &'a Base,
    prior: &'a [(usize, f64)],
}

impl SearchSetup<'_> {
    /// The search problem on `inputs` (the whole trial or a head of it).
    fn problem<'s>(&'s self, inputs: &'s TrialInputs) -> Result<Problem<'s>> {
        Problem::new(self, inputs)
    }

    /// The cost (eq. 20, sanitised: a diverged simulation is a very large cost) of the whole
    /// window at search point `x`.
    fn cost(&self, x: &[f64]) -> Result<f64> {
        let problem = self.problem(self.inputs)?;
        let mut r = vec![0.0; problem.n_res];
        problem.evaluate(x, &mut r);
        Ok(optimize::sanitize_cost(sum_of_squares(&r)))
    }

    /// The outer optimisation from the measured start (all zeros): the best search point and
    /// the report. Never worse than the start.
    fn optimize(&self, observer: &mut dyn Observer) -> Result<(Vec<f64>, OptimizerReport)> {
        let x0 = vec![0.0; self.layout.n()];
        let initial_cost = self.cost(&x0)?;
        if self.layout.n() == 0 {
            let report = OptimizerReport {
                mode: self.settings.optimize,
                status: Status::Converged,
                n_variables: 0,
                evaluations: 1,
                iterations: 0,
                initial_cost,
                final_cost: initial_cost,
                history: vec![],
            };
            return Ok((x0, report));
        }
        let (x, report) = self.continuation(&x0, initial_cost, observer)?;
        self.never_worse(x, x0, report)
    }

    /// Minimises over growing heads of the window, then the whole window, each stage starting
    /// from the last one's solution (see [`ReaSettings::continuation_seconds`]); counts and
    /// history are those of all stages together, the final cost that of the last stage run.
    fn continuation(
        &self,
        x0: &[f64],
        initial_cost: f64,
        observer: &mut dyn Observer,
    ) -> Result<(Vec<f64>, OptimizerReport)> {
        let inputs = self.inputs;
        let nf = inputs.n_frames();
        let mut x = x0.to_vec();
        let mut evaluations = 1;
        let mut iterations = 0;
        let mut history = Vec::new();
        let mut last = None;
        for n in horizons(&inputs.time, self.settings.continuation_seconds) {
            let head;
            let stage_inputs = if n == nf {
                inputs
            } else {
                head = inputs.head(n);
                &head
            };
            let problem = self.problem(stage_inputs)?;
            let opt = self.stage_settings(evaluations);
            let mut ls = Search(&problem);
            let mut obs = |p: &Progress| {
                let mut p = *p;
                p.evaluations += evaluations;
                observer.observe(&p)
            };
            let res = optimize::minimize_least_squares_problem(&mut ls, &x, &opt, &mut obs)?;
            evaluations += res.evaluations;
            iterations += res.iterations;
            history.extend(res.history.iter().cloned().map(|mut p| {
                p.evaluations += evaluations - res.evaluations;
                p
            }));
            x = res.x.clone();
            let stop = matches!(res.status, Status::Cancelled);
            last = Some(res);
            if stop {
                break;
            }
        }
        let res = last.expect("at least one stage");
        let report = OptimizerReport {
            mode: self.settings.optimize,
            status: res.status,
            n_variables: self.layout.n(),
            evaluations,
            iterations,
            initial_cost,
            final_cost: res.cost,
            history,
        };
        Ok((x, report))
    }

    /// The optimiser's settings for a continuation stage after `evaluations` evaluations.
    fn stage_settings(&self, evaluations: usize) -> OptimizeSettings {
        let settings = self.settings;
        OptimizeSettings {
            method: settings.method,
            max_evaluations: settings.max_evaluations.saturating_sub(evaluations).max(1),
            f_tol: settings.f_tol,
            x_tol: settings.x_tol,
            initial_step: InitialStep::Uniform(1.0),
            bounds: Some((self.layout.lower.clone(), self.layout.upper.clone())),
            // A light start and a fast release of the damping: each stage starts near
            // its optimum (the measured state, then the last stage's solution) and the
            // Jacobian is exact, so the gain ratio is close to 1 and Nielsen's default
            // (1e-3, shrinking at most 3x per step) held the search at damped steps for
            // many iterations. Measured (benches/BENCHMARKS.md, "Fewer iterations"):
            // demo trial, 2 s window, `full`, 23 -> 12 iterations; subject01 0.4-1.6 s
            // 14 -> 10; the same optima (final costs equal to 1e-12 relative). Since
            // session 12 the damping is relative to diag(JᵀJ), so 1e-6 is 1e-6 on every
            // horizon (before, it grew with JᵀJ: 4e-3 on a 3 s stage).
            lm_initial_damping: 1e-6,
            lm_damping_decrease: 0.1,
            ..OptimizeSettings::default()
        }
    }

    /// The search's result `x` with its whole-window cost, or the start `x0` if that is not
    /// better (a cancelled continuation may end on a head).
    fn never_worse(
        &self,
        x: Vec<f64>,
        x0: Vec<f64>,
        report: OptimizerReport,
    ) -> Result<(Vec<f64>, OptimizerReport)> {
        let initial_cost = report.initial_cost;
        if report.final_cost <= initial_cost && x.len() == self.layout.n() {
            let final_cost = self.cost(&x)?;
            if final_cost <= initial_cost {
                return Ok((
                    x,
                    OptimizerReport {
                        final_cost,
                        ..report
                    },
                ));
            }
        }
        Ok((
            x0,
            OptimizerReport {
                final_cost: initial_cost,
                ..report
            },
        ))
    }
}

/// Generalized forces and residuals (see [`ReaResult`]) of standard inverse dynamics on the
/// measured inputs and of the REA motion with the adjusted reactions.
struct InverseDynamics {
    moments: Vec<f64>,
    moments_before: Vec<f64>,
    residual_before: Vec<[f64; 6]>,
    residual_after: Vec<[f64; 6]>,
}

impl InverseDynamics {
    /// Both, frame by frame: the measured reactions of `inputs` on its motion, the adjusted
    /// reactions of the final simulation `out` on its motion.
    fn before_and_after(
        model: &Model,
        data: &mut Data,
        inputs: &TrialInputs,
        out: &SimOutput,
    ) -> Self {
        let nq = model.nq();
        let nf = inputs.n_frames();
        let nc = inputs.contacts.len();
        let root_seg = root_segment(model);
        let mut id = Self {
            moments: vec![0.0; nf * nq],
            moments_before: vec![0.0; nf * nq],
            residual_before: vec![[0.0; 6]; nf],
            residual_after: vec![[0.0; 6]; nf],
        };
        let mut wrenches: Vec<ExternalWrench> = Vec::with_capacity(nc);
        for k in 0..nf {
            let rows = k * nq..(k + 1) * nq;
            // Standard inverse dynamics on the measured inputs.
            let measured = inputs
                .contacts
                .iter()
                .filter(|ct| ct.on[k])
                .map(|ct| wrench(ct.segment, ct.point[k], ct.force[k], ct.moment[k]));
            id.residual_before[k] = frame_moments(
                model,
                data,
                (&mut wrenches, measured),
                [&inputs.q, &inputs.qd, &inputs.qdd].map(|v| &v[rows.clone()]),
                root_seg,
                &mut id.moments_before[rows.clone()],
            );
            // REA motion with the adjusted reactions.
            let adjusted = (0..nc)
                .map(|c| (k * nc + c, inputs.contacts[c].segment))
                .filter(|&(i, _)| out.active[i])
                .map(|(i, seg)| wrench(seg, out.point[i], out.force[i], out.moment[i]));
            id.residual_after[k] = frame_moments(
                model,
                data,
                (&mut wrenches, adjusted),
                [&out.q, &out.qd, &out.qdd].map(|v| &v[rows.clone()]),
                root_seg,
                &mut id.moments[rows],
            );
        }
        id
    }
}

/// The adjusted reactions of the final simulation `out`, one time series per contact.
fn adjusted_reactions(
    model: &Model,
    inputs: &TrialInputs,
    out: &SimOutput,
) -> Vec<GroundReaction<String>> {
    let nf = inputs.n_frames();
    let nc = inputs.contacts.len();
    inputs
        .contacts
        .iter()
        .enumerate()
        .map(|(c, ct)| GroundReaction {
            name: ct.name.clone(),
            segment: model.segments()[ct.segment.0].name.clone(),
            time: inputs.time.clone(),
            on: (0..nf).map(|k| out.active[k * nc + c]).collect(),
            force: (0..nf).map(|k| out.force[k * nc + c]).collect(),
            moment: (0..nf).map(|k| out.moment[k * nc + c]).collect(),
            point: (0..nf).map(|k| out.point[k * nc + c]).collect(),
        })
        .collect()
}

/// The measured start the search variables are relative to.
struct Base {
    q: Vec<f64>,
    qd: Vec<f64>,
    offset: [f64; 3],
}

impl Base {
    /// The first frame's measured coordinates and speeds and the settings' offset.
    fn measured(model: &Model, inputs: &TrialInputs, settings: &ReaSettings) -> Self {
        let nq = model.nq();
        Self {
            q: inputs.q[..nq].to_vec(),
            qd: inputs.qd[..nq].to_vec(),
            offset: settings.offset,
        }
    }
}

/// One search problem: the simulations and the cost of (a head of) the window, plus the
/// initial-state prior, evaluated in parallel from a pool of workspaces.
struct Problem<'a> {
    model: &'a Model,
    inputs: &'a TrialInputs,
    sim: Simulator<'a>,
    spec: CostSpec,
    layout: &'a Layout,
    base: &'a Base,
    prior: &'a [(usize, f64)],
    n_spec: usize,
    n_res: usize,
    pool: Mutex<Vec<Slot>>,
    /// Sensitivity buffers for tangent Jacobians (`None`: finite differences only).
    tangent: Option<Mutex<Option<Tangent>>>,
}

impl<'a> Problem<'a> {
    /// The problem of `search` on `inputs` (the whole trial or a head of it).
    fn new(search: &SearchSetup<'a>, inputs: &'a TrialInputs) -> Result<Self> {
        let SearchSetup {
            model,
            motion,
            settings,
            layout,
            base,
            prior,
            ..
        } = *search;
        let sim = Simulator::new(model, inputs, motion, settings)?;
        let spec = CostSpec::new(model, inputs, settings)?;
        let n_spec = spec.n_residuals(model);
        let n_res = (n_spec + prior.len()).max(1);
        Ok(Self {
            model,
            inputs,
            spec,
            layout,
            base,
            prior,
            n_spec,
            n_res,
            pool: Mutex::new(Vec::new()),
            tangent: (settings.jacobian == JacobianKind::Tangent
                && settings.method == optimize::Method::LevenbergMarquardt
                && layout.n() > 0)
                .then(|| Mutex::new(None)),
            sim,
        })
    }

    /// The Jacobian of [`Problem::evaluate`] at `x` (column-major n_res x n) from the
    /// tangent-linear sensitivities of one simulation ([`super::tangent`]). False when they
    /// are not available (not selected, unsupported settings, a rank-revealing frame, a
    /// diverged simulation): the caller then takes finite differences.
    fn jacobian(&self, x: &[f64], jac: &mut [f64]) -> bool {
        let Some(cell) = &self.tangent else {
            return false;
        };
        if !self.sim.tangent_supported() {
            return false;
        }
        let Ok(mut guard) = cell.lock() else {
            return false;
        };
        let layout = self.layout;
        let np = layout.n();
        let tangent = guard.get_or_insert_with(|| {
            let mut t = Tangent::new(self.model, np);
            let nc = layout.coords.len();
            for (j, &c) in layout.coords.iter().enumerate() {
                t.init_q.push((c, j, layout.scale[j]));
                t.init_qd.push((c, nc + j, layout.scale[nc + j]));
            }
            // An offset moves the initial root translation and the PD reference with it.
            for (j, &k) in layout.offset_axes.iter().enumerate() {
                if let Some(c) = layout.offset_coords[k] {
                    let col = 2 * nc + j;
                    t.init_q.push((c, col, layout.scale[col]));
                    t.reference.push((c, col, layout.scale[col]));
                }
            }
            let i0 = 2 * nc + layout.offset_axes.len();
            for (j, &k) in layout.calibration_axes.iter().enumerate() {
                t.calibration[k] = Some((i0 + j, layout.scale[i0 + j]));
            }
            t
        });
        let mut slot = self.take_slot();
        slot.start(layout, self.base, x);
        self.sim.simulate_with(
            &mut slot.ws,
            &slot.q0,
            &slot.qd0,
            &mut slot.out,
            Some(&mut *tangent),
        );
        let ok = tangent.valid && slot.out.diverged_at.is_none();
        if ok {
            self.cost_jacobian(&mut slot, tangent, jac);
        }
        self.return_slot(slot);
        ok
    }

    /// The cost's Jacobian from the simulated ∂q/∂p (chain rule through the coordinate,
    /// marker and task residuals of [`CostSpec::residuals`], the offset and the prior).
    fn cost_jacobian(&self, slot: &mut Slot, tangent: &Tangent, jac: &mut [f64]) {
        let model = self.model;
        let spec = &self.spec;
        let (nq, nm) = (model.nq(), model.n_markers());
        let np = self.layout.n();
        let m = self.n_res;
        let nf = spec.time_weights.len();
        jac.fill(0.0);
        let mut jv = MatMut::from_column_major_slice_with_stride_mut(jac, m, np, m);
        let mut row = 0;
        if spec.use_coordinates {
            for k in 0..nf {
                let sk = tangent.frame(k);
                let sw = spec.time_weights[k].sqrt();
                for i in 0..nq {
                    let w = sw * spec.coordinate_weights[i].sqrt();
                    for j in 0..np {
                        jv[(row, j)] = w * sk[(i, j)];
                    }
                    row += 1;
                }
            }
        }
        if spec.use_markers {
            let nc = self.layout.coords.len();
            let mut jm = Mat::<f64>::zeros(3 * nm, nq);
            for k in 0..nf {
                let sk = tangent.frame(k);
                forward_kinematics(model, &mut slot.data, &slot.out.q[k * nq..(k + 1) * nq]);
                let sw = spec.time_weights[k].sqrt();
                for mk in 0..nm {
                    let base = (k * nm + mk) * 3;
                    let w = sw * spec.marker_weights[mk].sqrt();
                    marker_jacobian(
                        model,
                        &slot.data,
                        MarkerId(mk),
                        jm.as_mut().subrows_mut(3 * mk, 3),
                    );
                    for c in 0..3 {
                        let meas = self.inputs.markers[base + c];
                        let wc = if meas.is_nan() { 0.0 } else { w };
                        for i in 0..nq {
                            jm[(3 * mk + c, i)] *= wc;
                        }
                        for (a, &axis) in self.layout.offset_axes.iter().enumerate() {
                            if axis == c {
                                let col = 2 * nc + a;
                                jv[(row + 3 * mk + c, col)] = -wc * self.layout.scale[col];
                            }
                        }
                    }
                }
                matmul(
                    jv.as_mut().subrows_mut(row, 3 * nm),
                    Accum::Add,
                    jm.as_ref(),
                    sk,
                    1.0,
                    Par::Seq,
                );
                row += 3 * nm;
                for &(i, w, _) in &spec.tasks {
                    let w = sw * w.sqrt();
                    for j in 0..np {
                        jv[(row, j)] = w * sk[(i, j)];
                    }
                    row += 1;
                }
            }
        }
        for (i, &(j, f)) in self.prior.iter().enumerate() {
            jv[(self.n_spec + i, j)] = f;
        }
    }

    /// A slot from the pool (a new one if it is empty).
    fn take_slot(&self) -> Slot {
        self.pool
            .lock()
            .map(|mut p| p.pop())
            .ok()
            .flatten()
            .unwrap_or_else(|| Slot::new(&self.sim, self.model, self.inputs))
    }

    /// Puts `slot` back into the pool.
    fn return_slot(&self, slot: Slot) {
        if let Ok(mut p) = self.pool.lock() {
            p.push(slot);
        }
    }

    /// The residual vector at search point `x`: NaN everywhere if the simulation diverged.
    fn evaluate(&self, x: &[f64], r: &mut [f64]) {
        let mut slot = self.take_slot();
        let offset = slot.start(self.layout, self.base, x);
        self.sim
            .simulate(&mut slot.ws, &slot.q0, &slot.qd0, &mut slot.out);
        if slot.out.diverged_at.is_some() {
            r.iter_mut().for_each(|v| *v = f64::NAN);
        } else {
            r.iter_mut().for_each(|v| *v = 0.0);
            if self.n_spec > 0 {
                self.spec.residuals(
                    self.model,
                    &mut slot.data,
                    self.inputs,
                    &slot.out.q,
                    &offset,
                    &mut slot.markers,
                    &mut r[..self.n_spec],
                );
            }
            for (i, &(j, f)) in self.prior.iter().enumerate() {
                r[self.n_spec + i] = f * x[j];
            }
        }
        self.return_slot(slot);
    }
}

/// The outer search's problem at one point, for verification and benchmarks
/// (`tests/rust/sensitivities.rs`): the residual vector (coordinates, markers, tasks, prior,
/// as [`solve`]'s Levenberg–Marquardt sees it) and its Jacobian from the tangent-linear
/// sensitivities.
#[derive(Clone, Debug)]
pub struct SearchPoint {
    /// Number of search variables (scaled: (value − measured start) / scale).
    pub n_variables: usize,
    /// Residuals at the point.
    pub residuals: Vec<f64>,
    /// Column-major n_residuals x n_variables Jacobian from the sensitivities; `None` where
    /// they are not available (see [`super::settings::JacobianKind::Tangent`]).
    pub jacobian: Option<Vec<f64>>,
}

/// Evaluates the outer search of [`solve`] (over the whole window, no continuation) at the
/// scaled search point `x` (`None`: the measured start, all zeros): residuals and, with
/// `jacobian`, the tangent Jacobian. Errors as [`solve`]; a wrong length of `x` is
/// [`crate::Error::ShapeMismatch`].
pub fn search_point(
    model: &Model,
    inputs: &TrialInputs,
    motion: &dyn MeasuredMotion,
    settings: &ReaSettings,
    x: Option<&[f64]>,
    jacobian: bool,
) -> Result<SearchPoint> {
    let (layout, base, prior) = search_variables(model, inputs, settings)?;
    let n = layout.n();
    let x = match x {
        Some(x) if x.len() != n => {
            return Err(crate::Error::shape(
                "search point x",
                n.to_string(),
                x.len(),
            ));
        }
        Some(x) => x.to_vec(),
        None => vec![0.0; n],
    };
    let mut tangent_settings = settings.clone();
    tangent_settings.jacobian = JacobianKind::Tangent;
    tangent_settings.method = optimize::Method::LevenbergMarquardt;
    let search = SearchSetup {
        model,
        inputs,
        motion,
        settings: &tangent_settings,
        layout: &layout,
        base: &base,
        prior: &prior,
    };
    let problem = Problem::new(&search, inputs)?;
    let mut residuals = vec![0.0; problem.n_res];
    problem.evaluate(&x, &mut residuals);
    let jacobian = jacobian.then(|| {
        let mut j = vec![0.0; problem.n_res * n];
        problem.jacobian(&x, &mut j).then_some(j)
    });
    Ok(SearchPoint {
        n_variables: n,
        residuals,
        jacobian: jacobian.flatten(),
    })
}

/// A [`Problem`] as the optimiser sees it: residuals (batches in parallel, as
/// [`optimize::ParallelLeastSquares`]) and, when available, the tangent Jacobian.
struct Search<'p, 'a>(&'p Problem<'a>);

impl LeastSquaresProblem for Search<'_, '_> {
    fn n_residuals(&self) -> usize {
        self.0.n_res
    }
    fn residuals(&mut self, x: &[f64], out: &mut [f64]) {
        self.0.evaluate(x, out)
    }
    fn residuals_batch(&mut self, xs: &[Vec<f64>], out: &mut [Vec<f64>]) {
        let p = self.0;
        out.par_iter_mut()
            .zip(xs.par_iter())
            .for_each(|(o, x)| p.evaluate(x, o));
    }
    fn jacobian(&mut self, x: &[f64], jac: &mut [f64]) -> bool {
        self.0.jacobian(x, jac)
    }
}

/// The initial-state prior as (search variable, factor): residual = factor x_j, i.e.
/// sqrt(λ) (value − measured) / SD with λ = the cost rate of every tracked marker (or
/// coordinate) one reference unit off, times `prior_weight` (see
/// [`ReaSettings::initial_state_sd`] and [`ReaSettings::prior_weight`]).
fn prior_terms(
    model: &Model,
    settings: &ReaSettings,
    layout: &Layout,
    spec: &CostSpec,
) -> Vec<(usize, f64)> {
    if settings.prior_weight == 0.0 {
        return Vec::new();
    }
    let mut rate = 0.0;
    if spec.use_markers {
        rate += spec.marker_weights.iter().sum::<f64>() * 0.01 * 0.01;
    }
    if spec.use_coordinates {
        for (c, w) in spec.coordinate_weights.iter().enumerate() {
            let unit = match model.coordinates()[c].kind {
                CoordinateKind::Rotational => 1f64.to_radians(),
                CoordinateKind::Translational => 0.01,
            };
            rate += w * unit * unit;
        }
    }
    let lambda = rate * settings.prior_weight;
    if !(lambda > 0.0) {
        return Vec::new();
    }
    let roots = model.root_coordinates();
    let sd = &settings.initial_state_sd;
    let nc = layout.coords.len();
    let mut terms = Vec::new();
    for (j, &c) in layout.coords.iter().enumerate() {
        let rotational = model.coordinates()[c].kind == CoordinateKind::Rotational;
        if rotational || !roots.contains(&c) {
            let s = if rotational { sd[0] } else { sd[1] };
            terms.push((j, lambda.sqrt() * layout.scale[j] / s));
        }
        let s = if rotational { sd[2] } else { sd[3] };
        terms.push((nc + j, lambda.sqrt() * layout.scale[nc + j] / s));
    }
    let i0 = 2 * nc + layout.offset_axes.len();
    for (j, &k) in layout.calibration_axes.iter().enumerate() {
        let s = settings.calibration_sd[k];
        if s > 0.0 {
            terms.push((i0 + j, lambda.sqrt() * layout.scale[i0 + j] / s));
        }
    }
    terms
}

/// Frame counts of the stages of the horizon continuation: the head of `t0` seconds when
/// that is shorter than three quarters of the window, then the whole window.
///
/// Two stages, not a doubling sequence (`t0`, `2 t0`, `4 t0`, ...; sessions before 12): the
/// head fixes the initial state, whose effect the PD law damps within a few tenths of a
/// second, and from there the whole window is one nearly linear search (mainly the offset).
/// Measured on the built-in synthetic walking (`rea bench scaling`, `full`, 60 Hz, with the
/// dimensionless LM damping): the same optima (costs equal to 7 digits at 2 and 3 s) in 7
/// instead of 9 iterations at 2 s and 8 instead of 13 at 3 s; subject01 (every window and
/// the whole trial), BMClab, the demo's whole 2.2 s trial and the 28 perturbed copies of
/// docs/fidelity.md give the same results (benches/BENCHMARKS.md, session 12).
fn horizons(time: &[f64], t0: f64) -> Vec<usize> {
    let n = time.len();
    let duration = time[n - 1] - time[0];
    let mut out = Vec::new();
    if t0 > 0.0 && t0 < 0.75 * duration {
        let k = time.iter().filter(|t| **t - time[0] <= t0 + 1e-9).count();
        if k >= 3 && k < n {
            out.push(k);
        }
    }
    out.push(n);
    out
}

/// A convenience observer that never stops.
pub fn no_observer() -> impl Observer {
    |_: &Progress| ControlFlow::Continue(())
}

/// RMS change per coordinate of `q` from the measured `q_measured` (both n_frames x nq), and
/// the RMS change of the base segment's origin per world axis net of `offset`.
fn kinematic_change(
    model: &Model,
    data: &mut Data,
    q_measured: &[f64],
    q: &[f64],
    offset: &[f64; 3],
) -> (Vec<f64>, [f64; 3]) {
    let nq = model.nq();
    let nf = q.len() / nq.max(1);
    let rms_change = (0..nq)
        .map(|i| {
            ((0..nf)
                .map(|k| (q[k * nq + i] - q_measured[k * nq + i]).powi(2))
                .sum::<f64>()
                / nf as f64)
                .sqrt()
        })
        .collect();
    let root_seg = root_segment(model);
    let mut root = [0.0f64; 3];
    for k in 0..nf {
        let rows = k * nq..(k + 1) * nq;
        forward_kinematics(model, data, &q_measured[rows.clone()]);
        let p0 = segment_pose(model, data, root_seg).trans;
        let follows = crate::whole_body::root_translation_axes(model, data, p0);
        forward_kinematics(model, data, &q[rows]);
        let p1 = segment_pose(model, data, root_seg).trans;
        for a in 0..3 {
            root[a] += (p1[a] - p0[a] - follows[a] * offset[a]).powi(2) / nf as f64;
        }
    }
    (rms_change, root.map(f64::sqrt))
}

impl ReaResult {
    /// Keeps only `frames` of a single-segment result solved on a longer stretch (the
    /// window with lead-in and lead-out, see `PipelineSettings::lead_seconds`): the
    /// per-frame arrays are cut, and the kinematic change is recomputed over the kept frames
    /// against `q_measured` (the measured coordinates of the same frames, n_kept x nq).
    pub fn restrict(&mut self, model: &Model, frames: std::ops::Range<usize>, q_measured: &[f64]) {
        for (v, w) in self.per_frame_arrays() {
            *v = v[frames.start * w..frames.end * w].to_vec();
        }
        self.residual_before = self.residual_before[frames.clone()].to_vec();
        self.residual_after = self.residual_after[frames.clone()].to_vec();
        for c in &mut self.contacts {
            *c = c.frames(frames.clone());
        }
        if let Some(d) = self.diverged_at {
            self.diverged_at = Some(
                d.saturating_sub(frames.start)
                    .min(frames.len().saturating_sub(1)),
            );
        }
        for s in &mut self.segments {
            s.frames = [0, frames.len().saturating_sub(1)];
        }
        let mut data = Data::new(model);
        let (rms, root) = kinematic_change(model, &mut data, q_measured, &self.q, &self.offset);
        self.rms_change = rms;
        self.root_change_net_of_offset = root;
    }
}

/// The base segment (the pelvis of a gait model, see [`Model::base_segment`]).
fn root_segment(model: &Model) -> SegmentId {
    model.base_segment()
}

/// A reaction as the wrench RNEA takes: `force` (N) at `point` (m) plus a free `moment` (Nm),
/// world axes, on `segment`.
fn wrench(
    segment: SegmentId,
    point: [f64; 3],
    force: [f64; 3],
    moment: [f64; 3],
) -> ExternalWrench {
    ExternalWrench {
        segment,
        point: Vec3::from(point),
        force: Vec3::from(force),
        moment: Vec3::from(moment),
    }
}

/// Inverse dynamics of one frame of `motion` (q, q̇, q̈; nq each) under `reactions`
/// (collected into the buffer `wrenches`): the generalized forces into `moments` (nq) and
/// the residual (the ground wrench through the root joints, about the root segment origin)
/// returned. Shared by the standard inverse dynamics on the measured inputs and the check
/// of the REA motion.
fn frame_moments(
    model: &Model,
    data: &mut Data,
    (wrenches, reactions): (
        &mut Vec<ExternalWrench>,
        impl Iterator<Item = ExternalWrench>,
    ),
    motion: [&[f64]; 3],
    root: SegmentId,
    moments: &mut [f64],
) -> [f64; 6] {
    wrenches.clear();
    wrenches.extend(reactions);
    let [q, qd, qdd] = motion;
    moments.copy_from_slice(rnea(model, data, q, qd, qdd, wrenches));
    residual_about_root(model, data, root)
}

/// The ground wrench of the last RNEA, as force and moment about the root segment origin
/// (its part along the root's free directions when the root has fewer than six).
fn residual_about_root(model: &Model, data: &Data, root: SegmentId) -> [f64; 6] {
    let g: Force = ground_wrench(data);
    let p = segment_pose(model, data, root).trans;
    let m = g.n - p.cross(&g.f);
    let r = [g.f.x, g.f.y, g.f.z, m.x, m.y, m.z];
    // A root with fewer than six free directions: the rest is its joint's constraint load.
    match crate::whole_body::free_root_basis(model, data, p) {
        Some((basis, k)) => crate::whole_body::free_root_part(&basis, k, &r),
        None => r,
    }
}

fn marker_distances(
    model: &Model,
    data: &mut Data,
    inputs: &TrialInputs,
    q: &[f64],
    offset: &[f64; 3],
) -> Vec<f64> {
    let nq = model.nq();
    let nm = model.n_markers();
    let nf = inputs.n_frames();
    let mut pts = vec![Vec3::zeros(); nm];
    let mut out = vec![f64::NAN; nf * nm];
    for k in 0..nf {
        forward_kinematics(model, data, &q[k * nq..(k + 1) * nq]);
        marker_positions(model, data, &mut pts);
        for m in 0..nm {
            let b = (k * nm + m) * 3;
            let meas = Vec3::new(
                inputs.markers[b] + offset[0],
                inputs.markers[b + 1] + offset[1],
                inputs.markers[b + 2] + offset[2],
            );
            if meas.iter().all(|v| v.is_finite()) {
                out[k * nm + m] = (pts[m] - meas).norm();
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::horizons;

    #[test]
    fn horizons_are_the_head_then_the_whole_window() {
        let time: Vec<f64> = (0..=120).map(|k| k as f64 / 60.0).collect(); // 2 s at 60 Hz
        assert_eq!(horizons(&time, 0.5), vec![31, 121]);
        assert_eq!(horizons(&time, 0.0), vec![121]);
        // A head of three quarters of the window or more: one search.
        assert_eq!(horizons(&time, 1.5), vec![121]);
        assert_eq!(horizons(&time, 1.49), vec![90, 121]);
        // A head of fewer than three frames is no stage.
        assert_eq!(horizons(&time, 0.02), vec![121]);
    }
}
