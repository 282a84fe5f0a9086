//! `rea bench long`: a long synthetic trial through the whole lab pipeline, for the time and
//! the peak memory a long recording needs (issue "lab pipeline", point 9: 10 minutes at
//! 120 Hz under 500 MB).

use std::ops::ControlFlow;

use rea_core::optimize::Progress;
use rea_core::pipeline::{PipelineSettings, run};
use rea_core::rea::OptimizeMode;
use rea_core::synth::{SynthSettings, synthesize};

use crate::Failure;

/// Peak resident set size of this process so far, bytes (`VmHWM` of /proc/self/status;
/// `None` where that file does not exist).
pub(crate) fn peak_rss() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// Synthesizes `minutes` of built-in walking at `rate` Hz with 6 mm marker noise and runs
/// the pipeline on all of it (IK, filtering, REA `optimize`); prints stage times and the
/// peak memory, and returns them as JSON.
pub(crate) fn bench_long(
    minutes: f64,
    rate: f64,
    optimize: OptimizeMode,
    quiet: bool,
) -> Result<serde_json::Value, Failure> {
    if !(minutes.is_finite() && minutes > 0.0 && rate.is_finite() && rate > 0.0) {
        return Err(Failure::input(format!(
            "--minutes and --rate must be > 0, got {minutes} and {rate}"
        )));
    }
    let model = rea_core::builtin::full_body(1.75, 72.0)?;
    let t0 = std::time::Instant::now();
    let trial = synthesize(
        &model,
        &SynthSettings {
            rate_hz: rate,
            duration: minutes * 60.0,
            noise_sd: 0.006,
            seed: 1,
            ..Default::default()
        },
    )?;
    let lab = trial.lab_trial();
    drop(trial);
    let t_synth = t0.elapsed().as_secs_f64();
    let n = lab.time.len();
    if !quiet {
        eprintln!(
            "rea bench long: {minutes} min at {rate} Hz = {n} frames synthesized in {t_synth:.1} s; peak memory so far {:.0} MB",
            peak_rss().unwrap_or(0) as f64 / 1e6
        );
    }
    let mut settings = PipelineSettings::default();
    settings.rea.optimize = optimize;
    let t1 = std::time::Instant::now();
    let mut observer = |p: &Progress| {
        if !quiet {
            eprintln!(
                "  REA iteration {:>3}  simulations {:>5}  cost {:.6e}  ({:.0} s)",
                p.iteration,
                p.evaluations,
                p.best_cost,
                t1.elapsed().as_secs_f64()
            );
        }
        ControlFlow::Continue(())
    };
    let res = run(&model, &lab, None, &settings, &mut observer)?;
    let total = t1.elapsed().as_secs_f64();
    let after = res
        .rea
        .residual_after
        .iter()
        .flatten()
        .fold(0.0f64, |m, v| m.max(v.abs()));
    let nq = model.nq();
    let worst_change = res
        .rea
        .rms_change
        .iter()
        .take(nq)
        .fold(0.0f64, |m, v| m.max(*v));
    let peak = peak_rss();
    let out = serde_json::json!({
        "frames": n,
        "minutes": minutes,
        "rate_hz": rate,
        "optimize": format!("{optimize:?}").to_lowercase(),
        "seconds": { "synthesize": t_synth, "ik": res.timings[0], "filter": res.timings[1], "rea": res.timings[2], "pipeline": total },
        "simulations": res.rea.optimizer.evaluations,
        "max_residual_after": after,
        "largest_rms_change": worst_change,
        "peak_memory_mb": peak.map(|b| b as f64 / 1e6),
    });
    if !quiet {
        eprintln!(
            "frames {n}: IK {:.1} s, filter {:.1} s, REA {:.1} s ({} simulations); max residual after REA {after:.1e}; peak memory {}",
            res.timings[0],
            res.timings[1],
            res.timings[2],
            res.rea.optimizer.evaluations,
            peak.map_or("unknown (no /proc)".into(), |b| format!(
                "{:.0} MB",
                b as f64 / 1e6
            ))
        );
    }
    Ok(out)
}
