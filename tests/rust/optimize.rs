//! Integration tests of `rea_core::optimize`: closed-form minima (Rosenbrock, quadratics,
//! noise-free curve fits), bounds, non-finite costs, budgets, cancellation and determinism
//! across thread counts.

use std::ops::ControlFlow;

use rea_core::optimize::{
    InitialStep, Method, NoObserver, OptimizeResult, OptimizeSettings, ParallelCost,
    ParallelLeastSquares, Progress, Status, minimize, minimize_least_squares,
    minimize_least_squares_problem, minimize_problem,
};

const ALL: [Method; 3] = [
    Method::NelderMead,
    Method::Bobyqa,
    Method::LevenbergMarquardt,
];

fn settings(method: Method) -> OptimizeSettings {
    OptimizeSettings {
        method,
        ..Default::default()
    }
}

fn max_abs_err(x: &[f64], want: &[f64]) -> f64 {
    x.iter()
        .zip(want)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max)
}

/// Chained Rosenbrock residuals: r_{2i} = 10 (x_{i+1} - x_i²), r_{2i+1} = 1 - x_i.
/// Minimum 0 at x = 1 (for n = 2 the classic function).
fn rosenbrock_residuals(x: &[f64], r: &mut [f64]) {
    for i in 0..x.len() - 1 {
        r[2 * i] = 10.0 * (x[i + 1] - x[i] * x[i]);
        r[2 * i + 1] = 1.0 - x[i];
    }
}

fn rosenbrock(x: &[f64]) -> f64 {
    let mut r = vec![0.0; 2 * (x.len() - 1)];
    rosenbrock_residuals(x, &mut r);
    r.iter().map(|v| v * v).sum()
}

/// Run one method on a least-squares problem (LM on the residuals, the others on the sum).
fn run_ls(
    method: Method,
    r: impl FnMut(&[f64], &mut [f64]),
    m: usize,
    x0: &[f64],
    s: &OptimizeSettings,
) -> OptimizeResult {
    let s = OptimizeSettings {
        method,
        ..s.clone()
    };
    minimize_least_squares(r, m, x0, &s, &mut NoObserver).expect("valid settings")
}

#[test]
fn rosenbrock_2d_all_methods() {
    for method in ALL {
        let s = OptimizeSettings {
            max_evaluations: 5000,
            f_tol: 1e-14,
            x_tol: 1e-8,
            initial_step: InitialStep::Uniform(0.5),
            bounds: Some((vec![-5.0, -5.0], vec![5.0, 5.0])),
            ..settings(method)
        };
        let res = run_ls(method, rosenbrock_residuals, 2, &[-1.2, 1.0], &s);
        assert_eq!(res.status, Status::Converged, "{method:?}: {res:?}");
        assert!(
            max_abs_err(&res.x, &[1.0, 1.0]) < 1e-5,
            "{method:?}: x = {:?}",
            res.x
        );
        assert!(res.evaluations <= 5000);
    }
}

#[test]
fn nelder_mead_standard_coefficients() {
    let s = OptimizeSettings {
        max_evaluations: 5000,
        f_tol: 1e-14,
        x_tol: 1e-8,
        adaptive: false,
        initial_step: InitialStep::Uniform(0.5),
        ..settings(Method::NelderMead)
    };
    let res = run_ls(
        Method::NelderMead,
        rosenbrock_residuals,
        2,
        &[-1.2, 1.0],
        &s,
    );
    assert_eq!(res.status, Status::Converged);
    assert!(max_abs_err(&res.x, &[1.0, 1.0]) < 1e-5, "{:?}", res.x);
    // At n = 2 the adaptive coefficients equal the standard ones: same run.
    let adaptive = run_ls(
        Method::NelderMead,
        rosenbrock_residuals,
        2,
        &[-1.2, 1.0],
        &OptimizeSettings {
            adaptive: true,
            ..s.clone()
        },
    );
    assert_eq!(adaptive.x, res.x);
    assert_eq!(adaptive.evaluations, res.evaluations);
}

#[test]
fn rosenbrock_10d_all_methods() {
    let n = 10;
    let x0 = vec![0.0; n];
    for method in ALL {
        let s = OptimizeSettings {
            max_evaluations: 200_000,
            f_tol: 1e-16,
            x_tol: 1e-9,
            initial_step: InitialStep::Uniform(0.5),
            max_restarts: 5,
            ..settings(method)
        };
        let res = run_ls(method, rosenbrock_residuals, 2 * (n - 1), &x0, &s);
        // The chained Rosenbrock function has a second local minimum near x_0 = -1 for
        // n >= 4 (BOBYQA finds it from the start -1.2, 1, -1.2, ...); from 0 all three
        // methods reach the global one.
        assert!(
            max_abs_err(&res.x, &vec![1.0; n]) < 1e-4,
            "{method:?}: {:?} cost {} after {} evaluations ({:?})",
            res.x,
            res.cost,
            res.evaluations,
            res.status
        );
    }
}

/// A coupled quadratic with known minimum c: f = Σ_i w_i (d_i + 0.5 d_{i+1})², d = x - c.
/// Residuals r_i = sqrt(w_i) (d_i + 0.5 d_{i+1}) (upper bidiagonal, nonsingular).
fn quadratic_residuals(c: &[f64]) -> impl Fn(&[f64], &mut [f64]) + Sync + '_ {
    move |x: &[f64], r: &mut [f64]| {
        let n = x.len();
        for i in 0..n {
            let w = 1.0 + i as f64 / n as f64 * 9.0;
            let next = if i + 1 < n { x[i + 1] - c[i + 1] } else { 0.0 };
            r[i] = w.sqrt() * (x[i] - c[i] + 0.5 * next);
        }
    }
}

fn quadratic_case(n: usize, methods: &[Method], max_evaluations: usize) {
    let c: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin()).collect();
    let x0 = vec![0.0; n];
    for &method in methods {
        let s = OptimizeSettings {
            max_evaluations,
            f_tol: 1e-16,
            x_tol: 1e-8,
            initial_step: InitialStep::Uniform(0.3),
            max_restarts: 3,
            ..settings(method)
        };
        let res = run_ls(method, quadratic_residuals(&c), n, &x0, &s);
        let tol = if method == Method::NelderMead {
            1e-4
        } else {
            1e-6
        };
        assert!(
            max_abs_err(&res.x, &c) < tol,
            "n = {n}, {method:?}: error {} cost {} after {} evaluations ({:?})",
            max_abs_err(&res.x, &c),
            res.cost,
            res.evaluations,
            res.status
        );
    }
}

#[test]
fn quadratic_20d_all_methods() {
    quadratic_case(20, &ALL, 200_000);
}

#[test]
fn quadratic_60d() {
    quadratic_case(60, &[Method::Bobyqa, Method::LevenbergMarquardt], 20_000);
    quadratic_case(60, &[Method::NelderMead], 100_000);
}

/// y(t) = a exp(-b t) + c sin(ω t): noise-free data from known parameters is fitted exactly.
#[test]
fn curve_fit_noise_free_is_exact() {
    let truth = [2.0, 1.3, 0.5, 3.0];
    let t: Vec<f64> = (0..40).map(|i| i as f64 * 0.1).collect();
    let model = |p: &[f64], t: f64| p[0] * (-p[1] * t).exp() + p[2] * (p[3] * t).sin();
    let y: Vec<f64> = t.iter().map(|&ti| model(&truth, ti)).collect();
    let resid = |p: &[f64], r: &mut [f64]| {
        for i in 0..t.len() {
            r[i] = model(p, t[i]) - y[i];
        }
    };
    let x0 = [1.5, 1.0, 0.8, 2.8];
    let s = OptimizeSettings {
        method: Method::LevenbergMarquardt,
        f_tol: 1e-20,
        g_tol: 1e-14,
        x_tol: 1e-12,
        ..Default::default()
    };
    let res = minimize_least_squares(resid, t.len(), &x0, &s, &mut NoObserver).expect("ok");
    assert_eq!(res.status, Status::Converged);
    assert!(max_abs_err(&res.x, &truth) < 1e-8, "{:?}", res.x);
    assert!(res.cost < 1e-20, "cost {}", res.cost);

    for method in [Method::Bobyqa, Method::NelderMead] {
        let s = OptimizeSettings {
            method,
            max_evaluations: 20_000,
            f_tol: 1e-18,
            x_tol: 1e-9,
            initial_step: InitialStep::Uniform(0.2),
            max_restarts: 3,
            ..Default::default()
        };
        let res = minimize_least_squares(resid, t.len(), &x0, &s, &mut NoObserver).expect("ok");
        assert!(
            max_abs_err(&res.x, &truth) < 1e-5,
            "{method:?}: {:?} {:?}",
            res.x,
            res.status
        );
    }
}

/// Minimum of (x-2)² + (y+3)² + (z-0.5)² in the box [-1, 1]³ is at (1, -1, 0.5).
#[test]
fn bounds_active_at_solution() {
    let resid = |x: &[f64], r: &mut [f64]| {
        r[0] = x[0] - 2.0;
        r[1] = x[1] + 3.0;
        r[2] = x[2] - 0.5;
    };
    for method in ALL {
        let s = OptimizeSettings {
            bounds: Some((vec![-1.0; 3], vec![1.0; 3])),
            initial_step: InitialStep::Uniform(0.25),
            f_tol: 1e-14,
            x_tol: 1e-9,
            ..settings(method)
        };
        let mut inside = true;
        let res = minimize_least_squares(
            |x: &[f64], r: &mut [f64]| {
                inside &= x.iter().all(|v| (-1.0..=1.0).contains(v));
                resid(x, r)
            },
            3,
            &[0.0, 0.0, 0.0],
            &s,
            &mut NoObserver,
        )
        .expect("ok");
        assert!(inside, "{method:?} evaluated outside the box");
        assert!(
            max_abs_err(&res.x, &[1.0, -1.0, 0.5]) < 1e-6,
            "{method:?}: {:?} ({:?})",
            res.x,
            res.status
        );
    }
}

/// NaN where x + y > 4 (a "diverged simulation"); the finite minimum (1, 2) is still found,
/// from a start next to the NaN region and with steps that reach into it.
#[test]
fn nan_in_part_of_domain() {
    let resid = |x: &[f64], r: &mut [f64]| {
        if x[0] + x[1] > 4.0 {
            r.fill(f64::NAN);
        } else {
            r[0] = x[0] - 1.0;
            r[1] = 2.0 * (x[1] - 2.0);
            r[2] = 0.3 * (x[0] - 1.0) * (x[1] - 2.0);
        }
    };
    for method in ALL {
        let s = OptimizeSettings {
            initial_step: InitialStep::Uniform(1.0),
            f_tol: 1e-14,
            x_tol: 1e-9,
            ..settings(method)
        };
        let res = run_ls(method, resid, 3, &[3.0, 0.8], &s);
        assert!(
            max_abs_err(&res.x, &[1.0, 2.0]) < 1e-5,
            "{method:?}: {:?} ({:?})",
            res.x,
            res.status
        );
        assert!(res.cost.is_finite());
    }
}

#[test]
fn nan_everywhere_terminates() {
    for method in ALL {
        let s = OptimizeSettings {
            max_evaluations: 100_000,
            ..settings(method)
        };
        let res = run_ls(
            method,
            |_x: &[f64], r: &mut [f64]| r.fill(f64::NAN),
            2,
            &[0.5; 5],
            &s,
        );
        assert_eq!(res.status, Status::Stalled, "{method:?}");
        assert_eq!(res.cost, f64::INFINITY);
        assert_eq!(res.x, vec![0.5; 5]);
        assert!(res.evaluations < 1000, "{method:?}: {}", res.evaluations);
    }
    // Scalar interface, infinite costs.
    for method in [Method::NelderMead, Method::Bobyqa] {
        let res = minimize(
            |_x: &[f64]| f64::INFINITY,
            &[1.0, 2.0],
            &settings(method),
            &mut NoObserver,
        )
        .expect("ok");
        assert_eq!(res.status, Status::Stalled, "{method:?}");
    }
}

#[test]
fn evaluation_budget_respected() {
    let n = 10;
    let x0 = vec![-1.0; n];
    for method in ALL {
        for budget in [1, 5, 11, 23, 57, 200] {
            let s = OptimizeSettings {
                max_evaluations: budget,
                ..settings(method)
            };
            let mut count = 0;
            let res = minimize_least_squares(
                |x: &[f64], r: &mut [f64]| {
                    count += 1;
                    rosenbrock_residuals(x, r)
                },
                2 * (n - 1),
                &x0,
                &s,
                &mut NoObserver,
            )
            .expect("ok");
            assert!(count <= budget, "{method:?}: {count} > {budget}");
            assert_eq!(count, res.evaluations, "{method:?}");
            assert_eq!(
                res.status,
                Status::MaxEvaluations,
                "{method:?} budget {budget}"
            );
            assert!(res.cost <= rosenbrock(&x0) || count == 0);
        }
    }
}

#[test]
fn max_iterations_respected() {
    for method in ALL {
        let s = OptimizeSettings {
            max_iterations: Some(3),
            ..settings(method)
        };
        let res = run_ls(method, rosenbrock_residuals, 2, &[-1.2, 1.0], &s);
        assert_eq!(res.status, Status::MaxIterations, "{method:?}");
        assert_eq!(res.iterations, 3, "{method:?}");
    }
}

#[test]
fn observer_cancels() {
    for method in ALL {
        let mut seen = 0;
        let mut obs = |p: &Progress| {
            seen += 1;
            if p.iteration >= 4 {
                ControlFlow::Break(())
            } else {
                ControlFlow::Continue(())
            }
        };
        let s = settings(method);
        let res = minimize_least_squares(rosenbrock_residuals, 2, &[-1.2, 1.0], &s, &mut obs)
            .expect("ok");
        assert_eq!(res.status, Status::Cancelled, "{method:?}");
        assert_eq!(res.history.len(), seen);
        let last = res.history.last().expect("history");
        assert_eq!(last.iteration, 4);
        // After cancelling, no further real evaluation happens.
        assert_eq!(last.evaluations, res.evaluations, "{method:?}");
        // History is monotone in evaluations and best cost.
        for w in res.history.windows(2) {
            assert!(w[1].evaluations >= w[0].evaluations);
            assert!(w[1].best_cost <= w[0].best_cost);
        }
    }
}

/// Results are bit-identical for 1 and 2 threads (batches evaluated in parallel, reduced
/// sequentially), and equal to the sequential adapter.
#[test]
fn deterministic_across_thread_counts() {
    let n = 12;
    let c: Vec<f64> = (0..n).map(|i| 0.1 * i as f64 - 0.4).collect();
    let x0 = vec![0.3; n];
    let run_in = |threads: usize, method: Method| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("pool");
        pool.install(|| {
            let s = OptimizeSettings {
                max_evaluations: 4000,
                ..settings(method)
            };
            let f = |x: &[f64], r: &mut [f64]| {
                quadratic_residuals(&c)(x, &mut r[..n]);
                r[n] = 0.1 * (x[0] * x[1]).sin(); // a little nonlinearity
                rosenbrock_residuals(&x[..3], &mut r[n + 1..n + 5]);
            };
            match method {
                Method::LevenbergMarquardt => {
                    let mut p = ParallelLeastSquares::new(f, n + 5);
                    minimize_least_squares_problem(&mut p, &x0, &s, &mut NoObserver)
                }
                _ => {
                    let mut p = ParallelCost(|x: &[f64]| {
                        let mut r = vec![0.0; n + 5];
                        f(x, &mut r);
                        r.iter().map(|v| v * v).sum::<f64>()
                    });
                    minimize_problem(&mut p, &x0, &s, &mut NoObserver)
                }
            }
            .expect("ok")
        })
    };
    for method in ALL {
        let a = run_in(1, method);
        let b = run_in(2, method);
        assert_eq!(a.evaluations, b.evaluations, "{method:?}");
        assert_eq!(a.cost.to_bits(), b.cost.to_bits(), "{method:?}");
        for (u, v) in a.x.iter().zip(&b.x) {
            assert_eq!(u.to_bits(), v.to_bits(), "{method:?}");
        }
        assert_eq!(a.history, b.history, "{method:?}");
    }
}

#[test]
fn fixed_variable_by_equal_bounds() {
    for method in ALL {
        let s = OptimizeSettings {
            bounds: Some((vec![-5.0, 0.7], vec![5.0, 0.7])),
            f_tol: 1e-14,
            x_tol: 1e-9,
            ..settings(method)
        };
        let res = run_ls(
            method,
            |x: &[f64], r: &mut [f64]| {
                r[0] = x[0] - 2.0 * x[1];
                r[1] = x[1] - 1.0;
            },
            2,
            &[0.0, 0.0],
            &s,
        );
        assert_eq!(res.x[1], 0.7, "{method:?}");
        assert!((res.x[0] - 1.4).abs() < 1e-6, "{method:?}: {:?}", res.x);
    }
}

/// Levenberg-Marquardt's damping is relative to `diag(JᵀJ)` (Marquardt's scaling), so
/// scaling every residual by `c` (JᵀJ by `c²`) must not change the search: the same steps,
/// iteration by iteration. With the earlier `λ0 = τ max diag(JᵀJ)` the damping grew with
/// `c²` (here 1e6 x): a longer REA horizon has a larger `JᵀJ`, and the search crawled with
/// shortened steps (session 12, `rea bench scaling`: 20 -> 13 iterations on 3 s).
#[test]
fn levenberg_marquardt_is_invariant_to_the_residuals_scale() {
    let c = 1000.0;
    let scaled = move |x: &[f64], r: &mut [f64]| {
        rosenbrock_residuals(x, r);
        r.iter_mut().for_each(|v| *v *= c);
    };
    let s = OptimizeSettings {
        max_iterations: Some(6),
        g_tol: 0.0,
        ..settings(Method::LevenbergMarquardt)
    };
    // Forward differences (sqrt(eps) steps) agree to about 1e-8 between the two scales.
    let x0 = [-1.2, 1.0];
    let a = run_ls(Method::LevenbergMarquardt, rosenbrock_residuals, 2, &x0, &s);
    let b = run_ls(Method::LevenbergMarquardt, scaled, 2, &x0, &s);
    assert_eq!(a.history.len(), b.history.len());
    for (pa, pb) in a.history.iter().zip(&b.history) {
        assert_eq!(pa.evaluations, pb.evaluations, "{pa:?} vs {pb:?}");
        let step = (pa.step_size_or_radius - pb.step_size_or_radius).abs();
        assert!(
            step <= 1e-6 * pa.step_size_or_radius.max(1e-12),
            "{pa:?} vs {pb:?}"
        );
        let cost = (pa.best_cost - pb.best_cost / (c * c)).abs();
        assert!(cost <= 1e-6 * pa.best_cost.max(1e-300), "{pa:?} vs {pb:?}");
    }
    assert!(max_abs_err(&a.x, &b.x) < 1e-6, "{:?} vs {:?}", a.x, b.x);
}
