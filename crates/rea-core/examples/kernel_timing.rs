//! rea's kernels timed exactly as `benches/pinocchio_cpp/bench.cpp` times Pinocchio's: the
//! minimum over `batches` batches of `calls` calls of the mean time per call, after a
//! warm-up, on the built-in model (1.75 m, 72 kg: the model `rea model export` writes) at a
//! random state, two foot wrenches for the "rnea (2 wrenches)" row. Criterion's figures
//! (benches/core.rs) are means over long samples, which on a machine shared with other
//! builds include other processes' time slices; this is the like-for-like figure beside
//! Pinocchio's (benches/pinocchio_cpp/run.sh runs both).
//!
//! ```text
//! cargo run --release -p rea-core --example kernel_timing -- [calls=100] [batches=5000]
//! ```

use std::hint::black_box;

mod common;
use common::{count_arg, min_per_call_us};

use rea_core::builtin::full_body;
use rea_core::data::Data;
use rea_core::dynamics::{ExternalWrench, crba, forward_dynamics, rnea};
use rea_core::kinematics::forward_kinematics;
use rea_core::spatial::Vec3;
use rea_core::testing::random_state;

fn main() -> Result<(), String> {
    let arg = |i: usize, default: usize| count_arg(i, default, "kernel_timing [calls] [batches]");
    let (calls, batches) = (arg(1, 100)?, arg(2, 5000)?);
    let model = full_body(1.75, 72.0).map_err(|e| e.to_string())?;
    let mut data = Data::new(&model);
    let (q, qd, qdd) = random_state(&model, 1);
    let foot = |name: &str| model.segment_id(name).map_err(|e| e.to_string());
    let wrenches = [
        ExternalWrench {
            segment: foot("calcn_r")?,
            point: Vec3::new(0.1, 0.0, 0.08),
            force: Vec3::new(50.0, 600.0, 10.0),
            moment: Vec3::new(0.0, 2.0, 0.0),
        },
        ExternalWrench {
            segment: foot("calcn_l")?,
            point: Vec3::new(-0.4, 0.0, -0.08),
            force: Vec3::new(-40.0, 200.0, -5.0),
            moment: Vec3::new(0.0, -1.0, 0.0),
        },
    ];
    let tau = qdd.clone();
    println!(
        "rea {} (built-in model, kernel_timing): nq = {}, {} segments",
        env!("CARGO_PKG_VERSION"),
        model.nq(),
        model.segments().len()
    );
    println!("timing: min over {batches} batches of {calls} calls");
    let d = &mut data;
    let rows: [(&str, f64); 5] = [
        (
            "forwardKinematics",
            min_per_call_us(
                || forward_kinematics(&model, d, black_box(&q)),
                calls,
                batches,
            ),
        ),
        (
            "rnea",
            min_per_call_us(
                || {
                    black_box(rnea(&model, d, black_box(&q), &qd, &qdd, &[]));
                },
                calls,
                batches,
            ),
        ),
        (
            "rnea (2 wrenches)",
            min_per_call_us(
                || {
                    black_box(rnea(&model, d, black_box(&q), &qd, &qdd, &wrenches));
                },
                calls,
                batches,
            ),
        ),
        (
            "crba",
            min_per_call_us(|| crba(&model, d, black_box(&q)), calls, batches),
        ),
        (
            "forward_dynamics",
            min_per_call_us(
                || {
                    let _ = black_box(forward_dynamics(&model, d, black_box(&q), &qd, &tau, &[]));
                },
                calls,
                batches,
            ),
        ),
    ];
    for (name, us) in rows {
        println!("{name:<20} {us:8.3} us");
    }
    Ok(())
}
