//! Random articulated trees for property tests and oracle comparisons (Pinocchio, finite
//! differences). Public so that the Python tests can build the same models.

use crate::error::Result;
use crate::function::Function;
use crate::model::{
    AxisKind, CoordinateKind, CoordinateSpec, JointKind, JointSpec, Model, ModelBuilder, SegmentId,
    SegmentSpec, TransformAxis,
};
use crate::rng::Rng;
use crate::spatial::{Mat3, Transform, Vec3, axis_angle};

fn random_unit(r: &mut Rng) -> Vec3 {
    loop {
        let v = Vec3::new(r.normal(), r.normal(), r.normal());
        if v.norm() > 1e-3 {
            return v.normalize();
        }
    }
}

fn random_transform(r: &mut Rng, scale: f64) -> Transform {
    Transform::new(
        axis_angle(&random_unit(r), r.range(-3.0, 3.0)),
        Vec3::new(
            r.range(-scale, scale),
            r.range(-scale, scale),
            r.range(-scale, scale),
        ),
    )
}

/// A random inertia about the centre of mass (principal moments satisfying the triangle
/// inequality, random orientation).
fn random_inertia(r: &mut Rng, mass: f64) -> Mat3 {
    let a = r.range(0.2, 1.0);
    let b = r.range(0.2, 1.0);
    let c = r.range((a - b).abs() + 0.05, a + b);
    let d = Mat3::from_diagonal(&Vec3::new(a, b, c)) * (0.05 * mass);
    let rot = axis_angle(&random_unit(r), r.range(-3.0, 3.0));
    let i = rot * d * rot.transpose();
    (i + i.transpose()) * 0.5
}

/// A random tree of `n_segments` segments. Joints are revolute, prismatic, fixed or
/// multi-axis (2–6 axes, translations and rotations); with `functions` some axes follow
/// splines, polynomials or linear functions of their coordinate, and some coordinates drive
/// several axes (like OpenSim's knee). The first joint is a 6-axis free joint (the
/// "pelvis") when `floating`. Markers: two per segment.
pub fn random_tree(seed: u64, n_segments: usize, functions: bool, floating: bool) -> Result<Model> {
    let mut r = Rng::new(seed);
    let mut b = ModelBuilder::new(&format!("random{seed}"));
    b.gravity(Vec3::new(0.3, -9.81, 0.1));
    let mut nc = 0usize;
    for s in 0..n_segments.max(1) {
        let mass = r.range(0.5, 10.0);
        let seg = b.add_segment(SegmentSpec {
            name: format!("seg{s}"),
            mass,
            com: Vec3::new(r.range(-0.2, 0.2), r.range(-0.3, 0.1), r.range(-0.2, 0.2)),
            inertia: random_inertia(&mut r, mass),
        });
        let parent = if s == 0 {
            None
        } else {
            Some(SegmentId(r.below(s)))
        };
        let mut axes = Vec::new();
        let mut new_coord = |b: &mut ModelBuilder, kind: CoordinateKind, r: &mut Rng| {
            let mut spec = CoordinateSpec::new(&format!("q{nc}"), kind);
            spec.default = r.range(-0.3, 0.3);
            nc += 1;
            b.add_coordinate(spec)
        };
        let kind;
        if s == 0 && floating {
            kind = JointKind::Custom;
            for (k, ak) in [
                AxisKind::Translation,
                AxisKind::Translation,
                AxisKind::Translation,
                AxisKind::Rotation,
                AxisKind::Rotation,
                AxisKind::Rotation,
            ]
            .iter()
            .enumerate()
            {
                let ck = if *ak == AxisKind::Translation {
                    CoordinateKind::Translational
                } else {
                    CoordinateKind::Rotational
                };
                let c = new_coord(&mut b, ck, &mut r);
                let axis = [Vec3::x(), Vec3::y(), Vec3::z()][k % 3];
                axes.push(TransformAxis {
                    kind: *ak,
                    axis,
                    coordinate: Some(c),
                    function: Function::Identity,
                });
            }
        } else {
            let pick = r.below(if functions { 5 } else { 4 });
            match pick {
                0 => {
                    kind = JointKind::Revolute;
                    let c = new_coord(&mut b, CoordinateKind::Rotational, &mut r);
                    axes.push(TransformAxis {
                        kind: AxisKind::Rotation,
                        axis: random_unit(&mut r),
                        coordinate: Some(c),
                        function: Function::Identity,
                    });
                }
                1 => {
                    kind = JointKind::Prismatic;
                    let c = new_coord(&mut b, CoordinateKind::Translational, &mut r);
                    axes.push(TransformAxis {
                        kind: AxisKind::Translation,
                        axis: random_unit(&mut r),
                        coordinate: Some(c),
                        function: Function::Identity,
                    });
                }
                2 => kind = JointKind::Fixed,
                _ => {
                    kind = JointKind::Custom;
                    let n_axes = 2 + r.below(4);
                    let mut shared = None;
                    let (mut n_rot, mut n_trans) = (0, 0);
                    for _ in 0..n_axes {
                        // At most three of each kind (more would be linearly dependent).
                        let want_rot = r.uniform() < 0.6;
                        let ak = if (want_rot && n_rot < 3) || n_trans >= 3 {
                            AxisKind::Rotation
                        } else {
                            AxisKind::Translation
                        };
                        if ak == AxisKind::Rotation {
                            n_rot += 1
                        } else {
                            n_trans += 1
                        }
                        let ck = if ak == AxisKind::Translation {
                            CoordinateKind::Translational
                        } else {
                            CoordinateKind::Rotational
                        };
                        let (c, function) = if functions && pick == 4 {
                            // Coordinate functions; several axes share one coordinate.
                            let c = match shared {
                                Some(c) if r.uniform() < 0.6 => c,
                                _ => {
                                    let c = new_coord(&mut b, CoordinateKind::Rotational, &mut r);
                                    shared = Some(c);
                                    c
                                }
                            };
                            let f = match r.below(3) {
                                0 => Function::Linear {
                                    slope: r.range(-1.5, 1.5),
                                    intercept: r.range(-0.1, 0.1),
                                },
                                1 => Function::Polynomial {
                                    coefficients: vec![
                                        r.range(-0.1, 0.1),
                                        r.range(-1.0, 1.0),
                                        r.range(-0.5, 0.5),
                                        r.range(-0.3, 0.3),
                                    ],
                                },
                                _ => {
                                    let xs: Vec<f64> =
                                        (0..6).map(|k| -2.0 + 0.8 * k as f64).collect();
                                    let ys: Vec<f64> =
                                        xs.iter().map(|_| r.range(-0.3, 0.3)).collect();
                                    Function::natural_cubic_spline(xs, ys)?
                                }
                            };
                            (c, f)
                        } else {
                            (new_coord(&mut b, ck, &mut r), Function::Identity)
                        };
                        axes.push(TransformAxis {
                            kind: ak,
                            axis: random_unit(&mut r),
                            coordinate: Some(c),
                            function,
                        });
                    }
                }
            }
        }
        b.add_joint(JointSpec {
            name: format!("joint{s}"),
            kind,
            parent,
            child: seg,
            parent_from_joint: random_transform(&mut r, 0.4),
            child_from_joint: random_transform(&mut r, 0.2),
            axes,
        });
        for m in 0..2 {
            b.add_marker(
                &format!("m{s}_{m}"),
                seg,
                Vec3::new(r.range(-0.2, 0.2), r.range(-0.2, 0.2), r.range(-0.2, 0.2)),
                1.0 + m as f64,
            );
        }
    }
    b.build()
}

/// A random state (q, q̇, q̈) for a model, from a seed.
pub fn random_state(model: &Model, seed: u64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let mut r = Rng::new(seed ^ 0x5EED);
    let nq = model.nq();
    let q = (0..nq).map(|_| r.range(-1.2, 1.2)).collect();
    let qd = (0..nq).map(|_| r.range(-2.0, 2.0)).collect();
    let qdd = (0..nq).map(|_| r.range(-5.0, 5.0)).collect();
    (q, qd, qdd)
}

/// Half side of [`ContactFrame`]'s square support polygons, m.
pub const CONTACT_HALF_SIDE: f64 = 0.08;

/// One frame of the REA step on the built-in model (1.75 m, 72 kg) for tests and benchmarks:
/// two contacts on a horizontal floor at `points`, desired reactions `react` (F then M per
/// contact), desired accelerations 0.3 times those of [`random_state`] (`seed`), reaction
/// variances `reaction_sd²`, acceleration variances 1 (100 for the root translations).
pub struct ContactFrame {
    pub model: Model,
    pub q: Vec<f64>,
    pub qd: Vec<f64>,
    pub points: [Vec3; 2],
    /// Whole-body matrix (6 x (12 + nq)) and `f − A x*`.
    pub a: faer::Mat<f64>,
    pub b: [f64; 6],
    pub x_star: Vec<f64>,
    pub var: Vec<f64>,
}

impl ContactFrame {
    /// The frame; panics only if the built-in model cannot be built (a bug, not input).
    pub fn new(react: [[f64; 6]; 2], reaction_sd: f64, seed: u64) -> Self {
        use crate::whole_body::{n_unknowns, whole_body_equations};
        let model = crate::builtin::full_body(1.75, 72.0).expect("built-in model");
        let mut data = crate::data::Data::new(&model);
        let (q, qd, qdd) = random_state(&model, seed);
        let points = [Vec3::new(0.1, 0.0, 0.1), Vec3::new(-0.3, 0.0, -0.1)];
        let n = n_unknowns(&model, 2);
        let nq = model.nq();
        let mut a = faer::Mat::<f64>::zeros(6, n);
        let mut f = [0.0; 6];
        whole_body_equations(&model, &mut data, &q, &qd, &points, a.as_mut(), &mut f)
            .expect("sizes match");
        let mut x_star = vec![0.0; n];
        for (c, r) in react.iter().enumerate() {
            x_star[6 * c..6 * c + 6].copy_from_slice(r);
        }
        for i in 0..nq {
            x_star[12 + i] = 0.3 * qdd[i];
        }
        let mut b = f;
        for (r, br) in b.iter_mut().enumerate() {
            for j in 0..n {
                *br -= a[(r, j)] * x_star[j];
            }
        }
        let roots = model.root_coordinates();
        let var = (0..n)
            .map(|j| {
                if j < 12 {
                    reaction_sd * reaction_sd
                } else if roots.contains(&(j - 12)) && j - 12 >= 3 {
                    100.0
                } else {
                    1.0
                }
            })
            .collect();
        Self {
            model,
            q,
            qd,
            points,
            a,
            b,
            x_star,
            var,
        }
    }

    /// The square support polygon (half side [`CONTACT_HALF_SIDE`]) around contact point `p`.
    pub fn square(p: &Vec3) -> [Vec3; 4] {
        let h = CONTACT_HALF_SIDE;
        [
            p + Vec3::new(-h, 0.0, -h),
            p + Vec3::new(h, 0.0, -h),
            p + Vec3::new(h, 0.0, h),
            p + Vec3::new(-h, 0.0, h),
        ]
    }

    /// The conic step's problem data for this frame.
    pub fn problem(&self) -> crate::rea::conic::ConicProblem<'_> {
        crate::rea::conic::ConicProblem {
            a: self.a.as_ref(),
            b: &self.b,
            x_star: &self.x_star,
            reaction_variances: &self.var[..12],
            qdd_variances: &self.var[12..],
            qdd_covariance: None,
            prescribed: None,
        }
    }

    /// One conic step of this frame with `step` (sized for two contacts with four-vertex
    /// polygons): both contacts active, upward normals, square polygons.
    pub fn solve_conic(
        &self,
        step: &mut crate::rea::conic::ConicStep,
        delta: &mut [f64],
    ) -> crate::rea::conic::ConicInfo {
        step.begin();
        for (c, p) in self.points.iter().enumerate() {
            step.add_contact(c, p, &Vec3::y(), Self::square(p).into_iter());
        }
        step.solve(&self.problem(), delta)
    }
}
