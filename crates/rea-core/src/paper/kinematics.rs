//! The real-kinematics arm of the paper benchmark: synthetic truth driven by a recorded
//! trial's coordinates (an OpenSim `.mot`/`.sto`, e.g. subject01's IK) instead of the
//! built-in gait, as the paper's own truth was a simulation "based on the experimentally
//! recorded motion of a young healthy adult" (section 2.8, data set 2).
//!
//! From the file to a truth that [`crate::synth::synthesize_motion`] can use:
//! 1. Columns are mapped onto the model's coordinates **by name**; degrees are converted
//!    per the header's `inDegrees` (rotational coordinates only). Model coordinates absent
//!    from the file hold their default value (the built-in model's arms for a gait2354 IK);
//!    file columns the model lacks (subtalar, mtp) are listed and ignored.
//! 2. Each channel is low-pass filtered zero-lag (4th order, 6 Hz: the filter OpenSim's own
//!    ID set-up of subject01 applies to these coordinates, and the paper's) and interpolated
//!    by a quintic spline (C⁴), so `q`, `q̇`, `q̈` of the truth are smooth and exact
//!    derivatives of one another (the truth is twice differentiable, as the generator needs).
//! 3. Gait events from the kinematics alone (Zeni, Richards & Higginson 2008, *Gait &
//!    Posture* 27:710, "coordinate-based" method): a heel strike is a maximum of the heel's
//!    anterior distance from the pelvis, a toe-off a minimum of the toe's. They set the
//!    periodic stance weights of [`crate::gait::contact_phases`] (cycle, double support,
//!    time of the right heel strike) that split the synthetic reactions between the feet.
//! 4. `pelvis_ty` is shifted by one constant so that the stance soles are on the floor on
//!    average (the file's pelvis height belongs to another model; a constant vertical shift
//!    changes nothing in the dynamics but the moment arm of the horizontal forces about
//!    the floor COPs, and keeps the feet near the floor the reactions act on).
//!
//! Nothing here uses the REA code path: reactions and joint moments come from the
//! synthetic-truth generator (whole-body Newton–Euler + RNEA).

use serde::Serialize;

use crate::data::Data;
use crate::error::{Error, Result};
use crate::gait::{Feet, GaitParams, contact_phases};
use crate::io::storage::Table;
use crate::kinematics::{forward_kinematics, segment_pose};
use crate::model::{CoordinateKind, Model};
use crate::signal::{FilterSettings, MultiSpline};
use crate::synth::{SynthSettings, SyntheticTrial, synthesize_motion};

/// Gait events found in the kinematics (s, file time).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct GaitEvents {
    /// Heel strikes and toe-offs of the right (0) and left (1) foot.
    pub strikes: [Vec<f64>; 2],
    pub toe_offs: [Vec<f64>; 2],
    /// The first right heel strike: phase 0 of the stance pattern.
    pub right_strike: f64,
    /// Cycle duration, s: between two right strikes, or twice right-to-left strike when the
    /// file holds only one right strike.
    pub cycle: f64,
    /// Each double support as a fraction of the cycle: the mean of those in the file within
    /// the generator's valid range 0.01–0.4; 0.12 (the built-in gait's) when there is none.
    pub double_support: f64,
}

/// A recorded trial's coordinates on a model, ready to drive the synthetic truth.
#[derive(Clone, Debug)]
pub struct RealKinematics {
    /// The file read.
    pub source: String,
    /// File times of the first and last frame, s.
    pub span: [f64; 2],
    /// Model coordinates taken from the file / held at their default.
    pub mapped: Vec<String>,
    pub held: Vec<String>,
    /// File columns the model does not have.
    pub ignored: Vec<String>,
    /// Constant added to `pelvis_ty`, m (step 4 of the module docs).
    pub pelvis_height_shift: f64,
    pub events: GaitEvents,
    spline: MultiSpline,
    ty: Option<usize>,
}

impl RealKinematics {
    /// Reads `path` (OpenSim Storage) and prepares it for `model` (module docs, steps 1–4).
    ///
    /// # Errors
    /// Reading and parsing errors of [`Table::read`] (with file and line); [`Error::Model`]
    /// when no column matches a coordinate; [`Error::InvalidValue`] for non-uniform
    /// sampling, fewer than 30 frames or a trial without a detectable right heel strike.
    pub fn read(model: &Model, path: &std::path::Path) -> Result<Self> {
        let table = Table::read(path)?;
        Self::from_table(model, &table, &path.display().to_string())
    }

    /// As [`Self::read`] on a parsed table; `source` names it in messages.
    pub fn from_table(model: &Model, table: &Table, source: &str) -> Result<Self> {
        let n = table.n_rows();
        if n < 30 {
            return Err(Error::invalid(
                format!("{source}: number of frames"),
                "at least 30 frames (a quarter of a gait cycle at 120 Hz) to filter and detect gait events",
                n,
            ));
        }
        let t = &table.time;
        let dt = uniform_step(t, source)?;
        let nq = model.nq();
        let (y, mapped, held) = coordinates_from_columns(model, table);
        if mapped.is_empty() {
            return Err(Error::model(format!(
                "{source}: no column is named like a coordinate of model '{}' (columns: {})",
                model.name(),
                table.labels.join(", ")
            )));
        }
        let ignored = table
            .labels
            .iter()
            .filter(|l| model.coordinate_id(l).is_err())
            .cloned()
            .collect();
        let filter = FilterSettings::default().coordinate_filter(1.0 / dt)?;
        let y = filter.apply_channels(&y, nq)?;
        let spline = MultiSpline::quintic(t, &y, nq)?;
        let ty = model.coordinate_id("pelvis_ty").ok().map(|c| c.0);
        let mut real = Self {
            source: source.to_string(),
            span: [t[0], t[n - 1]],
            mapped,
            held,
            ignored,
            pelvis_height_shift: 0.0,
            events: GaitEvents {
                strikes: [vec![], vec![]],
                toe_offs: [vec![], vec![]],
                right_strike: 0.0,
                cycle: 0.0,
                double_support: 0.0,
            },
            spline,
            ty,
        };
        real.events = real.detect_events(model, table)?;
        real.pelvis_height_shift = real.floor_shift(model)?;
        Ok(real)
    }

    /// `q, q̇, q̈` at file time `t` (the spline of the filtered coordinates, height-shifted).
    pub fn eval(&self, t: f64, q: &mut [f64], qd: &mut [f64], qdd: &mut [f64]) -> Result<()> {
        self.spline.eval_all(t, q, qd, qdd)?;
        if let Some(i) = self.ty {
            q[i] += self.pelvis_height_shift;
        }
        Ok(())
    }

    /// The gait parameters whose stance pattern matches the events (only the timing fields
    /// are used by the generator).
    pub fn gait_params(&self) -> GaitParams {
        GaitParams {
            cycle_duration: self.events.cycle,
            double_support: self.events.double_support,
            ..GaitParams::default()
        }
    }

    /// Zeni et al. (2008) events on the spline, sampled at the file's frames and refined by
    /// a parabola through the extreme sample and its neighbours.
    fn detect_events(&self, model: &Model, table: &Table) -> Result<GaitEvents> {
        let t = &table.time;
        let s = self.sole_distances(model, t)?;
        // Extrema at least 0.2 s (a fifth of a cycle) from any larger one, not at the ends.
        let half = ((0.2 / (t[1] - t[0])).round() as usize).max(1);
        let strikes = [
            extrema(t, &s[0][0], 1.0, half),
            extrema(t, &s[1][0], 1.0, half),
        ];
        let toe_offs = [
            extrema(t, &s[0][1], -1.0, half),
            extrema(t, &s[1][1], -1.0, half),
        ];
        let Some(&rs) = strikes[0].first() else {
            return Err(Error::invalid(
                format!("{}: gait events", self.source),
                "a right heel strike (maximum of the right heel's distance ahead of the pelvis) inside the trial",
                "none",
            ));
        };
        let cycle = if let Some(r2) = next_after(&strikes[0], rs + 0.3) {
            r2 - rs
        } else if let Some(l) = next_after(&strikes[1], rs) {
            2.0 * (l - rs)
        } else {
            return Err(Error::invalid(
                format!("{}: gait events", self.source),
                "a second right heel strike or a left heel strike after the first right one",
                format!(
                    "right strikes {:?}, left strikes {:?}",
                    strikes[0], strikes[1]
                ),
            ));
        };
        let double_support = double_support_fraction(&strikes, &toe_offs, rs, cycle);
        Ok(GaitEvents {
            strikes,
            toe_offs,
            right_strike: rs,
            cycle,
            double_support,
        })
    }

    /// At each time of `t`: `[foot][heel, toe]` distance of the sole points ahead of the
    /// pelvis along its horizontal heading, m, on the spline's pose.
    fn sole_distances(&self, model: &Model, t: &[f64]) -> Result<[[Vec<f64>; 2]; 2]> {
        let feet = Feet::from_model(model, &GaitParams::default().feet)?;
        let pelvis = model.segments().iter().position(|s| s.parent.is_none());
        let Some(pelvis) = pelvis.map(crate::model::SegmentId) else {
            return Err(Error::model("the model has no root segment".to_string()));
        };
        let nq = model.nq();
        let n = t.len();
        let mut data = Data::new(model);
        let (mut q, mut qd, mut qdd) = (vec![0.0; nq], vec![0.0; nq], vec![0.0; nq]);
        let mut s = [[vec![0.0; n], vec![0.0; n]], [vec![0.0; n], vec![0.0; n]]];
        for k in 0..n {
            self.spline.eval_all(t[k], &mut q, &mut qd, &mut qdd)?;
            forward_kinematics(model, &mut data, &q);
            let p = segment_pose(model, &data, pelvis);
            let mut fwd = p.rot.column(0).into_owned();
            fwd.y = 0.0;
            let fwd = fwd.normalize();
            for (foot, sk) in s.iter_mut().enumerate() {
                let pose = segment_pose(model, &data, feet.segments[foot]);
                for (j, point) in [feet.soles[foot][0], feet.soles[foot][2]]
                    .iter()
                    .enumerate()
                {
                    sk[j][k] = (pose.apply_point(point) - p.trans).dot(&fwd);
                }
            }
        }
        Ok(s)
    }

    /// Minus the stance-weighted mean sole height over the file's span (module docs, step 4).
    fn floor_shift(&self, model: &Model) -> Result<f64> {
        let feet = Feet::from_model(model, &GaitParams::default().feet)?;
        let params = self.gait_params();
        let nq = model.nq();
        let mut data = Data::new(model);
        let (mut q, mut qd, mut qdd) = (vec![0.0; nq], vec![0.0; nq], vec![0.0; nq]);
        let n = 200;
        let mut sum = 0.0;
        for j in 0..n {
            let t = self.span[0] + (self.span[1] - self.span[0]) * j as f64 / (n - 1) as f64;
            self.spline.eval_all(t, &mut q, &mut qd, &mut qdd)?;
            forward_kinematics(model, &mut data, &q);
            let (wr, wl) = contact_phases(&params, t - self.events.right_strike);
            sum += wr * feet.sole_height(model, &data, 0) + wl * feet.sole_height(model, &data, 1);
        }
        Ok(-sum / n as f64)
    }

    /// A synthetic trial driven by these kinematics (file times), sampled at `rate_hz`, with
    /// white marker noise of SD `noise_sd` (m) and a constant marker offset.
    pub fn synthesize(
        &self,
        model: &Model,
        rate_hz: f64,
        noise_sd: f64,
        offset: [f64; 3],
        seed: u64,
    ) -> Result<SyntheticTrial> {
        // Phase 0 of the stance pattern is the right heel strike: the generator's clock is
        // file time minus the strike time, shifted back afterwards.
        let t0 = self.events.right_strike;
        let settings = SynthSettings {
            rate_hz,
            duration: self.span[1] - self.span[0],
            start: self.span[0] - t0,
            noise_sd,
            offset,
            seed,
            gait: self.gait_params(),
        };
        let mut trial = synthesize_motion(model, &settings, |t, q, qd, qdd| {
            self.eval(t + t0, q, qd, qdd)
        })?;
        for t in &mut trial.time {
            *t += t0;
        }
        Ok(trial)
    }
}

/// The mean time step of `t` (at least 2 times), s; an error when a step differs from it by
/// more than 5 % plus 0.5 ms. `source` names the file in messages.
fn uniform_step(t: &[f64], source: &str) -> Result<f64> {
    let n = t.len();
    let dt = (t[n - 1] - t[0]) / (n - 1) as f64;
    // Uniform up to time stamps rounded to the millisecond (subject01's files: 60 Hz
    // written with 3 decimals, steps 0.016–0.017 s); the filter takes the mean rate.
    if let Some(k) = (1..n).find(|&k| ((t[k] - t[k - 1]) - dt).abs() > 0.05 * dt + 5e-4) {
        return Err(Error::invalid(
            format!("{source}: time step at row {}", k + 1),
            format!("uniform sampling (mean step {dt:.6} s) for the 6 Hz filter"),
            t[k] - t[k - 1],
        ));
    }
    Ok(dt)
}

/// The `n_rows x nq` coordinates of `model` from the columns of `table` named like them
/// (degrees converted for rotational ones), the model's default where no column is, and
/// the names of the mapped and of the held coordinates.
fn coordinates_from_columns(model: &Model, table: &Table) -> (Vec<f64>, Vec<String>, Vec<String>) {
    let n = table.n_rows();
    let nq = model.nq();
    let default = model.default_q();
    let mut y = vec![0.0; n * nq];
    let (mut mapped, mut held) = (Vec::new(), Vec::new());
    for (i, c) in model.coordinates().iter().enumerate() {
        match table.labels.iter().position(|l| *l == c.name) {
            Some(j) => {
                let f = if table.in_degrees && c.kind == CoordinateKind::Rotational {
                    std::f64::consts::PI / 180.0
                } else {
                    1.0
                };
                for k in 0..n {
                    y[k * nq + i] = table.data[k * table.n_cols() + j] * f;
                }
                mapped.push(c.name.clone());
            }
            None => {
                for k in 0..n {
                    y[k * nq + i] = default[i];
                }
                held.push(c.name.clone());
            }
        }
    }
    (y, mapped, held)
}

/// The times of the maxima (`sign` 1) or minima (`sign` -1) of `v` (sampled at `t`) that
/// are the extreme of the `half` samples on either side, not at the ends, each refined by
/// a parabola through the sample and its neighbours (at most half a step).
fn extrema(t: &[f64], v: &[f64], sign: f64, half: usize) -> Vec<f64> {
    let n = t.len();
    let mut out = Vec::new();
    for k in 1..n - 1 {
        let lo = k.saturating_sub(half);
        let hi = (k + half).min(n - 1);
        if k == lo || k == hi {
            continue;
        }
        if (lo..=hi).all(|j| j == k || sign * v[j] < sign * v[k]) {
            let (a, b, c) = (v[k - 1], v[k], v[k + 1]);
            let den = a - 2.0 * b + c;
            let shift = if den.abs() > 0.0 {
                0.5 * (a - c) / den
            } else {
                0.0
            };
            out.push(t[k] + shift.clamp(-0.5, 0.5) * (t[k + 1] - t[k]));
        }
    }
    out
}

/// The first of the ascending times `v` after `after`.
fn next_after(v: &[f64], after: f64) -> Option<f64> {
    v.iter().copied().find(|&x| x > after)
}

/// The double-support fraction of the cycle: the mean, over the right strike `rs` and the
/// next left strike, of the time to the other foot's toe-off over `cycle` (fractions
/// outside 0.01-0.4 left out; 0.12 when none is left).
fn double_support_fraction(
    strikes: &[Vec<f64>; 2],
    toe_offs: &[Vec<f64>; 2],
    rs: f64,
    cycle: f64,
) -> f64 {
    let mut ds = Vec::new();
    for (foot, &strike) in [(0usize, &rs)]
        .into_iter()
        .chain(next_after(&strikes[1], rs).as_ref().map(|l| (1usize, l)))
    {
        // Double support after a strike of `foot` ends at the other foot's toe-off.
        if let Some(off) = next_after(&toe_offs[1 - foot], strike) {
            let f = (off - strike) / cycle;
            if (0.01..=0.4).contains(&f) {
                ds.push(f);
            }
        }
    }
    if ds.is_empty() {
        0.12
    } else {
        ds.iter().sum::<f64>() / ds.len() as f64
    }
}
