//! Truncated Fourier series with exact time derivatives, and the periodic curve through key
//! points that the joint templates are projected from.

use serde::{Deserialize, Serialize};

use std::f64::consts::PI;

/// A truncated Fourier series of period `period`:
/// `f(t) = mean + Σ_k cos[k] cos(k ω t) + sin[k] sin(k ω t)`, `k = 1..`, `ω = 2π / period`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Fourier {
    pub period: f64,
    pub mean: f64,
    /// Coefficients of harmonics 1, 2, ...
    pub cos: Vec<f64>,
    pub sin: Vec<f64>,
}

impl Fourier {
    /// A constant.
    pub fn constant(period: f64, mean: f64) -> Self {
        Self {
            period,
            mean,
            cos: Vec::new(),
            sin: Vec::new(),
        }
    }

    /// `mean + Σ amp cos(k ω (t − t0))` for a list of `(k, amp, phase t0 as a cycle
    /// fraction)`.
    pub fn harmonics(period: f64, mean: f64, terms: &[(usize, f64, f64)]) -> Self {
        let n = terms.iter().map(|t| t.0).max().unwrap_or(0);
        let mut f = Self {
            period,
            mean,
            cos: vec![0.0; n],
            sin: vec![0.0; n],
        };
        for &(k, amp, p0) in terms {
            // cos(kω t − kω t0) = cos(kωt) cos(2πk p0) + sin(kωt) sin(2πk p0)
            let a = 2.0 * PI * k as f64 * p0;
            f.cos[k - 1] += amp * a.cos();
            f.sin[k - 1] += amp * a.sin();
        }
        f
    }

    /// The least-squares series of `harmonics` harmonics through `samples` taken at
    /// `t_j = j * period / n` (the discrete Fourier transform, exact for band-limited data).
    pub fn from_samples(period: f64, samples: &[f64], harmonics: usize) -> Self {
        let n = samples.len() as f64;
        let mean = samples.iter().sum::<f64>() / n;
        let mut cos = vec![0.0; harmonics];
        let mut sin = vec![0.0; harmonics];
        for k in 1..=harmonics {
            let (mut a, mut b) = (0.0, 0.0);
            for (j, y) in samples.iter().enumerate() {
                let x = 2.0 * PI * (k * j) as f64 / n;
                a += y * x.cos();
                b += y * x.sin();
            }
            cos[k - 1] = 2.0 * a / n;
            sin[k - 1] = 2.0 * b / n;
        }
        Self {
            period,
            mean,
            cos,
            sin,
        }
    }

    /// Value and first and second time derivatives at `t`.
    pub fn eval(&self, t: f64) -> (f64, f64, f64) {
        let w = 2.0 * PI / self.period;
        let (mut v, mut d, mut dd) = (self.mean, 0.0, 0.0);
        for (k, (a, b)) in self.cos.iter().zip(&self.sin).enumerate() {
            let kw = (k + 1) as f64 * w;
            let (s, c) = (kw * t).sin_cos();
            v += a * c + b * s;
            d += kw * (b * c - a * s);
            dd -= kw * kw * (a * c + b * s);
        }
        (v, d, dd)
    }

    /// The series scaled by `s` (mean included).
    pub fn scaled(&self, s: f64) -> Self {
        Self {
            period: self.period,
            mean: self.mean * s,
            cos: self.cos.iter().map(|v| v * s).collect(),
            sin: self.sin.iter().map(|v| v * s).collect(),
        }
    }

    /// Sum of two series of the same period.
    pub fn add(&self, o: &Fourier) -> Self {
        let n = self.cos.len().max(o.cos.len());
        let get = |v: &Vec<f64>, k: usize| v.get(k).copied().unwrap_or(0.0);
        Self {
            period: self.period,
            mean: self.mean + o.mean,
            cos: (0..n).map(|k| get(&self.cos, k) + get(&o.cos, k)).collect(),
            sin: (0..n).map(|k| get(&self.sin, k) + get(&o.sin, k)).collect(),
        }
    }
}

/// Periodic cubic Hermite curve through `(phase, value)` key points (phases in [0, 1),
/// increasing), tangents by central differences, sampled at `n` equally spaced phases.
pub(crate) fn periodic_curve(points: &[(f64, f64)], n: usize) -> Vec<f64> {
    let m = points.len();
    let x = |i: isize| {
        let k = i.rem_euclid(m as isize) as usize;
        points[k].0 + (i.div_euclid(m as isize)) as f64
    };
    let y = |i: isize| points[i.rem_euclid(m as isize) as usize].1;
    let slope = |i: isize| {
        let s0 = (y(i) - y(i - 1)) / (x(i) - x(i - 1));
        let s1 = (y(i + 1) - y(i)) / (x(i + 1) - x(i));
        0.5 * (s0 + s1)
    };
    (0..n)
        .map(|j| {
            let p = j as f64 / n as f64;
            // Interval [x(i), x(i+1)) containing p (with wrap-around before the first point).
            let mut i = -1isize;
            while x(i + 1) <= p {
                i += 1;
            }
            let (x0, x1) = (x(i), x(i + 1));
            let h = x1 - x0;
            let u = (p - x0) / h;
            let (h00, h10, h01, h11) = (
                2.0 * u.powi(3) - 3.0 * u * u + 1.0,
                u.powi(3) - 2.0 * u * u + u,
                -2.0 * u.powi(3) + 3.0 * u * u,
                u.powi(3) - u * u,
            );
            h00 * y(i) + h10 * h * slope(i) + h01 * y(i + 1) + h11 * h * slope(i + 1)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fourier_derivatives_match_finite_differences() {
        let f = Fourier {
            period: 1.1,
            mean: 0.3,
            cos: vec![0.2, -0.1, 0.05],
            sin: vec![-0.4, 0.02, 0.01],
        };
        let h = 1e-5;
        for t in [0.0, 0.37, 0.9, 2.3] {
            let (_, d, dd) = f.eval(t);
            let (vp, dp, _) = f.eval(t + h);
            let (vm, dm, _) = f.eval(t - h);
            assert!((d - (vp - vm) / (2.0 * h)).abs() < 1e-8);
            assert!((dd - (dp - dm) / (2.0 * h)).abs() < 1e-6);
        }
        // Periodic.
        assert!((f.eval(0.2).0 - f.eval(0.2 + 1.1).0).abs() < 1e-12);
    }

    #[test]
    fn fourier_from_samples_recovers_a_band_limited_series() {
        let f = Fourier::harmonics(2.0, 0.5, &[(1, 0.3, 0.1), (3, -0.2, 0.4)]);
        let n = 64;
        let s: Vec<f64> = (0..n)
            .map(|j| f.eval(2.0 * j as f64 / n as f64).0)
            .collect();
        let g = Fourier::from_samples(2.0, &s, 4);
        for t in [0.0, 0.3, 1.7] {
            assert!((f.eval(t).0 - g.eval(t).0).abs() < 1e-12);
        }
    }

    #[test]
    fn harmonic_phase_puts_the_peak_where_asked() {
        let f = Fourier::harmonics(1.0, 0.0, &[(1, 2.0, 0.3)]);
        assert!((f.eval(0.3).0 - 2.0).abs() < 1e-12);
        let g = Fourier::harmonics(1.0, 0.0, &[(2, 1.0, 0.1)]);
        assert!((g.eval(0.1).0 - 1.0).abs() < 1e-12 && (g.eval(0.6).0 - 1.0).abs() < 1e-12);
    }

    #[test]
    fn periodic_curve_interpolates_its_key_points() {
        let keys = [(0.0, 1.0), (0.25, 3.0), (0.6, -1.0)];
        let s = periodic_curve(&keys, 100);
        assert!((s[0] - 1.0).abs() < 1e-12);
        assert!((s[25] - 3.0).abs() < 1e-12);
        assert!((s[60] + 1.0).abs() < 1e-12);
    }
}
