//! The lab pipeline's model adjustment (issue 16): the observations of the standard
//! pipeline for [`crate::adjust`]'s estimate, the call in [`super::run`], and the
//! observations of a finished run for estimates over several trials (`rea adjust-model`).

use super::{PipelineResult, PipelineSettings};
use crate::adjust::{
    AdjustMode, ModelAdjustment, Observations, adjust_from_observations, measured_wrenches,
};
use crate::contact::GroundReaction;
use crate::error::{Error, Result};
use crate::model::Model;

/// The observations of the standard pipeline: the filtered `[q, q̇, q̈]` (whole trial,
/// `n_frames x nq`) of frames `a..=b` and the measured total reaction low-pass filtered
/// like the coordinates (zero-lag Butterworth of `settings.filter`'s order at the
/// coordinates' cutoff `cutoff_hz`, over the whole trial). Filtering both sides of the equations alike
/// is what removes the bias that different cutoffs put into inverse dynamics (Kristianslund
/// E., Krosshaug T., van den Bogert A.J. 2012, "Effect of low pass filtering on joint
/// moments from inverse dynamics: implications for injury prevention", *J. Biomech.*
/// 45(4):666-671); measured on the synthetic wrong
/// torso without noise (tests/rust/adjust.rs): with the reactions at the pipeline's 50 Hz
/// the torso COM came out 10 mm off, with them at the kinematic cutoff 0.1 mm.
pub fn pipeline_observations(
    qqq: [&[f64]; 3],
    nq: usize,
    contacts: &[GroundReaction],
    (a, b): (usize, usize),
    rate: f64,
    settings: &PipelineSettings,
    cutoff_hz: f64,
) -> Result<Observations> {
    let nf = qqq[0].len() / nq.max(1);
    let w = measured_wrenches(contacts, 0..nf);
    let fc = cutoff_hz;
    let flat: Vec<f64> = w.iter().flatten().copied().collect();
    let filtered = if fc < 0.5 * rate && nf > 2 {
        let pad = ((settings.pad_seconds * rate).round() as usize).clamp(1, nf - 1);
        crate::signal::ZeroLagLowpass::new(
            settings.filter.order,
            fc,
            rate,
            Some(pad),
            settings.filter.cutoff_correction,
        )?
        .apply_channels(&flat, 6)?
    } else {
        flat
    };
    Ok(Observations {
        q: qqq[0][a * nq..(b + 1) * nq].to_vec(),
        qd: qqq[1][a * nq..(b + 1) * nq].to_vec(),
        qdd: qqq[2][a * nq..(b + 1) * nq].to_vec(),
        wrench: (a..=b)
            .map(|k| std::array::from_fn(|i| filtered[k * 6 + i]))
            .collect(),
        correlation_frames: (rate / (2.0 * fc)).max(1.0),
        // The pipeline's uniform time base (crate::time_base): frame k at k / rate from the
        // trial's first.
        time: (a..=b).map(|k| k as f64 / rate).collect(),
        trial_starts: Vec::new(),
    })
}

/// The pipeline's call ([`super::run`]): the estimate from
/// [`pipeline_observations`] of the window `(a, b)`, frames at `rate` Hz filtered at
/// `cutoff_hz`. When nothing is to be applied (mode
/// `none`), a failed estimate is a warning, not an error.
pub fn adjust_in_pipeline(
    model: &Model,
    qqq: [&[f64]; 3],
    contacts: &[GroundReaction],
    window: (usize, usize),
    (rate, cutoff_hz): (f64, f64),
    settings: &PipelineSettings,
    warnings: &mut Vec<String>,
) -> Result<(Option<ModelAdjustment>, Option<Model>)> {
    let adj = &settings.rea.adjust_model;
    let out = pipeline_observations(qqq, model.nq(), contacts, window, rate, settings, cutoff_hz)
        .and_then(|obs| adjust_from_observations(model, &obs, adj, warnings));
    match out {
        Ok((a, m)) => Ok((Some(a), m)),
        Err(e) if adj.mode == AdjustMode::None => {
            warnings.push(format!("model adjustment not estimated: {e}"));
            Ok((None, None))
        }
        Err(e) => Err(e),
    }
}

/// The observations of a finished pipeline run (its filtered kinematics and reactions over
/// its window; `time` = the trial's marker times), for estimates over several trials
/// ([`Observations::append`], `rea adjust-model`).
pub fn observations_from_result(
    model: &Model,
    res: &PipelineResult,
    time: &[f64],
    settings: &PipelineSettings,
) -> Result<Observations> {
    let n = time.len();
    if n < 2 || time[n - 1] <= time[0] {
        return Err(Error::shape("trial time", "at least 2 increasing times", n));
    }
    let rate = (n - 1) as f64 / (time[n - 1] - time[0]);
    pipeline_observations(
        [&res.q_filtered, &res.qd_filtered, &res.qdd_filtered],
        model.nq(),
        &res.reactions,
        (res.window[0], res.window[1]),
        rate,
        settings,
        res.coordinate_cutoff.hz,
    )
}

/// [`super::run`], and when it applied a model adjustment, a second run on the model as
/// given (same trial and settings, adjustment `none`) whose fidelity verdict goes into
/// the adjustment's `fidelity_without_adjustment` (issue 16: "the fidelity checks with and
/// without adjustment"). The second run doubles the time of an adjusted run; its
/// warnings are dropped (they repeat the first run's). If it fails, the reason is
/// reported instead of the verdict and the adjusted result is still returned. A cancelling
/// observer (Ctrl-C) cancels the second run's optimiser at its first iteration too.
pub fn run_compared(
    model: &Model,
    trial: &super::LabTrial,
    ik_weights: Option<&[f64]>,
    settings: &PipelineSettings,
    observer: &mut dyn crate::optimize::Observer,
) -> Result<PipelineResult> {
    let mut res = super::run(model, trial, ik_weights, settings, observer)?;
    if res.adjusted_model.is_none() {
        return Ok(res);
    }
    let mut plain = settings.clone();
    plain.rea.adjust_model.mode = AdjustMode::None;
    let without = match super::run(model, trial, ik_weights, &plain, observer) {
        Ok(r) => Ok(super::results::fidelity_json(&r.fidelity)),
        Err(e) => Err(e.to_string()),
    };
    if let Some(adj) = res.model_adjustment.as_mut() {
        adj.without_adjustment = Some(without);
    }
    Ok(res)
}
