//! Model errors: estimate mass and centre-of-mass corrections from the whole-body equations,
//! apply them, report them (issue 16).
//!
//! REA makes the six whole-body equations (paper eq. 1-2) hold exactly, so a wrong total
//! mass or a torso centre of mass a few cm off has to be absorbed by the kinematics and the
//! reactions. The equations are linear in each segment's inertial parameters
//! ([`regressor`]), so the standard pipeline's kinematics (IK, filtered; q, q̇, q̈ per frame)
//! and the measured reactions determine corrections by least squares ([`estimate`]):
//! - `mass`: one mass factor for the whole body (RRA's recommended mass change, distributed
//!   over the segments in proportion to their masses as RRA's log advises; the vertical
//!   force balance `dm = mean F_y residual / g` is its first-order version),
//! - `com`: the centre of mass of chosen segments (default the torso, as RRA's
//!   `adjust_com_to_reduce_residuals` with `adjusted_com_body` = torso),
//! - `mass+com`: both, the mass change shared between the COM segments and the rest of the
//!   body as the data say (prior: the model's distribution),
//! - `segments`: bounded segment-group masses with a prior toward the model
//!   (AddBiomechanics optimises bounded segment masses: Werling K. et al. 2023,
//!   "AddBiomechanics: Automating model scaling, inverse kinematics, and inverse dynamics
//!   from human motion data through sequential optimization", *PLOS ONE* 18,
//!   e0295152, doi:10.1371/journal.pone.0295152) plus the COMs.
//!
//! The default (`none`) estimates the `mass+com` set and reports it, but REA runs on the
//! model as given: estimate and report always, apply only when asked (issue 16; the
//! evidence for keeping it so is in docs/subject01.md, "Model adjustment").

pub mod estimate;
pub mod regressor;
pub mod report;

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use serde_json::{Value, json};

pub use estimate::{Estimate, Observations, Problem};

use crate::contact::GroundReaction;
use crate::error::{Error, Result};
use crate::model::{Model, SegmentId};

/// What is estimated and applied.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum AdjustMode {
    /// Estimate the `mass+com` set and report it; REA runs on the model as given.
    #[default]
    #[serde(rename = "none")]
    None,
    #[serde(rename = "com")]
    Com,
    #[serde(rename = "mass")]
    Mass,
    #[serde(rename = "mass+com")]
    MassCom,
    #[serde(rename = "segments")]
    Segments,
}

impl AdjustMode {
    /// Parses the CLI spelling (`none|com|mass|mass+com|segments`).
    pub fn parse(s: &str) -> Result<Self> {
        Ok(match s {
            "none" => Self::None,
            "com" => Self::Com,
            "mass" => Self::Mass,
            "mass+com" => Self::MassCom,
            "segments" => Self::Segments,
            _ => {
                return Err(Error::invalid(
                    "--adjust-model",
                    "one of none, com, mass, mass+com, segments",
                    s,
                ));
            }
        })
    }
    pub fn as_str(&self) -> &'static str {
        match self {
            Self::None => "none",
            Self::Com => "com",
            Self::Mass => "mass",
            Self::MassCom => "mass+com",
            Self::Segments => "segments",
        }
    }
}

/// Settings of the model adjustment (`[rea.adjust_model]` of --config; Python
/// `adjust_model={...}` or `adjust_model="mass+com"` through `mode`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AdjustSettings {
    /// What is applied (see [`AdjustMode`]). Default `none`: estimated and reported only.
    pub mode: AdjustMode,
    /// Segments whose centre of mass is estimated. Default `["torso"]` (RRA's
    /// `adjusted_com_body` in OpenSim's gait examples); a name the model lacks is an error
    /// unless the list is the default, which is then skipped with a warning.
    pub com_segments: Vec<String>,
    /// Which components of those centres of mass are estimated (segment axes), a subset of
    /// `"xyz"`. Default `"xz"`: the horizontal ones, as RRA adjusts the torso COM to remove
    /// the mean MX and MZ residual moments (OpenSim RRA documentation); the vertical one is
    /// seen only through horizontal accelerations and tilts and was barely identifiable
    /// (posterior SD 38 mm on subject01 0.75-1.25 s, 40 mm on one synthetic cycle without
    /// noise; with the HAC standard errors, at 6 mm noise, SE 26-48 mm and a whitened
    /// singular value of 0.7-1.5 against the 50 mm prior, docs/subject01.md). The others
    /// stay at the model's values.
    pub com_axes: String,
    /// Segment groups of the `segments` mode (each list scales together). Empty (default):
    /// one group per segment, left and right (`_r`/`_l`) paired.
    pub mass_groups: Vec<Vec<String>>,
    /// Bounds of a mass factor. Default [0.7, 1.3]: rea's choice, wider than the mass
    /// errors of scaled generic models (RRA's recommended changes of a few kg on 70 kg) and
    /// narrow enough that an unobservable group cannot run away.
    pub mass_bounds: [f64; 2],
    /// Prior SD of a mass factor (relative to the model). Default 0.1: rea's choice, a
    /// moderate prior; the spread of segment mass fractions between body-segment tables is
    /// larger: the trunk is 0.497 of body mass in Dempster's cadaver data (Dempster W.T.
    /// 1955, "Space requirements of the seated operator", WADC Technical Report 55-159,
    /// Wright-Patterson AFB) as tabulated by Winter D.A. (2009) *Biomechanics and Motor
    /// Control of Human Movement*, 4th ed., Table 4.1, and 0.4346 in de Leva P. (1996)
    /// *J. Biomech.* 29(9):1223-1230, Table 4 (male), 14 % less; the thigh 0.100 and
    /// 0.1416 (part of these differences is the tables' different segment end points).
    pub mass_prior_sd: f64,
    /// Largest change of an estimated centre of mass, per axis, m. Default 0.1: rea's
    /// choice (RRA's torso COM changes are a few cm).
    pub com_bound_m: f64,
    /// Prior SD of an estimated centre of mass, per axis, m. Default 0.05 (rea's choice:
    /// looser than any plausible model error, so the data decide wherever they can).
    pub com_prior_sd_m: f64,
    /// Scale of the residual force and moment rows, N and N m. Default 15 N and 50 N m:
    /// the upper ends of the RMS residual ranges of OpenSim's "Simulation with OpenSim -
    /// Best Practices" page (RMS residual forces 5-15 N, moments below 50 N m), which
    /// accompanies Hicks J.L. et al. (2015) "Is my model good enough? Best practices for
    /// verification and validation of musculoskeletal models and simulations of movement",
    /// *J. Biomech. Eng.* 137(2):020905 (the pass marks of `pipeline::results`), so that a
    /// force and a moment residual at the threshold weigh the same.
    pub row_scale: [f64; 2],
}

impl Default for AdjustSettings {
    fn default() -> Self {
        Self {
            mode: AdjustMode::None,
            com_segments: vec!["torso".into()],
            com_axes: "xz".into(),
            mass_groups: Vec::new(),
            mass_bounds: [0.7, 1.3],
            mass_prior_sd: 0.1,
            com_bound_m: 0.1,
            com_prior_sd_m: 0.05,
            row_scale: [15.0, 50.0],
        }
    }
}

impl AdjustSettings {
    /// Checks every field.
    pub fn validate(&self) -> Result<()> {
        let bad = |name: &str, msg: String| {
            Err(Error::Settings {
                name: format!("adjust_model.{name}"),
                msg,
            })
        };
        let [a, b] = self.mass_bounds;
        if !(a.is_finite() && b.is_finite() && 0.0 < a && a <= 1.0 && 1.0 <= b) {
            return bad(
                "mass_bounds",
                format!(
                    "must be [lo, hi] with 0 < lo <= 1 <= hi, got {:?}",
                    self.mass_bounds
                ),
            );
        }
        if self.com_axes.is_empty() || !self.com_axes.chars().all(|c| "xyz".contains(c)) {
            return bad(
                "com_axes",
                format!(
                    "must be a non-empty subset of \"xyz\", got {:?}",
                    self.com_axes
                ),
            );
        }
        for (name, v) in [
            ("mass_prior_sd", self.mass_prior_sd),
            ("com_bound_m", self.com_bound_m),
            ("com_prior_sd_m", self.com_prior_sd_m),
            ("row_scale[0]", self.row_scale[0]),
            ("row_scale[1]", self.row_scale[1]),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(name, format!("must be a finite number > 0, got {v}"));
            }
        }
        Ok(())
    }

    /// The estimation problem of `mode` on `model` (`mode = None` gives the `mass+com`
    /// set, which is what is reported when nothing is applied). Warnings go to `warnings`.
    pub fn problem(
        &self,
        model: &Model,
        mode: AdjustMode,
        warnings: &mut Vec<String>,
    ) -> Result<Problem> {
        self.validate()?;
        let coms = if mode == AdjustMode::Mass {
            Vec::new()
        } else {
            self.com_segment_ids(model, warnings)?
        };
        let groups = self.mass_groups_of(model, mode, &coms)?;
        Ok(Problem {
            groups: groups.into_iter().filter(|(_, m)| !m.is_empty()).collect(),
            coms,
            com_axes: ['x', 'y', 'z'].map(|c| self.com_axes.contains(c)),
            mass_bounds: self.mass_bounds,
            mass_prior_sd: self.mass_prior_sd,
            com_bound: self.com_bound_m,
            com_prior_sd: self.com_prior_sd_m,
            force_scale: self.row_scale[0],
            moment_scale: self.row_scale[1],
        })
    }

    /// The segments of `com_segments` whose centre of mass is estimated: a massless one is
    /// skipped with a warning, a name the model lacks is an error unless the list is the
    /// default (then a warning).
    fn com_segment_ids(&self, model: &Model, warnings: &mut Vec<String>) -> Result<Vec<SegmentId>> {
        let default = self.com_segments == AdjustSettings::default().com_segments;
        let mut coms = Vec::new();
        for name in &self.com_segments {
            match model.segment_id(name) {
                Ok(s) if model.segments()[s.0].mass > 0.0 => coms.push(s),
                Ok(_) => warnings.push(format!(
                    "model adjustment: segment '{name}' has no mass; its centre of mass is not estimated"
                )),
                Err(_) if default => warnings.push(format!(
                    "model adjustment: the model has no segment '{name}' (the default com_segments); no centre of mass is estimated"
                )),
                Err(e) => return Err(e),
            }
        }
        Ok(coms)
    }

    /// The mass groups of `mode` (named; possibly empty ones, which the caller drops):
    /// none for `com`; the whole body for `mass`; the COM segments and the rest for
    /// `mass+com` (and `none`); for `segments` the configured groups or the symmetric
    /// pairs ([`symmetric_groups`]).
    fn mass_groups_of(
        &self,
        model: &Model,
        mode: AdjustMode,
        coms: &[SegmentId],
    ) -> Result<Vec<(String, Vec<SegmentId>)>> {
        let massive: Vec<SegmentId> = (0..model.n_segments())
            .filter(|&s| model.segments()[s].mass > 0.0)
            .map(SegmentId)
            .collect();
        Ok(match mode {
            AdjustMode::Com => Vec::new(),
            AdjustMode::Mass => vec![("all".into(), massive)],
            AdjustMode::None | AdjustMode::MassCom if coms.is_empty() => {
                vec![("all".into(), massive)]
            }
            AdjustMode::None | AdjustMode::MassCom => {
                let name = coms
                    .iter()
                    .map(|s| model.segments()[s.0].name.as_str())
                    .collect::<Vec<_>>()
                    .join("+");
                let rest = massive.into_iter().filter(|s| !coms.contains(s)).collect();
                vec![(name, coms.to_vec()), ("rest".into(), rest)]
            }
            AdjustMode::Segments if self.mass_groups.is_empty() => {
                symmetric_groups(model, &massive)
            }
            AdjustMode::Segments => self.configured_groups(model)?,
        })
    }

    /// `mass_groups` resolved to segments; a segment in two groups is an error.
    fn configured_groups(&self, model: &Model) -> Result<Vec<(String, Vec<SegmentId>)>> {
        let mut out = Vec::new();
        let mut seen = Vec::new();
        for g in &self.mass_groups {
            let mut ids = Vec::new();
            for name in g {
                let s = model.segment_id(name)?;
                if seen.contains(&s) {
                    return Err(Error::Settings {
                        name: "adjust_model.mass_groups".into(),
                        msg: format!("segment '{name}' is in two groups"),
                    });
                }
                seen.push(s);
                ids.push(s);
            }
            out.push((g.join("+"), ids));
        }
        Ok(out)
    }
}

/// One group per massive segment, a `_r` segment paired with its `_l` twin.
fn symmetric_groups(model: &Model, massive: &[SegmentId]) -> Vec<(String, Vec<SegmentId>)> {
    let mut out: Vec<(String, Vec<SegmentId>)> = Vec::new();
    let mut used = vec![false; model.n_segments()];
    for &s in massive {
        if used[s.0] {
            continue;
        }
        used[s.0] = true;
        let name = &model.segments()[s.0].name;
        let twin = name
            .strip_suffix("_r")
            .map(|b| format!("{b}_l"))
            .or_else(|| name.strip_suffix("_l").map(|b| format!("{b}_r")))
            .and_then(|t| model.segment_id(&t).ok())
            .filter(|t| massive.contains(t) && !used[t.0]);
        match twin {
            Some(t) => {
                used[t.0] = true;
                let base = name.trim_end_matches("_r").trim_end_matches("_l");
                out.push((format!("{base}_r+{base}_l"), vec![s, t]));
            }
            None => out.push((name.clone(), vec![s])),
        }
    }
    out
}

/// The measured total reaction of frames `frames` (force, then moment about the world
/// origin, world axes; contacts off carry nothing).
pub fn measured_wrenches(
    contacts: &[GroundReaction],
    frames: std::ops::Range<usize>,
) -> Vec<[f64; 6]> {
    frames
        .map(|k| {
            let mut w = [0.0; 6];
            for c in contacts.iter().filter(|c| c.on[k]) {
                let f = crate::spatial::Vec3::from(c.force[k]);
                let p = crate::spatial::Vec3::from(c.point[k]);
                let n = p.cross(&f) + crate::spatial::Vec3::from(c.moment[k]);
                for i in 0..3 {
                    w[i] += f[i];
                    w[3 + i] += n[i];
                }
            }
            w
        })
        .collect()
}

/// A copy of `model` with the estimate applied: every segment of a mass group has mass and
/// inertia scaled by its factor, every COM segment its estimated centre of mass (inertia
/// about the centre of mass kept, as RRA moves the COM).
pub fn adjusted_model(model: &Model, est: &Estimate) -> Result<Model> {
    let mut m = model.clone();
    for s in 0..model.n_segments() {
        let (alpha, com) = est.segment(model, SegmentId(s));
        let sg = &model.segments()[s];
        if alpha != 1.0 || com != sg.com {
            m = m.with_segment_inertia(SegmentId(s), alpha * sg.mass, com, sg.inertia * alpha)?;
        }
    }
    Ok(m)
}

/// Residual statistics as summary.json's `residuals_before` (per component RMS and max).
fn residual_json(r: &[[f64; 6]]) -> Value {
    let mut out = serde_json::Map::new();
    for (j, c) in ["FX", "FY", "FZ", "MX", "MY", "MZ"].iter().enumerate() {
        let n = r.len().max(1) as f64;
        let rms = (r.iter().map(|x| x[j] * x[j]).sum::<f64>() / n).sqrt();
        let max = r.iter().map(|x| x[j].abs()).fold(0.0, f64::max);
        out.insert(c.to_string(), json!({ "rms": rms, "max": max }));
    }
    Value::Object(out)
}

/// The estimate, whether it was applied, and everything summary.json reports about it.
#[derive(Clone, Debug)]
pub struct ModelAdjustment {
    pub applied: bool,
    pub mode: AdjustMode,
    pub estimate: Estimate,
    /// Frames used (all trials).
    pub n_frames: usize,
    /// Seconds spent estimating.
    pub seconds: f64,
    /// When the adjustment was applied: the fidelity verdict (summary.json's `fidelity`
    /// layout) of REA on the model as given, from a second run of the pipeline
    /// (`pipeline::adjust::run_compared`), or why it is missing; `None` = not computed.
    pub without_adjustment: Option<Result<Value, String>>,
}

impl ModelAdjustment {
    /// `summary.json`'s `model_adjustment` (issue 16's names are a contract):
    /// `{"applied", "total_mass_kg": {"before", "after", "se"}, "segments": {"<segment>":
    /// {"mass_kg": {"before", "after", "se", "at_bound"}, "com_m": {"before", "after",
    /// "se"}}}}`, COMs in the segment's own frame; plus `mode`, `residuals_before` /
    /// `residuals_after` (standard pipeline with the model / with the estimate, world axes,
    /// moments about the base origin), `identifiability`, `parameters`, and
    /// `fidelity_without_adjustment` (the verdict of REA on the model as given, when the
    /// adjustment was applied; else null) with `fidelity_without_adjustment_note` saying
    /// where it comes from or why it is null.
    pub fn to_json(&self, model: &Model) -> Value {
        let est = &self.estimate;
        let (after, mass_se) = total_mass_after(est, model);
        let segments = segments_json(est, model);
        json!({
            "applied": self.applied,
            "mode": self.mode.as_str(),
            "total_mass_kg": { "before": model.total_mass(), "after": after, "se": mass_se },
            "segments": segments,
            "residuals_before": residual_json(&est.residual_before),
            "residuals_after": residual_json(&est.residual_after),
            "residual_frame": "standard pipeline (IK, filtered) with the model's and with the estimated parameters; world axes, moments about the base segment origin",
            "rra_mass_change_kg": rra_mass_change(model, &est.residual_before),
            "identifiability": {
                "parameters": est.parameters.iter().map(|p| p.name.clone()).collect::<Vec<_>>(),
                "singular_values": est.singular_values,
                "singular_values_note": "of the regressor with rows divided by the residual SD times the square root of the design effect and columns scaled by the prior SD; below 1 the prior dominates",
                "unidentifiable": est.unidentifiable,
                "residual_sd_weighted": est.sigma,
                "interval_frames": est.interval_frames,
                "se_bandwidth_rows": est.se_bandwidth_rows,
                "se_fixed_b": est.se_fixed_b,
                "se_fixed_b_mean": est.se_fixed_b_mean,
                "se_correlation_lengths": est.se_correlation_lengths,
                "design_effect": est.design_effect,
                "standard_errors_note": "HAC sandwich (Newey-West, Bartlett kernel over se_bandwidth_rows rows: the interval length plus the filtered kinematics' correlation) of the MAP estimate, the prior in the bread, its meat divided by the kernel's fixed-b mean se_fixed_b_mean at b = se_fixed_b = (bandwidth + 1) / rows (Kiefer & Vogelsang 2005; short windows); design_effect = its variance over that of independent rows; se_correlation_lengths = frames over the kinematics' correlation length rate / (2 f_c)",
                "interval_frames_note": "the fit uses the integral (momentum) form of the whole-body equations over intervals of this many frames (no accelerations); null: the acceleration form (too few continuous frames)",
            },
            "parameters": est.parameters,
            "standard_errors_reliable": est.se_reliable,
            "standard_errors_reliable_note": se_reliable_note(est),
            "n_frames": self.n_frames,
            "iterations": est.iterations,
            "seconds": self.seconds,
            "fidelity_without_adjustment": match &self.without_adjustment {
                Some(Ok(f)) => f.clone(),
                _ => Value::Null,
            },
            "fidelity_without_adjustment_note": match (&self.without_adjustment, self.applied) {
                (Some(Ok(_)), _) => "REA on the model as given, same trial and settings (a second run of the pipeline); summary.json's fidelity is the run on the adjusted model".to_string(),
                (Some(Err(why)), _) => format!("not available: {why}"),
                (None, false) => "the adjustment was not applied: summary.json's fidelity is the run on the model as given".to_string(),
                (None, true) => "not computed (the adjustment was estimated outside a pipeline run)".to_string(),
            },
        })
    }
}

/// Why the standard errors can or cannot be trusted (`standard_errors_reliable_note`).
fn se_reliable_note(est: &Estimate) -> String {
    if est.se_reliable {
        format!(
            "the frames span {:.1} correlation lengths of the filtered kinematics (at least {}); the SEs of a window this short are themselves uncertain",
            est.se_correlation_lengths,
            estimate::MIN_CORRELATION_LENGTHS
        )
    } else {
        format!(
            "too short: the frames span {:.1} correlation lengths of the filtered kinematics, fewer than {} (one period of the kinematic cutoff), about one independent sample of the noise: no standard error from them is honest, the ones given are not",
            est.se_correlation_lengths,
            estimate::MIN_CORRELATION_LENGTHS
        )
    }
}

/// The total mass at the estimate `est` of `model` and its standard error, kg:
/// `M = Σ_g α_g m_g + fixed`, its variance `∇Mᵀ C ∇M` with the covariance `C` of the estimate.
fn total_mass_after(est: &Estimate, model: &Model) -> (f64, f64) {
    let p = &est.problem;
    let mut grad = vec![0.0; est.parameters.len()];
    let mut after = 0.0;
    for s in 0..model.n_segments() {
        let (alpha, _) = est.segment(model, SegmentId(s));
        after += alpha * model.segments()[s].mass;
    }
    for (g, (_, members)) in p.groups.iter().enumerate() {
        grad[g] = members.iter().map(|s| model.segments()[s.0].mass).sum();
    }
    let np = grad.len();
    let var: f64 = (0..np)
        .map(|a| {
            (0..np)
                .map(|b| grad[a] * est.covariance[(a, b)] * grad[b])
                .sum::<f64>()
        })
        .sum();
    (after, var.max(0.0).sqrt())
}

/// `model_adjustment.segments` of [`ModelAdjustment::to_json`]: each segment with an
/// estimated mass or COM, its mass and COM before and after, their SEs and whether a
/// bound holds them.
fn segments_json(est: &Estimate, model: &Model) -> serde_json::Map<String, Value> {
    let p = &est.problem;
    let mut segments = serde_json::Map::new();
    for s in 0..model.n_segments() {
        let sid = SegmentId(s);
        let group = p.groups.iter().position(|(_, m)| m.contains(&sid));
        let com_k = p.coms.iter().position(|c| *c == sid);
        if group.is_none() && com_k.is_none() {
            continue;
        }
        let sg = &model.segments()[s];
        let (alpha, com) = est.segment(model, sid);
        let mass = match group {
            Some(g) => json!({
                "before": sg.mass, "after": alpha * sg.mass,
                "se": sg.mass * est.parameters[g].se,
                "at_bound": est.parameters[g].at_bound,
            }),
            None => {
                json!({ "before": sg.mass, "after": sg.mass, "se": 0.0, "at_bound": false })
            }
        };
        // A component held at the model's value has SE 0.
        let com_se = com_k.map(|_| {
            [0, 1, 2].map(|a| est.com_index(sid, a).map_or(0.0, |i| est.parameters[i].se))
        });
        let com_at_bound = (0..3).any(|a| {
            est.com_index(sid, a)
                .is_some_and(|i| est.parameters[i].at_bound)
        });
        segments.insert(
            sg.name.clone(),
            json!({
                "mass_kg": mass,
                "com_m": {
                    "before": [sg.com.x, sg.com.y, sg.com.z],
                    "after": [com.x, com.y, com.z],
                    "se": com_se.map(|v| v.to_vec()),
                    "at_bound": com_at_bound,
                },
            }),
        );
    }
    segments
}

/// RRA's recommended mass change: `dm = mean(F_y residual) / g` (OpenSim RRA's log, "Total
/// mass change"), from the standard residuals `r` (force rows world axes). Negative when the
/// model is too heavy. Gravity along −y assumed by RRA; here along the model's gravity.
pub fn rra_mass_change(model: &Model, r: &[[f64; 6]]) -> f64 {
    let g = model.gravity();
    let gn = g.norm();
    if r.is_empty() || gn == 0.0 {
        return 0.0;
    }
    let up = -g / gn;
    let mean: f64 = r
        .iter()
        .map(|x| x[0] * up.x + x[1] * up.y + x[2] * up.z)
        .sum::<f64>()
        / r.len() as f64;
    -mean / gn
}

/// Estimates (and, when `settings.mode` asks, prepares the adjusted model) from the
/// observations (see [`Observations`]). Returns the report and the adjusted model when
/// applied.
pub fn adjust_from_observations(
    model: &Model,
    obs: &Observations,
    settings: &AdjustSettings,
    warnings: &mut Vec<String>,
) -> Result<(ModelAdjustment, Option<Model>)> {
    let t0 = std::time::Instant::now();
    // Reported only (mode none): the default runs say nothing new about the model.
    let mut scratch = Vec::new();
    let sink = if settings.mode == AdjustMode::None {
        &mut scratch
    } else {
        warnings
    };
    let problem = settings.problem(model, settings.mode, sink)?;
    let est = estimate::estimate(model, obs, &problem)?;
    if !est.se_reliable {
        sink.push(format!(
            "model adjustment: {} frames span {:.1} correlation lengths of the filtered kinematics (fewer than {}: one period of the kinematic cutoff); the standard errors of the estimate are not meaningful",
            obs.n_frames(),
            est.se_correlation_lengths,
            estimate::MIN_CORRELATION_LENGTHS
        ));
    }
    let applied = settings.mode != AdjustMode::None;
    let adjusted = if applied {
        Some(adjusted_model(model, &est)?)
    } else {
        None
    };
    Ok((
        ModelAdjustment {
            applied,
            mode: settings.mode,
            estimate: est,
            n_frames: obs.n_frames(),
            seconds: t0.elapsed().as_secs_f64(),
            without_adjustment: None,
        },
        adjusted,
    ))
}

/// Segment masses and COMs of a model by name (for comparisons and tests).
pub fn inertial_table(model: &Model) -> BTreeMap<String, (f64, [f64; 3])> {
    model
        .segments()
        .iter()
        .map(|s| (s.name.clone(), (s.mass, [s.com.x, s.com.y, s.com.z])))
        .collect()
}
