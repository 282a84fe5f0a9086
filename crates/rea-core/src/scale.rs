//! Scaling a generic model to a subject and placing its markers: what OpenSim 4.6's
//! ScaleTool does (`ModelScaler::processModel`, `Model::scale`, `MarkerPlacer::processModel`),
//! from a ScaleTool set-up ([`crate::io::scale_setup`]).
//!
//! 1. **Markers.** The generic model's marker set, updated by the set-up's `marker_set_file`
//!    (`Model::updateMarkerSet`: a marker of the file replaces the model's marker of that
//!    name, which moves to the end of the set; new ones are appended).
//! 2. **Scale factors** ([`scale_factors`]), every body starting at `1 1 1`, in the
//!    `scaling_order`:
//!    - `measurements`: for each applied measurement, the mean over its marker pairs of
//!      `experimental / model` distance. The model distance is taken on the *unscaled*
//!      generic model in its default pose (with the updated markers); the experimental one is
//!      the mean distance over the frames `findFrameRange(time_range)` selects (the last frame
//!      at or before the start to the first at or after the end). A pair with a marker missing
//!      from the model or the trial, or missing (NaN) in any of those frames, makes the
//!      measurement unused (a warning), as in OpenSim. The factor goes to the listed axes of
//!      the listed bodies.
//!    - `manualScale`: the applied `ScaleSet` entries replace a body's three factors.
//! 3. **Scaling** ([`scaled_body`]): joint frame translations, CustomJoint translation
//!    functions, markers and centres of mass scale elementwise with their body's factors
//!    (see [`crate::io::osim::patch_osim`]); masses and inertias as `Body::scaleInertialProperties`:
//!    the mass times `|sx sy sz|` unless `preserve_mass_distribution`; the inertia times
//!    `s²` (and the mass factor) when the three factors are equal, otherwise OpenSim's
//!    cylinder approximation. Then, when the subject's mass is positive, every body's mass
//!    and inertia are multiplied by `mass / total` (`Model::scale` does this whether or not
//!    the distribution is preserved).
//! 4. **Marker placement** ([`place_markers`]): model markers absent from the static trial
//!    are deleted (`deleteUnusedMarkers`); one IK frame is solved on the scaled model against
//!    the trial averaged over the rows whose times lie in `time_range` (OpenSim's
//!    `TimeSeriesTable::averageRow`), with the `IKTaskSet`'s marker weights (markers without
//!    an applied task: weight 0) and coordinate tasks (`default_value`: the coordinate's
//!    default; `manual_value`: the value), weighted as Simbody's Assembler weighs them (the
//!    marker goal is the weighted *mean* squared error, so a coordinate task's weight counts
//!    `2 sum(w)` times more than in rea's sum of squares); then every marker whose `fixed` is false and that
//!    has a position in the trial averaged over `findFrameRange(time_range)` (NaN frames left
//!    out, `MarkerData::averageFrames`) is moved there, expressed in its body's frame.
//!    The output model keeps the generic default pose (as OpenSim's).
//!
//! Not done (documented in `docs/scaling.md`): muscle and other path points, wrap objects and
//! contact geometry are not scaled (rea's dynamics do not use them; the file keeps their
//! generic values); `from_file` coordinate tasks and `coordinate_file` are refused; the IK
//! starts from rea's global search over the root orientation, not from the default pose.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use crate::data::Data;
use crate::error::{Error, Result};
use crate::ik::{CoordinateTask, IkSettings, inverse_kinematics};
use crate::io::ik_tasks::{CoordinateValueType, IkTaskSet};
use crate::io::marker_set::{self, MarkerSpec};
use crate::io::osim::{BodyValues, OsimPatch, osim_from_str, patch_osim};
use crate::io::scale_setup::{MarkerPlacerSetup, Measurement, ScaleSetup, ScalingStep};
use crate::io::trc::Markers;
use crate::kinematics::{forward_kinematics, marker_positions, segment_pose};
use crate::model::{Marker, Model};
use crate::spatial::{Mat3, Vec3};

/// Inputs that override the set-up's (the CLI's `--model`, `--static`, `--mass`).
#[derive(Clone, Debug, Default)]
pub struct ScaleOptions {
    /// The generic model (default: the set-up's `model_file`).
    pub model: Option<PathBuf>,
    /// The static trial for both the measurements and the marker placement (default: the
    /// set-up's `marker_file`s).
    pub static_trial: Option<PathBuf>,
    /// The subject's mass, kg (default: the set-up's `<mass>`; <= 0 keeps the scaled mass).
    pub mass: Option<f64>,
    /// IK settings of the static pose (its coordinate tasks are replaced by the set-up's).
    pub ik: IkSettings,
}

/// One marker pair of a measurement.
#[derive(Clone, Debug, PartialEq)]
pub struct PairReport {
    pub markers: [String; 2],
    /// Distance on the unscaled model in its default pose, m.
    pub model: f64,
    /// Mean distance in the trial, m (NaN if a marker is missing in a frame).
    pub experimental: f64,
}

/// One measurement: its factor (`None`: not used, with the reason in the warnings).
#[derive(Clone, Debug, PartialEq)]
pub struct MeasurementReport {
    pub name: String,
    pub factor: Option<f64>,
    pub pairs: Vec<PairReport>,
}

/// Everything the ScaleTool produces.
#[derive(Clone, Debug)]
pub struct ScaleResult {
    /// Scale factors of every body, in BodySet order (OpenSim's `output_scale_file`).
    pub factors: Vec<(String, [f64; 3])>,
    pub measurements: Vec<MeasurementReport>,
    /// The scaled model before marker placement (`.osim` text; `ModelScaler/output_model_file`).
    pub scaled_osim: String,
    /// The final model: scaled, markers placed (`.osim` text; `MarkerPlacer/output_model_file`).
    pub osim: String,
    /// The final model.
    pub model: Model,
    /// The final marker set (`MarkerPlacer/output_marker_file`).
    pub markers: Vec<MarkerSpec>,
    /// Coordinates of the static pose (`None` without marker placement).
    pub static_q: Option<Vec<f64>>,
    /// Names of the markers moved by the placement.
    pub moved: Vec<String>,
    /// RMS and largest marker error of the static IK (weighted markers only), m.
    pub static_errors: Option<(f64, f64)>,
    /// Non-fatal findings (a measurement not used, a marker that could not be placed, ...).
    pub warnings: Vec<String>,
}

/// Runs the ScaleTool of `setup` (see the module docs): the marker set, the scale factors
/// and scaling ([`scale_model`]), then the marker placement ([`place_static_markers`]).
pub fn scale(setup: &ScaleSetup, options: &ScaleOptions) -> Result<ScaleResult> {
    let model_path = generic_model_path(setup, options)?;
    let text = crate::io::read_text(&model_path)?;
    let generic = osim_from_str(&text, &model_path)?.model;
    let mut warnings = Vec::new();

    // 1. The marker set.
    let specs = generic_marker_specs(setup, &text, &model_path)?;
    let generic = with_marker_specs(&generic, &specs, &mut warnings)?;

    // 2-3. Scale factors and scaling.
    let scaled = scale_model(
        setup,
        options,
        &generic,
        &text,
        &model_path,
        &specs,
        &mut warnings,
    )?;
    let model = with_marker_specs(
        &osim_from_str(&scaled.osim, &model_path)?.model,
        &scaled.specs,
        &mut Vec::new(),
    )?;

    // 4. Marker placement.
    let mut result = ScaleResult {
        factors: scaled.factors,
        measurements: scaled.measurements,
        osim: scaled.osim.clone(),
        scaled_osim: scaled.osim,
        model: model.clone(),
        markers: scaled.specs.clone(),
        static_q: None,
        moved: Vec::new(),
        static_errors: None,
        warnings,
    };
    if let Some(placer) = setup.placer.as_ref().filter(|p| p.apply) {
        place_static_markers(
            setup,
            options,
            placer,
            &model_path,
            &model,
            &scaled.specs,
            &mut result,
        )?;
    }
    Ok(result)
}

/// The generic model's file: `--model`, else the set-up's `GenericModelMaker/model_file`.
fn generic_model_path(setup: &ScaleSetup, options: &ScaleOptions) -> Result<PathBuf> {
    match (&options.model, &setup.model_file) {
        (Some(p), _) => Ok(p.clone()),
        (None, Some(f)) => Ok(setup.resolve(f)),
        (None, None) => Err(Error::invalid(
            format!("{}: GenericModelMaker/model_file", setup.path.display()),
            "the generic model (or give one with --model)",
            "nothing",
        )),
    }
}

/// The generic model's markers (`text`, the model file) with those of the set-up's
/// `marker_set_file` replacing markers of the same name and adding the others.
fn generic_marker_specs(
    setup: &ScaleSetup,
    text: &str,
    model_path: &Path,
) -> Result<Vec<MarkerSpec>> {
    let mut specs = model_markers(text, model_path)?;
    if let Some(f) = &setup.marker_set_file {
        for m in marker_set::read(&setup.resolve(f))? {
            specs.retain(|s| s.name != m.name);
            specs.push(m);
        }
    }
    Ok(specs)
}

/// Reads the static trial of the tool `what` (`ModelScaler`, `MarkerPlacer`): `--static`,
/// else the tool's `marker_file`.
fn static_trial(
    setup: &ScaleSetup,
    options: &ScaleOptions,
    file: &Option<String>,
    what: &str,
) -> Result<Markers> {
    let p = match (&options.static_trial, file) {
        (Some(p), _) => p.clone(),
        (None, Some(f)) => setup.resolve(f),
        (None, None) => {
            return Err(Error::invalid(
                format!("{}: {what}/marker_file", setup.path.display()),
                "the static trial (or give one with --static)",
                "nothing",
            ));
        }
    };
    Markers::read(&p)
}

/// What the ModelScaler makes: the factors, their measurements, the scaled `.osim` text and
/// its marker specs (the generic ones when scaling is off).
struct ScaledModel {
    factors: Vec<(String, [f64; 3])>,
    measurements: Vec<MeasurementReport>,
    osim: String,
    specs: Vec<MarkerSpec>,
}

/// Steps 2-3 of the ScaleTool: the scale factors in the set-up's `scaling_order`
/// (measurements, then or instead manual scales) and the scaled model text. Unused manual
/// scales and measurements are reported in `warnings`.
fn scale_model(
    setup: &ScaleSetup,
    options: &ScaleOptions,
    generic: &Model,
    text: &str,
    model_path: &Path,
    specs: &[MarkerSpec],
    warnings: &mut Vec<String>,
) -> Result<ScaledModel> {
    let mut scaled = ScaledModel {
        factors: generic
            .segments()
            .iter()
            .map(|s| (s.name.clone(), [1.0; 3]))
            .collect(),
        measurements: Vec::new(),
        osim: text.to_string(),
        specs: specs.to_vec(),
    };
    let Some(scaler) = setup.scaler.as_ref().filter(|s| s.apply) else {
        return Ok(scaled);
    };
    let mass = options.mass.unwrap_or(setup.mass);
    let needs_trial = scaler.scaling_order.contains(&ScalingStep::Measurements)
        && scaler.measurements.iter().any(|m| m.apply);
    let trial = if needs_trial {
        Some(static_trial(
            setup,
            options,
            &scaler.marker_file,
            "ModelScaler",
        )?)
    } else {
        None
    };
    let range = scaler.time_range;
    for step in &scaler.scaling_order {
        match step {
            ScalingStep::Measurements => {
                let (Some(trial), true) = (&trial, needs_trial) else {
                    continue;
                };
                let range = range.ok_or_else(|| {
                    Error::invalid(
                        format!("{}: ModelScaler/time_range", setup.path.display()),
                        "two times (s) over which to average the marker distances",
                        "nothing",
                    )
                })?;
                scaled.measurements =
                    scale_factors(generic, trial, range, setup, &mut scaled.factors, warnings)?;
            }
            ScalingStep::ManualScale => {
                for s in scaler.manual_scales.iter().filter(|s| s.apply) {
                    match scaled.factors.iter_mut().find(|(n, _)| *n == s.segment) {
                        Some((_, f)) => *f = s.scales,
                        None => warnings.push(format!(
                            "manual scale for '{}': no such body in the model; not used",
                            s.segment
                        )),
                    }
                }
            }
        }
    }
    let (patch, new_specs) = scaling_patch(
        generic,
        &scaled.factors,
        specs,
        scaler.preserve_mass_distribution,
        mass,
        &setup.name,
    )?;
    scaled.osim = patch_osim(text, model_path, &patch)?;
    scaled.specs = new_specs;
    Ok(scaled)
}

/// Step 4 of the ScaleTool: places the markers of the scaled `model` (`specs`) on the
/// MarkerPlacer's static pose and writes the final model, markers, static pose, moved
/// markers and errors into `result`.
fn place_static_markers(
    setup: &ScaleSetup,
    options: &ScaleOptions,
    placer: &MarkerPlacerSetup,
    model_path: &Path,
    model: &Model,
    specs: &[MarkerSpec],
    result: &mut ScaleResult,
) -> Result<()> {
    if placer.coordinate_file.is_some() {
        return Err(Error::Unsupported {
            what: format!(
                "{}: MarkerPlacer/coordinate_file (rea's static IK takes default_value and manual_value coordinate tasks only)",
                setup.path.display()
            ),
        });
    }
    let trial = static_trial(setup, options, &placer.marker_file, "MarkerPlacer")?;
    let range = placer.time_range.ok_or_else(|| {
        Error::invalid(
            format!("{}: MarkerPlacer/time_range", setup.path.display()),
            "two times (s) over which to average the static trial",
            "nothing",
        )
    })?;
    let placed = place_markers(
        model,
        specs,
        &trial,
        range,
        &placer.tasks,
        &options.ik,
        &setup.path,
    )?;
    result.warnings.extend(placed.warnings);
    let patch = OsimPatch {
        markers: Some(placed.markers.clone()),
        name: Some(setup.name.clone()).filter(|n| !n.is_empty()),
        ..Default::default()
    };
    result.osim = patch_osim(&result.scaled_osim, model_path, &patch)?;
    result.model = with_marker_specs(
        &osim_from_str(&result.osim, model_path)?.model,
        &placed.markers,
        &mut Vec::new(),
    )?;
    result.markers = placed.markers;
    result.static_q = Some(placed.q);
    result.moved = placed.moved;
    result.static_errors = Some(placed.errors);
    Ok(())
}

/// The model's own marker set as specs (empty when it has none).
fn model_markers(text: &str, path: &Path) -> Result<Vec<MarkerSpec>> {
    if !text.contains("<MarkerSet") {
        return Ok(Vec::new());
    }
    marker_set::parse_marker_set_str(text, path)
}

/// A copy of `model` with the markers `specs` (markers on the ground or on an unknown body
/// are left out with a warning).
fn with_marker_specs(
    model: &Model,
    specs: &[MarkerSpec],
    warnings: &mut Vec<String>,
) -> Result<Model> {
    let mut markers = Vec::new();
    for s in specs {
        match model.segment_id(&s.parent) {
            Ok(seg) => markers.push(Marker {
                name: s.name.clone(),
                segment: seg,
                location: Vec3::from(s.location),
                weight: 1.0,
            }),
            Err(_) => warnings.push(format!(
                "marker '{}' is on '{}', not a body of the model; left out",
                s.name, s.parent
            )),
        }
    }
    model.with_markers(markers)
}

/// OpenSim's `MarkerData::findFrameRange`: the last frame at or before `t0` (else the
/// first) to the first frame from there at or after `t1` (else the last).
pub fn find_frame_range(time: &[f64], t0: f64, t1: f64) -> (usize, usize) {
    let n = time.len();
    let start = (0..n).rev().find(|&i| time[i] <= t0).unwrap_or(0);
    let end = (start..n)
        .find(|&i| time[i] >= t1)
        .unwrap_or(n.saturating_sub(1));
    (start, end)
}

/// Measurement-based factors into `factors` (see the module docs); returns one report per
/// applied measurement.
pub fn scale_factors(
    generic: &Model,
    trial: &Markers,
    range: [f64; 2],
    setup: &ScaleSetup,
    factors: &mut [(String, [f64; 3])],
    warnings: &mut Vec<String>,
) -> Result<Vec<MeasurementReport>> {
    let Some(scaler) = &setup.scaler else {
        return Ok(Vec::new());
    };
    if trial.n_frames() == 0 {
        return Err(Error::invalid("static trial", "at least one frame", "none"));
    }
    let mut data = Data::new(generic);
    forward_kinematics(generic, &mut data, &generic.default_q());
    let mut world = vec![Vec3::zeros(); generic.n_markers()];
    marker_positions(generic, &data, &mut world);
    let frames = find_frame_range(&trial.time, range[0], range[1]);
    let mut reports = Vec::new();
    for m in scaler.measurements.iter().filter(|m| m.apply) {
        let (pairs, usable) = measure_pairs(generic, &world, trial, frames, range, m, warnings);
        let factor = if usable {
            let f =
                pairs.iter().map(|p| p.experimental / p.model).sum::<f64>() / pairs.len() as f64;
            Some(f)
        } else {
            None
        };
        if let Some(f) = factor {
            apply_measurement_factor(m, f, factors, warnings);
        }
        reports.push(MeasurementReport {
            name: m.name.clone(),
            factor,
            pairs,
        });
    }
    Ok(reports)
}

/// The model (default pose, marker positions `world`) and trial (mean over the frames
/// `start..=end`) distances of each marker pair of `m`, and whether the measurement is usable:
/// it has pairs, each marker on the model and in the trial, and no distance is NaN (a marker
/// missing in a frame of `range`). Why a measurement is not used goes into `warnings`.
fn measure_pairs(
    generic: &Model,
    world: &[Vec3],
    trial: &Markers,
    (start, end): (usize, usize),
    range: [f64; 2],
    m: &Measurement,
    warnings: &mut Vec<String>,
) -> (Vec<PairReport>, bool) {
    let mut pairs = Vec::new();
    let mut usable = !m.pairs.is_empty();
    if m.pairs.is_empty() {
        warnings.push(format!(
            "measurement '{}': no marker pairs; not used",
            m.name
        ));
    }
    for [a, b] in &m.pairs {
        let model_len = match (generic.marker_id(a), generic.marker_id(b)) {
            (Ok(i), Ok(j)) => (world[i.0] - world[j.0]).norm(),
            _ => {
                warnings.push(format!(
                    "measurement '{}': marker pair ({a}, {b}) not both on the model; measurement not used",
                    m.name
                ));
                usable = false;
                f64::NAN
            }
        };
        let exp_len = match (trial.marker_index(a), trial.marker_index(b)) {
            (Ok(i), Ok(j)) => mean_trial_distance(trial, i, j, start, end),
            _ => {
                warnings.push(format!(
                    "measurement '{}': marker pair ({a}, {b}) not both in the trial; measurement not used",
                    m.name
                ));
                usable = false;
                f64::NAN
            }
        };
        if usable && exp_len.is_nan() {
            warnings.push(format!(
                "measurement '{}': marker {a} or {b} is missing in a frame of {}-{} s; measurement not used",
                m.name, range[0], range[1]
            ));
            usable = false;
        }
        pairs.push(PairReport {
            markers: [a.clone(), b.clone()],
            model: model_len,
            experimental: exp_len,
        });
    }
    (pairs, usable)
}

/// The distance between the trial's markers `i` and `j`, summed over the frames
/// `start..=end` where both are present and divided by the number of frames, m.
fn mean_trial_distance(trial: &Markers, i: usize, j: usize, start: usize, end: usize) -> f64 {
    let mut sum = 0.0;
    for f in start..=end {
        let (Some(p), Some(q)) = (trial.position(f, i), trial.position(f, j)) else {
            continue;
        };
        sum += ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt();
    }
    sum / (end - start + 1) as f64
}

/// Sets the factor `f` of measurement `m` on the axes it names of each of its bodies in
/// `factors`; a body not in the model is reported in `warnings`.
fn apply_measurement_factor(
    m: &Measurement,
    f: f64,
    factors: &mut [(String, [f64; 3])],
    warnings: &mut Vec<String>,
) {
    for bs in &m.bodies {
        match factors.iter_mut().find(|(n, _)| *n == bs.body) {
            Some((_, s)) => {
                for k in 0..3 {
                    if bs.axes[k] {
                        s[k] = f;
                    }
                }
            }
            None => warnings.push(format!(
                "measurement '{}': body '{}' is not in the model; not scaled",
                m.name, bs.body
            )),
        }
    }
}

/// Mass, centre of mass and inertia of a body scaled by `s` (OpenSim's `Body::scale` and
/// `Body::scaleInertialProperties`; `scale_mass` = not preserving the mass distribution).
/// `inertia` about the centre of mass in body axes.
pub fn scaled_body(
    mass: f64,
    com: [f64; 3],
    inertia: &Mat3,
    s: [f64; 3],
    scale_mass: bool,
) -> (f64, [f64; 3], Mat3) {
    let com = [com[0] * s[0], com[1] * s[1], com[2] * s[2]];
    let unscaled = mass;
    let mass_factor = (s[0] * s[1] * s[2]).abs();
    let mass = if scale_mass { mass * mass_factor } else { mass };
    let mut i = *inertia;
    let equal = |a: f64, b: f64| (a - b).abs() <= 1e-14 * a.abs().max(b.abs()).max(1.0);
    if mass <= f64::EPSILON {
        i = Mat3::zeros();
    } else if equal(s[0], s[1]) && equal(s[1], s[2]) {
        if scale_mass {
            i *= mass_factor;
        }
        i *= s[0] * s[0];
    } else {
        // A cylinder along the axis of the smallest moment (OpenSim's approximation).
        let axis = if i[(0, 0)] <= i[(1, 1)] {
            if i[(0, 0)] <= i[(2, 2)] { 0 } else { 2 }
        } else if i[(1, 1)] <= i[(2, 2)] {
            1
        } else {
            2
        };
        let term = 2.0 * i[(axis, axis)] / unscaled;
        let radius = if term < 0.0 { 0.0 } else { term.sqrt() };
        let oa = if axis == 0 { 1 } else { 0 };
        let term = 12.0 * (i[(oa, oa)] - 0.25 * unscaled * radius * radius) / unscaled;
        let mut length = if term < 0.0 { 0.0 } else { term.sqrt() };
        length *= s[axis];
        let (a, b) = match axis {
            0 => (1, 2),
            1 => (0, 2),
            _ => (0, 1),
        };
        let rad_sqr = radius * s[a] * radius * s[b];
        for k in 0..3 {
            i[(k, k)] = if k == axis {
                0.5 * mass * rad_sqr
            } else {
                mass * (length * length / 12.0 + 0.25 * rad_sqr)
            };
        }
        for r in 0..3 {
            for c in 0..3 {
                if r != c {
                    i[(r, c)] *= s[r] * s[c];
                    if scale_mass {
                        i[(r, c)] *= mass_factor;
                    }
                }
            }
        }
    }
    (mass, com, i)
}

/// The patch of the scaling step and the scaled marker specs.
fn scaling_patch(
    generic: &Model,
    factors: &[(String, [f64; 3])],
    specs: &[MarkerSpec],
    preserve_mass_distribution: bool,
    subject_mass: f64,
    name: &str,
) -> Result<(OsimPatch, Vec<MarkerSpec>)> {
    let by_name: HashMap<String, [f64; 3]> = factors.iter().cloned().collect();
    let mut bodies: Vec<(String, f64, [f64; 3], Mat3)> = Vec::new();
    for seg in generic.segments() {
        let s = by_name.get(&seg.name).copied().unwrap_or([1.0; 3]);
        let (m, c, i) = scaled_body(
            seg.mass,
            [seg.com.x, seg.com.y, seg.com.z],
            &seg.inertia,
            s,
            !preserve_mass_distribution,
        );
        bodies.push((seg.name.clone(), m, c, i));
    }
    if subject_mass > 0.0 {
        let total: f64 = bodies.iter().map(|b| b.1).sum();
        if total > 0.0 {
            let k = subject_mass / total;
            for b in &mut bodies {
                b.1 *= k;
                b.3 *= k;
            }
        }
    }
    let values = bodies
        .into_iter()
        .map(|(n, m, c, i)| {
            (
                n,
                BodyValues {
                    mass: m,
                    mass_center: c,
                    inertia: [
                        i[(0, 0)],
                        i[(1, 1)],
                        i[(2, 2)],
                        i[(0, 1)],
                        i[(0, 2)],
                        i[(1, 2)],
                    ],
                },
            )
        })
        .collect();
    let new_specs: Vec<MarkerSpec> = specs
        .iter()
        .map(|m| {
            let s = by_name.get(&m.parent).copied().unwrap_or([1.0; 3]);
            MarkerSpec {
                location: [
                    m.location[0] * s[0],
                    m.location[1] * s[1],
                    m.location[2] * s[2],
                ],
                ..m.clone()
            }
        })
        .collect();
    Ok((
        OsimPatch {
            factors: by_name,
            bodies: values,
            markers: Some(new_specs.clone()),
            name: Some(name.to_string()).filter(|n| !n.is_empty()),
        },
        new_specs,
    ))
}

/// The outcome of [`place_markers`].
#[derive(Clone, Debug)]
pub struct Placement {
    /// The marker set after placement (markers absent from the trial deleted).
    pub markers: Vec<MarkerSpec>,
    /// The static pose.
    pub q: Vec<f64>,
    /// Markers moved.
    pub moved: Vec<String>,
    /// RMS and largest error of the weighted markers in the static pose, m.
    pub errors: (f64, f64),
    pub warnings: Vec<String>,
}

/// Static IK and marker placement (see the module docs). `model` carries the markers
/// `specs` (same names); `setup_path` is for messages.
pub fn place_markers(
    model: &Model,
    specs: &[MarkerSpec],
    trial: &Markers,
    range: [f64; 2],
    tasks: &IkTaskSet,
    ik: &IkSettings,
    setup_path: &Path,
) -> Result<Placement> {
    let mut warnings = Vec::new();
    let nf = trial.n_frames();
    if nf == 0 {
        return Err(Error::invalid("static trial", "at least one frame", "none"));
    }
    // deleteUnusedMarkers.
    let specs: Vec<MarkerSpec> = specs
        .iter()
        .filter(|s| trial.names.contains(&s.name))
        .cloned()
        .collect();
    let model = with_marker_specs(model, &specs, &mut warnings)?;
    let (t0, t1, rows) = static_rows(trial, range, setup_path)?;
    // The placement positions: findFrameRange, NaN frames left out per marker.
    let frames = find_frame_range(&trial.time, t0, t1);
    let (target, placed) = static_targets(&model, trial, &rows, frames);
    let weights: Vec<f64> = model
        .markers()
        .iter()
        .map(|m| match tasks.marker_task(&m.name) {
            Some(t) if t.apply => t.weight,
            _ => 0.0,
        })
        .collect();
    let settings = static_ik_settings(&model, tasks, ik, setup_path)?;
    let res = inverse_kinematics(&model, &target, 1, &weights, &settings, None)?;
    let q = res.q[..model.nq()].to_vec();
    let mut data = Data::new(&model);
    forward_kinematics(&model, &mut data, &q);
    let mut world = vec![Vec3::zeros(); model.n_markers()];
    marker_positions(&model, &data, &mut world);
    let errors = static_marker_errors(&world, &target, &weights);
    let (markers, moved) = moved_marker_specs(&model, &data, &specs, &placed, &mut warnings);
    Ok(Placement {
        markers,
        q,
        moved,
        errors,
        warnings,
    })
}

/// The static trial's time range `range` clamped to the data (`t0`, `t1`) and the rows with
/// a time in it (the IK target's rows); an error when no row is in the range.
fn static_rows(
    trial: &Markers,
    range: [f64; 2],
    setup_path: &Path,
) -> Result<(f64, f64, Vec<usize>)> {
    let nf = trial.n_frames();
    let t0 = range[0].max(trial.time[0]);
    let t1 = range[1].min(trial.time[nf - 1]);
    let rows: Vec<usize> = (0..nf)
        .filter(|&i| trial.time[i] >= t0 && trial.time[i] <= t1)
        .collect();
    if rows.is_empty() {
        return Err(Error::invalid(
            format!("{}: MarkerPlacer/time_range", setup_path.display()),
            format!(
                "a range holding frames of the static trial ({} to {} s)",
                trial.time[0],
                trial.time[nf - 1]
            ),
            format!("{} to {} s", range[0], range[1]),
        ));
    }
    Ok((t0, t1, rows))
}

/// Per marker of `model`: the IK target (plain mean over `rows`, missing positions counted
/// as zero, as a flat `n_markers * 3` vector) and the placement position (mean over the
/// frames `start..=end` where the marker is present and not NaN; NaN when never). Markers not
/// in the trial keep NaN in both.
fn static_targets(
    model: &Model,
    trial: &Markers,
    rows: &[usize],
    (start, end): (usize, usize),
) -> (Vec<f64>, Vec<[f64; 3]>) {
    let nm = model.n_markers();
    let mut target = vec![f64::NAN; nm * 3];
    let mut placed = vec![[f64::NAN; 3]; nm];
    for (k, mk) in model.markers().iter().enumerate() {
        let Ok(j) = trial.marker_index(&mk.name) else {
            continue;
        };
        let mut sum = [0.0; 3];
        for &r in rows {
            if let Some(p) = trial.position(r, j) {
                for c in 0..3 {
                    sum[c] += p[c];
                }
            }
        }
        for c in 0..3 {
            target[k * 3 + c] = sum[c] / rows.len() as f64;
        }
        let (mut acc, mut n) = ([0.0; 3], 0usize);
        for f in start..=end {
            if let Some(p) = trial
                .position(f, j)
                .filter(|p| p.iter().all(|x| !x.is_nan()))
            {
                for c in 0..3 {
                    acc[c] += p[c];
                }
                n += 1;
            }
        }
        if n > 0 {
            placed[k] = acc.map(|a| a / n as f64);
        }
    }
    (target, placed)
}

/// `ik` with the set-up's applied coordinate tasks in place of its own. The coordinate tasks
/// keep their OpenSim weights: the IK weighs them against the weighted mean of the squared
/// marker errors, as OpenSim's Assembler does. Errors on a coordinate the model lacks and on
/// `from_file` values.
fn static_ik_settings(
    model: &Model,
    tasks: &IkTaskSet,
    ik: &IkSettings,
    setup_path: &Path,
) -> Result<IkSettings> {
    let mut settings = ik.clone();
    settings.coordinate_tasks.clear();
    for t in tasks.coordinate_tasks.iter().filter(|t| t.apply) {
        let at = || format!("{}: IKCoordinateTask '{}'", setup_path.display(), t.name);
        if model.coordinate_id(&t.name).is_err() {
            let got = format!("'{}', which the model does not have", t.name);
            return Err(Error::invalid(at(), "a coordinate of the model", got));
        }
        // default_value targets the default (None), manual_value its value.
        let value = (t.value_type == CoordinateValueType::ManualValue).then_some(t.value);
        if t.value_type == CoordinateValueType::FromFile {
            let what = format!("{} with value_type from_file", at());
            return Err(Error::Unsupported { what });
        }
        let (coordinate, weight) = (t.name.clone(), t.weight);
        settings.coordinate_tasks.push(CoordinateTask {
            coordinate,
            weight,
            value,
        });
    }
    Ok(settings)
}

/// RMS and largest distance between the posed markers `world` and the finite targets
/// `target` (flat, `n_markers * 3`) of the weighted markers, m (RMS 0 when none).
fn static_marker_errors(world: &[Vec3], target: &[f64], weights: &[f64]) -> (f64, f64) {
    let (mut sq, mut worst, mut count) = (0.0, 0.0_f64, 0usize);
    for k in 0..world.len() {
        let t = Vec3::new(target[k * 3], target[k * 3 + 1], target[k * 3 + 2]);
        if weights[k] > 0.0 && t.iter().all(|x| x.is_finite()) {
            let e = (world[k] - t).norm();
            sq += e * e;
            worst = worst.max(e);
            count += 1;
        }
    }
    ((sq / count.max(1) as f64).sqrt(), worst)
}

/// `specs` with each free marker moved to its placement position `placed` expressed in its
/// segment's frame at the static pose (`data`), and the names of the moved markers. Fixed
/// markers stay; one without a placement position stays with a warning.
fn moved_marker_specs(
    model: &Model,
    data: &Data,
    specs: &[MarkerSpec],
    placed: &[[f64; 3]],
    warnings: &mut Vec<String>,
) -> (Vec<MarkerSpec>, Vec<String>) {
    let mut out = specs.to_vec();
    let mut moved = Vec::new();
    for (k, mk) in model.markers().iter().enumerate() {
        let Some(spec) = out.iter_mut().find(|s| s.name == mk.name) else {
            continue;
        };
        if spec.fixed {
            continue;
        }
        let p = placed[k];
        if p.iter().any(|x| x.is_nan()) {
            warnings.push(format!(
                "marker '{}' has no position in the static trial's time range; not moved",
                mk.name
            ));
            continue;
        }
        let pose = segment_pose(model, data, mk.segment);
        let local = pose.inverse_apply_point(&Vec3::from(p));
        spec.location = [local.x, local.y, local.z];
        moved.push(mk.name.clone());
    }
    (out, moved)
}

/// The files [`write_outputs`] wrote.
#[derive(Clone, Debug, PartialEq)]
pub struct ScaleFiles {
    /// The final model (`out`).
    pub model: PathBuf,
    /// The scale factors (an OpenSim `ScaleSet`).
    pub scale_set: PathBuf,
    /// The placed marker set.
    pub markers: PathBuf,
    /// The static pose (`None` without marker placement).
    pub motion: Option<PathBuf>,
}

/// A file named `name` (its file name only) beside `out`, or `<out stem><suffix>` when the
/// set-up names none (or names `out` itself).
fn beside(out: &Path, name: Option<&str>, suffix: &str) -> PathBuf {
    let dir = out.parent().unwrap_or(Path::new(""));
    match name.and_then(|n| Path::new(n).file_name()) {
        Some(f) if Some(f) != out.file_name() => dir.join(f),
        _ => {
            let stem = out
                .file_stem()
                .map(|s| s.to_string_lossy())
                .unwrap_or_default();
            dir.join(format!("{stem}{suffix}"))
        }
    }
}

/// Writes the final model to `out` and beside it the scale factors (the set-up's
/// `output_scale_file` name, else `<stem>_scale_set.xml`), the placed marker set
/// (`output_marker_file`, else `<stem>_markers.xml`) and the static pose
/// (`output_motion_file`, else `<stem>_static.mot`; coordinates in radians and metres).
/// Every file is written atomically.
pub fn write_outputs(setup: &ScaleSetup, r: &ScaleResult, out: &Path) -> Result<ScaleFiles> {
    let scaler = setup.scaler.as_ref();
    let placer = setup.placer.as_ref();
    let files = ScaleFiles {
        model: out.to_path_buf(),
        scale_set: beside(
            out,
            scaler.and_then(|s| s.output_scale_file.as_deref()),
            "_scale_set.xml",
        ),
        markers: beside(
            out,
            placer.and_then(|p| p.output_marker_file.as_deref()),
            "_markers.xml",
        ),
        motion: r.static_q.as_ref().map(|_| {
            beside(
                out,
                placer.and_then(|p| p.output_motion_file.as_deref()),
                "_static.mot",
            )
        }),
    };
    crate::io::write_atomic(out, r.osim.as_bytes())?;
    crate::io::write_atomic(
        &files.scale_set,
        crate::io::scale_setup::scale_set_xml(&setup.name, &r.factors).as_bytes(),
    )?;
    marker_set::write(&files.markers, &r.markers)?;
    if let (Some(q), Some(f)) = (&r.static_q, &files.motion) {
        let labels = r
            .model
            .coordinate_names()
            .iter()
            .map(|n| n.to_string())
            .collect();
        let t0 = placer.and_then(|p| p.time_range).map_or(0.0, |t| t[0]);
        crate::io::storage::Table::new("static pose", labels, vec![t0], q.clone(), false)?
            .write(f)?;
    }
    Ok(files)
}
