//! Integration tests of `rea_core::signal`.
//!
//! Independent oracle: scipy (version recorded in the fixture) through
//! `tests/rust/fixtures/signal_reference.json`, written once by
//! `tests/rust/fixtures/make_signal_fixtures.py`. Tolerance 1e-10, relative to the largest
//! magnitude of the compared quantity (at least 1): both sides are double precision
//! implementations of the same algorithms, so the differences are rounding (seen: ~1e-14);
//! 1e-10 leaves room for the different section order and gain placement of the filters and
//! the different linear solvers of the splines.
//! Other checks: closed-form gains, exact reproduction of polynomials, finite differences.

use rea_core::Error;
use rea_core::signal::{
    Butterworth, CubicSpline, FilterSettings, MultiSpline, QuinticSpline, SplineKind,
    ZeroLagLowpass, resample_linear, resample_spline,
};
use serde_json::Value;

fn reference() -> Value {
    serde_json::from_str(include_str!("fixtures/signal_reference.json")).expect("fixture parses")
}

fn vec_of(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

/// Max |a - b| divided by max(1, max |b|).
fn rel_err(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    let scale = b.iter().fold(1.0_f64, |m, v| m.max(v.abs()));
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
        / scale
}

const TOL: f64 = 1e-10;

// ------------------------------------------------------------------------------------------
// Butterworth
// ------------------------------------------------------------------------------------------

#[test]
fn zero_lag_filter_matches_scipy_sosfiltfilt() {
    let r = reference();
    assert!(r["scipy_version"].as_str().is_some());
    for case in r["filters"].as_array().expect("filters") {
        let n = case["pass_order"].as_u64().expect("order") as usize;
        let fc = case["cutoff_hz"].as_f64().expect("fc");
        let fs = case["sample_rate_hz"].as_f64().expect("fs");
        let pad = case["padlen"].as_u64().map(|p| p as usize);
        let x = vec_of(&case["x"]);
        let f = ZeroLagLowpass::new(2 * n, fc, fs, pad, false).expect("valid");
        let y = f.apply(&x).expect("filters");
        let err = rel_err(&y, &vec_of(&case["sosfiltfilt"]));
        assert!(
            err < TOL,
            "order {n} fc {fc} fs {fs}: sosfiltfilt error {err:e}"
        );
        if case.get("filtfilt").is_some() {
            let err = rel_err(&y, &vec_of(&case["filtfilt"]));
            assert!(err < TOL, "order {n}: filtfilt error {err:e}");
        }
    }
}

/// Multiplies the sections out into transfer-function polynomials (b, a).
fn polynomials(f: &Butterworth) -> (Vec<f64>, Vec<f64>) {
    let mul = |p: &[f64], q: &[f64]| {
        let mut out = vec![0.0; p.len() + q.len() - 1];
        for (i, a) in p.iter().enumerate() {
            for (j, b) in q.iter().enumerate() {
                out[i + j] += a * b;
            }
        }
        out
    };
    let (mut b, mut a) = (vec![1.0], vec![1.0]);
    for s in f.sections() {
        let (sb, sa) = if s[2] == 0.0 && s[5] == 0.0 {
            (vec![s[0], s[1]], vec![s[3], s[4]])
        } else {
            (s[..3].to_vec(), s[3..].to_vec())
        };
        b = mul(&b, &sb);
        a = mul(&a, &sa);
    }
    (b, a)
}

#[test]
fn design_matches_scipy_butter() {
    for case in reference()["filters"].as_array().expect("filters") {
        let n = case["pass_order"].as_u64().expect("order") as usize;
        let fc = case["cutoff_hz"].as_f64().expect("fc");
        let fs = case["sample_rate_hz"].as_f64().expect("fs");
        let f = Butterworth::lowpass(n, fc, fs).expect("valid");
        let (b, a) = polynomials(&f);
        // b is tiny for low cutoffs: compare relative to its own size.
        let b_ref = vec_of(&case["b"]);
        let b_scale = b_ref.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
        let b_err = b
            .iter()
            .zip(&b_ref)
            .map(|(u, v)| (u - v).abs())
            .fold(0.0, f64::max);
        assert!(b_err / b_scale < 1e-12, "order {n}: b {b:?} vs {b_ref:?}");
        assert!(
            rel_err(&a, &vec_of(&case["a"])) < 1e-12,
            "order {n}: a {a:?}"
        );
    }
}

#[test]
fn dc_gain_is_one() {
    let f = FilterSettings::default()
        .coordinate_filter(100.0)
        .expect("valid");
    let y = f.apply(&[2.5; 100]).expect("filters");
    assert!(y.iter().all(|v| (v - 2.5).abs() < 1e-12), "{y:?}");
    assert!((f.gain_at(0.0) - 1.0).abs() < 1e-14);
}

/// Amplitude and phase of the component at `freq` of `y` over samples `range` (least
/// squares on sin and cos, exact for a pure sinusoid over whole periods).
fn sinusoid_fit(y: &[f64], fs: f64, freq: f64, range: std::ops::Range<usize>) -> (f64, f64) {
    let (mut s, mut c) = (0.0, 0.0);
    let m = range.len() as f64;
    for i in range {
        let w = 2.0 * std::f64::consts::PI * freq * i as f64 / fs;
        s += y[i] * w.sin();
        c += y[i] * w.cos();
    }
    let (a, b) = (2.0 * s / m, 2.0 * c / m);
    ((a * a + b * b).sqrt(), b.atan2(a))
}

#[test]
fn gain_at_cutoff_and_zero_phase() {
    let fs = 100.0;
    let n = 2000;
    // Whole periods of 6 Hz and 2 Hz in the middle 1000 samples (10 s).
    let mid = 500..1500;
    for (correction, want) in [(false, 0.5), (true, std::f64::consts::FRAC_1_SQRT_2)] {
        let f = ZeroLagLowpass::new(4, 6.0, fs, None, correction).expect("valid");
        for freq in [6.0, 2.0] {
            let x: Vec<f64> = (0..n)
                .map(|i| (2.0 * std::f64::consts::PI * freq * i as f64 / fs + 0.4).sin())
                .collect();
            let y = f.apply(&x).expect("filters");
            let (ax, px) = sinusoid_fit(&x, fs, freq, mid.clone());
            let (ay, py) = sinusoid_fit(&y, fs, freq, mid.clone());
            let gain = ay / ax;
            assert!(
                (gain - f.gain_at(freq)).abs() < 1e-6,
                "{freq} Hz: gain {gain} vs response {}",
                f.gain_at(freq)
            );
            if freq == 6.0 {
                // -6.02 dB uncorrected, -3.01 dB corrected.
                assert!((gain - want).abs() < 1e-6, "gain at cutoff {gain}");
            }
            assert!((py - px).abs() < 1e-9, "{freq} Hz: phase shift {}", py - px);
        }
    }
}

#[test]
fn nan_input_names_the_index() {
    let f = FilterSettings::default()
        .coordinate_filter(100.0)
        .expect("valid");
    let mut x = vec![1.0; 50];
    x[37] = f64::NAN;
    match f.apply(&x) {
        Err(Error::InvalidValue { what, .. }) => assert!(what.contains("37"), "{what}"),
        other => panic!("expected InvalidValue, got {other:?}"),
    }
    let mut data = vec![0.0; 30 * 3];
    data[10 * 3 + 2] = f64::INFINITY;
    match f.apply_channels(&data, 3) {
        Err(e @ Error::InvalidValue { .. }) => {
            let msg = e.to_string();
            assert!(
                msg.contains("frame 10") && msg.contains("channel 2"),
                "{msg}"
            );
        }
        other => panic!("expected InvalidValue, got {other:?}"),
    }
}

#[test]
fn short_signal_and_bad_cutoff_are_errors() {
    let f = FilterSettings::default()
        .coordinate_filter(100.0)
        .expect("valid");
    // Default padding is 9 samples: 9 samples are too few, 10 are enough.
    assert!(matches!(
        f.apply(&[1.0; 9]),
        Err(Error::ShapeMismatch { .. })
    ));
    assert!(f.apply(&[1.0; 10]).is_ok());
    assert!(matches!(
        ZeroLagLowpass::new(4, 50.0, 100.0, None, false),
        Err(Error::InvalidValue { .. })
    ));
    assert!(matches!(
        ZeroLagLowpass::new(4, 60.0, 100.0, None, false),
        Err(Error::InvalidValue { .. })
    ));
    assert!(
        FilterSettings {
            coordinate_cutoff_hz: 80.0,
            ..Default::default()
        }
        .coordinate_filter(100.0)
        .is_err()
    );
}

#[test]
fn channels_filter_like_single_signals() {
    let f = FilterSettings::default()
        .coordinate_filter(100.0)
        .expect("valid");
    let (n, nc) = (80, 3);
    let data: Vec<f64> = (0..n * nc)
        .map(|i| ((i / nc) as f64 * 0.1 * (1 + i % nc) as f64).sin())
        .collect();
    let out = f.apply_channels(&data, nc).expect("filters");
    for c in 0..nc {
        let col: Vec<f64> = (0..n).map(|i| data[i * nc + c]).collect();
        let y = f.apply(&col).expect("filters");
        for i in 0..n {
            assert_eq!(out[i * nc + c], y[i]);
        }
    }
}

// ------------------------------------------------------------------------------------------
// Splines
// ------------------------------------------------------------------------------------------

#[test]
fn splines_match_scipy() {
    for case in reference()["splines"].as_array().expect("splines") {
        let t = vec_of(&case["t"]);
        let y = vec_of(&case["y"]);
        let te = vec_of(&case["t_eval"]);
        for (key, kind) in [
            ("natural", SplineKind::CubicNatural),
            ("not-a-knot", SplineKind::CubicNotAKnot),
            ("quintic", SplineKind::QuinticNotAKnot),
        ] {
            let Some(want) = case.get(key) else { continue };
            let s = MultiSpline::new(kind, &t, &y, 1).expect("builds");
            let mut got = [Vec::new(), Vec::new(), Vec::new()];
            let mut o = [0.0; 3];
            for &ti in &te {
                s.eval_channel_into(0, ti, &mut o);
                for d in 0..3 {
                    got[d].push(o[d]);
                }
            }
            for (d, name) in ["y", "dy", "ddy"].iter().enumerate() {
                let err = rel_err(&got[d], &vec_of(&want[*name]));
                assert!(
                    err < TOL,
                    "{key} with {} points, {name}: error {err:e}",
                    t.len()
                );
            }
        }
    }
}

fn uneven_grid(n: usize) -> Vec<f64> {
    let mut t = vec![0.3];
    for i in 1..n {
        t.push(t[i - 1] + 0.01 * (1.0 + 0.6 * ((i * 7919) % 13) as f64 / 13.0));
    }
    t
}

/// p(t) with coefficients c (powers of t) and its first two derivatives.
fn poly(c: &[f64], t: f64) -> [f64; 3] {
    let mut out = [0.0; 3];
    for (k, ck) in c.iter().enumerate() {
        let kf = k as f64;
        out[0] += ck * t.powi(k as i32);
        if k >= 1 {
            out[1] += kf * ck * t.powi(k as i32 - 1);
        }
        if k >= 2 {
            out[2] += kf * (kf - 1.0) * ck * t.powi(k as i32 - 2);
        }
    }
    out
}

#[test]
fn polynomials_are_reproduced() {
    let t = uneven_grid(30);
    // Shift to the grid's middle so the polynomial is well scaled.
    let tm = 0.5 * (t[0] + t[29]);
    let cubic = [0.3, -1.2, 4.0, 25.0];
    let quintic = [0.3, -1.2, 4.0, 25.0, -60.0, 300.0];
    let check = |c: &[f64], eval: &dyn Fn(f64) -> (f64, f64, f64), what: &str| {
        for i in 0..=290 {
            let ti = t[0] + (t[29] - t[0]) * i as f64 / 290.0;
            let want = poly(c, ti - tm);
            let (y, dy, ddy) = eval(ti);
            assert!(
                (y - want[0]).abs() < 1e-12,
                "{what} y at {ti}: {y} vs {}",
                want[0]
            );
            assert!(
                (dy - want[1]).abs() < 1e-9,
                "{what} dy at {ti}: {dy} vs {}",
                want[1]
            );
            assert!(
                (ddy - want[2]).abs() < 1e-6,
                "{what} ddy: {ddy} vs {}",
                want[2]
            );
        }
    };
    let y3: Vec<f64> = t.iter().map(|&ti| poly(&cubic, ti - tm)[0]).collect();
    let s = CubicSpline::not_a_knot(&t, &y3).expect("builds");
    check(&cubic, &|x| s.eval(x), "not-a-knot cubic");
    let y5: Vec<f64> = t.iter().map(|&ti| poly(&quintic, ti - tm)[0]).collect();
    let s = QuinticSpline::new(&t, &y5).expect("builds");
    check(&quintic, &|x| s.eval(x), "quintic");
    // A natural cubic reproduces straight lines.
    let line = [0.7, -2.0];
    let yl: Vec<f64> = t.iter().map(|&ti| poly(&line, ti - tm)[0]).collect();
    let s = CubicSpline::natural(&t, &yl).expect("builds");
    check(&line, &|x| s.eval(x), "natural cubic");
}

#[test]
fn derivatives_match_finite_differences() {
    let t = uneven_grid(40);
    let y: Vec<f64> = t.iter().map(|&ti| (20.0 * ti).sin() + ti * ti).collect();
    let splines: Vec<(&str, MultiSpline)> = vec![
        (
            "natural",
            MultiSpline::cubic_natural(&t, &y, 1).expect("ok"),
        ),
        (
            "not-a-knot",
            MultiSpline::cubic_not_a_knot(&t, &y, 1).expect("ok"),
        ),
        ("quintic", MultiSpline::quintic(&t, &y, 1).expect("ok")),
    ];
    let h = 1e-6;
    for (name, s) in &splines {
        for i in 0..t.len() - 1 {
            // Points inside each interval, away from the knots (derivatives of order
            // degree are discontinuous there).
            let ti = t[i] + 0.37 * (t[i + 1] - t[i]);
            let (mut lo, mut mid, mut hi) = ([0.0; 3], [0.0; 3], [0.0; 3]);
            s.eval_channel_into(0, ti - h, &mut lo);
            s.eval_channel_into(0, ti, &mut mid);
            s.eval_channel_into(0, ti + h, &mut hi);
            let fd1 = (hi[0] - lo[0]) / (2.0 * h);
            let fd2 = (hi[1] - lo[1]) / (2.0 * h);
            assert!(
                (fd1 - mid[1]).abs() < 1e-6 * (1.0 + mid[1].abs()),
                "{name} dy"
            );
            assert!(
                (fd2 - mid[2]).abs() < 1e-5 * (1.0 + mid[2].abs()),
                "{name} ddy"
            );
        }
        // Interpolates the data.
        for (ti, yi) in t.iter().zip(&y) {
            let mut o = [0.0; 3];
            s.eval_channel_into(0, *ti, &mut o);
            assert!((o[0] - yi).abs() < 1e-13, "{name} at knot");
        }
    }
}

#[test]
fn multi_spline_equals_single_channel_splines() {
    let t = uneven_grid(20);
    let nc = 4;
    let data: Vec<f64> = (0..t.len() * nc)
        .map(|i| ((i / nc) as f64 * 0.3 + (i % nc) as f64).cos())
        .collect();
    let multi = MultiSpline::quintic(&t, &data, nc).expect("builds");
    let (mut y, mut dy, mut ddy) = (vec![0.0; nc], vec![0.0; nc], vec![0.0; nc]);
    for c in 0..nc {
        let col: Vec<f64> = (0..t.len()).map(|i| data[i * nc + c]).collect();
        let single = QuinticSpline::new(&t, &col).expect("builds");
        for k in 0..50 {
            let ti = t[0] + (t[19] - t[0]) * k as f64 / 49.0;
            multi
                .eval_all(ti, &mut y, &mut dy, &mut ddy)
                .expect("shapes");
            let (a, b, d) = single.eval(ti);
            assert_eq!((y[c], dy[c], ddy[c]), (a, b, d));
        }
    }
    assert!(matches!(
        multi.eval_all(0.5, &mut [0.0; 3], &mut dy, &mut ddy),
        Err(Error::ShapeMismatch { .. })
    ));
}

// ------------------------------------------------------------------------------------------
// Resampling
// ------------------------------------------------------------------------------------------

#[test]
fn resampling() {
    let t = uneven_grid(12);
    let nc = 2;
    let data: Vec<f64> = t
        .iter()
        .flat_map(|&ti| [2.0 * ti - 1.0, 3.0 - ti])
        .collect();
    let t_dst: Vec<f64> = (0..25)
        .map(|k| t[0] + (t[11] - t[0]) * k as f64 / 24.0)
        .collect();
    let lin = resample_linear(&t, &data, nc, &t_dst).expect("inside");
    for (k, &ti) in t_dst.iter().enumerate() {
        assert!((lin[2 * k] - (2.0 * ti - 1.0)).abs() < 1e-14);
        assert!((lin[2 * k + 1] - (3.0 - ti)).abs() < 1e-14);
    }
    for kind in [
        SplineKind::CubicNatural,
        SplineKind::CubicNotAKnot,
        SplineKind::QuinticNotAKnot,
    ] {
        let sp = resample_spline(kind, &t, &data, nc, &t_dst).expect("inside");
        assert!(rel_err(&sp, &lin) < 1e-12, "{kind:?}");
    }
    // Outside the source range: refused, with the distance.
    let late = [t[11] + 0.25];
    match resample_linear(&t, &data, nc, &late) {
        Err(e @ Error::InvalidValue { .. }) => {
            let msg = e.to_string();
            assert!(msg.contains("t_dst[0]") && msg.contains("0.25"), "{msg}");
            assert!(msg.contains("after the last"), "{msg}");
        }
        other => panic!("expected InvalidValue, got {other:?}"),
    }
    let early = [t[0], t[0] - 0.1];
    match resample_spline(SplineKind::CubicNotAKnot, &t, &data, nc, &early) {
        Err(e @ Error::InvalidValue { .. }) => {
            let msg = e.to_string();
            assert!(
                msg.contains("t_dst[1]") && msg.contains("before the first"),
                "{msg}"
            );
        }
        other => panic!("expected InvalidValue, got {other:?}"),
    }
    assert!(matches!(
        resample_linear(&t, &data[..5], nc, &t_dst),
        Err(Error::ShapeMismatch { .. })
    ));
}
