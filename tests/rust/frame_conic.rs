//! The feasible (conic) frame step, `rea_core::rea::conic` (issue 6), checked against
//! independent oracles:
//! - with no inequality active it equals the closed-form step of `rea::frame` (1e-9);
//! - on constructed frames where the free step violates each constraint, the conic step's
//!   reactions satisfy the constraints written out here from first principles (centre of
//!   pressure from the wrench, Coulomb cone), and the whole-body equations still hold;
//! - the reduced QP (reactions only, accelerations in closed form), solved by rea's dense
//!   interior-point solver and by Clarabel, gives the same step as Clarabel on the unreduced
//!   problem (all 6N + nq unknowns, equality rows, the test's own cone rows);
//! - warm starts across a sequence of changing frames give the cold start's solutions;
//! - prescribed Cartesian accelerations (Appendix eq. 22) are met to 1e-9, checked with finite
//!   differences of point velocities; duplicated rows are least squares with the violation
//!   reported.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use faer::Mat;
use rea_core::builtin::full_body;
use rea_core::data::Data;
use rea_core::jacobian::{point_bias_acceleration, point_jacobian};
use rea_core::kinematics::{forward_kinematics_velocity, point_velocity};
use rea_core::model::Model;
use rea_core::rea::conic::{ConicProblem, ConicSettings, ConicSolver, ConicStatus, ConicStep};
use rea_core::rea::frame::FrameStep;
use rea_core::spatial::Vec3;
use rea_core::testing::{CONTACT_HALF_SIDE, ContactFrame};

#[path = "common/shared.rs"]
mod shared;
use shared::shared_dir;

/// One frame: two contacts on a horizontal floor, desired reactions (F, M per contact),
/// desired accelerations from a random state (`rea_core::testing::ContactFrame`).
type Frame = ContactFrame;

const HALF: f64 = CONTACT_HALF_SIDE; // half side of the square support polygons, m

fn frame(react: [[f64; 6]; 2], reaction_sd: f64, seed: u64) -> Frame {
    ContactFrame::new(react, reaction_sd, seed)
}

fn square(p: &Vec3) -> [Vec3; 4] {
    ContactFrame::square(p)
}

fn conic(fr: &Frame, s: &ConicSettings) -> (Vec<f64>, rea_core::rea::conic::ConicInfo, ConicStep) {
    let mut step = ConicStep::new(s, fr.model.nq(), &[4, 4], 0);
    let mut delta = vec![0.0; fr.x_star.len()];
    let info = fr.solve_conic(&mut step, &mut delta);
    (delta, info, step)
}

fn free(fr: &Frame) -> Vec<f64> {
    let n = fr.x_star.len();
    let mut fs = FrameStep::new(n);
    let mut d = vec![0.0; n];
    fs.solve_diagonal(fr.a.as_ref(), &fr.var, &fr.b, &mut d);
    d
}

/// The equation residual max |A δ − b|.
fn residual(fr: &Frame, delta: &[f64]) -> f64 {
    (0..6)
        .map(|r| {
            let s: f64 = (0..delta.len()).map(|j| fr.a[(r, j)] * delta[j]).sum();
            (s - fr.b[r]).abs()
        })
        .fold(0.0, f64::max)
}

/// Adjusted (F, M) of contact c.
fn wrench(fr: &Frame, delta: &[f64], c: usize) -> (Vec3, Vec3) {
    let x = |i: usize| fr.x_star[6 * c + i] + delta[6 * c + i];
    (Vec3::new(x(0), x(1), x(2)), Vec3::new(x(3), x(4), x(5)))
}

/// First-principles check of every constraint on a horizontal floor (Y up): the centre of
/// pressure is where the horizontal moment vanishes, ρ + (M_z/F_y, 0, −M_x/F_y).
fn check_feasible(fr: &Frame, delta: &[f64], s: &ConicSettings, tol: f64) {
    for c in 0..2 {
        let (f, m) = wrench(fr, delta, c);
        assert!(f.y >= -tol, "contact {c}: pulling force {}", f.y);
        let ft = f.x.hypot(f.z);
        assert!(
            ft <= s.friction_coefficient * f.y + tol,
            "contact {c}: |Ft| {ft} > μ Fy {}",
            s.friction_coefficient * f.y
        );
        if f.y > 1e-3 {
            let (dx, dz) = (m.z / f.y, -m.x / f.y);
            let lim = HALF + s.support_margin;
            assert!(
                dx.abs() <= lim + tol / f.y && dz.abs() <= lim + tol / f.y,
                "contact {c}: centre of pressure offset ({dx}, {dz}) outside ±{lim}"
            );
        } else {
            assert!(
                m.x.abs() < tol && m.z.abs() < tol,
                "contact {c}: moment without force"
            );
        }
        if s.free_moment {
            assert!(
                m.y.abs() <= s.free_moment_coefficient * f.y + tol,
                "contact {c}: free moment {} > {}",
                m.y,
                s.free_moment_coefficient * f.y
            );
        }
    }
}

fn exact() -> ConicSettings {
    ConicSettings {
        support_margin: 0.0,
        ..Default::default()
    }
}

const GOOD: [[f64; 6]; 2] = [
    [20.0, 400.0, -10.0, 1.0, 3.0, -2.0],
    [-15.0, 300.0, 5.0, -3.0, -1.0, 4.0],
];

#[test]
fn no_active_inequality_gives_the_closed_form_step() {
    for sd in [1e-7, 1.0] {
        let fr = frame(GOOD, sd, 11);
        let d_free = free(&fr);
        // Shortcut: the free step is returned as is.
        let (d, info, _) = conic(&fr, &exact());
        assert_eq!(
            info.status,
            ConicStatus::Free,
            "sd {sd}: {:?}",
            step_reports(&fr)
        );
        // Through each solver anyway: same step to 1e-9.
        for solver in [ConicSolver::Dense, ConicSolver::Clarabel] {
            let s = ConicSettings {
                always_solve: true,
                solver,
                ..exact()
            };
            let (d2, info2, _) = conic(&fr, &s);
            assert!(
                matches!(info2.status, ConicStatus::Solved) && !info2.fallback,
                "sd {sd} {solver:?}: {info2:?}"
            );
            for j in 0..d.len() {
                assert!(
                    (d[j] - d_free[j]).abs() < 1e-9 * (1.0 + d_free[j].abs()),
                    "sd {sd} unknown {j}: {} vs {}",
                    d[j],
                    d_free[j]
                );
                assert!(
                    (d2[j] - d_free[j]).abs() < 1e-9 * (1.0 + d_free[j].abs()),
                    "sd {sd} unknown {j} ({solver:?}): {} vs {}",
                    d2[j],
                    d_free[j]
                );
            }
            assert!(
                info.violation < 1e-9 && info2.violation < 1e-9,
                "{info:?} {info2:?}"
            );
        }
    }
}

/// Each case: desired reactions that violate exactly one constraint on contact 0.
fn violating_cases() -> Vec<(&'static str, [[f64; 6]; 2], usize)> {
    vec![
        ("unilateral", [[5.0, -40.0, 2.0, 0.0, 0.0, 0.0], GOOD[1]], 0),
        ("friction", [[450.0, 400.0, 0.0, 0.0, 0.0, 0.0], GOOD[1]], 1),
        // Centre of pressure 0.2 m in front of ρ (M_z = 0.2 F_y), outside ±0.08.
        (
            "center_of_pressure",
            [[10.0, 500.0, 0.0, 0.0, 0.0, 100.0], GOOD[1]],
            2,
        ),
        (
            "free_moment",
            [[10.0, 500.0, 0.0, 0.0, 40.0, 0.0], GOOD[1]],
            3,
        ),
    ]
}

#[test]
fn each_violated_constraint_is_enforced_and_the_equations_still_hold() {
    for (solver, (name, react, kind)) in [ConicSolver::Dense, ConicSolver::Clarabel]
        .into_iter()
        .flat_map(|s| violating_cases().into_iter().map(move |c| (s, c)))
    {
        let mut s = exact();
        s.free_moment = kind == 3;
        s.solver = solver;
        for sd in [1e-7, 1.0] {
            let fr = frame(react, sd, 5);
            let d_free = free(&fr);
            // The free step does violate it (first-principles check must fail).
            let r = std::panic::catch_unwind(|| check_feasible(&fr, &d_free, &s, 1e-6));
            assert!(r.is_err(), "{name}: the free step should violate it");
            let (d, info, step) = conic(&fr, &s);
            assert!(
                matches!(info.status, ConicStatus::Solved | ConicStatus::AlmostSolved)
                    && !info.fallback,
                "{name} {solver:?}: {info:?}"
            );
            check_feasible(&fr, &d, &s, 1e-6);
            assert!(residual(&fr, &d) < 1e-9, "{name}: {}", residual(&fr, &d));
            let rep = step.reports()[0];
            assert!(rep.free_violation[kind] > 1.0, "{name}: {rep:?}");
            assert!(rep.active[kind], "{name}: {rep:?}");
            // Contact 1 was feasible and stays untouched up to the coupling.
            assert!(step.reports()[1].free_violation.iter().all(|v| *v == 0.0));
        }
    }
}

fn csc(m: usize, n: usize, f: impl Fn(usize, usize) -> f64, upper: bool) -> CscMatrix<f64> {
    let (mut colptr, mut rowval, mut nzval) = (vec![0usize], Vec::new(), Vec::new());
    for j in 0..n {
        for i in 0..m {
            if upper && i > j {
                continue;
            }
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

/// Clarabel on the unreduced problem in whitened unknowns z = δ / σ: min ½‖z‖²,
/// A W z = b, and the cone rows written here for a horizontal floor and square polygons.
fn unreduced(fr: &Frame, s: &ConicSettings) -> Vec<f64> {
    let n = fr.x_star.len();
    let sd: Vec<f64> = fr.var.iter().map(|v| v.sqrt()).collect();
    let p = csc(n, n, |i, j| if i == j { 1.0 } else { 0.0 }, true);
    // Rows as (coefficients on x_c = [F; M] of contact c) with value = row·x ≥ 0.
    let mut lin: Vec<(usize, [f64; 6])> = Vec::new();
    let h = HALF + s.support_margin;
    for c in 0..2 {
        lin.push((c, [0.0, h, 0.0, 0.0, 0.0, -1.0])); // h Fy − Mz ≥ 0
        lin.push((c, [0.0, h, 0.0, 0.0, 0.0, 1.0])); // h Fy + Mz ≥ 0
        lin.push((c, [0.0, h, 0.0, 1.0, 0.0, 0.0])); // h Fy + Mx ≥ 0
        lin.push((c, [0.0, h, 0.0, -1.0, 0.0, 0.0])); // h Fy − Mx ≥ 0
        if s.free_moment {
            let k = s.free_moment_coefficient;
            lin.push((c, [0.0, k, 0.0, 0.0, -1.0, 0.0]));
            lin.push((c, [0.0, k, 0.0, 0.0, 1.0, 0.0]));
        }
    }
    let mu = s.friction_coefficient;
    let soc: Vec<(usize, [f64; 6])> = (0..2)
        .flat_map(|c| {
            [
                (c, [0.0, mu, 0.0, 0.0, 0.0, 0.0]),
                (c, [1.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
                (c, [0.0, 0.0, 1.0, 0.0, 0.0, 0.0]),
            ]
        })
        .collect();
    let rows: Vec<(usize, [f64; 6])> = lin.iter().chain(soc.iter()).copied().collect();
    let m = 6 + rows.len();
    // Clarabel: A z + s = b. Zero cone: A W z = b. Cones: s = row·(x* + W z) ≥ 0.
    let am = csc(
        m,
        n,
        |i, j| {
            if i < 6 {
                fr.a[(i, j)] * sd[j]
            } else {
                let (c, row) = rows[i - 6];
                if j >= 6 * c && j < 6 * c + 6 {
                    -row[j - 6 * c] * sd[j]
                } else {
                    0.0
                }
            }
        },
        false,
    );
    let mut b: Vec<f64> = fr.b.to_vec();
    for (c, row) in &rows {
        b.push((0..6).map(|i| row[i] * fr.x_star[6 * c + i]).sum());
    }
    let mut cones = vec![
        SupportedConeT::ZeroConeT(6),
        SupportedConeT::NonnegativeConeT(lin.len()),
    ];
    cones.extend([
        SupportedConeT::SecondOrderConeT(3),
        SupportedConeT::SecondOrderConeT(3),
    ]);
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .tol_gap_abs(1e-12)
        .tol_gap_rel(1e-12)
        .tol_feas(1e-12)
        .build()
        .expect("settings");
    let q = vec![0.0; n];
    let mut solver = DefaultSolver::new(&p, &q, &am, &b, &cones, settings).expect("solver");
    solver.solve();
    assert!(
        matches!(
            solver.solution.status,
            SolverStatus::Solved | SolverStatus::AlmostSolved
        ),
        "{:?}",
        solver.solution.status
    );
    solver
        .solution
        .x
        .iter()
        .zip(&sd)
        .map(|(z, s)| z * s)
        .collect()
}

#[test]
fn reduced_qp_equals_the_unreduced_conic_program() {
    // Well-scaled reaction SDs (1 N, 1 N m) so that the unreduced interior-point solve is
    // accurate; every constraint violated on contact 0 at once.
    let react = [[450.0, 400.0, 0.0, 20.0, 30.0, 100.0], GOOD[1]];
    for (fm, solver) in [
        (false, ConicSolver::Dense),
        (true, ConicSolver::Dense),
        (false, ConicSolver::Clarabel),
        (true, ConicSolver::Clarabel),
    ] {
        let s = ConicSettings {
            free_moment: fm,
            solver,
            ..exact()
        };
        let fr = frame(react, 1.0, 8);
        let (d, info, _) = conic(&fr, &s);
        assert!(
            matches!(info.status, ConicStatus::Solved) && !info.fallback,
            "{solver:?}: {info:?}"
        );
        let o = unreduced(&fr, &s);
        let scale = o.iter().fold(1.0f64, |m, v| m.max(v.abs()));
        for j in 0..d.len() {
            assert!(
                (d[j] - o[j]).abs() < 1e-6 * scale,
                "free moment {fm}, {solver:?}, unknown {j}: {} vs {}",
                d[j],
                o[j]
            );
        }
    }
}

/// A sequence of frames whose desired reactions drift out of the cone and back (as at a
/// foot strike): the dense solver warm-started from the previous frame returns the cold
/// start's solution on every frame, and Clarabel's to its tolerance.
#[test]
fn warm_starts_across_frames_give_the_cold_solutions() {
    let base = frame(GOOD, 1.0, 8);
    let mk = |warm: bool, solver: ConicSolver| {
        let s = ConicSettings {
            warm_start: warm,
            solver,
            free_moment: true,
            ..exact()
        };
        ConicStep::new(&s, base.model.nq(), &[4, 4], 0)
    };
    let mut steps = [
        mk(true, ConicSolver::Dense),
        mk(false, ConicSolver::Dense),
        mk(false, ConicSolver::Clarabel),
    ];
    let mut its = [0u32; 3];
    let mut worst = [0.0f64; 2];
    let mut solved = 0;
    for k in 0..40 {
        let t = k as f64 / 39.0;
        // Horizontal force up to 1.5 μ F_y and a centre of pressure 0.15 m forward at t = 0.5.
        let bump = (std::f64::consts::PI * t).sin();
        let react = [
            [
                450.0 * bump,
                400.0 - 60.0 * t,
                30.0 * t,
                2.0,
                10.0 * bump,
                60.0 * bump,
            ],
            GOOD[1],
        ];
        let mut fr = frame(react, 1.0, 8);
        fr.a = base.a.clone();
        let n = fr.x_star.len();
        let mut b = [0.0; 6];
        for r in 0..6 {
            b[r] = base.b[r];
            for j in 0..n {
                b[r] -= base.a[(r, j)] * (fr.x_star[j] - base.x_star[j]);
            }
        }
        fr.b = b;
        let mut out: Vec<Vec<f64>> = Vec::new();
        for (i, step) in steps.iter_mut().enumerate() {
            let mut delta = vec![0.0; n];
            let info = fr.solve_conic(step, &mut delta);
            assert!(
                !info.fallback && info.status != ConicStatus::Failed,
                "frame {k}: {info:?}"
            );
            if i == 0 && info.status != ConicStatus::Free {
                solved += 1;
            }
            its[i] += info.iterations;
            check_feasible(&fr, &delta, &steps_settings(i), 1e-6);
            out.push(delta);
        }
        // Interior-point solvers stopped at a relative gap of 1e-10: the objective (~1e5 in
        // whitened N²) is then within ~1e-5 of its minimum, which bounds the distance to the
        // minimiser by ~3e-3 (P ⪰ 2I); along the friction cone's boundary the three solvers
        // differ by up to ~2e-4 N. Compared at 1e-5 of the largest change (~5e-4 N).
        let scale = out[2].iter().fold(1.0f64, |m, v| m.max(v.abs()));
        for j in 0..n {
            worst[0] = worst[0].max((out[0][j] - out[1][j]).abs());
            worst[1] = worst[1].max((out[1][j] - out[2][j]).abs());
            assert!(
                (out[0][j] - out[1][j]).abs() < 1e-5 * scale,
                "frame {k} unknown {j}: warm {} cold {}",
                out[0][j],
                out[1][j]
            );
            assert!(
                (out[1][j] - out[2][j]).abs() < 1e-5 * scale,
                "frame {k} unknown {j}: dense {} Clarabel {}",
                out[1][j],
                out[2][j]
            );
        }
    }
    assert!(solved >= 20, "{solved} frames needed a solver");
    eprintln!(
        "{solved} of 40 frames solved; iterations: dense warm {}, dense cold {}, Clarabel {}; \
         largest difference warm-cold {:.2e}, dense-Clarabel {:.2e}",
        its[0], its[1], its[2], worst[0], worst[1]
    );
}

fn steps_settings(_i: usize) -> ConicSettings {
    ConicSettings {
        free_moment: true,
        ..exact()
    }
}

/// Prescribed accelerations of the right forearm's wrist point: J (6 x nq) and J̇q̇ from rea,
/// J checked against finite differences of point velocities below.
fn wrist_rows(fr: &Frame) -> (Mat<f64>, [f64; 6]) {
    let model = &fr.model;
    let nq = model.nq();
    let seg = model.segment_id("radius_r").expect("segment");
    let p = Vec3::new(0.0, -0.25, 0.0);
    let mut data = Data::new(model);
    forward_kinematics_velocity(model, &mut data, &fr.q, &fr.qd);
    let mut j = Mat::<f64>::zeros(6, nq);
    point_jacobian(model, &data, seg, &p, j.as_mut());
    // Finite-difference check of J against point velocities (independent of point_jacobian).
    for c in [0usize, 5, 9, 20] {
        let mut qd = vec![0.0; nq];
        qd[c] = 1.0;
        forward_kinematics_velocity(model, &mut data, &fr.q, &qd);
        let (w, v) = point_velocity(model, &data, seg, &p);
        for k in 0..3 {
            assert!((j[(k, c)] - w[k]).abs() < 1e-10 && (j[(k + 3, c)] - v[k]).abs() < 1e-10);
        }
    }
    forward_kinematics_velocity(model, &mut data, &fr.q, &fr.qd);
    let bias = point_bias_acceleration(model, &mut data, seg, &p, &fr.qd);
    (j, bias)
}

fn with_prescribed(
    fr: &Frame,
    s: &ConicSettings,
    j: &Mat<f64>,
    target: &[f64],
    bias: &[f64],
) -> (Vec<f64>, rea_core::rea::conic::ConicInfo) {
    let nq = fr.model.nq();
    let m = j.nrows();
    let mut c = vec![0.0; m];
    for i in 0..m {
        c[i] = target[i] - bias[i];
        for k in 0..nq {
            c[i] -= j[(i, k)] * fr.x_star[12 + k];
        }
    }
    let mut step = ConicStep::new(s, nq, &[4, 4], m);
    step.begin();
    for (ci, p) in fr.points.iter().enumerate() {
        step.add_contact(ci, p, &Vec3::y(), square(p).into_iter());
    }
    let mut delta = vec![0.0; fr.x_star.len()];
    let info = step.solve(
        &ConicProblem {
            a: fr.a.as_ref(),
            b: &fr.b,
            x_star: &fr.x_star,
            reaction_variances: &fr.var[..12],
            qdd_variances: &fr.var[12..],
            qdd_covariance: None,
            prescribed: Some((j.as_ref(), &c)),
        },
        &mut delta,
    );
    (delta, info)
}

#[test]
fn prescribed_accelerations_are_met_to_1e_9() {
    // A hand on a rail: wrist point acceleration and forearm angular acceleration zero,
    // while contact 0's desired reaction pulls (the cone must act too).
    let fr = frame([[5.0, -40.0, 2.0, 0.0, 0.0, 0.0], GOOD[1]], 1e-7, 3);
    let (j, bias) = wrist_rows(&fr);
    let s = exact();
    let (d, info) = with_prescribed(&fr, &s, &j, &[0.0; 6], &bias);
    assert!(!info.rank_deficient, "{info:?}");
    assert!(matches!(info.status, ConicStatus::Solved), "{info:?}");
    let nq = fr.model.nq();
    for i in 0..6 {
        let acc: f64 = bias[i]
            + (0..nq)
                .map(|k| j[(i, k)] * (fr.x_star[12 + k] + d[12 + k]))
                .sum::<f64>();
        assert!(acc.abs() < 1e-9, "row {i}: {acc}");
    }
    assert!(
        info.prescribed_violation < 1e-9 && residual(&fr, &d) < 1e-9,
        "{info:?}"
    );
    check_feasible(&fr, &d, &s, 1e-6);
}

#[test]
fn duplicated_prescriptions_are_least_squares_with_the_violation_reported() {
    let fr = frame(GOOD, 1e-7, 4);
    let (j, bias) = wrist_rows(&fr);
    let nq = fr.model.nq();
    // Rows 3..6 (linear) twice: consistent, then contradicting by 1 m/s² in x.
    let jj = Mat::from_fn(6, nq, |i, k| j[(3 + i % 3, k)]);
    let bb: Vec<f64> = (0..6).map(|i| bias[3 + i % 3]).collect();
    let s = exact();
    let (d, info) = with_prescribed(&fr, &s, &jj, &[0.0; 6], &bb);
    assert!(info.rank_deficient && info.rank == 9, "{info:?}");
    assert!(info.prescribed_violation < 1e-8, "{info:?}");
    assert!(residual(&fr, &d) < 1e-8);
    let target = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0];
    let (d, info) = with_prescribed(&fr, &s, &jj, &target, &bb);
    assert!(d.iter().all(|v| v.is_finite()));
    assert!(info.rank_deficient, "{info:?}");
    // Least squares splits the contradiction: each row misses by 0.5 m/s².
    assert!((info.prescribed_violation - 0.5).abs() < 1e-6, "{info:?}");
    assert!(residual(&fr, &d) < 1e-8);
}

fn step_reports(fr: &Frame) -> Vec<rea_core::rea::conic::ContactReport> {
    let (_, _, step) = conic(fr, &exact());
    step.reports().to_vec()
}

// ---------------------------------------------------------------------------------------
// Whole trials in feasible mode: every frame's adjusted reactions are physically possible.
// ---------------------------------------------------------------------------------------

use rea_core::kinematics::{forward_kinematics, marker_positions};
use rea_core::rea::solve::no_observer;
use rea_core::rea::{OptimizeMode, QuinticHermiteMotion, ReaResult, ReaSettings, ReactionMode};

/// Convex hull (CCW) of 2-D points, gift wrapping (written here, independent of
/// `rea::support`).
fn hull(pts: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let start = (0..pts.len())
        .min_by(|&a, &b| pts[a][0].total_cmp(&pts[b][0]))
        .expect("points");
    let mut h = vec![start];
    loop {
        let p = *h.last().expect("hull");
        let mut q = (p + 1) % pts.len();
        for r in 0..pts.len() {
            let cr = (pts[q][0] - pts[p][0]) * (pts[r][1] - pts[p][1])
                - (pts[q][1] - pts[p][1]) * (pts[r][0] - pts[p][0]);
            if cr < 0.0 {
                q = r;
            }
        }
        if q == start {
            break;
        }
        h.push(q);
    }
    h.iter().map(|&i| pts[i]).collect()
}

/// Distance (m) by which `p` lies outside the CCW polygon (≤ 0 inside).
fn outside(poly: &[[f64; 2]], p: [f64; 2]) -> f64 {
    let n = poly.len();
    (0..n)
        .map(|i| {
            let (a, b) = (poly[i], poly[(i + 1) % n]);
            let e = [b[0] - a[0], b[1] - a[1]];
            let len = e[0].hypot(e[1]);
            -(e[0] * (p[1] - a[1]) - e[1] * (p[0] - a[0])) / len
        })
        .fold(f64::NEG_INFINITY, f64::max)
}

/// Checks every in-contact frame of `res` on a horizontal floor (Y up): Fy ≥ 0, friction,
/// and the centre of pressure inside the floor projection of the documented support polygon,
/// rebuilt here in world axes at the REA pose: the foot markers moved along the foot's sole
/// normal (the world vertical at the default pose, carried by the foot) onto the plane of the
/// lowest one, their hull or, for collinear markers, the rectangle of breadth 0.37 × their
/// distance. Returns (frames checked, worst COP excess beyond the margin, m).
fn check_trial(model: &Model, res: &ReaResult, s: &ConicSettings) -> (usize, f64) {
    use rea_core::kinematics::segment_pose;
    let nq = model.nq();
    let mut data = Data::new(model);
    forward_kinematics(model, &mut data, &model.default_q());
    let sole_normal: Vec<Vec3> = (0..model.n_segments())
        .map(|i| {
            let pose = segment_pose(model, &data, rea_core::model::SegmentId(i));
            pose.rot.transpose() * Vec3::y()
        })
        .collect();
    let mut pos = vec![Vec3::zeros(); model.n_markers()];
    let mut checked = 0;
    let mut worst = f64::NEG_INFINITY;
    for k in 0..res.time.len() {
        forward_kinematics(model, &mut data, &res.q[k * nq..(k + 1) * nq]);
        marker_positions(model, &data, &mut pos);
        for c in &res.contacts {
            if !c.on[k] {
                continue;
            }
            let (f, m, p) = (
                Vec3::from(c.force[k]),
                Vec3::from(c.moment[k]),
                Vec3::from(c.point[k]),
            );
            let tol = 1e-6 * (1.0 + f.norm());
            assert!(f.y >= -tol, "{} frame {k}: Fy {}", c.name, f.y);
            assert!(
                f.x.hypot(f.z) <= s.friction_coefficient * f.y + tol,
                "{} frame {k}: friction {} > {}",
                c.name,
                f.x.hypot(f.z),
                s.friction_coefficient * f.y
            );
            let seg = model.segment_id(&c.segment).expect("segment");
            let nrm = segment_pose(model, &data, seg).rot * sole_normal[seg.0];
            let w: Vec<Vec3> = model
                .markers()
                .iter()
                .zip(&pos)
                .filter(|(mk, _)| mk.segment == seg || model.ancestors(mk.segment).contains(&seg))
                .map(|(_, w)| *w)
                .collect();
            let low = w.iter().map(|v| v.dot(&nrm)).fold(f64::INFINITY, f64::min);
            let sole: Vec<Vec3> = w.iter().map(|v| v - nrm * (v.dot(&nrm) - low)).collect();
            let flat = |v: &Vec3| [v.z, v.x];
            let mut poly = hull(&sole.iter().map(flat).collect::<Vec<_>>());
            if poly.len() < 3 {
                let (a, b) = (sole[0], sole[1]);
                let side = nrm.cross(&(b - a)) * (0.5 * s.foot_breadth_ratio);
                poly = hull(&[
                    flat(&(a - side)),
                    flat(&(b - side)),
                    flat(&(b + side)),
                    flat(&(a + side)),
                ]);
            }
            if f.y > 1.0 {
                // (z, x) coordinates: COP = ρ + (M_z/F_y, 0, −M_x/F_y).
                let cop = [p.z - m.x / f.y, p.x + m.z / f.y];
                let out = outside(&poly, cop) - s.support_margin;
                worst = worst.max(out);
                assert!(
                    out <= 1e-6 + tol / f.y,
                    "{} frame {k}: centre of pressure {out} m outside the foot",
                    c.name
                );
            }
            checked += 1;
        }
    }
    (checked, worst)
}

#[test]
fn synthetic_protocol_frames_are_all_feasible() {
    use rea_core::synth::{SynthSettings, synthesize};
    let model = full_body(1.75, 72.0).expect("model");
    let truth = synthesize(
        &model,
        &SynthSettings {
            noise_sd: 0.006,
            seed: 2,
            offset: [0.01, -0.005, 0.008],
            ..Default::default()
        },
    )
    .expect("synth");
    let clean = truth.trial_inputs(0..truth.n_frames());
    // Force-plate noise on top (5 N per force component, 1 cm on the centre of pressure):
    // near foot strike and toe-off the measured vertical force then pulls, and the centre
    // of pressure leaves the foot, which the free step passes on unchanged.
    let mut noisy = clean.clone();
    let mut rng = rea_core::rng::Rng::new(17);
    for c in &mut noisy.contacts {
        for k in 0..c.force.len() {
            for i in 0..3 {
                c.force[k][i] += 5.0 * rng.normal();
            }
            c.point[k][0] += 0.01 * rng.normal();
            c.point[k][2] += 0.01 * rng.normal();
        }
    }
    for (what, inputs, mode) in [
        ("clean", &clean, OptimizeMode::None),
        ("clean", &clean, OptimizeMode::Pelvis),
        ("noisy reactions", &noisy, OptimizeMode::None),
        ("noisy reactions", &noisy, OptimizeMode::Pelvis),
    ] {
        let motion =
            QuinticHermiteMotion::new(&inputs.time, &inputs.q, &inputs.qd, &inputs.qdd, model.nq());
        let free_settings = ReaSettings {
            optimize: mode,
            ..Default::default()
        };
        let settings = ReaSettings {
            reactions: ReactionMode::Feasible,
            ..free_settings.clone()
        };
        let res = rea_core::rea::solve(&model, inputs, &motion, &settings, &mut no_observer())
            .expect("solve");
        assert_eq!(res.conic_failures, 0);
        let free_violation = res
            .constraint_stats
            .iter()
            .flat_map(|s| s.max_free_violation)
            .fold(0.0f64, f64::max);
        if what == "noisy reactions" {
            assert!(
                res.conic_frames > 0 && free_violation > 1.0,
                "{what}: {:?}",
                res.constraint_stats
            );
        } else {
            assert!(free_violation < 1e-9, "{what}: {:?}", res.constraint_stats);
        }
        let (n, worst) = check_trial(&model, &res, &settings.feasible);
        assert!(n > 100, "{n} contact frames");
        let worst_res = res
            .residual_after
            .iter()
            .flatten()
            .fold(0.0f64, |m, v| m.max(v.abs()));
        assert!(worst_res < 1e-6, "residual {worst_res}");
        eprintln!(
            "synthetic, {what}, {mode:?}: {n} contact frames, Clarabel on {}, worst COP margin {worst:.4} m, stats {:?}",
            res.conic_frames, res.constraint_stats
        );
    }
}

#[test]
fn subject01_frames_are_all_feasible() {
    use rea_core::io::external_loads::ExternalLoads;
    use rea_core::io::osim::read_osim;
    use rea_core::pipeline::load::{ik_task_weights, read_lab_trial};
    use rea_core::pipeline::{PipelineSettings, Window, run};
    let Some(dir) = shared_dir() else { return };
    let model = read_osim(&dir.join("subject01_simbody.osim"))
        .expect("osim")
        .model;
    let loads = ExternalLoads::read(&dir.join("subject01_walk1_grf.xml")).expect("loads");
    let trial = read_lab_trial(
        &model,
        &dir.join("subject01_walk1.trc"),
        &dir.join("subject01_walk1_grf.mot"),
        &loads,
    )
    .expect("trial");
    let w = ik_task_weights(&model, &dir.join("subject01_Setup_IK.xml")).expect("ik tasks");
    for mode in [OptimizeMode::None, OptimizeMode::Pelvis] {
        let mut s = PipelineSettings {
            window: Window::Range {
                start: 0.75,
                end: 1.25,
            },
            ..Default::default()
        };
        s.rea.optimize = mode;
        s.rea.estimate_offset = false;
        s.rea.reactions = ReactionMode::Feasible;
        let res = run(&model, &trial, Some(&w), &s, &mut no_observer()).expect("pipeline");
        let r = &res.rea;
        assert_eq!(r.conic_failures, 0);
        let (n, worst) = check_trial(&model, r, &s.rea.feasible);
        assert!(n > 20, "{n} contact frames");
        let worst_res = r
            .residual_after
            .iter()
            .flatten()
            .fold(0.0f64, |m, v| m.max(v.abs()));
        assert!(worst_res < 1e-6, "residual {worst_res}");
        eprintln!(
            "subject01 {mode:?}: {n} contact frames, Clarabel on {}, worst COP margin {worst:.4} m, stats {:?}",
            r.conic_frames, r.constraint_stats
        );
    }
}

/// Per-contact surface normals: the right foot's support normal tilted 0.6 rad forward (as on
/// a steep ramp), the left foot on the level floor. Every frame's reaction obeys
/// the unilateral and friction constraints about its own contact's normal (written out here),
/// and an unknown segment name is an error that names it.
#[test]
fn each_contact_obeys_its_own_surface_normal() {
    use rea_core::synth::{SynthSettings, synthesize};
    let model = full_body(1.75, 72.0).expect("model");
    let truth = synthesize(
        &model,
        &SynthSettings {
            noise_sd: 0.006,
            seed: 4,
            ..Default::default()
        },
    )
    .expect("synth");
    let inputs = truth.trial_inputs(0..truth.n_frames());
    let motion =
        QuinticHermiteMotion::new(&inputs.time, &inputs.q, &inputs.qd, &inputs.qdd, model.nq());
    let tilted = Vec3::new(0.6f64.sin(), 0.6f64.cos(), 0.0);
    let mut settings = ReaSettings {
        optimize: OptimizeMode::None,
        reactions: ReactionMode::Feasible,
        ..Default::default()
    };
    settings.feasible.center_of_pressure = false;
    settings
        .feasible
        .surface_normals
        .insert("calcn_r".into(), [tilted.x, tilted.y, tilted.z]);
    let res = rea_core::rea::solve(&model, &inputs, &motion, &settings, &mut no_observer())
        .expect("solve");
    assert_eq!(res.conic_failures + res.conic_fallbacks, 0);
    let mu = settings.feasible.friction_coefficient;
    let mut active = [0usize; 2];
    for c in &res.contacts {
        let n = if c.segment == "calcn_r" {
            tilted
        } else {
            Vec3::y()
        };
        let right = (c.segment == "calcn_r") as usize;
        for k in 0..res.time.len() {
            if !c.on[k] {
                continue;
            }
            let f = Vec3::from(c.force[k]);
            let fn_ = n.dot(&f);
            let ft = (f - n * fn_).norm();
            let tol = 1e-6 * (1.0 + f.norm());
            assert!(fn_ >= -tol, "{} frame {k}: normal force {fn_}", c.name);
            assert!(ft <= mu * fn_ + tol, "{} frame {k}: {ft} > μ {fn_}", c.name);
            // Active with a load (an unloaded contact sits at the cone's apex, which
            // counted as "active" before unloaded frames were left out of the step).
            if f.norm() > 1.0 && ft >= mu * fn_ - 1e-6 * (1.0 + f.norm()) {
                active[right] += 1;
            }
        }
    }
    // The level-floor reactions of the synthetic walk tilt forward and back by up to ~0.2
    // rad: about a normal tilted 0.6 rad forward (beyond atan μ = 0.67 rad less 0.2) the
    // right foot's friction cone binds.
    assert!(
        active[1] > 0,
        "friction never active on the tilted foot: {active:?}"
    );
    let worst = res
        .residual_after
        .iter()
        .flatten()
        .fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(worst < 1e-6, "residual {worst}");
    // A name that is no contact segment.
    let mut bad = settings.clone();
    bad.feasible
        .surface_normals
        .insert("calcn_x".into(), [0.0, 1.0, 0.0]);
    let e = rea_core::rea::solve(&model, &inputs, &motion, &bad, &mut no_observer())
        .expect_err("unknown segment")
        .to_string();
    assert!(
        e.contains("feasible.surface_normals.calcn_x") && e.contains("calcn_r"),
        "{e}"
    );
}

/// The same feasible-reaction solve gives the same bits every time. The outer search runs
/// its simulations on a thread pool, each on whichever workspace is free: the feasible
/// step's warm starts (and Clarabel solvers equilibrated on the data of the frame that
/// created them) carried over from whatever simulation ran there before, so the evaluation
/// count (124-130) and the result changed from run to run. Each simulation now starts
/// its step afresh (`ConicStep::restart`).
#[test]
fn regression_feasible_solves_are_reproducible() {
    use rea_core::rea::{QuinticHermiteMotion, ReaSettings, ReactionMode, solve};
    use rea_core::synth::{SynthSettings, synthesize};
    let model = full_body(1.75, 72.0).expect("model");
    let trial = synthesize(
        &model,
        &SynthSettings {
            noise_sd: 0.006,
            seed: 2,
            ..Default::default()
        },
    )
    .expect("synth");
    let inputs = trial.trial_inputs(0..133);
    let motion =
        QuinticHermiteMotion::new(&inputs.time, &inputs.q, &inputs.qd, &inputs.qdd, model.nq());
    let settings = ReaSettings {
        reactions: ReactionMode::Feasible,
        ..Default::default()
    };
    let runs: Vec<_> = (0..3)
        .map(|_| solve(&model, &inputs, &motion, &settings, &mut no_observer()).expect("solve"))
        .collect();
    for r in &runs[1..] {
        assert_eq!(r.optimizer.evaluations, runs[0].optimizer.evaluations);
        assert!(
            r.q.iter()
                .zip(&runs[0].q)
                .all(|(a, b)| a.to_bits() == b.to_bits()),
            "coordinates differ between two runs of the same solve"
        );
        assert_eq!(
            r.optimizer.final_cost.to_bits(),
            runs[0].optimizer.final_cost.to_bits()
        );
    }
}
