//! The REA frame step equals the solution of the same problem posed to an independent
//! convex solver: Clarabel solves  min ½ δᵀ Σ⁻¹ δ  s.t.  A δ = b  as a QP with equality
//! (zero-cone) constraints, on random problems and on the built-in model's whole-body
//! equations.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, SupportedConeT};
use faer::Mat;
use rea_core::builtin::full_body;
use rea_core::data::Data;
use rea_core::rea::frame::FrameStep;
use rea_core::rng::Rng;
use rea_core::spatial::Vec3;
use rea_core::testing::random_state;
use rea_core::whole_body::{n_unknowns, whole_body_equations};

fn dense_to_csc(m: usize, n: usize, f: impl Fn(usize, usize) -> f64) -> CscMatrix<f64> {
    let (mut colptr, mut rowval, mut nzval) = (vec![0usize], Vec::new(), Vec::new());
    for j in 0..n {
        for i in 0..m {
            let v = f(i, j);
            if v != 0.0 {
                rowval.push(i);
                nzval.push(v);
            }
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(m, n, colptr, rowval, nzval)
}

fn clarabel_step(a: &Mat<f64>, var: &[f64], b: &[f64; 6]) -> Vec<f64> {
    let n = a.ncols();
    // Upper triangle of P = Σ⁻¹ (diagonal).
    let p = dense_to_csc(n, n, |i, j| if i == j { 1.0 / var[i] } else { 0.0 });
    let q = vec![0.0; n];
    let ac = dense_to_csc(6, n, |i, j| a[(i, j)]);
    let cones = [SupportedConeT::ZeroConeT(6)];
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .tol_gap_abs(1e-14)
        .tol_gap_rel(1e-14)
        .tol_feas(1e-14)
        .build()
        .expect("settings");
    let mut solver = DefaultSolver::new(&p, &q, &ac, b, &cones, settings).expect("solver");
    solver.solve();
    solver.solution.x.clone()
}

#[test]
fn frame_step_equals_clarabel_on_random_problems() {
    let mut r = Rng::new(3);
    for trial in 0..5 {
        let n = 12 + 7 * trial;
        let a = Mat::from_fn(6, n, |_, _| r.normal());
        let var: Vec<f64> = (0..n).map(|_| r.range(0.2, 5.0)).collect();
        let b = [
            r.normal(),
            r.normal(),
            r.normal(),
            r.normal(),
            r.normal(),
            r.normal(),
        ];
        let mut fs = FrameStep::new(n);
        let mut d = vec![0.0; n];
        fs.solve_diagonal(a.as_ref(), &var, &b, &mut d);
        let c = clarabel_step(&a, &var, &b);
        let scale = d.iter().fold(1e-12f64, |m, v| m.max(v.abs()));
        for j in 0..n {
            assert!(
                (d[j] - c[j]).abs() < 1e-6 * scale,
                "trial {trial} unknown {j}: {} vs {}",
                d[j],
                c[j]
            );
        }
    }
}

#[test]
fn frame_step_equals_clarabel_on_the_whole_body_equations() {
    // Realistic scaling: reaction SDs of the paper do not suit an interior-point method
    // (1e-14 variances), so the reactions get 1 N / 1 Nm here; the accelerations the paper's.
    let model = full_body(1.75, 72.0).expect("model");
    let mut data = Data::new(&model);
    let (q, qd, _) = random_state(&model, 4);
    let points = [Vec3::new(0.1, 0.0, 0.1), Vec3::new(-0.3, 0.0, -0.1)];
    let n = n_unknowns(&model, 2);
    let mut a = Mat::<f64>::zeros(6, n);
    let mut f = [0.0; 6];
    whole_body_equations(&model, &mut data, &q, &qd, &points, a.as_mut(), &mut f).expect("shape");
    let roots = model.root_coordinates();
    let var: Vec<f64> = (0..n)
        .map(|j| {
            if j < 12 {
                1.0
            } else {
                let c = j - 12;
                if roots.contains(&c) {
                    if c < 3 { 100.0 } else { 1.0 }
                } else {
                    1.0
                }
            }
        })
        .collect();
    let b = [12.0, -30.0, 5.0, 4.0, -2.0, 7.0];
    let mut fs = FrameStep::new(n);
    let mut d = vec![0.0; n];
    fs.solve_diagonal(a.as_ref(), &var, &b, &mut d);
    let c = clarabel_step(&a, &var, &b);
    let scale = d.iter().fold(1e-12f64, |m, v| m.max(v.abs()));
    for j in 0..n {
        assert!(
            (d[j] - c[j]).abs() < 1e-6 * scale,
            "unknown {j}: {} vs {}",
            d[j],
            c[j]
        );
    }
}
