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
//! A run shorter than [`EDGE_SECONDS`] that touches the first or last frame of the trial
//! cannot be judged so: there is no frame before (or after) it and the filter's end effects
//! dominate the velocity change over so short a span (BMClab's trial starts in a 0.053 s
//! flight that measures -0.40 g). It is classified as the trial's other runs are: flight when
//! any run away from the trial's ends is flight (a running trial), else support.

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
    let runs: Vec<([usize; 2], f64, bool)> = runs_without_contact(contacts, 0, nf - 1)
        .into_iter()
        .map(|[f0, f1]| {
            let mean = mean_vertical_acceleration(model, &mut data, time, (q, qd), [f0, f1]);
            let judged = !((f0 == 0 || f1 == nf - 1) && time[f1] - time[f0] < EDGE_SECONDS);
            ([f0, f1], mean, judged)
        })
        .collect();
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
    (q, qd): (&[f64], &[f64]),
    [f0, f1]: [usize; 2],
) -> f64 {
    let nf = time.len();
    let nq = model.nq();
    let mass = model.total_mass();
    let g = model.gravity();
    let gn = g.norm();
    if nf < 2 || mass <= 0.0 || gn <= 0.0 {
        return 0.0;
    }
    let up = -g / gn;
    let (mut k0, mut k1) = (f0.saturating_sub(1), (f1 + 1).min(nf - 1));
    if k1 - k0 < 2 {
        k0 = k0.saturating_sub(1);
        k1 = (k1 + 1).min(nf - 1);
    }
    let mut vertical_speed = |k: usize| {
        forward_kinematics_velocity(
            model,
            data,
            &q[k * nq..(k + 1) * nq],
            &qd[k * nq..(k + 1) * nq],
        );
        momentum(model, data).f.dot(&up) / mass
    };
    let dt = time[k1] - time[k0];
    if dt <= 0.0 {
        return 0.0;
    }
    (vertical_speed(k1) - vertical_speed(k0)) / dt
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
        .map(|r| format!("{:+.1} m/s²", r.mean_vertical_acceleration))
        .collect::<Vec<_>>()
        .join(", ")
}
