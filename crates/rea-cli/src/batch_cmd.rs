//! `rea batch STUDY --out DIR` (issue 17): the trials of a manifest, in parallel, each as
//! `rea run --out DIR/<trial>` (`rea_core::batch`), with a progress display over trials on
//! stderr and the study table `DIR/study.csv` (with `study.parquet` and `study.html`).

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Instant;

use rea_core::batch::study::{self, Row};
use rea_core::batch::{BatchEvent, BatchOptions, manifest, parse_shard, run_study, summarize};

use crate::Failure;

/// Exit code of a batch in which at least one trial failed (the study table says which).
pub(crate) const TRIALS_FAILED: u8 = 5;

// The arguments of `rea batch` (a `//` comment: a doc comment here would replace the
// command's help text).
#[derive(clap::Args, Debug)]
pub(crate) struct BatchArgs {
    /// The study manifest (.csv, or .toml).
    pub study: Option<PathBuf>,
    /// Output folder: DIR/<trial>/ per trial (as `rea run --out`), DIR/study.csv.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Trials run at once, each single-threaded inside (default: the number of cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Rerun trials whose results are up to date, and replace trial folders holding
    /// files rea did not write (kept as DIR/<trial>.replaced-UNIXTIME).
    #[arg(long)]
    pub force: bool,
    /// Only the K-th of N slices of the trials (trial i, 0-based, when i % N == K-1),
    /// e.g. a SLURM array task: --shard $((SLURM_ARRAY_TASK_ID+1))/$SLURM_ARRAY_TASK_COUNT;
    /// its table is DIR/study-shard-K-of-N.csv.
    #[arg(long, value_name = "K/N")]
    pub shard: Option<String>,
    /// Rebuild DIR/study.csv from the finished trials of DIR (every shard's), without
    /// running anything.
    #[arg(long, value_name = "DIR")]
    pub summarize: Option<PathBuf>,
    /// Write a manifest of the trials that the OpenSim IK/ID/RRA set-ups under DIR
    /// describe (model, markers, reactions, window), for review: to --out FILE, or on
    /// stdout.
    #[arg(long, value_name = "DIR")]
    pub discover: Option<PathBuf>,
    /// OpenSim ScaleTool set-up for every trial whose manifest row has no scale_setup:
    /// each such trial is run on its model scaled by it (as `rea run --scale-setup`;
    /// the row's model, if any, overrides the set-up's model_file).
    #[arg(long, value_name = "SETUP")]
    pub scale_setup: Option<PathBuf>,
    /// No progress on stderr.
    #[arg(long)]
    pub quiet: bool,
}

/// Counts over trials for the progress line.
struct Tally {
    total: usize,
    done: usize,
    failed: usize,
    skipped: usize,
    running: usize,
    /// Seconds of the trials that ran (not skipped), for the ETA.
    run_seconds: f64,
    ran: usize,
    started: Instant,
}

impl Tally {
    fn line(&self, jobs: usize) -> String {
        let remaining = self.total - self.done;
        let eta = if self.ran > 0 && remaining > 0 {
            let per = self.run_seconds / self.ran as f64;
            let s = (per * remaining as f64 / jobs.min(remaining).max(1) as f64).round() as u64;
            format!(", ETA {}:{:02}", s / 60, s % 60)
        } else {
            String::new()
        };
        format!(
            "rea batch: {}/{} done ({} failed, {} skipped), {} remaining ({} running), {:.0} s elapsed{eta}",
            self.done,
            self.total,
            self.failed,
            self.skipped,
            remaining,
            self.running,
            self.started.elapsed().as_secs_f64()
        )
    }
}

/// Where the study table of a run goes: `study.csv`, or `study-shard-K-of-N.csv` for a shard
/// (`--summarize` merges the shards into `study.csv`).
fn table_name(shard: Option<(usize, usize)>) -> String {
    match shard {
        Some((k, n)) => format!("study-shard-{k}-of-{n}.csv"),
        None => "study.csv".into(),
    }
}

/// Writes the study table `name` (`.csv`) into `out` with its typed copy beside it (the
/// same name, `.parquet`), and beside a whole study's `study.csv` its `study.html` (a
/// shard's table is a part: the page comes with `--summarize`).
fn write_tables(out: &Path, name: &str, rows: &[Row]) -> Result<PathBuf, Failure> {
    let path = out.join(name);
    let typed = path.with_extension("parquet");
    rea_core::batch::result_set::uninterrupted(|| -> Result<(), rea_core::Error> {
        study::write_csv(&path, rows)?;
        rea_core::batch::parquet::write_parquet(&typed, rows)?;
        if name == "study.csv" {
            let title = std::path::absolute(out)
                .ok()
                .and_then(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
                .unwrap_or_else(|| out.display().to_string());
            let page = rea_core::batch::html::study_html(&title, rows);
            rea_core::io::write_atomic(&out.join("study.html"), page.as_bytes())?;
        }
        Ok(())
    })?;
    Ok(path)
}

/// The exit status of a finished batch: `Err` with [`TRIALS_FAILED`] naming the failed
/// trials.
fn verdict(rows: &[Row], table: &Path) -> Result<(), Failure> {
    let failed: Vec<&str> = rows
        .iter()
        .filter(|r| r.text("status") == "failed")
        .map(|r| r.text("trial"))
        .collect();
    if failed.is_empty() {
        let untracked: Vec<&str> = rows
            .iter()
            .filter(|r| r.text("fidelity_verdict") == "fail")
            .map(|r| r.text("trial"))
            .collect();
        if untracked.is_empty() {
            return Ok(());
        }
        // As `rea run`: every output is written, but a result does not track the measurement.
        return Err(Failure {
            code: crate::verdict::FIDELITY_FAILED,
            msg: format!(
                "{} of {} trials do not track the measurement (fidelity verdict \"fail\": {}); every output is written, see {} (fidelity_* columns)",
                untracked.len(),
                rows.len(),
                untracked.join(", "),
                table.display()
            ),
        });
    }
    let shown = failed.len().min(5);
    let more = if failed.len() > shown {
        format!(" and {} more", failed.len() - shown)
    } else {
        String::new()
    };
    Err(Failure {
        code: TRIALS_FAILED,
        msg: format!(
            "{} of {} trials failed ({}{more}); their errors are in {} (column error); the other trials' results are complete",
            failed.len(),
            rows.len(),
            failed[..shown].join(", "),
            table.display()
        ),
    })
}

/// `rea batch --discover DIR [--out FILE]`.
fn discover(dir: &Path, out: Option<&Path>, quiet: bool) -> Result<(), Failure> {
    let (trials, notes) = rea_core::batch::discover::discover(dir)?;
    if !quiet {
        for n in &notes {
            eprintln!("rea batch: note: {n}");
        }
    }
    let base = out.map(|o| match o.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    });
    let text = rea_core::batch::discover::to_csv(&trials, &notes, base.as_deref());
    match out {
        Some(o) => {
            if let Some(parent) = base.as_deref() {
                std::fs::create_dir_all(parent)
                    .map_err(|e| Failure::input(format!("{}: {e}", parent.display())))?;
            }
            rea_core::io::write_atomic(o, text.as_bytes())?;
            if !quiet {
                eprintln!(
                    "rea batch: {} trials found under {}; manifest written to {} (review it, then: rea batch {} --out DIR)",
                    trials.len(),
                    dir.display(),
                    o.display(),
                    o.display()
                );
            }
        }
        None => print!("{text}"),
    }
    if trials.is_empty() {
        return Err(Failure::input(format!(
            "{}: no trial found (expected OpenSim InverseKinematicsTool set-ups with an ID or RRA set-up on their output naming the reactions)",
            dir.display()
        )));
    }
    Ok(())
}

/// `rea batch`.
pub(crate) fn batch(a: &BatchArgs) -> Result<(), Failure> {
    if let Some(dir) = &a.discover {
        if a.study.is_some()
            || a.summarize.is_some()
            || a.shard.is_some()
            || a.scale_setup.is_some()
        {
            return Err(Failure::input(
                "--discover DIR writes a manifest (to --out FILE or stdout): give it without STUDY, --summarize, --shard or --scale-setup",
            ));
        }
        return discover(dir, a.out.as_deref(), a.quiet);
    }
    if let Some(dir) = &a.summarize {
        if a.study.is_some() || a.out.is_some() || a.shard.is_some() || a.scale_setup.is_some() {
            return Err(Failure::input(
                "--summarize DIR rebuilds the study table of DIR from its finished trials: give it without STUDY, --out, --shard or --scale-setup",
            ));
        }
        let rows = summarize(dir)?;
        let table = write_tables(dir, "study.csv", &rows)?;
        if !a.quiet {
            eprintln!(
                "rea batch: {} trials summarized into {}",
                rows.len(),
                table.display()
            );
        }
        return verdict(&rows, &table);
    }
    let (Some(study_path), Some(out)) = (&a.study, &a.out) else {
        return Err(Failure::input(
            "rea batch needs a manifest and an output folder: rea batch STUDY.csv --out DIR (or --summarize DIR)",
        ));
    };
    let shard = a.shard.as_deref().map(parse_shard).transpose()?;
    let jobs = match a.jobs {
        Some(0) => return Err(Failure::input("--jobs must be at least 1, got 0")),
        Some(j) => j,
        None => std::thread::available_parallelism().map_or(1, |n| n.get()),
    };
    let mut trials = manifest::read(study_path)?;
    if let Some(setup) = &a.scale_setup {
        // As given on the command line (relative to the working directory, not the manifest).
        let setup = std::path::absolute(setup)
            .map_err(|e| Failure::input(format!("--scale-setup {}: {e}", setup.display())))?;
        for t in trials.iter_mut().filter(|t| t.spec.scale_setup.is_none()) {
            t.spec.scale_setup = Some(setup.clone());
        }
    }
    let total = rea_core::batch::shard_of(&trials, shard).len();
    let tty = std::io::stderr().is_terminal();
    let tally = Mutex::new(Tally {
        total,
        done: 0,
        failed: 0,
        skipped: 0,
        running: 0,
        run_seconds: 0.0,
        ran: 0,
        started: Instant::now(),
    });
    if !a.quiet {
        eprintln!(
            "rea batch: {total} trials{} from {} into {}, {} at a time",
            shard.map_or(String::new(), |(k, n)| format!(
                " (shard {k}/{n} of {})",
                trials.len()
            )),
            study_path.display(),
            out.display(),
            jobs.min(total.max(1))
        );
    }
    let quiet = a.quiet;
    let on_event = |e: BatchEvent<'_>| {
        let mut t = tally.lock().unwrap_or_else(|e| e.into_inner());
        match &e {
            BatchEvent::Started { .. } => t.running += 1,
            BatchEvent::Finished {
                trial,
                row,
                seconds,
            } => {
                t.running -= 1;
                t.done += 1;
                match row.text("status") {
                    "failed" => t.failed += 1,
                    "skipped" => t.skipped += 1,
                    _ => {
                        t.ran += 1;
                        t.run_seconds += *seconds;
                    }
                }
                if !quiet {
                    let what = match row.text("status") {
                        "failed" => format!("FAILED: {}", row.text("error")),
                        "skipped" => "skipped (up to date)".into(),
                        _ => format!(
                            "ok, fidelity {} ({seconds:.1} s)",
                            row.text("fidelity_verdict")
                        ),
                    };
                    if tty {
                        eprint!("\r\x1b[K");
                    }
                    eprintln!("  {trial}: {what}");
                }
            }
        }
        if !quiet {
            if tty {
                eprint!("\r\x1b[K{}", t.line(jobs));
            } else if matches!(e, BatchEvent::Finished { .. }) {
                eprintln!("{}", t.line(jobs));
            }
        }
    };
    let options = BatchOptions {
        jobs,
        force: a.force,
        shard,
    };
    let rows = run_study(&trials, out, &options, &on_event)?;
    if !a.quiet && tty {
        eprintln!();
    }
    let table = write_tables(out, &table_name(shard), &rows)?;
    if !a.quiet {
        eprintln!("rea batch: study table {}", table.display());
    }
    verdict(&rows, &table)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The progress line over trials (issue 17: done/failed/remaining, ETA): counts as given,
    /// and the ETA is the mean time of the trials that ran times the remaining ones, shared
    /// by the jobs.
    #[test]
    fn progress_line_counts_trials_and_estimates_the_rest() {
        let t = Tally {
            total: 10,
            done: 4,
            failed: 1,
            skipped: 1,
            running: 2,
            run_seconds: 30.0,
            ran: 3,
            started: Instant::now(),
        };
        let line = t.line(2);
        // 3 trials ran in 30 s (10 s each); 6 remain on 2 jobs: 30 s.
        assert!(
            line.starts_with(
                "rea batch: 4/10 done (1 failed, 1 skipped), 6 remaining (2 running), "
            ),
            "{line}"
        );
        assert!(line.ends_with(", ETA 0:30"), "{line}");
        // One job: 60 s.
        assert!(t.line(1).ends_with(", ETA 1:00"), "{}", t.line(1));
        // Nothing has run yet (only skips): no estimate rather than a wrong one.
        let fresh = Tally {
            ran: 0,
            run_seconds: 0.0,
            ..t
        };
        assert!(!fresh.line(2).contains("ETA"), "{}", fresh.line(2));
    }
}
