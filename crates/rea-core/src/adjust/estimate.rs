//! Bounded, regularised least squares of the inertial corrections (see [`super`]).
//!
//! Unknowns `x`: one mass factor `α_g` per segment group (every segment of the group has
//! mass `α_g m`, the same centre of mass and inertia `α_g I_c`: a scaled copy, as RRA
//! distributes its mass change and OpenSim's Scale tool preserves the mass distribution) and
//! the centre of mass `c_s` (segment frame, inertia about the centre of mass kept) of the
//! chosen segments. Per frame `k`, the standard pipeline's residual is
//! `r_k(x) = W (Σ_s Y_s,k π_s(x) − w_k)` (moments about the base segment's origin; reported
//! before and after). The fit uses its integral (momentum) form instead (`integral_frames`):
//! per interval `j` of `T` (three periods of the kinematic cutoff), the mean of `r` over the
//! interval written without accelerations, `r̄_j(x) = W (Σ_s (ΔH_s,j / T + Ḡ_s,j) π_s(x) −
//! w̄_j)`, and
//!
//! ```text
//!   min_x  Σ_j |r̄_j(x)|² / σ²  +  Σ_j ((x_j − x0_j) / sd_j)²   subject to  lo ≤ x ≤ hi
//! ```
//!
//! Why: the accelerations of filtered noisy kinematics carry their noise into the regressor
//! and into the residual at once (errors in the variables), which biases least squares and
//! does not average out over more frames. Measured on the synthetic wrong torso at 6 mm
//! marker noise: the anterior torso COM 23-35 mm off with the acceleration form, 29 mm over 8
//! pooled cycles; the noisy accelerations alone in noise-free observations reproduced it,
//! the noisy coordinates or speeds did not. In the integral form the noise enters through the
//! speeds at the interval's ends, and its bias falls as `1/T²` (1.9 mm at three cutoff
//! periods; docs/subject01.md, "Model adjustment"). Identifying parameters from the
//! integrated equations of motion to avoid accelerations is the idea of the energy model of
//! robot identification (Gautier M., Khalil W. 1988, "On the identification of the inertial
//! parameters of robots", Proc. 27th IEEE CDC), applied here to the whole-body momentum.
//!
//! solved by Gauss–Newton (`π_s` is bilinear in `α` and `c`: a few iterations) with a
//! box-constrained quadratic step (active set). `σ²` is the residual variance, estimated
//! from the fit. The fit weighs the rows as independent, so the prior only regularises
//! what the data leave open: measured on the synthetic wrong torso without noise (one
//! cycle), weighting the rows by the interval length in the fit left the anterior torso COM
//! 2.1 mm off (the prior pulling toward the wrong model), the unweighted fit 0.3 mm.
//!
//! The rows are not independent: the intervals overlap and the filtered kinematics are
//! correlated over `rate / (2 f_c)` frames. The standard errors are therefore a
//! heteroskedasticity- and autocorrelation-consistent (HAC) sandwich of the MAP estimate
//! (Newey & West 1987, Bartlett kernel, bandwidth the interval length plus the correlation
//! length: [`sandwich`]), divided by the kernel's fixed-b mean (Kiefer & Vogelsang 2005,
//! [`fixed_b_mean`]): a window holds few bandwidths of rows (one gait cycle about one, half
//! a cycle less than one), and the residuals of a fit sum to zero against its regressors,
//! so the plain HAC is biased low there. Checked by Monte-Carlo (tests/rust/adjust.rs,
//! `standard_errors_match_the_spread_over_noise_seeds`; 6 mm marker noise, the RMS reported
//! SE over the seeds' SD of the estimate; docs/subject01.md, "Standard errors"): total mass,
//! torso COM x, z over 32 seeds, one cycle 1.81, 1.32, 1.65; half cycles 1.74, 0.92, 0.91;
//! quarter cycles 0.92, 0.77, 0.73; 8 cycles pooled 1.14, 1.05, 1.05 (the plain HAC: 1.06,
//! 0.77, 0.97; 0.90, 0.47, 0.47; 0.42, 0.35, 0.33; 1.07, 0.99, 0.99). The mass SE is
//! conservative by about 1.7 (the vertical force's noise enters only through the momentum at
//! the intervals' ends, which the fixed-b mean, derived for noise correlated over less than
//! the bandwidth, does not describe). The posterior SD used before the HAC, with `σ²`
//! inflated by the interval length, was 13.9 mm for the torso COM x against a spread of 1.5
//! mm: overlapping intervals share the noise of their ends with opposite signs (`ΔH` of one
//! interval starts where another's ends), which cancels in the sum that the estimate is. A
//! short window's SE is itself uncertain (one cycle, torso COM x: 0.6-2.7 seed SDs over the
//! seeds), and below one period of the kinematic cutoff (`2 rate / (2 f_c)` frames: about
//! one independent sample of the filtered noise) there is no honest SE at all
//! ([`Estimate::se_reliable`]). The SEs cover the noise, not biases: the pipeline's IK and
//! filtering leave the total mass 0.04 kg short without noise.

use nalgebra::{DMatrix, DVector, SymmetricEigen};

use super::regressor::{
    N_PARAMS, SegmentRegressor, apply, segment_momentum_regressors, segment_regressors,
};
use crate::data::Data;
use crate::error::{Error, Result};
use crate::model::{Model, SegmentId};
use crate::spatial::{Mat3, Vec3};

/// Fewest correlation lengths `rate / (2 f_c)` of frames (2: one period of the kinematic
/// filter's cutoff) for standard errors that mean anything ([`Estimate::se_reliable`]).
/// Measured (tests/rust/adjust.rs, 32 noise seeds at 6 mm, 120 Hz, 6 Hz): 16 frames (1.6
/// lengths) gave RMS SE / seed SD 0.92, 1.08, 0.93 (total mass, torso COM x, z) but single
/// windows' SEs from 0.1 to 3.2 seed SDs; 8 frames (0.8) gave 0.46 for the mass.
pub const MIN_CORRELATION_LENGTHS: f64 = 2.0;

/// What the estimator is asked for (built by [`super::AdjustSettings::problem`]).
#[derive(Clone, Debug)]
pub struct Problem {
    /// Segment groups whose masses scale together, with a name each.
    pub groups: Vec<(String, Vec<SegmentId>)>,
    /// Segments whose centre of mass is estimated.
    pub coms: Vec<SegmentId>,
    /// Which components (segment axes x, y, z) of those are unknowns; the others are held
    /// at the model's value (bounds of zero width).
    pub com_axes: [bool; 3],
    /// Bounds of the mass factors.
    pub mass_bounds: [f64; 2],
    /// Prior SD of the mass factors (relative).
    pub mass_prior_sd: f64,
    /// Largest distance of an estimated centre of mass from the model's, per axis, m.
    pub com_bound: f64,
    /// Prior SD of the centre of mass, per axis, m.
    pub com_prior_sd: f64,
    /// Row weights: 1 / force scale (N), 1 / moment scale (N m).
    pub force_scale: f64,
    pub moment_scale: f64,
}

/// The observations: states of the frames used and the measured reactions (any number of
/// trials, concatenated).
#[derive(Clone, Debug, Default)]
pub struct Observations {
    /// (n x nq) coordinates, speeds, accelerations (rad, m; /s; /s²).
    pub q: Vec<f64>,
    pub qd: Vec<f64>,
    pub qdd: Vec<f64>,
    /// (n) total measured reaction: force (N) then moment about the world origin (N m),
    /// world axes.
    pub wrench: Vec<[f64; 6]>,
    /// Frames per independent sample (>= 1): the sampling rate over twice the kinematic
    /// filter's cutoff.
    pub correlation_frames: f64,
    /// (n) time of each frame, s: uniform within a trial.
    pub time: Vec<f64>,
    /// First frame of each trial after the first ([`Observations::append`]): frames on either
    /// side of a start are not one continuous motion.
    pub trial_starts: Vec<usize>,
}

impl Observations {
    pub fn n_frames(&self) -> usize {
        self.wrench.len()
    }
    /// Appends another trial's frames.
    pub fn append(&mut self, other: Observations) {
        let (n0, n1) = (self.n_frames() as f64, other.n_frames() as f64);
        self.correlation_frames = if n0 + n1 > 0.0 {
            (self.correlation_frames * n0 + other.correlation_frames * n1) / (n0 + n1)
        } else {
            1.0
        };
        let n = self.n_frames();
        if n > 0 {
            self.trial_starts.push(n);
        }
        self.trial_starts
            .extend(other.trial_starts.iter().map(|k| k + n));
        self.q.extend(other.q);
        self.qd.extend(other.qd);
        self.qdd.extend(other.qdd);
        self.wrench.extend(other.wrench);
        self.time.extend(other.time);
    }
}

/// One estimated unknown.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Parameter {
    /// `mass_factor[<group>]` or `com_<x|y|z>[<segment>]`.
    pub name: String,
    pub prior: f64,
    pub value: f64,
    /// Standard error (square root of the HAC sandwich variance, [`sandwich`]).
    pub se: f64,
    pub bounds: [f64; 2],
    pub at_bound: bool,
}

/// A parameter combination the data do not determine better than the prior.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Combination {
    /// Singular value of the whitened regressor along it (< 1: the prior dominates).
    pub singular_value: f64,
    /// Unit direction in prior-SD units, entries above 0.1 in magnitude, by name.
    pub combination: Vec<(String, f64)>,
}

/// The estimate and its diagnostics.
#[derive(Clone, Debug)]
pub struct Estimate {
    pub problem: Problem,
    pub parameters: Vec<Parameter>,
    /// Sampling covariance of the parameters (HAC sandwich, [`sandwich`]).
    pub covariance: DMatrix<f64>,
    /// Singular values of the whitened regressor (rows / σ, columns × prior SD), descending.
    pub singular_values: Vec<f64>,
    pub unidentifiable: Vec<Combination>,
    /// (n) residual of the standard pipeline, world axes, moments about the base origin,
    /// with the model's parameters and with the estimate.
    pub residual_before: Vec<[f64; 6]>,
    pub residual_after: Vec<[f64; 6]>,
    pub iterations: usize,
    /// Residual SD per weighted row at the estimate (before the correlation inflation).
    pub sigma: f64,
    /// Frames per interval of the integral form the fit used, or `None` when it used the
    /// acceleration form (no continuous run of 5 frames).
    pub interval_frames: Option<usize>,
    /// Bandwidth (rows) of the standard errors' HAC sandwich ([`sandwich`]).
    pub se_bandwidth_rows: usize,
    /// `b = (bandwidth + 1) / rows` of the fit, and the Bartlett kernel's fixed-b mean at it
    /// ([`fixed_b_mean`]), which the sandwich's meat is divided by.
    pub se_fixed_b: f64,
    pub se_fixed_b_mean: f64,
    /// Frames over the kinematics' correlation length `rate / (2 f_c)`: how many
    /// (roughly) independent samples of the filtered noise the observations hold.
    pub se_correlation_lengths: f64,
    /// Whether the SEs mean anything: false below [`MIN_CORRELATION_LENGTHS`]
    /// correlation lengths (one period of the kinematic cutoff).
    pub se_reliable: bool,
    /// The sandwich variance over the variance with independent rows (Kish's design
    /// effect, averaged over the unknowns in prior-SD units).
    pub design_effect: f64,
    /// Weighted residual sum of squares of the rows fitted, at the model's parameters and at
    /// the estimate.
    pub fit_rss: [f64; 2],
}

/// Rows of the fit (frames of the acceleration form or intervals of the integral form):
/// regressors shifted to the base origin.
struct Frames {
    /// (n_rows x n_segments) regressor of each segment.
    y: Vec<SegmentRegressor>,
    /// (n_rows) measured wrench.
    w: Vec<[f64; 6]>,
    ns: usize,
    /// (n_rows) index of the continuous run ([`continuous_pairs`]) each row belongs to:
    /// rows of different runs are independent in the standard errors' sandwich.
    run: Vec<usize>,
}

fn shift(v: &mut [f64; 6], p: &Vec3) {
    let f = Vec3::new(v[0], v[1], v[2]);
    let m = Vec3::new(v[3], v[4], v[5]) - p.cross(&f);
    v[3] = m.x;
    v[4] = m.y;
    v[5] = m.z;
}

/// The base segment's origin (world) at the state last passed to the kinematics.
fn base_origin(model: &Model, data: &Data) -> Vec3 {
    let (node, node_from_segment) = model.segment_node[model.base_segment().0];
    data.node_world[node].compose(&node_from_segment).trans
}

/// Moves the moment rows of every column of `y` to the point `p` (`M_p = M_o − p × F`).
fn shift_columns(y: &mut SegmentRegressor, p: &Vec3) {
    for j in 0..N_PARAMS {
        let mut col = [0.0; 6];
        for i in 0..6 {
            col[i] = y[i][j];
        }
        shift(&mut col, p);
        for i in 3..6 {
            y[i][j] = col[i];
        }
    }
}

fn check_shapes(model: &Model, obs: &Observations) -> Result<()> {
    let nq = model.nq();
    let n = obs.n_frames();
    for (what, v) in [("q", &obs.q), ("qd", &obs.qd), ("qdd", &obs.qdd)] {
        if v.len() != n * nq {
            return Err(Error::shape(
                format!("model adjustment {what}"),
                format!("{n} frames x {nq} coordinates"),
                v.len(),
            ));
        }
    }
    if obs.time.len() != n {
        return Err(Error::shape(
            "model adjustment time",
            format!("{n} frames"),
            obs.time.len(),
        ));
    }
    if let Some(k) = obs.trial_starts.iter().find(|k| **k == 0 || **k >= n) {
        return Err(Error::invalid(
            "model adjustment trial_starts",
            format!("frames 1..{n}"),
            k.to_string(),
        ));
    }
    Ok(())
}

/// The acceleration form: per frame, the regressor of the ground's wrench and the measured
/// wrench, moments about the base segment's origin of that frame. Used for the residuals
/// that are reported (the standard pipeline's, frame by frame).
fn regressor_frames(model: &Model, obs: &Observations) -> Result<Frames> {
    check_shapes(model, obs)?;
    let nq = model.nq();
    let n = obs.n_frames();
    let ns = model.n_segments();
    let mut data = Data::new(model);
    let mut y = vec![[[0.0; N_PARAMS]; 6]; n * ns];
    let mut w = obs.wrench.clone();
    for k in 0..n {
        let r = k * nq..(k + 1) * nq;
        let yk = &mut y[k * ns..(k + 1) * ns];
        segment_regressors(
            model,
            &mut data,
            &obs.q[r.clone()],
            &obs.qd[r.clone()],
            &obs.qdd[r],
            yk,
        );
        let p = base_origin(model, &data);
        yk.iter_mut().for_each(|ys| shift_columns(ys, &p));
        shift(&mut w[k], &p);
    }
    let mut run = vec![0; n];
    for (k, c) in continuous_pairs(obs).iter().enumerate() {
        run[k + 1] = run[k] + usize::from(!c);
    }
    Ok(Frames { y, w, ns, run })
}

/// Per pair of consecutive frames, whether they belong to one continuous motion: the same
/// trial ([`Observations::trial_starts`]) and a time step within 1 % of the trial's first
/// (a gap in the frames is a break).
fn continuous_pairs(obs: &Observations) -> Vec<bool> {
    let n = obs.n_frames();
    let mut out = vec![false; n.saturating_sub(1)];
    let mut step = f64::NAN;
    for (k, c) in out.iter_mut().enumerate() {
        if k == 0 || obs.trial_starts.contains(&k) {
            step = f64::NAN;
        }
        if obs.trial_starts.contains(&(k + 1)) {
            continue;
        }
        let dt = obs.time[k + 1] - obs.time[k];
        if step.is_nan() {
            step = dt;
        }
        *c = dt > 0.0 && (dt - step).abs() <= 0.01 * step;
    }
    out
}

/// Frames per interval of the integral form: three periods of the kinematic filter's
/// cutoff (`3 rate / f_c = 6` correlation lengths; 0.5 s at 6 Hz), at most half the
/// longest continuous run, at least 2, even (Simpson's rule).
fn interval_frames(obs: &Observations, longest_run: usize) -> usize {
    let len = (6.0 * obs.correlation_frames.max(1.0)).round() as usize;
    (len.min(longest_run / 2) / 2 * 2).max(2)
}

/// The integral (momentum) form of the whole-body equations, which needs no accelerations:
/// over an interval `[t0, t1]` of `L` frames, `Σ_s (ΔH_s / T + mean G_s) π_s = mean w`
/// (`T = t1 − t0`, means by Simpson's rule, `H_s`, `G_s` of
/// [`segment_momentum_regressors`]), one interval starting at every frame of each
/// continuous run ([`continuous_pairs`]); moments about the base segment's origin at the
/// interval's middle frame (a fixed point over the interval). Returns the rows and `L`, or
/// `None` when no run has `L + 1` frames.
fn integral_frames(model: &Model, obs: &Observations) -> Result<Option<(Frames, usize)>> {
    check_shapes(model, obs)?;
    let n = obs.n_frames();
    let ns = model.n_segments();
    let continuous = continuous_pairs(obs);
    let longest_run = longest_continuous_run(&continuous);
    if longest_run < 5 {
        return Ok(None);
    }
    let len = interval_frames(obs, longest_run);
    let mom = frame_momenta(model, obs);
    let mut out = Frames {
        y: Vec::new(),
        w: Vec::new(),
        ns,
        run: Vec::new(),
    };
    let mut start = 0;
    let mut run_index = 0;
    while start < n {
        let mut end = start;
        while end + 1 < n && continuous[end] {
            end += 1;
        }
        // Run start..=end.
        for k0 in start..(end + 1).saturating_sub(len) {
            push_interval(&mom, obs, k0, len, &mut out);
            out.run.push(run_index);
        }
        run_index += 1;
        start = end + 1;
    }
    if out.w.is_empty() {
        return Ok(None);
    }
    Ok(Some((out, len)))
}

/// Frames of the longest run of `continuous` pairs ([`continuous_pairs`]).
fn longest_continuous_run(continuous: &[bool]) -> usize {
    let mut longest_run = 0;
    let mut run = 1;
    for &c in continuous {
        run = if c { run + 1 } else { 1 };
        longest_run = longest_run.max(run);
    }
    longest_run
}

/// Per frame: the momentum and gravity regressors of every segment
/// ([`segment_momentum_regressors`]; `h`, `g` are `n_frames x n_segments`) and the base
/// segment's origin (world).
struct FrameMomenta {
    h: Vec<SegmentRegressor>,
    g: Vec<SegmentRegressor>,
    origin: Vec<Vec3>,
    ns: usize,
}

/// [`FrameMomenta`] of every frame of `obs` (shapes checked by the caller).
fn frame_momenta(model: &Model, obs: &Observations) -> FrameMomenta {
    let nq = model.nq();
    let n = obs.n_frames();
    let ns = model.n_segments();
    let mut data = Data::new(model);
    let zero = [[0.0; N_PARAMS]; 6];
    let (mut h, mut g) = (vec![zero; n * ns], vec![zero; n * ns]);
    let mut origin = vec![Vec3::zeros(); n];
    for k in 0..n {
        let r = k * nq..(k + 1) * nq;
        segment_momentum_regressors(
            model,
            &mut data,
            &obs.q[r.clone()],
            &obs.qd[r],
            &mut h[k * ns..(k + 1) * ns],
            &mut g[k * ns..(k + 1) * ns],
        );
        origin[k] = base_origin(model, &data);
    }
    FrameMomenta { h, g, origin, ns }
}

/// Simpson's weight of frame `k` in the mean over frames `k0..=k0 + len` (`len` even).
/// Simpson's rule: the trapezoid's O(dt²) error of the reaction's mean left the torso mass
/// factor 3e-3 off on exact synthetic kinematics.
fn simpson_weight(k: usize, k0: usize, len: usize) -> f64 {
    let w = if k == k0 || k == k0 + len {
        1.0
    } else if (k - k0) % 2 == 1 {
        4.0
    } else {
        2.0
    };
    w / (3.0 * len as f64)
}

/// Appends to `out` the rows of the interval `k0..=k0 + len`: per segment
/// `ΔH_s / T + mean G_s`, and the mean measured wrench, moments about the base origin at
/// the interval's middle frame.
fn push_interval(mom: &FrameMomenta, obs: &Observations, k0: usize, len: usize, out: &mut Frames) {
    let ns = mom.ns;
    let k1 = k0 + len;
    let t = obs.time[k1] - obs.time[k0];
    let p = mom.origin[(k0 + k1) / 2];
    for s in 0..ns {
        let mut z = [[0.0; N_PARAMS]; 6];
        for i in 0..6 {
            for j in 0..N_PARAMS {
                z[i][j] = (mom.h[k1 * ns + s][i][j] - mom.h[k0 * ns + s][i][j]) / t;
            }
        }
        for k in k0..=k1 {
            let c = simpson_weight(k, k0, len);
            for i in 0..6 {
                for j in 0..N_PARAMS {
                    z[i][j] += c * mom.g[k * ns + s][i][j];
                }
            }
        }
        shift_columns(&mut z, &p);
        out.y.push(z);
    }
    let mut m = [0.0; 6];
    for k in k0..=k1 {
        let c = simpson_weight(k, k0, len);
        for i in 0..6 {
            m[i] += c * obs.wrench[k][i];
        }
    }
    shift(&mut m, &p);
    out.w.push(m);
}

/// Segment parameters of the current unknowns.
struct Layout {
    /// Per segment: its group (index into x) if any.
    group_of: Vec<Option<usize>>,
    /// Per segment: index in x of each estimated COM component.
    com_of: Vec<[Option<usize>; 3]>,
    n: usize,
}

fn base_parameters(model: &Model, s: usize, com: &Vec3) -> [f64; N_PARAMS] {
    let sg = &model.segments()[s];
    super::regressor::standard_parameters(sg.mass, com, &sg.inertia)
}

/// d π / d c_i at mass m (inertia about the centre of mass fixed).
fn dparam_dcom(m: f64, c: &Vec3, i: usize) -> [f64; N_PARAMS] {
    let mut e = Vec3::zeros();
    e[i] = 1.0;
    // I = I_c + m (cᵀc 1 − c cᵀ): d/dc_i = m (2 c_i 1 − e cᵀ − c eᵀ).
    let d: Mat3 = (Mat3::identity() * (2.0 * c[i]) - e * c.transpose() - c * e.transpose()) * m;
    let mut out = [0.0; N_PARAMS];
    out[1 + i] = m;
    out[4] = d[(0, 0)];
    out[5] = d[(1, 1)];
    out[6] = d[(2, 2)];
    out[7] = d[(0, 1)];
    out[8] = d[(0, 2)];
    out[9] = d[(1, 2)];
    out
}

fn segment_state(model: &Model, lay: &Layout, x: &[f64], s: usize) -> (f64, Vec3) {
    let alpha = lay.group_of[s].map_or(1.0, |g| x[g]);
    let mut com = model.segments()[s].com;
    for a in 0..3 {
        if let Some(i) = lay.com_of[s][a] {
            com[a] = x[i];
        }
    }
    (alpha, com)
}

/// Residual (unweighted) and the weighted Jacobian contribution of frame `k`.
fn frame_residual(
    model: &Model,
    fr: &Frames,
    lay: &Layout,
    x: &[f64],
    k: usize,
    jac: Option<&mut [[f64; 6]]>,
) -> [f64; 6] {
    let ns = fr.ns;
    let mut r = [0.0; 6];
    let mut jac = jac;
    if let Some(j) = jac.as_deref_mut() {
        j.iter_mut().for_each(|c| *c = [0.0; 6]);
    }
    for s in 0..ns {
        if model.segments()[s].mass <= 0.0 {
            continue;
        }
        let y = &fr.y[k * ns + s];
        let (alpha, com) = segment_state(model, lay, x, s);
        let base = base_parameters(model, s, &com);
        let wb = apply(y, &base);
        for i in 0..6 {
            r[i] += alpha * wb[i];
        }
        if let Some(j) = jac.as_deref_mut() {
            if let Some(g) = lay.group_of[s] {
                for i in 0..6 {
                    j[g][i] += wb[i];
                }
            }
            for a in 0..3 {
                if let Some(o) = lay.com_of[s][a] {
                    let d = apply(y, &dparam_dcom(model.segments()[s].mass, &com, a));
                    for i in 0..6 {
                        j[o][i] += alpha * d[i];
                    }
                }
            }
        }
    }
    for i in 0..6 {
        r[i] -= fr.w[k][i];
    }
    r
}

/// Minimises `½ δᵀ H δ − gᵀ δ` over `lo ≤ δ ≤ hi` (H positive definite) by an active set
/// on the bounds (Lawson & Hanson 1974 ch. 23, for boxes). Returns δ and which bound is
/// active per entry.
fn box_qp(h: &DMatrix<f64>, g: &DVector<f64>, lo: &[f64], hi: &[f64]) -> DVector<f64> {
    let n = g.len();
    let mut fixed: Vec<Option<f64>> = vec![None; n];
    let mut d = DVector::zeros(n);
    for _ in 0..(4 * n + 4) {
        let free: Vec<usize> = (0..n).filter(|&i| fixed[i].is_none()).collect();
        for i in 0..n {
            if let Some(v) = fixed[i] {
                d[i] = v;
            }
        }
        if !free.is_empty() {
            let hf = DMatrix::from_fn(free.len(), free.len(), |a, b| h[(free[a], free[b])]);
            let gf = DVector::from_fn(free.len(), |a, _| {
                let i = free[a];
                g[i] - (0..n)
                    .filter(|&j| fixed[j].is_some())
                    .map(|j| h[(i, j)] * d[j])
                    .sum::<f64>()
            });
            let sol = hf
                .clone()
                .cholesky()
                .map(|c| c.solve(&gf))
                .unwrap_or_else(|| hf.pseudo_inverse(1e-12).map(|p| p * &gf).unwrap_or(gf));
            for (a, &i) in free.iter().enumerate() {
                d[i] = sol[a];
            }
        }
        let mut changed = false;
        for i in 0..n {
            if fixed[i].is_none() {
                if d[i] < lo[i] {
                    fixed[i] = Some(lo[i]);
                    changed = true;
                } else if d[i] > hi[i] {
                    fixed[i] = Some(hi[i]);
                    changed = true;
                }
            }
        }
        if changed {
            continue;
        }
        // Release a bound whose multiplier has the wrong sign.
        let grad = h * &d - g;
        for i in 0..n {
            if let Some(v) = fixed[i] {
                let at_lo = v <= lo[i];
                if (at_lo && grad[i] < 0.0) || (!at_lo && grad[i] > 0.0) {
                    fixed[i] = None;
                    changed = true;
                }
            }
        }
        if !changed {
            break;
        }
    }
    d
}

/// The unknowns of a [`Problem`] in the order of `x`: names, prior means (`x0`, the model's
/// values), prior standard deviations and bounds.
struct Unknowns {
    names: Vec<String>,
    x0: Vec<f64>,
    sd: Vec<f64>,
    lo: Vec<f64>,
    hi: Vec<f64>,
}

/// Where each unknown of `problem` sits in `x` (mass factors of the groups first, then the
/// chosen COM components of each segment of `problem.coms`) and its prior and bounds.
fn unknowns(model: &Model, problem: &Problem) -> (Layout, Unknowns) {
    let ns = model.n_segments();
    let mut lay = Layout {
        group_of: vec![None; ns],
        com_of: vec![[None; 3]; ns],
        n: 0,
    };
    let mut names = Vec::new();
    let (mut x0, mut sd, mut lo, mut hi) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for (g, (name, members)) in problem.groups.iter().enumerate() {
        for s in members {
            lay.group_of[s.0] = Some(g);
        }
        names.push(format!("mass_factor[{name}]"));
        x0.push(1.0);
        sd.push(problem.mass_prior_sd);
        lo.push(problem.mass_bounds[0]);
        hi.push(problem.mass_bounds[1]);
    }
    for s in &problem.coms {
        let c = model.segments()[s.0].com;
        for (a, ax) in ["x", "y", "z"].iter().enumerate() {
            if !problem.com_axes[a] {
                continue;
            }
            lay.com_of[s.0][a] = Some(x0.len());
            names.push(format!("com_{ax}[{}]", model.segments()[s.0].name));
            x0.push(c[a]);
            sd.push(problem.com_prior_sd);
            lo.push(c[a] - problem.com_bound);
            hi.push(c[a] + problem.com_bound);
        }
    }
    lay.n = x0.len();
    let unknowns = Unknowns {
        names,
        x0,
        sd,
        lo,
        hi,
    };
    (lay, unknowns)
}

/// The weight of residual row `i` (0-2 force, 3-5 moment): one over its scale.
fn row_weight(problem: &Problem, i: usize) -> f64 {
    if i < 3 {
        1.0 / problem.force_scale
    } else {
        1.0 / problem.moment_scale
    }
}

/// What the frames, regressors and layout of one estimation are.
struct Fit<'a> {
    model: &'a Model,
    fr: &'a Frames,
    lay: &'a Layout,
    problem: &'a Problem,
    n_frames: usize,
}

impl Fit<'_> {
    /// The weighted residual sum of squares over all frames at `x`.
    fn rss(&self, x: &[f64]) -> f64 {
        (0..self.n_frames)
            .map(|k| {
                let r = frame_residual(self.model, self.fr, self.lay, x, k, None);
                (0..6)
                    .map(|i| (r[i] * row_weight(self.problem, i)).powi(2))
                    .sum::<f64>()
            })
            .sum()
    }

    /// The Gauss-Newton information matrix `H = Jᵀ W J` and gradient `g = -Jᵀ W r` of the
    /// weighted residuals at `x`; `jac` is the per-frame Jacobian workspace.
    fn normal_equations(&self, x: &[f64], jac: &mut [[f64; 6]]) -> (DMatrix<f64>, DVector<f64>) {
        let np = self.lay.n;
        let wrow = |i: usize| row_weight(self.problem, i);
        let mut h = DMatrix::<f64>::zeros(np, np);
        let mut g = DVector::<f64>::zeros(np);
        for k in 0..self.n_frames {
            let r = frame_residual(self.model, self.fr, self.lay, x, k, Some(&mut *jac));
            for a in 0..np {
                for i in 0..6 {
                    let wa = jac[a][i] * wrow(i) * wrow(i);
                    g[a] -= wa * r[i];
                    for b in a..np {
                        h[(a, b)] += wa * jac[b][i];
                    }
                }
            }
        }
        for a in 0..np {
            for b in 0..a {
                h[(a, b)] = h[(b, a)];
            }
        }
        (h, g)
    }

    /// Per row `j`, the score `g_j = J_jᵀ W² r_j` at `x` (`Σ_j g_j` is minus the gradient
    /// of half the weighted residual sum of squares).
    fn row_scores(&self, x: &[f64]) -> Vec<DVector<f64>> {
        let np = self.lay.n;
        let mut jac = vec![[0.0; 6]; np];
        (0..self.n_frames)
            .map(|k| {
                let r = frame_residual(self.model, self.fr, self.lay, x, k, Some(&mut jac));
                DVector::from_fn(np, |a, _| {
                    (0..6)
                        .map(|i| jac[a][i] * row_weight(self.problem, i).powi(2) * r[i])
                        .sum::<f64>()
                })
            })
            .collect()
    }

    /// The residual of every frame at `x`.
    fn residuals(&self, x: &[f64]) -> Vec<[f64; 6]> {
        (0..self.n_frames)
            .map(|k| frame_residual(self.model, self.fr, self.lay, x, k, None))
            .collect()
    }
}

/// The maximum a-posteriori fit: bounded Gauss-Newton steps (at most 30) with the prior,
/// in up to three rounds that re-estimate the residual variance `sigma2` from the fit.
/// Returns `x`, `sigma2` and the number of steps.
fn fit_map(fit: &Fit, u: &Unknowns, dof: f64) -> (Vec<f64>, f64, usize) {
    let np = fit.lay.n;
    let Unknowns { x0, sd, lo, hi, .. } = u;
    let mut x = x0.clone();
    let mut sigma2 = (fit.rss(&x) / dof).max(1e-24);
    let mut iterations = 0;
    let mut jac = vec![[0.0; 6]; np];
    for round in 0..3 {
        for _ in 0..30 {
            iterations += 1;
            let (h, g) = fit.normal_equations(&x, &mut jac);
            // The fit weighs the rows as independent (the prior only regularises what
            // the data leave open); the standard errors ([`sandwich`]) count the
            // correlation.
            let s2 = sigma2;
            let mut hh = h / s2;
            let mut gg = g / s2;
            for a in 0..np {
                hh[(a, a)] += 1.0 / (sd[a] * sd[a]);
                gg[a] -= (x[a] - x0[a]) / (sd[a] * sd[a]);
            }
            let dlo: Vec<f64> = (0..np).map(|a| lo[a] - x[a]).collect();
            let dhi: Vec<f64> = (0..np).map(|a| hi[a] - x[a]).collect();
            let d = box_qp(&hh, &gg, &dlo, &dhi);
            for a in 0..np {
                x[a] = (x[a] + d[a]).clamp(lo[a], hi[a]);
            }
            let small = (0..np).all(|a| d[a].abs() <= 1e-12 * sd[a].max(1e-300) * 1e3);
            if small {
                break;
            }
        }
        let new = (fit.rss(&x) / dof).max(1e-24);
        let done = round > 0 && (new / sigma2 - 1.0).abs() < 1e-3;
        sigma2 = new;
        if done {
            break;
        }
    }
    (x, sigma2, iterations)
}

/// The singular values of the prior-whitened information `hdata` (scaled by one over `s2`),
/// largest first, and the combinations of unknowns (components above 0.1) whose singular
/// value is below 1: the data tell less about them than the prior.
fn identifiability(hdata: &DMatrix<f64>, u: &Unknowns, s2: f64) -> (Vec<f64>, Vec<Combination>) {
    let np = u.sd.len();
    let sd = &u.sd;
    let white = DMatrix::from_fn(np, np, |a, b| hdata[(a, b)] * sd[a] * sd[b] / s2);
    let eig = SymmetricEigen::new(white);
    let mut order: Vec<usize> = (0..np).collect();
    order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
    let singular_values: Vec<f64> = order
        .iter()
        .map(|&i| eig.eigenvalues[i].max(0.0).sqrt())
        .collect();
    let unidentifiable = order
        .iter()
        .filter(|&&i| eig.eigenvalues[i].max(0.0).sqrt() < 1.0)
        .map(|&i| Combination {
            singular_value: eig.eigenvalues[i].max(0.0).sqrt(),
            combination: (0..np)
                .filter(|&a| eig.eigenvectors[(a, i)].abs() > 0.1)
                .map(|a| (u.names[a].clone(), eig.eigenvectors[(a, i)]))
                .collect(),
        })
        .collect();
    (singular_values, unidentifiable)
}

/// Estimates the unknowns of `problem` from `obs` (see the module docs).
pub fn estimate(model: &Model, obs: &Observations, problem: &Problem) -> Result<Estimate> {
    let n = obs.n_frames();
    if n < 2 {
        return Err(Error::invalid(
            "model adjustment frames",
            "at least 2 frames with kinematics and reactions",
            n,
        ));
    }
    let (lay, u) = unknowns(model, problem);
    let np = lay.n;
    let frames = regressor_frames(model, obs)?;
    let integral = integral_frames(model, obs)?;
    let corr = obs.correlation_frames.max(1.0).ceil() as usize;
    // The fit: the integral form when the observations have an interval's worth of
    // continuous frames, else the acceleration form. The sandwich's bandwidth: rows whose
    // intervals overlap (`L`) or whose filtered kinematics are correlated (`corr`).
    let (rows, bandwidth) = match &integral {
        Some((fr, len)) => (fr, len + corr),
        None => (&frames, corr),
    };
    let n_rows = rows.w.len();
    let fit = Fit {
        model,
        fr: rows,
        lay: &lay,
        problem,
        n_frames: n_rows,
    };
    let dof = ((6 * n_rows) as f64 - np as f64).max(1.0);
    let (x, sigma2, iterations) = fit_map(&fit, &u, dof);
    let sw = sandwich(&fit, &u, &x, sigma2, bandwidth)?;
    let se_correlation_lengths = n as f64 / obs.correlation_frames.max(1.0);
    let (singular_values, unidentifiable) =
        identifiability(&sw.information, &u, (sigma2 * sw.design_effect).max(1e-24));
    // The reported residuals are the standard pipeline's, frame by frame.
    let report = Fit {
        fr: &frames,
        n_frames: n,
        ..fit
    };
    let Unknowns { x0, lo, hi, .. } = &u;
    let tol = |a: usize| 1e-9 * (hi[a] - lo[a]).abs().max(1e-12);
    let parameters = (0..np)
        .map(|a| Parameter {
            name: u.names[a].clone(),
            prior: x0[a],
            value: x[a],
            se: sw.covariance[(a, a)].max(0.0).sqrt(),
            bounds: [lo[a], hi[a]],
            at_bound: x[a] <= lo[a] + tol(a) || x[a] >= hi[a] - tol(a),
        })
        .collect();
    Ok(Estimate {
        problem: problem.clone(),
        parameters,
        covariance: sw.covariance,
        singular_values,
        unidentifiable,
        residual_before: report.residuals(x0),
        residual_after: report.residuals(&x),
        iterations,
        sigma: sigma2.sqrt(),
        interval_frames: integral.as_ref().map(|(_, len)| *len),
        se_bandwidth_rows: bandwidth,
        se_fixed_b: sw.fixed_b,
        se_fixed_b_mean: sw.fixed_b_mean,
        se_correlation_lengths,
        se_reliable: se_correlation_lengths >= MIN_CORRELATION_LENGTHS,
        design_effect: sw.design_effect,
        fit_rss: [fit.rss(x0), fit.rss(&x)],
    })
}

/// The sampling covariance of the estimate and what the identifiability needs.
struct Sandwich {
    /// (np x np) `A⁻¹ S A⁻¹` (see [`sandwich`]).
    covariance: DMatrix<f64>,
    /// (np x np) the data's information `H = Jᵀ W² J` at the estimate.
    information: DMatrix<f64>,
    /// Ratio of the sandwich variance to the variance the same fit would have with
    /// independent rows of variance `σ²` (Kish's design effect), averaged over the unknowns
    /// in prior-SD units; 1 when that variance is zero.
    design_effect: f64,
    /// `b` and the fixed-b mean the meat was divided by ([`fixed_b_mean`]).
    fixed_b: f64,
    fixed_b_mean: f64,
}

/// The mean of the Bartlett-kernel HAC estimate over the long-run variance it estimates
/// when the kernel reaches `b` times the sample (Kiefer N.M., Vogelsang T.J. 2005, "A new
/// asymptotic theory for heteroskedasticity-autocorrelation robust tests", *Econometric
/// Theory* 21(6):1130-1164, fixed-b asymptotics: the estimate's limit is a functional of a
/// Brownian bridge, because the residuals of the fit sum to zero against the regressors):
/// `1 − b + b²/3` for `b <= 1`, `1 / (3b)` beyond (the kernel then spans the whole sample).
/// Kernel `k(l) = 1 − l / M` with `M = b × rows`; here `M` = bandwidth + 1. Checked by
/// Monte-Carlo on white noise (`fixed_b_mean_is_the_bartlett_hac_mean_on_white_noise`).
pub fn fixed_b_mean(b: f64) -> f64 {
    if b <= 1.0 {
        1.0 - b + b * b / 3.0
    } else {
        1.0 / (3.0 * b)
    }
}

/// The heteroskedasticity- and autocorrelation-consistent (HAC) sandwich covariance of the
/// bounded MAP estimate `x` (White H. 1980, *Econometrica* 48(4):817-838; Newey W.K., West
/// K.D. 1987, "A simple, positive semi-definite, heteroskedasticity and autocorrelation
/// consistent covariance matrix", *Econometrica* 55(3):703-708):
///
/// ```text
///   V = A⁻¹ S A⁻¹,   A = H + σ² P,   S = Σ_j Σ_l k(|j − l|) g_j g_lᵀ
/// ```
///
/// with the rows' scores `g_j = J_jᵀ W² r_j(x)` ([`Fit::row_scores`]), `H = Σ_j J_jᵀ W² J_j`,
/// the prior precision `P = diag(1 / sd²)` (the MAP's linearisation: `x̂ − x* =
/// A⁻¹ (Σ_j g_j + σ² P (x0 − x*))`, so the prior shrinks the sampling variance where the
/// data are weak), and the Bartlett kernel `k(l) = 1 − l / (B + 1)` for two rows of one
/// continuous run `l <= B` rows apart, 0 otherwise; `S` divided by the kernel's fixed-b mean
/// [`fixed_b_mean`] at `b = (B + 1) / rows` (all rows of all runs: the residuals sum to zero
/// against the regressors over the whole fit, not per run). Bandwidth `B` (`bandwidth`): the lags over which two rows share noise,
/// i.e. the interval length `L` of the integral form (overlapping intervals: Hansen L.P.,
/// Hodrick R.J. 1980, *J. Polit. Econ.* 88(5):829-853, whose errors are MA(L − 1)) plus the
/// filtered kinematics' correlation `rate / (2 f_c)`. Bounds: the estimate is taken as
/// interior (a parameter at its bound is flagged `at_bound`; its SE is that of the fit
/// without the bound, an upper bound on how much it moves). Rows scored at `x` by the
/// fit's Jacobian; the prior's `σ²` is the fit's.
fn sandwich(fit: &Fit, u: &Unknowns, x: &[f64], sigma2: f64, bandwidth: usize) -> Result<Sandwich> {
    let np = fit.lay.n;
    let mut jac = vec![[0.0; 6]; np];
    let (h, _) = fit.normal_equations(x, &mut jac);
    let mut a = h.clone();
    for i in 0..np {
        a[(i, i)] += sigma2 / (u.sd[i] * u.sd[i]);
    }
    let a_inv = a.try_inverse().ok_or_else(|| Error::Numerical {
        what: "model adjustment".into(),
        msg: "the posterior information matrix is singular".into(),
    })?;
    let scores = fit.row_scores(x);
    let fixed_b = (bandwidth as f64 + 1.0) / scores.len().max(1) as f64;
    let fixed_b_mean = fixed_b_mean(fixed_b);
    let s = long_run_covariance(&scores, &fit.fr.run, bandwidth, np) / fixed_b_mean;
    let v = &a_inv * s * &a_inv;
    let covariance = (&v + v.transpose()) * 0.5;
    let iid = &a_inv * (&h * sigma2) * &a_inv;
    let in_prior_units = |m: &DMatrix<f64>| {
        (0..np)
            .map(|i| m[(i, i)] / (u.sd[i] * u.sd[i]))
            .sum::<f64>()
    };
    let (num, den) = (in_prior_units(&covariance), in_prior_units(&iid));
    let design_effect = if den > 0.0 && num.is_finite() {
        num / den
    } else {
        1.0
    };
    Ok(Sandwich {
        covariance,
        information: h,
        design_effect,
        fixed_b,
        fixed_b_mean,
    })
}

/// `S = Σ_j Σ_l k(|j − l|) g_j g_lᵀ` of [`sandwich`] (Bartlett kernel of bandwidth
/// `bandwidth`, rows of different runs uncorrelated): positive semi-definite for any
/// scores (Newey & West 1987).
fn long_run_covariance(
    scores: &[DVector<f64>],
    run: &[usize],
    bandwidth: usize,
    np: usize,
) -> DMatrix<f64> {
    let m = scores.len();
    let mut s = DMatrix::<f64>::zeros(np, np);
    for j in 0..m {
        s += &scores[j] * scores[j].transpose();
        for lag in 1..=bandwidth {
            let l = j + lag;
            if l >= m || run[l] != run[j] {
                break;
            }
            let k = 1.0 - lag as f64 / (bandwidth as f64 + 1.0);
            let c = &scores[j] * scores[l].transpose();
            s += (&c + c.transpose()) * k;
        }
    }
    s
}

impl Estimate {
    /// Mass factor and centre of mass of segment `s` at the estimate.
    pub fn segment(&self, model: &Model, s: SegmentId) -> (f64, Vec3) {
        let mut alpha = 1.0;
        let mut com = model.segments()[s.0].com;
        for (g, (_, members)) in self.problem.groups.iter().enumerate() {
            if members.contains(&s) {
                alpha = self.parameters[g].value;
            }
        }
        for a in 0..3 {
            if let Some(i) = self.com_index(s, a) {
                com[a] = self.parameters[i].value;
            }
        }
        (alpha, com)
    }

    /// Index into `parameters` of component `axis` of segment `s`'s centre of mass, if
    /// estimated.
    pub fn com_index(&self, s: SegmentId, axis: usize) -> Option<usize> {
        let p = &self.problem;
        let k = p.coms.iter().position(|c| *c == s)?;
        if !p.com_axes[axis] {
            return None;
        }
        let per = p.com_axes.iter().filter(|b| **b).count();
        let before = p.com_axes[..axis].iter().filter(|b| **b).count();
        Some(p.groups.len() + per * k + before)
    }
}
