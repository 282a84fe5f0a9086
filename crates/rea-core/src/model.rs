//! The articulated-body model: segments, joints, coordinates, markers and gravity.
//!
//! A [`Model`] is immutable once [`ModelBuilder::build`] has validated it; per-evaluation
//! buffers live in [`crate::data::Data`]. Internally every joint is flattened into a chain of
//! one-degree-of-freedom *nodes* (a rotation about, or translation along, a fixed unit axis)
//! whose scalar value is a [`Function`] of one coordinate, `s = f(q_c)`. That one kernel covers
//! revolute, prismatic, fixed, ball/universal/free joints and OpenSim's `CustomJoint` whose
//! knee translations follow splines of the knee angle: the chain rule (`ṡ = f' q̇`,
//! `s̈ = f' q̈ + f'' q̇²`) carries the coordinate functions into every algorithm.
//!
//! Joint transform convention (OpenSim `SpatialTransform`): from the joint's parent frame F
//! to its child frame B, first all translation axes (in F), then the rotation axes in the
//! order given, each about the axis of the frame produced by the rotations before it
//! (body-fixed sequence). The child segment's frame is `B * child_from_joint⁻¹`.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::function::Function;
use crate::spatial::{Inertia, Mat3, Transform, Vec3};

/// Index of a segment in [`Model::segments`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct SegmentId(pub usize);
/// Index of a joint in [`Model::joints`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct JointId(pub usize);
/// Index of a generalized coordinate (its position in `q`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct CoordinateId(pub usize);
/// Index of a marker in [`Model::markers`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct MarkerId(pub usize);

/// A rigid body segment. Inertial properties are in the segment's own frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Segment {
    pub name: String,
    /// Mass, kg (0 allowed: massless frame).
    pub mass: f64,
    /// Centre of mass in the segment frame, m.
    pub com: Vec3,
    /// Inertia about the centre of mass, in segment axes, kg m².
    pub inertia: Mat3,
    /// The joint that connects this segment to its parent (filled by the builder).
    pub joint: JointId,
    /// Parent segment; `None` means the ground (world frame).
    pub parent: Option<SegmentId>,
}

/// What a transform axis does.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum AxisKind {
    Rotation,
    Translation,
}

/// One transform axis of a joint: rotation about / translation along a unit `axis` by
/// `function(q[coordinate])` (a constant when `coordinate` is `None`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TransformAxis {
    pub kind: AxisKind,
    /// Unit axis: translations in the joint's parent frame, rotations in the frame left by the
    /// rotations before it.
    pub axis: Vec3,
    pub coordinate: Option<CoordinateId>,
    pub function: Function,
}

/// The type of a joint as it was described (for export and display); the kinematics depend
/// only on the transform axes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum JointKind {
    Revolute,
    Prismatic,
    Fixed,
    /// Any sequence of transform axes (OpenSim CustomJoint, Ball, Universal, Free, ...).
    Custom,
}

/// A joint between a parent segment (or the ground) and a child segment.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Joint {
    pub name: String,
    pub kind: JointKind,
    /// `None` = the ground.
    pub parent: Option<SegmentId>,
    pub child: SegmentId,
    /// Joint parent frame F in the parent segment's frame (or in the world).
    pub parent_from_joint: Transform,
    /// Joint child frame B in the child segment's frame.
    pub child_from_joint: Transform,
    pub axes: Vec<TransformAxis>,
}

/// Rotational (radians) or translational (metres) coordinate.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum CoordinateKind {
    Rotational,
    Translational,
}

/// A generalized coordinate.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Coordinate {
    pub name: String,
    pub kind: CoordinateKind,
    /// Default value (rad or m).
    pub default: f64,
    /// Allowed range `[min, max]` (rad or m).
    pub range: [f64; 2],
    /// Locked at its default value (honoured by IK).
    pub locked: bool,
    /// Clamped to its range (honoured by IK).
    pub clamped: bool,
    /// The joint this coordinate drives (filled by the builder): the first joint, in builder
    /// order, with an axis it drives. A coordinate may also drive axes of later joints (OpenSim
    /// coordinates coupled by a `CoordinateCouplerConstraint`, see `io::osim`).
    pub joint: JointId,
}

/// A coordinate that is a function of another one and therefore not in `q` (OpenSim's
/// dependent coordinate of a `CoordinateCouplerConstraint`, e.g. the Rajagopal model's
/// `knee_angle_r_beta`). Its value, speed and acceleration follow by the chain rule:
/// `v = f(q_i)`, `v̇ = f'(q_i) q̇_i`, `v̈ = f''(q_i) q̇_i² + f'(q_i) q̈_i`
/// ([`Model::coupled_values`]). Written with the coordinates so that other tools find it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CoupledCoordinate {
    pub name: String,
    /// The coordinate it follows.
    pub independent: CoordinateId,
    /// Its value as a function of the independent coordinate.
    pub function: Function,
    /// How files with `inDegrees=yes` hold it: `Rotational` in degrees, otherwise as is.
    /// OpenSim converts only coordinates whose motion type is Rotational, and a dependent
    /// coordinate that drives its axes through splines is "Coupled" there, so OpenSim writes
    /// (and reads) it in radians under `inDegrees=yes`; rea writes what OpenSim reads.
    pub kind: Option<CoordinateKind>,
}

/// A marker fixed to a segment.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Marker {
    pub name: String,
    pub segment: SegmentId,
    /// Location in the segment frame, m.
    pub location: Vec3,
    /// Tracking weight (IK and the REA marker cost, paper eq. 19).
    pub weight: f64,
}

/// Motion of a node (internal one-DOF kernel, see the module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum NodeMotion {
    Fixed,
    Revolute(Vec3),
    Prismatic(Vec3),
}

/// One flattened kinematic node (internal).
#[derive(Clone, Debug)]
pub(crate) struct Node {
    /// Parent node, `None` = ground.
    pub parent: Option<usize>,
    /// Fixed transform parent-node frame <- this node's frame before its own motion.
    pub tree: Transform,
    pub motion: NodeMotion,
    /// Coordinate index driving this node (unused for Fixed).
    pub coordinate: usize,
    pub function: Function,
    /// True if `function` is the identity (fast path).
    pub identity: bool,
    /// Inertia of the segment attached here, in this node's frame (zero for interior nodes).
    pub inertia: Inertia,
    /// True if `inertia` is not zero.
    pub massive: bool,
    /// Centre of mass of the segment attached here, in this node's frame, m (zero if none).
    pub com: Vec3,
    /// Rotational inertia of that segment about its centre of mass, in this node's axes,
    /// kg m² (the centre-of-mass form of RNEA's body forces, see `dynamics::world_pass`).
    pub inertia_com: Mat3,
    /// `Some((i, sign))` if the axis is `sign * e_i` (fast path of the joint kernel).
    pub unit_axis: Option<(usize, f64)>,
    /// True if `tree.rot` is the identity (fast path).
    pub tree_rot_identity: bool,
}

/// An immutable, validated articulated-body model. See the module docs.
#[derive(Clone, Debug)]
///
/// The fields are private: a model is made only by [`ModelBuilder::build`] (directly or
/// through the loaders in `io` and [`crate::builtin`]) and read through the accessors named
/// like the fields ([`Model::segments`], ...). A changed model is a new one: the validated
/// copies [`Model::with_markers`] and [`Model::with_segment_inertia`], or
/// [`Model::to_builder`], edited and built again.
pub struct Model {
    name: String,
    segments: Vec<Segment>,
    joints: Vec<Joint>,
    coordinates: Vec<Coordinate>,
    markers: Vec<Marker>,
    /// Coordinates that follow others and are not in `q` (see [`CoupledCoordinate`]).
    coupled: Vec<CoupledCoordinate>,
    /// Gravity in the world frame, m/s².
    gravity: Vec3,
    pub(crate) nodes: Vec<Node>,
    /// For each segment: the node whose frame carries it, and node_from_segment.
    pub(crate) segment_node: Vec<(usize, Transform)>,
}

impl Model {
    /// The model's name.
    pub fn name(&self) -> &str {
        &self.name
    }
    /// The segments, indexed by [`SegmentId`] (builder order).
    pub fn segments(&self) -> &[Segment] {
        &self.segments
    }
    /// The joints, indexed by [`JointId`] (builder order).
    pub fn joints(&self) -> &[Joint] {
        &self.joints
    }
    /// The generalized coordinates, indexed by [`CoordinateId`] (their order in `q`).
    pub fn coordinates(&self) -> &[Coordinate] {
        &self.coordinates
    }
    /// The markers, indexed by [`MarkerId`].
    pub fn markers(&self) -> &[Marker] {
        &self.markers
    }
    /// Coordinates that follow others and are not in `q` (see [`CoupledCoordinate`]).
    pub fn coupled(&self) -> &[CoupledCoordinate] {
        &self.coupled
    }
    /// Gravity in the world frame, m/s².
    pub fn gravity(&self) -> Vec3 {
        self.gravity
    }
    /// A builder holding this model's description: `to_builder().build()` gives this model
    /// again, bit for bit (its joint axes are unit already, and `build` keeps an axis that is
    /// unit to rounding as it is, see [`normalized_axis`]). Edit it ([`ModelBuilder::gravity`],
    /// [`ModelBuilder::segment_mut`], [`ModelBuilder::coordinate_mut`], ...) to make a
    /// changed model, validated like any other.
    pub fn to_builder(&self) -> ModelBuilder {
        ModelBuilder {
            name: self.name.clone(),
            segments: self
                .segments
                .iter()
                .map(|s| SegmentSpec {
                    name: s.name.clone(),
                    mass: s.mass,
                    com: s.com,
                    inertia: s.inertia,
                })
                .collect(),
            joints: self.joints.clone(),
            coordinates: self
                .coordinates
                .iter()
                .map(|c| CoordinateSpec {
                    name: c.name.clone(),
                    kind: c.kind,
                    default: c.default,
                    range: c.range,
                    locked: c.locked,
                    clamped: c.clamped,
                })
                .collect(),
            markers: self
                .markers
                .iter()
                .map(|m| (m.name.clone(), m.segment, m.location, m.weight))
                .collect(),
            coupled: self.coupled.clone(),
            gravity: Some(self.gravity),
        }
    }
    /// Number of generalized coordinates.
    pub fn nq(&self) -> usize {
        self.coordinates.len()
    }
    pub fn n_segments(&self) -> usize {
        self.segments.len()
    }
    pub fn n_markers(&self) -> usize {
        self.markers.len()
    }
    /// Number of internal one-DOF nodes (diagnostics).
    pub fn n_nodes(&self) -> usize {
        self.nodes.len()
    }
    /// Total mass, kg.
    pub fn total_mass(&self) -> f64 {
        self.segments.iter().map(|s| s.mass).sum()
    }
    /// Default coordinate values.
    pub fn default_q(&self) -> Vec<f64> {
        self.coordinates.iter().map(|c| c.default).collect()
    }
    pub fn coordinate_names(&self) -> Vec<&str> {
        names(&self.coordinates)
    }
    pub fn segment_names(&self) -> Vec<&str> {
        names(&self.segments)
    }
    pub fn marker_names(&self) -> Vec<&str> {
        names(&self.markers)
    }
    /// Looks a segment up by name.
    pub fn segment_id(&self, name: &str) -> Result<SegmentId> {
        position_by_name("segment", &self.segments, name).map(SegmentId)
    }
    /// Looks a coordinate up by name.
    pub fn coordinate_id(&self, name: &str) -> Result<CoordinateId> {
        position_by_name("coordinate", &self.coordinates, name).map(CoordinateId)
    }
    /// Looks a marker up by name.
    pub fn marker_id(&self, name: &str) -> Result<MarkerId> {
        position_by_name("marker", &self.markers, name).map(MarkerId)
    }
    /// Looks a joint up by name.
    pub fn joint_id(&self, name: &str) -> Result<JointId> {
        position_by_name("joint", &self.joints, name).map(JointId)
    }
    /// Checks a `q`-sized slice (length and finiteness); `what` names it in errors.
    pub fn check_q(&self, what: &str, q: &[f64]) -> Result<()> {
        if q.len() != self.nq() {
            return Err(Error::shape(
                what,
                format!("{} values (nq)", self.nq()),
                q.len(),
            ));
        }
        crate::error::check_finite(what, q)
    }
    /// The base segment: the first body with mass reached from the ground through the first
    /// ground joint and any massless frames with a single child (a URDF or OpenSim model may
    /// spell a free joint as a chain of one-axis joints through massless frames, e.g.
    /// `pelvis_tx_frame` -> ... -> `pelvis`). The pelvis of a gait model.
    pub fn base_segment(&self) -> SegmentId {
        let Some(mut seg) = self
            .joints
            .iter()
            .find(|j| j.parent.is_none())
            .map(|j| j.child)
        else {
            return SegmentId(0);
        };
        loop {
            if self.segments[seg.0].mass > 0.0 {
                return seg;
            }
            let mut children =
                (0..self.segments.len()).filter(|&c| self.segments[c].parent == Some(seg));
            match (children.next(), children.next()) {
                (Some(c), None) => seg = SegmentId(c),
                _ => return seg,
            }
        }
    }
    /// Indices of the root coordinates, in coordinate order: those of the joints between
    /// the ground and [`Model::base_segment`] (the "pelvis" coordinates of a gait model,
    /// also when the free joint is a chain through massless frames).
    pub fn root_coordinates(&self) -> Vec<usize> {
        let path: Vec<JointId> = self
            .ancestors(self.base_segment())
            .iter()
            .map(|s| self.segments[s.0].joint)
            .collect();
        (0..self.nq())
            .filter(|&c| path.contains(&self.coordinates[c].joint))
            .collect()
    }
    /// The segments on the path from `seg` to the ground, `seg` first.
    pub fn ancestors(&self, seg: SegmentId) -> Vec<SegmentId> {
        let mut out = vec![seg];
        let mut cur = self.segments[seg.0].parent;
        while let Some(p) = cur {
            out.push(p);
            cur = self.segments[p.0].parent;
        }
        out
    }
    /// Value, speed and acceleration of every coupled coordinate (see
    /// [`CoupledCoordinate`]) at (`q`, `qd`, `qdd`), into `out` (length `coupled.len()`).
    pub fn coupled_values(&self, q: &[f64], qd: &[f64], qdd: &[f64], out: &mut [[f64; 3]]) {
        for (c, o) in self.coupled.iter().zip(out.iter_mut()) {
            let i = c.independent.0;
            let (v, d, dd) = c.function.eval(q[i]);
            *o = [v, d * qd[i], dd * qd[i] * qd[i] + d * qdd[i]];
        }
    }
    /// A copy of this model with other markers (validated like the builder does).
    pub fn with_markers(&self, markers: Vec<Marker>) -> Result<Model> {
        let mut m = self.clone();
        let mut seen = std::collections::HashSet::new();
        for mk in &markers {
            if !seen.insert(mk.name.clone()) {
                return Err(Error::DuplicateName {
                    kind: "marker",
                    name: mk.name.clone(),
                });
            }
            if mk.segment.0 >= m.segments.len() {
                return Err(Error::model(format!(
                    "marker '{}' names segment #{} of {}",
                    mk.name,
                    mk.segment.0,
                    m.segments.len()
                )));
            }
            check_vec(&format!("marker '{}' location", mk.name), &mk.location)?;
            if !(mk.weight.is_finite() && mk.weight >= 0.0) {
                return Err(Error::invalid(
                    format!("marker '{}' weight", mk.name),
                    "a finite number >= 0",
                    mk.weight,
                ));
            }
        }
        m.markers = markers;
        Ok(m)
    }
    /// This model with other coupled coordinates (validated like the builder does: names
    /// unique among the coordinates, independent coordinates that exist). For the OpenSim
    /// reader, which resolves couplers by coordinate name after the model is built.
    pub(crate) fn with_coupled(mut self, coupled: Vec<CoupledCoordinate>) -> Result<Model> {
        check_coupled(self.coordinates.iter().map(|c| c.name.as_str()), &coupled)?;
        self.coupled = coupled;
        Ok(self)
    }
}

/// Refuses coupled coordinates whose names repeat a coordinate's (or each other's) or that
/// follow a coordinate that does not exist.
fn check_coupled<'a>(
    coordinates: impl ExactSizeIterator<Item = &'a str>,
    coupled: &'a [CoupledCoordinate],
) -> Result<()> {
    let nq = coordinates.len();
    unique(
        "coordinate",
        coordinates.chain(coupled.iter().map(|c| c.name.as_str())),
    )?;
    if let Some(c) = coupled.iter().find(|c| c.independent.0 >= nq) {
        return Err(Error::model(format!(
            "coupled coordinate '{}' follows coordinate #{} of {}",
            c.name, c.independent.0, nq
        )));
    }
    Ok(())
}

/// `axis` scaled to unit length, or `axis` itself when its length is 1 to within 4 units in
/// the last place: normalising an axis that is already unit (a model's own, e.g. of
/// [`Model::to_builder`] or a pickled `rea.Model`) must not move its last bits, so that a
/// model built again from its own description is the same model, bit for bit. (A once
/// normalised vector has a computed length within about 2 ulp of 1, so this is idempotent.)
pub fn normalized_axis(axis: &Vec3) -> Vec3 {
    let n = axis.norm();
    if (n - 1.0).abs() <= 4.0 * f64::EPSILON {
        *axis
    } else {
        axis / n
    }
}

/// A part of a model looked up by its name (segment, joint, coordinate, marker).
trait Named {
    fn name(&self) -> &str;
}
/// `Named` for the parts that keep their name in a `name` field.
macro_rules! named_by_field {
    ($($part:ty),*) => {
        $(impl Named for $part {
            fn name(&self) -> &str {
                &self.name
            }
        })*
    };
}
named_by_field!(Segment, Joint, Coordinate, Marker);

/// The names of `items`, in order.
fn names<T: Named>(items: &[T]) -> Vec<&str> {
    items.iter().map(Named::name).collect()
}

/// The index of the first of `items` called `name`, or [`Error::unknown`] listing the
/// known names of that `kind`.
fn position_by_name<T: Named>(kind: &'static str, items: &[T], name: &str) -> Result<usize> {
    items
        .iter()
        .position(|s| s.name() == name)
        .ok_or_else(|| Error::unknown(kind, name, items.iter().map(Named::name)))
}

fn check_vec(what: &str, v: &Vec3) -> Result<()> {
    crate::error::check_finite(what, v.as_slice())
}

/// Description of a segment for the builder.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SegmentSpec {
    pub name: String,
    pub mass: f64,
    pub com: Vec3,
    pub inertia: Mat3,
}

/// Description of a joint for the builder: the fields of a [`Joint`], whose axes
/// [`ModelBuilder::build`] makes unit (one struct, so the two cannot drift apart).
pub type JointSpec = Joint;

/// Description of a coordinate for the builder.
// `duplicates` pairs this field list with `Coordinate`'s, on purpose: a coordinate as
// described (what the builder takes and `Model::to_builder` gives back) and as built (plus
// the `joint` the builder resolves). One struct for both, as `JointSpec = Joint`, would put
// in every description a `joint` the builder ignores and overwrites; `Coordinate` holding a
// `CoordinateSpec` would turn every `coordinate.name` of the crate, the CLI and the bindings
// into `coordinate.spec.name`. `to_builder().build()` giving the same model checks the two
// lists against each other (tests/rust/core_dynamics.rs).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CoordinateSpec {
    pub name: String,
    pub kind: CoordinateKind,
    pub default: f64,
    pub range: [f64; 2],
    pub locked: bool,
    pub clamped: bool,
}

impl CoordinateSpec {
    /// A free coordinate with default 0 and a range of ±π (rotational) or ±10 m.
    pub fn new(name: &str, kind: CoordinateKind) -> Self {
        let r = match kind {
            CoordinateKind::Rotational => std::f64::consts::PI,
            CoordinateKind::Translational => 10.0,
        };
        Self {
            name: name.to_string(),
            kind,
            default: 0.0,
            range: [-r, r],
            locked: false,
            clamped: false,
        }
    }
}

/// Builds and validates a [`Model`]. Serde: a model's description travels as its builder
/// (`rea.Model`'s pickle), validated again by [`ModelBuilder::build`] when it arrives.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct ModelBuilder {
    name: String,
    segments: Vec<SegmentSpec>,
    joints: Vec<JointSpec>,
    coordinates: Vec<CoordinateSpec>,
    markers: Vec<(String, SegmentId, Vec3, f64)>,
    coupled: Vec<CoupledCoordinate>,
    gravity: Option<Vec3>,
}

/// Standard gravity along -Y (OpenSim convention), m/s².
pub const STANDARD_GRAVITY: [f64; 3] = [0.0, -9.80665, 0.0];

impl ModelBuilder {
    pub fn new(name: &str) -> Self {
        Self {
            name: name.to_string(),
            ..Default::default()
        }
    }
    /// Sets gravity (default [`STANDARD_GRAVITY`]).
    pub fn gravity(&mut self, g: Vec3) -> &mut Self {
        self.gravity = Some(g);
        self
    }
    /// Adds a segment; its joint is added with [`Self::add_joint`].
    pub fn add_segment(&mut self, spec: SegmentSpec) -> SegmentId {
        self.segments.push(spec);
        SegmentId(self.segments.len() - 1)
    }
    /// Adds a coordinate; transform axes refer to it by the returned id.
    pub fn add_coordinate(&mut self, spec: CoordinateSpec) -> CoordinateId {
        self.coordinates.push(spec);
        CoordinateId(self.coordinates.len() - 1)
    }
    /// Adds a joint.
    pub fn add_joint(&mut self, spec: JointSpec) -> JointId {
        self.joints.push(spec);
        JointId(self.joints.len() - 1)
    }
    /// Adds a coupled coordinate (its name must differ from every coordinate's).
    pub fn add_coupled_coordinate(&mut self, c: CoupledCoordinate) {
        self.coupled.push(c);
    }
    /// Adds a marker.
    pub fn add_marker(&mut self, name: &str, segment: SegmentId, location: Vec3, weight: f64) {
        self.markers
            .push((name.to_string(), segment, location, weight));
    }
    /// Segment id by name (for importers).
    pub fn segment_by_name(&self, name: &str) -> Option<SegmentId> {
        self.segments
            .iter()
            .position(|s| s.name == name)
            .map(SegmentId)
    }
    /// Coordinate id by name (for importers).
    pub fn coordinate_by_name(&self, name: &str) -> Option<CoordinateId> {
        self.coordinates
            .iter()
            .position(|s| s.name == name)
            .map(CoordinateId)
    }
    /// The description of segment `id`, to edit before [`Self::build`] (e.g. of a builder
    /// from [`Model::to_builder`]); an id out of range is an error.
    pub fn segment_mut(&mut self, id: SegmentId) -> Result<&mut SegmentSpec> {
        let n = self.segments.len();
        self.segments
            .get_mut(id.0)
            .ok_or_else(|| Error::model(format!("segment #{} of {n}", id.0)))
    }
    /// The description of coordinate `id`, to edit before [`Self::build`] (e.g. lock it or
    /// change its default or range); an id out of range is an error.
    pub fn coordinate_mut(&mut self, id: CoordinateId) -> Result<&mut CoordinateSpec> {
        let n = self.coordinates.len();
        self.coordinates
            .get_mut(id.0)
            .ok_or_else(|| Error::model(format!("coordinate #{} of {n}", id.0)))
    }

    /// Validates everything and builds the model.
    ///
    /// Checks: unique names; finite numbers; masses >= 0 (0 is a massless frame, as in
    /// OpenSim); inertias symmetric and positive semidefinite (principal moments >= -1e-9 of
    /// the norm). A triangle-inequality violation is accepted, as OpenSim accepts it
    /// ([`Model::inertia_warnings`] lists it); unit-normalisable axes; every segment has exactly one joint; the joints form
    /// a tree rooted at the ground; every coordinate drives at least one axis (of one or more
    /// joints); coordinate ranges ordered and finite defaults.
    pub fn build(&self) -> Result<Model> {
        self.check_names()?;
        let gravity = self.gravity.unwrap_or(Vec3::from(STANDARD_GRAVITY));
        check_vec("gravity", &gravity)?;
        self.check_segments()?;
        let joint_of = self.joint_of_segments()?;
        let order = self.topological_order(&joint_of)?;
        let coord_joint = self.coordinate_joints()?;
        self.check_coordinates(&coord_joint)?;
        self.check_markers()?;
        let (nodes, segment_node) = self.flatten(&order, &joint_of);
        Ok(Model {
            name: self.name.clone(),
            segments: self.built_segments(&joint_of),
            joints: self.built_joints(),
            coordinates: self.built_coordinates(&coord_joint),
            markers: self.built_markers(),
            coupled: self.coupled.clone(),
            gravity,
            nodes,
            segment_node,
        })
    }

    /// Refuses empty or repeated names of segments, joints, coordinates (coupled ones
    /// included) and markers, and coupled coordinates following no coordinate.
    fn check_names(&self) -> Result<()> {
        unique("segment", self.segments.iter().map(|s| s.name.as_str()))?;
        unique("joint", self.joints.iter().map(|s| s.name.as_str()))?;
        unique(
            "coordinate",
            self.coordinates.iter().map(|s| s.name.as_str()),
        )?;
        unique("marker", self.markers.iter().map(|s| s.0.as_str()))?;
        check_coupled(
            self.coordinates.iter().map(|s| s.name.as_str()),
            &self.coupled,
        )
    }

    /// Refuses a segment mass that is negative or not finite, a centre of mass that is not
    /// finite, or an inertia that is not physical ([`check_inertia`]).
    fn check_segments(&self) -> Result<()> {
        for s in &self.segments {
            if !(s.mass.is_finite() && s.mass >= 0.0) {
                return Err(Error::invalid(
                    format!("segment '{}' mass", s.name),
                    "a finite mass >= 0 kg",
                    s.mass,
                ));
            }
            check_vec(&format!("segment '{}' com", s.name), &s.com)?;
            check_inertia(&s.name, &s.inertia)?;
        }
        Ok(())
    }

    /// For each segment, the joint whose child it is; refuses joints naming segments that do
    /// not exist or connecting a segment to itself, a segment that is the child of two
    /// joints (a closed loop) or of none, and joint frames that are not proper rigid
    /// transforms.
    fn joint_of_segments(&self) -> Result<Vec<Option<usize>>> {
        let ns = self.segments.len();
        let mut joint_of: Vec<Option<usize>> = vec![None; ns];
        for (j, js) in self.joints.iter().enumerate() {
            if js.child.0 >= ns {
                return Err(Error::model(format!(
                    "joint '{}' has child segment #{} but there are {} segments",
                    js.name, js.child.0, ns
                )));
            }
            if let Some(p) = js.parent {
                if p.0 >= ns {
                    return Err(Error::model(format!(
                        "joint '{}' has parent segment #{} but there are {} segments",
                        js.name, p.0, ns
                    )));
                }
                if p == js.child {
                    return Err(Error::model(format!(
                        "joint '{}' connects segment '{}' to itself",
                        js.name, self.segments[p.0].name
                    )));
                }
            }
            if let Some(prev) = joint_of[js.child.0] {
                return Err(Error::model(format!(
                    "segment '{}' is the child of two joints ('{}' and '{}'); closed loops are not supported",
                    self.segments[js.child.0].name, self.joints[prev].name, js.name
                )));
            }
            joint_of[js.child.0] = Some(j);
            for t in [&js.parent_from_joint, &js.child_from_joint] {
                check_transform(&js.name, t)?;
            }
        }
        if let Some(s) = (0..ns).find(|&s| joint_of[s].is_none()) {
            return Err(Error::model(format!(
                "segment '{}' has no joint connecting it to a parent or the ground",
                self.segments[s].name
            )));
        }
        Ok(joint_of)
    }

    /// The segments in topological order from the ground (parents first); refuses segments
    /// not connected to the ground (a kinematic loop).
    fn topological_order(&self, joint_of: &[Option<usize>]) -> Result<Vec<usize>> {
        let ns = self.segments.len();
        let mut order = Vec::with_capacity(ns);
        let mut placed = vec![false; ns];
        while order.len() < ns {
            let before = order.len();
            for s in 0..ns {
                if placed[s] {
                    continue;
                }
                let js = &self.joints[joint_of[s].unwrap_or(0)];
                if js.parent.is_none_or(|p| placed[p.0]) {
                    placed[s] = true;
                    order.push(s);
                }
            }
            if order.len() == before {
                let s = (0..ns).find(|&s| !placed[s]).unwrap_or(0);
                return Err(Error::model(format!(
                    "segment '{}' is part of a kinematic loop (not connected to the ground)",
                    self.segments[s].name
                )));
            }
        }
        Ok(order)
    }

    /// For each coordinate, the first joint (in builder order) with an axis it drives;
    /// refuses zero or non-finite axes and axes naming coordinates that do not exist.
    fn coordinate_joints(&self) -> Result<Vec<Option<usize>>> {
        let nq = self.coordinates.len();
        let mut coord_joint: Vec<Option<usize>> = vec![None; nq];
        for (j, js) in self.joints.iter().enumerate() {
            for (k, ax) in js.axes.iter().enumerate() {
                if ax.axis.norm() < 1e-12 || !ax.axis.iter().all(|v| v.is_finite()) {
                    return Err(Error::model(format!(
                        "joint '{}' axis {} is zero or not finite: {:?}",
                        js.name,
                        k,
                        ax.axis.as_slice()
                    )));
                }
                if let Some(c) = ax.coordinate {
                    if c.0 >= nq {
                        return Err(Error::model(format!(
                            "joint '{}' axis {} names coordinate #{} of {}",
                            js.name, k, c.0, nq
                        )));
                    }
                    // A coordinate may drive axes of several joints (an OpenSim coordinate
                    // coupled into another joint); its joint is the first of them.
                    coord_joint[c.0].get_or_insert(j);
                }
            }
        }
        Ok(coord_joint)
    }

    /// Refuses a coordinate that drives no axis (`coord_joint` from
    /// [`Self::coordinate_joints`]), has an unordered or non-finite range, or a non-finite
    /// default.
    fn check_coordinates(&self, coord_joint: &[Option<usize>]) -> Result<()> {
        for (c, cs) in self.coordinates.iter().enumerate() {
            if coord_joint[c].is_none() {
                return Err(Error::model(format!(
                    "coordinate '{}' drives no joint axis",
                    cs.name
                )));
            }
            if !(cs.range[0].is_finite() && cs.range[1].is_finite() && cs.range[0] <= cs.range[1]) {
                return Err(Error::invalid(
                    format!("coordinate '{}' range", cs.name),
                    "finite [min, max] with min <= max",
                    format!("{:?}", cs.range),
                ));
            }
            if !cs.default.is_finite() {
                return Err(Error::invalid(
                    format!("coordinate '{}' default", cs.name),
                    "a finite number",
                    cs.default,
                ));
            }
        }
        Ok(())
    }

    /// Refuses markers on segments that do not exist, with non-finite locations, or with
    /// weights that are negative or not finite.
    fn check_markers(&self) -> Result<()> {
        let ns = self.segments.len();
        for (name, seg, loc, w) in &self.markers {
            if seg.0 >= ns {
                return Err(Error::model(format!(
                    "marker '{name}' names segment #{} of {ns}",
                    seg.0
                )));
            }
            check_vec(&format!("marker '{name}' location"), loc)?;
            if !(w.is_finite() && *w >= 0.0) {
                return Err(Error::invalid(
                    format!("marker '{name}' weight"),
                    "a finite number >= 0",
                    w,
                ));
            }
        }
        Ok(())
    }

    /// Flattens the validated joints into one-DOF nodes (see the module docs), segments in
    /// topological `order`: per joint its translation axes, then its rotation axes, one
    /// node per moving axis (constant axes folded into the fixed transform; a fixed node
    /// when none moves), each segment's inertia on the last node of its joint. Returns the
    /// nodes and, per segment, its node and node_from_segment.
    fn flatten(
        &self,
        order: &[usize],
        joint_of: &[Option<usize>],
    ) -> (Vec<Node>, Vec<(usize, Transform)>) {
        let ns = self.segments.len();
        let mut nodes: Vec<Node> = Vec::new();
        let mut segment_node: Vec<(usize, Transform)> = vec![(0, Transform::identity()); ns];
        for &s in order {
            let Some(j) = joint_of[s] else { continue };
            let js = &self.joints[j];
            let (mut parent_node, mut pending) = match js.parent {
                None => (None, js.parent_from_joint),
                Some(p) => {
                    let (pn, node_from_seg) = segment_node[p.0];
                    (Some(pn), node_from_seg.compose(&js.parent_from_joint))
                }
            };
            let start = nodes.len();
            let translations = js.axes.iter().filter(|a| a.kind == AxisKind::Translation);
            let rotations = js.axes.iter().filter(|a| a.kind == AxisKind::Rotation);
            for ax in translations.chain(rotations) {
                let axis = normalized_axis(&ax.axis);
                let moving = ax.coordinate.filter(|_| !ax.function.is_constant());
                match moving {
                    Some(c) => {
                        let motion = match ax.kind {
                            AxisKind::Rotation => NodeMotion::Revolute(axis),
                            AxisKind::Translation => NodeMotion::Prismatic(axis),
                        };
                        push_node(
                            &mut nodes,
                            &mut parent_node,
                            &mut pending,
                            motion,
                            c.0,
                            ax.function.clone(),
                        );
                    }
                    None => {
                        // Constant axis: fold into the fixed transform.
                        let v = ax.function.eval(0.0).0;
                        let t = match ax.kind {
                            AxisKind::Rotation => {
                                Transform::from_rotation(crate::spatial::axis_angle(&axis, v))
                            }
                            AxisKind::Translation => Transform::from_translation(axis * v),
                        };
                        pending = pending.compose(&t);
                    }
                }
            }
            if nodes.len() == start {
                // No moving axis: a fixed node carries the segment.
                push_node(
                    &mut nodes,
                    &mut parent_node,
                    &mut pending,
                    NodeMotion::Fixed,
                    0,
                    Function::Identity,
                );
            }
            let last = nodes.len() - 1;
            let node_from_segment = pending.compose(&js.child_from_joint.inverse());
            segment_node[s] = (last, node_from_segment);
            let sg = &self.segments[s];
            let inertia_seg = Inertia::from_com(sg.mass, &sg.com, &sg.inertia);
            nodes[last].inertia = node_from_segment.apply_inertia(&inertia_seg);
            nodes[last].massive = nodes[last].inertia != Inertia::zero();
            nodes[last].com = node_from_segment.apply_point(&sg.com);
            let r = node_from_segment.rot;
            nodes[last].inertia_com = r * sg.inertia * r.transpose();
        }
        (nodes, segment_node)
    }

    /// The model's segments: the specs with their joint and parent (`joint_of` from
    /// [`Self::joint_of_segments`]).
    fn built_segments(&self, joint_of: &[Option<usize>]) -> Vec<Segment> {
        self.segments
            .iter()
            .enumerate()
            .map(|(i, s)| {
                let j = joint_of[i].unwrap_or(0);
                Segment {
                    name: s.name.clone(),
                    mass: s.mass,
                    com: s.com,
                    inertia: s.inertia,
                    joint: JointId(j),
                    parent: self.joints[j].parent,
                }
            })
            .collect()
    }

    /// The model's joints: the specs with unit axes.
    fn built_joints(&self) -> Vec<Joint> {
        self.joints
            .iter()
            .map(|j| Joint {
                axes: j
                    .axes
                    .iter()
                    .map(|a| TransformAxis {
                        axis: normalized_axis(&a.axis),
                        ..a.clone()
                    })
                    .collect(),
                ..j.clone()
            })
            .collect()
    }

    /// The model's coordinates: the specs with the joint each drives (`coord_joint` from
    /// [`Self::coordinate_joints`]).
    fn built_coordinates(&self, coord_joint: &[Option<usize>]) -> Vec<Coordinate> {
        self.coordinates
            .iter()
            .enumerate()
            .map(|(i, c)| Coordinate {
                name: c.name.clone(),
                kind: c.kind,
                default: c.default,
                range: c.range,
                locked: c.locked,
                clamped: c.clamped,
                joint: JointId(coord_joint[i].unwrap_or(0)),
            })
            .collect()
    }

    /// The model's markers.
    fn built_markers(&self) -> Vec<Marker> {
        self.markers
            .iter()
            .map(|(name, seg, loc, w)| Marker {
                name: name.clone(),
                segment: *seg,
                location: *loc,
                weight: *w,
            })
            .collect()
    }
}

fn push_node(
    nodes: &mut Vec<Node>,
    parent: &mut Option<usize>,
    pending: &mut Transform,
    motion: NodeMotion,
    coordinate: usize,
    function: Function,
) {
    let identity = matches!(function, Function::Identity);
    let axis = match motion {
        NodeMotion::Fixed => None,
        NodeMotion::Revolute(a) | NodeMotion::Prismatic(a) => Some(a),
    };
    let unit_axis = axis.and_then(|a| {
        (0..3)
            .find(|&i| (a[i].abs() - 1.0).abs() < 1e-15 && (0..3).all(|j| j == i || a[j] == 0.0))
            .map(|i| (i, a[i].signum()))
    });
    nodes.push(Node {
        parent: *parent,
        tree: *pending,
        motion,
        coordinate,
        function,
        identity,
        inertia: Inertia::zero(),
        massive: false,
        com: Vec3::zeros(),
        inertia_com: Mat3::zeros(),
        unit_axis,
        tree_rot_identity: pending.rot == Mat3::identity(),
    });
    *parent = Some(nodes.len() - 1);
    *pending = Transform::identity();
}

fn unique<'a>(kind: &'static str, names: impl Iterator<Item = &'a str>) -> Result<()> {
    let mut seen = std::collections::HashSet::new();
    for n in names {
        if n.is_empty() {
            return Err(Error::invalid(
                format!("{kind} name"),
                "a non-empty name",
                "''",
            ));
        }
        if !seen.insert(n) {
            return Err(Error::DuplicateName {
                kind,
                name: n.to_string(),
            });
        }
    }
    Ok(())
}

fn check_transform(joint: &str, t: &Transform) -> Result<()> {
    crate::error::check_finite(&format!("joint '{joint}' frame rotation"), t.rot.as_slice())?;
    crate::error::check_finite(
        &format!("joint '{joint}' frame translation"),
        t.trans.as_slice(),
    )?;
    let orth = (t.rot.transpose() * t.rot - Mat3::identity()).norm();
    if orth > 1e-6 || t.rot.determinant() < 0.0 {
        return Err(Error::model(format!(
            "joint '{joint}' has a frame whose rotation is not a proper rotation (|RᵀR - I| = {orth:.2e})"
        )));
    }
    Ok(())
}

/// Refuses an inertia that is not finite, not symmetric or not positive semidefinite (a
/// principal moment below `-1e-9` of its norm); see [`inertia_warning`] for the triangle
/// inequality, which is only warned about.
fn check_inertia(name: &str, i: &Mat3) -> Result<()> {
    crate::error::check_finite(&format!("segment '{name}' inertia"), i.as_slice())?;
    let scale = i.norm().max(1e-12);
    if (i - i.transpose()).norm() > 1e-9 * scale {
        return Err(Error::model(format!(
            "segment '{name}' inertia is not symmetric"
        )));
    }
    let [a, b, c] = principal_moments(i);
    if a < -1e-9 * scale {
        return Err(Error::model(format!(
            "segment '{name}' inertia is not physical: principal moments {a:.4e}, {b:.4e}, {c:.4e} must be >= 0 (positive semidefinite)"
        )));
    }
    Ok(())
}

/// Principal moments (eigenvalues) of a symmetric inertia, ascending.
fn principal_moments(i: &Mat3) -> [f64; 3] {
    let eig = nalgebra::SymmetricEigen::new(*i).eigenvalues;
    let mut m = [eig[0], eig[1], eig[2]];
    m.sort_by(f64::total_cmp);
    m
}

/// A warning when a segment's principal moments violate the triangle inequality (the largest
/// exceeds the sum of the other two by more than 1e-9 of the inertia's norm): no rigid mass
/// distribution has such an inertia, but OpenSim (Simbody) accepts it, and published models
/// have it (the toes of Rajagopal et al. 2016: 8.08e-5, 1.62e-4, 8.08e-4 kg m²), so the model
/// is built and importers list this among their warnings. The dynamics are unaffected: every
/// algorithm needs only a symmetric positive semidefinite inertia.
pub fn inertia_warning(segment: &Segment) -> Option<String> {
    let i = &segment.inertia;
    let scale = i.norm().max(1e-12);
    let [a, b, c] = principal_moments(i);
    (a + b < c - 1e-9 * scale).then(|| {
        format!(
            "segment '{}' inertia violates the triangle inequality (principal moments {a:.4e}, {b:.4e}, {c:.4e} kg m²: {c:.4e} > {a:.4e} + {b:.4e}); no rigid body has it, but OpenSim accepts it and so does rea",
            segment.name
        )
    })
}

impl Model {
    /// [`inertia_warning`] of every segment, in segment order.
    pub fn inertia_warnings(&self) -> Vec<String> {
        self.segments.iter().filter_map(inertia_warning).collect()
    }
}

impl Model {
    /// A copy of this model whose segment `seg` has other inertial parameters (mass kg,
    /// centre of mass m and inertia about it kg m², segment frame), validated like the
    /// builder does; the kinematics are unchanged (model adjustment, [`crate::adjust`]).
    pub fn with_segment_inertia(
        &self,
        seg: SegmentId,
        mass: f64,
        com: Vec3,
        inertia: Mat3,
    ) -> Result<Model> {
        let Some(sg) = self.segments.get(seg.0) else {
            return Err(Error::model(format!(
                "segment #{} of {}",
                seg.0,
                self.segments.len()
            )));
        };
        if !(mass.is_finite() && mass >= 0.0) {
            return Err(Error::invalid(
                format!("segment '{}' mass", sg.name),
                "a finite mass >= 0 kg",
                mass,
            ));
        }
        check_vec(&format!("segment '{}' com", sg.name), &com)?;
        check_inertia(&sg.name, &inertia)?;
        let mut m = self.clone();
        let (node, node_from_segment) = m.segment_node[seg.0];
        let s = &mut m.segments[seg.0];
        s.mass = mass;
        s.com = com;
        s.inertia = inertia;
        let n = &mut m.nodes[node];
        n.inertia = node_from_segment.apply_inertia(&Inertia::from_com(mass, &com, &inertia));
        n.massive = n.inertia != Inertia::zero();
        n.com = node_from_segment.apply_point(&com);
        let r = node_from_segment.rot;
        n.inertia_com = r * inertia * r.transpose();
        Ok(m)
    }
}
