//! Criterion benchmark of the model adjustment (issue 16): the estimate (`mass+com`, the
//! reported default set) from one gait cycle (133 frames at 120 Hz, the built-in model) and
//! from five such trials, beside the `pelvis` REA solve of the same cycle, measured in one
//! run so that the ratio is on one machine state. Target: the estimate under 10 % of an REA
//! solve.
//!
//! Measured (`--quick`, 2-core AMD EPYC shared with other builds, load average ~12, so the
//! absolute times are inflated and the ratios are what counts): estimate 3.18 ms for one
//! trial, 15.4 ms for five, REA pelvis solve 1.06 s: 0.3 % and 1.5 % of one solve.
//!
//! Short mode for CI: `cargo bench -p rea-core --bench adjust -- --quick`.

use criterion::{Criterion, criterion_group, criterion_main};
use rea_core::adjust::{AdjustSettings, Observations, adjust_from_observations, measured_wrenches};
use rea_core::rea::solve::no_observer;
use rea_core::rea::{QuinticHermiteMotion, ReaSettings, solve};

#[path = "common/noisy_cycle.rs"]
mod noisy_cycle;

fn adjust(c: &mut Criterion) {
    let (model, inputs) = noisy_cycle::noisy_cycle();
    let one = Observations {
        q: inputs.q.clone(),
        qd: inputs.qd.clone(),
        qdd: inputs.qdd.clone(),
        wrench: measured_wrenches(&inputs.contacts, 0..133),
        correlation_frames: 10.0,
        time: inputs.time.clone(),
        trial_starts: Vec::new(),
    };
    let mut five = Observations::default();
    for _ in 0..5 {
        five.append(one.clone());
    }
    let settings = AdjustSettings::default();
    c.bench_function("model adjustment estimate, 1 trial (133 frames)", |b| {
        b.iter(|| {
            adjust_from_observations(&model, &one, &settings, &mut Vec::new()).expect("estimate")
        })
    });
    c.bench_function("model adjustment estimate, 5 trials (665 frames)", |b| {
        b.iter(|| {
            adjust_from_observations(&model, &five, &settings, &mut Vec::new()).expect("estimate")
        })
    });
    let nq = model.nq();
    let motion = QuinticHermiteMotion::new(&inputs.time, &inputs.q, &inputs.qd, &inputs.qdd, nq);
    let rea = ReaSettings::default();
    let mut g = c.benchmark_group("reference");
    g.sample_size(10);
    g.bench_function("REA pelvis solve, 1 trial (133 frames)", |b| {
        b.iter(|| solve(&model, &inputs, &motion, &rea, &mut no_observer()).expect("solve"))
    });
    g.finish();
}

criterion_group!(benches, adjust);
criterion_main!(benches);
