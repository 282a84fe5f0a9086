//! Writes a pipeline result into an output folder in OpenSim formats, plus `summary.json`
//! and a self-contained `report.html`. Every file is written atomically; nothing is written
//! unless the run succeeded (the caller calls [`save`] only with a result). A result that
//! does not track the measurement is written too, marked by `summary.json`'s `fidelity`
//! verdict (`"fail"`) and shown first in `report.html`.
//!
//! Layout: `kinematics.mot` (REA coordinates, degrees), `speeds.sto`, `accelerations.sto`,
//! `moments.sto` (`<coordinate>_moment` / `<coordinate>_force`), `grf.mot` + `grf.xml`
//! (adjusted reactions; column identifiers from the input's ExternalLoads when given),
//! `standard/ik.mot`, `standard/moments.sto`, `standard/residuals.sto`, `summary.json`,
//! `report.html`.

use std::path::Path;

use serde_json::{Value, json};

use super::PipelineResult;
use crate::contact::GroundReaction;
use crate::error::{Error, Result};
use crate::io::external_loads::{ExternalForce, ExternalLoads};
use crate::io::storage::Table;
use crate::model::{CoordinateKind, Model};

/// Residual thresholds of the OpenSim "Simulation with OpenSim – best practices" guide
/// (Hicks et al. 2015, J. Biomech. Eng. 137(2):020905): peak residual force 10–25 N, RMS
/// 5–15 N; peak residual moment 75 Nm, RMS 50 Nm. The upper ends are used as pass marks.
pub const HICKS_PEAK_FORCE: f64 = 25.0;
pub const HICKS_RMS_FORCE: f64 = 15.0;
pub const HICKS_PEAK_MOMENT: f64 = 75.0;
pub const HICKS_RMS_MOMENT: f64 = 50.0;

/// Inputs described in the summary: (role, path, hash).
pub type InputFiles = Vec<(String, String, String)>;

/// A table of the coordinates followed by the model's coupled coordinates (OpenSim's
/// dependent coordinates, which OpenSim's tools expect in the file), rotational values in
/// degrees when `degrees`. `which` picks value (0), speed (1) or acceleration (2), the
/// coupled coordinates' by the chain rule from `qqq = [q, qd, qdd]` (frames x nq each;
/// only `q` is used for values) ([`Model::coupled_values`]); a coupled coordinate is in
/// degrees only if OpenSim converts it (see [`crate::model::CoupledCoordinate::kind`]).
/// (Public for the Python bindings' DataFrames, which show exactly these columns.)
pub fn coordinate_table(
    model: &Model,
    name: &str,
    time: &[f64],
    qqq: [&[f64]; 3],
    which: usize,
    degrees: bool,
) -> Result<Table> {
    let nq = model.nq();
    let data = qqq[which];
    let nc = model.coupled().len();
    let width = nq + nc;
    let mut d = Vec::with_capacity(time.len() * width);
    let mut coupled = vec![[0.0; 3]; nc];
    for k in 0..time.len() {
        let row = k * nq..(k + 1) * nq;
        for (i, c) in model.coordinates().iter().enumerate() {
            let v = data[k * nq + i];
            d.push(if degrees && c.kind == CoordinateKind::Rotational {
                v.to_degrees()
            } else {
                v
            });
        }
        let [q, qd, qdd] = qqq;
        model.coupled_values(&q[row.clone()], &qd[row.clone()], &qdd[row], &mut coupled);
        for (c, v) in model.coupled().iter().zip(&coupled) {
            let v = v[which];
            d.push(if degrees && c.kind == Some(CoordinateKind::Rotational) {
                v.to_degrees()
            } else {
                v
            });
        }
    }
    Table::new(
        name,
        model
            .coordinates()
            .iter()
            .map(|c| c.name.clone())
            .chain(model.coupled().iter().map(|c| c.name.clone()))
            .collect(),
        time.to_vec(),
        d,
        degrees,
    )
}

/// The column labels of `moments.sto`: `<coordinate>_moment` for rotational coordinates,
/// `<coordinate>_force` for translational ones (OpenSim's inverse dynamics labels).
pub fn moment_labels(model: &Model) -> Vec<String> {
    model
        .coordinates()
        .iter()
        .map(|c| match c.kind {
            CoordinateKind::Rotational => format!("{}_moment", c.name),
            CoordinateKind::Translational => format!("{}_force", c.name),
        })
        .collect()
}

fn rms(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x * x, n + 1));
    if n == 0 { 0.0 } else { (s / n as f64).sqrt() }
}

/// Residual statistics: per component RMS and max |.|, and the Hicks pass marks.
fn residual_stats(r: &[[f64; 6]]) -> Value {
    let comps = ["FX", "FY", "FZ", "MX", "MY", "MZ"];
    let mut out = serde_json::Map::new();
    let mut pass = true;
    for (j, c) in comps.iter().enumerate() {
        let r_rms = rms(r.iter().map(|x| x[j]));
        let r_max = r.iter().map(|x| x[j].abs()).fold(0.0, f64::max);
        let (pk, rm) = if j < 3 {
            (HICKS_PEAK_FORCE, HICKS_RMS_FORCE)
        } else {
            (HICKS_PEAK_MOMENT, HICKS_RMS_MOMENT)
        };
        pass &= r_max <= pk && r_rms <= rm;
        out.insert(c.to_string(), json!({ "rms": r_rms, "max": r_max }));
    }
    out.insert("hicks_2015_pass".into(), json!(pass));
    Value::Object(out)
}

/// Per contact: how often each constraint of the feasible step was active (fraction of the
/// frames in contact) and how far the free step would have violated it.
fn reaction_summary(r: &crate::rea::ReaResult) -> Value {
    use crate::rea::conic::ConstraintKind;
    let contacts: Vec<Value> = r
        .contacts
        .iter()
        .zip(&r.constraint_stats)
        .map(|(c, st)| {
            let mut m = serde_json::Map::new();
            m.insert("name".into(), json!(c.name));
            m.insert("frames_in_contact".into(), json!(st.frames));
            for (k, kind) in ConstraintKind::ALL.iter().enumerate() {
                let unit = match kind {
                    ConstraintKind::Unilateral | ConstraintKind::Friction => "N",
                    _ => "Nm",
                };
                m.insert(
                    kind.name().into(),
                    json!({
                        "active_fraction": st.active_frames[k] as f64 / st.frames.max(1) as f64,
                        "max_free_violation": st.max_free_violation[k],
                        "unit": unit,
                    }),
                );
            }
            Value::Object(m)
        })
        .collect();
    json!({
        "mode": r.reactions,
        "conic_frames": r.conic_frames,
        "conic_fallbacks": r.conic_fallbacks,
        "conic_failures": r.conic_failures,
        "max_prescribed_violation": r.max_prescribed_violation,
        "contacts": contacts,
    })
}

/// The fidelity verdict as `summary.json` holds it (the contract of [`crate::fidelity`]):
/// `{"verdict", "checks": [{"name", "value", "threshold", "unit", "status", "coordinate",
/// "coordinates", "warn_threshold", "fail_threshold", "detail"}], "changes": [{"name",
/// "unit", "rms", "max", "max_frame", "first", "last"}]}`, rotations in degrees and lengths
/// in millimetres (non-finite numbers are null).
pub fn fidelity_json(f: &crate::fidelity::Fidelity) -> Value {
    use crate::fidelity::Unit;
    let conv = |u: Unit| -> (f64, &'static str) {
        match u {
            Unit::Rad => (180.0 / std::f64::consts::PI, "deg"),
            Unit::M => (1e3, "mm"),
            Unit::NOrNm => (1.0, "N or Nm"),
            Unit::Ratio => (1.0, "ratio"),
            Unit::Simulations => (1.0, "simulations"),
            Unit::Flag => (1.0, "flag"),
        }
    };
    let checks: Vec<Value> = f
        .checks
        .iter()
        .map(|c| {
            let (k, unit) = conv(c.unit);
            json!({
                "name": c.name,
                "value": c.value * k,
                "threshold": c.threshold * k,
                "unit": unit,
                "status": c.status.name(),
                "coordinate": c.coordinate,
                "coordinates": c.coordinates,
                "warn_threshold": c.limits.warn * k,
                "fail_threshold": c.limits.fail * k,
                "detail": c.detail,
            })
        })
        .collect();
    let changes: Vec<Value> = f
        .changes
        .iter()
        .map(|c| {
            let (k, unit) = conv(c.unit);
            json!({
                "name": c.name,
                "unit": unit,
                "rms": c.rms * k,
                "max": c.max * k,
                "max_frame": c.max_frame,
                "first": c.first * k,
                "last": c.last * k,
            })
        })
        .collect();
    let consistency = f.consistency.as_ref().map(|c| {
        json!({
            "com_misfit_measured_mm": c.measured.map(|v| v.map(|v| v * 1e3)),
            "com_misfit_rea_mm": c.rea.map(|v| v.map(|v| v * 1e3)),
            "force_change_rms_n": c.force_change_rms,
            "force_change_max_n": c.force_change_max,
            "frames": c.frames,
        })
    });
    json!({
        "verdict": f.verdict.name(),
        "checks": checks,
        "changes": changes,
        "consistency": consistency,
    })
}

/// Frames of the window with no contact on where the body falls (flight) and their time
/// ranges, s; `supported_without_reaction` the same for the runs where the measured body is
/// held up without a reaction (a foot off the plates, [`crate::pipeline::no_contact`]).
fn flight_summary(res: &PipelineResult) -> Value {
    let t0 = res.rea.time.first().copied().unwrap_or(0.0);
    let t = |k: usize| res.rea.time.get(k - res.window[0]).copied().unwrap_or(t0);
    let runs = |r: &[[usize; 2]]| {
        json!({
            "frames": r.iter().map(|f| f[1] - f[0] + 1).sum::<usize>(),
            "intervals_s": r.iter().map(|f| [t(f[0]), t(f[1])]).collect::<Vec<_>>(),
        })
    };
    let mut flight = runs(&res.flight);
    flight["supported_without_reaction"] = runs(&res.supported_without_reaction);
    flight
}

/// The part of the summary that depends on the REA result alone (no pipeline, no files):
/// residual statistics, kinematic changes, marker errors (tracked markers, IK weight > 0,
/// and the untracked ones apart), offset, optimiser, reactions and the fidelity verdict.
/// [`summary`] adds the pipeline's keys; the Python `ReaResult.summary()` of `rea.solve`
/// returns this (plus its `window`), so both share one schema.
pub fn rea_summary(
    model: &Model,
    r: &crate::rea::ReaResult,
    fidelity: &crate::fidelity::Fidelity,
) -> serde_json::Map<String, Value> {
    let change: serde_json::Map<String, Value> = model
        .coordinates()
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let v = match c.kind {
                CoordinateKind::Rotational => json!({ "deg": r.rms_change[i].to_degrees() }),
                CoordinateKind::Translational => json!({ "mm": r.rms_change[i] * 1e3 }),
            };
            (c.name.clone(), v)
        })
        .collect();
    let nm = model.n_markers();
    // Tracked markers (IK weight > 0) and the others, separately (issue 13: the untracked
    // ones, e.g. weight 0 in the IK task set, are not what REA or IK fit).
    let tracked = &fidelity.tracked_markers;
    let marker_rms = |e: &[f64]| -> Value {
        if e.is_empty() || nm == 0 {
            return Value::Null;
        }
        let group = |want: bool| -> Value {
            let mask: Vec<bool> = (0..nm)
                .map(|m| tracked.get(m).copied().unwrap_or(true) == want)
                .collect();
            let n = mask.iter().filter(|t| **t).count();
            match crate::fidelity::tracked_marker_rms(e, &mask) {
                Some((mean, max)) => {
                    json!({ "mean_rms_mm": mean * 1e3, "max_mm": max * 1e3, "n_markers": n })
                }
                None if n == 0 => Value::Null,
                None => {
                    json!({ "mean_rms_mm": Value::Null, "max_mm": Value::Null, "n_markers": n })
                }
            }
        };
        let mut v = group(true);
        if let Value::Object(m) = &mut v {
            m.insert("untracked".into(), group(false));
        }
        v
    };
    let v = json!({
        "residuals_before": residual_stats(&r.residual_before),
        "residuals_after": residual_stats(&r.residual_after),
        "residual_frame": "world axes; moments about the pelvis (root segment) origin",
        "rms_kinematic_change": change,
        "root_origin_change_net_of_offset_mm": r.root_change_net_of_offset.map(|v| v * 1e3),
        "fidelity": fidelity_json(fidelity),
        "marker_error_ik": marker_rms(&r.marker_errors_before),
        "marker_error_rea": marker_rms(&r.marker_errors),
        "offset_m": r.offset,
        "plate_calibration": r.plate_calibration,
        "optimizer": r.optimizer,
        "max_equation_violation": r.max_violation,
        "rank_revealing_frames": r.rank_revealing_frames,
        "reactions": reaction_summary(r),
        "diverged_at_frame": r.diverged_at,
    });
    match v {
        Value::Object(m) => m,
        _ => serde_json::Map::new(),
    }
}

/// The summary (also printed by `rea run --json`): [`rea_summary`] plus the pipeline's keys.
pub fn summary(
    model: &Model,
    res: &PipelineResult,
    settings: &Value,
    inputs: &InputFiles,
) -> Value {
    let r = &res.rea;
    let nq = model.nq();
    let mut out = rea_summary(model, r, &res.fidelity);
    let pipeline = json!({
        "rea_version": env!("CARGO_PKG_VERSION"),
        "model": { "name": model.name(), "nq": nq, "mass_kg": model.total_mass() },
        "inputs": inputs.iter().map(|(role, path, hash)| json!({ "role": role, "path": path, "sha256": hash })).collect::<Vec<_>>(),
        "settings": settings,
        "window": { "frames": res.window, "start_s": r.time.first(), "end_s": r.time.last() },
        "plate_assignments": res.assignments,
        "flight": flight_summary(res),
        "coordinate_cutoff": { "hz": res.coordinate_cutoff.hz, "source": res.coordinate_cutoff.source, "residual_analysis_hz": res.coordinate_cutoff.residual_analysis.iter().map(|(n, c)| json!({ "coordinate": n, "hz": c })).collect::<Vec<_>>() },
        "warnings": res.warnings,
        "model_adjustment": res.model_adjustment.as_ref().map(|m| m.to_json(model)),
        "timings_s": { "ik": res.timings[0], "filter": res.timings[1], "rea": res.timings[2], "rea_detail": r.timings },
    });
    if let Value::Object(m) = pipeline {
        out.extend(m);
    }
    Value::Object(out)
}

/// The force, point and torque identifiers of a contact's columns in `grf.mot` (each
/// followed by `x`, `y`, `z`): those of the input's ExternalLoads for the force of that
/// name, else `<name>_ground_force_v`, `<name>_ground_force_p`, `<name>_ground_torque_`.
pub fn grf_identifiers(name: &str, loads: Option<&ExternalLoads>) -> [String; 3] {
    let input = loads.and_then(|l| l.forces.iter().find(|f| f.name == name));
    [
        input
            .and_then(|f| f.force_identifier.clone())
            .unwrap_or(format!("{name}_ground_force_v")),
        input
            .and_then(|f| f.point_identifier.clone())
            .unwrap_or(format!("{name}_ground_force_p")),
        input
            .and_then(|f| f.torque_identifier.clone())
            .unwrap_or(format!("{name}_ground_torque_")),
    ]
}

/// Writes everything into `dir` (created if needed). `loads` gives the ExternalLoads of the
/// input (its identifiers are reused for `grf.mot`); `None` makes identifiers from the
/// contact names.
pub fn save(
    dir: &Path,
    model: &Model,
    res: &PipelineResult,
    loads: Option<&ExternalLoads>,
    settings: &Value,
    inputs: &InputFiles,
) -> Result<()> {
    let std_dir = dir.join("standard");
    std::fs::create_dir_all(&std_dir).map_err(|e| Error::io(&std_dir, e))?;
    let summary = summary(model, res, settings, inputs);
    // summary.json's and report.html's text (a third of the formatting, the SVG plots) on a
    // second thread while the tables are formatted and written; every file is written
    // from this thread (see `crate::io::record_writes`).
    std::thread::scope(|scope| {
        let texts = scope.spawn(|| {
            let text = serde_json::to_string_pretty(&summary)
                .map_err(|e| Error::invalid("summary", "serializable", e));
            (text, super::report::report_html(model, res, &summary))
        });
        write_rea_motion(dir, model, &res.rea)?;
        write_standard(&std_dir, model, res)?;
        let (grf, xml) = reactions_as_grf(&res.rea.contacts, &res.rea.time, loads)?;
        grf.write(&dir.join("grf.mot"))?;
        xml.write(&dir.join("grf.xml"))?;
        let (text, html) = texts
            .join()
            .unwrap_or_else(|p| std::panic::resume_unwind(p));
        crate::io::write_atomic(&dir.join("summary.json"), text?.as_bytes())?;
        crate::io::write_atomic(&dir.join("report.html"), html.as_bytes())
    })
}

/// REA's coordinates, speeds and accelerations (`kinematics.mot`, `speeds.sto`,
/// `accelerations.sto`, degrees) and joint moments (`moments.sto`) into `dir`.
fn write_rea_motion(dir: &Path, model: &Model, r: &crate::rea::ReaResult) -> Result<()> {
    let qqq = [r.q.as_slice(), &r.qd, &r.qdd];
    coordinate_table(model, "Coordinates", &r.time, qqq, 0, true)?
        .write(&dir.join("kinematics.mot"))?;
    coordinate_table(model, "Speeds", &r.time, qqq, 1, true)?.write(&dir.join("speeds.sto"))?;
    coordinate_table(model, "Accelerations", &r.time, qqq, 2, true)?
        .write(&dir.join("accelerations.sto"))?;
    Table::new(
        "Inverse Dynamics",
        moment_labels(model),
        r.time.clone(),
        r.moments.clone(),
        false,
    )?
    .write(&dir.join("moments.sto"))
}

/// The standard pipeline over the window into `std_dir`: IK (`ik.mot`), standard
/// inverse-dynamics moments (`moments.sto`) and pelvis residuals (`residuals.sto`).
fn write_standard(std_dir: &Path, model: &Model, res: &PipelineResult) -> Result<()> {
    let r = &res.rea;
    let nq = model.nq();
    let [a, b] = res.window;
    let ik_t: Vec<f64> = r.time.clone();
    let ik_q = &res.ik.q[a * nq..(b + 1) * nq];
    coordinate_table(model, "Coordinates", &ik_t, [ik_q; 3], 0, true)?
        .write(&std_dir.join("ik.mot"))?;
    Table::new(
        "Inverse Dynamics",
        moment_labels(model),
        r.time.clone(),
        r.moments_before.clone(),
        false,
    )?
    .write(&std_dir.join("moments.sto"))?;
    let res_labels = ["FX", "FY", "FZ", "MX", "MY", "MZ"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    Table::new(
        "Residuals",
        res_labels,
        r.time.clone(),
        r.residual_before.iter().flatten().copied().collect(),
        false,
    )?
    .write(&std_dir.join("residuals.sto"))
}

/// Reactions as OpenSim reads them, in the input's layout: a GRF table on `time` (force,
/// point, torque columns per reaction named by [`grf_identifiers`]; zero force and moment
/// off contact) and the ExternalLoads applying each to its segment (`grf.mot`, `grf.xml`).
pub fn reactions_as_grf(
    contacts: &[GroundReaction<String>],
    time: &[f64],
    loads: Option<&ExternalLoads>,
) -> Result<(Table, ExternalLoads)> {
    let mut forces = Vec::new();
    let mut labels = Vec::new();
    for ct in contacts {
        let [fid, pid, tid] = grf_identifiers(&ct.name, loads);
        for id in [&fid, &pid, &tid] {
            for ax in ["x", "y", "z"] {
                labels.push(format!("{id}{ax}"));
            }
        }
        forces.push(ExternalForce {
            name: ct.name.clone(),
            applies_force: true,
            applied_to_body: ct.segment.clone(),
            force_expressed_in_body: "ground".into(),
            point_expressed_in_body: "ground".into(),
            force_identifier: Some(fid),
            point_identifier: Some(pid),
            torque_identifier: Some(tid),
            data_source_name: Some("grf.mot".into()),
        });
    }
    let nf = time.len();
    let mut data = Vec::with_capacity(nf * labels.len());
    for k in 0..nf {
        for ct in contacts {
            let (f, p, m) = if ct.on[k] {
                (ct.force[k], ct.point[k], ct.moment[k])
            } else {
                ([0.0; 3], ct.point[k], [0.0; 3])
            };
            data.extend_from_slice(&f);
            data.extend_from_slice(&p);
            data.extend_from_slice(&m);
        }
    }
    let table = Table::new("GRF (REA adjusted)", labels, time.to_vec(), data, false)?;
    let xml = ExternalLoads {
        name: "externalloads".into(),
        forces,
        datafile: Some("grf.mot".into()),
        external_loads_model_kinematics_file: None,
        lowpass_cutoff_frequency_for_load_kinematics: None,
    };
    Ok((table, xml))
}

/// SHA-256 of a file's bytes, hex.
pub fn file_hash(path: &Path) -> Result<String> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    Ok(crate::io::sha256_hex(&bytes))
}
