//! A built-in parametric gait cycle: smooth periodic coordinate trajectories with exact
//! derivatives, for benchmarks and synthetic truth ([`crate::synth`]).
//!
//! Every coordinate the pattern knows (by OpenSim name) is a truncated Fourier series of the
//! cycle phase, so `q`, `q̇` and `q̈` are analytic. The sagittal joint angles are built from
//! textbook key points of normal walking (Winter D.A. 2009, *Biomechanics and Motor Control of
//! Human Movement*, 4th ed., ch. 4 and appendix normal-gait data; Perry J. & Burnfield J.M.
//! 2010, *Gait Analysis: Normal and Pathological Function*, 2nd ed., ch. 5–9), scaled to the
//! ranges in [`GaitParams`], joined by a periodic cubic Hermite curve and projected onto
//! [`GaitParams::harmonics`] harmonics (so peaks come out up to a few degrees below the
//! stated maxima). Pelvis, trunk and arms are one- or two-harmonic patterns with the
//! amplitudes and phases of the same sources. The left side is the right side shifted by half
//! a cycle; the right heel strikes at `t = 0`.
//!
//! The pelvis translations are then *fitted* (Gauss–Newton on the periodic Fourier
//! coefficients, harmonics 1–6, 100 samples per cycle) so that the pattern looks like walking
//! and is dynamically plausible: `pelvis_ty` so that the lower of heel and ball of each foot
//! ([`Feet`]), weighted by its stance weight ([`contact_phases`]), stays on the floor `y = 0`
//! (with a penalty on vertical acceleration, so the vertical ground force keeps its normal
//! double hump); the periodic parts of `pelvis_tx` and `pelvis_tz` so that the centre of
//! pressure the whole-body dynamics require stays on the nominal heel-to-toe path under the
//! stance feet (which sets the fore-aft and lateral sway of the body). The mean forward
//! speed is exact. At the default parameters (builtin model, 1.75 m) the stance soles stay
//! within 2 cm of the floor, the required COP within 13–88 % of the heel–toe line, the
//! vertical ground force within 0.86–1.28 body weight, and the lumped toes dip up to 4 cm
//! below the floor around toe-off as if bent at the metatarsophalangeal joint. The stance
//! foot slides, though: its ball travels about 6 cm forward in mid-stance and back during
//! heel rise (about 10 cm peak to peak). That is the textbook joint angles not forming a
//! closed kinematic loop with the ground: in double support one pelvis velocity cannot
//! match both legs, and in single support the no-slip pelvis velocity conflicts with the one
//! the COP path needs (weighting foot velocity into the fit trades 1 cm less slide for 8 cm
//! more COP error, so it is not done). Without the fits the translations follow simple
//! harmonics of the stated amplitudes.
//!
//! Checked (tests/rust/builtin.rs): derivatives against finite differences, ranges within the
//! published envelopes, stance feet on the floor, COP under the feet.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::model::Model;

use std::f64::consts::PI;

mod feet;
mod fit;
mod fourier;

pub use feet::{BALL_FRACTION, Feet};
pub use fourier::Fourier;
use fourier::periodic_curve;

/// Settings of the gait pattern. Angles in radians (the defaults are written in degrees with
/// their source), lengths in metres, times in seconds. Anatomical signs: flexion, adduction,
/// internal rotation and dorsiflexion positive (the pattern writes OpenSim's negative
/// `knee_angle` itself).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct GaitParams {
    /// Mean forward speed, m/s. Default 1.3 (normal adult speed; Winter 2009, Perry 2010).
    pub speed: f64,
    /// Duration of one gait cycle (stride), s. Default 1.1 (cadence 109 steps/min).
    pub cycle_duration: f64,
    /// Each double-support phase as a fraction of the cycle. Default 0.12 (Perry 2010: about
    /// 10–12 % each; stance 62 %).
    pub double_support: f64,
    /// Hip flexion [min, max]. Default [−10°, 30°] (Perry 2010: 10° extension in terminal
    /// stance, 30° flexion at heel strike and late swing).
    pub hip_flexion: [f64; 2],
    /// Knee flexion [min, max] (anatomical, flexion positive). Default [3°, 60°] (near full
    /// extension in mid-stance; 60° peak in initial swing).
    pub knee_flexion: [f64; 2],
    /// Knee flexion peak in loading response (about 15 % of the cycle). Default 18°.
    pub knee_stance_flexion: f64,
    /// Ankle dorsiflexion [min, max]. Default [−15°, 10°] (plantarflexion at toe-off, 10°
    /// dorsiflexion in terminal stance).
    pub ankle_angle: [f64; 2],
    /// Amplitude of hip adduction (peak in loading response). Default 5°.
    pub hip_adduction_amplitude: f64,
    /// Amplitude of hip internal/external rotation. Default 4°.
    pub hip_rotation_amplitude: f64,
    /// Mean pelvic tilt (negative = anterior, `pelvis_tilt` sign); the lumbar joint extends
    /// by as much so that the trunk stays upright. Default −5°. Normative hip angles are
    /// measured from a pelvis tilted about 10° anteriorly (Perry 2010: 30° hip flexion at
    /// heel strike and 10° extension are 20° of thigh flexion and extension from the
    /// vertical); −5° is the value for which the whole-body COM is, on average over the
    /// cycle, above the nominal centre-of-pressure path of the feet (the pelvis fit cannot
    /// change that mean: −10° puts the COP 8 cm ahead of it, 0° 6 cm behind) while both feet
    /// reach the floor in double support.
    pub pelvis_tilt_mean: f64,
    /// Pelvic tilt amplitude (twice per cycle). Default 2° (Perry 2010: about 4° total).
    pub pelvis_tilt_amplitude: f64,
    /// Pelvic obliquity (list) amplitude. Default 4° (contralateral drop in loading response).
    pub pelvis_list_amplitude: f64,
    /// Pelvic transverse rotation amplitude. Default 5° (Perry 2010: about 10° total).
    pub pelvis_rotation_amplitude: f64,
    /// Thorax rotation amplitude opposite to the pelvis (lumbar rotation = −(pelvis + this)).
    /// Default 3°.
    pub trunk_counter_rotation: f64,
    /// Vertical pelvis amplitude (twice per cycle), m, used when `fit_pelvis_height` is off.
    /// Default 0.025 (vertical excursion about 5 cm peak to peak).
    pub pelvis_vertical_amplitude: f64,
    /// Lateral pelvis amplitude, m, used when `fit_balance` is off. Default 0.02.
    pub pelvis_lateral_amplitude: f64,
    /// Periodic forward pelvis excursion (twice per cycle), m, used when `fit_balance` is off.
    /// Default 0.009 (speed fluctuation about ±0.1 m/s).
    pub pelvis_forward_amplitude: f64,
    /// Shoulder flexion mean and amplitude (counter-phase with the ipsilateral hip). Defaults
    /// −5° and 15° (Murray et al. 1967, *J. Bone Joint Surg.* 49-A: about 30° excursion).
    pub arm_flexion_mean: f64,
    pub arm_swing_amplitude: f64,
    /// Shoulder abduction (negative `arm_add`). Default 3°.
    pub arm_abduction: f64,
    /// Elbow flexion mean and amplitude (most flexed with the arm forward). Defaults 20° and 8°.
    pub elbow_flexion_mean: f64,
    pub elbow_flexion_amplitude: f64,
    /// Harmonics of the joint-angle series. Default 8.
    pub harmonics: usize,
    /// Fit `pelvis_ty` so that the stance feet stay on the floor. Default true.
    pub fit_pelvis_height: bool,
    /// Fit the periodic parts of `pelvis_tx` and `pelvis_tz` so that the required centre of
    /// pressure stays under the stance feet. Default true.
    pub fit_balance: bool,
    /// Right and left foot segments (contact bodies). Default `["calcn_r", "calcn_l"]`.
    pub feet: [String; 2],
}

impl Default for GaitParams {
    fn default() -> Self {
        let d = f64::to_radians;
        Self {
            speed: 1.3,
            cycle_duration: 1.1,
            double_support: 0.12,
            hip_flexion: [d(-10.0), d(30.0)],
            knee_flexion: [d(3.0), d(60.0)],
            knee_stance_flexion: d(18.0),
            ankle_angle: [d(-15.0), d(10.0)],
            hip_adduction_amplitude: d(5.0),
            hip_rotation_amplitude: d(4.0),
            pelvis_tilt_mean: d(-5.0),
            pelvis_tilt_amplitude: d(2.0),
            pelvis_list_amplitude: d(4.0),
            pelvis_rotation_amplitude: d(5.0),
            trunk_counter_rotation: d(3.0),
            pelvis_vertical_amplitude: 0.025,
            pelvis_lateral_amplitude: 0.02,
            pelvis_forward_amplitude: 0.009,
            arm_flexion_mean: d(-5.0),
            arm_swing_amplitude: d(15.0),
            arm_abduction: d(3.0),
            elbow_flexion_mean: d(20.0),
            elbow_flexion_amplitude: d(8.0),
            harmonics: 8,
            fit_pelvis_height: true,
            fit_balance: true,
            feet: ["calcn_r".to_string(), "calcn_l".to_string()],
        }
    }
}

impl GaitParams {
    /// Cadence, steps per minute.
    pub fn cadence(&self) -> f64 {
        120.0 / self.cycle_duration
    }

    /// Checks every field (finite, ordered ranges, plausible magnitudes).
    pub fn validate(&self) -> Result<()> {
        let bad = |name: &str, msg: String| {
            Err(Error::Settings {
                name: name.to_string(),
                msg,
            })
        };
        if !(self.speed.is_finite() && (0.0..=5.0).contains(&self.speed)) {
            return bad("speed", format!("must be in 0..5 m/s, got {}", self.speed));
        }
        if !(self.cycle_duration.is_finite() && (0.3..=5.0).contains(&self.cycle_duration)) {
            return bad(
                "cycle_duration",
                format!("must be in 0.3..5 s, got {}", self.cycle_duration),
            );
        }
        if !(self.double_support.is_finite() && (0.01..=0.4).contains(&self.double_support)) {
            return bad(
                "double_support",
                format!(
                    "must be a cycle fraction in 0.01..0.4, got {}",
                    self.double_support
                ),
            );
        }
        for (name, r) in [
            ("hip_flexion", self.hip_flexion),
            ("knee_flexion", self.knee_flexion),
            ("ankle_angle", self.ankle_angle),
        ] {
            if !(r[0].is_finite() && r[1].is_finite() && r[0] <= r[1] && r[1] - r[0] < PI) {
                return bad(
                    name,
                    format!("must be [min, max] in radians with min <= max, got {r:?}"),
                );
            }
        }
        let scalars = [
            ("knee_stance_flexion", self.knee_stance_flexion),
            ("hip_adduction_amplitude", self.hip_adduction_amplitude),
            ("hip_rotation_amplitude", self.hip_rotation_amplitude),
            ("pelvis_tilt_mean", self.pelvis_tilt_mean),
            ("pelvis_tilt_amplitude", self.pelvis_tilt_amplitude),
            ("pelvis_list_amplitude", self.pelvis_list_amplitude),
            ("pelvis_rotation_amplitude", self.pelvis_rotation_amplitude),
            ("trunk_counter_rotation", self.trunk_counter_rotation),
            ("arm_flexion_mean", self.arm_flexion_mean),
            ("arm_swing_amplitude", self.arm_swing_amplitude),
            ("arm_abduction", self.arm_abduction),
            ("elbow_flexion_mean", self.elbow_flexion_mean),
            ("elbow_flexion_amplitude", self.elbow_flexion_amplitude),
        ];
        for (name, v) in scalars {
            if !(v.is_finite() && v.abs() < PI) {
                return bad(name, format!("must be a finite angle in radians, got {v}"));
            }
        }
        for (name, v) in [
            ("pelvis_vertical_amplitude", self.pelvis_vertical_amplitude),
            ("pelvis_lateral_amplitude", self.pelvis_lateral_amplitude),
            ("pelvis_forward_amplitude", self.pelvis_forward_amplitude),
        ] {
            if !(v.is_finite() && v.abs() < 0.5) {
                return bad(
                    name,
                    format!("must be a finite length below 0.5 m, got {v}"),
                );
            }
        }
        if !(1..=32).contains(&self.harmonics) {
            return bad(
                "harmonics",
                format!("must be 1..32, got {}", self.harmonics),
            );
        }
        Ok(())
    }
}

/// Quintic smoothstep (C², 0 -> 1 on [0, 1]).
fn smoothstep(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    x * x * x * (10.0 + x * (-15.0 + 6.0 * x))
}

/// Cycle phase in [0, 1) of time `t`.
fn phase(params: &GaitParams, t: f64) -> f64 {
    (t / params.cycle_duration).rem_euclid(1.0)
}

/// Stance weights `(right, left)` at time `t`: smooth (C²) and summing to 1. The right heel
/// strikes at `t = 0`; weight passes from the trailing to the leading foot during each
/// double support (`params.double_support` of the cycle, quintic smoothstep), so right
/// stance is `[0, 0.5 + double_support]` of the cycle and left stance starts at 0.5.
pub fn contact_phases(params: &GaitParams, t: f64) -> (f64, f64) {
    let p = phase(params, t);
    let ds = params.double_support;
    let right = if p < ds {
        smoothstep(p / ds)
    } else if p < 0.5 {
        1.0
    } else if p < 0.5 + ds {
        1.0 - smoothstep((p - 0.5) / ds)
    } else {
        0.0
    };
    (right, 1.0 - right)
}

/// Progress through the current stance of a foot whose heel strikes at phase `strike`: 0 at
/// heel strike, 1 at toe-off (`0.5 + double_support` later); beyond 1 in swing.
pub(crate) fn stance_progress(params: &GaitParams, t: f64, strike: f64) -> f64 {
    let p = (phase(params, t) - strike).rem_euclid(1.0);
    p / (0.5 + params.double_support)
}

/// Key points (cycle phase, fraction of [min, max]) of the right hip flexion (Winter 2009,
/// Perry 2010): slightly below peak flexion at heel strike, peak extension in terminal
/// stance (~54 %), rapid flexion in initial swing, peak flexion from mid- to terminal swing
/// (~85–93 %).
const HIP_KEYS: [(f64, f64); 13] = [
    (0.00, 0.97),
    (0.10, 0.90),
    (0.20, 0.70),
    (0.30, 0.48),
    (0.40, 0.25),
    (0.50, 0.03),
    (0.54, 0.00),
    (0.60, 0.15),
    (0.65, 0.40),
    (0.70, 0.65),
    (0.77, 0.88),
    (0.85, 1.00),
    (0.93, 1.00),
];

/// Ankle (dorsiflexion) key points as fractions of [min, max]: plantarflexion after heel
/// strike (~7 %), peak dorsiflexion in terminal stance (~45 %), peak plantarflexion at
/// toe-off (62 %), back to neutral by mid-swing (~75 %) and slightly dorsiflexed for toe
/// clearance.
const ANKLE_KEYS: [(f64, f64); 13] = [
    (0.00, 0.60),
    (0.07, 0.36),
    (0.15, 0.60),
    (0.30, 0.80),
    (0.45, 1.00),
    (0.50, 0.90),
    (0.55, 0.65),
    (0.62, 0.00),
    (0.68, 0.40),
    (0.75, 0.68),
    (0.82, 0.76),
    (0.90, 0.68),
    (0.96, 0.62),
];

/// A knee key point: a fraction of [min, max], or a fraction of the loading-response peak
/// (`knee_stance_flexion`, itself expressed as a fraction of [min, max]).
#[derive(Clone, Copy, Debug)]
enum KneeKey {
    Range(f64),
    LoadingPeak(f64),
}

/// Knee flexion key points: near extension at heel strike, loading-response peak (~15 %),
/// extension in mid-stance (~40 %), about 38° at toe-off (62 %), swing peak (~72 %).
const KNEE_KEYS: [(f64, KneeKey); 16] = {
    use KneeKey::{LoadingPeak as P, Range as R};
    [
        (0.00, R(0.04)),
        (0.05, R(0.12)),
        (0.10, P(0.85)),
        (0.15, P(1.0)),
        (0.20, P(0.85)),
        (0.30, R(0.10)),
        (0.40, R(0.00)),
        (0.48, R(0.10)),
        (0.55, R(0.30)),
        (0.62, R(0.62)),
        (0.68, R(0.93)),
        (0.72, R(1.00)),
        (0.77, R(0.93)),
        (0.83, R(0.72)),
        (0.90, R(0.28)),
        (0.96, R(0.06)),
    ]
};

const CURVE_SAMPLES: usize = 512;

fn keyed_series(period: f64, keys: &[(f64, f64)], range: [f64; 2], harmonics: usize) -> Fourier {
    let pts: Vec<(f64, f64)> = keys
        .iter()
        .map(|&(p, f)| (p, range[0] + f * (range[1] - range[0])))
        .collect();
    Fourier::from_samples(period, &periodic_curve(&pts, CURVE_SAMPLES), harmonics)
}

/// One coordinate driven by the pattern: `q = base + rate t + series(t + shift)`.
#[derive(Clone, Debug, PartialEq)]
struct Channel {
    coordinate: usize,
    base: f64,
    rate: f64,
    shift: f64,
    series: Fourier,
}

impl Channel {
    fn eval(&self, t: f64) -> (f64, f64, f64) {
        let (v, d, dd) = self.series.eval(t + self.shift);
        (self.base + self.rate * t + v, self.rate + d, dd)
    }
}

/// The right-side series of every coordinate the pattern knows (anatomical sign, radians),
/// by OpenSim name. Left-side names get the same series shifted by half a cycle.
fn right_side_series(p: &GaitParams) -> Vec<(&'static str, Fourier)> {
    let tp = p.cycle_duration;
    let h = p.harmonics;
    let knee_frac = (p.knee_stance_flexion - p.knee_flexion[0])
        / (p.knee_flexion[1] - p.knee_flexion[0]).max(1e-9);
    let knee_keys: Vec<(f64, f64)> = KNEE_KEYS
        .iter()
        .map(|&(ph, key)| match key {
            KneeKey::Range(f) => (ph, f),
            KneeKey::LoadingPeak(f) => (ph, f * knee_frac),
        })
        .collect();
    let knee = keyed_series(tp, &knee_keys, p.knee_flexion, h);
    let one = |mean: f64, amp: f64, p0: f64| Fourier::harmonics(tp, mean, &[(1, amp, p0)]);
    let tilt_wave = Fourier::harmonics(tp, 0.0, &[(2, p.pelvis_tilt_amplitude, 0.2)]);
    let tilt = tilt_wave.add(&Fourier::constant(tp, p.pelvis_tilt_mean));
    // Obliquity: right side down (positive list) at 65 %, left side down at 15 %.
    let list = one(0.0, p.pelvis_list_amplitude, 0.65);
    let rotation = one(0.0, p.pelvis_rotation_amplitude, 0.0);
    vec![
        ("pelvis_tilt", tilt.clone()),
        ("pelvis_list", list.clone()),
        ("pelvis_rotation", rotation.clone()),
        (
            "hip_flexion_r",
            keyed_series(tp, &HIP_KEYS, p.hip_flexion, h),
        ),
        ("hip_adduction_r", one(0.0, p.hip_adduction_amplitude, 0.15)),
        ("hip_rotation_r", one(0.0, p.hip_rotation_amplitude, 0.3)),
        // OpenSim's knee_angle is negative in flexion.
        ("knee_angle_r", knee.scaled(-1.0)),
        (
            "ankle_angle_r",
            keyed_series(tp, &ANKLE_KEYS, p.ankle_angle, h),
        ),
        // The lumbar joint cancels most pelvic tilt and obliquity (upright trunk) and rotates
        // the thorax against the pelvis.
        (
            "lumbar_extension",
            tilt_wave
                .scaled(-0.8)
                .add(&Fourier::constant(tp, -p.pelvis_tilt_mean)),
        ),
        ("lumbar_bending", list.scaled(-0.8)),
        (
            "lumbar_rotation",
            one(
                0.0,
                p.pelvis_rotation_amplitude + p.trunk_counter_rotation,
                0.5,
            ),
        ),
        // Arm swing: right arm back at right heel strike.
        (
            "arm_flex_r",
            one(p.arm_flexion_mean, p.arm_swing_amplitude, 0.5),
        ),
        ("arm_add_r", Fourier::constant(tp, -p.arm_abduction)),
        ("arm_rot_r", Fourier::constant(tp, 0.0)),
        (
            "elbow_flex_r",
            one(p.elbow_flexion_mean, p.elbow_flexion_amplitude, 0.5),
        ),
    ]
}

/// A gait pattern for one model: evaluate with [`GaitPattern::eval`]. Building it runs the
/// pelvis fits (a few thousand inverse-dynamics evaluations; milliseconds in release).
#[derive(Clone, Debug)]
pub struct GaitPattern {
    params: GaitParams,
    nq: usize,
    defaults: Vec<f64>,
    channels: Vec<Channel>,
    /// The contact feet, when the model has them.
    feet: Option<Feet>,
}

impl GaitPattern {
    /// Builds the pattern for `model` (coordinates matched by OpenSim name; the others stay at
    /// their defaults) and runs the fits the parameters ask for.
    ///
    /// Errors: invalid parameters; a fit requested while the model lacks `pelvis_tx/ty/tz`,
    /// the foot segments or their heel and toe markers.
    pub fn new(model: &Model, params: &GaitParams) -> Result<Self> {
        params.validate()?;
        let tp = params.cycle_duration;
        let defaults = model.default_q();
        let mut channels = Vec::new();
        let find = |name: &str| model.coordinates().iter().position(|c| c.name == name);
        for (name, series) in right_side_series(params) {
            let mut push = |name: &str, shift: f64| {
                let Some(c) = find(name) else {
                    return;
                };
                let coordinate = &model.coordinates()[c];
                // A locked coordinate is a constant of the model: the truth leaves it there.
                if coordinate.locked {
                    return;
                }
                // Knee sign conventions differ between OpenSim models: Gait2354/2392's
                // knee_angle is negative in flexion (range -120..10 deg), the Rajagopal 2015
                // walker knee's positive (range 0..120 deg, clamped). The model's range says
                // which; the pattern is written for the negative one.
                let knee_flexes_positive =
                    name.starts_with("knee_angle") && coordinate.range[1] > -coordinate.range[0];
                channels.push(Channel {
                    coordinate: c,
                    base: 0.0,
                    rate: 0.0,
                    shift,
                    series: if knee_flexes_positive {
                        series.scaled(-1.0)
                    } else {
                        series.clone()
                    },
                });
            };
            push(name, 0.0);
            if let Some(base) = name.strip_suffix("_r") {
                push(&format!("{base}_l"), 0.5 * tp);
            }
        }
        let fit = params.fit_pelvis_height || params.fit_balance;
        let feet = match Feet::from_model(model, &params.feet) {
            Ok(f) => Some(f),
            Err(e) if fit => return Err(e),
            Err(_) => None,
        };
        // Pelvis translations: harmonic defaults (replaced by the fits).
        let translations = [
            (
                "pelvis_tx",
                params.speed,
                Fourier::harmonics(tp, 0.0, &[(2, params.pelvis_forward_amplitude, 0.125)]),
            ),
            (
                "pelvis_ty",
                0.0,
                Fourier::harmonics(tp, 0.0, &[(2, params.pelvis_vertical_amplitude, 0.25)]),
            ),
            (
                "pelvis_tz",
                0.0,
                Fourier::harmonics(tp, 0.0, &[(1, params.pelvis_lateral_amplitude, 0.25)]),
            ),
        ];
        let mut translation_channels = [None; 3];
        for (k, (name, rate, series)) in translations.into_iter().enumerate() {
            match find(name) {
                Some(c) => {
                    translation_channels[k] = Some(channels.len());
                    channels.push(Channel {
                        coordinate: c,
                        base: defaults[c],
                        rate,
                        shift: 0.0,
                        series,
                    });
                }
                None if fit => {
                    return Err(Error::unknown("coordinate", name, model.coordinate_names()));
                }
                None => {}
            }
        }
        let mut pattern = Self {
            params: params.clone(),
            nq: model.nq(),
            defaults,
            channels,
            feet,
        };
        if fit {
            // All three exist (checked above when fitting).
            let idx = translation_channels.map(|c| c.unwrap_or(0));
            pattern.fit_translations(model, idx)?;
        }
        Ok(pattern)
    }

    /// The parameters the pattern was built with.
    pub fn params(&self) -> &GaitParams {
        &self.params
    }

    /// The series driving coordinate `c` (without the linear forward progression of
    /// `pelvis_tx`), if the pattern drives it.
    pub fn series(&self, c: usize) -> Option<&Fourier> {
        self.channels
            .iter()
            .find(|ch| ch.coordinate == c)
            .map(|ch| &ch.series)
    }

    /// Coordinates, speeds and accelerations at time `t` (s) into `q`, `qd`, `qdd` (length
    /// `nq` each, else an error). Coordinates the pattern does not drive get their default
    /// value and zero speed and acceleration.
    pub fn eval(&self, t: f64, q: &mut [f64], qd: &mut [f64], qdd: &mut [f64]) -> Result<()> {
        for (what, v) in [("q", q.len()), ("qd", qd.len()), ("qdd", qdd.len())] {
            if v != self.nq {
                return Err(Error::shape(
                    format!("gait {what}"),
                    format!("{} values (nq)", self.nq),
                    v,
                ));
            }
        }
        if !t.is_finite() {
            return Err(Error::invalid("gait time", "a finite time in seconds", t));
        }
        q.copy_from_slice(&self.defaults);
        qd.fill(0.0);
        qdd.fill(0.0);
        for ch in &self.channels {
            let (v, d, dd) = ch.eval(t);
            q[ch.coordinate] = v;
            qd[ch.coordinate] = d;
            qdd[ch.coordinate] = dd;
        }
        Ok(())
    }

    /// The contact feet found in the model, if any.
    pub fn feet(&self) -> Option<&Feet> {
        self.feet.as_ref()
    }
}

/// Coordinates, speeds and accelerations of the gait pattern at time `t` into `q`, `qd`,
/// `qdd` (mapped by coordinate name). Builds a [`GaitPattern`] on every call (including its
/// fits): in a loop, build the pattern once and call [`GaitPattern::eval`].
pub fn gait_coordinates(
    model: &Model,
    params: &GaitParams,
    t: f64,
    q: &mut [f64],
    qd: &mut [f64],
    qdd: &mut [f64],
) -> Result<()> {
    GaitPattern::new(model, params)?.eval(t, q, qd, qdd)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn contact_weights_are_smooth_and_sum_to_one() {
        let p = GaitParams::default();
        let n = 2000;
        let mut prev = contact_phases(&p, -1e-9).0;
        for j in 0..=n {
            let t = p.cycle_duration * j as f64 / n as f64;
            let (r, l) = contact_phases(&p, t);
            assert!((r + l - 1.0).abs() < 1e-15 && (0.0..=1.0).contains(&r));
            // Lipschitz with the quintic's maximum slope 15/8 per double-support length.
            let dt = p.cycle_duration / n as f64;
            assert!((r - prev).abs() <= 1.875 * dt / (p.double_support * p.cycle_duration) + 1e-12);
            prev = r;
        }
        assert_eq!(contact_phases(&p, 0.0), (0.0, 1.0));
        assert_eq!(contact_phases(&p, 0.3 * p.cycle_duration), (1.0, 0.0));
        assert_eq!(contact_phases(&p, 0.8 * p.cycle_duration), (0.0, 1.0));
    }

    /// The pattern follows the model: a knee whose range says flexion is positive (the
    /// Rajagopal 2015 walker knee, 0..120 deg) flexes positively, and a locked coordinate
    /// stays at its default. Before, the Rajagopal knee was driven into hyperextension out
    /// of its clamped range and a locked elbow swung (synthetic truth IK could not follow:
    /// marker RMS 26 mm at 6 mm noise).
    #[test]
    #[allow(clippy::unwrap_used)] // tests: a failed unwrap is a failed test
    fn knee_sign_and_locked_coordinates_follow_the_model() {
        let model = crate::builtin::full_body(1.75, 72.0).unwrap();
        let params = GaitParams {
            fit_pelvis_height: false,
            fit_balance: false,
            ..Default::default()
        };
        let knee = model.coordinate_id("knee_angle_r").unwrap();
        let elbow = model.coordinate_id("elbow_flex_r").unwrap();
        let mut b = model.to_builder();
        b.coordinate_mut(knee).unwrap().range = [0.0, 2.0944];
        b.coordinate_mut(elbow).unwrap().locked = true;
        let changed = b.build().unwrap();
        let nq = model.nq();
        let (mut q0, mut q1) = (vec![0.0; nq], vec![0.0; nq]);
        let (mut qd, mut qdd) = (vec![0.0; nq], vec![0.0; nq]);
        let (p0, p1) = (
            GaitPattern::new(&model, &params).unwrap(),
            GaitPattern::new(&changed, &params).unwrap(),
        );
        let mut flexed = 0.0f64;
        for j in 0..50 {
            let t = params.cycle_duration * j as f64 / 50.0;
            p0.eval(t, &mut q0, &mut qd, &mut qdd).unwrap();
            p1.eval(t, &mut q1, &mut qd, &mut qdd).unwrap();
            assert_eq!(q1[knee.0], -q0[knee.0]);
            assert!(q0[knee.0] <= 1e-12, "Gait2354 convention: {}", q0[knee.0]);
            flexed = flexed.max(q1[knee.0]);
            assert_eq!(q1[elbow.0], changed.coordinates()[elbow.0].default);
        }
        assert!(flexed > 0.5, "peak knee flexion {flexed} rad");
    }
}
