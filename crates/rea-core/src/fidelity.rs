//! The fidelity verdict (issue 12 point 2): after every solve, does the REA result still
//! track the measured motion? REA's output is residual-free by construction, so a result
//! that is not the subject's motion cannot be recognised downstream; this module says so.
//!
//! [`assess`] compares a [`ReaResult`] with the measured (filtered) coordinates and the
//! measured markers and returns a [`Fidelity`]: one [`Check`] per criterion, each `pass`,
//! `warn` or `fail` against the limits of [`FidelitySettings`] (`[rea.fidelity]` of the
//! CLI's `--config`, `fidelity={...}` in Python), and the verdict, the worst status.
//!
//! # Checks
//!
//! The names are a contract (`summary.json`, Python's `result.fidelity`, other tools read
//! them); they are the field names of [`FidelitySettings`]. Values here are SI (rad, m);
//! `summary.json` reports rotations in degrees and lengths in millimetres
//! ([`crate::pipeline::results::fidelity_json`]). A check that does not apply (no markers, no
//! estimated offset, no translational coordinate) is left out.
//!
//! | name | value |
//! | --- | --- |
//! | `marker_rms` | mean over frames of the per-frame RMS distance of the *tracked* markers (IK weight > 0), REA model vs measured (+ offset) |
//! | `marker_rms_increase` | `marker_rms` of REA minus the same of the measured (filtered IK) coordinates |
//! | `rotation_rms_change` | largest per-coordinate RMS of `q − q'` over rotational coordinates (root included) |
//! | `rotation_max_change` | largest `|q − q'|` over frames and rotational coordinates |
//! | `rotation_end_change` | largest `|q − q'|` at the first or last frame of the window |
//! | `translation_rms_change` | the same as `rotation_rms_change` for lengths: non-root translational coordinates, and the root segment's origin net of the estimated offset per world axis (`<root>_origin_x`, ...; the root translations themselves include the offset shift) |
//! | `translation_max_change` | the same for the largest change |
//! | `translation_end_change` | the same at the first or last frame |
//! | `offset_at_bound` | largest `|offset_k| / offset_bound_k` over the estimated offset components |
//! | `calibration_at_bound` | largest `|c_k| / calibration_bound_k` over the estimated force-plate calibration components (gain, tilt_x, tilt_z, torsion) |
//! | `optimizer_not_converged` | simulations used; flagged when the outer search stopped for any reason but its convergence test (evaluation or iteration budget, stall, cancel) |
//! | `diverged` | 1 when the final simulation diverged, else 0 |
//! | `residual_after` | largest `|residual|` left on the REA motion, N or Nm |
//!
//! Per-coordinate checks name the worst coordinate in [`Check::coordinate`] and list every
//! coordinate beyond the warn limit, worst first, in [`Check::coordinates`].
//! [`Fidelity::changes`] holds every coordinate's RMS, largest and end changes.

use serde::{Deserialize, Serialize};

pub mod consistency;
pub mod flight;
pub use consistency::{ReactionConsistency, reaction_consistency};
pub use flight::{FlightMomentum, flight_momentum};

use crate::data::Data;
use crate::error::{Error, Result};
use crate::kinematics::{forward_kinematics, segment_pose};
use crate::model::{CoordinateKind, Model, SegmentId};
use crate::optimize::Status as OptimizerStatus;
pub use crate::rea::settings::{FidelitySettings, Limits, Severity, Verdict};
use crate::rea::{CostKind, OptimizeMode, ReaResult, ReaSettings};
use crate::whole_body::root_translation_axes;

/// Units of a check's value and threshold (SI; `summary.json` converts rad and m).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Unit {
    Rad,
    M,
    /// N or Nm (residual forces and moments).
    NOrNm,
    /// A ratio (offset over its bound).
    Ratio,
    /// A count of simulations.
    Simulations,
    /// 1 when the condition holds, else 0.
    Flag,
}

/// One check of the verdict.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Check {
    /// Stable snake_case name (the module docs list them).
    pub name: &'static str,
    pub value: f64,
    /// The limit `value` was compared against: the fail limit when it fails, else the warn
    /// limit (for yes/no checks: the value above which the condition holds).
    pub threshold: f64,
    pub unit: Unit,
    pub status: Verdict,
    /// The worst coordinate (or `<root>_origin_<axis>`, marker set, offset component).
    pub coordinate: Option<String>,
    /// Every coordinate beyond the warn limit, worst first.
    pub coordinates: Vec<String>,
    /// Warn and fail limits of the check (equal for yes/no checks).
    pub limits: Limits,
    /// A human-readable note (e.g. the optimiser's status).
    pub detail: Option<String>,
}

/// One coordinate's (or root-origin axis') change from the measured motion over the window.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Change {
    /// Coordinate name, or `<root segment>_origin_<x|y|z>` (net of the offset).
    pub name: String,
    pub unit: Unit,
    /// RMS and largest |change| over the frames, rad or m (NaN if not finite somewhere).
    pub rms: f64,
    pub max: f64,
    /// Frame of the largest change.
    pub max_frame: usize,
    /// |change| at the first and the last frame.
    pub first: f64,
    pub last: f64,
}

/// The verdict on one result.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Fidelity {
    pub verdict: Verdict,
    pub checks: Vec<Check>,
    /// Every coordinate's change, in model order, then the root origin axes.
    pub changes: Vec<Change>,
    /// (n_markers) whether a marker is tracked (IK weight > 0); empty without markers.
    pub tracked_markers: Vec<bool>,
    /// (n_frames) the root segment's origin on the REA motion and on the measured motion
    /// plus the offset (m, world axes): the series behind the `<root>_origin_*` changes
    /// (empty when the root has no translational coordinate).
    #[serde(skip)]
    pub root_origin: Vec<[f64; 3]>,
    #[serde(skip)]
    pub root_origin_measured: Vec<[f64; 3]>,
    /// Whether the measured reactions and the measured motion agree at all
    /// ([`consistency`]); set by [`Fidelity::attach_consistency`], None without reactions.
    pub consistency: Option<ReactionConsistency>,
    /// The measured motion's angular momentum over each flight phase of the window
    /// ([`flight_momentum`]); set by [`Fidelity::attach_flight_momentum`], empty without
    /// flight.
    pub flight_momentum: Vec<FlightMomentum>,
}

impl Fidelity {
    /// Records `c` and, on a flagged root-origin translation check, says in its detail how
    /// much of the change the reactions themselves demand: no residual-free motion with the
    /// measured reactions can keep the centre of mass closer to the markers' than
    /// `c.measured` on that axis.
    pub fn attach_consistency(&mut self, c: ReactionConsistency) {
        for check in self
            .checks
            .iter_mut()
            .filter(|k| k.name == "translation_rms_change" && k.status != Verdict::Pass)
        {
            let Some(axis) = check
                .coordinate
                .as_deref()
                .and_then(|n| n.rsplit_once("_origin_"))
                .and_then(|(_, ax)| ["x", "y", "z"].iter().position(|a| *a == ax))
            else {
                continue;
            };
            let Some(need) = c.measured[axis] else {
                continue;
            };
            let note = format!(
                "the measured reactions imply a whole-body centre of mass {:.1} mm RMS from \
                 the measured motion's along {} (initial position and velocity fitted): a \
                 residual-free motion with these reactions cannot stay much closer{}",
                need * 1e3,
                ["x", "y", "z"][axis],
                if need >= 0.5 * check.value {
                    "; the markers and the reactions disagree (model mass distribution, plate \
                     calibration, marker placement)"
                } else {
                    ""
                }
            );
            check.detail = Some(match check.detail.take() {
                Some(d) => format!("{d}; {note}"),
                None => note,
            });
        }
        self.consistency = Some(c);
    }

    /// Records the flights' measured angular momentum (`flights`, frames of the result) and,
    /// on a flagged rotation check whose worst frame lies in a flight (`rotation_max_change`:
    /// the worst coordinate's largest change; `rotation_end_change`: the window's first or
    /// last frame, whichever is worse), says in its detail what the measured motion asks of
    /// a residual-free one there: its angular momentum about the centre of mass changes with
    /// no reaction to change it, so REA must turn the body (in the root rotations, which the
    /// frame step changes most cheaply) by about `end_drift`.
    pub fn attach_flight_momentum(&mut self, flights: Vec<FlightMomentum>, time: &[f64]) {
        for check in self.checks.iter_mut().filter(|k| {
            k.status != Verdict::Pass
                && matches!(k.name, "rotation_max_change" | "rotation_end_change")
        }) {
            let Some(change) = self
                .changes
                .iter()
                .find(|c| Some(&c.name) == check.coordinate.as_ref())
            else {
                continue;
            };
            let frame = if check.name == "rotation_max_change" {
                change.max_frame
            } else if change.last >= change.first {
                time.len().saturating_sub(1)
            } else {
                0
            };
            let Some(f) = flights
                .iter()
                .find(|f| f.frames[0] <= frame && frame <= f.frames[1])
            else {
                continue;
            };
            let note = flight_note(f, time.get(frame).copied());
            check.detail = Some(match check.detail.take() {
                Some(d) => format!("{d}; {note}"),
                None => note,
            });
        }
        self.flight_momentum = flights;
    }

    /// The checks that are not `pass`.
    pub fn flagged(&self) -> impl Iterator<Item = &Check> {
        self.checks.iter().filter(|c| c.status != Verdict::Pass)
    }

    /// The checks with a given status.
    pub fn with_status(&self, s: Verdict) -> impl Iterator<Item = &Check> {
        self.checks.iter().filter(move |c| c.status == s)
    }
}

/// What a flight's measured angular momentum asks of a residual-free motion, for a check's
/// detail (the world axis of the largest end drift).
fn flight_note(f: &FlightMomentum, t: Option<f64>) -> String {
    let a = (0..3)
        .max_by(|&i, &j| f.end_drift[i].abs().total_cmp(&f.end_drift[j].abs()))
        .unwrap_or(1);
    let at = t.map_or(String::new(), |t| format!("t = {t:.3} s is "));
    format!(
        "{at}in the flight {:.3}-{:.3} s, where no reaction acts and the whole-body angular \
         momentum cannot change; the measured motion's angular momentum about its centre of \
         mass changes there by {:.2} kg m²/s about world {} (a moment of up to {:.0} N m with \
         nothing to apply it): a residual-free motion leaving with the measured momentum \
         turns {:.1} deg away from the measurement by the flight's end, one whose take-off \
         momentum suited the whole flight could stay within {:.1} deg RMS; REA's take-off \
         momentum comes from the stance before (its frame step looks at one instant), and \
         its frame step puts the turn into the root rotations, which it changes most \
         cheaply (root_rotation_acceleration_sd)",
        f.time[0],
        f.time[1],
        f.change[a],
        ["x", "y", "z"][a],
        f.moment_max[a],
        f.end_drift[a].abs().to_degrees(),
        f.misfit_rms[a].to_degrees(),
    )
}

/// The segment carried by the first root joint (the pelvis of a gait model).
pub(crate) fn root_segment(model: &Model) -> SegmentId {
    model
        .joints()
        .iter()
        .find(|j| j.parent.is_none())
        .map(|j| j.child)
        .unwrap_or(SegmentId(0))
}

/// RMS, largest (with frame), first and last of |d|; NaN anywhere makes rms and max NaN.
fn stats(d: impl Iterator<Item = f64>) -> (f64, f64, usize, f64, f64) {
    let (mut ss, mut n, mut max, mut at, mut first, mut last) =
        (0.0, 0usize, 0.0f64, 0usize, f64::NAN, f64::NAN);
    for (k, v) in d.enumerate() {
        let a = v.abs();
        if k == 0 {
            first = a;
        }
        last = a;
        ss += a * a;
        n += 1;
        if !a.is_finite() {
            max = f64::NAN;
            at = k;
        } else if a > max {
            max = a;
            at = k;
        }
    }
    let rms = if n == 0 { 0.0 } else { (ss / n as f64).sqrt() };
    (rms, max, at, first, last)
}

/// Mean over frames of the per-frame RMS of the finite errors of the tracked markers
/// (`errors` n_frames x n_markers); frames without such a marker are skipped; None if
/// there is none at all.
pub fn tracked_marker_rms(errors: &[f64], tracked: &[bool]) -> Option<(f64, f64)> {
    let nm = tracked.len();
    if nm == 0 || errors.is_empty() {
        return None;
    }
    let (mut sum, mut frames, mut max) = (0.0, 0usize, 0.0f64);
    for row in errors.chunks(nm) {
        let (mut ss, mut n) = (0.0, 0usize);
        for (e, t) in row.iter().zip(tracked) {
            if *t && e.is_finite() {
                ss += e * e;
                n += 1;
                max = max.max(*e);
            }
        }
        if n > 0 {
            sum += (ss / n as f64).sqrt();
            frames += 1;
        }
    }
    (frames > 0).then(|| (sum / frames as f64, max))
}

/// A measured check from per-item values (name, value): worst item named, the items beyond
/// the warn limit listed.
fn worst_of(name: &'static str, unit: Unit, limits: Limits, items: &[(String, f64)]) -> Check {
    let key = |v: f64| if v.is_nan() { f64::INFINITY } else { v };
    let mut sorted: Vec<&(String, f64)> = items.iter().collect();
    sorted.sort_by(|a, b| key(b.1).total_cmp(&key(a.1)));
    let (coordinate, value) = sorted
        .first()
        .map(|(n, v)| (Some(n.clone()), *v))
        .unwrap_or((None, 0.0));
    let (status, threshold) = limits.judge(value);
    Check {
        name,
        value,
        threshold,
        unit,
        status,
        coordinate,
        coordinates: sorted
            .iter()
            .filter(|(_, v)| limits.judge(*v).0 != Verdict::Pass)
            .map(|(n, _)| n.clone())
            .collect(),
        limits,
        detail: None,
    }
}

fn flag_check(
    name: &'static str,
    value: f64,
    threshold: f64,
    unit: Unit,
    flagged: bool,
    severity: Severity,
) -> Check {
    Check {
        name,
        value,
        threshold,
        unit,
        status: severity.verdict(flagged),
        coordinate: None,
        coordinates: Vec::new(),
        limits: Limits::new(threshold, threshold),
        detail: None,
    }
}

/// Judges `result` against the measured coordinates `measured_q` (n_frames x nq, the
/// filtered coordinates REA tracked, on the result's frames) and the tracked markers
/// (`tracked`, one per model marker: IK weight > 0; ignored without markers). `settings`
/// are the REA settings of the solve (offset bounds, cost, evaluation budget, and the
/// limits in `settings.fidelity`).
pub fn assess(
    model: &Model,
    measured_q: &[f64],
    tracked: &[bool],
    result: &ReaResult,
    settings: &ReaSettings,
) -> Result<Fidelity> {
    let limits = &settings.fidelity;
    limits.validate()?;
    check_shapes(model, measured_q, tracked, result)?;
    let has_markers = !result.marker_errors.is_empty();
    let (mut changes, root_translations) = coordinate_changes(model, measured_q, result);
    let (root_origin, root_origin_measured) = if root_translations && !result.time.is_empty() {
        root_origin_changes(model, measured_q, result, &mut changes)
    } else {
        (Vec::new(), Vec::new())
    };
    let tracked_markers = if has_markers {
        tracked.to_vec()
    } else {
        Vec::new()
    };
    let mut checks = Vec::new();
    if has_markers && tracked.iter().any(|t| *t) {
        marker_checks(result, tracked, limits, &mut checks);
    }
    coordinate_checks(&changes, result, limits, &mut checks);
    let use_markers = has_markers && settings.cost != CostKind::Coordinates;
    if use_markers && settings.estimate_offset && settings.optimize != OptimizeMode::None {
        checks.extend(offset_check(result, settings));
    }
    if !result.contacts.is_empty() && settings.optimize != OptimizeMode::None {
        checks.extend(calibration_check(result, settings));
    }
    checks.push(optimizer_check(result, settings));
    checks.push(divergence_check(result, limits));
    checks.push(residual_check(result, limits));
    let verdict = checks
        .iter()
        .map(|c| c.status)
        .max()
        .unwrap_or(Verdict::Pass);
    Ok(Fidelity {
        verdict,
        checks,
        changes,
        tracked_markers,
        root_origin,
        root_origin_measured,
        consistency: None,
        flight_momentum: Vec::new(),
    })
}

/// The measured and REA coordinates have n_frames x nq entries, and (with markers) the
/// tracked flags one per model marker and the marker errors n_frames x n_markers.
fn check_shapes(
    model: &Model,
    measured_q: &[f64],
    tracked: &[bool],
    result: &ReaResult,
) -> Result<()> {
    let nq = model.nq();
    let nf = result.time.len();
    if measured_q.len() != nf * nq || result.q.len() != nf * nq {
        return Err(Error::shape(
            "fidelity: measured and REA coordinates",
            format!("{nf} frames x {nq} coordinates = {}", nf * nq),
            format!("{} and {}", measured_q.len(), result.q.len()),
        ));
    }
    let nm = model.n_markers();
    let has_markers = !result.marker_errors.is_empty();
    if has_markers
        && (tracked.len() != nm
            || result.marker_errors.len() != nf * nm
            || result.marker_errors_before.len() != nf * nm)
    {
        return Err(Error::shape(
            "fidelity: tracked markers and marker errors",
            format!("{nm} markers, {nf} x {nm} errors"),
            format!(
                "{} markers, {} and {} errors",
                tracked.len(),
                result.marker_errors.len(),
                result.marker_errors_before.len()
            ),
        ));
    }
    Ok(())
}

/// The change `q − q'` of every coordinate but the root translations (replaced by the
/// root origin net of the offset, [`root_origin_changes`]), and whether the model has root
/// translations.
fn coordinate_changes(
    model: &Model,
    measured_q: &[f64],
    result: &ReaResult,
) -> (Vec<Change>, bool) {
    let nq = model.nq();
    let nf = result.time.len();
    let roots = model.root_coordinates();
    let mut changes = Vec::with_capacity(nq + 3);
    let mut root_translations = false;
    for (i, c) in model.coordinates().iter().enumerate() {
        if c.kind == CoordinateKind::Translational && roots.contains(&i) {
            root_translations = true;
            continue;
        }
        let (rms, max, max_frame, first, last) =
            stats((0..nf).map(|k| result.q[k * nq + i] - measured_q[k * nq + i]));
        changes.push(Change {
            name: c.name.clone(),
            unit: match c.kind {
                CoordinateKind::Rotational => Unit::Rad,
                CoordinateKind::Translational => Unit::M,
            },
            rms,
            max,
            max_frame,
            first,
            last,
        });
    }
    (changes, root_translations)
}

/// The root segment's origin on the REA motion and on the measured motion plus each
/// solved segment's offset, per frame (world axes, m), with their changes per axis
/// (`<root>_origin_x`, ...) appended to `changes`. Needs at least one frame.
fn root_origin_changes(
    model: &Model,
    measured_q: &[f64],
    result: &ReaResult,
    changes: &mut Vec<Change>,
) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
    let nq = model.nq();
    let nf = result.time.len();
    let (mut root_origin, mut root_origin_measured) = (Vec::new(), Vec::new());
    let root = root_segment(model);
    // Each separately solved segment has its own offset.
    let mut offset = vec![result.offset; nf];
    for s in &result.segments {
        for o in offset
            .iter_mut()
            .take(s.frames[1].min(nf - 1) + 1)
            .skip(s.frames[0])
        {
            *o = s.offset;
        }
    }
    let mut data = Data::new(model);
    for k in 0..nf {
        let rows = k * nq..(k + 1) * nq;
        forward_kinematics(model, &mut data, &measured_q[rows.clone()]);
        let p0 = segment_pose(model, &data, root).trans;
        // The root follows the offset only along the world axes it can translate (all of
        // them unless it has fewer than six free directions, e.g. a planar pelvis).
        let follows = root_translation_axes(model, &data, p0);
        forward_kinematics(model, &mut data, &result.q[rows]);
        let p1 = segment_pose(model, &data, root).trans;
        root_origin.push([p1[0], p1[1], p1[2]]);
        root_origin_measured.push([
            p0[0] + follows[0] * offset[k][0],
            p0[1] + follows[1] * offset[k][1],
            p0[2] + follows[2] * offset[k][2],
        ]);
    }
    let seg = &model.segments()[root.0].name;
    for (a, ax) in ["x", "y", "z"].iter().enumerate() {
        let (rms, max, max_frame, first, last) =
            stats((0..nf).map(|k| root_origin[k][a] - root_origin_measured[k][a]));
        changes.push(Change {
            name: format!("{seg}_origin_{ax}"),
            unit: Unit::M,
            rms,
            max,
            max_frame,
            first,
            last,
        });
    }
    (root_origin, root_origin_measured)
}

/// `marker_rms` and `marker_rms_increase` of the tracked markers (when they have data).
fn marker_checks(
    result: &ReaResult,
    tracked: &[bool],
    limits: &FidelitySettings,
    checks: &mut Vec<Check>,
) {
    let rea = tracked_marker_rms(&result.marker_errors, tracked).map(|v| v.0);
    let ik = tracked_marker_rms(&result.marker_errors_before, tracked).map(|v| v.0);
    let Some(rea) = rea else {
        return;
    };
    let mut c = worst_of(
        "marker_rms",
        Unit::M,
        limits.marker_rms,
        &[("tracked markers".into(), rea)],
    );
    c.coordinate = None;
    c.coordinates.clear();
    checks.push(c);
    if let Some(ik) = ik {
        let mut c = worst_of(
            "marker_rms_increase",
            Unit::M,
            limits.marker_rms_increase,
            &[("tracked markers".into(), rea - ik)],
        );
        c.coordinate = None;
        c.coordinates.clear();
        c.detail = Some(format!(
            "REA {:.1} mm vs the measured coordinates' {:.1} mm",
            rea * 1e3,
            ik * 1e3
        ));
        checks.push(c);
    }
}

/// The RMS, largest and end changes of the rotational and of the translational
/// coordinates (a kind the model lacks is left out).
fn coordinate_checks(
    changes: &[Change],
    result: &ReaResult,
    limits: &FidelitySettings,
    checks: &mut Vec<Check>,
) {
    for (unit, names) in [
        (
            Unit::Rad,
            [
                "rotation_rms_change",
                "rotation_max_change",
                "rotation_end_change",
            ],
        ),
        (
            Unit::M,
            [
                "translation_rms_change",
                "translation_max_change",
                "translation_end_change",
            ],
        ),
    ] {
        let of_kind: Vec<&Change> = changes.iter().filter(|c| c.unit == unit).collect();
        if of_kind.is_empty() {
            continue;
        }
        let (l_rms, l_max, l_end) = if unit == Unit::Rad {
            (
                limits.rotation_rms_change,
                limits.rotation_max_change,
                limits.rotation_end_change,
            )
        } else {
            (
                limits.translation_rms_change,
                limits.translation_max_change,
                limits.translation_end_change,
            )
        };
        let items = |f: &dyn Fn(&Change) -> f64| -> Vec<(String, f64)> {
            of_kind.iter().map(|c| (c.name.clone(), f(c))).collect()
        };
        checks.push(worst_of(names[0], unit, l_rms, &items(&|c| c.rms)));
        let mut max = worst_of(names[1], unit, l_max, &items(&|c| c.max));
        if let (Some(name), Some(t)) = (
            max.coordinate.as_ref(),
            of_kind
                .iter()
                .find(|c| Some(&c.name) == max.coordinate.as_ref())
                .and_then(|c| result.time.get(c.max_frame)),
        ) {
            max.detail = Some(format!("{name} at t = {t:.3} s"));
        }
        checks.push(max);
        let mut end = worst_of(names[2], unit, l_end, &items(&|c| c.first.max(c.last)));
        if let Some(c) = of_kind
            .iter()
            .find(|c| Some(&c.name) == end.coordinate.as_ref())
        {
            end.detail = Some(format!(
                "{}: {} at the first frame, {} at the last",
                c.name,
                fmt_si(c.first, unit),
                fmt_si(c.last, unit)
            ));
        }
        checks.push(end);
    }
}

/// The component nearest its bound over per-segment values: `(|v_k| / bound_k, k, v_k)`,
/// over the components with a bound > 0 (`None` when none has one).
fn nearest_bound<const N: usize>(
    values: &[[f64; N]],
    bounds: &[f64; N],
) -> Option<(f64, usize, f64)> {
    let mut worst: Option<(f64, usize, f64)> = None;
    for v in values {
        for k in 0..N {
            if bounds[k] > 0.0 {
                let r = v[k].abs() / bounds[k];
                if worst.is_none_or(|w| r > w.0) {
                    worst = Some((r, k, v[k]));
                }
            }
        }
    }
    worst
}

/// A check flagged when a searched component is at its bound (`ratio` of its value to the
/// bound): the search clamps at the bound, so 0.1 % below it counts as at it.
fn bound_check(name: &'static str, ratio: f64, severity: Severity) -> Check {
    let at = 1.0 - 1e-3;
    flag_check(name, ratio, at, Unit::Ratio, ratio >= at, severity)
}

/// `offset_at_bound`: the estimated offset component nearest its bound, over the solved
/// segments (`None` when no component has a bound).
fn offset_check(result: &ReaResult, settings: &ReaSettings) -> Option<Check> {
    let offsets: Vec<[f64; 3]> = if result.segments.is_empty() {
        vec![result.offset]
    } else {
        result.segments.iter().map(|s| s.offset).collect()
    };
    let (ratio, k, value) = nearest_bound(&offsets, &settings.offset_bound)?;
    let mut c = bound_check("offset_at_bound", ratio, settings.fidelity.offset_at_bound);
    let ax = ["x", "y", "z"][k];
    c.coordinate = Some(format!("offset_{ax}"));
    c.detail = Some(format!(
        "offset {ax} {:.1} mm, bound {:.1} mm",
        value * 1e3,
        settings.offset_bound[k] * 1e3
    ));
    Some(c)
}

/// `calibration_at_bound`: the estimated force-plate calibration component nearest its
/// bound, over the solved segments (`None` when no component has a bound).
fn calibration_check(result: &ReaResult, settings: &ReaSettings) -> Option<Check> {
    const NAMES: [&str; 4] = ["gain", "tilt_x", "tilt_z", "torsion"];
    let calibrations: Vec<[f64; 4]> = if result.segments.is_empty() {
        vec![result.plate_calibration.as_array()]
    } else {
        result
            .segments
            .iter()
            .map(|s| s.plate_calibration.as_array())
            .collect()
    };
    let (ratio, k, value) = nearest_bound(&calibrations, &settings.calibration_bound)?;
    let mut c = bound_check(
        "calibration_at_bound",
        ratio,
        settings.fidelity.calibration_at_bound,
    );
    c.coordinate = Some(format!("calibration_{}", NAMES[k]));
    let (unit, scale) = match k {
        0 => ("", 1.0),
        1 | 2 => (" deg", 180.0 / std::f64::consts::PI),
        _ => (" mm", 1e3),
    };
    c.detail = Some(format!(
        "plate calibration {} {:.3}{unit}, bound {:.3}{unit}",
        NAMES[k],
        value * scale,
        settings.calibration_bound[k] * scale
    ));
    Some(c)
}

/// `optimizer_not_converged`: the outer search stopped for another reason than its
/// convergence test.
fn optimizer_check(result: &ReaResult, settings: &ReaSettings) -> Check {
    let o = &result.optimizer;
    let mut c = flag_check(
        "optimizer_not_converged",
        o.evaluations as f64,
        settings.max_evaluations as f64,
        Unit::Simulations,
        o.status != OptimizerStatus::Converged,
        settings.fidelity.optimizer_not_converged,
    );
    c.detail = Some(format!(
        "{:?} after {} simulations (budget {})",
        o.status, o.evaluations, settings.max_evaluations
    ));
    c
}

/// `diverged`: the final simulation left the divergence bound.
fn divergence_check(result: &ReaResult, limits: &FidelitySettings) -> Check {
    let mut c = flag_check(
        "diverged",
        if result.diverged_at.is_some() {
            1.0
        } else {
            0.0
        },
        0.5,
        Unit::Flag,
        result.diverged_at.is_some(),
        limits.diverged,
    );
    if let Some(d) = result.diverged_at {
        c.detail = Some(match result.time.get(d) {
            Some(t) => format!("at frame {d} (t = {t:.3} s)"),
            None => format!("at frame {d}"),
        });
    }
    c
}

/// `residual_after`: the largest residual left on the REA motion (NaN if any is not
/// finite).
fn residual_check(result: &ReaResult, limits: &FidelitySettings) -> Check {
    let worst = result.residual_after.iter().flatten().fold(0.0f64, |m, v| {
        if m.is_nan() || !v.is_finite() {
            f64::NAN
        } else {
            m.max(v.abs())
        }
    });
    let (status, threshold) = limits.residual_after.judge(worst);
    Check {
        name: "residual_after",
        value: worst,
        threshold,
        unit: Unit::NOrNm,
        status,
        coordinate: None,
        coordinates: Vec::new(),
        limits: limits.residual_after,
        detail: None,
    }
}

/// A value with its unit for messages (deg and mm).
fn fmt_si(v: f64, unit: Unit) -> String {
    match unit {
        Unit::Rad => format!("{:.2} deg", v.to_degrees()),
        Unit::M => format!("{:.1} mm", v * 1e3),
        _ => format!("{v:.3e}"),
    }
}

#[cfg(test)]
mod tests;
