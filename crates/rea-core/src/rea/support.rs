//! Support polygons of contacts for the feasible frame step ([`super::conic`]): a convex
//! polygon in the contact segment's frame, lying in the segment's sole plane, that the centre
//! of pressure must stay inside (plus a margin).
//!
//! Derived once per trial (setup, may allocate): either given by the user
//! ([`super::conic::ConicSettings::support_polygons`], vertices in the segment frame) or from
//! the markers on the contact segment and its descendants (e.g. `calcn` and `toes`): their
//! convex hull after projection onto the sole plane. If the markers are collinear (the built-in
//! model has only `Heel` and `Toe.Tip` on the foot's midline), the polygon is the rectangle
//! along them with breadth `foot_breadth_ratio` times their distance.

use crate::data::Data;
use crate::error::{Error, Result};
use crate::kinematics::{forward_kinematics, segment_pose};
use crate::model::{Model, SegmentId};
use crate::spatial::{Transform, Vec3};

/// Convex hull (counter-clockwise, no collinear points) of 2-D points, Andrew's monotone chain.
pub fn convex_hull_2d(points: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let mut p: Vec<[f64; 2]> = points.to_vec();
    p.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    p.dedup();
    if p.len() < 3 {
        return p;
    }
    let cross = |o: &[f64; 2], a: &[f64; 2], b: &[f64; 2]| {
        (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    };
    let mut hull: Vec<[f64; 2]> = Vec::with_capacity(2 * p.len());
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &[f64; 2]>> = if pass == 0 {
            Box::new(p.iter())
        } else {
            Box::new(p.iter().rev())
        };
        for q in iter {
            while hull.len() >= start + 2
                && cross(&hull[hull.len() - 2], &hull[hull.len() - 1], q) <= 1e-12
            {
                hull.pop();
            }
            hull.push(*q);
        }
        hull.pop();
    }
    hull
}

/// Signed area of a 2-D polygon (positive if counter-clockwise).
pub fn signed_area(poly: &[[f64; 2]]) -> f64 {
    let n = poly.len();
    let mut a = 0.0;
    for i in 0..n {
        let (p, q) = (poly[i], poly[(i + 1) % n]);
        a += p[0] * q[1] - q[0] * p[1];
    }
    0.5 * a
}

/// Two unit tangents `(t1, t2)` with `t1 × t2 = n` for a unit normal `n`.
pub fn tangent_basis(n: &Vec3) -> (Vec3, Vec3) {
    // t2 along the world axis least aligned with n, made orthogonal; t1 = t2 × n.
    let axis = if n.x.abs() <= n.y.abs() && n.x.abs() <= n.z.abs() {
        Vec3::x()
    } else if n.y.abs() <= n.z.abs() {
        Vec3::y()
    } else {
        Vec3::z()
    };
    let t2 = (axis - n * n.dot(&axis)).normalize();
    let t1 = t2.cross(n);
    (t1, t2)
}

/// The support polygon of `segment` in its own frame (vertices counter-clockwise seen from
/// the side the normal points to, in the sole plane), from `given` vertices or from the
/// markers of the segment and its descendants. `normal` is the world surface normal; the
/// sole plane is taken perpendicular to it at the model's default pose, at the height of the
/// lowest marker (or vertex).
pub fn support_polygon(
    model: &Model,
    segment: SegmentId,
    given: Option<&[[f64; 3]]>,
    normal: &Vec3,
    foot_breadth_ratio: f64,
) -> Result<Vec<Vec3>> {
    let seg_name = &model.segments()[segment.0].name;
    let (pts, world_from_seg) = segment_points(model, segment, given);
    let n_seg = world_from_seg.rot.transpose() * normal;
    let (t1, t2) = tangent_basis(&n_seg);
    if pts.len() < 2 {
        return Err(Error::Settings {
            name: format!("support_polygons.{seg_name}"),
            msg: format!(
                "segment '{seg_name}' has {} marker(s) on it or its descendants: give its \
                 support polygon (vertices in the segment frame, m) or disable the centre-of-\
                 pressure constraint",
                pts.len()
            ),
        });
    }
    let height = pts
        .iter()
        .map(|p| p.dot(&n_seg))
        .fold(f64::INFINITY, f64::min);
    let flat: Vec<[f64; 2]> = pts.iter().map(|p| [p.dot(&t1), p.dot(&t2)]).collect();
    let mut hull = convex_hull_2d(&flat);
    if hull.len() < 3 || signed_area(&hull).abs() < 1e-6 {
        hull = collinear_rectangle(&flat, foot_breadth_ratio, seg_name)?;
    }
    if signed_area(&hull) < 0.0 {
        hull.reverse();
    }
    if signed_area(&hull) < 1e-6 {
        return Err(Error::Settings {
            name: format!("support_polygons.{seg_name}"),
            msg: "the support polygon has (nearly) zero area".into(),
        });
    }
    Ok(hull
        .iter()
        .map(|h| t1 * h[0] + t2 * h[1] + n_seg * height)
        .collect())
}

/// The points of the polygon in the frame of `segment`, and the segment's pose, at the
/// model's default pose: the `given` vertices, or the markers of the segment and its
/// descendants (each expressed in the contact segment's frame).
fn segment_points(
    model: &Model,
    segment: SegmentId,
    given: Option<&[[f64; 3]]>,
) -> (Vec<Vec3>, Transform) {
    // Markers on descendants are in their own frames: express every point in the contact
    // segment's frame at the default pose, and find the sole normal there.
    let mut data = Data::new(model);
    let q0 = model.default_q();
    forward_kinematics(model, &mut data, &q0);
    let world_from_seg = segment_pose(model, &data, segment);
    let pts: Vec<Vec3> = match given {
        Some(v) => v.iter().map(|p| Vec3::from(*p)).collect(),
        None => model
            .markers()
            .iter()
            .filter(|m| m.segment == segment || model.ancestors(m.segment).contains(&segment))
            .map(|m| {
                let w = segment_pose(model, &data, m.segment).apply_point(&m.location);
                world_from_seg.inverse_apply_point(&w)
            })
            .collect(),
    };
    (pts, world_from_seg)
}

/// For (nearly) collinear points `flat` in the sole plane: the rectangle along their
/// farthest pair, `foot_breadth_ratio` times its length wide.
///
/// # Errors
/// [`Error::Settings`] when the points span less than 1 mm.
fn collinear_rectangle(
    flat: &[[f64; 2]],
    foot_breadth_ratio: f64,
    seg_name: &str,
) -> Result<Vec<[f64; 2]>> {
    let (mut best, mut a, mut b) = (0.0, flat[0], flat[0]);
    for i in 0..flat.len() {
        for j in i + 1..flat.len() {
            let d = (flat[i][0] - flat[j][0]).hypot(flat[i][1] - flat[j][1]);
            if d > best {
                (best, a, b) = (d, flat[i], flat[j]);
            }
        }
    }
    if best < 1e-3 {
        return Err(Error::Settings {
            name: format!("support_polygons.{seg_name}"),
            msg: format!(
                "the points of segment '{seg_name}' span {best:.4} m in its sole plane: \
                 give its support polygon"
            ),
        });
    }
    let e = [(b[0] - a[0]) / best, (b[1] - a[1]) / best];
    let w = 0.5 * foot_breadth_ratio * best;
    let side = [-e[1] * w, e[0] * w];
    Ok(vec![
        [a[0] - side[0], a[1] - side[1]],
        [b[0] - side[0], b[1] - side[1]],
        [b[0] + side[0], b[1] + side[1]],
        [a[0] + side[0], a[1] + side[1]],
    ])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hull_of_a_square_with_inner_points() {
        let pts = [
            [0.0, 0.0],
            [1.0, 0.0],
            [0.5, 0.5],
            [1.0, 1.0],
            [0.0, 1.0],
            [0.5, 0.0],
        ];
        let h = convex_hull_2d(&pts);
        assert_eq!(h.len(), 4);
        assert!((signed_area(&h) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn tangents_are_right_handed() {
        for n in [Vec3::y(), Vec3::new(0.1, 0.9, -0.2).normalize(), Vec3::x()] {
            let (t1, t2) = tangent_basis(&n);
            assert!((t1.cross(&t2) - n).norm() < 1e-12);
            assert!(t1.dot(&n).abs() < 1e-12 && t2.dot(&n).abs() < 1e-12);
        }
        let (t1, t2) = tangent_basis(&Vec3::y());
        assert!((t1 - Vec3::z()).norm() < 1e-12 && (t2 - Vec3::x()).norm() < 1e-12);
    }
}
