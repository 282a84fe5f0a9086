//! Criterion benchmarks of REA on the built-in model walking one 1.1 s gait cycle at 120 Hz
//! (133 frames): one simulation, and the `pelvis` and `full` outer optimisations on a noisy
//! trial (6 mm marker noise). Targets (issue 3, 2-core machine): one simulation under 3 ms,
//! `pelvis` under 0.3 s, `full` under 3 s.
//!
//! Feasible reactions (issue 6, target under 30 µs per frame): the conic frame step on one
//! built-in-model frame through Clarabel (set-up solver updated in place: "warm" in the only
//! sense Clarabel 0.11 allows) and through the free-step shortcut, beside the closed-form
//! step; whole simulations in feasible mode on a trial with force-plate noise (mixed: Clarabel
//! only where the free step violates) and with Clarabel forced on every frame; the `full`
//! optimisation in both modes.
//!
//! Short mode for CI: `cargo bench -p rea-core --bench rea -- --quick`.

use criterion::{Criterion, criterion_group, criterion_main};
use rea_core::rea::conic::{ConicSettings, ConicSolver, ConicStatus, ConicStep};
use rea_core::rea::frame::FrameStep;
use rea_core::rea::solve::no_observer;
use rea_core::rea::{
    OptimizeMode, QuinticHermiteMotion, ReaSettings, ReactionMode, SimOutput, Simulator,
    TrialInputs, solve,
};
use rea_core::rng::Rng;
use rea_core::testing::ContactFrame;

#[path = "common/noisy_cycle.rs"]
mod noisy_cycle;

fn inputs() -> (rea_core::model::Model, TrialInputs) {
    noisy_cycle::noisy_cycle()
}

fn rea(c: &mut Criterion) {
    let (model, inputs) = inputs();
    let nq = model.nq();
    let motion = QuinticHermiteMotion::new(&inputs.time, &inputs.q, &inputs.qd, &inputs.qdd, nq);
    let settings = ReaSettings::default();
    let sim = Simulator::new(&model, &inputs, &motion, &settings).expect("sim");
    let mut ws = sim.workspace();
    let mut out = SimOutput::new(inputs.n_frames(), nq, inputs.contacts.len());
    c.bench_function("REA simulation (1.1 s cycle, 133 frames, RK4)", |b| {
        b.iter(|| sim.simulate(&mut ws, &inputs.q[..nq], &inputs.qd[..nq], &mut out))
    });
    let runs = [OptimizeMode::Pelvis, OptimizeMode::Full].map(|mode| {
        let s = ReaSettings {
            optimize: mode,
            ..Default::default()
        };
        (format!("{mode:?}"), s)
    });
    optimisations(c, "REA optimisation", &model, &inputs, &motion, &runs);
}

/// A group of whole REA solves (outer optimisation included), ten samples each.
fn optimisations(
    c: &mut Criterion,
    group: &str,
    model: &rea_core::model::Model,
    inputs: &TrialInputs,
    motion: &QuinticHermiteMotion,
    runs: &[(String, ReaSettings)],
) {
    let mut g = c.benchmark_group(group);
    g.sample_size(10);
    for (label, s) in runs {
        g.bench_function(label.as_str(), |b| {
            b.iter(|| {
                solve(model, inputs, motion, s, &mut no_observer())
                    .expect("solve")
                    .optimizer
                    .evaluations
            })
        });
    }
    g.finish();
}

/// The trial of [`inputs`] with 5 N / 1 cm force-plate noise on the reactions.
fn noisy_reactions(inputs: &TrialInputs) -> TrialInputs {
    let mut noisy = inputs.clone();
    let mut rng = Rng::new(17);
    for c in &mut noisy.contacts {
        for k in 0..c.force.len() {
            for i in 0..3 {
                c.force[k][i] += 5.0 * rng.normal();
            }
            c.point[k][0] += 0.01 * rng.normal();
            c.point[k][2] += 0.01 * rng.normal();
        }
    }
    noisy
}

fn frame_steps(c: &mut Criterion) {
    let mut g = c.benchmark_group("frame step (built-in model, 2 contacts, 39 unknowns)");
    // Feasible desired reactions, and ones that pull / leave the cone / leave the foot.
    for (what, react) in [
        (
            "feasible",
            [
                [20.0, 400.0, -10.0, 1.0, 3.0, -2.0],
                [-15.0, 300.0, 5.0, -3.0, -1.0, 4.0],
            ],
        ),
        (
            "violating",
            [
                [450.0, 400.0, 0.0, 20.0, 30.0, 100.0],
                [5.0, -40.0, 2.0, 0.0, 0.0, 0.0],
            ],
        ),
    ] {
        let fr = ContactFrame::new(react, 1e-7, 11);
        let n = fr.x_star.len();
        let mut delta = vec![0.0; n];
        if what == "feasible" {
            let mut fs = FrameStep::new(n);
            g.bench_function("free (closed form)", |bch| {
                bch.iter(|| {
                    fs.solve_diagonal(fr.a.as_ref(), &fr.var, &fr.b, &mut delta)
                        .violation
                })
            });
        }
        // (label, always solve, solver, warm start); the violating frame's warm start would
        // restart from its own solution (unrealistic), so it is benchmarked cold; the trial
        // benchmarks below measure warm starts across real consecutive frames.
        let variants: &[(&str, bool, ConicSolver, bool)] = if what == "feasible" {
            &[
                (
                    "conic, feasible frame (free-step shortcut)",
                    false,
                    ConicSolver::Dense,
                    false,
                ),
                (
                    "conic, feasible frame, dense solver forced (cold)",
                    true,
                    ConicSolver::Dense,
                    false,
                ),
                (
                    "conic, feasible frame, Clarabel forced (warm solver)",
                    true,
                    ConicSolver::Clarabel,
                    false,
                ),
            ]
        } else {
            &[
                (
                    "conic, violating frame (dense solver, cold)",
                    false,
                    ConicSolver::Dense,
                    false,
                ),
                (
                    "conic, violating frame (Clarabel, warm solver)",
                    false,
                    ConicSolver::Clarabel,
                    false,
                ),
            ]
        };
        for &(label, always, solver, warm) in variants {
            let s = ConicSettings {
                always_solve: always,
                solver,
                warm_start: warm,
                ..Default::default()
            };
            let mut step = ConicStep::new(&s, fr.model.nq(), &[4, 4], 0);
            let info = fr.solve_conic(&mut step, &mut delta);
            if what == "feasible" && !always {
                assert_eq!(info.status, ConicStatus::Free);
            } else {
                assert_eq!(info.status, ConicStatus::Solved);
                assert!(!info.fallback);
            }
            eprintln!("{label}: {} iterations", info.iterations);
            g.bench_function(label, |bch| {
                bch.iter(|| fr.solve_conic(&mut step, &mut delta).iterations)
            });
        }
    }
    g.finish();
}

fn feasible_simulations(c: &mut Criterion) {
    let (model, clean) = inputs();
    let inputs = noisy_reactions(&clean);
    let nq = model.nq();
    let motion = QuinticHermiteMotion::new(&inputs.time, &inputs.q, &inputs.qd, &inputs.qdd, nq);
    let mut g = c.benchmark_group("REA simulation, noisy reactions (133 frames, RK4)");
    let dense = ConicSolver::Dense;
    for (label, reactions, always, solver, warm) in [
        ("free", ReactionMode::Free, false, dense, true),
        (
            "feasible (dense where violated, warm)",
            ReactionMode::Feasible,
            false,
            dense,
            true,
        ),
        (
            "feasible (dense every step, warm)",
            ReactionMode::Feasible,
            true,
            dense,
            true,
        ),
        (
            "feasible (dense every step, cold)",
            ReactionMode::Feasible,
            true,
            dense,
            false,
        ),
        (
            "feasible (Clarabel where violated)",
            ReactionMode::Feasible,
            false,
            ConicSolver::Clarabel,
            false,
        ),
        (
            "feasible (Clarabel every step)",
            ReactionMode::Feasible,
            true,
            ConicSolver::Clarabel,
            false,
        ),
    ] {
        let mut settings = ReaSettings {
            reactions,
            ..Default::default()
        };
        settings.feasible.always_solve = always;
        settings.feasible.solver = solver;
        settings.feasible.warm_start = warm;
        let sim = Simulator::new(&model, &inputs, &motion, &settings).expect("sim");
        let mut ws = sim.workspace();
        let mut out = SimOutput::new(inputs.n_frames(), nq, inputs.contacts.len());
        sim.simulate(&mut ws, &inputs.q[..nq], &inputs.qd[..nq], &mut out);
        eprintln!(
            "{label}: a solver on {} of 133 recorded frames, {} fallbacks",
            out.conic_frames, out.conic_fallbacks
        );
        g.bench_function(label, |b| {
            b.iter(|| sim.simulate(&mut ws, &inputs.q[..nq], &inputs.qd[..nq], &mut out))
        });
    }
    g.finish();
    let runs = [ReactionMode::Free, ReactionMode::Feasible].map(|reactions| {
        let s = ReaSettings {
            optimize: OptimizeMode::Full,
            reactions,
            ..Default::default()
        };
        (format!("{reactions:?}"), s)
    });
    optimisations(
        c,
        "REA full optimisation, noisy reactions",
        &model,
        &inputs,
        &motion,
        &runs,
    );
}

criterion_group!(benches, rea, frame_steps, feasible_simulations);
criterion_main!(benches);
