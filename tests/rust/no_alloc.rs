//! "Nothing allocated per call" (issue 2 point 9, issue 6 point 3), counted: a counting global
//! allocator records every allocation of the test's own thread, and the per-frame algorithms
//! must make none once their workspaces exist — RNEA, CRBA, forward dynamics, the whole-body
//! equations, the closed-form frame step, the conic frame step with rea's dense solver (free
//! frames and frames the solver must fix), and whole REA simulations in free and feasible mode
//! (133 frames, 4 RK4 stages each).
//!
//! The first call of each is made before counting: workspaces are sized up front, and a
//! first call may still grow a buffer to its final size.

#![allow(clippy::unwrap_used)]
// The counting allocator is the only unsafe code: a `GlobalAlloc` must be an `unsafe impl`;
// it forwards every call unchanged to `System` (test binary only).
#![allow(unsafe_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use faer::Mat;
use rea_core::builtin::full_body;
use rea_core::data::Data;
use rea_core::dynamics::{ExternalWrench, crba, forward_dynamics, rnea};
use rea_core::rea::conic::{ConicSettings, ConicStatus, ConicStep};
use rea_core::rea::frame::FrameStep;
use rea_core::rea::{QuinticHermiteMotion, ReaSettings, ReactionMode, SimOutput, Simulator};
use rea_core::rng::Rng;
use rea_core::spatial::Vec3;
use rea_core::synth::{SynthSettings, synthesize};
use rea_core::testing::{ContactFrame, random_state};
use rea_core::whole_body::{n_unknowns, whole_body_equations};

struct Counting;

thread_local! {
    static TRACKING: Cell<bool> = const { Cell::new(false) };
    static COUNT: Cell<usize> = const { Cell::new(0) };
}

fn record() {
    let _ = TRACKING.try_with(|t| {
        if t.get() {
            let _ = COUNT.try_with(|c| c.set(c.get() + 1));
        }
    });
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        record();
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        record();
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        record();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Allocations made by `f` on this thread.
fn allocations<R>(f: impl FnOnce() -> R) -> (usize, R) {
    COUNT.with(|c| c.set(0));
    TRACKING.with(|t| t.set(true));
    let r = f();
    TRACKING.with(|t| t.set(false));
    (COUNT.with(|c| c.get()), r)
}

#[test]
fn the_counter_sees_an_allocation() {
    // The oracle must be able to fail.
    let (n, v) = allocations(|| vec![1.0f64; 8]);
    assert!(n >= 1 && v.len() == 8, "{n}");
}

#[test]
fn core_algorithms_allocate_nothing() {
    let model = full_body(1.70, 70.0).unwrap();
    let mut data = Data::new(&model);
    let (q, qd, qdd) = random_state(&model, 3);
    let foot = model.segment_id("calcn_r").unwrap();
    let wrenches = [ExternalWrench {
        segment: foot,
        point: Vec3::new(0.1, 0.0, 0.08),
        force: Vec3::new(50.0, 600.0, 10.0),
        moment: Vec3::new(0.0, 2.0, 0.0),
    }];
    let points = [Vec3::new(0.1, 0.0, 0.1), Vec3::new(-0.3, 0.0, -0.1)];
    let mut a = Mat::<f64>::zeros(6, n_unknowns(&model, 2));
    let mut f = [0.0; 6];
    let tau: Vec<f64> = rnea(&model, &mut data, &q, &qd, &qdd, &wrenches).to_vec();
    let mut run = |data: &mut Data| {
        rnea(&model, data, &q, &qd, &qdd, &wrenches);
        crba(&model, data, &q);
        forward_dynamics(&model, data, &q, &qd, &tau, &wrenches).unwrap();
        whole_body_equations(&model, data, &q, &qd, &points, a.as_mut(), &mut f).unwrap();
    };
    run(&mut data);
    let (n, ()) = allocations(|| {
        for _ in 0..10 {
            run(&mut data);
        }
    });
    assert_eq!(
        n, 0,
        "rnea / crba / forward_dynamics / whole_body_equations allocated"
    );
}

#[test]
fn frame_steps_allocate_nothing() {
    // A feasible frame (free-step shortcut) and one pulling / outside the cone / outside the
    // foot (the dense solver runs).
    for (react, expect_free) in [
        (
            [
                [20.0, 400.0, -10.0, 1.0, 3.0, -2.0],
                [-15.0, 300.0, 5.0, -3.0, -1.0, 4.0],
            ],
            true,
        ),
        (
            [
                [450.0, 400.0, 0.0, 20.0, 30.0, 100.0],
                [5.0, -40.0, 2.0, 0.0, 0.0, 0.0],
            ],
            false,
        ),
    ] {
        let fr = ContactFrame::new(react, 1.0, 11);
        let n = fr.x_star.len();
        let mut free = FrameStep::new(n);
        let mut step = ConicStep::new(&ConicSettings::default(), fr.model.nq(), &[4, 4], 0);
        let mut delta = vec![0.0; n];
        let mut run = |delta: &mut [f64]| {
            free.solve_diagonal(fr.a.as_ref(), &fr.var, &fr.b, delta);
            fr.solve_conic(&mut step, delta)
        };
        let info = run(&mut delta);
        assert_eq!(info.status == ConicStatus::Free, expect_free, "{info:?}");
        let (count, info) = allocations(|| run(&mut delta));
        assert!(!info.fallback, "{info:?}");
        assert_eq!(count, 0, "frame step allocated ({info:?})");
    }
}

#[test]
fn rea_simulations_allocate_nothing() {
    let model = full_body(1.75, 72.0).unwrap();
    let nq = model.nq();
    let truth = synthesize(
        &model,
        &SynthSettings {
            noise_sd: 0.006,
            seed: 2,
            ..Default::default()
        },
    )
    .unwrap();
    let mut inputs = truth.trial_inputs(0..133);
    // Force-plate noise so that the feasible step has frames to fix.
    let mut rng = Rng::new(17);
    for c in &mut inputs.contacts {
        for k in 0..c.force.len() {
            for i in 0..3 {
                c.force[k][i] += 10.0 * rng.normal();
            }
            c.point[k][0] += 0.02 * rng.normal();
        }
    }
    let motion = QuinticHermiteMotion::new(&inputs.time, &inputs.q, &inputs.qd, &inputs.qdd, nq);
    for reactions in [ReactionMode::Free, ReactionMode::Feasible] {
        let settings = ReaSettings {
            reactions,
            ..Default::default()
        };
        let sim = Simulator::new(&model, &inputs, &motion, &settings).unwrap();
        let mut ws = sim.workspace();
        let mut out = SimOutput::new(inputs.n_frames(), nq, inputs.contacts.len());
        sim.simulate(&mut ws, &inputs.q[..nq], &inputs.qd[..nq], &mut out);
        let (count, ()) =
            allocations(|| sim.simulate(&mut ws, &inputs.q[..nq], &inputs.qd[..nq], &mut out));
        if reactions == ReactionMode::Feasible {
            assert!(out.conic_frames > 0, "no frame needed the solver");
            assert_eq!(out.conic_fallbacks, 0);
        }
        assert_eq!(count, 0, "{reactions:?} simulation allocated {count} times");
    }
}
