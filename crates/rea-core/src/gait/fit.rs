//! The fit of the pelvis translations of a [`GaitPattern`] (see the module docs of
//! [`crate::gait`]).

use nalgebra::{DMatrix, DVector};

use crate::data::Data;
use crate::error::{Error, Result};
use crate::model::Model;
use crate::spatial::Vec3;

use super::{Feet, Fourier, GaitPattern, contact_phases};

/// Harmonics of the fitted pelvis translations.
const FIT_HARMONICS: usize = 6;
/// Samples per cycle of the fits.
const FIT_SAMPLES: usize = 100;
/// Weight of the sole-height residuals, relative to COP errors (both in metres): feet on
/// the floor matter three times as much as the COP path.
const HEIGHT_WEIGHT: f64 = 3.0;
/// Weight (s²) of the vertical pelvis acceleration in the height fit: 1 m/s² costs as much
/// as 5 mm of sole height. Without it the fit buys the last centimetres of foot contact with
/// vertical ground forces beyond 0.2–2 body weights; with it the vertical force has the
/// normal double hump (about 0.85–1.3 body weight at the default parameters).
const VERTICAL_ACCELERATION_WEIGHT: f64 = 0.015;

impl GaitPattern {
    /// Fit of the periodic parts of the pelvis translations (see the module docs); `idx` =
    /// channel indices of tx, ty, tz.
    ///
    /// The pelvis translations move the whole body rigidly along the world axes (checked
    /// first), so one dynamics pass at zero periodic translation gives everything: adding a
    /// translation `d(t)` changes the ground wrench exactly by `ΔF = M d̈` and
    /// `Δn = d × F + M c × d̈ + M d × d̈` (about the origin; `c` the whole-body COM, `F` the
    /// force before the change), every sole height by `d_y` and every nominal COP by the
    /// horizontal part of `d`. Gauss–Newton then runs on that exact algebra. The tests check
    /// the fitted pattern with the full dynamics.
    pub(super) fn fit_translations(&mut self, model: &Model, idx: [usize; 3]) -> Result<()> {
        check_rigid_translations(model, idx.map(|c| self.channels[c].coordinate))?;
        let Some(feet) = self.feet else {
            return Ok(());
        };
        let tp = self.params.cycle_duration;
        let kh = FIT_HARMONICS;
        let (fit_h, fit_b) = (self.params.fit_pelvis_height, self.params.fit_balance);
        // Zero the periodic parts that are fitted; the base pass sees the rest.
        for (k, &c) in idx.iter().enumerate() {
            if (k == 1 && fit_h) || (k != 1 && fit_b) {
                self.channels[c].series = zero_series(tp);
            }
        }
        let base = self.base_pass(model, &feet);
        // Parameters: tx and tz harmonics (balance), ty mean and harmonics (height).
        let n_params = if fit_b { 4 * kh } else { 0 } + if fit_h { 2 * kh + 1 } else { 0 };
        let unpack = |theta: &DVector<f64>| translation_series(theta, tp, fit_h, fit_b);
        let theta = fit_gauss_newton(&base, n_params, &unpack, fit_h, fit_b)?;
        let fitted = unpack(&theta);
        for (k, &c) in idx.iter().enumerate() {
            if (k == 1 && fit_h) || (k != 1 && fit_b) {
                self.channels[c].series = fitted[k].clone();
            }
        }
        Ok(())
    }

    /// One dynamics pass over the fit samples at the current (unfitted) pattern.
    fn base_pass(&self, model: &Model, feet: &Feet) -> BasePass {
        let mut data = Data::new(model);
        let mut q = vec![0.0; self.nq];
        let mut qd = vec![0.0; self.nq];
        let mut qdd = vec![0.0; self.nq];
        let mut samples = Vec::with_capacity(FIT_SAMPLES);
        for j in 0..FIT_SAMPLES {
            let t = self.params.cycle_duration * j as f64 / FIT_SAMPLES as f64;
            // Shapes are right by construction and t is finite.
            let _ = self.eval(t, &mut q, &mut qd, &mut qdd);
            let wrench = crate::dynamics::required_ground_wrench(model, &mut data, &q, &qd, &qdd);
            let (mass, com) = crate::com::center_of_mass(model, &data);
            let (wr, wl) = contact_phases(&self.params, t);
            samples.push(BaseSample {
                t,
                weights: [wr, wl],
                moment: wrench.n,
                force: wrench.f,
                mass,
                com,
                sole: [0, 1].map(|k| feet.sole_height(model, &data, k)),
                target: [0, 1]
                    .map(|k| feet.nominal_cop(model, &data, &self.params, k, t))
                    .iter()
                    .zip([wr, wl])
                    .map(|(c, w)| c * w)
                    .sum(),
            });
        }
        BasePass { samples }
    }
}

/// A Fourier series of period `tp` with [`FIT_HARMONICS`] harmonics, all zero.
fn zero_series(tp: f64) -> Fourier {
    Fourier {
        period: tp,
        mean: 0.0,
        cos: vec![0.0; FIT_HARMONICS],
        sin: vec![0.0; FIT_HARMONICS],
    }
}

/// The tx, ty, tz series of the parameters `theta`: for each fitted axis (ty with
/// `fit_h`, tx and tz with `fit_b`) the ty mean first, then cos, sin per harmonic; the
/// others zero.
fn translation_series(theta: &DVector<f64>, tp: f64, fit_h: bool, fit_b: bool) -> [Fourier; 3] {
    let mut f = [0, 1, 2].map(|_| zero_series(tp));
    let mut k = 0;
    for (axis, series) in f.iter_mut().enumerate() {
        let fitted = if axis == 1 { fit_h } else { fit_b };
        if !fitted {
            continue;
        }
        if axis == 1 {
            series.mean = theta[k];
            k += 1;
        }
        for h in 0..FIT_HARMONICS {
            series.cos[h] = theta[k];
            series.sin[h] = theta[k + 1];
            k += 2;
        }
    }
    f
}

/// Gauss-Newton (at most 20 steps, forward-difference Jacobian, slightly damped normal
/// equations) on the residuals of `base` over the `n_params` parameters that `unpack`
/// turns into the translation series, from zero.
fn fit_gauss_newton(
    base: &BasePass,
    n_params: usize,
    unpack: &dyn Fn(&DVector<f64>) -> [Fourier; 3],
    fit_h: bool,
    fit_b: bool,
) -> Result<DVector<f64>> {
    let mut theta = DVector::<f64>::zeros(n_params);
    let mut r = base.residuals(&unpack(&theta), fit_h, fit_b);
    for _iter in 0..20 {
        let mut jac = DMatrix::<f64>::zeros(r.len(), n_params);
        let step = 1e-7;
        for p in 0..n_params {
            let mut th = theta.clone();
            th[p] += step;
            let rp = base.residuals(&unpack(&th), fit_h, fit_b);
            jac.set_column(p, &((rp - &r) / step));
        }
        let jt = jac.transpose();
        let mut normal = &jt * &jac;
        let damping = 1e-10 * normal.trace().max(1e-12) / n_params.max(1) as f64;
        for p in 0..n_params {
            normal[(p, p)] += damping;
        }
        let Some(chol) = normal.cholesky() else {
            return Err(Error::Numerical {
                what: "gait pelvis fit".into(),
                msg: "normal equations are not positive definite".into(),
            });
        };
        let delta = chol.solve(&(-(&jt * &r)));
        theta += &delta;
        r = base.residuals(&unpack(&theta), fit_h, fit_b);
        if delta.amax() < 1e-10 {
            break;
        }
    }
    Ok(theta)
}

/// Errors unless `pelvis_tx/ty/tz` (coordinates `c`) translate the whole model rigidly
/// along world X, Y, Z by their own change ([`crate::whole_body::root_world_translations`]),
/// which the pelvis fit relies on.
fn check_rigid_translations(model: &Model, c: [usize; 3]) -> Result<()> {
    if crate::whole_body::root_world_translations(model) == c.map(Some) {
        Ok(())
    } else {
        Err(Error::model(
            "the gait pelvis fits need pelvis_tx, pelvis_ty, pelvis_tz to translate the whole \
             model rigidly along world X, Y, Z by their own change (identity translations of \
             the root); switch off fit_pelvis_height and fit_balance for this model",
        ))
    }
}

/// What the pelvis fit needs from one sample of the unfitted pattern.
#[derive(Clone, Copy, Debug)]
struct BaseSample {
    t: f64,
    weights: [f64; 2],
    /// Ground wrench about the world origin.
    moment: Vec3,
    force: Vec3,
    mass: f64,
    com: Vec3,
    /// Lowest sole point per foot, world y.
    sole: [f64; 2],
    /// Stance-weighted nominal COP on the floor.
    target: Vec3,
}

struct BasePass {
    samples: Vec<BaseSample>,
}

impl BasePass {
    /// Residuals (m) with periodic translations `d = (tx, ty, tz)` added: per sample, if
    /// `height`, the stance-weighted sole heights and the penalised vertical acceleration; if
    /// `balance`, the COP errors along X and Z.
    fn residuals(&self, d: &[Fourier; 3], height: bool, balance: bool) -> DVector<f64> {
        let per = 3 * usize::from(height) + 2 * usize::from(balance);
        let mut r = DVector::<f64>::zeros(self.samples.len() * per);
        let mut k = 0;
        for s in &self.samples {
            let e = d.each_ref().map(|f| f.eval(s.t));
            let dp = Vec3::new(e[0].0, e[1].0, e[2].0);
            let da = Vec3::new(e[0].2, e[1].2, e[2].2);
            if height {
                for f in 0..2 {
                    r[k] = HEIGHT_WEIGHT * s.weights[f].sqrt() * (s.sole[f] + dp.y);
                    k += 1;
                }
                r[k] = VERTICAL_ACCELERATION_WEIGHT * da.y;
                k += 1;
            }
            if balance {
                let force = s.force + da * s.mass;
                let n = s.moment
                    + dp.cross(&s.force)
                    + s.com.cross(&da) * s.mass
                    + dp.cross(&da) * s.mass;
                let fy = force.y.max(1e-6 * s.mass);
                r[k] = n.z / fy - (s.target.x + dp.x);
                r[k + 1] = -n.x / fy - (s.target.z + dp.z);
                k += 2;
            }
        }
        r
    }
}
