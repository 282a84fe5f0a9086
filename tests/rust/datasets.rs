//! One suite over every lab dataset of `../shared/data` (issue 13): rea's IK, inverse
//! dynamics and REA against OpenSim 4.6's own outputs, each dataset described by nothing but
//! its OpenSim set-up files. A folder is discovered, not listed:
//! - its IK set-up (an `InverseKinematicsTool` file) names the model, the markers, the task
//!   set, the time range, the accuracy and OpenSim's IK result;
//! - an ID set-up (`InverseDynamicsTool`) on that IK result names the external loads, the
//!   coordinate filter and OpenSim's inverse dynamics (in its `results_directory`, or in
//!   `opensim-outputs/` under the same folder name, as the datasets' READMEs put them);
//! - an RRA set-up (`RRATool`), if any, gives the window REA is judged on when the reactions
//!   hold no whole gait cycle.
//!
//! A folder without an IK set-up (the C3D samples) is skipped with its reason on stderr, as
//! is the whole suite without `../shared/data`. A new dataset with OpenSim set-ups is tested
//! by dropping it there. The checks and their tolerances are the same for every dataset;
//! their reasons are written beside them. Dataset-specific tests stay in subject01.rs
//! (Gait2354) and flight.rs (the running trial).

#![allow(clippy::unwrap_used)] // tests: a failed unwrap is a failed test

use std::path::{Path, PathBuf};

use nalgebra::DMatrix;
use rea_core::builtin::{DEFAULT_HEIGHT, DEFAULT_MASS, full_body};
use rea_core::data::Data;
use rea_core::io::external_loads::ExternalLoads;
use rea_core::io::osim::read_osim;
use rea_core::io::storage::Table;
use rea_core::kinematics::{forward_kinematics, marker_positions};
use rea_core::model::{CoordinateKind, Model};
use rea_core::pipeline::load::{
    ik_coordinate_tasks, ik_task_weights, read_coordinates, read_lab_trial, with_coordinates,
};
use rea_core::pipeline::{LabTrial, PipelineResult, PipelineSettings, Window, run};
use rea_core::rea::OptimizeMode;
use rea_core::rea::solve::no_observer;
use rea_core::spatial::Vec3;
use rea_core::synth::{SynthSettings, synthesize};

/// What a dataset's OpenSim set-ups say.
struct Dataset {
    name: String,
    dir: PathBuf,
    model: PathBuf,
    markers: PathBuf,
    ik_setup: PathBuf,
    /// OpenSim's IK result (`output_motion_file`).
    ik_output: PathBuf,
    /// OpenSim's IK marker errors (`<trial>_ik_marker_errors.sto`), if written.
    ik_marker_errors: Option<PathBuf>,
    /// IPOPT's tolerance in OpenSim's IK (`accuracy`; OpenSim's default 1e-5).
    ik_accuracy: f64,
    id: Option<IdSetup>,
    /// RRA's window, s.
    rra_window: Option<(f64, f64)>,
}

struct IdSetup {
    external_loads: PathBuf,
    /// `lowpass_cutoff_frequency_for_coordinates`, Hz.
    cutoff_hz: f64,
    time_range: (f64, f64),
    /// OpenSim's generalized forces.
    output: PathBuf,
}

/// The text of the first element named `tag` under the root's tool element.
fn text(doc: &roxmltree::Document, tag: &str) -> Option<String> {
    doc.descendants()
        .find(|n| n.has_tag_name(tag))
        .and_then(|n| n.text())
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
}

fn pair(s: &str) -> Option<(f64, f64)> {
    let v: Vec<f64> = s
        .split_whitespace()
        .filter_map(|x| x.parse().ok())
        .collect();
    (v.len() == 2).then(|| (v[0], v[1]))
}

/// The OpenSim tool a set-up file holds (`InverseKinematicsTool`, ...) and its document.
fn tool_of(path: &Path, source: &str) -> Option<String> {
    let doc = roxmltree::Document::parse(source).ok()?;
    let tool = doc.root_element().first_element_child()?;
    let _ = path;
    Some(tool.tag_name().name().to_string())
}

/// A file named in a set-up, resolved as OpenSim resolves it (against the set-up's folder);
/// OpenSim's outputs of a results directory are also looked for in `opensim-outputs/`.
fn output_file(dir: &Path, results_dir: Option<&str>, file: &str) -> Option<PathBuf> {
    let mut candidates = vec![dir.join(file)];
    if let Some(r) = results_dir {
        candidates.push(dir.join(r).join(file));
        if let Some(base) = Path::new(r).file_name() {
            candidates.push(dir.join("opensim-outputs").join(base).join(file));
        }
    }
    candidates.into_iter().find(|p| p.is_file())
}

fn discover(dir: &Path) -> Result<Dataset, String> {
    let mut xml: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| e.to_string())?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "xml"))
        .collect();
    xml.sort();
    let sources: Vec<(PathBuf, String)> = xml
        .into_iter()
        .filter_map(|p| std::fs::read_to_string(&p).ok().map(|s| (p, s)))
        .collect();
    let of_tool = |tool: &str| -> Vec<&(PathBuf, String)> {
        sources
            .iter()
            .filter(|(p, s)| tool_of(p, s).as_deref() == Some(tool))
            .collect()
    };
    let (ik_setup, ik_src) = of_tool("InverseKinematicsTool")
        .into_iter()
        .next()
        .ok_or("no OpenSim IK set-up (InverseKinematicsTool) in the folder")?;
    let ik = roxmltree::Document::parse(ik_src).map_err(|e| e.to_string())?;
    let need = |doc: &roxmltree::Document, tag: &str, file: &Path| {
        text(doc, tag).ok_or(format!("{}: no <{tag}>", file.display()))
    };
    let model = dir.join(need(&ik, "model_file", ik_setup)?);
    let markers = dir.join(need(&ik, "marker_file", ik_setup)?);
    let ik_file = need(&ik, "output_motion_file", ik_setup)?;
    let ik_results = text(&ik, "results_directory");
    let ik_output = output_file(dir, ik_results.as_deref(), &ik_file)
        .ok_or(format!("OpenSim's IK result {ik_file} not found"))?;
    let stem = Path::new(&ik_file)
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("");
    // OpenSim names the marker errors after the IK set-up's tool name.
    let tool_name = ik
        .root_element()
        .first_element_child()
        .and_then(|n| n.attribute("name"))
        .unwrap_or("");
    let ik_marker_errors = [
        format!("{tool_name}_ik_marker_errors.sto"),
        format!("{stem}_marker_errors.sto"),
    ]
    .iter()
    .find_map(|f| output_file(dir, ik_results.as_deref(), f));
    let ik_accuracy = text(&ik, "accuracy")
        .and_then(|s| s.parse().ok())
        .unwrap_or(1e-5);
    let same_file = |a: &str, b: &Path| dir.join(a) == b;
    let id = of_tool("InverseDynamicsTool")
        .into_iter()
        .find_map(|(p, s)| {
            let doc = roxmltree::Document::parse(s).ok()?;
            let on_ik = same_file(&text(&doc, "coordinates_file")?, &ik_output);
            let same_model = same_file(&text(&doc, "model_file")?, &model);
            let cutoff_hz: f64 = text(&doc, "lowpass_cutoff_frequency_for_coordinates")?
                .parse()
                .ok()?;
            if !(on_ik && same_model && cutoff_hz > 0.0) {
                return None;
            }
            let output = output_file(
                dir,
                text(&doc, "results_directory").as_deref(),
                &text(&doc, "output_gen_force_file")?,
            )?;
            let _ = p;
            Some(IdSetup {
                external_loads: dir.join(text(&doc, "external_loads_file")?),
                cutoff_hz,
                time_range: pair(&text(&doc, "time_range")?)?,
                output,
            })
        });
    let rra_window = of_tool("RRATool").into_iter().find_map(|(_, s)| {
        let doc = roxmltree::Document::parse(s).ok()?;
        Some((
            text(&doc, "initial_time")?.parse().ok()?,
            text(&doc, "final_time")?.parse().ok()?,
        ))
    });
    Ok(Dataset {
        name: dir
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default(),
        dir: dir.to_path_buf(),
        model,
        markers,
        ik_setup: ik_setup.clone(),
        ik_output,
        ik_marker_errors,
        ik_accuracy,
        id,
        rra_window,
    })
}

/// Every dataset of `../shared/data` with an OpenSim IK set-up; the others, and a missing
/// data folder, are reported on stderr as skipped.
fn datasets() -> Vec<Dataset> {
    let root = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/data"));
    let Ok(entries) = std::fs::read_dir(&root) else {
        eprintln!(
            "SKIPPED: shared data folder {} not found; clone shared/ beside the repository",
            root.display()
        );
        return Vec::new();
    };
    let mut dirs: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_dir())
        .collect();
    dirs.sort();
    let mut out = Vec::new();
    for d in dirs {
        match discover(&d) {
            Ok(ds) => out.push(ds),
            Err(why) => eprintln!("SKIPPED dataset {}: {why}", d.display()),
        }
    }
    eprintln!(
        "datasets: {:?}",
        out.iter().map(|d| d.name.as_str()).collect::<Vec<_>>()
    );
    out
}

fn model_of(d: &Dataset) -> Model {
    read_osim(&d.model).expect("osim").model
}

fn lab_trial(model: &Model, d: &Dataset, loads: &Path) -> LabTrial {
    // The datafile is relative to the external loads file, as OpenSim resolves it.
    let folder = loads.parent().unwrap_or(&d.dir).to_path_buf();
    let loads = ExternalLoads::read(loads).expect("external loads");
    let grf = loads
        .datafile
        .as_ref()
        .map(|f| folder.join(f))
        .expect("external loads name their datafile");
    read_lab_trial(model, &d.markers, &grf, &loads).expect("trial")
}

fn settings(window: (f64, f64)) -> PipelineSettings {
    let mut s = PipelineSettings {
        window: Window::Range {
            start: window.0,
            end: window.1,
        },
        ..Default::default()
    };
    s.rea.optimize = OptimizeMode::Pelvis;
    s.rea.estimate_offset = false;
    s
}

fn rms(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0), |(s, n), x| (s + x * x, n + 1));
    (s / n as f64).sqrt()
}

/// The marker frame nearest `t` (TRC stamps may be rounded; rea keeps the nominal grid).
fn frame_near(time: &[f64], t: f64) -> usize {
    let k = time.partition_point(|x| *x < t).min(time.len() - 1);
    let k = if k > 0 && (time[k - 1] - t).abs() < (time[k] - t).abs() {
        k - 1
    } else {
        k
    };
    assert!((time[k] - t).abs() < 1e-3, "no marker frame at {t}");
    k
}

/// OpenSim's IK objective (Simbody's Assembler): the markers' goal 1/2 sum w r² / sum w over
/// the tracked markers present plus sum w_c (q_c − v_c)² over the coordinate tasks, with its
/// gradient and Gauss-Newton Hessian in rea's coordinates (central differences of the marker
/// positions, h = 1e-6 rad or m).
struct Goal {
    value: f64,
    gradient: Vec<f64>,
    hessian: DMatrix<f64>,
}

fn opensim_goal(
    model: &Model,
    data: &mut Data,
    q: &[f64],
    meas: &[[f64; 3]],
    w: &[f64],
    tasks: &[(usize, f64, f64)],
) -> Goal {
    let (nq, nm) = (model.nq(), model.n_markers());
    let used: Vec<usize> = (0..nm)
        .filter(|&m| w[m] > 0.0 && meas[m].iter().all(|v| v.is_finite()))
        .collect();
    let wtot: f64 = used.iter().map(|&m| w[m]).sum();
    let mut pts = vec![Vec3::zeros(); nm];
    let mut at = |q: &[f64], pts: &mut [Vec3]| {
        forward_kinematics(model, data, q);
        marker_positions(model, data, pts);
    };
    at(q, &mut pts);
    let r: Vec<Vec3> = used
        .iter()
        .map(|&m| pts[m] - Vec3::new(meas[m][0], meas[m][1], meas[m][2]))
        .collect();
    let mut value = 0.5
        * used
            .iter()
            .zip(&r)
            .map(|(&m, e)| w[m] * e.norm_squared())
            .sum::<f64>()
        / wtot;
    let h = 1e-6;
    let mut jac = vec![vec![Vec3::zeros(); used.len()]; nq];
    let (mut plus, mut minus) = (vec![Vec3::zeros(); nm], vec![Vec3::zeros(); nm]);
    let mut qq = q.to_vec();
    for (i, col) in jac.iter_mut().enumerate() {
        qq[i] = q[i] + h;
        at(&qq, &mut plus);
        qq[i] = q[i] - h;
        at(&qq, &mut minus);
        qq[i] = q[i];
        for (k, &m) in used.iter().enumerate() {
            col[k] = (plus[m] - minus[m]) / (2.0 * h);
        }
    }
    let mut gradient = vec![0.0; nq];
    let mut hessian = DMatrix::zeros(nq, nq);
    for a in 0..nq {
        for (k, &m) in used.iter().enumerate() {
            gradient[a] += w[m] * jac[a][k].dot(&r[k]) / wtot;
            for b in 0..nq {
                hessian[(a, b)] += w[m] * jac[a][k].dot(&jac[b][k]) / wtot;
            }
        }
    }
    for &(i, wc, v) in tasks {
        value += wc * (q[i] - v).powi(2);
        gradient[i] += 2.0 * wc * (q[i] - v);
        hessian[(i, i)] += 2.0 * wc;
    }
    Goal {
        value,
        gradient,
        hessian,
    }
}

/// One Gauss-Newton step of OpenSim's goal from OpenSim's answer `q_os` on the coordinates
/// that are free at rea's answer `q_rea` (not locked, not on a bound), the coordinates on
/// a bound moved onto it: the free part solves H_ff d_f = -(g_f + H_fb d_b).
fn newton_step(
    model: &Model,
    os: &Goal,
    q_os: &[f64],
    q_rea: &[f64],
    on_bound: &dyn Fn(usize, f64) -> bool,
) -> Vec<f64> {
    let nq = model.nq();
    let free: Vec<usize> = (0..nq)
        .filter(|&j| !model.coordinates()[j].locked && !on_bound(j, q_rea[j]))
        .collect();
    let mut step = vec![0.0; nq];
    for j in (0..nq).filter(|&j| on_bound(j, q_rea[j])) {
        step[j] = q_rea[j] - q_os[j];
    }
    let h = DMatrix::from_fn(free.len(), free.len(), |a, b| {
        os.hessian[(free[a], free[b])]
    });
    let rhs = nalgebra::DVector::from_fn(free.len(), |a, _| {
        -os.gradient[free[a]]
            - (0..nq)
                .map(|j| os.hessian[(free[a], j)] * step[j])
                .sum::<f64>()
    });
    let d = h.lu().solve(&rhs).expect("IK Hessian invertible");
    for (a, &j) in free.iter().enumerate() {
        step[j] = d[a];
    }
    step
}

#[test]
fn ik_matches_opensim_ik_on_every_dataset() {
    // rea's IK with the set-up's task set (marker weights and coordinate tasks) against
    // OpenSim 4.6's IK of the same set-up, over the whole IK result. Issue target: 0.5 deg /
    // 0.5 mm RMS per coordinate.
    //
    // What OpenSim does (opensim-core AssemblySolver::setupGoals, Simbody Assembler): clamped
    // coordinates become bounds of the search, locked ones are removed, couplers are hard
    // constraints, each frame starts from the previous frame's solution; with constraints
    // Simbody picks IPOPT, which stops at the set-up's `accuracy` and never sits on a bound.
    // rea solves the same bound-constrained least squares to convergence. So a coordinate
    // beyond the target is accepted only where OpenSim's answer is provably its accuracy's
    // and not another optimum, frame by frame:
    // - a free coordinate: one Gauss-Newton step of OpenSim's goal from OpenSim's answer
    //   (coordinates on a bound in rea moved onto it) must bring it within the target of
    //   rea's (BMClab: ankle_angle_r 0.61 -> 0.014 deg RMS);
    // - a coordinate on its bound in rea (BMClab pro_sup at 90 deg, OpenSim 83.6-87.4): at
    //   OpenSim's pose the goal's gradient along it passes IPOPT's complementarity test,
    //   |g| (bound - OpenSim) <= accuracy (1 + distance);
    // and in both cases rea's goal is at most OpenSim's on every frame.
    // Measured: subject01 <= 0.06 deg and 0.04 mm RMS directly; BMClab as above.
    let mut failures = Vec::new();
    for d in datasets() {
        let model = model_of(&d);
        let loads =
            d.id.as_ref()
                .map(|i| i.external_loads.clone())
                .expect("an ID set-up naming the external loads");
        let lab = lab_trial(&model, &d, &loads);
        let theirs = read_coordinates(&model, &d.ik_output).expect("OpenSim IK");
        let window = d
            .rra_window
            .unwrap_or((theirs.time[0], *theirs.time.last().unwrap()));
        let mut s = settings(window);
        s.rea.optimize = OptimizeMode::None;
        s.ik.coordinate_tasks = ik_coordinate_tasks(&model, &d.ik_setup).expect("tasks");
        let w = ik_task_weights(&model, &d.ik_setup).expect("weights");
        let res = run(&model, &lab, Some(&w), &s, &mut no_observer()).expect("pipeline");
        let nq = model.nq();
        let frames: Vec<usize> = theirs
            .time
            .iter()
            .map(|t| frame_near(&lab.time, *t))
            .collect();
        let columns: Vec<Option<usize>> = model
            .markers()
            .iter()
            .map(|m| lab.marker_names.iter().position(|n| *n == m.name))
            .collect();
        let measured = |f: usize| -> Vec<[f64; 3]> {
            let n = lab.marker_names.len();
            columns
                .iter()
                .map(|c| match c {
                    Some(j) => {
                        let v = &lab.markers[(f * n + j) * 3..(f * n + j) * 3 + 3];
                        [v[0], v[1], v[2]]
                    }
                    None => [f64::NAN; 3],
                })
                .collect()
        };
        // The coordinate tasks as OpenSim's goal has them: (index, weight, target).
        let tasks: Vec<(usize, f64, f64)> =
            s.ik.coordinate_tasks
                .iter()
                .map(|t| {
                    let i = model
                        .coordinate_id(&t.coordinate)
                        .expect("task coordinate")
                        .0;
                    (
                        i,
                        t.weight,
                        t.value.unwrap_or(model.coordinates()[i].default),
                    )
                })
                .collect();
        let mut data = Data::new(&model);
        let on_bound = |i: usize, v: f64| {
            let c = &model.coordinates()[i];
            c.clamped && (v - c.range[0]).abs().min((v - c.range[1]).abs()) < 1e-9
        };
        for (i, c) in model.coordinates().iter().enumerate() {
            let diffs: Vec<f64> = frames
                .iter()
                .enumerate()
                .map(|(k, f)| res.ik.q[f * nq + i] - theirs.q[k * nq + i])
                .collect();
            let diff = rms(diffs.iter().copied());
            let (v, unit, tol) = match c.kind {
                CoordinateKind::Rotational => (diff.to_degrees(), "deg", 0.5),
                // 0.5 mm: markers are fitted to tens of mm, so sub-mm agreement means the
                // same optimum.
                CoordinateKind::Translational => (diff * 1e3, "mm", 0.5),
            };
            if v < tol {
                eprintln!("{}: {:20} rea - OpenSim RMS {v:.4} {unit}", d.name, c.name);
                continue;
            }
            let (mut residual, mut compl, mut fit_worse, mut n) = (0.0f64, 0.0f64, 0.0f64, 0);
            for (k, &f) in frames.iter().enumerate() {
                let meas = measured(f);
                let q_rea = &res.ik.q[f * nq..(f + 1) * nq];
                let q_os = &theirs.q[k * nq..(k + 1) * nq];
                let os = opensim_goal(&model, &mut data, q_os, &meas, &w, &tasks);
                let ours = opensim_goal(&model, &mut data, q_rea, &meas, &w, &tasks);
                fit_worse = fit_worse.max(ours.value - os.value);
                if on_bound(i, q_rea[i]) {
                    let dist = (q_rea[i] - q_os[i]).abs();
                    compl = compl.max(os.gradient[i].abs() * dist / (d.ik_accuracy * (1.0 + dist)));
                    continue;
                }
                let step = newton_step(&model, &os, q_os, q_rea, &on_bound);
                residual += (diffs[k] - step[i]).powi(2);
                n += 1;
            }
            let after = if n > 0 {
                (residual / n as f64).sqrt()
            } else {
                0.0
            };
            let after = match c.kind {
                CoordinateKind::Rotational => after.to_degrees(),
                CoordinateKind::Translational => after * 1e3,
            };
            eprintln!(
                "{}: {:20} rea - OpenSim RMS {v:.4} {unit}; {after:.4} {unit} after one Gauss-Newton step from OpenSim's answer ({n} frames), complementarity {compl:.2} of the accuracy on the bound; rea's goal - OpenSim's <= {fit_worse:.1e}",
                d.name, c.name
            );
            if !(after < tol && compl <= 1.0 && fit_worse <= 1e-12) {
                failures.push(format!(
                    "{}: {}: {v:.3} {unit}, {after:.3} after a step, complementarity {compl:.2}",
                    d.name, c.name
                ));
            }
        }
        // Marker error: rea's optimum fits at least as well as OpenSim's stopped search
        // (mean over frames of OpenSim's per-frame unweighted RMS; measured subject01 rea
        // 0.03 mm below OpenSim).
        if let Some(path) = &d.ik_marker_errors {
            let errors = Table::read(path).expect("marker errors");
            let rms_os = errors.column("marker_error_RMS").expect("column");
            let mean_os = rms_os.iter().sum::<f64>() / rms_os.len() as f64;
            let mean_rea = frames.iter().map(|&f| res.ik.rms[f]).sum::<f64>() / frames.len() as f64;
            eprintln!(
                "{}: marker RMS error (mean per frame): rea {:.3} mm, OpenSim {:.3} mm",
                d.name,
                mean_rea * 1e3,
                mean_os * 1e3
            );
            if mean_rea > mean_os + 0.5e-3 {
                failures.push(format!(
                    "{}: marker RMS {mean_rea} vs OpenSim's {mean_os}",
                    d.name
                ));
            }
        }
    }
    // The built-in model: its own synthetic truth is the oracle (noise-free markers of a
    // known motion, 0.5 s): IK returns the truth to far below the target (measured at most
    // 2e-12 deg or mm RMS).
    let model = full_body(DEFAULT_HEIGHT, DEFAULT_MASS).expect("built-in model");
    let trial = synthesize(
        &model,
        &SynthSettings {
            noise_sd: 0.0,
            seed: 1,
            duration: 0.5,
            ..Default::default()
        },
    )
    .expect("synthetic trial");
    let mut s = settings((0.0, 0.5));
    s.rea.optimize = OptimizeMode::None;
    s.window = Window::All;
    let res = run(&model, &trial.lab_trial(), None, &s, &mut no_observer()).expect("pipeline");
    let nq = model.nq();
    let n = trial.time.len();
    for (i, c) in model.coordinates().iter().enumerate() {
        let d = rms((0..n).map(|k| res.ik.q[k * nq + i] - trial.q[k * nq + i]));
        let (v, tol) = match c.kind {
            CoordinateKind::Rotational => (d.to_degrees(), 0.5),
            CoordinateKind::Translational => (d * 1e3, 0.5),
        };
        eprintln!("built-in: {:20} rea IK - truth RMS {v:.2e}", c.name);
        if !(v < tol * 1e-3) {
            failures.push(format!("built-in: {}: {v:e} from the truth", c.name));
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

/// OpenSim's ID column `name` at `t` (linear interpolation).
fn opensim_at(id: &Table, name: &str, t: f64) -> f64 {
    let c = id
        .column(name)
        .unwrap_or_else(|e| panic!("OpenSim ID has no column {name}: {e}"));
    let k = id
        .time
        .partition_point(|x| *x <= t)
        .clamp(1, id.time.len() - 1);
    let w = (t - id.time[k - 1]) / (id.time[k] - id.time[k - 1]);
    c[k - 1] + w * (c[k] - c[k - 1])
}

/// OpenSim's generalized force of coordinate `i` at `t` in rea's coordinates: OpenSim keeps
/// a coupled coordinate (`knee_angle_r_beta`) as a mobility of its own with its own
/// generalized force; rea eliminates it, so its force enters the independent coordinate's
/// by the chain rule, tau + d beta/d q * tau_beta (the coupler's derivative at rea's `q`).
fn opensim_reduced(model: &Model, id: &Table, i: usize, q: f64, t: f64) -> f64 {
    // OpenSim names a generalized force `_moment` for a Rotational coordinate and `_force`
    // otherwise (Translational, and Coupled: `knee_angle_r_beta_force`).
    let name = |n: &str, kind: Option<CoordinateKind>| match kind {
        Some(CoordinateKind::Rotational) => format!("{n}_moment"),
        _ => format!("{n}_force"),
    };
    let c = &model.coordinates()[i];
    let mut tau = opensim_at(id, &name(&c.name, Some(c.kind)), t);
    for cc in model.coupled().iter().filter(|cc| cc.independent.0 == i) {
        let (_, d, _) = cc.function.eval(q);
        tau += d * opensim_at(id, &name(&cc.name, cc.kind), t);
    }
    tau
}

#[test]
fn standard_id_on_opensim_ik_matches_opensim_id_on_every_dataset() {
    // rea's standard inverse dynamics on OpenSim's IK (what `rea run --kinematics` does),
    // processed as OpenSim's InverseDynamicsTool processes it, against OpenSim's ID of the
    // set-up, column by column over the ID time range less 0.1 s at each end; then REA on
    // the same kinematics leaves no residual. The rigid-body dynamics alone agree with
    // OpenSim to ~1e-12 on identical q, q̇, q̈ (tests/python/test_osim_opensim.py); what
    // remains is the processing of the kinematics, so the tolerance is relative to each
    // column's RMS.
    let mut failures = Vec::new();
    for d in datasets() {
        let Some(id_setup) = &d.id else {
            eprintln!(
                "SKIPPED dataset {}: no ID set-up on its IK result with a coordinate filter",
                d.name
            );
            continue;
        };
        let model = model_of(&d);
        let lab = lab_trial(&model, &d, &id_setup.external_loads);
        let ik = read_coordinates(&model, &d.ik_output).expect("OpenSim IK");
        assert!(ik.missing.is_empty(), "IK lacks {:?}", ik.missing);
        let ik_span = ik.time.last().unwrap() - ik.time[0];
        let lab = with_coordinates(lab, &ik);
        let id = Table::read(&id_setup.output).expect("OpenSim ID");
        // Signal::LowpassIIR: a 3rd-order Butterworth forward and backward (order 6), after
        // padding the coordinates by half their length; reactions unfiltered, no threshold.
        let (t0, t1) = id_setup.time_range;
        let t0 = t0.max(ik.time[0]);
        let t1 = t1.min(*ik.time.last().unwrap());
        let mut s = settings((t0 + 0.1, t1 - 0.1));
        s.filter.coordinate_cutoff_hz = id_setup.cutoff_hz;
        s.filter.coordinate_cutoff = rea_core::signal::CutoffRule::Fixed;
        s.filter.order = 6;
        s.pad_seconds = 0.5 * ik_span;
        s.filter.reaction_cutoff_hz = 1e9;
        s.contact_threshold = 0.0;
        let res = run(&model, &lab, None, &s, &mut no_observer()).expect("pipeline");
        let nq = model.nq();
        let r = &res.rea;
        for (i, c) in model.coordinates().iter().enumerate() {
            let os: Vec<f64> = r
                .time
                .iter()
                .enumerate()
                .map(|(k, t)| opensim_reduced(&model, &id, i, r.q[k * nq + i], *t))
                .collect();
            let scale = rms(os.iter().copied());
            let diff = rms((0..r.time.len()).map(|k| r.moments_before[k * nq + i] - os[k]));
            eprintln!(
                "{}: {:22} OpenSim RMS {scale:8.3}   rea - OpenSim RMS {diff:7.3} ({:5.1} %)",
                d.name,
                c.name,
                100.0 * diff / scale.max(1e-12)
            );
            let ok = if scale < 1.0 {
                // Small columns (mtp, pro_sup, wrist: 0.06-0.7 N m RMS): an absolute bound.
                // Measured <= 0.001 N m.
                diff < 0.05
            } else {
                // Measured subject01 1.5-8 %, BMClab 0.2-5.9 % (pelvis forces largest: they
                // carry the whole-body acceleration). What remains is OpenSim resampling the
                // coordinates to its smallest time step and fitting GCV splines, where rea
                // interpolates on its uniform grid (and on BMClab OpenSim 4.6's walker-knee
                // velocity-term error, < 1 % of the pelvis columns). A processing error
                // (splines through rounded time stamps: 20-70 %, a wrong filter) fails this.
                diff < 0.12 * scale
            };
            if !ok {
                failures.push(format!("{}: {}: {diff:.3} of {scale:.3}", d.name, c.name));
            }
        }
        let after = r
            .residual_after
            .iter()
            .flatten()
            .fold(0.0f64, |m, v| m.max(v.abs()));
        eprintln!("{}: largest residual after REA {after:e}", d.name);
        if !(after < 1e-6) {
            failures.push(format!("{}: residual after REA {after:e}", d.name));
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

/// The largest RMS and max change of REA's free angles from `truth` (n_frames x nq over the
/// whole trial) in the window, deg, with the coordinates' names; without a truth, from rea's
/// IK (the measurement). With a truth, each angle's RMS and max are counted beyond those of
/// the filtered IK (what REA tracks): marker noise the IK itself keeps is not REA's change.
fn worst_angles(
    model: &Model,
    res: &PipelineResult,
    truth: Option<&[f64]>,
) -> ((f64, String), (f64, String)) {
    let nq = model.nq();
    let a = res.window[0];
    let r = &res.rea;
    let (mut wr, mut wm) = ((0.0, String::new()), (0.0, String::new()));
    for (i, c) in model.coordinates().iter().enumerate() {
        if c.locked || c.kind != CoordinateKind::Rotational {
            continue;
        }
        let reference = truth.unwrap_or(&res.ik.q);
        let change = |q: &[f64], k0: usize| -> (f64, f64) {
            let d: Vec<f64> = (0..r.time.len())
                .map(|k| (q[(k0 + k) * nq + i] - reference[(a + k) * nq + i]).to_degrees())
                .collect();
            (
                rms(d.iter().copied()),
                d.iter().fold(0.0f64, |m, v| m.max(v.abs())),
            )
        };
        let (mut rr, mut mm) = change(&r.q, 0);
        if truth.is_some() {
            let (fr, fm) = change(&res.q_filtered, a);
            rr = (rr - fr).max(0.0);
            mm = (mm - fm).max(0.0);
        }
        if rr > wr.0 {
            wr = (rr, c.name.clone());
        }
        if mm > wm.0 {
            wm = (mm, c.name.clone());
        }
    }
    (wr, wm)
}

/// Issue 12's thresholds on one trial (see the test below): the failures, named.
fn judge(
    name: &str,
    model: &Model,
    lab: &LabTrial,
    weights: Option<&[f64]>,
    mut s: PipelineSettings,
    fallback: Option<(f64, f64)>,
    truth: Option<&[f64]>,
) -> Vec<String> {
    let mut failures = Vec::new();
    s.window = Window::Cycle;
    let res = match run(model, lab, weights, &s, &mut no_observer()) {
        Ok(r) => r,
        Err(e) => {
            let (a, b) = fallback.expect("a gait cycle or an RRA window");
            eprintln!("{name}: no whole gait cycle ({e}); RRA's window {a}-{b} s instead");
            s.window = Window::Range { start: a, end: b };
            run(model, lab, weights, &s, &mut no_observer()).expect("pipeline")
        }
    };
    let r = &res.rea;
    let after = r
        .residual_after
        .iter()
        .flatten()
        .fold(0.0f64, |m, v| m.max(v.abs()));
    let ((rms_deg, rms_name), (max_deg, max_name)) = worst_angles(model, &res, truth);
    let net = r.root_change_net_of_offset.map(|v| v * 1e3);
    let misfit = res
        .fidelity
        .consistency
        .as_ref()
        .map(|c| c.measured.map(|v| v.map_or(f64::NAN, |v| v * 1e3)))
        .expect("reaction consistency");
    eprintln!(
        "{name}: window {:.3}-{:.3} s: residual {after:.1e}; worst angle RMS {rms_deg:.2} deg ({rms_name}), max {max_deg:.2} deg ({max_name}); pelvis net of the offset {net:.2?} mm; reactions' COM misfit {misfit:.2?} mm; verdict {:?}",
        r.time[0],
        r.time.last().unwrap(),
        res.fidelity.verdict
    );
    for c in res.fidelity.flagged() {
        eprintln!(
            "  {:?} {}: {:.4} ({:?}) {}",
            c.status,
            c.name,
            c.value,
            c.coordinate,
            c.detail.as_deref().unwrap_or("")
        );
    }
    if !(after < 1e-6) {
        failures.push(format!("{name}: residual {after:e}"));
    }
    if rms_deg > 1.0 || max_deg > 3.0 {
        failures.push(format!(
            "{name}: angles {rms_deg:.2} deg RMS ({rms_name}), {max_deg:.2} deg max ({max_name})"
        ));
    }
    for a in 0..3 {
        if net[a] > 3.0_f64.max(misfit[a]) {
            failures.push(format!(
                "{name}: pelvis origin {} {:.2} mm net of the offset (reactions' misfit {:.2} mm)",
                ["x", "y", "z"][a],
                net[a],
                misfit[a]
            ));
        }
    }
    failures
}

#[test]
fn rea_is_residual_free_and_faithful_on_every_dataset() {
    // Issue 12's thresholds with rea's defaults (`--optimize pelvis`, offset and plate
    // calibration estimated, the set-up's IK tasks) on a whole gait cycle of each dataset
    // (`--cycle`), or RRA's window where the reactions hold none (BMClab's second right
    // strike is off the plates), and on the built-in model's demo trial (the project's own
    // synthetic truth: the default body, 2.2 s at 120 Hz, 6 mm marker noise, seed 1):
    // residual-free; every free angle within 1 deg RMS and 3 deg max of rea's IK (the
    // measurement; on the demo, of the truth beyond the filtered IK's own error: with 6 mm
    // noise the IK of the arm rotations is itself 5 deg RMS from the truth); the pelvis origin net of the offset within 3 mm RMS on every axis, or,
    // where the measured reactions themselves put the whole-body centre of mass further than
    // that from the markers' (fidelity::consistency), within that distance: no residual-free
    // motion with these reactions can be closer, and the verdict says so.
    // Measured: subject01 --cycle 0.633-1.867 s 0.59 deg RMS (pelvis_rotation), 1.88 deg max,
    // pelvis 3.00 / 1.20 / 2.20 mm against misfits of 2.55 / 1.32 / 1.21 mm; BMClab 0.05-0.75 s 0.81 / 2.21 deg, pelvis 2.87 / 7.03 /
    // 1.36 mm against a vertical misfit of 8.35 mm.
    let mut failures = Vec::new();
    for d in datasets() {
        let Some(id_setup) = &d.id else {
            eprintln!("SKIPPED dataset {}: no external loads named", d.name);
            continue;
        };
        let model = model_of(&d);
        let lab = lab_trial(&model, &d, &id_setup.external_loads);
        let w = ik_task_weights(&model, &d.ik_setup).expect("weights");
        let mut s = PipelineSettings::default();
        s.ik.coordinate_tasks = ik_coordinate_tasks(&model, &d.ik_setup).expect("tasks");
        failures.extend(judge(
            &d.name,
            &model,
            &lab,
            Some(&w),
            s,
            d.rra_window,
            None,
        ));
    }
    let model = full_body(DEFAULT_HEIGHT, DEFAULT_MASS).expect("built-in model");
    let trial = synthesize(
        &model,
        &SynthSettings {
            noise_sd: 0.006,
            seed: 1,
            duration: 2.2,
            ..Default::default()
        },
    )
    .expect("synthetic trial");
    let lab = trial.lab_trial();
    let s = PipelineSettings::default();
    failures.extend(judge(
        "built-in demo",
        &model,
        &lab,
        None,
        s,
        None,
        Some(&trial.q),
    ));
    assert!(failures.is_empty(), "{failures:#?}");
}

#[test]
fn rea_recovers_a_synthetic_truth_on_every_dataset_model() {
    // Other labs' models with a known truth: each dataset's own model (Gait2354 subject01;
    // the Rajagopal 2015 scaled model with walker knees, patella couplers, locked and clamped
    // coordinates) walks the synthetic gait (crate::gait, coordinates by OpenSim name, the
    // others at their defaults), with the reactions its dynamics require, and the model's
    // own markers with 6 mm noise (seed 7), 2.2 s at 120 Hz. rea's defaults with the
    // set-up's IK marker weights must meet issue 12's thresholds against the truth.
    let mut failures = Vec::new();
    for d in datasets() {
        let model = model_of(&d);
        let trial = match synthesize(
            &model,
            &SynthSettings {
                noise_sd: 0.006,
                seed: 7,
                duration: 2.2,
                ..Default::default()
            },
        ) {
            Ok(t) => t,
            Err(e) => {
                failures.push(format!("{}: no synthetic walking: {e}", d.name));
                continue;
            }
        };
        let lab = trial.lab_trial();
        let w = ik_task_weights(&model, &d.ik_setup).expect("weights");
        failures.extend(judge(
            &format!("{} (synthetic truth)", d.name),
            &model,
            &lab,
            Some(&w),
            PipelineSettings::default(),
            None,
            Some(&trial.q),
        ));
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

#[test]
fn a_lateral_offset_is_recovered_on_every_dataset_model() {
    // The built-in model and each dataset's own model walk the synthetic truth with their
    // markers 25 mm to the right of the plates' frame, no noise, whole 2.2 s trial, rea's
    // defaults: the offset comes back and the plate calibration and the pelvis stay where
    // they belong. Before REA tracked the measured motion in the plates' frame (the offset
    // moving the PD reference and initial state of the root translations), Gait2354:
    // offset -18.4 mm, torsion at its 5 cm bound, pelvis_rotation 1.86 deg RMS from the
    // truth; Rajagopal: -22.1 mm, 5 cm, 1.82 deg; built-in: -24.6 mm, torsion -24 mm.
    // Measured now: -25.0 mm, torsion < 0.2 mm, pelvis_rotation 0.03 deg. (The built-in
    // model runs without ../shared.)
    let mut failures = Vec::new();
    let builtin = full_body(DEFAULT_HEIGHT, DEFAULT_MASS).expect("built-in model");
    let models = std::iter::once(("built-in".to_string(), builtin)).chain(
        datasets()
            .into_iter()
            .map(|d| (d.name.clone(), model_of(&d))),
    );
    for (name, model) in models {
        let nq = model.nq();
        let trial = synthesize(
            &model,
            &SynthSettings {
                noise_sd: 0.0,
                seed: 11,
                duration: 2.2,
                offset: [0.0, 0.0, 0.025],
                ..Default::default()
            },
        )
        .expect("synthetic trial");
        let s = PipelineSettings {
            window: Window::All,
            ..Default::default()
        };
        let res = run(&model, &trial.lab_trial(), None, &s, &mut no_observer()).expect("run");
        let (r, a) = (&res.rea, res.window[0]);
        let rotation = model
            .coordinate_id("pelvis_rotation")
            .expect("pelvis_rotation")
            .0;
        let err = (r
            .time
            .iter()
            .enumerate()
            .map(|(k, _)| (r.q[k * nq + rotation] - trial.q[(a + k) * nq + rotation]).powi(2))
            .sum::<f64>()
            / r.time.len() as f64)
            .sqrt()
            .to_degrees();
        eprintln!(
            "{}: offset {:?} m, torsion {:.4} m, pelvis_rotation {err:.2} deg RMS from the truth, verdict {:?}",
            name, r.offset, r.plate_calibration.torsion, res.fidelity.verdict
        );
        if (r.offset[2] + 0.025).abs() > 1e-3
            || r.plate_calibration.torsion.abs() > 0.005
            || err > 0.3
            || res.fidelity.verdict != rea_core::fidelity::Verdict::Pass
        {
            failures.push(format!(
                "{}: offset {:?}, torsion {}, pelvis_rotation {err} deg",
                name, r.offset, r.plate_calibration.torsion
            ));
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}
