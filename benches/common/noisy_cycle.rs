//! The benchmarks' trial: the built-in model walking one 1.1 s gait cycle at 120 Hz (133
//! frames) with 6 mm marker noise. Included with `#[path]` by the bench files that use it.

use rea_core::builtin::full_body;
use rea_core::rea::TrialInputs;
use rea_core::synth::{SynthSettings, synthesize};

/// The built-in model and the first 133 frames of its noisy synthetic walking.
pub fn noisy_cycle() -> (rea_core::model::Model, TrialInputs) {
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
