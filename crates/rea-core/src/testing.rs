//! Random articulated trees for property tests and oracle comparisons (Pinocchio, finite
//! differences). Public so that the Python tests can build the same models.

use crate::error::Result;
use crate::function::Function;
use crate::model::{
    AxisKind, CoordinateId, CoordinateKind, CoordinateSpec, JointKind, JointSpec, Model,
    ModelBuilder, SegmentId, SegmentSpec, TransformAxis,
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

/// The builder of a random tree with its random stream and its count of coordinates.
struct RandomTree {
    r: Rng,
    b: ModelBuilder,
    /// Coordinates added so far (the next is `q{nc}`).
    nc: usize,
}

impl RandomTree {
    /// Adds coordinate `q{nc}` of `kind` with a random default.
    fn new_coord(&mut self, kind: CoordinateKind) -> CoordinateId {
        let mut spec = CoordinateSpec::new(&format!("q{}", self.nc), kind);
        spec.default = self.r.range(-0.3, 0.3);
        self.nc += 1;
        self.b.add_coordinate(spec)
    }

    /// An axis of `kind` along `axis` driven by `coordinate` through `function`.
    fn axis(
        kind: AxisKind,
        axis: Vec3,
        coordinate: CoordinateId,
        function: Function,
    ) -> TransformAxis {
        TransformAxis {
            kind,
            axis,
            coordinate: Some(coordinate),
            function,
        }
    }

    /// The six axes of a free joint: translations then rotations along x, y, z, each with
    /// a coordinate of its own.
    fn free_axes(&mut self) -> Vec<TransformAxis> {
        let kinds = [AxisKind::Translation, AxisKind::Rotation];
        let mut axes = Vec::new();
        for ak in kinds {
            for axis in [Vec3::x(), Vec3::y(), Vec3::z()] {
                let c = self.new_coord(coordinate_kind(ak));
                axes.push(Self::axis(ak, axis, c, Function::Identity));
            }
        }
        axes
    }

    /// A random joint: revolute, prismatic, fixed or multi-axis (with coordinate functions
    /// when `functions`), with its axes.
    fn random_joint(&mut self, functions: bool) -> Result<(JointKind, Vec<TransformAxis>)> {
        let pick = self.r.below(if functions { 5 } else { 4 });
        Ok(match pick {
            0 | 1 => {
                let (kind, ak) = if pick == 0 {
                    (JointKind::Revolute, AxisKind::Rotation)
                } else {
                    (JointKind::Prismatic, AxisKind::Translation)
                };
                let c = self.new_coord(coordinate_kind(ak));
                let axis = random_unit(&mut self.r);
                (kind, vec![Self::axis(ak, axis, c, Function::Identity)])
            }
            2 => (JointKind::Fixed, Vec::new()),
            _ => (JointKind::Custom, self.custom_axes(functions && pick == 4)?),
        })
    }

    /// 2-6 random axes, at most three of each kind (more would be linearly dependent). With
    /// `functions` the axes follow coordinate functions and several share one coordinate.
    fn custom_axes(&mut self, functions: bool) -> Result<Vec<TransformAxis>> {
        let n_axes = 2 + self.r.below(4);
        let mut shared = None;
        let (mut n_rot, mut n_trans) = (0, 0);
        let mut axes = Vec::new();
        for _ in 0..n_axes {
            let want_rot = self.r.uniform() < 0.6;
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
            let (c, function) = if functions {
                let c = match shared {
                    Some(c) if self.r.uniform() < 0.6 => c,
                    _ => {
                        let c = self.new_coord(CoordinateKind::Rotational);
                        shared = Some(c);
                        c
                    }
                };
                (c, random_function(&mut self.r)?)
            } else {
                (self.new_coord(coordinate_kind(ak)), Function::Identity)
            };
            let axis = random_unit(&mut self.r);
            axes.push(Self::axis(ak, axis, c, function));
        }
        Ok(axes)
    }
}

/// The kind of coordinate an axis of kind `ak` moves along.
fn coordinate_kind(ak: AxisKind) -> CoordinateKind {
    if ak == AxisKind::Translation {
        CoordinateKind::Translational
    } else {
        CoordinateKind::Rotational
    }
}

/// A random coordinate function: linear, cubic polynomial or natural cubic spline.
fn random_function(r: &mut Rng) -> Result<Function> {
    Ok(match r.below(3) {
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
            let xs: Vec<f64> = (0..6).map(|k| -2.0 + 0.8 * k as f64).collect();
            let ys: Vec<f64> = xs.iter().map(|_| r.range(-0.3, 0.3)).collect();
            Function::natural_cubic_spline(xs, ys)?
        }
    })
}

/// A random tree of `n_segments` segments. Joints are revolute, prismatic, fixed or
/// multi-axis (2–6 axes, translations and rotations); with `functions` some axes follow
/// splines, polynomials or linear functions of their coordinate, and some coordinates drive
/// several axes (like OpenSim's knee). The first joint is a 6-axis free joint (the
/// "pelvis") when `floating`. Markers: two per segment.
pub fn random_tree(seed: u64, n_segments: usize, functions: bool, floating: bool) -> Result<Model> {
    let mut t = RandomTree {
        r: Rng::new(seed),
        b: ModelBuilder::new(&format!("random{seed}")),
        nc: 0,
    };
    t.b.gravity(Vec3::new(0.3, -9.81, 0.1));
    for s in 0..n_segments.max(1) {
        let r = &mut t.r;
        let mass = r.range(0.5, 10.0);
        let spec = SegmentSpec {
            name: format!("seg{s}"),
            mass,
            com: Vec3::new(r.range(-0.2, 0.2), r.range(-0.3, 0.1), r.range(-0.2, 0.2)),
            inertia: random_inertia(r, mass),
        };
        let seg = t.b.add_segment(spec);
        let parent = if s == 0 {
            None
        } else {
            Some(SegmentId(t.r.below(s)))
        };
        let (kind, axes) = if s == 0 && floating {
            (JointKind::Custom, t.free_axes())
        } else {
            t.random_joint(functions)?
        };
        let r = &mut t.r;
        let (parent_from_joint, child_from_joint) =
            (random_transform(r, 0.4), random_transform(r, 0.2));
        t.b.add_joint(JointSpec {
            name: format!("joint{s}"),
            kind,
            parent,
            child: seg,
            parent_from_joint,
            child_from_joint,
            axes,
        });
        for m in 0..2 {
            let r = &mut t.r;
            let location = Vec3::new(r.range(-0.2, 0.2), r.range(-0.2, 0.2), r.range(-0.2, 0.2));
            t.b.add_marker(&format!("m{s}_{m}"), seg, location, 1.0 + m as f64);
        }
    }
    t.b.build()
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
