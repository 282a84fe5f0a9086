//! One REA simulation (paper section 2.6): from an initial state, integrate
//! `q̈ = q̈* + δq̈` with classical RK4, where `q̈* = q̈' + kv (q̇' − q̇) + kp (q' − q)` (eq. 13)
//! and `δ` is the frame step of eq. 17 at the current state. The measured motion is
//! evaluated between frames through [`MeasuredMotion`]; each measured reaction is
//! interpolated as a wrench (force and moment about the origin, zero at frames not in
//! contact) by cubic Lagrange polynomials through the four surrounding frames; a contact is
//! active in an interval if it is in contact at either end.
//!
//! Allocation-free per frame: [`SimWorkspace`] owns every buffer.

use faer::Mat;
use serde::Serialize;

use super::TrialInputs;
use super::conic::{ConicInfo, ConicProblem, ConicSettings, ConicStatus, ConicStep};
use super::frame::{FrameStep, StepInfo};
use super::motion::MeasuredMotion;
use super::settings::{ReaSettings, ReactionMode};
use super::support::support_polygon;
use crate::contact::GroundReaction;
use crate::data::Data;
use crate::error::{Error, Result};
use crate::jacobian::{point_bias_acceleration, point_jacobian};
use crate::kinematics::{forward_kinematics_velocity, segment_pose};
use crate::model::{Model, SegmentId};
use crate::spatial::Vec3;
use crate::whole_body::{free_root_basis, onto_free_root, whole_body_equations};

/// One contact's adjusted reaction at the current stage: force (N), moment (N m) and point
/// (m), world axes, and whether the contact is active.
type Reaction = ([f64; 3], [f64; 3], [f64; 3], bool);

/// What the conic step needs that is fixed for a trial.
struct ConicSetup {
    settings: ConicSettings,
    /// (n_contacts) unit surface normal of each contact, world.
    normals: Vec<Vec3>,
    /// (n_contacts) support polygon vertices in the contact segment's frame (empty: none).
    polygons: Vec<Vec<Vec3>>,
    /// Prescribed accelerations, resolved.
    prescribed: Vec<Prescribed>,
    /// Number of prescribed rows.
    m: usize,
}

/// A prescribed acceleration with its segment resolved.
struct Prescribed {
    segment: SegmentId,
    point: Vec3,
    angular: Option<[f64; 3]>,
    linear: Option<[f64; 3]>,
}

/// Per contact, over the recorded frames of one simulation (the step at each frame time; the
/// RK4 stages between frames are not counted): how often each constraint of the feasible
/// step was active and how far the free step would have violated it (order of
/// [`super::conic::ConstraintKind::ALL`]; units in [`super::conic::ContactReport`]).
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct ConstraintStats {
    /// Frames in contact.
    pub frames: usize,
    /// Frames at which each constraint was active.
    pub active_frames: [usize; 4],
    /// Largest violation by the free step.
    pub max_free_violation: [f64; 4],
}

/// Everything fixed for the simulations of one trial.
pub struct Simulator<'a> {
    pub model: &'a Model,
    pub inputs: &'a TrialInputs,
    pub motion: &'a dyn MeasuredMotion,
    pub settings: &'a ReaSettings,
    /// (nq) acceleration variances.
    pub(super) var_q: Vec<f64>,
    /// Column-major nq x nq covariance, if a full one was given.
    pub(super) cov_q: Option<Vec<f64>>,
    /// 6 x 6 covariance of one contact's reaction (column-major).
    cov_contact: [f64; 36],
    /// The conic step's setup (feasible mode or prescribed accelerations), else none.
    conic: Option<ConicSetup>,
    /// The root segment: the step takes the moment equations about its origin.
    pub(super) root: SegmentId,
    /// Unit vector against gravity (world y without gravity), and two horizontal unit
    /// vectors completing it (world x and z projected for a y-up model): the axes of
    /// [`PlateCalibration`].
    pub(super) up: Vec3,
    pub(super) horizontal: [Vec3; 2],
    /// Variances of the reaction moment components, world axes (N m)².
    moment_var: [f64; 3],
}

/// Per-thread buffers of a simulation.
pub struct SimWorkspace {
    pub(crate) data: Data,
    pub(super) step: FrameStep,
    pub(super) a: Mat<f64>,
    pub(super) var: Vec<f64>,
    pub(super) xstar: Vec<f64>,
    pub(super) delta: Vec<f64>,
    pub(super) points: Vec<Vec3>,
    pub(super) active: Vec<usize>,
    /// (per active contact, order of `active`) the measured vertical (anti-gravity) force
    /// before the plate calibration: what the calibration terms scale.
    pub(super) vertical_load: Vec<f64>,
    cov_blocks: Vec<[f64; 36]>,
    qm: Vec<f64>,
    qdm: Vec<f64>,
    qddm: Vec<f64>,
    /// Current adjusted reactions per contact: force, moment, point, active.
    react: Vec<Reaction>,
    pub(super) yq: Vec<f64>,
    pub(super) yqd: Vec<f64>,
    pub(super) tq: Vec<f64>,
    pub(super) tqd: Vec<f64>,
    kq: [Vec<f64>; 4],
    kqd: [Vec<f64>; 4],
    pub(super) last_info: StepInfo,
    conic: Option<ConicStep>,
    /// (m x nq) prescribed rows, 6 x nq point Jacobian, (m) right-hand side.
    jm: Mat<f64>,
    jbuf: Mat<f64>,
    pc: Vec<f64>,
    last_conic: Option<ConicInfo>,
    /// Force-plate calibration applied to the measured reactions of this simulation (see
    /// [`PlateCalibration`]).
    pub calibration: PlateCalibration,
    /// (nq) added to the measured coordinates the PD law tracks (eq. 13): the
    /// mocap/force-plate offset on the root's world translations, so that the simulation
    /// tracks the measured motion in the plates' frame, where its reactions act. Zero
    /// unless [`super::solve`] sets it.
    pub reference_shift: Vec<f64>,
}

/// A constant calibration error of the force plates, corrected in every measured reaction
/// before the frame step (an extension of the paper's section 2.7 offset, which corrects a
/// constant translation between the plate and mocap frames). Each term is proportional to
/// the contact's vertical (anti-gravity) force `n`, so it vanishes in flight:
/// `δF = n (gain up + tilt_x e_x + tilt_z e_z)`, `δM = n torsion up` about the point of
/// application. `gain` is a vertical gain error (equivalently a body-mass mismatch between
/// the model and the plates' weight), `tilt_*` a tilt of the plates' vertical axis (rad),
/// `torsion` a free-moment crosstalk from the vertical force (m). Default: all zero.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct PlateCalibration {
    pub gain: f64,
    pub tilt_x: f64,
    pub tilt_z: f64,
    pub torsion: f64,
}

impl PlateCalibration {
    /// As the array of the search variables: gain, tilt_x, tilt_z, torsion.
    pub fn as_array(&self) -> [f64; 4] {
        [self.gain, self.tilt_x, self.tilt_z, self.torsion]
    }

    /// From that array.
    pub fn from_array(a: [f64; 4]) -> Self {
        Self {
            gain: a[0],
            tilt_x: a[1],
            tilt_z: a[2],
            torsion: a[3],
        }
    }

    fn is_zero(&self) -> bool {
        self.as_array().iter().all(|v| *v == 0.0)
    }
}

/// The output of one simulation. Arrays are row-major with the frame first.
#[derive(Clone, Debug, Default)]
pub struct SimOutput {
    pub n_frames: usize,
    pub nq: usize,
    pub n_contacts: usize,
    /// (n_frames x nq) REA coordinates, speeds, accelerations.
    pub q: Vec<f64>,
    pub qd: Vec<f64>,
    pub qdd: Vec<f64>,
    /// (n_frames x n_contacts) adjusted reactions.
    pub force: Vec<[f64; 3]>,
    pub moment: Vec<[f64; 3]>,
    pub point: Vec<[f64; 3]>,
    pub active: Vec<bool>,
    /// First frame at which the state left the divergence bound or became non-finite.
    pub diverged_at: Option<usize>,
    /// Largest violation of the whole-body equations left by a frame step (N or Nm).
    pub max_violation: f64,
    /// Frames solved by the rank-revealing path.
    pub rank_revealing_frames: usize,
    /// Smallest reciprocal condition estimate seen.
    pub min_rcond: f64,
    /// (n_contacts) constraint statistics of the feasible step (zero in free mode).
    pub constraint_stats: Vec<ConstraintStats>,
    /// Frames at which a solver ran (the free step violated a constraint).
    pub conic_frames: usize,
    /// Frames at which the dense solver did not converge and Clarabel ran instead.
    pub conic_fallbacks: usize,
    /// Frames at which both solvers failed and the free step was kept.
    pub conic_failures: usize,
    /// Largest violation of the prescribed accelerations, m/s² or rad/s².
    pub max_prescribed_violation: f64,
}

impl SimOutput {
    /// Buffers for a trial.
    pub fn new(n_frames: usize, nq: usize, n_contacts: usize) -> Self {
        Self {
            n_frames,
            nq,
            n_contacts,
            q: vec![0.0; n_frames * nq],
            qd: vec![0.0; n_frames * nq],
            qdd: vec![0.0; n_frames * nq],
            force: vec![[0.0; 3]; n_frames * n_contacts],
            moment: vec![[0.0; 3]; n_frames * n_contacts],
            point: vec![[0.0; 3]; n_frames * n_contacts],
            active: vec![false; n_frames * n_contacts],
            diverged_at: None,
            max_violation: 0.0,
            rank_revealing_frames: 0,
            min_rcond: 1.0,
            constraint_stats: vec![ConstraintStats::default(); n_contacts],
            conic_frames: 0,
            conic_fallbacks: 0,
            conic_failures: 0,
            max_prescribed_violation: 0.0,
        }
    }

    /// Clears what a simulation accumulates (divergence, violations, conditioning, the
    /// conic step's counts) before the next one writes it.
    fn reset_evidence(&mut self) {
        self.diverged_at = None;
        self.max_violation = 0.0;
        self.rank_revealing_frames = 0;
        self.min_rcond = 1.0;
        self.constraint_stats
            .iter_mut()
            .for_each(|s| *s = ConstraintStats::default());
        self.conic_frames = 0;
        self.conic_fallbacks = 0;
        self.conic_failures = 0;
        self.max_prescribed_violation = 0.0;
    }
}

/// The settings of the conic step: the feasible ones, or, in free mode (used only for the
/// prescribed accelerations), the same with every feasibility constraint off.
fn step_settings(settings: &ReaSettings, feasible: bool) -> ConicSettings {
    let mut cs = settings.feasible.clone();
    if !feasible {
        cs.unilateral = false;
        cs.friction = false;
        cs.center_of_pressure = false;
        cs.free_moment = false;
    }
    cs
}

/// Every segment named in `surface_normals` carries a contact of the trial (a setting
/// naming another segment is a mistake, not something to ignore).
fn check_surface_normal_segments(
    cs: &ConicSettings,
    model: &Model,
    inputs: &TrialInputs,
) -> Result<()> {
    let segment_name = |c: &GroundReaction| model.segments()[c.segment.0].name.as_str();
    for name in cs.surface_normals.keys() {
        if !inputs.contacts.iter().any(|c| segment_name(c) == name) {
            return Err(Error::Settings {
                name: format!("feasible.surface_normals.{name}"),
                msg: format!(
                    "no contact of the trial is on segment '{name}' (contact segments: {})",
                    inputs
                        .contacts
                        .iter()
                        .map(segment_name)
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            });
        }
    }
    Ok(())
}

/// Per contact, its unit surface normal (world: the segment's own, else `surface_normal`,
/// else up against gravity) and, when the centre of pressure is constrained, its support
/// polygon in the segment's frame (empty otherwise).
fn contact_geometry(
    cs: &ConicSettings,
    model: &Model,
    inputs: &TrialInputs,
) -> Result<(Vec<Vec3>, Vec<Vec<Vec3>>)> {
    let default_normal = match cs.surface_normal {
        Some(n) => Vec3::from(n).normalize(),
        None if model.gravity().norm() > 0.0 => -model.gravity().normalize(),
        None => Vec3::y(),
    };
    let mut polygons = Vec::with_capacity(inputs.contacts.len());
    let mut normals = Vec::with_capacity(inputs.contacts.len());
    for c in &inputs.contacts {
        let name = &model.segments()[c.segment.0].name;
        let normal = cs
            .surface_normals
            .get(name)
            .map_or(default_normal, |n| Vec3::from(*n).normalize());
        normals.push(normal);
        if cs.center_of_pressure {
            let given = cs.support_polygons.get(name).map(|v| v.as_slice());
            let poly = support_polygon(model, c.segment, given, &normal, cs.foot_breadth_ratio)
                .map_err(|e| match e {
                    Error::Settings { name, msg } => Error::Settings {
                        name: format!("feasible.{name}"),
                        msg: format!("contact '{}': {msg}", c.name),
                    },
                    e => e,
                })?;
            polygons.push(poly);
        } else {
            polygons.push(Vec::new());
        }
    }
    Ok((normals, polygons))
}

/// The prescribed accelerations with their segments resolved, and their number of rows (at
/// most 58).
fn prescribed_accelerations(
    model: &Model,
    settings: &ReaSettings,
) -> Result<(Vec<Prescribed>, usize)> {
    let mut prescribed = Vec::new();
    let mut m = 0;
    for p in &settings.prescribed_accelerations {
        prescribed.push(Prescribed {
            segment: model.segment_id(&p.segment)?,
            point: Vec3::from(p.point),
            angular: p.angular,
            linear: p.linear,
        });
        m += p.n_rows();
    }
    if m > 58 {
        return Err(Error::Settings {
            name: "prescribed_accelerations".into(),
            msg: format!("at most 58 rows (19 vectors), got {m}"),
        });
    }
    Ok((prescribed, m))
}

impl<'a> Simulator<'a> {
    /// Validates inputs and settings against the model.
    pub fn new(
        model: &'a Model,
        inputs: &'a TrialInputs,
        motion: &'a dyn MeasuredMotion,
        settings: &'a ReaSettings,
    ) -> Result<Self> {
        inputs.validate(model)?;
        let var_q = settings.acceleration_variances(model)?;
        let nq = model.nq();
        let cov_q = if settings.acceleration_covariance.is_empty() {
            None
        } else {
            let c = &settings.acceleration_covariance;
            // Row-major in the settings, symmetric: check symmetry and positive diagonal.
            for i in 0..nq {
                if !(c[i * nq + i] > 0.0) {
                    return Err(Error::Settings {
                        name: "acceleration_covariance".into(),
                        msg: format!("diagonal element {i} must be > 0"),
                    });
                }
                for j in 0..i {
                    let (x, y) = (c[i * nq + j], c[j * nq + i]);
                    if (x - y).abs() > 1e-12 * (x.abs() + y.abs() + 1e-300) {
                        return Err(Error::Settings {
                            name: "acceleration_covariance".into(),
                            msg: format!("not symmetric at ({i}, {j}): {x} vs {y}"),
                        });
                    }
                }
            }
            Some((0..nq * nq).map(|k| c[(k % nq) * nq + k / nq]).collect())
        };
        let up = if model.gravity().norm() > 0.0 {
            -model.gravity().normalize()
        } else {
            Vec3::y()
        };
        let (m2, v2) = (
            settings.moment_sd * settings.moment_sd,
            settings.vertical_moment_sd * settings.vertical_moment_sd,
        );
        let moment_var: [f64; 3] = std::array::from_fn(|i| m2 + (v2 - m2) * up[i] * up[i]);
        let mut cov_contact = [0.0; 36];
        for i in 0..3 {
            cov_contact[i + 6 * i] = settings.force_sd * settings.force_sd;
            cov_contact[(i + 3) + 6 * (i + 3)] = moment_var[i];
        }
        let conic = Self::conic_setup(model, inputs, settings)?;
        let project = |v: Vec3| {
            let h = v - up * v.dot(&up);
            (h.norm() > 1e-6).then(|| h.normalize())
        };
        let hx = project(Vec3::x()).unwrap_or_else(|| up.cross(&Vec3::z()).normalize());
        let horizontal = [hx, up.cross(&hx).normalize() * -1.0];
        Ok(Self {
            model,
            inputs,
            motion,
            settings,
            var_q,
            cov_q,
            cov_contact,
            conic,
            root: model.base_segment(),
            up,
            horizontal,
            moment_var,
        })
    }

    /// Resolves the feasible step's geometry and the prescribed accelerations (none needed
    /// in free mode without prescriptions): the step's settings ([`step_settings`]), each
    /// contact's surface normal and support polygon ([`contact_geometry`]) and the
    /// prescribed accelerations' segments ([`prescribed_accelerations`]).
    fn conic_setup(
        model: &Model,
        inputs: &TrialInputs,
        settings: &ReaSettings,
    ) -> Result<Option<ConicSetup>> {
        let feasible = settings.reactions == ReactionMode::Feasible;
        if !feasible && settings.prescribed_accelerations.is_empty() {
            return Ok(None);
        }
        let cs = step_settings(settings, feasible);
        check_surface_normal_segments(&cs, model, inputs)?;
        let (normals, polygons) = contact_geometry(&cs, model, inputs)?;
        let (prescribed, m) = prescribed_accelerations(model, settings)?;
        Ok(Some(ConicSetup {
            settings: cs,
            normals,
            polygons,
            prescribed,
            m,
        }))
    }

    /// Whether [`super::tangent`] can propagate sensitivities for these settings: the
    /// closed-form step with a diagonal covariance (the feasible step, prescribed
    /// accelerations and a full acceleration covariance fall back to finite differences).
    pub(crate) fn tangent_supported(&self) -> bool {
        self.conic.is_none() && self.cov_q.is_none()
    }

    /// Number of contacts.
    pub fn n_contacts(&self) -> usize {
        self.inputs.contacts.len()
    }

    /// A workspace for this simulator (one per thread).
    pub fn workspace(&self) -> SimWorkspace {
        let nq = self.model.nq();
        let nc = self.n_contacts();
        let n = 6 * nc + nq;
        let v = || vec![0.0; nq];
        SimWorkspace {
            data: Data::new(self.model),
            step: FrameStep::new(n),
            a: Mat::zeros(6, n),
            var: vec![0.0; n],
            xstar: vec![0.0; n],
            delta: vec![0.0; n],
            points: vec![Vec3::zeros(); nc],
            active: Vec::with_capacity(nc),
            vertical_load: vec![0.0; nc],
            cov_blocks: vec![self.cov_contact; nc],
            qm: v(),
            qdm: v(),
            qddm: v(),
            reference_shift: v(),
            react: vec![([0.0; 3], [0.0; 3], [0.0; 3], false); nc],
            yq: v(),
            yqd: v(),
            tq: v(),
            tqd: v(),
            kq: [v(), v(), v(), v()],
            kqd: [v(), v(), v(), v()],
            last_info: StepInfo {
                rcond: 1.0,
                rank_revealing: false,
                rank: 6,
                violation: 0.0,
            },
            conic: self.conic.as_ref().map(|c| {
                let sizes: Vec<usize> = c.polygons.iter().map(|p| p.len()).collect();
                ConicStep::new(&c.settings, nq, &sizes, c.m)
            }),
            jm: Mat::zeros(self.conic.as_ref().map_or(0, |c| c.m), nq),
            jbuf: Mat::zeros(6, nq),
            pc: vec![0.0; self.conic.as_ref().map_or(0, |c| c.m)],
            last_conic: None,
            calibration: PlateCalibration::default(),
        }
    }

    /// Generalized accelerations of REA at interval `k`, fraction `tau`, state (q, qd), into
    /// `qdd`; the adjusted reactions are left in `ws.react`.
    fn accelerations(
        &self,
        ws: &mut SimWorkspace,
        k: usize,
        tau: f64,
        q: &[f64],
        qd: &[f64],
        qdd: &mut [f64],
    ) {
        self.motion
            .eval(k, tau, &mut ws.qm, &mut ws.qdm, &mut ws.qddm);
        self.desired_reactions(ws, k, tau);
        self.desired_solution(ws, q, qd);
        let Some(b) = self.equations(ws, q, qd) else {
            qdd.iter_mut().for_each(|v| *v = f64::NAN);
            return;
        };
        if let (Some(setup), true) = (&self.conic, ws.conic.is_some()) {
            self.feasible_step(setup, ws, q, qd, &b);
        } else {
            let n = 6 * ws.active.len() + self.model.nq();
            let a = ws.a.as_ref().subcols(0, n);
            ws.last_info = match &self.cov_q {
                None => ws
                    .step
                    .solve_diagonal(a, &ws.var[..n], &b, &mut ws.delta[..n]),
                Some(cq) => {
                    let na = ws.active.len();
                    ws.step
                        .solve_blocks(a, &ws.cov_blocks[..na], cq, &b, &mut ws.delta[..n])
                }
            };
        }
        self.apply_step(ws, qdd);
    }

    /// The measured (desired) reactions at interval `k`, fraction `tau`, calibrated: into
    /// `ws.react` (per contact), `ws.active`, `ws.points` and `ws.vertical_load` (per active
    /// contact, in order).
    fn desired_reactions(&self, ws: &mut SimWorkspace, k: usize, tau: f64) {
        ws.active.clear();
        let k1 = (k + 1).min(self.inputs.n_frames() - 1);
        for (c, ct) in self.inputs.contacts.iter().enumerate() {
            let (on0, on1) = (ct.on[k], ct.on[k1]);
            ws.react[c].3 = false;
            if !(on0 || on1) {
                continue;
            }
            let (mut force, n_origin) = self.interpolated_wrench(ct, k, tau);
            // At a frame not in contact (the last flight frame before a touchdown, evaluated
            // at its own time) the interpolated wrench is exactly zero: the foot carries no
            // load there, so it takes no adjusted reaction either. Left active, the step gave
            // it a free moment without force (vertical_moment_sd) and flight was not
            // ballistic at that frame (tests/rust/flight.rs).
            if force == Vec3::zeros() && n_origin == Vec3::zeros() {
                continue;
            }
            let mut p = [0.0; 3];
            for i in 0..3 {
                p[i] = match (on0, on1) {
                    (true, true) => (1.0 - tau) * ct.point[k][i] + tau * ct.point[k1][i],
                    (true, false) => ct.point[k][i],
                    _ => ct.point[k1][i],
                };
            }
            let mut mom = n_origin - Vec3::from(p).cross(&force);
            let n = force.dot(&self.up);
            ws.vertical_load[ws.active.len()] = n;
            if !ws.calibration.is_zero() {
                let cal = &ws.calibration;
                force += (self.up * cal.gain
                    + self.horizontal[0] * cal.tilt_x
                    + self.horizontal[1] * cal.tilt_z)
                    * n;
                mom += self.up * (cal.torsion * n);
            }
            let f = [force.x, force.y, force.z];
            let m = [mom.x, mom.y, mom.z];
            ws.points[ws.active.len()] = Vec3::from(p);
            ws.react[c] = (f, m, p, true);
            ws.active.push(c);
        }
    }

    /// The measured wrench of contact `ct` (force, moment about the world origin) at
    /// interval `k`, fraction `tau`.
    ///
    /// The wrench is linear in the measurements, so it is what gets interpolated: cubic
    /// Lagrange through frames k-1..k+2 (fewer at the trial ends), with zero wrench at frames
    /// not in contact. The point of application moves linearly between in-contact frames,
    /// and the free moment is what is left: M = N - p x F. O(h^4), so interpolated reactions
    /// do not bias the balance.
    fn interpolated_wrench(&self, ct: &GroundReaction, k: usize, tau: f64) -> (Vec3, Vec3) {
        let nf = self.inputs.n_frames();
        let k1 = (k + 1).min(nf - 1);
        let t = &self.inputs.time;
        let x = t[k] + tau * (t[k1] - t[k]);
        let lo = k.saturating_sub(1);
        let hi = (k + 2).min(nf - 1);
        let mut force = Vec3::zeros();
        let mut n_origin = Vec3::zeros();
        for a in lo..=hi {
            if !ct.on[a] {
                continue;
            }
            let mut l = 1.0;
            for b in lo..=hi {
                if a != b {
                    l *= (x - t[b]) / (t[a] - t[b]);
                }
            }
            let fa = Vec3::from(ct.force[a]);
            force += fa * l;
            n_origin += (Vec3::from(ct.point[a]).cross(&fa) + Vec3::from(ct.moment[a])) * l;
        }
        (force, n_origin)
    }

    /// `x* = [F*, M*, q̈*]` into `ws.xstar` with q̈* from the PD law (eq. 13) and the prior
    /// variances into `ws.var`.
    fn desired_solution(&self, ws: &mut SimWorkspace, q: &[f64], qd: &[f64]) {
        let s = self.settings;
        let nq = self.model.nq();
        let na = ws.active.len();
        for (j, &c) in ws.active.iter().enumerate() {
            let (f, m, _, _) = ws.react[c];
            for i in 0..3 {
                ws.xstar[6 * j + i] = f[i];
                ws.xstar[6 * j + 3 + i] = m[i];
                ws.var[6 * j + i] = s.force_sd * s.force_sd;
                ws.var[6 * j + 3 + i] = self.moment_var[i];
            }
        }
        for i in 0..nq {
            ws.xstar[6 * na + i] = ws.qddm[i]
                + s.kv * (ws.qdm[i] - qd[i])
                + s.kp * (ws.qm[i] + ws.reference_shift[i] - q[i]);
            ws.var[6 * na + i] = self.var_q[i];
        }
    }

    /// The whole-body equations `A x = f` at (q, qd) into `ws.a` (moment rows about the root
    /// origin); returns `b = f − A x*`, `None` if they cannot be formed.
    fn equations(&self, ws: &mut SimWorkspace, q: &[f64], qd: &[f64]) -> Option<[f64; 6]> {
        let model = self.model;
        let na = ws.active.len();
        let n = 6 * na + model.nq();
        let mut f = [0.0; 6];
        let mut a = ws.a.as_mut().subcols_mut(0, n);
        // Shapes are consistent by construction; an error here cannot happen.
        whole_body_equations(
            model,
            &mut ws.data,
            q,
            qd,
            &ws.points[..na],
            a.as_mut(),
            &mut f,
        )
        .ok()?;
        // Moment rows about the root origin r instead of the world origin: M_r = M_o − r × F,
        // a row operation that leaves the step's solution unchanged but keeps the equations
        // well conditioned far from the origin (measured: after 10 minutes of overground
        // walking, 780 m out, the world-origin rows left 2e-4 N residuals).
        let r = segment_pose(model, &ws.data, self.root).trans;
        {
            let mut a = ws.a.as_mut().subcols_mut(0, n);
            for j in 0..n {
                let (fx, fy, fz) = (a[(0, j)], a[(1, j)], a[(2, j)]);
                a[(3, j)] -= r.y * fz - r.z * fy;
                a[(4, j)] -= r.z * fx - r.x * fz;
                a[(5, j)] -= r.x * fy - r.y * fx;
            }
            let (fx, fy, fz) = (f[0], f[1], f[2]);
            f[3] -= r.y * fz - r.z * fy;
            f[4] -= r.z * fx - r.x * fz;
            f[5] -= r.x * fy - r.y * fx;
        }
        // A root with fewer than six free directions: only the equations along them hold
        // (the rest is its joint's constraint load); zero rows send the step down the
        // rank-revealing path, which solves the remaining ones.
        if let Some((basis, m)) = free_root_basis(model, &ws.data, r) {
            let mut a = ws.a.as_mut().subcols_mut(0, n);
            for j in 0..n {
                let mut col = [0.0; 6];
                (0..6).for_each(|i| col[i] = a[(i, j)]);
                onto_free_root(&basis, m, &mut col);
                (0..6).for_each(|i| a[(i, j)] = col[i]);
            }
            onto_free_root(&basis, m, &mut f);
        }
        // b = f − A x*
        let a = ws.a.as_ref().subcols(0, n);
        let mut b = [0.0; 6];
        for r in 0..6 {
            let mut acc = f[r];
            for j in 0..n {
                acc -= a[(r, j)] * ws.xstar[j];
            }
            b[r] = acc;
        }
        Some(b)
    }

    /// The feasible (conic) step of the frame into `ws.delta`, with its info in
    /// `ws.last_info` and `ws.last_conic`.
    fn feasible_step(
        &self,
        setup: &ConicSetup,
        ws: &mut SimWorkspace,
        q: &[f64],
        qd: &[f64],
        b: &[f64; 6],
    ) {
        let model = self.model;
        let na = ws.active.len();
        let n = 6 * na + model.nq();
        let Some(step) = ws.conic.as_mut() else {
            return;
        };
        step.begin();
        for (j, &c) in ws.active.iter().enumerate() {
            let pose = segment_pose(model, &ws.data, self.inputs.contacts[c].segment);
            step.add_contact(
                c,
                &ws.points[j],
                &setup.normals[c],
                setup.polygons[c].iter().map(|v| pose.apply_point(v)),
            );
        }
        let m = setup.m;
        if m > 0 {
            self.prescribed_rows(setup, ws, q, qd);
        }
        let Some(step) = ws.conic.as_mut() else {
            return;
        };
        let info = step.solve(
            &ConicProblem {
                a: ws.a.as_ref().subcols(0, n),
                b,
                x_star: &ws.xstar[..n],
                reaction_variances: &ws.var[..6 * na],
                qdd_variances: &self.var_q,
                qdd_covariance: self.cov_q.as_deref(),
                prescribed: (m > 0).then(|| (ws.jm.as_ref(), ws.pc.as_slice())),
            },
            &mut ws.delta[..n],
        );
        ws.last_info = StepInfo {
            rcond: info.rcond,
            rank_revealing: info.rank_deficient,
            rank: info.rank,
            violation: info.violation,
        };
        ws.last_conic = Some(info);
    }

    /// The prescribed accelerations' rows (appendix eq. 22: `J (q̈* + δq̈) = â − J̇q̇`, rows
    /// angular then linear) into `ws.jm` (J) and `ws.pc` (`â − J̇q̇ − J q̈*`).
    fn prescribed_rows(&self, setup: &ConicSetup, ws: &mut SimWorkspace, q: &[f64], qd: &[f64]) {
        let model = self.model;
        let nq = model.nq();
        let na = ws.active.len();
        forward_kinematics_velocity(model, &mut ws.data, q, qd);
        let mut row = 0;
        for pr in &setup.prescribed {
            let (seg, point) = (pr.segment, &pr.point);
            point_jacobian(model, &ws.data, seg, point, ws.jbuf.as_mut());
            let bias = point_bias_acceleration(model, &mut ws.data, seg, point, qd);
            for (off, target) in [(0, &pr.angular), (3, &pr.linear)] {
                if let Some(t) = target {
                    for k in 0..3 {
                        let mut c = t[k] - bias[off + k];
                        for i in 0..nq {
                            let jv = ws.jbuf[(off + k, i)];
                            ws.jm[(row, i)] = jv;
                            c -= jv * ws.xstar[6 * na + i];
                        }
                        ws.pc[row] = c;
                        row += 1;
                    }
                }
            }
        }
    }

    /// `x* + δ`: the accelerations into `qdd`, the adjusted reactions into `ws.react`.
    fn apply_step(&self, ws: &mut SimWorkspace, qdd: &mut [f64]) {
        let nq = self.model.nq();
        let na = ws.active.len();
        for i in 0..nq {
            qdd[i] = ws.xstar[6 * na + i] + ws.delta[6 * na + i];
        }
        for (j, &c) in ws.active.iter().enumerate() {
            for i in 0..3 {
                ws.react[c].0[i] = ws.xstar[6 * j + i] + ws.delta[6 * j + i];
                ws.react[c].1[i] = ws.xstar[6 * j + 3 + i] + ws.delta[6 * j + 3 + i];
            }
        }
    }

    fn record(&self, ws: &mut SimWorkspace, out: &mut SimOutput, frame: usize, k: usize, tau: f64) {
        let nq = self.model.nq();
        let (q, qd) = (std::mem::take(&mut ws.yq), std::mem::take(&mut ws.yqd));
        let mut qdd = std::mem::take(&mut ws.kqd[0]);
        self.accelerations(ws, k, tau, &q, &qd, &mut qdd);
        out.q[frame * nq..(frame + 1) * nq].copy_from_slice(&q);
        out.qd[frame * nq..(frame + 1) * nq].copy_from_slice(&qd);
        out.qdd[frame * nq..(frame + 1) * nq].copy_from_slice(&qdd);
        let nc = self.n_contacts();
        for c in 0..nc {
            let (f, m, p, on) = ws.react[c];
            let i = frame * nc + c;
            out.active[i] = on;
            out.force[i] = if on { f } else { [0.0; 3] };
            out.moment[i] = if on { m } else { [0.0; 3] };
            out.point[i] = p;
        }
        out.max_violation = out.max_violation.max(ws.last_info.violation);
        if ws.last_info.rank_revealing {
            out.rank_revealing_frames += 1;
        }
        out.min_rcond = out.min_rcond.min(ws.last_info.rcond);
        if let (Some(info), Some(step)) = (ws.last_conic, ws.conic.as_ref()) {
            out.max_prescribed_violation =
                out.max_prescribed_violation.max(info.prescribed_violation);
            match info.status {
                ConicStatus::Free => {}
                ConicStatus::Failed => {
                    out.conic_frames += 1;
                    out.conic_failures += 1;
                }
                _ => out.conic_frames += 1,
            }
            if info.fallback {
                out.conic_fallbacks += 1;
            }
            for rep in step.reports() {
                let st = &mut out.constraint_stats[rep.index];
                st.frames += 1;
                for k in 0..4 {
                    st.active_frames[k] += rep.active[k] as usize;
                    st.max_free_violation[k] = st.max_free_violation[k].max(rep.free_violation[k]);
                }
            }
        }
        ws.yq = q;
        ws.yqd = qd;
        ws.kqd[0] = qdd;
    }

    /// Runs one simulation from (`q0`, `qd0`) over the whole trial into `out` (sized by
    /// [`SimOutput::new`]). Frames after a divergence repeat the last finite state.
    pub fn simulate(&self, ws: &mut SimWorkspace, q0: &[f64], qd0: &[f64], out: &mut SimOutput) {
        self.simulate_with(ws, q0, qd0, out, None);
    }

    /// [`Simulator::simulate`], with the tangent-linear sensitivities propagated alongside
    /// when `tangent` is given (see [`super::tangent`]; its `valid` flag says whether they
    /// could be). The nominal simulation is the same either way.
    pub(crate) fn simulate_with(
        &self,
        ws: &mut SimWorkspace,
        q0: &[f64],
        qd0: &[f64],
        out: &mut SimOutput,
        mut tangent: Option<&mut super::tangent::Tangent>,
    ) {
        let nf = self.inputs.n_frames();
        let sub = self.settings.substeps;
        out.reset_evidence();
        ws.last_conic = None;
        if let Some(step) = ws.conic.as_mut() {
            step.restart();
        }
        ws.yq.copy_from_slice(q0);
        ws.yqd.copy_from_slice(qd0);
        if let Some(t) = tangent.as_deref_mut() {
            t.start(self, nf);
        }
        let time = &self.inputs.time;
        for k in 0..nf - 1 {
            let h = (time[k + 1] - time[k]) / sub as f64;
            for s in 0..sub {
                self.rk4_substep(ws, out, k, s, h, tangent.as_deref_mut());
            }
            if self.diverged(ws) {
                out.diverged_at = Some(k + 1);
                self.hold_frame(out, k);
                return;
            }
        }
        self.record(ws, out, nf - 1, nf - 2, 1.0);
        if let Some(t) = tangent {
            t.record_frame(nf - 1);
        }
    }

    /// Substep `s` (of `settings.substeps`, length `h`) of interval `k`: the four RK4 stages
    /// from (`ws.yq`, `ws.yqd`), which it advances; the first stage of substep 0 is frame
    /// `k`'s output. The tangent, when given, follows each stage.
    fn rk4_substep(
        &self,
        ws: &mut SimWorkspace,
        out: &mut SimOutput,
        k: usize,
        s: usize,
        h: f64,
        mut tangent: Option<&mut super::tangent::Tangent>,
    ) {
        let nq = self.model.nq();
        let sub = self.settings.substeps;
        let tau0 = s as f64 / sub as f64;
        let dtau = 1.0 / sub as f64;
        if s == 0 {
            // Stage 1 at a frame time doubles as that frame's output.
            self.record(ws, out, k, k, 0.0);
        } else {
            let (q, qd) = (std::mem::take(&mut ws.yq), std::mem::take(&mut ws.yqd));
            let mut a = std::mem::take(&mut ws.kqd[0]);
            self.accelerations(ws, k, tau0, &q, &qd, &mut a);
            ws.yq = q;
            ws.yqd = qd;
            ws.kqd[0] = a;
        }
        if let Some(t) = tangent.as_deref_mut() {
            if s == 0 {
                t.record_frame(k);
            }
            t.stage(self, ws, 0, h, false);
        }
        ws.kq[0].copy_from_slice(&ws.yqd);
        for stage in 1..4 {
            let (c, dt) = if stage == 3 {
                (1.0, dtau)
            } else {
                (0.5, 0.5 * dtau)
            };
            for i in 0..nq {
                ws.tq[i] = ws.yq[i] + c * h * ws.kq[stage - 1][i];
                ws.tqd[i] = ws.yqd[i] + c * h * ws.kqd[stage - 1][i];
            }
            ws.kq[stage].copy_from_slice(&ws.tqd);
            let (tq, tqd) = (std::mem::take(&mut ws.tq), std::mem::take(&mut ws.tqd));
            let mut a = std::mem::take(&mut ws.kqd[stage]);
            self.accelerations(ws, k, tau0 + dt, &tq, &tqd, &mut a);
            ws.tq = tq;
            ws.tqd = tqd;
            ws.kqd[stage] = a;
            if let Some(t) = tangent.as_deref_mut() {
                t.stage(self, ws, stage, c * h, true);
            }
        }
        for i in 0..nq {
            ws.yq[i] +=
                h / 6.0 * (ws.kq[0][i] + 2.0 * ws.kq[1][i] + 2.0 * ws.kq[2][i] + ws.kq[3][i]);
            ws.yqd[i] +=
                h / 6.0 * (ws.kqd[0][i] + 2.0 * ws.kqd[1][i] + 2.0 * ws.kqd[2][i] + ws.kqd[3][i]);
        }
        if let Some(t) = tangent {
            t.advance(h);
        }
    }

    /// Whether the state (`ws.yq`, `ws.yqd`) has left the finite numbers or
    /// `settings.divergence_bound`.
    fn diverged(&self, ws: &SimWorkspace) -> bool {
        let bound = self.settings.divergence_bound;
        ws.yq
            .iter()
            .chain(ws.yqd.iter())
            .any(|v| !v.is_finite() || v.abs() > bound)
    }

    /// Frames after `k` repeat frame `k`'s state (the last good one), so that the output of
    /// a diverged simulation stays finite.
    fn hold_frame(&self, out: &mut SimOutput, k: usize) {
        let nq = self.model.nq();
        for f in k + 1..self.inputs.n_frames() {
            let (src, dst) = (k * nq, f * nq);
            out.q.copy_within(src..src + nq, dst);
            out.qd.copy_within(src..src + nq, dst);
            out.qdd.copy_within(src..src + nq, dst);
        }
    }
}
