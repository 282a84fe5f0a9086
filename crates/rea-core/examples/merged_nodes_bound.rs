//! Issue 19 point 2, "merge 3-axis joints into single nodes if it pays": the most that
//! merging can save in the per-node kernels, measured.
//!
//! rea flattens every joint into one node per moving transform axis (the built-in model:
//! 12 segments, 27 nodes; the pelvis is 6 nodes, each hip, the back and each shoulder 3).
//! A merged design would have one node per joint (12), each doing at least the work of a
//! one-axis node (its pose, the velocity and acceleration recursion, the body force) plus
//! the multi-axis part (a rotation from 3 angles, a 6 x 3 motion subspace that depends on
//! q, its derivative term, 3 projections in the backward pass). So the kernels of a model
//! with the same 12 segments and **one axis per joint** (the first of each joint) are a
//! lower bound of a merged model's cost, and `built-in - bound` an upper bound of what
//! merging can save. Timed like `kernel_timing` (minimum over batches of the mean per call).
//!
//! ```text
//! cargo run --release -p rea-core --example merged_nodes_bound -- [calls=100] [batches=3000]
//! ```

use std::hint::black_box;

mod common;
use common::{count_arg, min_per_call_us};

use faer::Mat;
use rea_core::builtin::full_body;
use rea_core::data::Data;
use rea_core::dynamics::rnea;
use rea_core::kinematics::forward_kinematics;
use rea_core::model::{CoordinateId, CoordinateSpec, JointSpec, Model, ModelBuilder, SegmentSpec};
use rea_core::spatial::Vec3;
use rea_core::testing::random_state;
use rea_core::whole_body::{n_unknowns, whole_body_equations};

/// The model's segments with each joint cut to its first moving axis (and only the
/// coordinates those axes use).
fn one_axis_per_joint(model: &Model) -> Result<Model, String> {
    let mut b = ModelBuilder::new("one axis per joint");
    b.gravity(model.gravity());
    for s in model.segments() {
        b.add_segment(SegmentSpec {
            name: s.name.clone(),
            mass: s.mass,
            com: s.com,
            inertia: s.inertia,
        });
    }
    for j in model.joints() {
        let Some(mut axis) = j.axes.iter().find(|a| a.coordinate.is_some()).cloned() else {
            return Err(format!("joint '{}' has no moving axis", j.name));
        };
        let c = &model.coordinates()[axis.coordinate.map_or(0, |c| c.0)];
        let id: CoordinateId = b.add_coordinate(CoordinateSpec {
            name: c.name.clone(),
            kind: c.kind,
            default: c.default,
            range: c.range,
            locked: false,
            clamped: false,
        });
        axis.coordinate = Some(id);
        b.add_joint(JointSpec {
            name: j.name.clone(),
            kind: j.kind,
            parent: j.parent,
            child: j.child,
            parent_from_joint: j.parent_from_joint,
            child_from_joint: j.child_from_joint,
            axes: vec![axis],
        });
    }
    b.build().map_err(|e| e.to_string())
}

/// (forward kinematics, RNEA, whole-body equations with two contacts), µs per call.
fn kernels(model: &Model, calls: usize, batches: usize) -> [f64; 3] {
    let mut data = Data::new(model);
    let (q, qd, qdd) = random_state(model, 1);
    let points = [Vec3::new(0.1, 0.0, 0.1), Vec3::new(0.5, 0.0, -0.1)];
    let mut a = Mat::<f64>::zeros(6, n_unknowns(model, 2));
    let mut f = [0.0; 6];
    let d = &mut data;
    let fk = min_per_call_us(
        || forward_kinematics(model, d, black_box(&q)),
        calls,
        batches,
    );
    let id = min_per_call_us(
        || {
            black_box(rnea(model, d, black_box(&q), &qd, &qdd, &[]));
        },
        calls,
        batches,
    );
    let wb = min_per_call_us(
        || {
            let r = whole_body_equations(model, d, black_box(&q), &qd, &points, a.as_mut(), &mut f);
            black_box(r.is_ok());
        },
        calls,
        batches,
    );
    [fk, id, wb]
}

fn main() -> Result<(), String> {
    let arg =
        |i: usize, default: usize| count_arg(i, default, "merged_nodes_bound [calls] [batches]");
    let (calls, batches) = (arg(1, 100)?, arg(2, 3000)?);
    let full = full_body(1.75, 72.0).map_err(|e| e.to_string())?;
    let bound = one_axis_per_joint(&full)?;
    println!(
        "built-in: {} nodes, nq {}; bound (one axis per joint): {} nodes, nq {}",
        full.n_nodes(),
        full.nq(),
        bound.n_nodes(),
        bound.nq()
    );
    println!("min over {batches} batches of {calls} calls, us per call");
    println!(
        "{:<10} {:>14} {:>10} {:>14} {:>16}",
        "model", "forward kin.", "RNEA", "whole-body A,f", ""
    );
    // Alternate the two models twice: the machine is shared.
    let mut best = [[f64::INFINITY; 3]; 2];
    for _ in 0..2 {
        for (k, m) in [&full, &bound].into_iter().enumerate() {
            let t = kernels(m, calls, batches);
            for i in 0..3 {
                best[k][i] = best[k][i].min(t[i]);
            }
        }
    }
    for (name, t) in [("built-in", best[0]), ("bound", best[1])] {
        println!("{name:<10} {:>14.3} {:>10.3} {:>14.3}", t[0], t[1], t[2]);
    }
    let save: Vec<String> = (0..3)
        .map(|i| format!("{:.0} %", 100.0 * (1.0 - best[1][i] / best[0][i])))
        .collect();
    println!(
        "most merging can save: forward kinematics {}, RNEA {}, whole-body equations {}",
        save[0], save[1], save[2]
    );
    Ok(())
}
