//! Interpolating splines with analytic first and second derivatives, evaluable at any time:
//! used to differentiate filtered coordinates (q̇, q̈) and to interpolate measured inputs
//! between frames (RK4 sub-steps).
//!
//! - Cubic (C2), natural (`y'' = 0` at both ends) or not-a-knot (`y'''` continuous at the
//!   second and second-to-last knots; reproduces cubics exactly). Same splines as
//!   `scipy.interpolate.CubicSpline(bc_type='natural' | 'not-a-knot')`, including scipy's
//!   special cases (2 points: a line; 3 points not-a-knot: the parabola).
//! - Quintic (C4), not-a-knot (`y⁽⁵⁾` continuous at the 2 first and 2 last interior knots;
//!   reproduces quintics exactly, needs at least 6 points). Same spline as
//!   `scipy.interpolate.make_interp_spline(t, y, k=5)`.
//!
//! Construction: each segment is the Hermite polynomial of the values and the unknown knot
//! derivatives (`y'` for cubics, `y'` and `y''` for quintics); continuity of the remaining
//! derivatives plus the end conditions form a banded system, factorised once per time grid
//! (banded LU with partial pivoting) and solved once per channel. Time is normalised by the
//! mean spacing while solving, so the system is well scaled for any sample rate.
//!
//! Evaluation: binary search of the interval, Horner's rule, no allocation. Outside
//! `[t[0], t[n-1]]` the end polynomials are extended (as scipy's `extrapolate=True`); use
//! [`super::resample`] for range-checked evaluation.
//!
//! Data layout: `MultiSpline` stores many channels on one time grid; values are row-major
//! `(n_frames, n_channels)`, time axis first.

use serde::{Deserialize, Serialize};

use super::banded::BandedLu;
use crate::error::{Error, Result, check_finite};

/// Kind of interpolating spline.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum SplineKind {
    /// Cubic, `y'' = 0` at both ends.
    CubicNatural,
    /// Cubic, not-a-knot ends (scipy's default `bc_type`).
    CubicNotAKnot,
    /// Quintic, not-a-knot ends (at least 6 points).
    QuinticNotAKnot,
}

impl SplineKind {
    /// Polynomial degree (3 or 5).
    pub fn degree(self) -> usize {
        match self {
            SplineKind::CubicNatural | SplineKind::CubicNotAKnot => 3,
            SplineKind::QuinticNotAKnot => 5,
        }
    }

    /// Fewest points the kind accepts.
    pub fn min_points(self) -> usize {
        match self {
            SplineKind::CubicNatural | SplineKind::CubicNotAKnot => 2,
            SplineKind::QuinticNotAKnot => 6,
        }
    }
}

/// Checks that `t` is finite and strictly increasing with at least `min` samples.
pub(crate) fn check_grid(t: &[f64], min: usize) -> Result<()> {
    if t.len() < min {
        return Err(Error::shape(
            "time samples",
            format!("at least {min}"),
            t.len(),
        ));
    }
    check_finite("t", t)?;
    if let Some(i) = (1..t.len()).find(|&i| t[i] <= t[i - 1]) {
        return Err(Error::invalid(
            format!("t[{i}]"),
            format!("> t[{}] = {} (strictly increasing times)", i - 1, t[i - 1]),
            t[i],
        ));
    }
    Ok(())
}

/// Hermite polynomial coefficients (powers of the local time `dt`) on a segment of length `h`
/// from the end data `v`: cubic `[y0, s0, y1, s1]`, quintic `[y0, s0, m0, y1, s1, m1]`
/// (`s = y'`, `m = y''`).
fn hermite(degree: usize, h: f64, v: &[f64]) -> [f64; 6] {
    if degree == 3 {
        let (y0, s0, y1, s1) = (v[0], v[1], v[2], v[3]);
        let m = (y1 - y0) / h;
        [
            y0,
            s0,
            (3.0 * m - 2.0 * s0 - s1) / h,
            (s0 + s1 - 2.0 * m) / (h * h),
            0.0,
            0.0,
        ]
    } else {
        let (y0, s0, m0, y1, s1, m1) = (v[0], v[1], v[2], v[3], v[4], v[5]);
        let d0 = y1 - y0 - s0 * h - 0.5 * m0 * h * h;
        let d1 = (s1 - s0 - m0 * h) * h;
        let d2 = (m1 - m0) * h * h;
        let (h3, h4, h5) = (h * h * h, h * h * h * h, h * h * h * h * h);
        [
            y0,
            s0,
            0.5 * m0,
            (10.0 * d0 - 4.0 * d1 + 0.5 * d2) / h3,
            (-15.0 * d0 + 7.0 * d1 - d2) / h4,
            (6.0 * d0 - 3.0 * d1 + 0.5 * d2) / h5,
        ]
    }
}

/// `r`-th derivative of `Σ c_k dt^k` at `dt`.
#[inline]
fn derivative(c: &[f64; 6], r: usize, dt: f64) -> f64 {
    let mut s = 0.0;
    for k in (r..6).rev() {
        let mut f = 1.0;
        for j in 0..r {
            f *= (k - j) as f64;
        }
        s = s * dt + f * c[k];
    }
    s
}

/// One term of a continuity or end condition: `sign * d^r p_seg / dt^r` at the segment's
/// start or end.
#[derive(Clone, Copy)]
struct Term {
    seg: usize,
    r: usize,
    at_end: bool,
    sign: f64,
}

fn term(seg: usize, r: usize, at_end: bool, sign: f64) -> Term {
    Term {
        seg,
        r,
        at_end,
        sign,
    }
}

/// The conditions (one per unknown) for `kind` on `n` points.
fn conditions(kind: SplineKind, n: usize) -> Vec<Vec<Term>> {
    let mut rows = Vec::new();
    match kind {
        SplineKind::CubicNatural | SplineKind::CubicNotAKnot => {
            let nak = kind == SplineKind::CubicNotAKnot && n >= 3;
            rows.push(if !nak {
                vec![term(0, 2, false, 1.0)]
            } else if n == 3 {
                vec![term(0, 3, false, 1.0)]
            } else {
                vec![term(0, 3, false, 1.0), term(1, 3, false, -1.0)]
            });
            for i in 1..n - 1 {
                rows.push(vec![term(i - 1, 2, true, 1.0), term(i, 2, false, -1.0)]);
            }
            rows.push(if !nak {
                vec![term(n - 2, 2, true, 1.0)]
            } else if n == 3 {
                vec![term(1, 3, false, 1.0)]
            } else {
                vec![term(n - 3, 3, false, 1.0), term(n - 2, 3, false, -1.0)]
            });
        }
        SplineKind::QuinticNotAKnot => {
            rows.push(vec![term(0, 5, false, 1.0), term(1, 5, false, -1.0)]);
            rows.push(vec![term(1, 5, false, 1.0), term(2, 5, false, -1.0)]);
            for i in 1..n - 1 {
                rows.push(vec![term(i - 1, 3, true, 1.0), term(i, 3, false, -1.0)]);
                rows.push(vec![term(i - 1, 4, true, 1.0), term(i, 4, false, -1.0)]);
            }
            rows.push(vec![
                term(n - 4, 5, false, 1.0),
                term(n - 3, 5, false, -1.0),
            ]);
            rows.push(vec![
                term(n - 3, 5, false, 1.0),
                term(n - 2, 5, false, -1.0),
            ]);
        }
    }
    rows
}

/// Interpolating splines of one kind for `n_channels` channels on one time grid.
#[derive(Debug, Clone, PartialEq)]
pub struct MultiSpline {
    /// Knots = sample times, strictly increasing (`n_frames`).
    t: Vec<f64>,
    n_channels: usize,
    kind: SplineKind,
    /// `(n_frames - 1, n_channels, 6)`: coefficients of the powers of `t - t[seg]`.
    coeffs: Vec<f64>,
}

/// The unknowns of the spline system: per knot the derivatives `y'` (and `y''` for quintics)
/// that the Hermite segments need beyond the sampled values.
struct Layout {
    degree: usize,
    /// Values per knot: y, y' (, y'').
    per_knot: usize,
    /// Unknowns per knot: `per_knot - 1`.
    unknowns_per_knot: usize,
    /// Number of unknowns (rows of the system): `n_frames * unknowns_per_knot`.
    nu: usize,
}

/// The entries `(row, column, value)` of the spline system and, per row, the `(knot,
/// coefficient)` terms of the sampled values that go to the right-hand side.
type Assembly = (Vec<(usize, usize, f64)>, Vec<Vec<(usize, f64)>>);

impl Layout {
    fn new(kind: SplineKind, n: usize) -> Self {
        let degree = kind.degree();
        let per_knot = degree.div_ceil(2); // values per knot: y, y' (, y'')
        let unknowns_per_knot = per_knot - 1;
        Self {
            degree,
            per_knot,
            unknowns_per_knot,
            nu: n * unknowns_per_knot,
        }
    }

    /// Assembles the continuity and end conditions of `kind` on the normalised segment
    /// lengths `h`, each row scaled to be dimensionless.
    fn assemble(&self, kind: SplineKind, h: &[f64]) -> Assembly {
        let Self {
            degree,
            per_knot,
            unknowns_per_knot,
            nu,
        } = *self;
        // Linear functionals: coefficient of each Hermite input for derivative r at an end.
        let functional = |seg: usize, r: usize, at_end: bool| -> Vec<f64> {
            let mut e = [0.0; 6];
            (0..2 * per_knot)
                .map(|q| {
                    e.fill(0.0);
                    e[q] = 1.0;
                    let c = hermite(degree, h[seg], &e[..2 * per_knot]);
                    derivative(&c, r, if at_end { h[seg] } else { 0.0 })
                })
                .collect()
        };

        // Assemble: matrix entries and, per row, the y-terms that go to the right-hand side.
        let rows = conditions(kind, h.len() + 1);
        debug_assert_eq!(rows.len(), nu);
        let mut entries: Vec<(usize, usize, f64)> = Vec::new();
        let mut rhs_terms: Vec<Vec<(usize, f64)>> = vec![Vec::new(); nu];
        for (row, terms) in rows.iter().enumerate() {
            // Row scaling: make a derivative-r condition dimensionless.
            let scale = h[terms[0].seg].powi(terms[0].r as i32);
            for tm in terms {
                for (q, coef) in functional(tm.seg, tm.r, tm.at_end).into_iter().enumerate() {
                    let v = tm.sign * coef * scale;
                    if v == 0.0 {
                        continue;
                    }
                    let knot = tm.seg + q / per_knot;
                    let comp = q % per_knot;
                    if comp == 0 {
                        rhs_terms[row].push((knot, -v));
                    } else {
                        entries.push((row, knot * unknowns_per_knot + comp - 1, v));
                    }
                }
            }
        }
        (entries, rhs_terms)
    }

    /// The banded LU factors of the assembled system (the bandwidths read from `entries`,
    /// which is freed before the coefficients are allocated: for long trials it is tens of
    /// MB at the peak of the pipeline's memory).
    ///
    /// # Errors
    /// [`Error::Numerical`] for a singular system.
    fn factor(&self, entries: Vec<(usize, usize, f64)>) -> Result<BandedLu> {
        let kl = entries
            .iter()
            .map(|&(r, c, _)| r.saturating_sub(c))
            .max()
            .unwrap_or(0);
        let ku = entries
            .iter()
            .map(|&(r, c, _)| c.saturating_sub(r))
            .max()
            .unwrap_or(0);
        let mut lu = BandedLu::zeros(self.nu, kl, ku);
        for &(r, c, v) in &entries {
            lu.add(r, c, v);
        }
        drop(entries);
        lu.factor().map_err(|k| Error::Numerical {
            what: "spline system".into(),
            msg: format!("singular at unknown {k}"),
        })?;
        Ok(lu)
    }

    /// Solves the system for every channel of `y` (row-major `(n_frames, n_channels)`) and
    /// returns the `(n_frames - 1, n_channels, 6)` power coefficients in physical time.
    fn coefficients(
        &self,
        lu: &BandedLu,
        rhs_terms: &[Vec<(usize, f64)>],
        h: &[f64],
        hbar: f64,
        (y, n_channels): (&[f64], usize),
    ) -> Vec<f64> {
        let (degree, per_knot, unknowns_per_knot) =
            (self.degree, self.per_knot, self.unknowns_per_knot);
        let n_segments = h.len();
        let mut coeffs = vec![0.0; n_segments * n_channels * 6];
        let mut b = vec![0.0; self.nu];
        let mut inputs = [0.0; 6];
        for ch in 0..n_channels {
            let yc = |i: usize| y[i * n_channels + ch];
            for (row, terms) in rhs_terms.iter().enumerate() {
                b[row] = terms.iter().map(|&(knot, c)| c * yc(knot)).sum();
            }
            lu.solve(&mut b);
            for seg in 0..n_segments {
                for end in 0..2 {
                    let knot = seg + end;
                    inputs[end * per_knot] = yc(knot);
                    for u in 0..unknowns_per_knot {
                        inputs[end * per_knot + 1 + u] = b[knot * unknowns_per_knot + u];
                    }
                }
                let c = hermite(degree, h[seg], &inputs[..2 * per_knot]);
                let out = &mut coeffs[(seg * n_channels + ch) * 6..][..6];
                // Back to physical time: c_k(t) = c_k(tau) / hbar^k.
                let mut f = 1.0;
                for k in 0..6 {
                    out[k] = c[k] / f;
                    f *= hbar;
                }
            }
        }
        coeffs
    }
}

impl MultiSpline {
    /// Builds splines of `kind` through `y`, a row-major `(t.len(), n_channels)` array.
    ///
    /// # Errors
    /// [`Error::ShapeMismatch`] for too few points or a `y` of the wrong size;
    /// [`Error::InvalidValue`] for non-finite values or times that do not strictly increase.
    pub fn new(kind: SplineKind, t: &[f64], y: &[f64], n_channels: usize) -> Result<Self> {
        check_grid(t, kind.min_points())?;
        let n = t.len();
        if n_channels == 0 || y.len() != n * n_channels {
            return Err(Error::shape(
                "spline values (n_frames x n_channels)",
                format!("{n} x {n_channels} = {}", n * n_channels),
                y.len(),
            ));
        }
        check_finite("spline values", y)?;
        let layout = Layout::new(kind, n);

        // Normalised time: tau = (t - t0) / hbar.
        let hbar = (t[n - 1] - t[0]) / (n - 1) as f64;
        let h: Vec<f64> = (0..n - 1).map(|i| (t[i + 1] - t[i]) / hbar).collect();

        let (entries, rhs_terms) = layout.assemble(kind, &h);
        let lu = layout.factor(entries)?;
        let coeffs = layout.coefficients(&lu, &rhs_terms, &h, hbar, (y, n_channels));
        Ok(Self {
            t: t.to_vec(),
            n_channels,
            kind,
            coeffs,
        })
    }

    /// Natural cubic splines (see [`MultiSpline::new`]).
    pub fn cubic_natural(t: &[f64], y: &[f64], n_channels: usize) -> Result<Self> {
        Self::new(SplineKind::CubicNatural, t, y, n_channels)
    }

    /// Not-a-knot cubic splines (see [`MultiSpline::new`]).
    pub fn cubic_not_a_knot(t: &[f64], y: &[f64], n_channels: usize) -> Result<Self> {
        Self::new(SplineKind::CubicNotAKnot, t, y, n_channels)
    }

    /// Not-a-knot quintic splines (see [`MultiSpline::new`]).
    pub fn quintic(t: &[f64], y: &[f64], n_channels: usize) -> Result<Self> {
        Self::new(SplineKind::QuinticNotAKnot, t, y, n_channels)
    }

    /// The knots (sample times).
    pub fn t(&self) -> &[f64] {
        &self.t
    }

    /// Number of channels.
    pub fn n_channels(&self) -> usize {
        self.n_channels
    }

    /// The spline kind.
    pub fn kind(&self) -> SplineKind {
        self.kind
    }

    /// Segment index for time `t` (clamped to the first/last segment) and local time.
    #[inline]
    fn locate(&self, t: f64) -> (usize, f64) {
        let n = self.t.len();
        let i = self
            .t
            .partition_point(|&tk| tk <= t)
            .saturating_sub(1)
            .min(n - 2);
        (i, t - self.t[i])
    }

    #[inline]
    fn eval_coeffs(c: &[f64], dt: f64) -> [f64; 3] {
        let mut y = 0.0;
        let mut dy = 0.0;
        let mut ddy = 0.0;
        for k in (0..6).rev() {
            let kf = k as f64;
            y = y * dt + c[k];
            if k >= 1 {
                dy = dy * dt + kf * c[k];
            }
            if k >= 2 {
                ddy = ddy * dt + kf * (kf - 1.0) * c[k];
            }
        }
        [y, dy, ddy]
    }

    /// Value, first and second derivative of every channel at time `t`, written to `y`, `dy`,
    /// `ddy` (each of length `n_channels`). No allocation.
    ///
    /// # Errors
    /// [`Error::ShapeMismatch`] if an output slice is not `n_channels` long.
    pub fn eval_all(&self, t: f64, y: &mut [f64], dy: &mut [f64], ddy: &mut [f64]) -> Result<()> {
        let nc = self.n_channels;
        for (name, len) in [("y", y.len()), ("dy", dy.len()), ("ddy", ddy.len())] {
            if len != nc {
                return Err(Error::shape(format!("spline output {name}"), nc, len));
            }
        }
        let (i, dt) = self.locate(t);
        for ch in 0..nc {
            let c = &self.coeffs[(i * nc + ch) * 6..][..6];
            let [a, b, d] = Self::eval_coeffs(c, dt);
            y[ch] = a;
            dy[ch] = b;
            ddy[ch] = d;
        }
        Ok(())
    }

    /// Value, first and second derivative of channel `channel` at `t` into `out`.
    ///
    /// # Panics
    /// If `channel >= n_channels`.
    #[inline]
    pub fn eval_channel_into(&self, channel: usize, t: f64, out: &mut [f64; 3]) {
        assert!(channel < self.n_channels, "channel out of range");
        let (i, dt) = self.locate(t);
        let c = &self.coeffs[(i * self.n_channels + channel) * 6..][..6];
        *out = Self::eval_coeffs(c, dt);
    }
}

/// An interpolating cubic spline of one channel.
#[derive(Debug, Clone, PartialEq)]
pub struct CubicSpline(MultiSpline);

impl CubicSpline {
    /// Natural cubic spline through `(t[i], y[i])` (`y'' = 0` at both ends).
    ///
    /// # Errors
    /// As [`MultiSpline::new`].
    pub fn natural(t: &[f64], y: &[f64]) -> Result<Self> {
        MultiSpline::cubic_natural(t, y, 1).map(Self)
    }

    /// Not-a-knot cubic spline through `(t[i], y[i])`.
    ///
    /// # Errors
    /// As [`MultiSpline::new`].
    pub fn not_a_knot(t: &[f64], y: &[f64]) -> Result<Self> {
        MultiSpline::cubic_not_a_knot(t, y, 1).map(Self)
    }
}

/// An interpolating quintic (C4) not-a-knot spline of one channel.
#[derive(Debug, Clone, PartialEq)]
pub struct QuinticSpline(MultiSpline);

impl QuinticSpline {
    /// Quintic not-a-knot spline through `(t[i], y[i])`, at least 6 points.
    ///
    /// # Errors
    /// As [`MultiSpline::new`].
    pub fn new(t: &[f64], y: &[f64]) -> Result<Self> {
        MultiSpline::quintic(t, y, 1).map(Self)
    }
}

/// `eval` and `t` of a one-channel spline wrapping a [`MultiSpline`] (the same for
/// [`CubicSpline`] and [`QuinticSpline`]).
macro_rules! one_channel_spline {
    ($name:ident) => {
        impl $name {
            /// `(y, y', y'')` at `t`.
            #[inline]
            pub fn eval(&self, t: f64) -> (f64, f64, f64) {
                let mut o = [0.0; 3];
                self.0.eval_channel_into(0, t, &mut o);
                (o[0], o[1], o[2])
            }

            /// The knots.
            pub fn t(&self) -> &[f64] {
                self.0.t()
            }
        }
    };
}

one_channel_spline!(CubicSpline);
one_channel_spline!(QuinticSpline);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hermite_quintic_matches_end_data() {
        let h = 0.7;
        let v = [1.0, -0.5, 2.0, 0.3, 1.5, -1.0];
        let c = hermite(5, h, &v);
        let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
        assert!(close(derivative(&c, 0, 0.0), 1.0));
        assert!(close(derivative(&c, 1, 0.0), -0.5));
        assert!(close(derivative(&c, 2, 0.0), 2.0));
        assert!(close(derivative(&c, 0, h), 0.3));
        assert!(close(derivative(&c, 1, h), 1.5));
        assert!(close(derivative(&c, 2, h), -1.0));
    }

    #[test]
    fn rejects_bad_grids() {
        assert!(CubicSpline::natural(&[0.0], &[1.0]).is_err());
        assert!(CubicSpline::natural(&[0.0, 0.0, 1.0], &[1.0, 2.0, 3.0]).is_err());
        assert!(CubicSpline::natural(&[0.0, 1.0], &[1.0, f64::NAN]).is_err());
        assert!(QuinticSpline::new(&[0.0, 1.0, 2.0, 3.0, 4.0], &[0.0; 5]).is_err());
        assert!(MultiSpline::cubic_natural(&[0.0, 1.0], &[1.0, 2.0, 3.0], 2).is_err());
    }
}
