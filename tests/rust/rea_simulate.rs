//! One REA simulation on dynamically consistent input reproduces it (the step is zero and
//! the integration follows the truth), and its output satisfies the whole-body equations
//! checked by RNEA (an algorithm independent of the frame step).

mod common;
use common::consistent_trial;

use rea_core::data::Data;
use rea_core::dynamics::{ExternalWrench, ground_wrench, rnea};
use rea_core::model::{Model, SegmentId};
use rea_core::rea::{QuinticHermiteMotion, ReaSettings, SimOutput, Simulator, TrialInputs};
use rea_core::spatial::Vec3;
use rea_core::testing::random_tree;

fn run(model: &Model, inputs: &TrialInputs, settings: &ReaSettings) -> SimOutput {
    let nq = model.nq();
    let motion = QuinticHermiteMotion::new(&inputs.time, &inputs.q, &inputs.qd, &inputs.qdd, nq);
    let sim = Simulator::new(model, inputs, &motion, settings).expect("valid");
    let mut ws = sim.workspace();
    let mut out = SimOutput::new(inputs.n_frames(), nq, inputs.contacts.len());
    sim.simulate(&mut ws, &inputs.q[..nq], &inputs.qd[..nq], &mut out);
    out
}

fn residual_after(model: &Model, inputs: &TrialInputs, out: &SimOutput) -> f64 {
    let nq = model.nq();
    let mut data = Data::new(model);
    let mut worst = 0.0f64;
    for k in 0..inputs.n_frames() {
        let w: Vec<ExternalWrench> = (0..out.n_contacts)
            .filter(|&c| out.active[k * out.n_contacts + c])
            .map(|c| {
                let i = k * out.n_contacts + c;
                ExternalWrench {
                    segment: inputs.contacts[c].segment,
                    point: Vec3::from(out.point[i]),
                    force: Vec3::from(out.force[i]),
                    moment: Vec3::from(out.moment[i]),
                }
            })
            .collect();
        rnea(
            model,
            &mut data,
            &out.q[k * nq..(k + 1) * nq],
            &out.qd[k * nq..(k + 1) * nq],
            &out.qdd[k * nq..(k + 1) * nq],
            &w,
        );
        let g = ground_wrench(&data);
        worst = worst.max(g.f.norm()).max(g.n.norm());
    }
    worst
}

#[test]
fn consistent_input_is_reproduced() {
    for seed in [1u64, 4, 7] {
        let model = random_tree(seed, 7, seed % 2 == 0, true).expect("tree");
        let seg = SegmentId(model.n_segments() - 1);
        let inputs = consistent_trial(&model, seg, 145, 120.0, 0.0);
        let out = run(&model, &inputs, &ReaSettings::default());
        assert!(out.diverged_at.is_none());
        let err = out
            .q
            .iter()
            .zip(&inputs.q)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        // Issue 3's tolerance (1e-4 rad / 0.1 mm). What is left comes from evaluating the
        // frame-sampled inputs between frames (O(h⁴) interpolation of reactions and motion),
        // amplified by the unstable floating-base dynamics over 1.2 s: doubling the frame
        // rate must shrink it by far more than 2x (16x ideal).
        assert!(err < 1e-4, "seed {seed}: max |q - q'| = {err:e}");
        let fine_inputs = consistent_trial(&model, seg, 289, 240.0, 0.0);
        let fine = run(&model, &fine_inputs, &ReaSettings::default());
        let err2 = fine
            .q
            .iter()
            .zip(&fine_inputs.q)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(
            err2 < err / 6.0,
            "seed {seed}: 240 Hz error {err2:e} vs 120 Hz {err:e}"
        );
        let res = residual_after(&model, &inputs, &out);
        assert!(res < 1e-6, "residual after {res:e}");
    }
}

#[test]
fn inconsistent_reactions_are_balanced_by_accelerations() {
    // A 5 N sinusoidal error on the force: REA adjusts accelerations (not the tightly
    // measured force) and leaves no residual.
    let model = random_tree(3, 6, false, true).expect("tree");
    let seg = SegmentId(2);
    let inputs = consistent_trial(&model, seg, 121, 120.0, 5.0);
    let out = run(&model, &inputs, &ReaSettings::default());
    assert!(out.diverged_at.is_none());
    let res = residual_after(&model, &inputs, &out);
    assert!(res < 1e-6, "residual after {res:e}");
    // Reactions change by ~SD-weighted amounts only: far below 1e-3 N.
    let dmax = (0..inputs.n_frames())
        .map(|k| {
            (0..3)
                .map(|i| (out.force[k][i] - inputs.contacts[0].force[k][i]).abs())
                .fold(0.0, f64::max)
        })
        .fold(0.0, f64::max);
    assert!(dmax < 1e-3, "force changed by {dmax}");
    // Standard inverse dynamics on the measured data has a residual of ~5 N.
    let nq = model.nq();
    let mut data = Data::new(&model);
    let k = 30;
    let c = &inputs.contacts[0];
    let w = ExternalWrench {
        segment: seg,
        point: Vec3::from(c.point[k]),
        force: Vec3::from(c.force[k]),
        moment: Vec3::from(c.moment[k]),
    };
    rnea(
        &model,
        &mut data,
        &inputs.q[k * nq..(k + 1) * nq],
        &inputs.qd[k * nq..(k + 1) * nq],
        &inputs.qdd[k * nq..(k + 1) * nq],
        &[w],
    );
    let before = ground_wrench(&data).f.norm();
    assert!(before > 1.0, "residual before {before}");
}
