//! Readers and writers for the file formats gait labs use (one module per format).
//!
//! Units are converted here and nowhere else: everything returned is SI (metres, radians,
//! newtons) with the file's original units recorded where a writer needs them back.
//!
//! | module | format | reads into |
//! |---|---|---|
//! | [`storage`] | OpenSim Storage `.sto` / `.mot` | [`storage::Table`] (values as written; `in_degrees` flag) |
//! | [`trc`] | TRC markers | [`trc::Markers`] (metres, NaN when missing) |
//! | [`external_loads`] | OpenSim ExternalLoads `.xml` | [`external_loads::ExternalLoads`]; with a GRF table the reactions it names ([`external_loads::Contacts`]: [`GroundReaction`](crate::contact::GroundReaction)`<String>`, on the bodies named), or without one the table's force plates ([`external_loads::plates_from_table`]: [`GroundReaction`](crate::contact::GroundReaction)`<()>`) |
//! | [`marker_set`] | OpenSim MarkerSet (file or inside `.osim`) | `Vec<`[`marker_set::MarkerSpec`]`>` |
//! | [`ik_tasks`] | OpenSim IKTaskSet, IK / Scale set-ups | [`ik_tasks::IkTaskSet`], [`ik_tasks::IkSetup`] |
//!
//! A C3D's force plates become ground reactions through [`c3d::PlateOutput::reaction`].
//! Ground reactions are [`crate::contact::GroundReaction`] from the reader on.
//!
//! Every reader has `read(path)` and a `from_str(text, path)` (or `parse_*_str`) that takes
//! the text and a path used only in error messages; the fuzz targets in `fuzz/` use those.
//! Readers never panic. Errors name the file and the 1-based line and field (text formats,
//! [`Error::Parse`]) or the element path (XML, [`Error::Xml`]) and say what was expected.
//! Writers validate first and go through [`write_atomic`]; what a reader accepts, its writer
//! writes back so that reading again gives the same values.

use std::io::Write;
use std::path::Path;

use crate::error::{Error, Result};

pub mod c3d;
pub mod external_loads;
pub mod ik_tasks;
pub mod marker_set;
pub mod osim;
pub mod scale_setup;
pub mod storage;
pub mod trc;

#[cfg(test)]
pub(crate) mod test_support;
pub(crate) mod text;
mod xml;

/// Writes `bytes` to `path` atomically: a temporary file in the same folder, flushed and
/// synced, then renamed over `path`. A failure leaves any existing `path` untouched and no
/// temporary file behind.
///
/// Inside a [`record_writes`] scope on this thread the file is renamed at once and handed
/// to the scope's syncing thread, and its SHA-256 is taken from `bytes` as they are written
/// (see there).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => std::path::PathBuf::from("."),
    };
    let name = path
        .file_name()
        .ok_or_else(|| Error::invalid("output path", "a file name", path.display()))?;
    let tmp = dir.join(format!(
        ".{}.tmp-{}",
        name.to_string_lossy(),
        std::process::id()
    ));
    let recording = JOURNAL.with_borrow(|j| j.is_some());
    let result = (|| -> std::io::Result<std::fs::File> {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        if !recording {
            f.sync_all()?;
        }
        std::fs::rename(&tmp, path)?;
        Ok(f)
    })();
    match result {
        Ok(file) if recording => {
            let written = WrittenFile {
                path: path.to_path_buf(),
                sha256: sha256_hex(bytes),
                bytes: bytes.len() as u64,
            };
            JOURNAL.with_borrow_mut(|j| {
                if let Some(j) = j {
                    j.record(written, file);
                }
            });
            Ok(())
        }
        Ok(_) => Ok(()),
        Err(e) => {
            let _ = std::fs::remove_file(&tmp);
            Err(Error::io(path, e))
        }
    }
}

/// SHA-256 of `bytes`, lower-case hex.
pub fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::Digest;
    format!("{:x}", sha2::Sha256::digest(bytes))
}

/// A file [`write_atomic`] wrote inside a [`record_writes`] scope.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct WrittenFile {
    /// The path as given to [`write_atomic`].
    pub path: std::path::PathBuf,
    /// SHA-256 of the bytes written, lower-case hex.
    pub sha256: String,
    /// Size, bytes.
    pub bytes: u64,
}

/// A thread that syncs the files sent to it one after another, while the sender goes on
/// (its first error ends it).
#[derive(Debug)]
struct Syncer {
    send: std::sync::mpsc::Sender<(std::path::PathBuf, std::fs::File)>,
    done: std::thread::JoinHandle<Result<()>>,
}

impl Syncer {
    fn start() -> Self {
        let (send, files) = std::sync::mpsc::channel::<(std::path::PathBuf, std::fs::File)>();
        let done = std::thread::spawn(move || {
            for (path, f) in files {
                f.sync_all().map_err(|e| Error::io(&path, e))?;
            }
            Ok(())
        });
        Self { send, done }
    }

    /// Waits until every file sent is synced.
    fn finish(self) -> Result<()> {
        drop(self.send);
        self.done
            .join()
            .unwrap_or_else(|p| std::panic::resume_unwind(p))
    }
}

/// The files written in an open [`record_writes`] scope, and the thread syncing them
/// (started with the first file).
#[derive(Debug, Default)]
pub struct Unsynced {
    written: Vec<WrittenFile>,
    syncers: Vec<Syncer>,
}

impl Unsynced {
    fn record(&mut self, written: WrittenFile, file: std::fs::File) {
        if self.syncers.is_empty() {
            self.syncers.push(Syncer::start());
        }
        let path = written.path.clone();
        self.written.push(written);
        if let Err(std::sync::mpsc::SendError((path, f))) = self.syncers[0].send.send((path, file))
        {
            // The syncing thread has stopped at an error (reported by `sync`): sync here.
            let _ = f.sync_all().map_err(|e| Error::io(&path, e));
        }
    }

    /// The files, in the order written.
    pub fn files(&self) -> impl DoubleEndedIterator<Item = &WrittenFile> {
        self.written.iter()
    }

    /// Adds `other`'s files after these.
    pub fn append(&mut self, other: Unsynced) {
        self.written.extend(other.written);
        self.syncers.extend(other.syncers);
    }

    /// Waits until every file is synced (the first error wins) and returns them.
    pub fn sync(self) -> Result<Vec<WrittenFile>> {
        let mut result = Ok(());
        for s in self.syncers {
            let r = s.finish();
            if result.is_ok() {
                result = r;
            }
        }
        result.map(|()| self.written)
    }
}

/// The open [`record_writes`] scope of this thread; `None` outside a scope.
type Journal = Option<Unsynced>;

thread_local! {
    static JOURNAL: std::cell::RefCell<Journal> = const { std::cell::RefCell::new(None) };
}

/// Restores the enclosing scope's journal when a [`record_writes`] scope ends (also on a
/// panic), handing back this scope's files. `outer` is `Some` while the scope is open.
struct JournalScope {
    outer: Option<Journal>,
}

impl JournalScope {
    fn finish(mut self) -> Unsynced {
        let outer = self.outer.take().flatten();
        JOURNAL
            .with_borrow_mut(|j| std::mem::replace(j, outer))
            .unwrap_or_default()
    }
}

impl Drop for JournalScope {
    fn drop(&mut self) {
        if let Some(outer) = self.outer.take() {
            JOURNAL.with_borrow_mut(|j| *j = outer);
        }
    }
}

/// Runs `f`, recording the files [`write_atomic`] writes on this thread meanwhile, and
/// returns `f`'s value with them. For files inside a folder that becomes visible only
/// later (a result set's staging folder, [`crate::batch::result_set`]): each is renamed
/// into place unsynced, its SHA-256 taken from the bytes as they are written (no reading
/// back for a manifest), and handed to one syncing thread that syncs the files in turn
/// while `f` goes on formatting the next (the disk waits overlap the work instead of
/// adding to it); the caller waits for it ([`Unsynced::sync`]) before it publishes the
/// folder. Scopes nest (an inner scope's files are its own).
///
/// One thread, not one per file: 12 files synced at the same time from 12 threads took
/// longer than one after another (subject01, load 5, strace: 13-45 ms from the first
/// sync's start to the last's end, against 7-18 ms in all for 12 in turn).
pub fn record_writes<T>(f: impl FnOnce() -> T) -> (T, Unsynced) {
    let scope = JournalScope {
        outer: Some(JOURNAL.with_borrow_mut(|j| j.replace(Unsynced::default()))),
    };
    let value = f();
    (value, scope.finish())
}

/// Reads the text file `path` and parses it with `parse` (a format's `from_str`, which gets
/// `path` for its messages).
pub(crate) fn read_parsed<T>(
    path: &Path,
    parse: impl FnOnce(&str, &Path) -> Result<T>,
) -> Result<T> {
    parse(&read_text(path)?, path)
}

/// Reads a whole text file, mapping errors to [`Error::Io`].
pub fn read_text(path: &Path) -> Result<String> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    String::from_utf8(bytes).or_else(|e| {
        // Lab files are sometimes Latin-1; keep going with a lossy conversion.
        Ok(String::from_utf8_lossy(e.as_bytes()).into_owned())
    })
}
pub(crate) mod svg;
pub mod urdf;

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests: a failed unwrap is a failed test
mod tests {
    use super::*;

    /// A fresh empty folder under the system's temporary folder.
    fn scratch(name: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("rea-io-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn record_writes_hashes_what_it_writes_and_nests() {
        let d = scratch("record");
        // FIPS 180-2, appendix B.1: SHA-256("abc").
        let abc = "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad";
        let (inner, outer) = record_writes(|| {
            write_atomic(&d.join("a.txt"), b"abc").unwrap();
            let (_, inner) = record_writes(|| write_atomic(&d.join("b.txt"), b"").unwrap());
            write_atomic(&d.join("c.txt"), &[7u8; 100_000]).unwrap();
            inner.sync().unwrap()
        });
        let outer = outer.sync().unwrap();
        let names = |w: &[WrittenFile]| {
            w.iter()
                .map(|f| f.path.file_name().unwrap().to_string_lossy().into_owned())
                .collect::<Vec<_>>()
        };
        assert_eq!(names(&outer), ["a.txt", "c.txt"]);
        assert_eq!(names(&inner), ["b.txt"]);
        assert_eq!(outer[0].sha256, abc);
        assert_eq!((outer[0].bytes, outer[1].bytes), (3, 100_000));
        for w in outer.iter().chain(&inner) {
            assert_eq!(w.sha256, sha256_hex(&std::fs::read(&w.path).unwrap()));
        }
        // Outside a scope nothing is recorded, and no temporary file stays behind.
        write_atomic(&d.join("d.txt"), b"abc").unwrap();
        let (_, none) = record_writes(|| ());
        assert!(none.sync().unwrap().is_empty());
        let mut left: Vec<String> = std::fs::read_dir(&d)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        left.sort();
        assert_eq!(left, ["a.txt", "b.txt", "c.txt", "d.txt"]);
        std::fs::remove_dir_all(&d).unwrap();
    }
}
