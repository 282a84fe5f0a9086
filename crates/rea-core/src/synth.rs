//! Synthetic truth for testing REA without any REA code (in progress: the ground-reaction
//! helpers the gait pattern needs).

use crate::data::Data;
use crate::dynamics::rnea_forward;
use crate::kinematics::forward_kinematics_velocity;
use crate::model::Model;
use crate::spatial::{Force, Vec3};

/// The total wrench the ground must supply (world axes, about the world origin; `n` moment,
/// `f` force) for the motion `(q, q̇, q̈)`: the rate of whole-body momentum plus the weight.
/// Runs the velocity kinematics. Checked against `f − A q̈` of the whole-body equations.
pub fn ground_wrench(model: &Model, data: &mut Data, q: &[f64], qd: &[f64], qdd: &[f64]) -> Force {
    forward_kinematics_velocity(model, data, q, qd);
    ground_wrench_after_kinematics(model, data, qd, qdd)
}

/// [`ground_wrench`] when the velocity kinematics already ran for this state.
pub(crate) fn ground_wrench_after_kinematics(
    model: &Model,
    data: &mut Data,
    qd: &[f64],
    qdd: &[f64],
) -> Force {
    rnea_forward(model, data, qd, qdd);
    data.root_wrench
}

/// The centre of pressure of a wrench (world axes, about the origin) on the floor `y = 0`:
/// the floor point about which the moment has no horizontal component, and the remaining
/// vertical free moment (Nm). `None` unless the vertical force is positive.
pub fn center_of_pressure(w: &Force) -> Option<(Vec3, f64)> {
    let fy = w.f.y;
    if fy.is_nan() || fy <= 0.0 {
        return None;
    }
    let x = w.n.z / fy;
    let z = -w.n.x / fy;
    // Moment about p = (x, 0, z): n − p × f; its y component is the free moment.
    let free = w.n.y - (z * w.f.x - x * w.f.z);
    Some((Vec3::new(x, 0.0, z), free))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cop_of_a_force_at_a_floor_point() {
        let f = Vec3::new(30.0, 700.0, -10.0);
        let p = Vec3::new(0.4, 0.0, -0.1);
        let w = Force::at_point(&f, &Vec3::new(0.0, 2.5, 0.0), &p);
        let (c, free) = center_of_pressure(&w).expect("upward force");
        assert!((c - p).norm() < 1e-14);
        assert!((free - 2.5).abs() < 1e-12);
        assert!(center_of_pressure(&Force::new(Vec3::zeros(), -f)).is_none());
    }
}
