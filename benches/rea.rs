//! Criterion benchmarks of REA on the built-in model walking one 1.1 s gait cycle at 120 Hz
//! (133 frames): one simulation, and the `pelvis` and `full` outer optimisations on a noisy
//! trial (6 mm marker noise). Targets (issue 3, 2-core machine): one simulation under 3 ms,
//! `pelvis` under 0.3 s, `full` under 3 s.
//!
//! Short mode for CI: `cargo bench -p rea-core --bench rea -- --quick`.

use criterion::{Criterion, criterion_group, criterion_main};
use rea_core::builtin::full_body;
use rea_core::rea::solve::no_observer;
use rea_core::rea::{
    OptimizeMode, QuinticHermiteMotion, ReaSettings, SimOutput, Simulator, TrialInputs, solve,
};
use rea_core::synth::{SynthSettings, synthesize};

fn inputs() -> (rea_core::model::Model, TrialInputs) {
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
    (model, inputs)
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
    let mut g = c.benchmark_group("REA optimisation");
    g.sample_size(10);
    for mode in [OptimizeMode::Pelvis, OptimizeMode::Full] {
        let s = ReaSettings {
            optimize: mode,
            ..Default::default()
        };
        g.bench_function(format!("{mode:?}"), |b| {
            b.iter(|| {
                solve(&model, &inputs, &motion, &s, &mut no_observer())
                    .expect("solve")
                    .optimizer
                    .evaluations
            })
        });
    }
    g.finish();
}

criterion_group!(benches, rea);
criterion_main!(benches);
