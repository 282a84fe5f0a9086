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
    let result = (|| -> std::io::Result<()> {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(Error::io(path, e));
    }
    Ok(())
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
