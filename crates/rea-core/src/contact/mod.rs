//! Contacts with the ground: the measured reaction time series and which foot they act on.
//!
//! - [`PlateReaction`]: one force plate as read, on its own time base, not yet assigned.
//! - [`MeasuredReaction`]: a reaction applied to a segment, on its own time base (an
//!   ExternalLoads mapping, or a plate assigned by [`assign_plates`]).
//! - [`ContactInput`]: a reaction on the kinematic frames: what the REA consumes
//!   ([`crate::rea::TrialInputs`]), what synthetic truth makes and what the pipeline returns
//!   as the measured reactions on the kinematic time base.
//! - [`assign_plates`], [`find_feet`]: the automatic foot-to-plate assignment.

use std::ops::Range;

use serde::{Deserialize, Serialize};

use crate::model::SegmentId;

mod assign;

pub use assign::{Assignment, assign_plates, find_feet};

/// One force plate's measurement, not yet assigned to a segment (world axes).
#[derive(Clone, Debug)]
pub struct PlateReaction {
    /// Plate name (e.g. `plate1`).
    pub name: String,
    /// (n) sample times, s.
    pub time: Vec<f64>,
    /// (n) force N, centre of pressure m (NaN where unloaded), free moment Nm.
    pub force: Vec<[f64; 3]>,
    pub point: Vec<[f64; 3]>,
    pub moment: Vec<[f64; 3]>,
}

/// One ground reaction as measured (world axes), on its own time base.
#[derive(Clone, Debug)]
pub struct MeasuredReaction {
    pub name: String,
    /// The segment it acts on.
    pub segment: SegmentId,
    /// (n) times, s.
    pub time: Vec<f64>,
    /// (n) force N, point m, free moment Nm.
    pub force: Vec<[f64; 3]>,
    pub point: Vec<[f64; 3]>,
    pub moment: Vec<[f64; 3]>,
}

/// Measured reaction of one contact (e.g. one foot on the force plates), per frame, world
/// axes: force (N) acting at `point` (m, usually the centre of pressure) plus a free
/// `moment` (Nm). This is the paper's (ρ, F, M).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ContactInput {
    pub name: String,
    /// The segment the reaction acts on (for joint moments; the whole-body equations do not
    /// depend on it).
    pub segment: SegmentId,
    /// (n_frames) in contact or not. Forces of frames not in contact are ignored.
    pub on: Vec<bool>,
    /// (n_frames) force, N.
    pub force: Vec<[f64; 3]>,
    /// (n_frames) point of application, m.
    pub point: Vec<[f64; 3]>,
    /// (n_frames) free moment, Nm.
    pub moment: Vec<[f64; 3]>,
}

impl ContactInput {
    /// The frames `frames` of this contact (same name and segment).
    pub fn frames(&self, frames: Range<usize>) -> ContactInput {
        ContactInput {
            name: self.name.clone(),
            segment: self.segment,
            on: self.on[frames.clone()].to_vec(),
            force: self.force[frames.clone()].to_vec(),
            point: self.point[frames.clone()].to_vec(),
            moment: self.moment[frames].to_vec(),
        }
    }
}
