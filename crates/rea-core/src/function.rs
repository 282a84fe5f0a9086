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
    /// `f(q) = slope * q + intercept` (OpenSim `LinearFunction`).
    Linear { slope: f64, intercept: f64 },
    /// `f(q) = c0 + c1 q + c2 q^2 + ...` (coefficients in increasing order; OpenSim's
    /// `PolynomialFunction` lists them in decreasing order, the importer reverses them).
    Polynomial { coefficients: Vec<f64> },
    /// Natural cubic spline through `(x, y)` (OpenSim `SimmSpline` and `NaturalCubicSpline`):
    /// `m` are the second derivatives at the knots (zero at both ends); outside the knots the
    /// spline is extended linearly, as OpenSim's SimmSpline does.
    NaturalCubicSpline {
        x: Vec<f64>,
        y: Vec<f64>,
        m: Vec<f64>,
    },
    /// `f(q) = scale * inner(q)` (OpenSim `MultiplierFunction`).
    Multiplier { scale: f64, inner: Box<Function> },
}

impl Function {
    /// A natural cubic spline through the knots; errors unless `x` is strictly increasing and
    /// has at least two knots of finite values.
    pub fn natural_cubic_spline(x: Vec<f64>, y: Vec<f64>) -> Result<Self> {
        let n = x.len();
        if n < 2 || y.len() != n {
            return Err(Error::shape(
                "spline knots",
                "at least 2 x values and as many y values",
                format!("{} x and {} y", n, y.len()),
            ));
        }
        crate::error::check_finite("spline x", &x)?;
        crate::error::check_finite("spline y", &y)?;
        if let Some(i) = (1..n).find(|&i| x[i] <= x[i - 1]) {
            return Err(Error::invalid(
                format!("spline x[{i}]"),
                format!("strictly increasing knots (> {})", x[i - 1]),
                x[i],
            ));
        }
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

    /// True if the function does not depend on its argument.
    pub fn is_constant(&self) -> bool {
        match self {
            Function::Identity => false,
            Function::Linear { slope, .. } => *slope == 0.0,
            Function::Polynomial { coefficients } => coefficients.iter().skip(1).all(|c| *c == 0.0),
            Function::NaturalCubicSpline { y, .. } => y.iter().all(|v| *v == y[0]),
            Function::Multiplier { scale, inner } => *scale == 0.0 || inner.is_constant(),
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
            Function::Multiplier { scale, inner } => {
                let (v, d, dd) = inner.eval(q);
                (scale * v, scale * d, scale * dd)
            }
        }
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
    // Interval by binary search: x[i] <= q < x[i+1].
    let i = match x.binary_search_by(|v| v.total_cmp(&q)) {
        Ok(i) => i.min(n - 2),
        Err(i) => i - 1,
    };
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
}
