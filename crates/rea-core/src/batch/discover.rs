//! `rea batch --discover DIR`: a study manifest from a folder of OpenSim set-up files
//! (issue 17), written out for review before it is run.
//!
//! Every `.xml` under `DIR` (sub-folders included, hidden ones skipped) whose document is an
//! `InverseKinematicsTool`, `InverseDynamicsTool` or `RRATool` set-up is read. A trial is an
//! IK set-up (its `model_file`, `marker_file` and the set-up itself as `ik_tasks`: marker
//! weights and coordinate tasks) joined with the ID or RRA set-up whose `coordinates_file` /
//! `desired_kinematics_file` is the IK set-up's `output_motion_file`; that set-up gives the
//! reactions (`external_loads_file` and the ExternalLoads' `datafile`) and the window (RRA's
//! `initial_time`/`final_time`, the window REA replaces, before ID's `time_range`, before
//! IK's). OpenSim resolves a set-up's file names against the set-up's folder; so does this.
//! What cannot become a trial (an IK set-up without reactions, an ID/RRA set-up on
//! kinematics no IK set-up makes) is listed as a note, and as a `#` comment in the manifest.

use std::path::{Path, PathBuf};

use super::manifest::{COLUMNS, StudyTrial};
use super::trial::TrialSpec;
use crate::error::{Error, Result};
use crate::pipeline::load::TrialFiles;

/// The kind of an OpenSim set-up file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Tool {
    Ik,
    Id,
    Rra,
}

/// What a set-up names (paths resolved against its folder).
#[derive(Clone, Debug)]
struct Setup {
    tool: Tool,
    path: PathBuf,
    name: String,
    model: Option<PathBuf>,
    markers: Option<PathBuf>,
    motion_in: Option<PathBuf>,
    motion_out: Option<PathBuf>,
    external_loads: Option<PathBuf>,
    window: Option<(f64, f64)>,
}

fn text_of<'a>(tool: roxmltree::Node<'a, 'a>, tag: &str) -> Option<&'a str> {
    tool.children()
        .find(|c| c.has_tag_name(tag))
        .and_then(|c| c.text())
        .map(str::trim)
        .filter(|t| !t.is_empty() && *t != "Unassigned")
}

/// Reads `path` as an IK/ID/RRA set-up; `Ok(None)` when it is another XML file.
fn read_setup(path: &Path) -> Result<Option<Setup>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let Ok(doc) = roxmltree::Document::parse(&text) else {
        return Ok(None);
    };
    let root = doc.root_element();
    let Some((tool, node)) = root.children().find_map(|c| {
        let t = match c.tag_name().name() {
            "InverseKinematicsTool" => Tool::Ik,
            "InverseDynamicsTool" => Tool::Id,
            "RRATool" => Tool::Rra,
            _ => return None,
        };
        Some((t, c))
    }) else {
        return Ok(None);
    };
    let dir = path.parent().unwrap_or(Path::new("."));
    let file = |tag: &str| text_of(node, tag).map(|t| dir.join(t));
    let number = |tag: &str| text_of(node, tag).and_then(|t| t.parse::<f64>().ok());
    let range = text_of(node, "time_range").and_then(|t| {
        let v: Vec<f64> = t
            .split_whitespace()
            .filter_map(|x| x.parse().ok())
            .collect();
        (v.len() == 2).then(|| (v[0], v[1]))
    });
    let window = match tool {
        Tool::Rra => number("initial_time").zip(number("final_time")),
        _ => range,
    };
    let name = node
        .attribute("name")
        .map(str::to_string)
        .or_else(|| path.file_stem().map(|s| s.to_string_lossy().into_owned()))
        .unwrap_or_default();
    Ok(Some(Setup {
        tool,
        path: path.to_path_buf(),
        name,
        model: file("model_file"),
        markers: file("marker_file"),
        motion_in: match tool {
            Tool::Id => file("coordinates_file"),
            Tool::Rra => file("desired_kinematics_file"),
            Tool::Ik => None,
        },
        motion_out: (tool == Tool::Ik)
            .then(|| file("output_motion_file"))
            .flatten(),
        external_loads: file("external_loads_file"),
        window,
    }))
}

/// The `datafile` of an ExternalLoads file, resolved against its folder.
fn loads_datafile(path: &Path) -> Result<PathBuf> {
    let loads = crate::io::external_loads::ExternalLoads::read(path)?;
    let data = loads.datafile.ok_or_else(|| {
        Error::xml(
            path,
            "/OpenSimDocument/ExternalLoads/datafile",
            "no datafile (expected the GRF .mot these loads read)",
        )
    })?;
    Ok(path.parent().unwrap_or(Path::new(".")).join(data.trim()))
}

fn xml_files(dir: &Path, out: &mut Vec<PathBuf>) -> Result<()> {
    let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| Error::io(dir, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .collect();
    entries.sort();
    for p in entries {
        let hidden = p
            .file_name()
            .is_some_and(|n| n.to_string_lossy().starts_with('.'));
        if hidden {
            continue;
        }
        if p.is_dir() {
            xml_files(&p, out)?;
        } else if p.extension().is_some_and(|e| e.eq_ignore_ascii_case("xml")) {
            out.push(p);
        }
    }
    Ok(())
}

/// `a` and `b` name the same file (compared canonically when both exist).
fn same_file(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(x), Ok(y)) => x == y,
        _ => a == b,
    }
}

/// A trial name made of the allowed characters, unique among `taken`.
fn trial_name(raw: &str, taken: &[StudyTrial]) -> String {
    let mut base: String = raw
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-') {
                c
            } else {
                '_'
            }
        })
        .collect();
    while base.starts_with('.') {
        base.remove(0);
    }
    if base.is_empty() {
        base = "trial".into();
    }
    let mut name = base.clone();
    let mut k = 2;
    while taken.iter().any(|t| t.trial == name) {
        name = format!("{base}_{k}");
        k += 1;
    }
    name
}

/// The trials found under `dir` and notes on the set-ups that are not trials.
pub fn discover(dir: &Path) -> Result<(Vec<StudyTrial>, Vec<String>)> {
    let mut files = Vec::new();
    xml_files(dir, &mut files)?;
    let mut setups = Vec::new();
    for f in &files {
        if let Some(s) = read_setup(f)? {
            setups.push(s);
        }
    }
    let mut trials: Vec<StudyTrial> = Vec::new();
    let mut notes = Vec::new();
    let mut used = vec![false; setups.len()];
    for (i, ik) in setups
        .iter()
        .enumerate()
        .filter(|(_, s)| s.tool == Tool::Ik)
    {
        used[i] = true;
        let partners = partners_of(&setups, ik);
        for &j in &partners {
            used[j] = true;
        }
        let partner = partners
            .iter()
            .map(|&j| &setups[j])
            .find(|s| s.external_loads.is_some());
        let Some(p) = partner else {
            notes.push(format!(
                "{}: an IK set-up without an ID or RRA set-up on its output {} naming the reactions: not a trial (add the grf and external_loads columns by hand)",
                ik.path.display(),
                ik.motion_out
                    .as_ref()
                    .map_or("(none)".into(), |m| m.display().to_string())
            ));
            continue;
        };
        let Some(loads) = &p.external_loads else {
            continue;
        };
        let grf = match loads_datafile(loads) {
            Ok(g) => g,
            Err(e) => {
                notes.push(format!("{}: {e}: not a trial", p.path.display()));
                continue;
            }
        };
        let trial = trial_of(ik, p, loads, grf, &trials);
        trials.push(trial);
    }
    unused_setup_notes(&setups, &used, &mut notes);
    Ok((trials, notes))
}

/// The ID and RRA set-ups on the output of the IK set-up `ik` (indices into `setups`), RRA
/// first (its window is REA's job).
fn partners_of(setups: &[Setup], ik: &Setup) -> Vec<usize> {
    let mut partners: Vec<usize> = (0..setups.len())
        .filter(|&j| {
            let s = &setups[j];
            s.tool != Tool::Ik
                && matches!((&s.motion_in, &ik.motion_out), (Some(a), Some(b)) if same_file(a, b))
        })
        .collect();
    partners.sort_by_key(|&j| if setups[j].tool == Tool::Rra { 0 } else { 1 });
    partners
}

/// The trial of the IK set-up `ik` with its partner `p` (external loads `loads` on the
/// reactions file `grf`), named apart from the trials already found.
fn trial_of(
    ik: &Setup,
    p: &Setup,
    loads: &Path,
    grf: PathBuf,
    trials: &[StudyTrial],
) -> StudyTrial {
    let window = p.window.or(ik.window);
    let subject = ik
        .path
        .parent()
        .and_then(|d| d.file_name())
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let raw = ik
        .markers
        .as_ref()
        .and_then(|m| m.file_stem())
        .map_or(ik.name.clone(), |s| s.to_string_lossy().into_owned());
    StudyTrial {
        trial: trial_name(&raw, trials),
        subject,
        spec: TrialSpec {
            model: ik.model.clone().or_else(|| p.model.clone()),
            files: TrialFiles {
                markers: ik.markers.clone(),
                grf: Some(grf),
                external_loads: Some(loads.to_path_buf()),
                ..TrialFiles::default()
            },
            ik_tasks: Some(ik.path.clone()),
            start: window.map(|w| w.0),
            end: window.map(|w| w.1),
            ..TrialSpec::default()
        },
        source: format!("{} + {}", ik.path.display(), p.path.display()),
    }
}

/// A note for each set-up of `setups` not `used` by a trial: no IK set-up writes its input.
fn unused_setup_notes(setups: &[Setup], used: &[bool], notes: &mut Vec<String>) {
    for (s, u) in setups.iter().zip(used) {
        if !u {
            notes.push(format!(
                "{}: a{} set-up on {}, which no IK set-up here writes: not a trial",
                s.path.display(),
                match s.tool {
                    Tool::Id => "n ID",
                    _ => "n RRA",
                },
                s.motion_in
                    .as_ref()
                    .map_or("(no kinematics)".into(), |m| m.display().to_string())
            ));
        }
    }
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// `p` relative to `base` when it lies under it (else as it is), `/`-separated.
fn relative(p: &Path, base: Option<&Path>) -> String {
    let abs = |x: &Path| std::path::absolute(x).unwrap_or_else(|_| x.to_path_buf());
    let shown = match base {
        Some(b) => {
            let (pa, ba) = (abs(p), abs(b));
            // Lexically: `..` steps of the set-ups' own file names are kept.
            match pa.strip_prefix(&ba) {
                Ok(r) => r.to_path_buf(),
                Err(_) => pa,
            }
        }
        None => abs(p),
    };
    shown.display().to_string()
}

/// The manifest (CSV) of `trials`, with `notes` as `#` comments; paths relative to `base`
/// (the manifest's folder) when given and under it, absolute otherwise.
pub fn to_csv(trials: &[StudyTrial], notes: &[String], base: Option<&Path>) -> String {
    let mut s = String::from(
        "# Made by `rea batch --discover` from OpenSim IK/ID/RRA set-ups: review before running.\n",
    );
    for n in notes {
        s.push_str(&format!("# note: {}\n", n.replace('\n', " ")));
    }
    s.push_str(&COLUMNS.join(","));
    s.push('\n');
    let path = |p: &Option<PathBuf>| p.as_deref().map_or(String::new(), |p| relative(p, base));
    let number = |x: Option<f64>| x.map_or(String::new(), |x| format!("{x:?}"));
    for t in trials {
        let sp = &t.spec;
        let cells = [
            t.trial.clone(),
            t.subject.clone(),
            path(&sp.model),
            path(&sp.marker_set),
            path(&sp.files.markers),
            path(&sp.files.c3d),
            path(&sp.files.grf),
            path(&sp.files.external_loads),
            path(&sp.ik_tasks),
            number(sp.start),
            number(sp.end),
            if sp.cycle {
                "true".into()
            } else {
                String::new()
            },
            String::new(),
            path(&sp.config),
            path(&sp.scale_setup),
        ];
        s.push_str(
            &cells
                .iter()
                .map(|c| csv_field(c))
                .collect::<Vec<_>>()
                .join(","),
        );
        s.push('\n');
    }
    s
}
