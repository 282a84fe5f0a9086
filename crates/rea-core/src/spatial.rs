//! Spatial (6-D) algebra in the compact form of Featherstone, *Rigid Body Dynamics Algorithms*
//! (2008), chapter 2: rigid transforms as rotation + translation, motion and force vectors as
//! pairs of 3-vectors, spatial inertia as (mass, first moment, rotational inertia about the
//! frame origin). Nothing here allocates.
//!
//! Conventions used everywhere in rea:
//! - A transform `a_from_b` maps coordinates of a point in frame b to frame a:
//!   `p_a = rot * p_b + trans`; so `world_from_a * a_from_b = world_from_b`.
//! - A motion vector (angular `w`, linear `v`) is expressed in some frame and taken at that
//!   frame's origin; a force vector (moment `n`, force `f`) likewise.

use nalgebra::{Matrix3, Vector3};

/// 3-vector alias.
pub type Vec3 = Vector3<f64>;
/// 3x3 matrix alias.
pub type Mat3 = Matrix3<f64>;

/// Skew-symmetric cross-product matrix `[v]x` with `[v]x u = v x u`.
#[inline]
pub fn skew(v: &Vec3) -> Mat3 {
    Mat3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// Rotation matrix about a unit `axis` by `angle` (Rodrigues).
#[inline]
pub fn axis_angle(axis: &Vec3, angle: f64) -> Mat3 {
    let (s, c) = angle.sin_cos();
    let k = skew(axis);
    Mat3::identity() + k * s + k * k * (1.0 - c)
}

/// Rotation matrix from URDF roll-pitch-yaw: `Rz(yaw) * Ry(pitch) * Rx(roll)`.
pub fn rpy_to_matrix(rpy: [f64; 3]) -> Mat3 {
    let rx = axis_angle(&Vec3::x(), rpy[0]);
    let ry = axis_angle(&Vec3::y(), rpy[1]);
    let rz = axis_angle(&Vec3::z(), rpy[2]);
    rz * ry * rx
}

/// Roll-pitch-yaw of a rotation matrix (inverse of [`rpy_to_matrix`]; pitch in [-pi/2, pi/2]).
pub fn matrix_to_rpy(r: &Mat3) -> [f64; 3] {
    let pitch = (-r[(2, 0)]).clamp(-1.0, 1.0).asin();
    if pitch.cos().abs() > 1e-9 {
        let roll = r[(2, 1)].atan2(r[(2, 2)]);
        let yaw = r[(1, 0)].atan2(r[(0, 0)]);
        [roll, pitch, yaw]
    } else {
        // Gimbal lock: put everything in yaw.
        let yaw = (-r[(0, 1)]).atan2(r[(1, 1)]);
        [0.0, pitch, yaw]
    }
}

/// Rotation matrix from body-fixed X-Y-Z Euler angles (OpenSim's `orientation` of a frame):
/// `Rx(a) * Ry(b) * Rz(c)`.
pub fn body_fixed_xyz(angles: [f64; 3]) -> Mat3 {
    axis_angle(&Vec3::x(), angles[0])
        * axis_angle(&Vec3::y(), angles[1])
        * axis_angle(&Vec3::z(), angles[2])
}

/// Body-fixed X-Y-Z Euler angles of a rotation (inverse of [`body_fixed_xyz`]).
pub fn matrix_to_body_fixed_xyz(r: &Mat3) -> [f64; 3] {
    let b = r[(0, 2)].clamp(-1.0, 1.0).asin();
    if b.cos().abs() > 1e-9 {
        let a = (-r[(1, 2)]).atan2(r[(2, 2)]);
        let c = (-r[(0, 1)]).atan2(r[(0, 0)]);
        [a, b, c]
    } else {
        let a = r[(2, 1)].atan2(r[(1, 1)]);
        [a, b, 0.0]
    }
}

/// Rigid transform `a_from_b`: rotation `rot` (columns are b's axes in a) and translation
/// `trans` (b's origin in a).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Transform {
    pub rot: Mat3,
    pub trans: Vec3,
}

impl Default for Transform {
    fn default() -> Self {
        Self::identity()
    }
}

impl Transform {
    /// The identity transform.
    #[inline]
    pub fn identity() -> Self {
        Self {
            rot: Mat3::identity(),
            trans: Vec3::zeros(),
        }
    }

    /// A transform from rotation and translation.
    #[inline]
    pub fn new(rot: Mat3, trans: Vec3) -> Self {
        Self { rot, trans }
    }

    /// A pure translation.
    #[inline]
    pub fn from_translation(trans: Vec3) -> Self {
        Self {
            rot: Mat3::identity(),
            trans,
        }
    }

    /// A pure rotation.
    #[inline]
    pub fn from_rotation(rot: Mat3) -> Self {
        Self {
            rot,
            trans: Vec3::zeros(),
        }
    }

    /// Composition `self * other` (`a_from_b * b_from_c = a_from_c`).
    #[inline]
    pub fn compose(&self, other: &Transform) -> Transform {
        Transform {
            rot: self.rot * other.rot,
            trans: self.rot * other.trans + self.trans,
        }
    }

    /// Inverse (`b_from_a` of `a_from_b`).
    #[inline]
    pub fn inverse(&self) -> Transform {
        let rt = self.rot.transpose();
        Transform {
            rot: rt,
            trans: -(rt * self.trans),
        }
    }

    /// Maps a point of frame b into frame a.
    #[inline]
    pub fn apply_point(&self, p: &Vec3) -> Vec3 {
        self.rot * p + self.trans
    }

    /// Maps a point of frame a into frame b.
    #[inline]
    pub fn inverse_apply_point(&self, p: &Vec3) -> Vec3 {
        self.rot.tr_mul(&(p - self.trans))
    }

    /// Motion vector given in b, expressed in a.
    #[inline]
    pub fn apply_motion(&self, m: &Motion) -> Motion {
        let w = self.rot * m.w;
        Motion {
            w,
            v: self.rot * m.v + self.trans.cross(&w),
        }
    }

    /// Motion vector given in a, expressed in b.
    #[inline]
    pub fn inverse_apply_motion(&self, m: &Motion) -> Motion {
        Motion {
            w: self.rot.tr_mul(&m.w),
            v: self.rot.tr_mul(&(m.v - self.trans.cross(&m.w))),
        }
    }

    /// Force vector given in b, expressed in a.
    #[inline]
    pub fn apply_force(&self, f: &Force) -> Force {
        let force = self.rot * f.f;
        Force {
            n: self.rot * f.n + self.trans.cross(&force),
            f: force,
        }
    }

    /// Spatial inertia given in b, expressed in a (`X* I X^-1`; Featherstone 2008 eq. 2.66).
    ///
    /// With `h' = R h` and `t` the translation, the parallel-axis shift of the rotational
    /// inertia is `Ī_a = R Ī Rᵀ − [h']×[t]× − [t]×[h']× − m [t]×²` (from the inertia about the
    /// centre of mass, no division by the mass). The identity `[a]×[b]× = b aᵀ − (a·b) 1`
    /// turns the shift into symmetric outer products,
    /// `Ī_a = R Ī Rᵀ − (t h'ᵀ + h' tᵀ + m t tᵀ) + (2 h'·t + m t·t) 1`,
    /// and `R Ī Rᵀ` is symmetric, so only its upper triangle is computed.
    #[inline]
    pub fn apply_inertia(&self, i: &Inertia) -> Inertia {
        let r = &self.rot;
        let t = &self.trans;
        let rh = r * i.h;
        // R Ī (full), then the upper triangle of (R Ī) Rᵀ.
        let ri = r * i.ibar;
        let d = 2.0 * rh.dot(t) + i.m * t.dot(t);
        // Entry (a, b) of the result: row a of R Ī times row b of R, minus the outer
        // products, plus d on the diagonal.
        let e = |a: usize, b: usize| {
            ri[(a, 0)] * r[(b, 0)] + ri[(a, 1)] * r[(b, 1)] + ri[(a, 2)] * r[(b, 2)]
                - (t[a] * rh[b] + rh[a] * t[b] + i.m * t[a] * t[b])
        };
        let (xx, yy, zz) = (e(0, 0) + d, e(1, 1) + d, e(2, 2) + d);
        let (xy, xz, yz) = (e(0, 1), e(0, 2), e(1, 2));
        Inertia {
            m: i.m,
            h: rh + t * i.m,
            ibar: Mat3::new(xx, xy, xz, xy, yy, yz, xz, yz, zz),
        }
    }
}

/// Spatial motion vector: angular `w` and linear `v` (velocity of the point at the frame
/// origin), in one frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Motion {
    pub w: Vec3,
    pub v: Vec3,
}

impl Default for Motion {
    fn default() -> Self {
        Self::zero()
    }
}

impl Motion {
    /// The zero motion.
    #[inline]
    pub fn zero() -> Self {
        Self {
            w: Vec3::zeros(),
            v: Vec3::zeros(),
        }
    }

    /// Motion from angular and linear parts.
    #[inline]
    pub fn new(w: Vec3, v: Vec3) -> Self {
        Self { w, v }
    }

    /// Motion cross product `self x m` (Featherstone eq. 2.31).
    #[inline]
    pub fn cross_motion(&self, m: &Motion) -> Motion {
        Motion {
            w: self.w.cross(&m.w),
            v: self.w.cross(&m.v) + self.v.cross(&m.w),
        }
    }

    /// Force cross product `self x* f` (Featherstone eq. 2.32).
    #[inline]
    pub fn cross_force(&self, f: &Force) -> Force {
        Force {
            n: self.w.cross(&f.n) + self.v.cross(&f.f),
            f: self.w.cross(&f.f),
        }
    }

    /// Scaled copy.
    #[inline]
    pub fn scale(&self, s: f64) -> Motion {
        Motion {
            w: self.w * s,
            v: self.v * s,
        }
    }

    /// Sum.
    #[inline]
    pub fn add(&self, o: &Motion) -> Motion {
        Motion {
            w: self.w + o.w,
            v: self.v + o.v,
        }
    }

    /// Inner product with a force (power).
    #[inline]
    pub fn dot_force(&self, f: &Force) -> f64 {
        self.w.dot(&f.n) + self.v.dot(&f.f)
    }
}

/// Spatial force vector: moment `n` about the frame origin and force `f`, in one frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Force {
    pub n: Vec3,
    pub f: Vec3,
}

impl Default for Force {
    fn default() -> Self {
        Self::zero()
    }
}

impl Force {
    /// The zero force.
    #[inline]
    pub fn zero() -> Self {
        Self {
            n: Vec3::zeros(),
            f: Vec3::zeros(),
        }
    }

    /// Force from moment and force parts.
    #[inline]
    pub fn new(n: Vec3, f: Vec3) -> Self {
        Self { n, f }
    }

    /// A force `force` acting at `point` plus a free `moment`, all in one frame, as a spatial
    /// force about that frame's origin.
    #[inline]
    pub fn at_point(force: &Vec3, moment: &Vec3, point: &Vec3) -> Self {
        Self {
            n: moment + point.cross(force),
            f: *force,
        }
    }

    /// Sum.
    #[inline]
    pub fn add(&self, o: &Force) -> Force {
        Force {
            n: self.n + o.n,
            f: self.f + o.f,
        }
    }

    /// Difference.
    #[inline]
    pub fn sub(&self, o: &Force) -> Force {
        Force {
            n: self.n - o.n,
            f: self.f - o.f,
        }
    }
}

/// Spatial inertia about a frame origin, in that frame: mass `m`, first moment `h = m c`
/// (c = centre of mass) and rotational inertia `ibar` about the origin.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Inertia {
    pub m: f64,
    pub h: Vec3,
    pub ibar: Mat3,
}

impl Default for Inertia {
    fn default() -> Self {
        Self::zero()
    }
}

impl Inertia {
    /// Zero (massless) inertia.
    #[inline]
    pub fn zero() -> Self {
        Self {
            m: 0.0,
            h: Vec3::zeros(),
            ibar: Mat3::zeros(),
        }
    }

    /// Inertia of a body of mass `m`, centre of mass `com` and inertia `i_com` about the centre
    /// of mass, all in the frame the result is expressed in.
    pub fn from_com(m: f64, com: &Vec3, i_com: &Mat3) -> Self {
        let c = skew(com);
        Self {
            m,
            h: com * m,
            ibar: i_com - c * c * m,
        }
    }

    /// Sum of two inertias in the same frame.
    #[inline]
    pub fn add(&self, o: &Inertia) -> Inertia {
        Inertia {
            m: self.m + o.m,
            h: self.h + o.h,
            ibar: self.ibar + o.ibar,
        }
    }

    /// `I * v`: the momentum of a body moving with `v` (Featherstone eq. 2.63).
    #[inline]
    pub fn mul_motion(&self, v: &Motion) -> Force {
        Force {
            n: self.ibar * v.w + self.h.cross(&v.v),
            f: v.v * self.m - self.h.cross(&v.w),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tf() -> Transform {
        Transform::new(
            axis_angle(&Vec3::new(0.3, -0.5, 0.8).normalize(), 0.7),
            Vec3::new(0.1, -0.4, 0.25),
        )
    }

    #[test]
    fn inverse_composes_to_identity() {
        let t = tf();
        let i = t.compose(&t.inverse());
        assert!((i.rot - Mat3::identity()).norm() < 1e-14);
        assert!(i.trans.norm() < 1e-14);
    }

    #[test]
    fn power_is_frame_invariant() {
        let t = tf();
        let m = Motion::new(Vec3::new(1.0, 2.0, -0.5), Vec3::new(0.3, -1.0, 2.0));
        let f = Force::new(Vec3::new(-0.2, 0.4, 1.0), Vec3::new(5.0, -3.0, 0.7));
        let p_b = m.dot_force(&f);
        let p_a = t.apply_motion(&m).dot_force(&t.apply_force(&f));
        assert!((p_a - p_b).abs() < 1e-12);
        let back = t.inverse_apply_motion(&t.apply_motion(&m));
        assert!((back.w - m.w).norm() + (back.v - m.v).norm() < 1e-13);
    }

    #[test]
    fn inertia_transform_matches_momentum_transform() {
        // X* (I v) == (X I X^-1)(X v)
        let t = tf();
        let i = Inertia::from_com(
            3.0,
            &Vec3::new(0.05, 0.2, -0.1),
            &Mat3::new(0.2, 0.01, 0.0, 0.01, 0.3, 0.02, 0.0, 0.02, 0.1),
        );
        let v = Motion::new(Vec3::new(0.4, -1.0, 0.3), Vec3::new(1.0, 0.2, -0.7));
        let lhs = t.apply_force(&i.mul_motion(&v));
        let rhs = t.apply_inertia(&i).mul_motion(&t.apply_motion(&v));
        assert!((lhs.n - rhs.n).norm() + (lhs.f - rhs.f).norm() < 1e-12);
    }

    #[test]
    fn inertia_transform_matches_skew_form() {
        // The outer-product form of apply_inertia against the textbook skew-matrix form.
        let t = tf();
        let i = Inertia::from_com(
            3.0,
            &Vec3::new(0.05, 0.2, -0.1),
            &Mat3::new(0.2, 0.01, 0.0, 0.01, 0.3, 0.02, 0.0, 0.02, 0.1),
        );
        let rh = t.rot * i.h;
        let st = skew(&t.trans);
        let srh = skew(&rh);
        let ibar = t.rot * i.ibar * t.rot.transpose() - srh * st - st * srh - st * st * i.m;
        let got = t.apply_inertia(&i);
        assert!((got.ibar - ibar).norm() < 1e-14);
        assert!((got.ibar - got.ibar.transpose()).norm() == 0.0);
        assert!((got.h - (rh + t.trans * i.m)).norm() < 1e-15);
    }

    #[test]
    fn rpy_round_trip() {
        let rpy = [0.3, -0.7, 1.9];
        let back = matrix_to_rpy(&rpy_to_matrix(rpy));
        for k in 0..3 {
            assert!((rpy[k] - back[k]).abs() < 1e-12);
        }
        let xyz = [0.3, -0.7, 1.9];
        let back = matrix_to_body_fixed_xyz(&body_fixed_xyz(xyz));
        for k in 0..3 {
            assert!((xyz[k] - back[k]).abs() < 1e-12);
        }
    }
}
