//! Frames of the window where no measured contact is on, and what the body does there
//! (issue 13 point 9). Two different things give a frame no reaction:
//! - **flight** (running, jumping): nothing touches the ground, the whole-body centre of
//!   mass falls with gravity, and REA's ballistic motion is the right one;
//! - **support off the plates**: a foot stands on the floor beside the plates (or on a plate
//!   that was not recorded); the body is held up, so the measured centre of mass does not
//!   fall, and REA, which has no reaction to give, cannot track it there.
//!
//! They are told apart by the measured motion itself: the mean vertical acceleration of the
//! whole-body centre of mass over the run of frames (the change of its velocity from the
//! frame before the run to the frame after, from the filtered coordinates and their spline
//! derivatives). A free fall has `-g`; a supported body averages about 0 over a stance
//! (its vertical acceleration oscillates around 0 in walking and is positive in a running
//! stance). The run is flight when the mean is below `-g / 2`, the midpoint (rea's choice:
//! with the default 6 Hz filter the 0.1 s flights of the synthetic spring-mass run measure
//! -0.94 g and -0.96 g, a stance without its reaction +1.0 g, tests/rust/flight.rs; BMClab's
//! running trial -1.09 g and -0.77 g).
//!
//! A run can hold both: a flight that ends on the floor beside the plates (BMClab's trial,
//! ~0.755 s). Each run is first cut where the motion changes (`split_by_fall`: the frames'
//! own vertical accelerations against `-g / 2`, parts shorter than [`MIN_PART_SECONDS`]
//! joined to a neighbour), and each part is then judged as above. With the default window
//! (the whole trial), parts of support without a reaction at the trial's two ends are left
//! out of the analysed window ([`trim_unsupported_ends`]); its warning names the spans left
//! out, each with its mean vertical acceleration as a whole, not the parts they were cut
//! into (where the markers are poor those parts are noise).
//!
//! A run shorter than [`EDGE_SECONDS`] that touches the first or last frame of the trial
//! cannot be judged so: there is no frame before (or after) it and the filter's end effects
//! dominate the velocity change over so short a span (BMClab's trial starts in a 0.053 s
//! flight that measures -0.40 g). It is classified as the trial's other runs are: flight when
//! any run away from the trial's ends is flight (a running trial), else support. A part cut
//! off a longer run by `split_by_fall` is judged by its own motion: the cut is that evidence.

use crate::com::momentum;
use crate::contact::GroundReaction;
use crate::data::Data;
use crate::kinematics::forward_kinematics_velocity;
use crate::model::Model;

/// A run of frames with no contact on: `[first, last]` (inclusive indices into the marker
/// frames, clipped to the window) and the mean vertical acceleration of the measured centre
/// of mass over the whole run (in the trial, not only in the window), m/s² along the upward
/// vertical (against gravity).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NoContactRun {
    pub frames: [usize; 2],
    pub mean_vertical_acceleration: f64,
}

/// The window's runs of frames with no contact on, split into flight and support off the
/// plates (see the module docs).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct NoContact {
    /// Runs where the measured centre of mass falls freely (flight).
    pub flight: Vec<NoContactRun>,
    /// Runs where the body is held up although no reaction is measured.
    pub supported: Vec<NoContactRun>,
}

/// The runs of frames `a..=b` with no contact on, classified by the measured motion
/// (`q`, `qd`: the filtered coordinates and their derivatives, n_frames x nq, whole trial).
pub fn no_contact_runs(
    model: &Model,
    contacts: &[GroundReaction],
    time: &[f64],
    (q, qd): (&[f64], &[f64]),
    (a, b): (usize, usize),
) -> NoContact {
    let nf = time.len();
    let mut out = NoContact::default();
    if nf == 0 {
        return out;
    }
    let mut data = Data::new(model);
    let falls = -0.5 * model.gravity().norm();
    let mut runs: Vec<([usize; 2], f64, bool)> = Vec::new();
    for run in runs_without_contact(contacts, 0, nf - 1) {
        let parts = split_by_fall(model, &mut data, time, (q, qd), run, falls);
        let split = parts.len() > 1;
        for [f0, f1] in parts {
            let mean = mean_vertical_acceleration(model, &mut data, time, (q, qd), [f0, f1]);
            let at_end = f0 == 0 || f1 == nf - 1;
            let judged = split || !(at_end && time[f1] - time[f0] < EDGE_SECONDS);
            runs.push(([f0, f1], mean, judged));
        }
    }
    let running = runs
        .iter()
        .any(|(_, mean, judged)| *judged && *mean < falls);
    for ([f0, f1], mean, judged) in runs {
        if f1 < a || f0 > b {
            continue;
        }
        let run = NoContactRun {
            frames: [f0.max(a), f1.min(b)],
            mean_vertical_acceleration: mean,
        };
        if (judged && mean < falls) || (!judged && running) {
            out.flight.push(run);
        } else {
            out.supported.push(run);
        }
    }
    out
}

/// Runs at the trial's ends shorter than this are not judged by their own motion (see the
/// module docs), s: a running flight's length (0.1 s at 2.7 m/s, the synthetic run's and
/// BMClab's).
pub const EDGE_SECONDS: f64 = 0.1;

/// [`no_contact_runs`] of the window `a..=b` as the pipeline keeps them: the flight runs and
/// the supported ones as `[first, last]` frames, each kind with its warning in `warnings`.
pub fn window_runs(
    model: &Model,
    contacts: &[GroundReaction],
    time: &[f64],
    motion: (&[f64], &[f64]),
    window: (usize, usize),
    warnings: &mut Vec<String>,
) -> (Vec<[usize; 2]>, Vec<[usize; 2]>) {
    let runs = no_contact_runs(model, contacts, time, motion, window);
    if !runs.flight.is_empty() {
        warnings.push(flight_warning(&runs.flight, time, window));
    }
    if !runs.supported.is_empty() {
        warnings.push(supported_warning(&runs.supported, time, window));
    }
    let frames = |r: &[NoContactRun]| r.iter().map(|r| r.frames).collect();
    (frames(&runs.flight), frames(&runs.supported))
}

/// The whole trial `(a, b)` without the runs at its two ends where the body is supported
/// although no reaction is measured (a walking trial's steps before and after the plates, a
/// run that lands beside them), with a warning naming what was left out; `(a, b)` itself when
/// there is none, or when less than [`MIN_TRIMMED_FRAMES`] would be left (the warnings of
/// [`window_runs`] then say what is wrong).
///
/// Why: no residual-free motion with the measured reactions can track those frames (REA's body
/// falls there: BMClab's running trial failed its fidelity checks, pelvis_rotation 5.5 deg at
/// the last frame, from 0.04 s of unmeasured landing), and the frames the plates explain are
/// what a user who asks for "the whole trial" can have. An explicit window (`--start/--end`)
/// is kept as asked, with the warning and the fidelity checks.
pub fn trim_unsupported_ends(
    model: &Model,
    contacts: &[GroundReaction],
    time: &[f64],
    motion: (&[f64], &[f64]),
    (a, b): (usize, usize),
    warnings: &mut Vec<String>,
) -> (usize, usize) {
    let runs = no_contact_runs(model, contacts, time, motion, (a, b));
    // The parts of the runs in time order, true = supported.
    let mut parts: Vec<(NoContactRun, bool)> = runs
        .flight
        .iter()
        .map(|r| (*r, false))
        .chain(runs.supported.iter().map(|r| (*r, true)))
        .collect();
    parts.sort_by_key(|(r, _)| r.frames[0]);
    // The parts that touch the trial's start (end) without a contact frame between: a long
    // walk off the plates can hold a short part taken for flight (a gap in the markers), and
    // everything up to (from) its last (first) supported part goes.
    let chain = |it: &mut dyn Iterator<Item = &(NoContactRun, bool)>, from_start: bool| {
        let mut edge = if from_start { a } else { b };
        let mut out = Vec::new();
        for (r, supported) in it {
            let touches = if from_start {
                r.frames[0] == edge
            } else {
                r.frames[1] == edge
            };
            if !touches {
                break;
            }
            out.push((*r, *supported));
            edge = if from_start {
                r.frames[1] + 1
            } else {
                r.frames[0].saturating_sub(1)
            };
        }
        let last_supported = out.iter().rposition(|(_, s)| *s);
        out.truncate(last_supported.map_or(0, |i| i + 1));
        out
    };
    let head = chain(&mut parts.iter(), true);
    let tail = chain(&mut parts.iter().rev(), false);
    let a1 = head.last().map_or(a, |(r, _)| r.frames[1] + 1);
    let b1 = tail
        .last()
        .map_or(b, |(r, _)| r.frames[0].saturating_sub(1));
    if !head.iter().chain(&tail).any(|(_, s)| *s) || b1 < a1 + MIN_TRIMMED_FRAMES - 1 {
        return (a, b);
    }
    // Each span left out is described as a whole: its parts, split where the measured
    // motion changes, are noise where the markers are poor (BTS' walk off the plates, 52 % of
    // its marker samples missing: parts of 0.03-0.09 s at -82 to +71 m/s²), and what matters
    // is which frames go and why.
    let mut data = Data::new(model);
    let spans: Vec<NoContactRun> = [(a < a1).then(|| [a, a1 - 1]), (b1 < b).then(|| [b1 + 1, b])]
        .into_iter()
        .flatten()
        .map(|frames| NoContactRun {
            frames,
            mean_vertical_acceleration: mean_vertical_acceleration(
                model, &mut data, time, motion, frames,
            ),
        })
        .collect();
    warnings.push(format!(
        "the analysed window is {:.3}-{:.3} s, not the whole trial ({:.3}-{:.3} s): left out {}, where no reaction is measured and the body is supported (mean vertical acceleration of the measured centre of mass over {}: {}, where a flight has -{:.1} m/s²; a foot on the floor off the plates, or a plate not recorded): no residual-free motion with the measured reactions can track those frames; give --start/--end to analyse them anyway",
        time[a1],
        time[b1],
        time[a],
        time[b],
        intervals(&spans, time).replace(", ", " and "),
        if spans.len() == 1 { "it" } else { "each" },
        accelerations(&spans),
        model.gravity().norm(),
    ));
    (a1, b1)
}

/// The fewest frames [`trim_unsupported_ends`] leaves; with fewer the trial is kept whole.
pub const MIN_TRIMMED_FRAMES: usize = 6;

/// Runs of frames `a..=b` where no contact is on, as inclusive `[first, last]`.
fn runs_without_contact(contacts: &[GroundReaction], a: usize, b: usize) -> Vec<[usize; 2]> {
    let mut out: Vec<[usize; 2]> = Vec::new();
    for k in a..=b {
        if contacts
            .iter()
            .any(|c| c.on.get(k).copied().unwrap_or(false))
        {
            continue;
        }
        match out.last_mut() {
            Some(last) if last[1] + 1 == k => last[1] = k,
            _ => out.push([k, k]),
        }
    }
    out
}

/// Mean upward acceleration of the whole-body centre of mass over frames `f0..=f1`: the
/// change of its velocity from the frame before the run to the frame after (the run's own
/// ends at the trial's ends), over the time between, widened to at least two frame steps.
fn mean_vertical_acceleration(
    model: &Model,
    data: &mut Data,
    time: &[f64],
    motion: (&[f64], &[f64]),
    [f0, f1]: [usize; 2],
) -> f64 {
    let nf = time.len();
    if nf < 2 || model.total_mass() <= 0.0 || model.gravity().norm() <= 0.0 {
        return 0.0;
    }
    let (mut k0, mut k1) = (f0.saturating_sub(1), (f1 + 1).min(nf - 1));
    if k1 - k0 < 2 {
        k0 = k0.saturating_sub(1);
        k1 = (k1 + 1).min(nf - 1);
    }
    let dt = time[k1] - time[k0];
    if dt <= 0.0 {
        return 0.0;
    }
    (vertical_speed(model, data, motion, k1) - vertical_speed(model, data, motion, k0)) / dt
}

/// Upward speed of the measured whole-body centre of mass at frame `k`, m/s (0 for a
/// massless or weightless model).
fn vertical_speed(model: &Model, data: &mut Data, (q, qd): (&[f64], &[f64]), k: usize) -> f64 {
    let (mass, gn) = (model.total_mass(), model.gravity().norm());
    if mass <= 0.0 || gn <= 0.0 {
        return 0.0;
    }
    let nq = model.nq();
    let up = -model.gravity() / gn;
    forward_kinematics_velocity(
        model,
        data,
        &q[k * nq..(k + 1) * nq],
        &qd[k * nq..(k + 1) * nq],
    );
    momentum(model, data).f.dot(&up) / mass
}

/// Parts of a run shorter than this are not split off it, s: a change of the motion inside
/// a run (a flight that ends on the floor off the plates, BMClab's trial at ~0.755 s) lasts
/// at least a few frames, while the filtered acceleration of a free fall crosses the `-g / 2`
/// line for a frame or two at the run's edges (the filter smears the touchdown's jump over
/// about a quarter of its period: 17 ms at 15 Hz, 42 ms at 6 Hz). 0.03 s is rea's choice:
/// two 60 Hz frames, four at 150 Hz.
pub const MIN_PART_SECONDS: f64 = 0.03;

/// The run `[f0, f1]` cut where the measured motion changes between falling freely and being
/// held up, as consecutive `[first, last]` parts (the run itself when it does not change).
/// Each frame is labelled by the centre of mass's vertical acceleration there (central
/// differences of its vertical speed; below `falls` is falling); consecutive frames of one
/// label form a part, and parts shorter than [`MIN_PART_SECONDS`] join the part before them
/// (the one after, at the run's start), the shortest first.
fn split_by_fall(
    model: &Model,
    data: &mut Data,
    time: &[f64],
    motion: (&[f64], &[f64]),
    [f0, f1]: [usize; 2],
    falls: f64,
) -> Vec<[usize; 2]> {
    let nf = time.len();
    if f1 < f0 + 2 || nf < 3 {
        return vec![[f0, f1]];
    }
    let (lo, hi) = (f0.saturating_sub(1), (f1 + 1).min(nf - 1));
    let speed: Vec<f64> = (lo..=hi)
        .map(|k| vertical_speed(model, data, motion, k))
        .collect();
    let falling = |k: usize| {
        let (k0, k1) = (k.saturating_sub(1).max(lo), (k + 1).min(hi));
        (speed[k1 - lo] - speed[k0 - lo]) / (time[k1] - time[k0]) < falls
    };
    let mut parts = coalesce((f0..=f1).map(|k| ([k, k], falling(k))));
    let step = (time[hi] - time[lo]) / (hi - lo) as f64;
    let seconds = |p: &[usize; 2]| (p[1] - p[0] + 1) as f64 * step;
    while parts.len() > 1 {
        let (i, shortest) = parts
            .iter()
            .enumerate()
            .map(|(i, (p, _))| (i, seconds(p)))
            .fold((0, f64::INFINITY), |m, x| if x.1 < m.1 { x } else { m });
        if shortest >= MIN_PART_SECONDS - 1e-9 {
            break;
        }
        let (p, _) = parts.remove(i);
        let into = if i == 0 { 0 } else { i - 1 };
        let q = &mut parts[into].0;
        (q[0], q[1]) = (q[0].min(p[0]), q[1].max(p[1]));
        // Neighbours of one label left adjacent by the merge become one part.
        parts = coalesce(parts);
    }
    parts.into_iter().map(|(p, _)| p).collect()
}

/// Consecutive `[first, last]` parts in time order with their labels, adjacent parts of one
/// label joined.
fn coalesce(parts: impl IntoIterator<Item = ([usize; 2], bool)>) -> Vec<([usize; 2], bool)> {
    let mut out: Vec<([usize; 2], bool)> = Vec::new();
    for (p, l) in parts {
        match out.last_mut() {
            Some((m, ml)) if *ml == l => m[1] = p[1],
            _ => out.push((p, l)),
        }
    }
    out
}

/// The warning for the flight runs of the window `a..=b`.
pub fn flight_warning(flight: &[NoContactRun], time: &[f64], (a, b): (usize, usize)) -> String {
    let n = frames(flight);
    let mut msg = format!(
        "{n} of the window's {} frames have no contact on (flight) in {} interval{}: {}; the measured centre of mass falls there (mean vertical acceleration {}); REA gives them no reaction, so the body is ballistic there",
        b - a + 1,
        flight.len(),
        if flight.len() == 1 { "" } else { "s" },
        intervals(flight, time),
        accelerations(flight),
    );
    if n == b - a + 1 {
        msg.push_str("; the whole window is in flight");
    } else if flight.first().is_some_and(|f| f.frames[0] == a) {
        msg.push_str("; the window starts in flight");
    }
    msg
}

/// The warning for runs of the window where the body is supported without a reaction.
pub fn supported_warning(
    supported: &[NoContactRun],
    time: &[f64],
    (a, b): (usize, usize),
) -> String {
    format!(
        "{} of the window's {} frames have no reaction although the body is supported there (not flight: the measured centre of mass does not fall, mean vertical acceleration {}) in {} interval{}: {}; a foot on the floor off the plates, or a plate not recorded. REA gives these frames no reaction, so its body falls there and cannot track the markers: choose a window the plates cover (--start/--end, or --cycle)",
        frames(supported),
        b - a + 1,
        accelerations(supported),
        supported.len(),
        if supported.len() == 1 { "" } else { "s" },
        intervals(supported, time),
    )
}

fn frames(runs: &[NoContactRun]) -> usize {
    runs.iter().map(|r| r.frames[1] - r.frames[0] + 1).sum()
}

fn intervals(runs: &[NoContactRun], time: &[f64]) -> String {
    runs.iter()
        .map(|r| format!("{:.3}-{:.3} s", time[r.frames[0]], time[r.frames[1]]))
        .collect::<Vec<_>>()
        .join(", ")
}

fn accelerations(runs: &[NoContactRun]) -> String {
    runs.iter()
        // + 0.0 turns a -0.0 (and a rounded -0.04) into +0.0.
        .map(|r| {
            format!(
                "{:+.1} m/s²",
                (r.mean_vertical_acceleration * 10.0).round() / 10.0 + 0.0
            )
        })
        .collect::<Vec<_>>()
        .join(", ")
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use std::f64::consts::PI;

    use super::*;
    use crate::builtin::{DEFAULT_HEIGHT, DEFAULT_MASS, full_body};
    use crate::model::SegmentId;

    const RATE: f64 = 100.0;

    /// A whole trial of 3 s at 100 Hz that the plates see over 1.50-2.20 s: the built-in
    /// model standing, its pelvis bouncing 20 mm at 1.8 Hz (a walk's centre of mass: at
    /// most 2.6 m/s², supported), with 6 mm of 8 Hz "noise" over 0.5-1.0 s (15 m/s²: the
    /// filtered coordinates of a stretch with missing markers), exact derivatives.
    fn noisy_walk_off_the_plates() -> (Model, Vec<GroundReaction>, Vec<f64>, Vec<f64>, Vec<f64>) {
        let model = full_body(DEFAULT_HEIGHT, DEFAULT_MASS).unwrap();
        let ty = model
            .coordinates()
            .iter()
            .position(|c| c.name == "pelvis_ty")
            .unwrap();
        let nq = model.nq();
        let time: Vec<f64> = (0..=300).map(|k| k as f64 / RATE).collect();
        let (mut q, mut qd) = (Vec::new(), Vec::new());
        let (w, wn) = (2.0 * PI * 1.8, 2.0 * PI * 8.0);
        for &t in &time {
            let (mut z, mut zd) = (0.02 * (w * t).sin(), 0.02 * w * (w * t).cos());
            if (0.5..=1.0).contains(&t) {
                z += 0.006 * (wn * (t - 0.5)).sin();
                zd += 0.006 * wn * (wn * (t - 0.5)).cos();
            }
            let mut row = model.default_q();
            row[ty] += z;
            q.extend_from_slice(&row);
            let mut rowd = vec![0.0; nq];
            rowd[ty] = zd;
            qd.extend_from_slice(&rowd);
        }
        let mut plate = GroundReaction::with_capacity("plate1".into(), SegmentId(0), time.len());
        for &t in &time {
            let on = (1.5 - 1e-9..=2.2 + 1e-9).contains(&t);
            plate.push(t, on, [0.0, 700.0, 0.0], [0.0; 3], [0.0; 3]);
        }
        (model, vec![plate], time, q, qd)
    }

    /// Session 10: BTS' whole trial warned with the 7 parts its walk off the plates was cut
    /// into by marker noise (+33 and +71 m/s² among them). The warning now names the spans
    /// left out, one mean acceleration each; the window is the same.
    #[test]
    fn regression_the_trim_warning_names_the_spans_left_out_not_noise_fragments() {
        let (model, contacts, time, q, qd) = noisy_walk_off_the_plates();
        let mut data = Data::new(&model);
        let falls = -0.5 * model.gravity().norm();
        // The noise does cut the run before the plates into parts (the case of the warning).
        let parts = split_by_fall(&model, &mut data, &time, (&q, &qd), [0, 149], falls);
        assert!(parts.len() >= 5, "{parts:?}");
        let mut warnings = Vec::new();
        let window =
            trim_unsupported_ends(&model, &contacts, &time, (&q, &qd), (0, 300), &mut warnings);
        assert_eq!(window, (150, 220));
        assert_eq!(warnings.len(), 1, "{warnings:?}");
        let w = &warnings[0];
        assert!(
            w.starts_with(
                "the analysed window is 1.500-2.200 s, not the whole trial (0.000-3.000 s): \
                 left out 0.000-1.490 s and 2.210-3.000 s, where no reaction is measured and \
                 the body is supported (mean vertical acceleration of the measured centre of \
                 mass over each: "
            ),
            "{w}"
        );
        // Two means (the spans' velocity changes over 1.5 and 0.8 s: near 0, against the
        // -g/2 that would be flight) and gravity.
        let means: Vec<f64> = w
            .split(" m/s²")
            .filter_map(|s| s.rsplit(' ').next()?.parse().ok())
            .collect();
        assert_eq!(means.len(), 3, "{w}");
        assert!(means[..2].iter().all(|m| m.abs() < 1.0), "{w}");
        assert_eq!(means[2], -9.8, "{w}");
    }

    /// Without support at the ends (the plates see the whole trial) nothing is trimmed.
    #[test]
    fn a_trial_the_plates_cover_is_kept_whole_without_a_warning() {
        let (model, mut contacts, time, q, qd) = noisy_walk_off_the_plates();
        contacts[0].on.iter_mut().for_each(|o| *o = true);
        let mut warnings = Vec::new();
        let window =
            trim_unsupported_ends(&model, &contacts, &time, (&q, &qd), (0, 300), &mut warnings);
        assert_eq!(window, (0, 300));
        assert!(warnings.is_empty(), "{warnings:?}");
    }
}
