//! Synthetic truth for testing REA without any REA code: a smooth motion, the ground
//! reactions its whole-body dynamics require, joint moments by inverse dynamics, and markers
//! with optional noise and offset (the paper's sec. 2.8 data sets 2 and 3).
//!
//! Per frame:
//! 1. `q, q̇, q̈` from the motion ([`crate::gait::GaitPattern`] or any closure).
//! 2. The total ground wrench `W` the motion requires: the six whole-body Newton–Euler
//!    equations (paper eq. 1–2) with no reaction, i.e. the momentum rate plus the weight,
//!    [`crate::dynamics::required_ground_wrench`] (= `f − A q̈` of
//!    [`crate::whole_body::whole_body_equations`] with zero contacts; tested against it).
//! 3. Split between the feet by the stance weights `w_r + w_l = 1`
//!    ([`crate::gait::contact_phases`]): each foot gets force `w_i F` acting at a centre of
//!    pressure `p_i` on the floor `y = 0` plus a vertical free moment `w_i T`. The COPs are
//!    the feet's nominal heel-to-toe points `c_i` moved by the least change that reproduces
//!    the total moment: the force-weighted COPs must average to the total COP `p`, so
//!    `p_i = c_i + w_i (p − Σ w_j c_j) / Σ w_j²` (minimum `Σ |p_i − c_i|²`). In single support
//!    the stance foot takes the whole wrench at the total COP.
//! 4. Joint moments `τ = rnea(q, q̇, q̈, reactions)`; the six pelvis entries are the
//!    residuals, zero to round-off (tested at 1e-8 of body weight).
//! 5. Markers by forward kinematics, plus seeded white Gaussian noise (SD in m, every
//!    component) and a constant 3-D offset.
//!
//! Random numbers: a small deterministic generator in this module (SplitMix64 seeding
//! crate::rng, xoshiro256**, Box–Muller normals) instead of the `rand` crates: no dependency, and the
//! same seed gives bit-identical noise on every platform and across versions (`rand` does
//! not promise value stability of its `StdRng`).

use serde::{Deserialize, Serialize};

use crate::contact::GroundReaction;
use crate::data::Data;
use crate::dynamics::{ExternalWrench, required_ground_wrench, rnea};
use crate::error::{Error, Result};
use crate::gait::{Feet, GaitParams, GaitPattern, contact_phases};
use crate::kinematics::marker_positions;
use crate::model::Model;
use crate::spatial::{Force, Vec3};

/// The centre of pressure of a wrench (world axes, about the origin) on the floor `y = 0`:
/// the floor point about which the moment has no horizontal component, and the remaining
/// vertical free moment (Nm). `None` unless the vertical force is positive.
pub fn center_of_pressure(w: &Force) -> Option<(Vec3, f64)> {
    let fy = w.f.y;
    if fy.is_nan() || fy <= 0.0 {
        return None;
    }
    let x = w.n.z / fy;
    let z = -w.n.x / fy;
    // Moment about p = (x, 0, z): n − p × f; its y component is the free moment.
    let free = w.n.y - (z * w.f.x - x * w.f.z);
    Some((Vec3::new(x, 0.0, z), free))
}

/// Settings of [`synthesize`]. Serde and `Default` give the same values.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SynthSettings {
    /// Sampling rate, Hz. Default 120 (the paper's motion capture class; OpenSim examples
    /// use 60–120).
    pub rate_hz: f64,
    /// Duration, s; frames at `start + k / rate_hz` for `k = 0 ..= floor(duration rate)`.
    /// Default 2.2 (two default gait cycles: data around the analysed cycle, see the method
    /// notes on end effects).
    pub duration: f64,
    /// Time of the first frame, s (the right heel strikes at multiples of the cycle).
    /// Default 0.
    pub start: f64,
    /// Marker noise standard deviation, m, every component. Default 0 (paper: 0.003–0.015).
    pub noise_sd: f64,
    /// Constant marker offset, m (paper: 0–0.025 per direction). Default 0.
    pub offset: [f64; 3],
    /// Noise seed. Default 0.
    pub seed: u64,
    /// The gait pattern; its `feet` names the contact segments (right, left). Default
    /// [`GaitParams::default`].
    pub gait: GaitParams,
}

impl Default for SynthSettings {
    fn default() -> Self {
        Self {
            rate_hz: 120.0,
            duration: 2.2,
            start: 0.0,
            noise_sd: 0.0,
            offset: [0.0; 3],
            seed: 0,
            gait: GaitParams::default(),
        }
    }
}

impl SynthSettings {
    /// Checks every field.
    pub fn validate(&self) -> Result<()> {
        let bad = |name: &str, msg: String| {
            Err(Error::Settings {
                name: name.to_string(),
                msg,
            })
        };
        if !(self.rate_hz.is_finite() && self.rate_hz > 0.0 && self.rate_hz <= 100_000.0) {
            return bad(
                "rate_hz",
                format!("must be in (0, 1e5] Hz, got {}", self.rate_hz),
            );
        }
        if !(self.duration.is_finite() && self.duration >= 0.0 && self.duration <= 3600.0) {
            return bad(
                "duration",
                format!("must be in [0, 3600] s, got {}", self.duration),
            );
        }
        if !self.start.is_finite() {
            return bad("start", format!("must be finite, got {}", self.start));
        }
        if !(self.noise_sd.is_finite() && self.noise_sd >= 0.0 && self.noise_sd < 1.0) {
            return bad(
                "noise_sd",
                format!("must be in [0, 1) m, got {}", self.noise_sd),
            );
        }
        if !self.offset.iter().all(|v| v.is_finite() && v.abs() < 10.0) {
            return bad(
                "offset",
                format!("must be finite and below 10 m, got {:?}", self.offset),
            );
        }
        self.gait.validate()
    }

    /// Number of frames these settings produce.
    pub fn n_frames(&self) -> usize {
        (self.duration * self.rate_hz + 1e-9).floor() as usize + 1
    }
}

/// A synthetic trial. Arrays are row-major with the time axis first.
// Its first fields are `rea::ReaResult`'s (`duplicates` pairs them): both are a motion on
// named coordinates and markers, in the same shape and words so that Python, the paper
// protocol and the tests read them alike. A shared struct would nest them (`trial.motion.q`)
// for six plain fields of two different things: the truth and an estimate.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SyntheticTrial {
    /// (n_frames) s.
    pub time: Vec<f64>,
    pub coordinate_names: Vec<String>,
    pub marker_names: Vec<String>,
    /// (n_frames x nq) rad or m, and their first and second time derivatives.
    pub q: Vec<f64>,
    pub qd: Vec<f64>,
    pub qdd: Vec<f64>,
    /// Right then left foot (world axes, floor plane `y = 0`): `on` while the foot carries
    /// load (stance weight > 0), `point` the centre of pressure on the floor (the nominal
    /// contact point while off), `moment` the free moment (vertical only).
    pub contacts: Vec<GroundReaction>,
    /// (n_frames x nq) generalized forces of inverse dynamics with the contacts, N or Nm;
    /// the six pelvis entries are the (zero) residuals.
    pub tau: Vec<f64>,
    /// (n_frames x n_markers x 3) marker positions with noise and offset, m.
    pub markers: Vec<f64>,
    /// (n_frames x n_markers x 3) exact marker positions, m.
    pub markers_true: Vec<f64>,
    pub seed: u64,
    pub noise_sd: f64,
    pub offset: [f64; 3],
}

impl SyntheticTrial {
    /// Frames `frames` as REA inputs: the exact q, q̇, q̈ of the truth, the synthetic
    /// reactions (zero wrench off contact) and the (noisy) markers.
    pub fn trial_inputs(&self, frames: std::ops::Range<usize>) -> crate::rea::TrialInputs {
        let (nq, nm) = (self.nq(), self.n_markers());
        let rows = |v: &[f64], w: usize| v[frames.start * w..frames.end * w].to_vec();
        crate::rea::TrialInputs {
            time: self.time[frames.clone()].to_vec(),
            q: rows(&self.q, nq),
            qd: rows(&self.qd, nq),
            qdd: rows(&self.qdd, nq),
            contacts: self
                .contacts
                .iter()
                .map(|c| c.frames(frames.clone()))
                .collect(),
            markers: rows(&self.markers, nm * 3),
        }
    }

    /// The whole trial as lab data for [`crate::pipeline::run`]: the (noisy) markers and the
    /// reactions as measured (zero force and moment off contact).
    pub fn lab_trial(&self) -> crate::pipeline::LabTrial {
        let n = self.n_frames();
        crate::pipeline::LabTrial {
            rate: None,
            time: self.time.clone(),
            marker_names: self.marker_names.clone(),
            markers: self.markers.clone(),
            reactions: self
                .contacts
                .iter()
                .map(|c| {
                    GroundReaction::from_samples(
                        c.name.clone(),
                        c.segment,
                        self.time.clone(),
                        (0..n)
                            .map(|k| if c.on[k] { c.force[k] } else { [0.0; 3] })
                            .collect(),
                        c.point.clone(),
                        (0..n)
                            .map(|k| if c.on[k] { c.moment[k] } else { [0.0; 3] })
                            .collect(),
                    )
                })
                .collect(),
            coordinates: None,
            plates: Vec::new(),
        }
    }

    pub fn n_frames(&self) -> usize {
        self.time.len()
    }
    pub fn nq(&self) -> usize {
        self.coordinate_names.len()
    }
    pub fn n_markers(&self) -> usize {
        self.marker_names.len()
    }
    /// Row `frame` of `q`.
    pub fn q_at(&self, frame: usize) -> &[f64] {
        &self.q[frame * self.nq()..(frame + 1) * self.nq()]
    }
    /// The reactions of frame `frame` as external wrenches (loaded feet only).
    pub fn wrenches_at(&self, frame: usize) -> Vec<ExternalWrench> {
        self.contacts
            .iter()
            .filter(|c| c.on[frame])
            .map(|c| ExternalWrench {
                segment: c.segment,
                point: Vec3::from(c.point[frame]),
                force: Vec3::from(c.force[frame]),
                moment: Vec3::from(c.moment[frame]),
            })
            .collect()
    }
}

/// A synthetic trial of the built-in gait pattern ([`GaitPattern`] for `settings.gait`) on
/// `model`. See the module docs for the steps.
pub fn synthesize(model: &Model, settings: &SynthSettings) -> Result<SyntheticTrial> {
    settings.validate()?;
    let pattern = GaitPattern::new(model, &settings.gait)?;
    synthesize_motion(model, settings, |t, q, qd, qdd| pattern.eval(t, q, qd, qdd))
}

/// A synthetic trial of any smooth motion: `motion(t, q, q̇, q̈)` writes the state at time `t`
/// (analytic derivatives, or those of a spline through arrays). Reactions are split between
/// `settings.gait.feet` by [`contact_phases`] of `settings.gait` (the right heel strikes at
/// multiples of the cycle), around the feet's nominal heel-to-toe points.
pub fn synthesize_motion(
    model: &Model,
    settings: &SynthSettings,
    mut motion: impl FnMut(f64, &mut [f64], &mut [f64], &mut [f64]) -> Result<()>,
) -> Result<SyntheticTrial> {
    settings.validate()?;
    let feet = Feet::from_model(model, &settings.gait.feet)?;
    let nq = model.nq();
    let nm = model.n_markers();
    let n = settings.n_frames();
    let mut data = Data::new(model);
    let (mut q, mut qd, mut qdd) = (vec![0.0; nq], vec![0.0; nq], vec![0.0; nq]);
    let mut out = empty_trial(model, settings, &feet, n);
    let mut rng = crate::rng::Rng::new(settings.seed);
    let mut mk = vec![Vec3::zeros(); nm];
    for frame in 0..n {
        let t = settings.start + frame as f64 / settings.rate_hz;
        motion(t, &mut q, &mut qd, &mut qdd)?;
        model.check_q("synthetic q", &q)?;
        crate::error::check_finite("synthetic qd", &qd)?;
        crate::error::check_finite("synthetic qdd", &qdd)?;
        let w = required_ground_wrench(model, &mut data, &q, &qd, &qdd);
        let Some((cop, free)) = center_of_pressure(&w) else {
            return Err(Error::Numerical {
                what: "synthetic ground reactions".into(),
                msg: format!(
                    "the motion needs a non-positive vertical ground force ({:.1} N) at t = {t} s: \
                     the body would have to be pulled down",
                    w.f.y
                ),
            });
        };
        let (wr, wl) = contact_phases(&settings.gait, t);
        let weights = [wr, wl];
        let nominal = [0, 1].map(|k| feet.nominal_cop(model, &data, &settings.gait, k, t));
        let (points, free_total) = split_reaction(&w, cop, free, nominal, weights);
        let wrenches = push_foot_reactions(&mut out, &feet, t, &w, points, free_total, weights);
        let reactions: Vec<ExternalWrench> = wrenches.into_iter().flatten().collect();
        let tau = rnea(model, &mut data, &q, &qd, &qdd, &reactions);
        out.tau.extend_from_slice(tau);
        marker_positions(model, &data, &mut mk);
        push_measured_markers(&mut out, &mk, settings, &mut rng);
        out.time.push(t);
        out.q.extend_from_slice(&q);
        out.qd.extend_from_slice(&qd);
        out.qdd.extend_from_slice(&qdd);
    }
    Ok(out)
}

/// A trial of `model` with room for `n` frames and no frames yet: names, seed, noise and
/// offset of `settings`, one empty reaction per foot of `feet`.
fn empty_trial(model: &Model, settings: &SynthSettings, feet: &Feet, n: usize) -> SyntheticTrial {
    let nq = model.nq();
    let nm = model.n_markers();
    SyntheticTrial {
        time: Vec::with_capacity(n),
        coordinate_names: model.coordinates().iter().map(|c| c.name.clone()).collect(),
        marker_names: model.markers().iter().map(|c| c.name.clone()).collect(),
        q: Vec::with_capacity(n * nq),
        qd: Vec::with_capacity(n * nq),
        qdd: Vec::with_capacity(n * nq),
        contacts: (0..2)
            .map(|k| {
                GroundReaction::with_capacity(
                    model.segments()[feet.segments[k].0].name.clone(),
                    feet.segments[k],
                    n,
                )
            })
            .collect(),
        tau: Vec::with_capacity(n * nq),
        markers: Vec::with_capacity(n * nm * 3),
        markers_true: Vec::with_capacity(n * nm * 3),
        seed: settings.seed,
        noise_sd: settings.noise_sd,
        offset: settings.offset,
    }
}

/// Splits the ground wrench `w` (centre of pressure `cop`, vertical free moment `free`)
/// between the feet by their `weights`: each foot's point is its nominal centre of pressure
/// moved by its share of the offset of `cop` from the weighted mean of the nominal ones.
/// Returns the points and the vertical free moment left after the forces at them.
fn split_reaction(
    w: &Force,
    cop: Vec3,
    free: f64,
    nominal: [Vec3; 2],
    weights: [f64; 2],
) -> ([Vec3; 2], f64) {
    let [wr, wl] = weights;
    let mean_nominal = nominal[0] * wr + nominal[1] * wl;
    let err = cop - mean_nominal;
    let sum_sq = wr * wr + wl * wl;
    let points = [0, 1].map(|k| nominal[k] + err * (weights[k] / sum_sq));
    // Vertical free moment left after the forces at their COPs.
    let mut free_total = free;
    // `free` is about the total COP; re-express for the split points (moments of the
    // horizontal force components differ between p and the p_i).
    for k in 0..2 {
        let f = w.f * weights[k];
        let d = points[k] - cop;
        free_total -= d.z * f.x - d.x * f.z;
    }
    (points, free_total)
}

/// Appends frame `t` of each foot's reaction to `out.contacts` (force and free moment by
/// the foot's weight, at its point; zero when the foot is off) and returns the wrench of
/// each loaded foot.
fn push_foot_reactions(
    out: &mut SyntheticTrial,
    feet: &Feet,
    t: f64,
    w: &Force,
    points: [Vec3; 2],
    free_total: f64,
    weights: [f64; 2],
) -> [Option<ExternalWrench>; 2] {
    let mut wrenches = [None, None];
    for k in 0..2 {
        let c = &mut out.contacts[k];
        let on = weights[k] > 0.0;
        let force = if on { w.f * weights[k] } else { Vec3::zeros() };
        let moment = Vec3::new(0.0, if on { free_total * weights[k] } else { 0.0 }, 0.0);
        c.push(t, on, force.into(), points[k].into(), moment.into());
        if on {
            wrenches[k] = Some(ExternalWrench {
                segment: feet.segments[k],
                point: points[k],
                force,
                moment,
            });
        }
    }
    wrenches
}

/// Appends the marker positions `mk` to `out.markers_true` and, with the noise (normal,
/// `settings.noise_sd`, drawn from `rng`) and the constant offset, to `out.markers`.
fn push_measured_markers(
    out: &mut SyntheticTrial,
    mk: &[Vec3],
    settings: &SynthSettings,
    rng: &mut crate::rng::Rng,
) {
    for p in mk {
        for a in 0..3 {
            out.markers_true.push(p[a]);
            let noise = if settings.noise_sd > 0.0 {
                settings.noise_sd * rng.normal()
            } else {
                0.0
            };
            out.markers.push(p[a] + noise + settings.offset[a]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normals_have_unit_variance() {
        let mut r = crate::rng::Rng::new(42);
        let n = 200_000;
        let v: Vec<f64> = (0..n).map(|_| r.normal()).collect();
        let mean = v.iter().sum::<f64>() / n as f64;
        let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
        // Standard errors: mean 1/sqrt(n) = 0.0022, variance sqrt(2/n) = 0.0032.
        assert!(mean.abs() < 0.01, "{mean}");
        assert!((var - 1.0).abs() < 0.015, "{var}");
    }

    #[test]
    fn cop_of_a_force_at_a_floor_point() {
        let f = Vec3::new(30.0, 700.0, -10.0);
        let p = Vec3::new(0.4, 0.0, -0.1);
        let w = Force::at_point(&f, &Vec3::new(0.0, 2.5, 0.0), &p);
        let (c, free) = center_of_pressure(&w).expect("upward force");
        assert!((c - p).norm() < 1e-14);
        assert!((free - 2.5).abs() < 1e-12);
        assert!(center_of_pressure(&Force::new(Vec3::zeros(), -f)).is_none());
    }
}
