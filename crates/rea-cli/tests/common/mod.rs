//! Helpers shared by the CLI's tests: the binary, the demo's lab files as inputs, `rea run`
//! argument lists, the shared data sets (skipped with a visible reason when absent), and the
//! checks that an output folder is one complete result set with no temporary file beside it.
#![allow(dead_code, clippy::unwrap_used)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

// The shared data sets, as the rea-core tests find them (`shared_dir`, `shared_dataset`).
#[path = "../../../../tests/rust/common/shared.rs"]
mod shared;
#[allow(unused_imports, reason = "not every test binary reads shared data")]
pub use shared::{shared_dataset, shared_dir};

/// A fresh folder under the system temp dir, removed when the test that made it passes
/// (kept after a failure, for a look at what the run wrote).
pub struct TempDir(PathBuf);

impl std::ops::Deref for TempDir {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl AsRef<Path> for TempDir {
    fn as_ref(&self) -> &Path {
        &self.0
    }
}

impl AsRef<std::ffi::OsStr> for TempDir {
    fn as_ref(&self) -> &std::ffi::OsStr {
        self.0.as_os_str()
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

/// A fresh folder `rea-cli-TAG-PID` under the system temp dir ([`TempDir`]).
pub fn temp_dir(tag: &str) -> TempDir {
    let d = std::env::temp_dir().join(format!("rea-cli-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    TempDir(d)
}

/// `rea ARGS` (`CARGO_BIN_EXE_rea`), not yet run.
pub fn rea_command<S: AsRef<std::ffi::OsStr>>(args: &[S]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_rea"));
    c.args(args);
    c
}

/// Runs `rea ARGS` to the end.
pub fn rea<S: AsRef<std::ffi::OsStr>>(args: &[S]) -> Output {
    rea_command(args).output().unwrap()
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The demo's lab files.
pub struct DemoInputs {
    pub dir: PathBuf,
    pub trc: PathBuf,
    pub grf: PathBuf,
    pub xml: PathBuf,
    pub osim: PathBuf,
}

impl DemoInputs {
    /// `--markers TRC --grf GRF --external-loads XML`, for [`rea_run`].
    pub fn lab_flags(&self) -> [(&'static str, &Path); 3] {
        [
            ("--markers", &self.trc),
            ("--grf", &self.grf),
            ("--external-loads", &self.xml),
        ]
    }
}

/// The demo's lab files (`rea demo --out dir/demo`).
pub fn demo(dir: &Path) -> DemoInputs {
    demo_named(dir, "demo", &[])
}

/// The lab files of `rea demo --out dir/NAME EXTRA`.
pub fn demo_named(dir: &Path, name: &str, extra: &[&str]) -> DemoInputs {
    let demo = dir.join(name);
    let mut args = vec!["demo", "--out", demo.to_str().unwrap(), "--quiet"];
    args.extend_from_slice(extra);
    let o = rea(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    let input = demo.join("input");
    DemoInputs {
        trc: input.join("demo_walk.trc"),
        grf: input.join("demo_walk_grf.mot"),
        xml: input.join("demo_walk_grf.xml"),
        osim: input.join("demo_model.osim"),
        dir: demo,
    }
}

/// `run FLAG PATH ... EXTRA...`: the arguments of `rea run` with `flags` (each a flag and
/// its path) and then `extra`.
pub fn run_argv(flags: &[(&str, &Path)], extra: &[&str]) -> Vec<String> {
    let mut a = vec!["run".to_string()];
    for (flag, path) in flags {
        a.push(flag.to_string());
        a.push(path.display().to_string());
    }
    a.extend(extra.iter().map(|s| s.to_string()));
    a
}

/// Runs `rea run` with `flags` and `extra` ([`run_argv`]) to the end.
pub fn rea_run(flags: &[(&str, &Path)], extra: &[&str]) -> Output {
    rea(&run_argv(flags, extra))
}

/// `rea run` arguments on the given markers/GRF/ExternalLoads into `out`, over one cycle,
/// plus `extra`.
pub fn run_args(trc: &Path, grf: &Path, xml: &Path, out: &Path, extra: &[&str]) -> Vec<String> {
    let mut e = vec!["--cycle", "--quiet"];
    e.extend_from_slice(extra);
    run_argv(
        &[
            ("--markers", trc),
            ("--grf", grf),
            ("--external-loads", xml),
            ("--out", out),
        ],
        &e,
    )
}

/// A fresh folder `tag` with the demo's inputs and a first result set in `out` made from
/// them with `extra` (which must exit with `code`): (folder, inputs, out, its manifest).
pub fn with_previous_set(
    tag: &str,
    extra: &[&str],
    code: i32,
) -> (TempDir, DemoInputs, PathBuf, serde_json::Value) {
    let d = temp_dir(tag);
    let inp = demo(&d);
    let out = d.join("out");
    let o = rea(&run_args(&inp.trc, &inp.grf, &inp.xml, &out, extra));
    assert_eq!(o.status.code(), Some(code), "{}", stderr(&o));
    let m = assert_complete_set(&out);
    (d, inp, out, m)
}

fn sha256(path: &Path) -> String {
    use sha2::Digest;
    format!("{:x}", sha2::Sha256::digest(std::fs::read(path).unwrap()))
}

/// Every file under `dir`, relative, `/`-separated, sorted.
pub fn files_under(dir: &Path) -> Vec<String> {
    fn walk(root: &Path, d: &Path, v: &mut Vec<String>) {
        for e in std::fs::read_dir(d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                walk(root, &p, v);
            } else {
                let rel = p.strip_prefix(root).unwrap();
                v.push(rel.to_string_lossy().replace('\\', "/"));
            }
        }
    }
    let mut v = Vec::new();
    walk(dir, dir, &mut v);
    v.sort();
    v
}

/// `out` is one complete result set: its manifest lists exactly the other files, with
/// matching SHA-256, and the run's main outputs are there. Returns the manifest.
pub fn assert_complete_set(out: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(out.join("manifest.json")).unwrap_or_else(|e| {
        panic!(
            "{}: no manifest.json ({e}): {:?}",
            out.display(),
            files_under(out)
        )
    });
    let m: serde_json::Value = serde_json::from_str(&text).unwrap();
    let mut listed: Vec<String> = Vec::new();
    for f in m["files"].as_array().unwrap() {
        let p = f["path"].as_str().unwrap();
        assert_eq!(
            sha256(&out.join(p)),
            f["sha256"].as_str().unwrap(),
            "{}: {p} does not match the manifest",
            out.display()
        );
        listed.push(p.to_string());
    }
    listed.push("manifest.json".into());
    listed.sort();
    assert_eq!(
        files_under(out),
        listed,
        "{}: files vs manifest",
        out.display()
    );
    for must in [
        "kinematics.mot",
        "summary.json",
        "report.html",
        "standard/residuals.sto",
    ] {
        assert!(
            listed.iter().any(|f| f == must),
            "{}: no {must}",
            out.display()
        );
    }
    assert_eq!(m["rea_version"], env!("CARGO_PKG_VERSION"));
    m
}

/// Nothing but `expected` beside each other in `parent` (no `.X.rea-tmp-PID`, no
/// `X.previous`, no stray temporary file).
pub fn assert_only(parent: &Path, expected: &[&str]) {
    let mut names: Vec<String> = std::fs::read_dir(parent)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    let mut want: Vec<String> = expected.iter().map(|s| s.to_string()).collect();
    want.sort();
    assert_eq!(names, want, "{}", parent.display());
}

/// No temporary file (`.NAME.tmp-PID`, `.NAME.rea-tmp-PID`, `*.previous`) anywhere under
/// `dir`.
pub fn assert_no_temp_under(dir: &Path) {
    for f in files_under(dir) {
        assert!(
            !f.contains(".tmp-") && !f.contains(".previous"),
            "{}: temporary file {f}",
            dir.display()
        );
    }
}
