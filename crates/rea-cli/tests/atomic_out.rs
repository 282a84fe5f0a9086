//! The result set of `rea run --out OUT` is atomic (issue 15): killed by SIGINT/SIGTERM at
//! any point, including inside the save, OUT holds the previous complete set or the new
//! complete set (manifest hashes match) and no temporary file is left anywhere; OUT holding
//! files rea did not write is refused (exit 2) unless --force, which keeps them aside; a
//! failed run leaves OUT as it was; what a SIGKILL can leave behind is repaired by the next
//! run.
#![allow(clippy::unwrap_used)]

mod common;

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::Stdio;
use std::time::{Duration, Instant};

use common::{
    DemoInputs, assert_complete_set, assert_only, demo, rea, rea_command, run_args, stderr,
    temp_dir, with_previous_set,
};

/// The save's steps are slowed by this much (REA_TEST_SAVE_DELAY_MS, test-only) so that
/// signals land inside it. The kill times come from rea_core's generator, seeded from the
/// clock and printed, so that a failing sequence can be replayed with REA_KILL_SEED.
const SAVE_DELAY_MS: u64 = 40;

/// No outer optimisation: a fast run (whose fidelity verdict fails, exit 4: the set is
/// written all the same, which is what is tested here).
const FAST: &[&str] = &["--optimize", "none"];

fn send(pid: u32, sig: &str) {
    let _ = std::process::Command::new("kill")
        .args([sig, &pid.to_string()])
        .status();
}

/// What the kill of one run found.
#[derive(Debug, Default)]
struct Tally {
    interrupted: usize,
    inside_save: usize,
    finished: usize,
    kept_old: usize,
    got_new: usize,
}

/// One `rea run` into `out`, signalled `sig` either `after` its start or, with
/// `at_step`, that long after it reported the save step (`rea: test-delay STEP`).
fn kill_once(
    inp: &DemoInputs,
    out: &Path,
    sig: &str,
    after: Duration,
    at_step: Option<&str>,
    tally: &mut Tally,
) {
    let args = run_args(&inp.trc, &inp.grf, &inp.xml, out, FAST);
    let mut child = rea_command(&args)
        .env("REA_TEST_SAVE_DELAY_MS", SAVE_DELAY_MS.to_string())
        .stderr(Stdio::piped())
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let pid = child.id();
    let (tx, rx) = std::sync::mpsc::channel::<String>();
    let err = child.stderr.take().unwrap();
    let reader = std::thread::spawn(move || {
        let mut all = String::new();
        for line in BufReader::new(err).lines().map_while(Result::ok) {
            let _ = tx.send(line.clone());
            all.push_str(&line);
            all.push('\n');
        }
        all
    });
    let start = Instant::now();
    let mut steps = Vec::new();
    let wait_for = at_step.map(|s| format!("rea: test-delay {s}"));
    let deadline = Duration::from_secs(60);
    loop {
        if let Some(w) = &wait_for
            && steps.iter().any(|l: &String| l == w)
        {
            std::thread::sleep(after);
            break;
        }
        if wait_for.is_none() && start.elapsed() >= after {
            break;
        }
        match rx.recv_timeout(Duration::from_millis(2)) {
            Ok(l) => steps.push(l),
            Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {}
            Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => break,
        }
        assert!(
            start.elapsed() < deadline,
            "rea run did not reach {wait_for:?}"
        );
    }
    send(pid, sig);
    let status = child.wait().unwrap();
    let text = reader.join().unwrap();
    let in_save = text.contains("rea: test-delay write");
    match status.code() {
        Some(0) | Some(4) => tally.finished += 1,
        Some(130) | Some(143) => {
            tally.interrupted += 1;
            if in_save {
                tally.inside_save += 1;
            }
            assert!(text.contains("rea: interrupted"), "{text}");
        }
        // Killed before main() installed the handler: nothing was written.
        None => tally.interrupted += 1,
        Some(c) => panic!("rea run exited {c} after {sig}: {text}"),
    }
}

#[test]
fn kills_at_random_points_leave_the_previous_or_the_new_complete_set() {
    let t0 = Instant::now();
    // The previous set.
    let (d, inp, out, _) = with_previous_set("kill", FAST, 4);
    // How long a slowed run takes here.
    let t = Instant::now();
    let o = rea_command(&run_args(&inp.trc, &inp.grf, &inp.xml, &out, FAST))
        .env("REA_TEST_SAVE_DELAY_MS", SAVE_DELAY_MS.to_string())
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(4), "{}", stderr(&o));
    let full = t.elapsed();
    let seed = std::env::var("REA_KILL_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| {
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .unwrap()
                .as_nanos() as u64
        });
    println!("REA_KILL_SEED={seed}, one slowed run {full:?}");
    let mut rng = rea_core::rng::Rng::new(seed);
    let mut tally = Tally::default();
    let steps = ["write", "manifest", "swap"];
    let n = 30;
    for i in 0..n {
        let before = assert_complete_set(&out);
        let sig = if i % 2 == 0 { "-INT" } else { "-TERM" };
        let r = rng.uniform();
        if i % 3 == 0 {
            // Anywhere in the run (and a little after its end).
            let after = full.mul_f64(0.3 + 1.2 * r);
            kill_once(&inp, &out, sig, after, None, &mut tally);
        } else {
            // Inside the save: after one of its steps began, anywhere in its delay.
            let step = steps[(i / 3) % steps.len()];
            let after = Duration::from_millis((r * 1.2 * SAVE_DELAY_MS as f64) as u64);
            kill_once(&inp, &out, sig, after, Some(step), &mut tally);
        }
        assert_only(&d, &["demo", "out"]);
        let now = assert_complete_set(&out);
        if now == before {
            tally.kept_old += 1;
        } else {
            tally.got_new += 1;
        }
    }
    println!("{tally:?} in {:?}", t0.elapsed());
    assert!(tally.interrupted >= n / 3, "{tally:?}");
    assert!(tally.inside_save >= n / 4, "{tally:?}");
    assert!(tally.kept_old > 0 && tally.got_new > 0, "{tally:?}");
    // The first run into a folder that does not exist yet, killed: nothing or a complete set.
    let fresh = d.join("fresh");
    for (i, step) in steps.iter().enumerate() {
        let sig = if i % 2 == 0 { "-TERM" } else { "-INT" };
        kill_once(&inp, &fresh, sig, Duration::ZERO, Some(step), &mut tally);
        if fresh.exists() {
            assert_complete_set(&fresh);
            assert_only(&d, &["demo", "out", "fresh"]);
        } else {
            assert_only(&d, &["demo", "out"]);
        }
    }
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn files_rea_did_not_write_are_refused_unless_force_which_keeps_them() {
    let d = temp_dir("foreign");
    let inp = demo(&d);
    let out = d.join("out");
    let run = |extra: &[&str]| rea(&run_args(&inp.trc, &inp.grf, &inp.xml, &out, extra));
    // A folder with a user's notes (no manifest).
    std::fs::create_dir_all(out.join("standard")).unwrap();
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    std::fs::write(out.join("standard/old_extra.sto"), "old").unwrap();
    let o = run(&[]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains("holds files rea did not write")
            && e.contains("notes.txt")
            && e.contains("standard/old_extra.sto")
            && e.contains("--force"),
        "{e}"
    );
    assert_eq!(
        common::files_under(&out),
        ["notes.txt", "standard/old_extra.sto"]
    );
    assert_only(&d, &["demo", "out"]);
    // --force: replaced, the old content kept aside (nothing deleted).
    let o = run(&["--force"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_complete_set(&out);
    let kept: Vec<_> = std::fs::read_dir(&d)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with("out.replaced-"))
        .collect();
    assert_eq!(kept.len(), 1, "{kept:?}");
    assert_eq!(
        common::files_under(&d.join(&kept[0])),
        ["notes.txt", "standard/old_extra.sto"]
    );
    std::fs::remove_dir_all(d.join(&kept[0])).unwrap();
    // A set of rea's own is replaced without --force ...
    let o = run(&[]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_complete_set(&out);
    assert_only(&d, &["demo", "out"]);
    // ... but not once a file in it was edited, or a file added (a directory where
    // summary.json goes, an old residuals file).
    std::fs::write(out.join("report.html"), "edited by hand").unwrap();
    let o = run(&[]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("report.html"), "{}", stderr(&o));
    assert_eq!(
        std::fs::read_to_string(out.join("report.html")).unwrap(),
        "edited by hand"
    );
    let o = run(&["--force"]);
    assert!(o.status.success(), "{}", stderr(&o));
    for e in std::fs::read_dir(&d).unwrap() {
        let n = e.unwrap().file_name().to_string_lossy().into_owned();
        if n.starts_with("out.replaced-") {
            std::fs::remove_dir_all(d.join(n)).unwrap();
        }
    }
    std::fs::remove_file(out.join("summary.json")).unwrap();
    std::fs::create_dir(out.join("summary.json")).unwrap();
    std::fs::write(out.join("summary.json/x"), "").unwrap();
    let o = run(&[]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("summary.json/x"), "{}", stderr(&o));
    // --out is a file: refused.
    let f = d.join("file.txt");
    std::fs::write(&f, "x").unwrap();
    let o = rea(&run_args(&inp.trc, &inp.grf, &inp.xml, &f, &[]));
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("not a folder"), "{}", stderr(&o));
    // The inputs inside --out: refused (they would be replaced).
    let o = rea(&run_args(&inp.trc, &inp.grf, &inp.xml, &inp.dir, &[]));
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("holds this run's input"),
        "{}",
        stderr(&o)
    );
    assert_complete_set(&inp.dir);
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn a_failed_run_leaves_the_previous_set_and_no_temporary_file() {
    let (d, inp, out, before) = with_previous_set("failed", &[], 0);
    // Bad input (a window outside the trial), and a solve that fails.
    let bad = d.join("bad.trc");
    std::fs::write(&bad, "not a trc\n").unwrap();
    for args in [
        run_args(&bad, &inp.grf, &inp.xml, &out, &[]),
        run_args(
            &inp.trc,
            &inp.grf,
            &inp.xml,
            &out,
            &["--start", "50", "--end", "60"],
        )
        .into_iter()
        .filter(|a| a != "--cycle")
        .collect(),
    ] {
        let o = rea(&args);
        assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
        assert_eq!(assert_complete_set(&out), before);
        assert_only(&d, &["demo", "out", "bad.trc"]);
    }
    // A first run that fails writes no --out at all.
    let o = rea(&run_args(&bad, &inp.grf, &inp.xml, &d.join("new"), &[]));
    assert_eq!(o.status.code(), Some(2));
    assert_only(&d, &["demo", "out", "bad.trc"]);
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn what_a_sigkill_leaves_is_repaired_by_the_next_run() {
    let (d, inp, out, _) = with_previous_set("repair", &[], 0);
    let run = || rea(&run_args(&inp.trc, &inp.grf, &inp.xml, &out, &[]));
    // Killed between the two renames of the swap: only OUT.previous.
    std::fs::rename(&out, d.join("out.previous")).unwrap();
    // And a staging folder of a process that no longer runs.
    std::fs::create_dir_all(d.join(".out.rea-tmp-999999999/standard")).unwrap();
    std::fs::write(d.join(".out.rea-tmp-999999999/kinematics.mot"), "half").unwrap();
    let o = run();
    assert!(o.status.success(), "{}", stderr(&o));
    assert_complete_set(&out);
    assert_only(&d, &["demo", "out"]);
    // Killed before OUT.previous was removed: OUT is the new set, the previous one goes.
    let copy = d.join("out.previous");
    std::fs::create_dir_all(copy.join("standard")).unwrap();
    for f in common::files_under(&out) {
        std::fs::copy(out.join(&f), copy.join(&f)).unwrap();
    }
    let o = run();
    assert!(o.status.success(), "{}", stderr(&o));
    assert_only(&d, &["demo", "out"]);
    std::fs::remove_dir_all(&d).unwrap();
}
