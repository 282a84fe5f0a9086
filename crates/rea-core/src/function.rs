//! Scalar functions of one coordinate that drive a joint's transform axis (OpenSim's
//! `TransformAxis` functions): `s = f(q)`. The kinematics use `f`, `f'` and `f''` (chain rule
//! into velocities, Jacobians and the bias acceleration `J̇q̇`).

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// A function of one coordinate with first and second derivatives.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[non_exhaustive]
pub enum Function {
    /// `f(q) = q`.
    Identity,
    /// `f(q) = slope * q + intercept` (OpenSim `LinearFunction`; `Constant` with slope 0).
    Linear { slope: f64, intercept: f64 },
    /// `f(q) = c0 + c1 q + c2 q^2 + ...` (coefficients in increasing order; OpenSim's
    /// `PolynomialFunction` lists them in decreasing order, the importer reverses them).
    Polynomial { coefficients: Vec<f64> },
    /// Natural cubic spline through `(x, y)`: `m` are the second derivatives at the knots
    /// (zero at both ends); outside the knots the spline is extended linearly. This is *not*
    /// what OpenSim computes for its splines (see [`Function::SimmSpline`]); the `.osim`
    /// writer exports it exactly as a `SimmSpline` with two more knots in each end interval.
    NaturalCubicSpline {
        x: Vec<f64>,
        y: Vec<f64>,
        m: Vec<f64>,
    },
    /// OpenSim's `SimmSpline`, which OpenSim 4 also computes for a `NaturalCubicSpline`
    /// (see [`Function::simm_spline`]): on knot interval `k`,
    /// `f = y[k] + t (b[k] + t (c[k] + t d[k]))` with `t = q - x[k]`; outside the knots the
    /// line through the end knot with the end slope (`f'' = 0` there).
    SimmSpline {
        x: Vec<f64>,
        y: Vec<f64>,
        b: Vec<f64>,
        c: Vec<f64>,
        d: Vec<f64>,
    },
    /// `f(q) = scale * inner(q)` (OpenSim `MultiplierFunction`).
    Multiplier { scale: f64, inner: Box<Function> },
    /// `f(q) = outer(inner(q))`: the axis function of a coordinate that OpenSim couples to
    /// another one (`CoordinateCouplerConstraint`: dependent = inner(independent)). Build it
    /// with [`Function::compose`], which removes affine inner functions.
    Composed {
        outer: Box<Function>,
        inner: Box<Function>,
    },
}

impl Function {
    /// A natural cubic spline through the knots; errors unless `x` is strictly increasing and
    /// has at least two knots of finite values.
    pub fn natural_cubic_spline(x: Vec<f64>, y: Vec<f64>) -> Result<Self> {
        check_knots(&x, &y)?;
        let n = x.len();
        // Tridiagonal system for second derivatives, natural ends (Thomas algorithm).
        let mut m = vec![0.0; n];
        if n > 2 {
            let mut c = vec![0.0; n];
            let mut d = vec![0.0; n];
            for i in 1..n - 1 {
                let h0 = x[i] - x[i - 1];
                let h1 = x[i + 1] - x[i];
                let a = h0 / 6.0;
                let b = (h0 + h1) / 3.0;
                let cc = h1 / 6.0;
                let rhs = (y[i + 1] - y[i]) / h1 - (y[i] - y[i - 1]) / h0;
                let denom = b - a * c[i - 1];
                c[i] = cc / denom;
                d[i] = (rhs - a * d[i - 1]) / denom;
            }
            for i in (1..n - 1).rev() {
                m[i] = d[i] - c[i] * m[i + 1];
            }
        }
        Ok(Function::NaturalCubicSpline { x, y, m })
    }

    /// OpenSim's `SimmSpline` through the knots: the cubic spline whose end conditions set
    /// the third derivative in the end intervals to that of the cubic through the first (last)
    /// four knots (Forsythe, Malcolm & Moler 1977, *Computer Methods for Mathematical
    /// Computations*, routine `SPLINE`); with three knots the parabola through them, with two
    /// the line. Errors unless `x` is strictly increasing and has at least two finite knots.
    ///
    /// Checked against OpenSim 4.6 (a `SimmSpline` and a `NaturalCubicSpline` driving a joint
    /// of a loaded model, 2 to 10 random knots, 61 points inside and outside the knots): equal
    /// to the last bit (`tests/python/test_osim_opensim.py` keeps the check).
    pub fn simm_spline(x: Vec<f64>, y: Vec<f64>) -> Result<Self> {
        check_knots(&x, &y)?;
        let n = x.len();
        let h: Vec<f64> = (0..n - 1).map(|i| x[i + 1] - x[i]).collect();
        let slope: Vec<f64> = (0..n - 1).map(|i| (y[i + 1] - y[i]) / h[i]).collect();
        let (mut b, mut c, mut d) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        if n == 2 {
            b = vec![slope[0]; 2];
            return Ok(Function::SimmSpline { x, y, b, c, d });
        }
        // Unknowns sigma_i = f''(x_i) / 6; symmetric tridiagonal system with off-diagonal h.
        let mut diag = vec![0.0; n];
        let mut rhs = vec![0.0; n];
        for i in 1..n - 1 {
            diag[i] = 2.0 * (h[i - 1] + h[i]);
            rhs[i] = slope[i] - slope[i - 1];
        }
        // End rows: h0 (sigma_1 - sigma_0) = h0^2 f'''/6 with f''' of the cubic through the
        // first four knots (zero with three knots: a parabola); likewise at the other end.
        diag[0] = -h[0];
        diag[n - 1] = -h[n - 2];
        if n > 3 {
            // Second divided difference over knots i-1, i, i+1.
            let dd = |i: usize| rhs[i] / (x[i + 1] - x[i - 1]);
            let first = (dd(2) - dd(1)) * h[0] * h[0] / (x[3] - x[0]);
            let last = -(dd(n - 2) - dd(n - 3)) * h[n - 2] * h[n - 2] / (x[n - 1] - x[n - 4]);
            rhs[0] = first;
            rhs[n - 1] = last;
        }
        // Thomas algorithm (no pivoting).
        for i in 1..n {
            let t = h[i - 1] / diag[i - 1];
            diag[i] -= t * h[i - 1];
            rhs[i] -= t * rhs[i - 1];
        }
        let mut sigma = vec![0.0; n];
        sigma[n - 1] = rhs[n - 1] / diag[n - 1];
        for i in (0..n - 1).rev() {
            sigma[i] = (rhs[i] - h[i] * sigma[i + 1]) / diag[i];
        }
        for i in 0..n - 1 {
            b[i] = slope[i] - h[i] * (sigma[i + 1] + 2.0 * sigma[i]);
            c[i] = 3.0 * sigma[i];
            d[i] = (sigma[i + 1] - sigma[i]) / h[i];
        }
        b[n - 1] = slope[n - 2] + h[n - 2] * (sigma[n - 2] + 2.0 * sigma[n - 1]);
        c[n - 1] = 3.0 * sigma[n - 1];
        d[n - 1] = d[n - 2];
        Ok(Function::SimmSpline { x, y, b, c, d })
    }

    /// `(slope, intercept)` if the function is affine in its argument.
    pub fn affine(&self) -> Option<(f64, f64)> {
        match self {
            Function::Identity => Some((1.0, 0.0)),
            Function::Linear { slope, intercept } => Some((*slope, *intercept)),
            Function::Polynomial { coefficients } => match coefficients.as_slice() {
                [] => Some((0.0, 0.0)),
                [c0] => Some((0.0, *c0)),
                [c0, c1, rest @ ..] if rest.iter().all(|c| *c == 0.0) => Some((*c1, *c0)),
                _ => None,
            },
            Function::Multiplier { scale, inner } => {
                inner.affine().map(|(a, b)| (scale * a, scale * b))
            }
            Function::Composed { outer, inner } => {
                let (a1, b1) = outer.affine()?;
                let (a2, b2) = inner.affine()?;
                Some((a1 * a2, a1 * b2 + b1))
            }
            Function::NaturalCubicSpline { .. } | Function::SimmSpline { .. } => {
                self.is_constant().then(|| (0.0, self.eval(0.0).0))
            }
        }
    }

    /// `outer(inner(q))`. When `inner` is affine (`a q + b`, `a ≠ 0`) the result is a
    /// function of the same kind as `outer` with the argument substituted (see
    /// [`Function::substitute_affine`]), which OpenSim can represent; otherwise
    /// [`Function::Composed`].
    pub fn compose(outer: &Function, inner: &Function) -> Function {
        if let Some((a, b)) = inner.affine() {
            if let Some(f) = outer.substitute_affine(a, b) {
                return f;
            }
        }
        Function::Composed {
            outer: Box::new(outer.clone()),
            inner: Box::new(inner.clone()),
        }
    }

    /// `self(a q + b)` as a function of the same kind: knots mapped to `(x - b) / a`
    /// (reversed when `a < 0`; both splines' end conditions are invariant under the
    /// substitution, so the result is the same curve), polynomial coefficients expanded.
    /// `None` when `a` is 0 or not finite, or for a composition whose inner function is not
    /// affine.
    pub fn substitute_affine(&self, a: f64, b: f64) -> Option<Function> {
        if !(a.is_finite() && b.is_finite() && a != 0.0) {
            return None;
        }
        let knots = |x: &[f64], y: &[f64]| -> (Vec<f64>, Vec<f64>) {
            let mut pts: Vec<(f64, f64)> = x
                .iter()
                .zip(y)
                .map(|(xi, yi)| ((xi - b) / a, *yi))
                .collect();
            if a < 0.0 {
                pts.reverse();
            }
            pts.into_iter().unzip()
        };
        Some(match self {
            Function::Identity => Function::Linear {
                slope: a,
                intercept: b,
            },
            Function::Linear { slope, intercept } => Function::Linear {
                slope: slope * a,
                intercept: slope * b + intercept,
            },
            Function::Polynomial { coefficients } => {
                // p(a q + b) = sum_k c_k (a q + b)^k, with the coefficients of the power kept.
                let mut out = vec![0.0; coefficients.len()];
                let mut power = vec![1.0];
                for c in coefficients {
                    for (o, p) in out.iter_mut().zip(&power) {
                        *o += c * p;
                    }
                    let mut next = vec![0.0; power.len() + 1];
                    for (i, p) in power.iter().enumerate() {
                        next[i] += p * b;
                        next[i + 1] += p * a;
                    }
                    power = next;
                }
                Function::Polynomial { coefficients: out }
            }
            Function::NaturalCubicSpline { x, y, .. } => {
                let (x, y) = knots(x, y);
                Function::natural_cubic_spline(x, y).ok()?
            }
            Function::SimmSpline { x, y, .. } => {
                let (x, y) = knots(x, y);
                Function::simm_spline(x, y).ok()?
            }
            Function::Multiplier { scale, inner } => Function::Multiplier {
                scale: *scale,
                inner: Box::new(inner.substitute_affine(a, b)?),
            },
            Function::Composed { outer, inner } => {
                let (a2, b2) = inner.affine()?;
                outer.substitute_affine(a2 * a, a2 * b + b2)?
            }
        })
    }

    /// True if the function does not depend on its argument.
    pub fn is_constant(&self) -> bool {
        match self {
            Function::Identity => false,
            Function::Linear { slope, .. } => *slope == 0.0,
            Function::Polynomial { coefficients } => coefficients.iter().skip(1).all(|c| *c == 0.0),
            Function::NaturalCubicSpline { y, .. } | Function::SimmSpline { y, .. } => {
                y.iter().all(|v| *v == y[0])
            }
            Function::Multiplier { scale, inner } => *scale == 0.0 || inner.is_constant(),
            Function::Composed { outer, inner } => outer.is_constant() || inner.is_constant(),
        }
    }

    /// Value, first and second derivative at `q`.
    #[inline]
    pub fn eval(&self, q: f64) -> (f64, f64, f64) {
        match self {
            Function::Identity => (q, 1.0, 0.0),
            Function::Linear { slope, intercept } => (slope * q + intercept, *slope, 0.0),
            Function::Polynomial { coefficients } => {
                // Horner for value and both derivatives.
                let (mut p, mut dp, mut ddp) = (0.0, 0.0, 0.0);
                for c in coefficients.iter().rev() {
                    ddp = ddp * q + 2.0 * dp;
                    dp = dp * q + p;
                    p = p * q + c;
                }
                (p, dp, ddp)
            }
            Function::NaturalCubicSpline { x, y, m } => eval_spline(x, y, m, q),
            Function::SimmSpline { x, y, b, c, d } => eval_simm_spline(x, y, b, c, d, q),
            Function::Multiplier { scale, inner } => {
                let (v, d, dd) = inner.eval(q);
                (scale * v, scale * d, scale * dd)
            }
            Function::Composed { outer, inner } => {
                // Chain rule: (f∘g)' = f'(g) g', (f∘g)'' = f''(g) g'² + f'(g) g''.
                let (g, dg, ddg) = inner.eval(q);
                let (f, df, ddf) = outer.eval(g);
                (f, df * dg, ddf * dg * dg + df * ddg)
            }
        }
    }
}

fn check_knots(x: &[f64], y: &[f64]) -> Result<()> {
    let n = x.len();
    if n < 2 || y.len() != n {
        return Err(Error::shape(
            "spline knots",
            "at least 2 x values and as many y values",
            format!("{} x and {} y", n, y.len()),
        ));
    }
    crate::error::check_finite("spline x", x)?;
    crate::error::check_finite("spline y", y)?;
    if let Some(i) = (1..n).find(|&i| x[i] <= x[i - 1]) {
        return Err(Error::invalid(
            format!("spline x[{i}]"),
            format!("strictly increasing knots (> {})", x[i - 1]),
            x[i],
        ));
    }
    Ok(())
}

/// Index `i` of the knot interval `[x[i], x[i+1]]` that holds `q` (`x[0] < q < x[n-1]`, or
/// on a knot).
#[inline]
fn interval(x: &[f64], q: f64) -> usize {
    match x.binary_search_by(|v| v.total_cmp(&q)) {
        Ok(i) => i.min(x.len() - 2),
        Err(i) => i.saturating_sub(1).min(x.len() - 2),
    }
}

fn eval_spline(x: &[f64], y: &[f64], m: &[f64], q: f64) -> (f64, f64, f64) {
    let n = x.len();
    // Slopes at the ends for linear extrapolation.
    if q <= x[0] {
        let h = x[1] - x[0];
        let d0 = (y[1] - y[0]) / h - h * (2.0 * m[0] + m[1]) / 6.0;
        return (y[0] + d0 * (q - x[0]), d0, 0.0);
    }
    if q >= x[n - 1] {
        let h = x[n - 1] - x[n - 2];
        let dn = (y[n - 1] - y[n - 2]) / h + h * (m[n - 2] + 2.0 * m[n - 1]) / 6.0;
        return (y[n - 1] + dn * (q - x[n - 1]), dn, 0.0);
    }
    let i = interval(x, q);
    let h = x[i + 1] - x[i];
    let a = (x[i + 1] - q) / h;
    let b = (q - x[i]) / h;
    let v = a * y[i]
        + b * y[i + 1]
        + ((a * a * a - a) * m[i] + (b * b * b - b) * m[i + 1]) * h * h / 6.0;
    let d = (y[i + 1] - y[i]) / h - (3.0 * a * a - 1.0) / 6.0 * h * m[i]
        + (3.0 * b * b - 1.0) / 6.0 * h * m[i + 1];
    let dd = a * m[i] + b * m[i + 1];
    (v, d, dd)
}

/// OpenSim's SimmSpline evaluation: the cubic of the knot interval inside, the end tangent
/// line outside (where OpenSim reports `f'' = 0`).
fn eval_simm_spline(
    x: &[f64],
    y: &[f64],
    b: &[f64],
    c: &[f64],
    d: &[f64],
    q: f64,
) -> (f64, f64, f64) {
    let n = x.len();
    if q < x[0] {
        return (y[0] + (q - x[0]) * b[0], b[0], 0.0);
    }
    if q > x[n - 1] {
        return (y[n - 1] + (q - x[n - 1]) * b[n - 1], b[n - 1], 0.0);
    }
    let k = interval(x, q);
    let t = q - x[k];
    (
        y[k] + t * (b[k] + t * (c[k] + t * d[k])),
        b[k] + t * (2.0 * c[k] + 3.0 * t * d[k]),
        2.0 * c[k] + 6.0 * t * d[k],
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fd_check(f: &Function, q: f64) {
        let h = 1e-6;
        let (_, d, dd) = f.eval(q);
        let (vp, dp, _) = f.eval(q + h);
        let (vm, dm, _) = f.eval(q - h);
        assert!((d - (vp - vm) / (2.0 * h)).abs() < 1e-7, "{f:?} d at {q}");
        assert!((dd - (dp - dm) / (2.0 * h)).abs() < 1e-6, "{f:?} dd at {q}");
    }

    #[test]
    fn derivatives_match_finite_differences() {
        let s = Function::natural_cubic_spline(
            vec![-2.0, -1.0, -0.5, 0.0, 0.7, 1.5],
            vec![0.1, -0.3, 0.2, 0.25, -0.1, 0.4],
        )
        .expect("valid knots");
        for q in [-1.7, -0.8, -0.2, 0.3, 1.1] {
            fd_check(&s, q);
        }
        let p = Function::Polynomial {
            coefficients: vec![0.5, -1.0, 0.3, 0.2],
        };
        fd_check(&p, 0.7);
        let m = Function::Multiplier {
            scale: -2.0,
            inner: Box::new(p),
        };
        fd_check(&m, -0.4);
    }

    #[test]
    fn spline_interpolates_knots_and_reproduces_lines() {
        let x = vec![0.0, 0.4, 1.0, 2.0];
        let y: Vec<f64> = x.iter().map(|v| 3.0 * v - 1.0).collect();
        let s = Function::natural_cubic_spline(x.clone(), y.clone()).expect("valid");
        for (xi, yi) in x.iter().zip(&y) {
            assert!((s.eval(*xi).0 - yi).abs() < 1e-12);
        }
        let (v, d, dd) = s.eval(1.3);
        assert!((v - 2.9).abs() < 1e-12 && (d - 3.0).abs() < 1e-12 && dd.abs() < 1e-12);
        // Linear extrapolation outside.
        assert!((s.eval(3.0).0 - 8.0).abs() < 1e-12);
    }

    #[test]
    fn bad_knots_are_errors() {
        assert!(Function::natural_cubic_spline(vec![0.0, 0.0], vec![1.0, 2.0]).is_err());
        assert!(Function::natural_cubic_spline(vec![0.0], vec![1.0]).is_err());
        assert!(Function::natural_cubic_spline(vec![0.0, f64::NAN], vec![1.0, 2.0]).is_err());
    }

    /// Values, first and second derivatives of OpenSim 4.6's own `SimmSpline`
    /// (`opensim.SimmSpline().calcValue/calcDerivative`), printed with `repr`: before the
    /// first knot, on knots, between knots, just inside the last knot and after it. The
    /// seven-knot case is the `knee_r` `translation2` spline of gait2354.
    #[test]
    fn simm_spline_equals_opensim() {
        type Row = (f64, f64, f64, f64);
        let cases: [(&[f64], &[f64], &[Row]); 3] = [
            (
                &[
                    -2.0944, -1.22173, -0.523599, -0.349066, -0.174533, 0.159149, 2.0944,
                ],
                &[
                    -0.4226, -0.4082, -0.399, -0.3976, -0.3966, -0.395264, -0.396,
                ],
                &[
                    (
                        -2.7943999999999996,
                        -0.4333478366488457,
                        0.015354052355493853,
                        0.0,
                    ),
                    (-2.0944, -0.4226, 0.015354052355493853, 0.006422365040531591),
                    (
                        -1.658065,
                        -0.41546968149240654,
                        0.0169149009140367,
                        0.000731993690914882,
                    ),
                    (
                        -1.22173,
                        -0.4082,
                        0.015992841289744545,
                        -0.004958377658701826,
                    ),
                    (
                        1.1267745,
                        -0.39452274928356806,
                        -0.0009411012993241442,
                        -0.002369436661121945,
                    ),
                    (
                        2.0934,
                        -0.39599844798465356,
                        -0.0015525680849723042,
                        0.0011042790884153277,
                    ),
                    (
                        2.4943999999999997,
                        -0.39662058480362317,
                        -0.001551462009057843,
                        0.0,
                    ),
                ],
            ),
            (
                &[0.0, 0.5, 1.5, 2.0],
                &[0.1, -0.3, 0.4, 0.2],
                &[
                    (-0.7, 1.465, -1.95, 0.0),
                    (0.0, 0.1, -1.95, 5.466666666666667),
                    (
                        0.25,
                        -0.23020833333333332,
                        -0.7458333333333333,
                        4.166666666666667,
                    ),
                    (0.5, -0.3, 0.1333333333333333, 2.8666666666666663),
                    (
                        1.75,
                        0.4135416666666667,
                        -0.3458333333333333,
                        -3.6333333333333337,
                    ),
                    (
                        1.999,
                        0.20141420086666653,
                        -1.411735933333334,
                        -4.928133333333335,
                    ),
                    (2.4, -0.36666666666666664, -1.416666666666667, 0.0),
                ],
            ),
            (
                &[0.0, 1.0, 3.0],
                &[1.0, -1.0, 2.0],
                &[
                    (-0.7, 3.216666666666667, -3.166666666666667, 0.0),
                    (0.0, 1.0, -3.166666666666667, 2.3333333333333335),
                    (0.5, -0.29166666666666674, -2.0, 2.3333333333333335),
                    (1.0, -1.0, -0.8333333333333335, 2.3333333333333335),
                    (2.0, -0.6666666666666667, 1.5, 2.3333333333333335),
                    (2.999, 1.9961678333333333, 3.831, 2.333333333333334),
                    (3.4, 3.533333333333333, 3.8333333333333335, 0.0),
                ],
            ),
        ];
        for (x, y, rows) in cases {
            let f = Function::simm_spline(x.to_vec(), y.to_vec()).expect("valid knots");
            for &(q, v, d, dd) in rows {
                let (fv, fd, fdd) = f.eval(q);
                // Same algorithm in a different operation order: a few ulps of the scale.
                assert!((fv - v).abs() < 1e-14, "{x:?} f({q}) = {fv}, OpenSim {v}");
                assert!((fd - d).abs() < 1e-12, "{x:?} f'({q}) = {fd}, OpenSim {d}");
                assert!(
                    (fdd - dd).abs() < 1e-11,
                    "{x:?} f''({q}) = {fdd}, OpenSim {dd}"
                );
            }
            for q in [x[0] + 0.1, 0.5 * (x[1] + x[2]), x[x.len() - 1] - 0.05] {
                fd_check(&f, q);
            }
        }
        let line = Function::simm_spline(vec![0.0, 2.0], vec![1.0, 2.0]).expect("valid");
        assert_eq!(line.eval(3.0), (2.5, 0.5, 0.0));
        assert!(Function::simm_spline(vec![0.0, 0.0], vec![1.0, 2.0]).is_err());
    }

    #[test]
    fn composition_follows_the_chain_rule() {
        let outer = Function::simm_spline(vec![-1.0, 0.0, 0.5, 1.5], vec![0.2, -0.1, 0.3, 0.0])
            .expect("valid");
        let inner = Function::Polynomial {
            coefficients: vec![0.1, 0.8, 0.3],
        };
        let f = Function::compose(&outer, &inner);
        assert!(matches!(f, Function::Composed { .. }));
        for q in [-0.9, -0.2, 0.4] {
            fd_check(&f, q);
            let (g, _, _) = inner.eval(q);
            assert_eq!(f.eval(q).0, outer.eval(g).0);
        }
    }

    /// Affine inner functions are substituted into the outer function (so that the result can
    /// be written to OpenSim) without changing the values.
    #[test]
    fn affine_substitution_keeps_the_curve() {
        let spline = Function::simm_spline(
            vec![-1.0, 0.0, 0.5, 1.5, 2.0],
            vec![0.2, -0.1, 0.3, 0.0, 0.1],
        )
        .expect("valid");
        let natural =
            Function::natural_cubic_spline(vec![-1.0, 0.0, 0.5, 1.5], vec![0.2, -0.1, 0.3, 0.0])
                .expect("valid");
        let poly = Function::Polynomial {
            coefficients: vec![0.5, -1.0, 0.3, 0.2],
        };
        let mult = Function::Multiplier {
            scale: 1.7,
            inner: Box::new(spline.clone()),
        };
        for outer in [spline, natural, poly, mult, Function::Identity] {
            for (a, b) in [(1.3, -0.2), (-0.7, 0.4)] {
                let inner = Function::Linear {
                    slope: a,
                    intercept: b,
                };
                let f = Function::compose(&outer, &inner);
                assert!(!matches!(f, Function::Composed { .. }), "{f:?}");
                let g = Function::Composed {
                    outer: Box::new(outer.clone()),
                    inner: Box::new(inner.clone()),
                };
                for q in [-3.0, -1.1, -0.3, 0.2, 0.9, 1.6, 4.0] {
                    let (v1, d1, _) = f.eval(q);
                    let (v2, d2, _) = g.eval(q);
                    assert!(
                        (v1 - v2).abs() < 1e-13 && (d1 - d2).abs() < 1e-12,
                        "{outer:?} at {q}"
                    );
                }
            }
        }
        assert_eq!(
            Function::Multiplier {
                scale: 2.0,
                inner: Box::new(Function::Linear {
                    slope: 3.0,
                    intercept: 1.0
                })
            }
            .affine(),
            Some((6.0, 2.0))
        );
    }
}
