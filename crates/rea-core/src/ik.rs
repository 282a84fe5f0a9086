//! Marker inverse kinematics: per frame, the coordinates that minimise the weighted sum of
//! squared distances between model and measured markers plus weighted squared deviations
//! of chosen coordinates from targets (OpenSim's IK objective: IKMarkerTask and
//! IKCoordinateTask; marker distances in m, coordinates in rad or m, as OpenSim mixes
//! them), by Levenberg–Marquardt with analytic marker Jacobians, warm-started
//! from the previous frame. The first frame starts from the rigid fit of the root
//! segment's markers (Kabsch/Horn, closed form) or, when that fit is not usable, from a
//! global search over the root orientation (several starts of the root rotational
//! coordinates, root-only fit, best kept). Missing markers (NaN) drop out of their frame; locked coordinates stay at their
//! default; clamped coordinates stay in their range (projected LM step).
//!
//! ## What OpenSim's IK does, and where rea differs
//! OpenSim 4.6 (`AssemblySolver::setupGoals`, Simbody's `Assembler`): a coordinate marked
//! `clamped` becomes a bound of the search (`restrictQ`) and only those; a locked one is
//! removed from it (`lockQ`); coupler constraints are hard constraints (constraint weight
//! Inf). Each frame starts from the previous frame's solution (`track`), the first from the
//! model's default pose after assembly. Simbody's `Optimizer` then picks IPOPT (interior
//! point, limited-memory BFGS) when there are constraints, L-BFGS-B with bounds only, L-BFGS
//! otherwise, and stops at the set-up's `accuracy` (IPOPT: on the largest gradient
//! component and on every bound complementarity). rea solves the same problem (couplers
//! eliminated, see [`crate::model::CoupledCoordinate`]) to convergence. Differences:
//! - the first frame: from the root segment's rigid fit or a global search over the root
//!   orientation, not the default pose (the same optimum when the default pose lies in its
//!   basin, as on the shared trials);
//! - convergence: where OpenSim's `accuracy` leaves a coordinate loose, rea's answer is the
//!   converged one. Measured on the BMClab running trial (Rajagopal 2015, accuracy 1e-5):
//!   OpenSim is 0.61 deg RMS off its own converged ankle_angle_r and 4-5 deg inside the
//!   clamped 90 deg bound of pro_sup_r/l, where the goal is flat (an interior-point method
//!   does not reach a bound until its barrier vanishes); with accuracy 1e-8 OpenSim agrees
//!   with rea within 0.2 deg on every coordinate (tests/rust/datasets.rs,
//!   tests/python/test_bmclab_ik_opensim.py).
//!
//! Allocation-free per frame: [`IkWorkspace`] owns every buffer.

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::llt;
use faer::{Mat, Par};
use serde::{Deserialize, Serialize};

use crate::data::Data;
use crate::error::{Error, Result};
use crate::jacobian::marker_jacobian_columns;
use crate::kinematics::{forward_kinematics, marker_positions};
use crate::model::{CoordinateKind, MarkerId, Model};
use crate::spatial::Vec3;

/// IK settings (flat, serde; defaults with reasons).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct IkSettings {
    /// Maximum LM iterations per frame. Default 100.
    pub max_iterations: usize,
    /// Stop when the step is below this (rad or m). Default 1e-10 (well below any marker
    /// accuracy; OpenSim's default accuracy is 1e-5).
    pub step_tolerance: f64,
    /// Stop when the relative cost decrease is below this. Default 1e-14.
    pub cost_tolerance: f64,
    /// Initial LM damping (relative to the normal-matrix diagonal). Default 1e-3.
    pub initial_damping: f64,
    /// Starting values tried for each root rotational coordinate in the first frame's global
    /// search, rad. Default 0, ±90°, 180°.
    pub global_starts: Vec<f64>,
    /// Start the first frame from the rigid fit of the root segment's markers (Kabsch) when
    /// it is good, instead of the global search (see `rigid_fit_start`). Default true; the
    /// global search stays the fallback.
    pub root_rigid_fit: bool,
    /// Coordinate tasks (OpenSim's IKCoordinateTask), weighted against the markers as OpenSim
    /// weighs them: `weight (q - value)²` next to the weighted *mean* of the squared marker
    /// errors (see `opensim_task_weights`). Default none. `rea run --ik-tasks` adds the task
    /// set's.
    pub coordinate_tasks: Vec<CoordinateTask>,
}

/// One coordinate task of the IK cost.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CoordinateTask {
    /// Coordinate name.
    pub coordinate: String,
    /// Weight (OpenSim's `<weight>`), >= 0.
    pub weight: f64,
    /// Target, rad or m; `None` = the coordinate's default value (OpenSim's
    /// `default_value`).
    #[serde(default)]
    pub value: Option<f64>,
}

impl Default for IkSettings {
    fn default() -> Self {
        Self {
            max_iterations: 100,
            step_tolerance: 1e-10,
            cost_tolerance: 1e-14,
            initial_damping: 1e-3,
            global_starts: vec![
                0.0,
                std::f64::consts::FRAC_PI_2,
                -std::f64::consts::FRAC_PI_2,
                std::f64::consts::PI,
            ],
            root_rigid_fit: true,
            coordinate_tasks: Vec::new(),
        }
    }
}

impl IkSettings {
    pub fn validate(&self) -> Result<()> {
        let bad = |name: &str, msg: String| {
            Err(Error::Settings {
                name: name.into(),
                msg,
            })
        };
        if self.max_iterations == 0 {
            return bad("max_iterations", "must be >= 1".into());
        }
        for (n, v) in [
            ("step_tolerance", self.step_tolerance),
            ("cost_tolerance", self.cost_tolerance),
            ("initial_damping", self.initial_damping),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(n, format!("must be a finite number >= 0, got {v}"));
            }
        }
        if self.global_starts.iter().any(|v| !v.is_finite()) {
            return bad("global_starts", "must be finite".into());
        }
        for t in &self.coordinate_tasks {
            if !(t.weight.is_finite() && t.weight >= 0.0) || t.value.is_some_and(|v| !v.is_finite())
            {
                return bad(
                    "coordinate_tasks",
                    format!(
                        "task '{}': weight must be finite and >= 0 and value finite, got {} and {:?}",
                        t.coordinate, t.weight, t.value
                    ),
                );
            }
        }
        Ok(())
    }
}

/// IK of a whole trial.
#[derive(Clone, Debug, Serialize)]
pub struct IkResult {
    /// (n_frames x nq) coordinates.
    pub q: Vec<f64>,
    /// (n_frames x n_markers) marker distances (m), NaN where missing or weight 0.
    pub marker_errors: Vec<f64>,
    /// (n_frames) RMS over the markers present, m (OpenSim's "marker error RMS").
    pub rms: Vec<f64>,
    /// (n_frames) largest marker error and which marker.
    pub max_error: Vec<f64>,
    pub max_marker: Vec<usize>,
    /// (n_frames) LM iterations used.
    pub iterations: Vec<usize>,
    /// (n_frames) markers used.
    pub n_used: Vec<usize>,
}

impl IkResult {
    /// A result holding coordinates `q` (n_frames x nq), nothing measured yet: marker errors
    /// NaN, iteration and marker counts 0.
    fn with_coordinates(q: Vec<f64>, n_frames: usize, n_markers: usize) -> Self {
        Self {
            q,
            marker_errors: vec![f64::NAN; n_frames * n_markers],
            rms: vec![f64::NAN; n_frames],
            max_error: vec![f64::NAN; n_frames],
            max_marker: vec![0; n_frames],
            iterations: vec![0; n_frames],
            n_used: vec![0; n_frames],
        }
    }
}

/// Markers of one frame's measurement `meas` (n_markers x 3) that IK uses: weight > 0 and
/// all three coordinates finite.
fn n_measured(meas: &[f64], weights: &[f64]) -> usize {
    (0..weights.len())
        .filter(|&m| weights[m] > 0.0 && meas[3 * m..3 * m + 3].iter().all(|v| v.is_finite()))
        .count()
}

/// The coordinate tasks of one frame weighted as OpenSim's IK weights them. OpenSim's
/// InverseKinematicsSolver (Simbody's Assembler) minimises the markers' goal, the weighted
/// *mean* `½ Σ w r² / Σ w` over the markers present, plus `Σ w_c (q_c − v_c)²` over the
/// coordinate tasks; rea minimises `Σ w r² + Σ w'_c (q_c − v_c)²`, which has the same optimum
/// with `w'_c = 2 (Σ w) w_c`. So a task's weight means what it means in an OpenSim IK set-up
/// whatever the number of markers (checked against OpenSim's ScaleTool static IK to 4e-8 rad,
/// tests/python/test_scale_opensim.py). A frame without markers keeps the weights as given.
fn opensim_task_weights(tasks: &[Task], meas: &[f64], weights: &[f64], out: &mut [Task]) {
    let w_total: f64 = (0..weights.len())
        .filter(|&m| weights[m] > 0.0 && meas[3 * m..3 * m + 3].iter().all(|v| v.is_finite()))
        .map(|m| weights[m])
        .sum();
    let factor = if w_total > 0.0 { 2.0 * w_total } else { 1.0 };
    for (o, &(i, w, v)) in out.iter_mut().zip(tasks) {
        *o = (i, w * factor, v);
    }
}

/// Buffers for IK on one model.
pub struct IkWorkspace {
    data: Data,
    pts: Vec<Vec3>,
    /// One marker's free Jacobian columns: coordinates and entries (capacity nq each: no
    /// allocation per frame).
    cols: Vec<usize>,
    vals: Vec<[f64; 3]>,
    /// Normal matrix `JᵀWJ` (nq x nq column-major, lower triangle) and `−JᵀW e` (nq).
    jtj: Vec<f64>,
    chol: Mat<f64>,
    g: Vec<f64>,
    rhs: Mat<f64>,
    q_try: Vec<f64>,
    /// The coordinates a step varies: free, and not held at a clamped bound (nq).
    active: Vec<bool>,
    stack: MemBuffer,
}

impl IkWorkspace {
    pub fn new(model: &Model) -> Self {
        let nq = model.nq();
        let req = StackReq::any_of(&[
            llt::factor::cholesky_in_place_scratch::<f64>(nq, Par::Seq, Default::default()),
            llt::solve::solve_in_place_scratch::<f64>(nq, 1, Par::Seq),
        ]);
        Self {
            data: Data::new(model),
            pts: vec![Vec3::zeros(); model.n_markers()],
            cols: Vec::with_capacity(nq),
            vals: Vec::with_capacity(nq),
            jtj: vec![0.0; nq * nq],
            chol: Mat::zeros(nq, nq),
            g: vec![0.0; nq],
            rhs: Mat::zeros(nq, 1),
            q_try: vec![0.0; nq],
            active: vec![false; nq],
            stack: MemBuffer::new(req),
        }
    }
}

/// A coordinate task resolved against the model: (coordinate index, weight, target).
pub(crate) type Task = (usize, f64, f64);

/// Resolves coordinate tasks against the model, dropping those of weight 0 (unknown names
/// are an error). Shared by IK and REA's cost.
pub(crate) fn resolve_tasks(model: &Model, tasks: &[CoordinateTask]) -> Result<Vec<Task>> {
    tasks
        .iter()
        .filter(|t| t.weight > 0.0)
        .map(|t| {
            let c = model.coordinate_id(&t.coordinate)?.0;
            Ok((
                c,
                t.weight,
                t.value.unwrap_or(model.coordinates()[c].default),
            ))
        })
        .collect()
}

/// Weighted cost Σ w |r(q) − r'|² over present markers plus Σ w_c (q_c − v_c)² over the
/// coordinate tasks; `meas` is (n_markers x 3).
fn cost(
    model: &Model,
    ws: &mut IkWorkspace,
    q: &[f64],
    meas: &[f64],
    w: &[f64],
    tasks: &[Task],
) -> f64 {
    let c: f64 = tasks
        .iter()
        .map(|&(i, wc, v)| wc * (q[i] - v).powi(2))
        .sum();
    c + marker_cost(model, ws, q, meas, w)
}

/// The marker part of [`cost`].
fn marker_cost(model: &Model, ws: &mut IkWorkspace, q: &[f64], meas: &[f64], w: &[f64]) -> f64 {
    forward_kinematics(model, &mut ws.data, q);
    marker_positions(model, &ws.data, &mut ws.pts);
    let mut c = 0.0;
    for m in 0..model.n_markers() {
        let r = &meas[3 * m..3 * m + 3];
        if w[m] > 0.0 && r.iter().all(|v| v.is_finite()) {
            c += w[m]
                * ((ws.pts[m].x - r[0]).powi(2)
                    + (ws.pts[m].y - r[1]).powi(2)
                    + (ws.pts[m].z - r[2]).powi(2));
        }
    }
    c
}

/// Solves one frame in place from `q` (which must respect locks). `free[i]` selects the
/// coordinates to vary. Returns (cost, iterations).
#[allow(clippy::too_many_arguments)] // the frame's data, its workspace and the settings
fn solve_frame(
    model: &Model,
    ws: &mut IkWorkspace,
    q: &mut [f64],
    meas: &[f64],
    w: &[f64],
    tasks: &[Task],
    free: &[bool],
    s: &IkSettings,
) -> (f64, usize) {
    let frame = Frame { meas, w, tasks };
    let mut lambda = s.initial_damping;
    let mut c = frame.cost(model, ws, q);
    let mut it = 0;
    while it < s.max_iterations {
        it += 1;
        // Normal equations at q (the last cost evaluation left the kinematics at q).
        normal_equations(model, ws, q, &frame, free);
        hold_clamped_bounds(model, ws, q, free);
        match descend(model, ws, q, &frame, s, &mut c, &mut lambda) {
            Descent::Accepted => {}
            Descent::Converged => return (c, it),
            Descent::Stuck => {
                // Restore the kinematics at q for the caller and stop: no descent possible.
                frame.cost(model, ws, q);
                break;
            }
        }
    }
    (c, it)
}

/// One frame's measurement, marker weights and (OpenSim-weighted) coordinate tasks.
struct Frame<'a> {
    meas: &'a [f64],
    w: &'a [f64],
    tasks: &'a [Task],
}

impl Frame<'_> {
    fn cost(&self, model: &Model, ws: &mut IkWorkspace, q: &[f64]) -> f64 {
        cost(model, ws, q, self.meas, self.w, self.tasks)
    }
}

/// The Gauss-Newton normal equations `JᵀWJ` (lower triangle, free coordinates) and
/// `g = −JᵀW e` at the kinematics in `ws` (at `q`) into `ws.jtj` and `ws.g`. Each marker
/// adds only its non-zero Jacobian columns (the coordinates of its chain to the root, a
/// fifth of them for a foot marker): the entries it leaves out would add exact zeros, so the
/// sums are bitwise those over all columns.
fn normal_equations(model: &Model, ws: &mut IkWorkspace, q: &[f64], f: &Frame, free: &[bool]) {
    let nq = model.nq();
    ws.jtj.fill(0.0);
    ws.g.fill(0.0);
    let (meas, w) = (f.meas, f.w);
    for m in 0..model.n_markers() {
        let r = &meas[3 * m..3 * m + 3];
        if !(w[m] > 0.0 && r.iter().all(|v| v.is_finite())) {
            continue;
        }
        marker_jacobian_columns(
            model,
            &ws.data,
            MarkerId(m),
            free,
            &mut ws.cols,
            &mut ws.vals,
        );
        let e = [ws.pts[m].x - r[0], ws.pts[m].y - r[1], ws.pts[m].z - r[2]];
        for ia in 0..ws.cols.len() {
            let (a, ja) = (ws.cols[ia], ws.vals[ia]);
            if ja[0] == 0.0 && ja[1] == 0.0 && ja[2] == 0.0 {
                continue;
            }
            ws.g[a] -= w[m] * (ja[0] * e[0] + ja[1] * e[1] + ja[2] * e[2]);
            for ib in 0..=ia {
                let (b, jb) = (ws.cols[ib], ws.vals[ib]);
                // Entry (max, min) of the lower triangle; the products commute exactly.
                let (hi, lo) = if a >= b { (a, b) } else { (b, a) };
                ws.jtj[hi + nq * lo] += w[m] * (ja[0] * jb[0] + ja[1] * jb[1] + ja[2] * jb[2]);
            }
        }
    }
    for &(i, wc, v) in f.tasks {
        if free[i] {
            ws.g[i] -= wc * (q[i] - v);
            ws.jtj[i + nq * i] += wc;
        }
    }
}

/// Active set into `ws.active`: a clamped coordinate at a bound that the descent direction
/// pushes outward is held there for this step (the bound is active), so that the step of
/// the others is the Gauss-Newton step of the problem restricted to the face of the box.
/// Without it the clamp cut the step afterwards, the cut steps stalled, and the static IK
/// of the Rajagopal 2015 model (knees at their 0 bound) stopped at a weighted cost 0.4 %
/// above OpenSim's converged one, 9 deg off in pelvis tilt
/// (`regression_ik_stalled_at_a_clamped_bound` in tests/rust/ik.rs).
fn hold_clamped_bounds(model: &Model, ws: &mut IkWorkspace, q: &[f64], free: &[bool]) {
    for a in 0..model.nq() {
        let c = &model.coordinates()[a];
        let g = ws.g[a];
        let held =
            c.clamped && ((q[a] <= c.range[0] && g < 0.0) || (q[a] >= c.range[1] && g > 0.0));
        ws.active[a] = free[a] && !held;
    }
}

/// What one iteration's damped steps gave.
enum Descent {
    /// A step lowered the cost; iterate on.
    Accepted,
    /// A step lowered the cost below the tolerances: done.
    Converged,
    /// No step lowered the cost.
    Stuck,
}

/// Up to 20 damped steps from `q` (damping raised after each failure, lowered after a
/// success); the first that does not raise the cost is taken into `q` and `c`.
fn descend(
    model: &Model,
    ws: &mut IkWorkspace,
    q: &mut [f64],
    f: &Frame,
    s: &IkSettings,
    c: &mut f64,
    lambda: &mut f64,
) -> Descent {
    for _ in 0..20 {
        if !damped_step(model, ws, *lambda) {
            *lambda *= 10.0;
            continue;
        }
        let step = trial_point(model, ws, q);
        let q_try = std::mem::take(&mut ws.q_try);
        let c_try = f.cost(model, ws, &q_try);
        ws.q_try = q_try;
        if c_try.is_finite() && c_try <= *c {
            let rel = (*c - c_try) / c.max(1e-300);
            q.copy_from_slice(&ws.q_try);
            *c = c_try;
            *lambda = (*lambda / 3.0).max(1e-12);
            if step < s.step_tolerance || rel < s.cost_tolerance {
                return Descent::Converged;
            }
            return Descent::Accepted;
        }
        *lambda *= 4.0;
        if step < s.step_tolerance {
            break;
        }
    }
    Descent::Stuck
}

/// Solves `(JᵀWJ + λ diag + ε) δ = −JᵀW e` on the active coordinates (the others get an
/// identity row and zero right-hand side) into `ws.rhs`; false if the factorisation fails.
fn damped_step(model: &Model, ws: &mut IkWorkspace, lambda: f64) -> bool {
    let nq = model.nq();
    for a in 0..nq {
        for b in 0..=a {
            let v = if ws.active[a] && ws.active[b] {
                ws.jtj[a + nq * b]
            } else {
                0.0
            };
            ws.chol[(a, b)] = v;
            ws.chol[(b, a)] = v;
        }
        let d = if ws.active[a] {
            ws.jtj[a + nq * a]
        } else {
            0.0
        };
        ws.chol[(a, a)] = d * (1.0 + lambda) + 1e-12 + if ws.active[a] { 0.0 } else { 1.0 };
    }
    for a in 0..nq {
        ws.rhs[(a, 0)] = if ws.active[a] { ws.g[a] } else { 0.0 };
    }
    let stack = MemStack::new(&mut ws.stack);
    if llt::factor::cholesky_in_place(
        ws.chol.as_mut(),
        Default::default(),
        Par::Seq,
        stack,
        Default::default(),
    )
    .is_err()
    {
        return false;
    }
    let stack = MemStack::new(&mut ws.stack);
    llt::solve::solve_in_place(ws.chol.as_ref(), ws.rhs.as_mut(), Par::Seq, stack);
    true
}

/// `q` plus the step in `ws.rhs`, scaled into the trust region (at most 0.3 rad / 0.2 m per
/// coordinate, so that a step never jumps to an equivalent Euler-angle branch: tilt + π,
/// π − list, ...) and clamped, into `ws.q_try`; returns the largest coordinate change.
fn trial_point(model: &Model, ws: &mut IkWorkspace, q: &[f64]) -> f64 {
    let nq = model.nq();
    let mut scale = 1.0f64;
    for a in 0..nq {
        if ws.active[a] {
            let lim = match model.coordinates()[a].kind {
                CoordinateKind::Rotational => 0.3,
                CoordinateKind::Translational => 0.2,
            };
            let d = ws.rhs[(a, 0)].abs();
            if d * scale > lim {
                scale = lim / d;
            }
        }
    }
    let mut step = 0.0f64;
    for a in 0..nq {
        let d = if ws.active[a] {
            ws.rhs[(a, 0)] * scale
        } else {
            0.0
        };
        let mut v = q[a] + d;
        let c = &model.coordinates()[a];
        if c.clamped {
            v = v.clamp(c.range[0], c.range[1]);
        }
        ws.q_try[a] = v;
        step = step.max((v - q[a]).abs());
    }
    step
}

/// Checks the shapes of an IK trial's `markers` (n_frames x n_markers x 3) and `weights`
/// (one per model marker) and that every weight is finite and >= 0.
fn check_trial(model: &Model, markers: &[f64], n_frames: usize, weights: &[f64]) -> Result<()> {
    let nm = model.n_markers();
    if markers.len() != n_frames * nm * 3 {
        return Err(Error::shape(
            "IK markers",
            format!(
                "{n_frames} frames x {nm} markers x 3 = {}",
                n_frames * nm * 3
            ),
            markers.len(),
        ));
    }
    if weights.len() != nm {
        return Err(Error::shape(
            "IK marker weights",
            format!("{nm} (one per model marker)"),
            weights.len(),
        ));
    }
    if let Some((m, w)) = weights
        .iter()
        .enumerate()
        .find(|(_, w)| !(w.is_finite() && **w >= 0.0))
    {
        return Err(Error::invalid(
            format!("IK weight of marker '{}'", model.markers()[m].name),
            "a finite number >= 0",
            w,
        ));
    }
    Ok(())
}

/// IK over a trial. `markers` is (n_frames x n_markers x 3) in the model's marker order
/// (metres, NaN = missing), `weights` one per model marker (0 = not tracked). `q0`
/// optionally replaces the first frame's global search.
pub fn inverse_kinematics(
    model: &Model,
    markers: &[f64],
    n_frames: usize,
    weights: &[f64],
    settings: &IkSettings,
    q0: Option<&[f64]>,
) -> Result<IkResult> {
    inverse_kinematics_observed(
        model,
        markers,
        n_frames,
        weights,
        settings,
        q0,
        &mut |_, _| {},
    )
}

/// [`inverse_kinematics`], calling `progress(frames_done, n_frames)` about every 1 % of the
/// frames (and at the end).
// The argument list repeats `inverse_kinematics`'s (`duplicates` pairs them): the plain call
// is the observed one without a progress callback, the two kept apart so that the common
// call needs no `&mut |_, _| {}`.
pub fn inverse_kinematics_observed(
    model: &Model,
    markers: &[f64],
    n_frames: usize,
    weights: &[f64],
    settings: &IkSettings,
    q0: Option<&[f64]>,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<IkResult> {
    settings.validate()?;
    check_trial(model, markers, n_frames, weights)?;
    let nq = model.nq();
    let nm = model.n_markers();
    let tasks = resolve_tasks(model, &settings.coordinate_tasks)?;
    // The tasks with OpenSim's weighting of the frame (see `opensim_task_weights`).
    let mut frame_tasks = tasks.clone();
    let mut ws = IkWorkspace::new(model);
    let free: Vec<bool> = model.coordinates().iter().map(|c| !c.locked).collect();
    let mut q = match q0 {
        Some(q0) => {
            model.check_q("IK initial q", q0)?;
            q0.to_vec()
        }
        None => model.default_q(),
    };
    let mut out = IkResult::with_coordinates(vec![0.0; n_frames * nq], n_frames, nm);
    for k in 0..n_frames {
        let meas = &markers[k * nm * 3..(k + 1) * nm * 3];
        let used = n_measured(meas, weights);
        out.n_used[k] = used;
        opensim_task_weights(&tasks, meas, weights, &mut frame_tasks);
        if k == 0 && q0.is_none() && used > 0 {
            let frame = Frame {
                meas,
                w: weights,
                tasks: &frame_tasks,
            };
            q = first_frame_start(model, &mut ws, &frame, settings);
        }
        if used == 0 {
            // Nothing measured: keep the previous pose (reported through n_used = 0).
        } else {
            let (_, it) = solve_frame(
                model,
                &mut ws,
                &mut q,
                meas,
                weights,
                &frame_tasks,
                &free,
                settings,
            );
            out.iterations[k] = it;
        }
        out.q[k * nq..(k + 1) * nq].copy_from_slice(&q);
        record_marker_errors(model, &mut ws, &q, meas, weights, k, &mut out);
        if (k + 1) % (n_frames / 100).max(1) == 0 || k + 1 == n_frames {
            progress(k + 1, n_frames);
        }
    }
    Ok(out)
}

/// The marker errors of given coordinates (e.g. an IK solution computed elsewhere) in
/// the form of an [`IkResult`] (`iterations` are 0). Arguments as [`inverse_kinematics`];
/// `q` is (n_frames x nq).
pub fn marker_errors(
    model: &Model,
    q: &[f64],
    markers: &[f64],
    n_frames: usize,
    weights: &[f64],
) -> Result<IkResult> {
    let (nq, nm) = (model.nq(), model.n_markers());
    if q.len() != n_frames * nq {
        return Err(Error::shape(
            "coordinates",
            format!("{n_frames} frames x {nq}"),
            q.len(),
        ));
    }
    if markers.len() != n_frames * nm * 3 || weights.len() != nm {
        return Err(Error::shape(
            "markers",
            format!("{n_frames} frames x {nm} markers x 3 and {nm} weights"),
            format!("{} values and {} weights", markers.len(), weights.len()),
        ));
    }
    let mut ws = IkWorkspace::new(model);
    let mut out = IkResult::with_coordinates(q.to_vec(), n_frames, nm);
    for k in 0..n_frames {
        let meas = &markers[k * nm * 3..(k + 1) * nm * 3];
        out.n_used[k] = n_measured(meas, weights);
        record_marker_errors(
            model,
            &mut ws,
            &q[k * nq..(k + 1) * nq],
            meas,
            weights,
            k,
            &mut out,
        );
    }
    Ok(out)
}

/// Frame `k`'s marker distances, RMS and largest error of pose `q` into `out`.
fn record_marker_errors(
    model: &Model,
    ws: &mut IkWorkspace,
    q: &[f64],
    meas: &[f64],
    weights: &[f64],
    k: usize,
    out: &mut IkResult,
) {
    let nm = model.n_markers();
    forward_kinematics(model, &mut ws.data, q);
    marker_positions(model, &ws.data, &mut ws.pts);
    let (mut ss, mut n, mut mx, mut imx) = (0.0, 0, f64::NAN, 0);
    for m in 0..nm {
        let r = &meas[3 * m..3 * m + 3];
        if weights[m] > 0.0 && r.iter().all(|v| v.is_finite()) {
            let e = (ws.pts[m] - Vec3::new(r[0], r[1], r[2])).norm();
            out.marker_errors[k * nm + m] = e;
            ss += e * e;
            n += 1;
            if !(e <= mx) {
                mx = e;
                imx = m;
            }
        }
    }
    if n > 0 {
        out.rms[k] = (ss / n as f64).sqrt();
        out.max_error[k] = mx;
        out.max_marker[k] = imx;
    }
}

/// The first frame's solution: from the rigid fit of the root segment's markers when
/// `s.root_rigid_fit` and that fit is good ([`rigid_fit_start`]), otherwise from the global
/// search over the root orientation ([`global_start`]).
fn first_frame_start(model: &Model, ws: &mut IkWorkspace, f: &Frame, s: &IkSettings) -> Vec<f64> {
    let (meas, w, tasks) = (f.meas, f.w, f.tasks);
    let fitted = if s.root_rigid_fit {
        rigid_fit_start(model, ws, f, s)
    } else {
        None
    };
    let mut q = fitted.unwrap_or_else(|| global_start(model, ws, f, s));
    let all_free: Vec<bool> = model.coordinates().iter().map(|c| !c.locked).collect();
    solve_frame(model, ws, &mut q, meas, w, tasks, &all_free, s);
    q
}

/// The root coordinates of the IK searches: all of them and the free rotational ones, and
/// the mask of the free ones (nq).
fn root_search_coordinates(model: &Model) -> (Vec<usize>, Vec<usize>, Vec<bool>) {
    let roots = model.root_coordinates();
    let rot_roots: Vec<usize> = roots
        .iter()
        .copied()
        .filter(|&c| {
            model.coordinates()[c].kind == CoordinateKind::Rotational
                && !model.coordinates()[c].locked
        })
        .collect();
    let mut root_free = vec![false; model.nq()];
    for &r in &roots {
        root_free[r] = !model.coordinates()[r].locked;
    }
    (roots, rot_roots, root_free)
}

/// Equivalent Euler branches (e.g. tilt + π, π − list, rotation + π) fit equally well:
/// wraps the rotational root coordinates `rot_roots` of `q` to (−π, π] and returns how far
/// the root coordinates `roots` lie outside their ranges (0 inside), rad or m.
fn wrap_root_angles(model: &Model, q: &mut [f64], roots: &[usize], rot_roots: &[usize]) -> f64 {
    for &r in rot_roots {
        q[r] = (q[r] + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI)
            - std::f64::consts::PI;
    }
    roots
        .iter()
        .map(|&r| {
            let [lo, hi] = model.coordinates()[r].range;
            (lo - q[r]).max(0.0) + (q[r] - hi).max(0.0)
        })
        .sum()
}

/// The pose the global search starts from for `combo` (0..starts^rot_roots): the default
/// pose with the coordinate tasks' targets, the rotational root coordinates at their
/// default plus the combination's `starts`, into `q`.
fn grid_start(
    model: &Model,
    tasks: &[Task],
    rot_roots: &[usize],
    starts: &[f64],
    combo: usize,
    q: &mut [f64],
) {
    q.copy_from_slice(&model.default_q());
    for &(i, _, v) in tasks {
        q[i] = v;
    }
    let mut idx = combo;
    for &r in rot_roots {
        q[r] = model.coordinates()[r].default + starts[idx % starts.len()];
        idx /= starts.len();
    }
}

/// The starting values of the global search (`global_starts`, or 0 alone when empty) and
/// the number of their combinations over `n_rot` rotational root coordinates (at most 4096).
fn start_grid(s: &IkSettings, n_rot: usize) -> (Vec<f64>, usize) {
    let starts = if s.global_starts.is_empty() {
        vec![0.0]
    } else {
        s.global_starts.clone()
    };
    let n = starts.len().pow(n_rot as u32).min(4096);
    (starts, n)
}

/// The settings of the global search's root-only fits: at most 30 iterations.
fn root_fit_settings(s: &IkSettings) -> IkSettings {
    IkSettings {
        max_iterations: 30,
        ..s.clone()
    }
}

/// The rigid motion (R, t) with `p ≈ R b + t` that best fits, in weighted least squares, the
/// points `b` onto the points `p` (Kabsch 1976, Horn 1987: SVD of the weighted
/// cross-covariance, reflection excluded), and its weighted RMS residual; `None` when the
/// points `b` are (nearly) collinear, where the rotation about their line is undetermined.
fn rigid_fit(b: &[Vec3], p: &[Vec3], w: &[f64]) -> Option<(crate::spatial::Mat3, Vec3, f64)> {
    use crate::spatial::Mat3;
    let wsum: f64 = w.iter().sum();
    if b.len() < 3 || !(wsum > 0.0) {
        return None;
    }
    let mean = |x: &[Vec3]| {
        x.iter()
            .zip(w)
            .fold(Vec3::zeros(), |a, (v, wi)| a + v * *wi)
            / wsum
    };
    let (bc, pc) = (mean(b), mean(p));
    let mut h = Mat3::zeros();
    let mut spread = Mat3::zeros();
    for ((bi, pi), wi) in b.iter().zip(p).zip(w) {
        h += (bi - bc) * (pi - pc).transpose() * *wi;
        spread += (bi - bc) * (bi - bc).transpose() * *wi;
    }
    // Collinear (or coincident) points: the spread has at most one non-zero eigenvalue.
    let mut ev: Vec<f64> = spread.symmetric_eigenvalues().iter().copied().collect();
    ev.sort_by(f64::total_cmp);
    if !(ev[1] > 1e-6 * ev[2]) {
        return None;
    }
    let svd = h.svd(true, true);
    let (u, vt) = (svd.u?, svd.v_t?);
    let d = (vt.transpose() * u.transpose()).determinant().signum();
    let r = vt.transpose() * Mat3::from_diagonal(&Vec3::new(1.0, 1.0, d)) * u.transpose();
    let t = pc - r * bc;
    let ss: f64 = b
        .iter()
        .zip(p)
        .zip(w)
        .map(|((bi, pi), wi)| wi * (r * bi + t - pi).norm_squared())
        .sum();
    Some((r, t, (ss / wsum).sqrt()))
}

/// The first frame's start from the root segment's markers, before the whole-body solve:
/// the rigid fit of the base segment's measured markers ([`rigid_fit`]; at least 3, not
/// collinear) gives the segment's pose; the root coordinates that reproduce it are solved
/// for (root-only fit to the fitted marker positions from the nearest starts of the global
/// search's grid, at most three tried, which must reproduce them to 1 µm RMS and lie in the
/// coordinate ranges), then fitted to every marker (root coordinates only) as each start of
/// the global search is. One start instead of `global_starts.len()^3` (subject01's 151
/// frames: IK 264 M instructions instead of 401 M, callgrind; the same minimum within the
/// IK's convergence, 1e-7 rad: tests/rust/ik.rs). `None` (the caller searches) when the
/// segment has too few markers, they are collinear, the rigid fit is poor (RMS residual
/// over 30 % of the markers' spread: mislabelled or displaced markers) or the root
/// coordinates cannot reproduce the fitted pose.
fn rigid_fit_start(
    model: &Model,
    ws: &mut IkWorkspace,
    f: &Frame,
    s: &IkSettings,
) -> Option<Vec<f64>> {
    let (meas, w, tasks) = (f.meas, f.w, f.tasks);
    let nm = model.n_markers();
    let base = model.base_segment();
    let on_base: Vec<usize> = (0..nm)
        .filter(|&m| {
            model.markers()[m].segment == base
                && w[m] > 0.0
                && meas[3 * m..3 * m + 3].iter().all(|v| v.is_finite())
        })
        .collect();
    let b: Vec<Vec3> = on_base
        .iter()
        .map(|&m| model.markers()[m].location)
        .collect();
    let p: Vec<Vec3> = on_base
        .iter()
        .map(|&m| Vec3::new(meas[3 * m], meas[3 * m + 1], meas[3 * m + 2]))
        .collect();
    let wb: Vec<f64> = on_base.iter().map(|&m| w[m]).collect();
    let (r, t, rms) = rigid_fit(&b, &p, &wb)?;
    let wsum: f64 = wb.iter().sum();
    let spread = (b
        .iter()
        .zip(&wb)
        .map(|(bi, wi)| wi * bi.norm_squared())
        .sum::<f64>()
        / wsum
        - (b.iter()
            .zip(&wb)
            .fold(Vec3::zeros(), |a, (v, wi)| a + v * *wi)
            / wsum)
            .norm_squared())
    .max(0.0)
    .sqrt();
    if !(rms <= 0.3 * spread) {
        return None;
    }
    // The fitted positions of the base segment's markers, the others not measured.
    let mut target = vec![f64::NAN; 3 * nm];
    let mut wt = vec![0.0; nm];
    for (i, &m) in on_base.iter().enumerate() {
        let x = r * b[i] + t;
        target[3 * m..3 * m + 3].copy_from_slice(x.as_slice());
        wt[m] = w[m];
    }
    let (roots, rot_roots, root_free) = root_search_coordinates(model);
    // The grid starts ranked by how near their base-segment markers, centred, lie to the
    // fitted ones, starts inside the coordinate ranges first (an Euler branch outside them,
    // e.g. every angle at π for the identity, would be solved to the outside branch).
    let (starts, n_combos) = start_grid(s, rot_roots.len());
    let mut q = vec![0.0; model.nq()];
    let centred = |x: &[Vec3]| {
        let c = x
            .iter()
            .zip(&wb)
            .fold(Vec3::zeros(), |a, (v, wi)| a + v * *wi)
            / wsum;
        x.iter().map(|v| v - c).collect::<Vec<_>>()
    };
    let fitted = centred(&b.iter().map(|bi| r * bi + t).collect::<Vec<_>>());
    let mut ranked: Vec<(bool, f64, usize)> = (0..n_combos)
        .map(|combo| {
            grid_start(model, tasks, &rot_roots, &starts, combo, &mut q);
            let outside = wrap_root_angles(model, &mut q, &roots, &rot_roots) > 0.0;
            forward_kinematics(model, &mut ws.data, &q);
            marker_positions(model, &ws.data, &mut ws.pts);
            let x: Vec<Vec3> = on_base.iter().map(|&m| ws.pts[m]).collect();
            let d: f64 = centred(&x)
                .iter()
                .zip(&fitted)
                .zip(&wb)
                .map(|((a, f), wi)| wi * (a - f).norm_squared())
                .sum();
            (outside, d, combo)
        })
        .collect();
    ranked.sort_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)));
    // The root coordinates reproducing the fitted pose, from the three best starts.
    let solved = ranked.iter().take(3).find_map(|&(_, _, combo)| {
        grid_start(model, tasks, &rot_roots, &starts, combo, &mut q);
        let (c, _) = solve_frame(model, ws, &mut q, &target, &wt, &[], &root_free, s);
        let outside = wrap_root_angles(model, &mut q, &roots, &rot_roots);
        (c / wsum <= 1e-12 && outside == 0.0).then(|| q.clone())
    });
    let mut q = solved?;
    let quick = root_fit_settings(s);
    solve_frame(model, ws, &mut q, meas, w, tasks, &root_free, &quick);
    wrap_root_angles(model, &mut q, &roots, &rot_roots);
    Some(q)
}

/// First-frame global search: root-only fits (at most 30 iterations each) from several root
/// orientations, best one kept (the branch inside the coordinate ranges preferred). Each
/// start is [`grid_start`]'s: the default pose with the coordinate tasks' targets and the
/// rotational root coordinates at their default plus one combination of `global_starts`;
/// the root translations start at their defaults (not at the measured markers' centroid)
/// and reach the markers in the fit's steps of at most 0.2 m ([`trial_point`]).
fn global_start(model: &Model, ws: &mut IkWorkspace, f: &Frame, s: &IkSettings) -> Vec<f64> {
    let (meas, w, tasks) = (f.meas, f.w, f.tasks);
    let (roots, rot_roots, root_free) = root_search_coordinates(model);
    let (starts, n_combos) = start_grid(s, rot_roots.len());
    let mut best = model.default_q();
    let mut best_cost = f64::INFINITY;
    let quick = root_fit_settings(s);
    let mut q = vec![0.0; model.nq()];
    for combo in 0..n_combos {
        grid_start(model, tasks, &rot_roots, &starts, combo, &mut q);
        let (c, _) = solve_frame(model, ws, &mut q, meas, w, tasks, &root_free, &quick);
        // Prefer the branch inside the coordinate ranges.
        let outside = wrap_root_angles(model, &mut q, &roots, &rot_roots);
        let c = c * (1.0 + 1e-6) + 1e3 * outside;
        if c < best_cost {
            best_cost = c;
            best.copy_from_slice(&q);
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;
    use crate::spatial::Mat3;
    use nalgebra::{Rotation3, Unit};

    /// A random rotation and translation, and `n` random points within 0.2 m.
    fn rigid_case(seed: u64, n: usize) -> (Mat3, Vec3, Vec<Vec3>) {
        let mut rng = Rng::new(seed);
        let axis = Unit::new_normalize(Vec3::new(rng.normal(), rng.normal(), rng.normal()));
        let r = Rotation3::from_axis_angle(&axis, rng.range(-3.0, 3.0)).into_inner();
        let t = Vec3::new(rng.normal(), rng.normal(), rng.normal());
        let b = (0..n)
            .map(|_| {
                Vec3::new(
                    rng.range(-0.2, 0.2),
                    rng.range(-0.2, 0.2),
                    rng.range(-0.2, 0.2),
                )
            })
            .collect();
        (r, t, b)
    }

    #[test]
    fn rigid_fit_recovers_a_rigid_motion_and_refuses_collinear_points() {
        for seed in 0..20 {
            let n = 3 + (seed as usize % 4);
            let (r, t, b) = rigid_case(seed, n);
            let p: Vec<Vec3> = b.iter().map(|bi| r * bi + t).collect();
            let w: Vec<f64> = (0..n).map(|i| 1.0 + i as f64).collect();
            let (rf, tf, rms) = rigid_fit(&b, &p, &w).expect("fit");
            assert!(
                (rf - r).abs().max() < 1e-12,
                "seed {seed}: R off by {:e}",
                (rf - r).abs().max()
            );
            assert!(
                (tf - t).norm() < 1e-12,
                "seed {seed}: t off by {:e}",
                (tf - t).norm()
            );
            assert!(rms < 1e-12 && (rf.determinant() - 1.0).abs() < 1e-12);
        }
        // A mirror image of 4 non-coplanar points: the best proper rotation, not the mirror.
        let (r, t, b) = rigid_case(7, 4);
        let p: Vec<Vec3> = b
            .iter()
            .map(|bi| r * Vec3::new(-bi.x, bi.y, bi.z) + t)
            .collect();
        let (rf, _, rms) = rigid_fit(&b, &p, &[1.0; 4]).expect("fit");
        assert!(
            (rf.determinant() - 1.0).abs() < 1e-12 && rms > 1e-3,
            "rms {rms:e}"
        );
        // Collinear points leave the rotation about their line open.
        let line: Vec<Vec3> = (0..4)
            .map(|i| Vec3::new(0.1, 0.2, 0.3) * i as f64)
            .collect();
        assert!(rigid_fit(&line, &line, &[1.0; 4]).is_none());
        assert!(rigid_fit(&line[..2], &line[..2], &[1.0; 2]).is_none());
    }
}
