//! One `rea::solve` on the benchmarks' trial (benches/common/noisy_cycle.rs), for instruction
//! counts under `valgrind --tool=callgrind`, and a checksum of every output bit so that a
//! refactoring can be shown not to change one floating-point operation.
//!
//! ```text
//! cargo build --release -p rea-core --example solve_count
//! valgrind --tool=callgrind target/release/examples/solve_count pelvis|full|feasible
//! ```

#[path = "../../../benches/common/noisy_cycle.rs"]
mod noisy_cycle;

use rea_core::rea::solve::no_observer;
use rea_core::rea::{OptimizeMode, QuinticHermiteMotion, ReaSettings, ReactionMode, solve};

fn main() -> Result<(), String> {
    let what = std::env::args().nth(1).unwrap_or_else(|| "pelvis".into());
    let (model, inputs) = noisy_cycle::noisy_cycle();
    let nq = model.nq();
    let motion = QuinticHermiteMotion::new(&inputs.time, &inputs.q, &inputs.qd, &inputs.qdd, nq);
    let settings = match what.as_str() {
        "pelvis" => ReaSettings::default(),
        "full" => ReaSettings {
            optimize: OptimizeMode::Full,
            ..Default::default()
        },
        "feasible" => ReaSettings {
            reactions: ReactionMode::Feasible,
            ..Default::default()
        },
        other => return Err(format!("unknown case '{other}': pelvis, full or feasible")),
    };
    let r = solve(&model, &inputs, &motion, &settings, &mut no_observer())
        .map_err(|e| e.to_string())?;
    // FNV-1a over the bits of every per-frame output.
    let mut h: u64 = 0xcbf29ce484222325;
    let mut eat = |v: f64| {
        for b in v.to_bits().to_le_bytes() {
            h = (h ^ b as u64).wrapping_mul(0x100000001b3);
        }
    };
    for v in
        r.q.iter()
            .chain(&r.qd)
            .chain(&r.qdd)
            .chain(&r.moments)
            .chain(&r.moments_before)
            .chain(&r.marker_errors)
    {
        eat(*v);
    }
    for v in r.residual_after.iter().chain(&r.residual_before) {
        v.iter().for_each(|x| eat(*x));
    }
    for c in &r.contacts {
        for f in c.force.iter().chain(&c.point).chain(&c.moment) {
            f.iter().for_each(|x| eat(*x));
        }
    }
    eat(r.optimizer.final_cost);
    println!(
        "{what}: {} evaluations, final cost {:.17e}, max violation {:e}, checksum {h:016x}",
        r.optimizer.evaluations, r.optimizer.final_cost, r.max_violation
    );
    Ok(())
}
