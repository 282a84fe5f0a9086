//! `rea bench scaling`: how the cost of a trial grows with its number of frames (window
//! length x frame rate) and with the number of trials (issue 19 point 3).
//!
//! Input: the project's synthetic walking (rea_core::synth, built-in 1.75 m / 72 kg model,
//! 6 mm marker noise, the benchmarks' noise level), so no external data is needed. Each row
//! synthesizes the window plus [`MARGIN`] seconds either side (the filters' and splines'
//! data outside the window, as on a lab trial) and runs the whole pipeline
//! (rea_core::pipeline::run, default settings but `optimize`) on the window. The REA stage's
//! wall time is the figure; IK and filtering are reported beside it.

use std::fmt::Write as _;
use std::path::Path;

use rea_core::pipeline::{PipelineSettings, Window, run};
use rea_core::rea::OptimizeMode;
use rea_core::rea::solve::no_observer;
use rea_core::synth::{SynthSettings, synthesize};

use crate::Failure;
use crate::bench_cmd::{load_average, machine, utc_now};

/// Data either side of the analysed window, s: more than the filter padding (0.25 s,
/// PipelineSettings::pad_seconds) so the window's ends are filtered like its middle.
const MARGIN: f64 = 0.5;
/// Noise seed of the frames benchmark (the trials benchmark uses `SEED + t`).
const SEED: u64 = 1;
/// Window and rate of the trials benchmark: the paper's one-second trial at 120 Hz.
const TRIAL_WINDOW: f64 = 1.0;
const TRIAL_RATE: f64 = 120.0;
/// Flatness target of the time per frame, max / min over the grid (issue 19).
const FLAT_WITHIN: f64 = 1.5;

/// What to run.
pub(crate) struct ScalingOptions {
    /// Window lengths, s.
    pub windows: Vec<f64>,
    /// Frame rates, Hz.
    pub rates: Vec<f64>,
    pub modes: Vec<OptimizeMode>,
    /// Numbers of trials for the linearity-in-trials rows (empty: none).
    pub trials: Vec<usize>,
    /// Runs per row; the row keeps the fastest (the others met other builds' load).
    pub repeat: usize,
    /// PipelineSettings::segment_seconds (default 1.5 s: windows over 3 s are cut).
    pub segment_seconds: f64,
    pub quiet: bool,
}

impl ScalingOptions {
    /// The full grid of issue 19: 0.5-8 s at 60/120/240 Hz, `pelvis` and `full`, 1/2/4 trials.
    pub fn grid() -> Self {
        Self {
            windows: vec![0.5, 1.0, 2.0, 4.0, 8.0],
            rates: vec![60.0, 120.0, 240.0],
            modes: vec![OptimizeMode::Pelvis, OptimizeMode::Full],
            trials: vec![1, 2, 4],
            repeat: 1,
            segment_seconds: PipelineSettings::default().segment_seconds,
            quiet: false,
        }
    }

    /// The `--quick` subset: 0.5-2 s at 60 and 120 Hz, both modes, 1 and 2 trials (about
    /// 25 s of CPU time here, summed from the full grid's rows).
    pub fn quick() -> Self {
        Self {
            windows: vec![0.5, 1.0, 2.0],
            rates: vec![60.0, 120.0],
            trials: vec![1, 2],
            ..Self::grid()
        }
    }

    fn validate(&self) -> Result<(), Failure> {
        let bad = |what: &str, v: f64, expected: &str| {
            Failure::input(format!("--{what}: {v} is not {expected}"))
        };
        if self.windows.is_empty() || self.rates.is_empty() || self.modes.is_empty() {
            return Err(Failure::input(
                "--windows, --rates and --optimize need at least one value each",
            ));
        }
        for &w in &self.windows {
            if !(w.is_finite() && w > 0.0 && w <= 600.0) {
                return Err(bad("windows", w, "a window length in (0, 600] s"));
            }
        }
        for &r in &self.rates {
            if !(r.is_finite() && (10.0..=2000.0).contains(&r)) {
                return Err(bad("rates", r, "a frame rate in [10, 2000] Hz"));
            }
            for &w in &self.windows {
                if w * r < 10.0 {
                    return Err(Failure::input(format!(
                        "--windows {w} at --rates {r}: {} frames; at least 10 frames are needed",
                        (w * r).round()
                    )));
                }
            }
        }
        if let Some(&k) = self.trials.iter().find(|&&k| k == 0 || k > 1000) {
            return Err(bad("trials", k as f64, "a number of trials in [1, 1000]"));
        }
        if self.repeat == 0 || self.repeat > 100 {
            return Err(bad("repeat", self.repeat as f64, "in [1, 100]"));
        }
        if !(self.segment_seconds.is_finite() && self.segment_seconds >= 0.0) {
            return Err(bad(
                "segment-seconds",
                self.segment_seconds,
                "a length >= 0 s (0 = never cut)",
            ));
        }
        Ok(())
    }
}

/// One measured row.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
struct Row {
    /// "frames" (window x rate grid) or "trials" (K trials one after the other).
    kind: String,
    mode: String,
    rate_hz: f64,
    window_s: f64,
    trials: usize,
    /// Frames analysed, all trials.
    frames: usize,
    /// REA segments per trial (windows over 2 x segment_seconds are cut).
    segments: usize,
    ik_s: f64,
    filter_s: f64,
    rea_s: f64,
    /// CPU seconds of the process (all threads) over the pipeline runs (IK and filtering
    /// included), NaN where not measurable.
    cpu_s: f64,
    /// REA seconds per analysed frame, µs.
    rea_us_per_frame: f64,
    /// Simulations (cost evaluations) and optimiser iterations, all trials and segments.
    simulations: usize,
    iterations: usize,
    /// REA seconds per simulated frame: rea_s / (simulations x frames per trial), µs (the
    /// continuation stages simulate fewer frames, so this is a lower bound of the true cost
    /// of one simulated frame).
    us_per_simulation_frame: f64,
    /// Optimiser status of the first segment that did not converge, else "Converged".
    status: String,
    load_before: String,
    load_after: String,
}

/// CPU time of this process so far, s: the sum over its live threads (the main thread and
/// rayon's pool, which the optimiser's finite-difference Jacobian uses) of the run time in
/// `/proc/self/task/*/schedstat` (ns). `None` where that is not readable (not Linux). On a
/// machine shared with other builds the wall time includes waiting for a core; this does not.
fn process_cpu_seconds() -> Option<f64> {
    let mut ns = 0u64;
    for e in std::fs::read_dir("/proc/self/task").ok()? {
        let p = e.ok()?.path().join("schedstat");
        let s = std::fs::read_to_string(p).ok()?;
        ns += s.split_whitespace().next()?.parse::<u64>().ok()?;
    }
    Some(ns as f64 * 1e-9)
}

fn mode_name(m: OptimizeMode) -> String {
    format!("{m:?}").to_lowercase()
}

/// Runs the pipeline on `trials` synthetic trials of `window` s at `rate` Hz (seeds
/// `seed0 + t`), one after the other; the row of the fastest of `repeat` runs.
#[allow(clippy::too_many_arguments)]
fn measure(
    kind: &'static str,
    mode: OptimizeMode,
    rate: f64,
    window: f64,
    trials: usize,
    seed0: u64,
    opts: &ScalingOptions,
) -> Result<Row, Failure> {
    let model = rea_core::builtin::full_body(1.75, 72.0)?;
    let mut labs = Vec::with_capacity(trials);
    for t in 0..trials {
        let trial = synthesize(
            &model,
            &SynthSettings {
                rate_hz: rate,
                duration: window + 2.0 * MARGIN,
                noise_sd: 0.006,
                seed: seed0 + t as u64,
                ..Default::default()
            },
        )?;
        labs.push(trial.lab_trial());
    }
    let mut settings = PipelineSettings {
        window: Window::Range {
            start: MARGIN,
            end: MARGIN + window,
        },
        segment_seconds: opts.segment_seconds,
        ..Default::default()
    };
    settings.rea.optimize = mode;
    let mut best: Option<Row> = None;
    for _ in 0..opts.repeat {
        let load_before = load_average();
        let (mut ik, mut filter, mut rea) = (0.0, 0.0, 0.0);
        let (mut frames, mut segments, mut sims, mut iters) = (0, 0, 0, 0);
        let mut status = "Converged".to_string();
        let cpu0 = process_cpu_seconds();
        for lab in &labs {
            let res = run(&model, lab, None, &settings, &mut no_observer())?;
            ik += res.timings[0];
            filter += res.timings[1];
            rea += res.timings[2];
            frames += res.window[1] - res.window[0] + 1;
            segments = res.rea.segments.len();
            sims += res.rea.optimizer.evaluations;
            iters += res.rea.optimizer.iterations;
            if let Some(s) = res
                .rea
                .segments
                .iter()
                .find(|s| s.status != rea_core::optimize::Status::Converged)
            {
                status = format!("{:?}", s.status);
            }
        }
        let cpu = match (cpu0, process_cpu_seconds()) {
            (Some(a), Some(b)) => b - a,
            _ => f64::NAN,
        };
        let per_trial_frames = frames as f64 / trials as f64;
        let row = Row {
            kind: kind.to_string(),
            mode: mode_name(mode),
            rate_hz: rate,
            window_s: window,
            trials,
            frames,
            segments,
            ik_s: ik,
            filter_s: filter,
            rea_s: rea,
            cpu_s: cpu,
            rea_us_per_frame: 1e6 * rea / frames as f64,
            simulations: sims,
            iterations: iters,
            us_per_simulation_frame: 1e6 * rea / (sims.max(1) as f64 * per_trial_frames),
            status,
            load_before,
            load_after: load_average(),
        };
        if best.as_ref().is_none_or(|b| row.rea_s < b.rea_s) {
            best = Some(row);
        }
    }
    Ok(best.expect("repeat >= 1"))
}

/// Least-squares slope of ln y against ln x (the exponent p of y ~ x^p), with its R²;
/// `None` with fewer than two distinct x.
fn fit_exponent(points: &[(f64, f64)]) -> Option<(f64, f64)> {
    let pts: Vec<(f64, f64)> = points
        .iter()
        .filter(|(x, y)| *x > 0.0 && *y > 0.0)
        .map(|(x, y)| (x.ln(), y.ln()))
        .collect();
    let n = pts.len() as f64;
    let mx = pts.iter().map(|p| p.0).sum::<f64>() / n;
    let my = pts.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let syy: f64 = pts.iter().map(|p| (p.1 - my).powi(2)).sum();
    if pts.len() < 2 || sxx <= 1e-12 {
        return None;
    }
    let slope = sxy / sxx;
    let r2 = if syy > 0.0 {
        sxy * sxy / (sxx * syy)
    } else {
        1.0
    };
    Some((slope, r2))
}

/// A figure of a row (for the per-frame spreads).
type RowFigure = dyn Fn(&Row) -> f64;

/// (min, max) of `v` (NaN ignored).
fn min_max(v: impl Iterator<Item = f64>) -> (f64, f64) {
    v.filter(|x| x.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), x| {
            (l.min(x), h.max(x))
        })
}

/// Sorted distinct values of `f` over `rows`.
fn distinct(rows: &[&Row], f: impl Fn(&Row) -> f64) -> Vec<f64> {
    let mut v: Vec<f64> = rows.iter().map(|r| f(r)).collect();
    v.sort_by(f64::total_cmp);
    v.dedup();
    v
}

/// The summary lines, per mode: the fitted exponents of the REA wall time and of the
/// process CPU time against the frames (all rows; at a fixed window across the rates; at a
/// fixed rate across the windows), the simulations per window, the spread of the time per
/// frame, and for the trials rows the exponent in the number of trials.
fn findings(rows: &[Row], modes: &[String]) -> Vec<String> {
    let mut out = Vec::new();
    let fit = |rows: &[&Row], y: &dyn Fn(&Row) -> f64| {
        fit_exponent(
            &rows
                .iter()
                .map(|r| (r.frames as f64, y(r)))
                .collect::<Vec<_>>(),
        )
    };
    let wall = |r: &Row| r.rea_s;
    let cpu = |r: &Row| r.cpu_s;
    for name in modes {
        let grid: Vec<&Row> = rows
            .iter()
            .filter(|r| r.kind == "frames" && &r.mode == name)
            .collect();
        if grid.is_empty() {
            continue;
        }
        match (fit(&grid, &wall), fit(&grid, &cpu)) {
            (Some((p, r2)), Some((pc, rc))) => out.push(format!(
                "`{name}`, all {} rows: REA wall time ~ frames^{p:.2} (R² {r2:.3}); process CPU time ~ frames^{pc:.2} (R² {rc:.3}) (least squares on ln-ln)",
                grid.len()
            )),
            (Some((p, r2)), None) => out.push(format!(
                "`{name}`, all {} rows: REA wall time ~ frames^{p:.2} (R² {r2:.3})",
                grid.len()
            )),
            _ => out.push(format!("`{name}`: too few distinct frame counts to fit")),
        }
        let mut fixed_window = Vec::new();
        for w in distinct(&grid, |r| r.window_s) {
            let sub: Vec<&Row> = grid.iter().copied().filter(|r| r.window_s == w).collect();
            let sims: Vec<String> = sub.iter().map(|r| r.simulations.to_string()).collect();
            let fits = match (fit(&sub, &cpu), fit(&sub, &wall)) {
                (Some((pc, _)), Some((p, _))) => format!("CPU ^{pc:.2}, wall ^{p:.2}"),
                (None, Some((p, _))) => format!("wall ^{p:.2}"),
                _ => "one rate".into(),
            };
            fixed_window.push(format!("{w} s: {fits}, simulations {}", sims.join("/")));
        }
        out.push(format!(
            "`{name}` at a fixed window across the rates (frames x2 per step): {}",
            fixed_window.join("; ")
        ));
        let mut fixed_rate = Vec::new();
        for rate in distinct(&grid, |r| r.rate_hz) {
            let sub: Vec<&Row> = grid.iter().copied().filter(|r| r.rate_hz == rate).collect();
            if let (Some((pc, _)), Some((p, _))) = (fit(&sub, &cpu), fit(&sub, &wall)) {
                fixed_rate.push(format!("{rate} Hz: CPU ^{pc:.2}, wall ^{p:.2}"));
            }
        }
        if !fixed_rate.is_empty() {
            out.push(format!(
                "`{name}` at a fixed rate across the windows: {}",
                fixed_rate.join("; ")
            ));
        }
        let per_frame: [(&str, &RowFigure); 2] = [
            ("REA wall time per frame", &|r| r.rea_us_per_frame),
            ("process CPU time per frame", &|r| {
                1e6 * r.cpu_s / r.frames as f64
            }),
        ];
        for (what, per) in per_frame {
            let (lo, hi) = min_max(grid.iter().map(|r| per(r)));
            if !(lo.is_finite() && hi.is_finite()) {
                continue;
            }
            let at = |v: f64| {
                grid.iter()
                    .find(|r| per(r) == v)
                    .map(|r| format!("{} s / {} Hz", r.window_s, r.rate_hz))
                    .unwrap_or_default()
            };
            let flat = if hi / lo <= FLAT_WITHIN {
                "flat"
            } else {
                "not flat"
            };
            out.push(format!(
                "`{name}`: {what} {lo:.0}-{hi:.0} µs ({:.2}x, min at {}, max at {}): {flat} within {FLAT_WITHIN}x",
                hi / lo,
                at(lo),
                at(hi)
            ));
        }
        let trials: Vec<&Row> = rows
            .iter()
            .filter(|r| r.kind == "trials" && &r.mode == name)
            .collect();
        let tfit = |y: &dyn Fn(&Row) -> f64| {
            fit_exponent(
                &trials
                    .iter()
                    .map(|r| (r.trials as f64, y(r)))
                    .collect::<Vec<_>>(),
            )
        };
        if let (Some((p, r2)), Some((pc, rc))) = (tfit(&wall), tfit(&cpu)) {
            out.push(format!(
                "`{name}`, {} trials rows of {TRIAL_WINDOW} s at {TRIAL_RATE} Hz one after the other: REA wall time ~ trials^{p:.2} (R² {r2:.3}), CPU time ~ trials^{pc:.2} (R² {rc:.3})",
                trials.len()
            ));
        }
    }
    out
}

const CSV_HEADER: &str = "kind,mode,rate_hz,window_s,trials,frames,segments,ik_s,filter_s,rea_s,cpu_s,rea_us_per_frame,simulations,iterations,us_per_simulation_frame,status,load_before,load_after";

/// The cells of `r` in the CSV (`markdown` false: every field, CSV_HEADER's columns) or in
/// the Markdown table (the kind left out, IK + filter summed, the loads in one cell), with
/// each table's decimals.
fn cells(r: &Row, markdown: bool) -> Vec<String> {
    let digits = |x: f64, csv: usize, md: usize| format!("{x:.*}", if markdown { md } else { csv });
    let mut c = Vec::with_capacity(18);
    if !markdown {
        c.push(r.kind.clone());
    }
    c.push(r.mode.clone());
    c.push(r.rate_hz.to_string());
    c.push(r.window_s.to_string());
    c.push(r.trials.to_string());
    c.push(r.frames.to_string());
    c.push(r.segments.to_string());
    if markdown {
        c.push(digits(r.ik_s + r.filter_s, 4, 2));
    } else {
        c.push(digits(r.ik_s, 4, 2));
        c.push(digits(r.filter_s, 4, 2));
    }
    c.push(digits(r.rea_s, 4, 3));
    c.push(digits(r.cpu_s, 4, 2));
    c.push(digits(r.rea_us_per_frame, 2, 0));
    c.push(r.simulations.to_string());
    c.push(r.iterations.to_string());
    c.push(digits(r.us_per_simulation_frame, 3, 1));
    c.push(r.status.clone());
    if markdown {
        c.push(format!("{} / {}", r.load_before, r.load_after));
    } else {
        c.push(r.load_before.clone());
        c.push(r.load_after.clone());
    }
    c
}

fn csv(rows: &[Row]) -> String {
    let mut s = String::from(CSV_HEADER);
    s.push('\n');
    for r in rows {
        let _ = writeln!(s, "{}", cells(r, false).join(","));
    }
    s
}

fn table(rows: &[Row]) -> String {
    let mut s = String::from(
        "| mode | rate Hz | window s | trials | frames | segments | IK + filter s | REA s | CPU s (all) | REA µs/frame | simulations | iterations | µs per simulated frame | status | load before/after |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let _ = writeln!(s, "| {} |", cells(r, true).join(" | "));
    }
    s
}

/// Runs the grid and the trials rows, prints the table and the fitted exponents, and writes
/// `scaling.csv`, `SCALING.md` and `scaling.json` into `out`.
pub(crate) fn scaling(opts: &ScalingOptions, out: &Path, cmd: &str) -> Result<(), Failure> {
    opts.validate()?;
    let started = std::time::Instant::now();
    let load_start = load_average();
    let n_rows = opts.modes.len() * (opts.rates.len() * opts.windows.len() + opts.trials.len());
    let mut rows = Vec::with_capacity(n_rows);
    let report = |r: Row, rows: &mut Vec<Row>| {
        if !opts.quiet {
            eprintln!(
                "[{}/{n_rows}] {} {} Hz {} s x {} trial(s): {} frames, REA {:.3} s = {:.0} µs/frame, {} simulations, {} ({:.0} s elapsed, load {})",
                rows.len() + 1,
                r.mode,
                r.rate_hz,
                r.window_s,
                r.trials,
                r.frames,
                r.rea_s,
                r.rea_us_per_frame,
                r.simulations,
                r.status,
                started.elapsed().as_secs_f64(),
                r.load_after
            );
        }
        rows.push(r);
    };
    for &mode in &opts.modes {
        for &rate in &opts.rates {
            for &window in &opts.windows {
                let r = measure("frames", mode, rate, window, 1, SEED, opts)?;
                report(r, &mut rows);
            }
        }
        for &k in &opts.trials {
            let r = measure("trials", mode, TRIAL_RATE, TRIAL_WINDOW, k, SEED, opts)?;
            report(r, &mut rows);
        }
    }
    let wall = started.elapsed().as_secs_f64();
    let record = Record {
        command: cmd.to_string(),
        when: format!(
            "{} UTC; {wall:.0} s wall time; load average (1 min) {load_start} at the start, {} at the end",
            utc_now(),
            load_average()
        ),
        machine: machine(),
        settings: format!(
            "segment_seconds {}, continuation_seconds {}; each row the fastest of {} run(s)",
            opts.segment_seconds,
            rea_core::rea::ReaSettings::default().continuation_seconds,
            opts.repeat
        ),
        modes: opts.modes.iter().map(|&m| mode_name(m)).collect(),
        rows,
    };
    write_outputs(&record, out, opts.quiet)
}

/// Everything a run leaves in `scaling.json`: enough to render SCALING.md and scaling.csv
/// again (`--from-results`, e.g. after the findings change) without re-running.
#[derive(serde::Serialize, serde::Deserialize)]
struct Record {
    command: String,
    when: String,
    machine: String,
    settings: String,
    modes: Vec<String>,
    rows: Vec<Row>,
}

/// `--from-results FILE`: SCALING.md and scaling.csv again from a run's scaling.json
/// (which is the input, so not rewritten).
pub(crate) fn scaling_from_results(file: &Path, out: &Path, quiet: bool) -> Result<(), Failure> {
    let text = std::fs::read_to_string(file)
        .map_err(|e| Failure::input(format!("{}: {e}", file.display())))?;
    let record: Record = serde_json::from_str(&text).map_err(|e| {
        Failure::input(format!(
            "{}: line {}, column {}: not a scaling.json of `rea bench scaling`: {e}",
            file.display(),
            e.line(),
            e.column()
        ))
    })?;
    write_files(&record, out, quiet, false)
}

fn write_outputs(record: &Record, out: &Path, quiet: bool) -> Result<(), Failure> {
    write_files(record, out, quiet, true)
}

/// Prints the table and the findings; writes scaling.csv, SCALING.md and (with `json`)
/// scaling.json into `out`.
fn write_files(record: &Record, out: &Path, quiet: bool, json: bool) -> Result<(), Failure> {
    let lines = findings(&record.rows, &record.modes);
    let md_table = table(&record.rows);
    let mut md = String::new();
    let _ = writeln!(md, "# `rea bench scaling`\n");
    let _ = writeln!(
        md,
        "Command: `{}`; {}; machine: {}; rayon's default pool (the finite-difference Jacobians run in parallel; CPU s is the process's CPU time over all its threads, IK and filtering included). Input: the built-in synthetic walking (rea_core::synth, 1.75 m / 72 kg, 6 mm marker noise, seed {SEED}; trials rows seeds {SEED}..), the window plus {MARGIN} s of data either side, the whole pipeline with default settings ({}). REA s is the wall time of the pipeline's REA stage.\n",
        record.command, record.when, record.machine, record.settings
    );
    md.push_str(&md_table);
    md.push('\n');
    for l in &lines {
        let _ = writeln!(md, "- {l}");
    }
    std::fs::create_dir_all(out).map_err(|e| Failure::input(format!("{}: {e}", out.display())))?;
    rea_core::io::write_atomic(&out.join("scaling.csv"), csv(&record.rows).as_bytes())?;
    rea_core::io::write_atomic(&out.join("SCALING.md"), md.as_bytes())?;
    if json {
        let text = serde_json::to_string(record)
            .map_err(|e| Failure::input(format!("scaling.json: {e}")))?;
        rea_core::io::write_atomic(&out.join("scaling.json"), text.as_bytes())?;
    }
    println!("{md_table}");
    for l in &lines {
        println!("{l}");
    }
    if !quiet {
        eprintln!(
            "wrote {} (scaling.csv, SCALING.md{}); plot: python benches/scaling_plot.py {}",
            out.display(),
            if json { ", scaling.json" } else { "" },
            out.join("scaling.csv").display()
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::{Row, csv, fit_exponent, table};

    /// One row in both tables, each cell with its table's decimals (the strings the two
    /// tables' former separate `format!`s gave for this row).
    #[test]
    fn a_row_in_the_csv_and_the_markdown_table() {
        let r = Row {
            kind: "frames".into(),
            mode: "pelvis".into(),
            rate_hz: 120.0,
            window_s: 1.5,
            trials: 1,
            frames: 180,
            segments: 1,
            ik_s: 0.125,
            filter_s: 0.0625,
            rea_s: 0.75,
            cpu_s: 1.5,
            rea_us_per_frame: 5487.25,
            simulations: 21,
            iterations: 9,
            us_per_simulation_frame: 261.125,
            status: "Converged".into(),
            load_before: "0.50".into(),
            load_after: "0.70".into(),
        };
        let rows = [r];
        assert_eq!(
            csv(&rows).lines().nth(1),
            Some(
                "frames,pelvis,120,1.5,1,180,1,0.1250,0.0625,0.7500,1.5000,5487.25,21,9,261.125,Converged,0.50,0.70"
            )
        );
        assert_eq!(
            table(&rows).lines().nth(2),
            Some(
                "| pelvis | 120 | 1.5 | 1 | 180 | 1 | 0.19 | 0.750 | 1.50 | 5487 | 21 | 9 | 261.1 | Converged | 0.50 / 0.70 |"
            )
        );
    }

    #[test]
    fn exponent_of_power_laws() {
        for p in [0.5, 1.0, 1.7] {
            let pts: Vec<(f64, f64)> = [30.0, 60.0, 240.0, 1920.0]
                .iter()
                .map(|&x: &f64| (x, 3.0 * x.powf(p)))
                .collect();
            let (q, r2) = fit_exponent(&pts).expect("fit");
            assert!((q - p).abs() < 1e-12, "{q} vs {p}");
            assert!((r2 - 1.0).abs() < 1e-12);
        }
        assert!(fit_exponent(&[(10.0, 1.0), (10.0, 2.0)]).is_none());
    }
}
