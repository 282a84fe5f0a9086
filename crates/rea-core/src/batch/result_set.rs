//! Atomic result sets (issue 15; moved here from the CLI for `rea batch`, issue 17): a reader of `--out OUT` sees the previous complete set or
//! the new complete set, never a mix, and never a temporary file after rea has stopped.
//!
//! How a set is written:
//! 1. [`Target::prepare`] checks `OUT` before any work: a crash left-over is repaired
//!    (`OUT.previous` with no `OUT` is renamed back; a stale `.OUT.rea-tmp-PID` of a dead
//!    process is removed); `OUT` holding files rea did not write (no `manifest.json`, files
//!    not listed in it, or changed since) is refused (exit 2) unless `--force`; `OUT`
//!    holding one of the run's inputs is refused.
//! 2. [`Target::stage`] makes the fresh sibling folder `.OUT.rea-tmp-PID` and everything is
//!    written there ([`Staging::write`]).
//! 3. [`Staging::commit`] writes `manifest.json` (every file with its SHA-256 and size, the
//!    rea version, the command line, the inputs with their SHA-256) and swaps the folder in:
//!    `OUT` -> `OUT.previous`, staging -> `OUT`, `OUT.previous` removed. A set that held
//!    foreign files (only with `--force`) is not removed but kept as `OUT.replaced-UNIXTIME`.
//!
//! Signals: the CLI catches SIGINT, SIGTERM and SIGHUP and calls [`remove_pending_then`]; it
//! waits for the file-system step in progress (writing into the staging folder, or the whole
//! swap) to finish, removes the staging folder and exits with 128 + the signal number. Every error path removes the staging folder too (`Drop`). A failed run
//! therefore writes nothing into `OUT`. Only SIGKILL or a power loss can leave
//! `.OUT.rea-tmp-PID` or `OUT.previous` behind; the next run into `OUT` repairs that.
//!
//! Test-only: `REA_TEST_SAVE_DELAY_MS` (milliseconds) makes rea sleep between the steps of
//! the save, so that the kill tests (`tests/atomic_out.rs`) can land signals inside it.

use std::path::{Path, PathBuf};
use std::sync::{Mutex, MutexGuard, RwLock, RwLockReadGuard};

use serde_json::{Value, json};

use crate::error::{Error, Result};

/// The file that describes a set; written last, before the swap.
pub const MANIFEST: &str = "manifest.json";

/// The lock of the file-system steps of result sets (writing into a staging folder, the
/// swap, a table written beside the sets): every step holds it *shared*, so that the
/// trials of a batch write their sets at the same time; the signal handler takes it
/// *exclusively*, so it waits for the steps in progress, never acts in the middle of one,
/// and no step starts after it (a swap is never seen half-done). (One exclusive lock for
/// every step serialised the saves of a batch's trials: `rea bench batch`, issue 17.)
/// std's `RwLock` on Linux lets no new reader in while a writer waits, so a handler is not
/// starved; no step takes it twice.
static STEPS: RwLock<()> = RwLock::new(());

/// Staging folders the signal handler must remove.
static PENDING: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

/// Holds [`STEPS`] shared for one file-system step.
fn step() -> RwLockReadGuard<'static, ()> {
    STEPS.read().unwrap_or_else(|e| e.into_inner())
}

fn pending() -> MutexGuard<'static, Vec<PathBuf>> {
    PENDING.lock().unwrap_or_else(|e| e.into_inner())
}

/// For a signal handler (the CLI's SIGINT/SIGTERM/SIGHUP): waits for the file-system steps
/// in progress to finish, removes every pending staging folder and runs `then` (which
/// exits the process) while still holding the lock, so that no step starts afterwards.
pub fn remove_pending_then(then: impl FnOnce()) {
    let _all = STEPS.write().unwrap_or_else(|e| e.into_inner());
    let mut p = pending();
    for s in p.drain(..) {
        let _ = std::fs::remove_dir_all(&s);
    }
    then();
}

/// Runs `f` as one file-system step, which no signal handler interrupts: for small files
/// written beside the sets (the study tables, the batch records), so that an interrupt
/// never leaves one half-written. Steps of several threads run at the same time.
pub fn uninterrupted<T>(f: impl FnOnce() -> T) -> T {
    let _step = step();
    f()
}

/// Sleeps `REA_TEST_SAVE_DELAY_MS` before the save's step `step` and says so on stderr
/// (`rea: test-delay STEP`), so that a kill test knows where its signal landed (test-only,
/// see the module doc).
fn test_delay(step: &str) {
    if let Some(ms) = std::env::var("REA_TEST_SAVE_DELAY_MS")
        .ok()
        .and_then(|v| v.parse::<u64>().ok())
    {
        eprintln!("rea: test-delay {step}");
        std::thread::sleep(std::time::Duration::from_millis(ms));
    }
}

fn io_failure(path: &Path, what: &str, e: std::io::Error) -> Error {
    Error::io(path, std::io::Error::new(e.kind(), format!("{what}: {e}")))
}

fn output_error(msg: impl Into<String>) -> Error {
    Error::Output { msg: msg.into() }
}

/// `OUT.previous`, `.OUT.rea-tmp-PID`, ... beside `out`.
fn sibling(out: &Path, name: String) -> PathBuf {
    match out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.join(name),
        _ => PathBuf::from(name),
    }
}

fn file_name(out: &Path) -> String {
    out.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default()
}

fn previous_of(out: &Path) -> PathBuf {
    sibling(out, format!("{}.previous", file_name(out)))
}

const TMP_TAG: &str = ".rea-tmp-";

fn staging_of(out: &Path) -> PathBuf {
    sibling(
        out,
        format!(".{}{TMP_TAG}{}", file_name(out), std::process::id()),
    )
}

/// Every regular file under `dir`, as paths relative to it with `/` separators, sorted.
fn list_files(dir: &Path) -> std::io::Result<Vec<String>> {
    fn walk(root: &Path, dir: &Path, out: &mut Vec<String>) -> std::io::Result<()> {
        for e in std::fs::read_dir(dir)? {
            let e = e?;
            let p = e.path();
            if e.file_type()?.is_dir() {
                walk(root, &p, out)?;
            } else {
                let rel = p.strip_prefix(root).unwrap_or(&p);
                let parts: Vec<String> = rel
                    .components()
                    .map(|c| c.as_os_str().to_string_lossy().into_owned())
                    .collect();
                out.push(parts.join("/"));
            }
        }
        Ok(())
    }
    let mut v = Vec::new();
    walk(dir, dir, &mut v)?;
    v.sort();
    Ok(v)
}

/// Files of the folder `dir` that its `manifest.json` does not vouch for: not listed, or
/// changed since rea wrote them (another SHA-256). All of them when there is no readable
/// manifest.
pub fn foreign_files(dir: &Path) -> std::io::Result<Vec<String>> {
    let files = list_files(dir)?;
    let manifest: Option<Value> = std::fs::read_to_string(dir.join(MANIFEST))
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok());
    let Some(listed) = manifest.as_ref().and_then(|m| m["files"].as_array()) else {
        return Ok(files);
    };
    let hash_of = |name: &str| {
        listed
            .iter()
            .find(|f| f["path"].as_str() == Some(name))
            .and_then(|f| f["sha256"].as_str())
    };
    Ok(files
        .into_iter()
        .filter(|f| f != MANIFEST)
        .filter(|f| match hash_of(f) {
            None => true,
            Some(h) => {
                crate::pipeline::results::file_hash(&dir.join(f))
                    .ok()
                    .as_deref()
                    != Some(h)
            }
        })
        .collect())
}

fn describe_files(files: &[String]) -> String {
    let shown = files.len().min(5);
    let mut s = files[..shown].join(", ");
    if files.len() > shown {
        s.push_str(&format!(" and {} more", files.len() - shown));
    }
    s
}

/// Is `pid` a live process? (Linux: /proc; elsewhere assumed alive, so nothing is removed.)
fn process_alive(pid: u32) -> bool {
    if cfg!(target_os = "linux") {
        Path::new(&format!("/proc/{pid}")).exists()
    } else {
        true
    }
}

/// The output folder of a run, checked.
pub struct Target {
    out: PathBuf,
    /// `OUT` holds foreign files and `--force` was given: keep it aside instead of removing.
    keep_old: bool,
}

impl Target {
    /// Checks `out` (see the module doc) and repairs what an interrupted earlier run left.
    /// `inputs` are the run's input files: none may lie inside `out`, which is replaced.
    pub fn prepare(out: &Path, force: bool, inputs: &[&Path]) -> Result<Target> {
        if file_name(out).is_empty() || out.file_name().is_none() {
            return Err(output_error(format!(
                "--out {}: expected a folder name (not '.', '..' or a root)",
                out.display()
            )));
        }
        let _step = step();
        let previous = previous_of(out);
        if previous.exists() && !out.exists() {
            // Interrupted between the two renames of a swap: the previous set is complete.
            std::fs::rename(&previous, out)
                .map_err(|e| io_failure(&previous, "restoring the previous result set", e))?;
        } else if previous.is_dir() {
            // Interrupted before removing the previous set: OUT is the newer complete one.
            let foreign = foreign_files(&previous)
                .map_err(|e| io_failure(&previous, "reading the folder", e))?;
            if !foreign.is_empty() {
                return Err(output_error(format!(
                    "{} holds files rea did not write ({}): move it away (rea uses this name while it replaces {})",
                    previous.display(),
                    describe_files(&foreign),
                    out.display()
                )));
            }
            std::fs::remove_dir_all(&previous)
                .map_err(|e| io_failure(&previous, "removing a stale previous set", e))?;
        }
        remove_stale_staging(out);
        let mut keep_old = false;
        if out.exists() {
            if !out.is_dir() {
                return Err(output_error(format!(
                    "--out {}: exists and is not a folder (expected a folder for the result set)",
                    out.display()
                )));
            }
            let foreign =
                foreign_files(out).map_err(|e| io_failure(out, "reading the folder", e))?;
            if !foreign.is_empty() {
                if !force {
                    return Err(output_error(format!(
                        "--out {}: holds files rea did not write ({}; no {MANIFEST} lists them as rea's): refusing to replace them; choose another folder, or give --force to replace the folder (its old content is then kept as {}.replaced-UNIXTIME, nothing is deleted)",
                        out.display(),
                        describe_files(&foreign),
                        file_name(out)
                    )));
                }
                keep_old = true;
            }
            if let Ok(o) = out.canonicalize() {
                for i in inputs {
                    if let Ok(c) = i.canonicalize()
                        && c.starts_with(&o)
                    {
                        return Err(output_error(format!(
                            "--out {}: holds this run's input {} and would be replaced by the results; choose another --out",
                            out.display(),
                            i.display()
                        )));
                    }
                }
            }
        }
        Ok(Target {
            out: out.to_path_buf(),
            keep_old,
        })
    }

    /// Makes the empty staging folder `.OUT.rea-tmp-PID` beside `OUT`.
    pub fn stage(self) -> Result<Staging> {
        let dir = staging_of(&self.out);
        let _step = step();
        let _ = std::fs::remove_dir_all(&dir);
        if let Some(parent) = dir.parent()
            && !parent.as_os_str().is_empty()
        {
            std::fs::create_dir_all(parent)
                .map_err(|e| io_failure(parent, "making the output's parent folder", e))?;
        }
        std::fs::create_dir(&dir)
            .map_err(|e| io_failure(&dir, "making the temporary result folder", e))?;
        pending().push(dir.clone());
        Ok(Staging {
            target: self,
            dir,
            done: false,
            written: Mutex::new(crate::io::Unsynced::default()),
        })
    }
}

/// Removes `.OUT.rea-tmp-PID` folders of processes that no longer run.
fn remove_stale_staging(out: &Path) {
    let prefix = format!(".{}{TMP_TAG}", file_name(out));
    let parent = match out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let Ok(entries) = std::fs::read_dir(&parent) else {
        return;
    };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if let Some(pid) = name
            .strip_prefix(&prefix)
            .and_then(|p| p.parse::<u32>().ok())
            && pid != std::process::id()
            && !process_alive(pid)
        {
            let _ = std::fs::remove_dir_all(e.path());
        }
    }
}

/// The staging folder of a set being written; removed on drop unless committed.
pub struct Staging {
    target: Target,
    dir: PathBuf,
    done: bool,
    /// The files [`Staging::write`] wrote through [`crate::io::write_atomic`], with their
    /// SHA-256 taken as they were written (the manifest's, without reading them back),
    /// being synced; [`Staging::commit`] waits for it before the swap.
    written: Mutex<crate::io::Unsynced>,
}

impl Staging {
    /// The staging folder (write here through [`Staging::write`]).
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// A path inside the staging folder as it will be once the set is in place.
    pub fn public_path(&self, p: &str) -> String {
        let staging = self.dir.display().to_string();
        match p.strip_prefix(&staging) {
            Some(rest) => format!("{}{rest}", self.target.out.display()),
            None => p.to_string(),
        }
    }

    /// Runs `f` on the staging folder while holding the lock that the signal handler waits
    /// for, so that a signal never races with files being made in it. The files `f` writes
    /// through [`crate::io::write_atomic`] are hashed as written and synced by a thread of
    /// their own meanwhile; [`Staging::commit`] waits for it ([`crate::io::record_writes`]).
    pub fn write<T>(&self, f: impl FnOnce(&Path) -> T) -> T {
        test_delay("write");
        let _step = step();
        let (value, written) = crate::io::record_writes(|| f(&self.dir));
        self.written
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .append(written);
        value
    }

    /// The SHA-256 of the staged file `p` as [`Staging::write`] wrote it, when it did and
    /// the file still has that size; otherwise read back and hashed.
    fn staged_hash(&self, p: &Path, bytes: u64) -> Result<String> {
        let written = self.written.lock().unwrap_or_else(|e| e.into_inner());
        match written.files().rev().find(|w| w.path == p) {
            Some(w) if w.bytes == bytes => Ok(w.sha256.clone()),
            _ => crate::pipeline::results::file_hash(p),
        }
    }

    /// Writes `manifest.json` and swaps the staging folder in as `OUT` (module doc).
    /// `inputs` are (role, path, sha256); the command line is this process's.
    pub fn commit(
        mut self,
        inputs: &crate::pipeline::results::InputFiles,
    ) -> Result<Option<PathBuf>> {
        test_delay("manifest");
        let files = list_files(&self.dir)
            .map_err(|e| io_failure(&self.dir, "listing the result files", e))?;
        let mut listed = Vec::new();
        for f in files.iter().filter(|f| *f != MANIFEST) {
            let p = self.dir.join(f);
            let bytes = std::fs::metadata(&p).map(|m| m.len()).unwrap_or(0);
            let hash = self.staged_hash(&p, bytes)?;
            listed.push(json!({ "path": f, "sha256": hash, "bytes": bytes }));
        }
        let manifest = json!({
            "rea_version": env!("CARGO_PKG_VERSION"),
            "command": std::env::args().collect::<Vec<_>>(),
            "created_unix_s": std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_secs())
                .unwrap_or(0),
            "inputs": inputs
                .iter()
                .map(|(role, path, hash)| json!({ "role": role, "path": self.public_path(path), "sha256": hash }))
                .collect::<Vec<_>>(),
            "files": listed,
        });
        let text = serde_json::to_string_pretty(&manifest)
            .map_err(|e| output_error(format!("manifest: {e}")))?;
        self.write(|d| crate::io::write_atomic(&d.join(MANIFEST), text.as_bytes()))?;
        // Every staged file (and the manifest) synced before the swap.
        std::mem::take(&mut *self.written.lock().unwrap_or_else(|e| e.into_inner())).sync()?;
        test_delay("swap");
        let out = self.target.out.clone();
        let previous = previous_of(&out);
        let kept = if self.target.keep_old {
            let t = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_secs())
                .unwrap_or(0);
            Some(sibling(&out, format!("{}.replaced-{t}", file_name(&out))))
        } else {
            None
        };
        let swap = step();
        let aside = kept.clone().unwrap_or(previous.clone());
        let had_old = out.exists();
        if had_old && let Err(e) = std::fs::rename(&out, &aside) {
            drop(swap);
            return Err(io_failure(&out, "moving the previous result set aside", e));
        }
        if let Err(e) = std::fs::rename(&self.dir, &out) {
            if had_old {
                let _ = std::fs::rename(&aside, &out);
            }
            drop(swap);
            return Err(io_failure(&out, "moving the new result set in", e));
        }
        pending().retain(|s| s != &self.dir);
        self.done = true;
        if had_old && kept.is_none() {
            // The swap is done: OUT is the new set. Keep the lock until the previous set is
            // gone, so that a signal cannot leave half of it behind.
            let _ = std::fs::remove_dir_all(&previous);
        }
        drop(swap);
        Ok(kept)
    }
}

impl Drop for Staging {
    fn drop(&mut self) {
        if !self.done {
            let _step = step();
            let _ = std::fs::remove_dir_all(&self.dir);
            pending().retain(|s| s != &self.dir);
        }
    }
}
