//! The `.osim` reader (see the module docs of [`super`] for what is read and how).

use std::collections::{HashMap, HashSet};
use std::path::Path;

use roxmltree::Node;

use super::super::marker_set;
use super::super::xml::{
    child, child_bool, child_name, child_number, child_numbers, child_path, child_text,
    element_path, objects, parse_document, required_name,
};
use super::frames::{Base, Frame, Frames, component_path};
use super::functions::{function_element, parse_function};
use super::{Coupler, OsimModel, vec3_or};
use crate::error::{Error, Result};
use crate::function::Function;
use crate::model::{
    AxisKind, CoordinateKind, CoordinateSpec, JointKind, JointSpec, ModelBuilder, STANDARD_GRAVITY,
    SegmentSpec, TransformAxis,
};
use crate::spatial::{Mat3, Transform, Vec3, body_fixed_xyz};

/// OpenSim's default coordinate range when a `<Coordinate>` has no `<range>` (OpenSim 4.6).
const DEFAULT_RANGE: [f64; 2] = [-10.0, 10.0];

/// A coordinate as declared in a joint.
struct CoordDesc {
    name: String,
    default: f64,
    range: [f64; 2],
    locked: bool,
    clamped: bool,
    /// Element path (for errors).
    at: String,
}

/// A transform axis before coordinates are numbered.
struct AxisDesc {
    kind: AxisKind,
    axis: Vec3,
    coordinate: Option<String>,
    function: Function,
}

/// A joint as declared, frames resolved.
struct JointDesc {
    name: String,
    kind: JointKind,
    parent: Frame,
    /// The child body and child-body-from-joint-frame.
    child: String,
    child_from_joint: Transform,
    coordinates: Vec<CoordDesc>,
    axes: Vec<AxisDesc>,
    /// Element type (`CustomJoint`, `PinJoint`, ...).
    tag: String,
    at: String,
}

/// A `CoordinateCouplerConstraint`.
struct CouplerDesc {
    name: String,
    at: String,
    dependent: String,
    independent: String,
    /// The dependent coordinate as a function of the independent one (incl. `scale_factor`).
    function: Function,
}

/// Components read past, counted by category and type, in the order first met.
#[derive(Default)]
struct Skipped(Vec<(&'static str, String, usize)>);

impl Skipped {
    fn add(&mut self, category: &'static str, what: &str) {
        match self
            .0
            .iter_mut()
            .find(|(c, w, _)| *c == category && w == what)
        {
            Some(e) => e.2 += 1,
            None => self.0.push((category, what.to_string(), 1)),
        }
    }
    /// Every element child of `<objects>` of the set `set` under `node`.
    fn add_set(&mut self, node: &Node, set: &str, category: &'static str) {
        if let Some(s) = child(node, set) {
            if let Some(o) = child(&s, "objects") {
                for c in o.children().filter(Node::is_element) {
                    self.add(category, c.tag_name().name());
                }
            }
        }
    }
    fn summary(&self) -> Option<String> {
        if self.0.is_empty() {
            return None;
        }
        let mut cats: Vec<(&str, Vec<String>)> = Vec::new();
        for (c, w, n) in &self.0 {
            let item = format!("{n} {w}");
            match cats.iter_mut().find(|(k, _)| k == c) {
                Some((_, v)) => v.push(item),
                None => cats.push((c, vec![item])),
            }
        }
        let total: usize = self.0.iter().map(|e| e.2).sum();
        let parts: Vec<String> = cats
            .iter()
            .map(|(c, v)| format!("{c}: {}", v.join(", ")))
            .collect();
        Some(format!(
            "read past {total} model components that rea does not use: {}",
            parts.join("; ")
        ))
    }
}

/// Reads an `.osim` document (OpenSim 4 layout, or OpenSim 3 with joints inside bodies).
pub(super) fn read(text: &str, path: &Path) -> Result<OsimModel> {
    let doc = parse_document(text, path)?;
    let root = doc.root_element();
    let model = if root.tag_name().name() == "Model" {
        root
    } else {
        child(&root, "Model").ok_or_else(|| {
            Error::xml(
                path,
                element_path(&root),
                "no <Model> element: not an OpenSim model",
            )
        })?
    };
    let model_name = model
        .attribute("name")
        .filter(|n| !n.trim().is_empty())
        .unwrap_or("model")
        .to_string();
    let mut skipped = Skipped::default();
    let gravity = vec3_or(&model, "gravity", path, STANDARD_GRAVITY)?;

    // Bodies. OpenSim 3 keeps the ground in the BodySet (named "ground") and each joint
    // inside its child body.
    let body_nodes: Vec<Node> = child(&model, "BodySet")
        .map(|s| objects(&s, "Body"))
        .unwrap_or_default();
    let v3 = body_nodes
        .iter()
        .any(|b| child(b, "Joint").is_some_and(|j| j.children().any(|c| c.is_element())));
    let ground_name = match child(&model, "Ground") {
        Some(g) if !v3 => g.attribute("name").unwrap_or("ground").to_string(),
        _ => "ground".to_string(),
    };
    let mut segments: Vec<SegmentSpec> = Vec::new();
    let mut body_at: HashMap<String, String> = HashMap::new();
    for b in &body_nodes {
        let name = required_name(b, path)?;
        if v3 && name == ground_name {
            continue;
        }
        if body_at.insert(name.clone(), element_path(b)).is_some() {
            return Err(Error::xml(
                path,
                element_path(b),
                format!("duplicate body name '{name}'"),
            ));
        }
        if name == ground_name {
            return Err(Error::xml(
                path,
                element_path(b),
                format!("a body may not be called '{ground_name}' like the ground"),
            ));
        }
        segments.push(read_body(b, &name, path)?);
    }
    for g in model.descendants().filter(|n| {
        n.is_element() && matches!(n.tag_name().name(), "attached_geometry" | "GeometrySet")
    }) {
        let items = match child(&g, "objects") {
            Some(o) => o,
            None => g,
        };
        for c in items.children().filter(Node::is_element) {
            skipped.add("geometry", c.tag_name().name());
        }
    }
    for w in model
        .descendants()
        .filter(|n| n.is_element() && n.tag_name().name() == "WrapObjectSet")
    {
        if let Some(o) = child(&w, "objects") {
            for c in o.children().filter(Node::is_element) {
                skipped.add("wrap objects", c.tag_name().name());
            }
        }
    }
    for b in &body_nodes {
        if let Some(c) = child(b, "components") {
            for e in c.children().filter(Node::is_element) {
                if e.tag_name().name() != "PhysicalOffsetFrame" {
                    skipped.add("body components", e.tag_name().name());
                }
            }
        }
    }

    // Joints.
    let bodies: HashSet<String> = body_at.keys().cloned().collect();
    let frames = Frames::new(&model, &ground_name, bodies.clone());
    let mut joints: Vec<JointDesc> = Vec::new();
    if v3 {
        for b in &body_nodes {
            let Some(j) = child(b, "Joint").and_then(|j| j.children().find(Node::is_element))
            else {
                continue;
            };
            let child_name = required_name(b, path)?;
            joints.push(read_joint_v3(&j, &child_name, &ground_name, &bodies, path)?);
        }
    } else if let Some(js) = child(&model, "JointSet") {
        if let Some(o) = child(&js, "objects") {
            for j in o.children().filter(Node::is_element) {
                joints.push(read_joint(&j, &frames, path)?);
            }
        }
    }
    // Tree checks with element paths (the builder would say the same without them).
    let mut joint_of: HashMap<&str, &str> = HashMap::new();
    for j in &joints {
        if let Some(prev) = joint_of.insert(&j.child, &j.name) {
            return Err(Error::Unsupported {
                what: format!(
                    "{}: {}: body '{}' is already the child of joint '{prev}': closed kinematic loops are not supported",
                    path.display(),
                    j.at,
                    j.child
                ),
            });
        }
    }
    for s in &segments {
        if !joint_of.contains_key(s.name.as_str()) {
            return Err(Error::xml(
                path,
                body_at[&s.name].clone(),
                format!(
                    "body '{}' has no joint connecting it to its parent or the ground",
                    s.name
                ),
            ));
        }
    }
    let mut declared: HashMap<String, (usize, String)> = HashMap::new();
    for (k, j) in joints.iter().enumerate() {
        for c in &j.coordinates {
            if declared.insert(c.name.clone(), (k, c.at.clone())).is_some() {
                return Err(Error::xml(
                    path,
                    c.at.clone(),
                    format!("duplicate coordinate name '{}'", c.name),
                ));
            }
        }
    }

    // Coordinate couplers: the dependent coordinate leaves q, its axes follow the
    // independent one through the composed function.
    let mut couplers_desc: Vec<CouplerDesc> = Vec::new();
    if let Some(cs) = child(&model, "ConstraintSet") {
        if let Some(o) = child(&cs, "objects") {
            for c in o.children().filter(Node::is_element) {
                let tag = c.tag_name().name();
                let enforced = match child(&c, "isEnforced") {
                    Some(_) => child_bool(&c, "isEnforced", true, path)?,
                    None => !child_bool(&c, "isDisabled", false, path)?,
                };
                if !enforced {
                    skipped.add("disabled constraints", tag);
                    continue;
                }
                if tag != "CoordinateCouplerConstraint" {
                    return Err(Error::Unsupported {
                        what: format!(
                            "{}: {}: constraint type {tag} cannot be represented in rea (only CoordinateCouplerConstraint)",
                            path.display(),
                            element_path(&c)
                        ),
                    });
                }
                couplers_desc.push(read_coupler(&c, &declared, path)?);
            }
        }
    }
    let dependents: HashMap<String, usize> = couplers_desc
        .iter()
        .enumerate()
        .map(|(k, c)| (c.dependent.clone(), k))
        .collect();
    // dependent -> (independent coordinate at the root of the coupling chain, dependent as a
    // function of it).
    let mut resolved: HashMap<String, (String, Function)> = HashMap::new();
    for c in &couplers_desc {
        let (mut indep, mut g) = (c.dependent.clone(), Function::Identity);
        let mut seen = HashSet::new();
        while let Some(&k) = dependents.get(&indep) {
            if !seen.insert(k) {
                return Err(Error::xml(
                    path,
                    c.at.clone(),
                    format!(
                        "coordinate couplers form a cycle through constraint '{}'",
                        c.name
                    ),
                ));
            }
            g = Function::compose(&g, &couplers_desc[k].function);
            indep = couplers_desc[k].independent.clone();
        }
        resolved.insert(c.dependent.clone(), (indep, g));
    }
    for j in &mut joints {
        for a in &mut j.axes {
            if let Some((indep, g)) = a.coordinate.as_ref().and_then(|c| resolved.get(c)) {
                a.function = Function::compose(&a.function, g);
                a.coordinate = Some(indep.clone());
            }
        }
    }

    // Markers.
    let mut markers = Vec::new();
    if let Some(ms) = child(&model, "MarkerSet") {
        let nodes: HashMap<String, String> = objects(&ms, "Marker")
            .iter()
            .filter_map(|m| {
                m.attribute("name")
                    .map(|n| (n.trim().to_string(), element_path(m)))
            })
            .collect();
        for m in marker_set::from_node(&ms, path)? {
            if m.parent == "ground" || m.parent == ground_name {
                skipped.add("markers", "Marker on the ground");
                continue;
            }
            if !bodies.contains(&m.parent) {
                return Err(Error::xml(
                    path,
                    nodes
                        .get(&m.name)
                        .cloned()
                        .unwrap_or_else(|| element_path(&ms)),
                    format!(
                        "marker '{}' is on body '{}', which is not in the BodySet",
                        m.name, m.parent
                    ),
                ));
            }
            markers.push(m);
        }
    }
    for (set, cat) in [
        ("ForceSet", "forces"),
        ("ControllerSet", "controllers"),
        ("ContactGeometrySet", "contact geometry"),
        ("ProbeSet", "probes"),
    ] {
        skipped.add_set(&model, set, cat);
    }
    if let Some(o) = child(&model, "ComponentSet").and_then(|s| child(&s, "objects")) {
        for c in o.children().filter(Node::is_element) {
            if c.tag_name().name() != "PhysicalOffsetFrame" {
                skipped.add("components", c.tag_name().name());
            }
        }
    }
    for coord in model
        .descendants()
        .filter(|n| n.is_element() && n.tag_name().name() == "Coordinate")
    {
        if child_bool(&coord, "prescribed", false, path)? {
            skipped.add("prescribed motion", "Coordinate");
        }
    }

    // Build.
    let mut b = ModelBuilder::new(&model_name);
    b.gravity(gravity);
    let mut seg_ids = HashMap::new();
    for s in segments {
        let name = s.name.clone();
        seg_ids.insert(name, b.add_segment(s));
    }
    let drives_rotation: HashSet<&str> = joints
        .iter()
        .flat_map(|j| j.axes.iter())
        .filter(|a| a.kind == AxisKind::Rotation)
        .filter_map(|a| a.coordinate.as_deref())
        .collect();
    let drives_any: HashSet<&str> = joints
        .iter()
        .flat_map(|j| j.axes.iter())
        .filter_map(|a| a.coordinate.as_deref())
        .collect();
    for j in &joints {
        for c in j
            .coordinates
            .iter()
            .filter(|c| !dependents.contains_key(&c.name))
        {
            if !drives_any.contains(c.name.as_str()) {
                return Err(Error::xml(
                    path,
                    c.at.clone(),
                    format!(
                        "coordinate '{}' drives no transform axis of joint '{}'",
                        c.name, j.name
                    ),
                ));
            }
            let kind = if drives_rotation.contains(c.name.as_str()) {
                CoordinateKind::Rotational
            } else {
                CoordinateKind::Translational
            };
            b.add_coordinate(CoordinateSpec {
                name: c.name.clone(),
                kind,
                default: c.default,
                range: c.range,
                locked: c.locked,
                clamped: c.clamped,
            });
        }
    }
    let mut ball_like = Vec::new();
    for j in &joints {
        let parent = match &j.parent.base {
            Base::Ground => None,
            Base::Body(n) => Some(seg_ids[n]),
        };
        let mut axes = Vec::with_capacity(j.axes.len());
        for a in &j.axes {
            let coordinate = match &a.coordinate {
                None => None,
                Some(n) => Some(b.coordinate_by_name(n).ok_or_else(|| {
                    Error::xml(
                        path,
                        j.at.clone(),
                        format!("internal: coordinate '{n}' lost"),
                    )
                })?),
            };
            axes.push(TransformAxis {
                kind: a.kind,
                axis: a.axis,
                coordinate,
                function: a.function.clone(),
            });
        }
        if j.tag == "BallJoint" || j.tag == "FreeJoint" {
            ball_like.push(j.name.clone());
        }
        b.add_joint(JointSpec {
            name: j.name.clone(),
            kind: j.kind,
            parent,
            child: seg_ids[&j.child],
            parent_from_joint: j.parent.base_from_frame,
            child_from_joint: j.child_from_joint,
            axes,
        });
    }
    for m in &markers {
        b.add_marker(&m.name, seg_ids[&m.parent], Vec3::from(m.location), 1.0);
    }
    let built = b
        .build()
        .map_err(|e| Error::xml(path, element_path(&model), e.to_string()))?;
    let couplers = couplers_desc
        .iter()
        .map(|c| {
            let (indep, g) = &resolved[&c.dependent];
            Ok(Coupler {
                name: c.name.clone(),
                dependent: c.dependent.clone(),
                independent: built.coordinate_id(indep)?,
                function: g.clone(),
            })
        })
        .collect::<Result<Vec<_>>>()?;
    let mut warnings: Vec<String> = skipped.summary().into_iter().collect();
    if !ball_like.is_empty() {
        warnings.push(format!(
            "joints {} are BallJoint/FreeJoint: rea's coordinates are OpenSim's body-fixed X-Y-Z angles and their time derivatives, whereas OpenSim's speeds of these joints are angular velocities (generalized forces differ accordingly)",
            ball_like.join(", ")
        ));
    }
    Ok(OsimModel {
        model: built,
        warnings,
        couplers,
    })
}

fn read_body(b: &Node, name: &str, path: &Path) -> Result<SegmentSpec> {
    let mass = child_number(b, "mass", path)?.ok_or_else(|| {
        Error::xml(
            path,
            child_path(b, "mass"),
            format!("body '{name}' has no <mass>"),
        )
    })?;
    if mass < 0.0 {
        return Err(Error::xml(
            path,
            child_path(b, "mass"),
            format!("negative mass {mass} kg"),
        ));
    }
    let com = vec3_or(b, "mass_center", path, [0.0; 3])?;
    let inertia = match child_numbers(b, "inertia", path)? {
        Some(v) => match v.as_slice() {
            // OpenSim's order: Ixx Iyy Izz Ixy Ixz Iyz, about the centre of mass.
            [xx, yy, zz, xy, xz, yz] if v.iter().all(|x| x.is_finite()) => {
                Mat3::new(*xx, *xy, *xz, *xy, *yy, *yz, *xz, *yz, *zz)
            }
            _ => {
                return Err(Error::xml(
                    path,
                    child_path(b, "inertia"),
                    format!("expected 6 finite numbers Ixx Iyy Izz Ixy Ixz Iyz (kg m²), got {v:?}"),
                ));
            }
        },
        None => {
            // OpenSim 3: one element per component.
            let mut c = [0.0; 6];
            for (k, tag) in [
                "inertia_xx",
                "inertia_yy",
                "inertia_zz",
                "inertia_xy",
                "inertia_xz",
                "inertia_yz",
            ]
            .iter()
            .enumerate()
            {
                c[k] = child_number(b, tag, path)?.unwrap_or(0.0);
            }
            let [xx, yy, zz, xy, xz, yz] = c;
            Mat3::new(xx, xy, xz, xy, yy, yz, xz, yz, zz)
        }
    };
    Ok(SegmentSpec {
        name: name.to_string(),
        mass,
        com,
        inertia,
    })
}

fn read_coordinate(c: &Node, path: &Path) -> Result<CoordDesc> {
    let name = required_name(c, path)?;
    let default = child_number(c, "default_value", path)?.unwrap_or(0.0);
    let range = match child_numbers(c, "range", path)? {
        None => DEFAULT_RANGE,
        Some(v) => match v.as_slice() {
            [lo, hi] if lo.is_finite() && hi.is_finite() && lo <= hi => [*lo, *hi],
            _ => {
                return Err(Error::xml(
                    path,
                    child_path(c, "range"),
                    format!("expected two finite numbers min <= max, got {v:?}"),
                ));
            }
        },
    };
    Ok(CoordDesc {
        name,
        default,
        range,
        locked: child_bool(c, "locked", false, path)?,
        clamped: child_bool(c, "clamped", false, path)?,
        at: element_path(c),
    })
}

/// The coordinates of a joint: `<coordinates>` (OpenSim 4) or `<CoordinateSet>` (3).
fn read_coordinates(j: &Node, path: &Path) -> Result<Vec<CoordDesc>> {
    let list = match child(j, "coordinates") {
        Some(c) => c
            .children()
            .filter(|n| n.is_element() && n.tag_name().name() == "Coordinate")
            .collect(),
        None => child(j, "CoordinateSet")
            .map(|s| objects(&s, "Coordinate"))
            .unwrap_or_default(),
    };
    list.iter().map(|c| read_coordinate(c, path)).collect()
}

/// Joint kind and transform axes of a joint element with its declared coordinates.
///
/// Established with OpenSim 4.6 (a body on each joint type between two offset frames with
/// arbitrary translations and orientations, random coordinates, `getTransformInGround`
/// compared with the candidate conventions; all to 2e-16): PinJoint rotates about Z of the
/// joint frames, SliderJoint translates along X, UniversalJoint is X then Y, BallJoint and
/// GimbalJoint body-fixed X-Y-Z, FreeJoint body-fixed X-Y-Z (coordinates 1-3) after a
/// translation along the parent frame's X, Y, Z (coordinates 4-6), PlanarJoint Z (1) after
/// a translation along X, Y (2, 3); CustomJoint: translations along their axes in the parent
/// frame, then the rotations about body-fixed successive axes, which is rea's convention.
fn joint_axes(j: &Node, coords: &[CoordDesc], path: &Path) -> Result<(JointKind, Vec<AxisDesc>)> {
    use AxisKind::{Rotation as R, Translation as T};
    let tag = j.tag_name().name();
    let fixed: &[(AxisKind, [f64; 3])] = match tag {
        "CustomJoint" => return Ok((JointKind::Custom, spatial_transform(j, coords, path)?)),
        "PinJoint" => &[(R, [0.0, 0.0, 1.0])],
        "SliderJoint" => &[(T, [1.0, 0.0, 0.0])],
        "WeldJoint" => &[],
        "UniversalJoint" => &[(R, [1.0, 0.0, 0.0]), (R, [0.0, 1.0, 0.0])],
        "BallJoint" | "GimbalJoint" => &[
            (R, [1.0, 0.0, 0.0]),
            (R, [0.0, 1.0, 0.0]),
            (R, [0.0, 0.0, 1.0]),
        ],
        "FreeJoint" => &[
            (R, [1.0, 0.0, 0.0]),
            (R, [0.0, 1.0, 0.0]),
            (R, [0.0, 0.0, 1.0]),
            (T, [1.0, 0.0, 0.0]),
            (T, [0.0, 1.0, 0.0]),
            (T, [0.0, 0.0, 1.0]),
        ],
        "PlanarJoint" => &[
            (R, [0.0, 0.0, 1.0]),
            (T, [1.0, 0.0, 0.0]),
            (T, [0.0, 1.0, 0.0]),
        ],
        other => {
            return Err(Error::Unsupported {
                what: format!(
                    "{}: {}: joint type {other} (supported: CustomJoint, PinJoint, SliderJoint, WeldJoint, UniversalJoint, BallJoint, GimbalJoint, FreeJoint, PlanarJoint)",
                    path.display(),
                    element_path(j)
                ),
            });
        }
    };
    if coords.len() != fixed.len() {
        return Err(Error::xml(
            path,
            child_path(j, "coordinates"),
            format!(
                "a {tag} has {} coordinates, found {}",
                fixed.len(),
                coords.len()
            ),
        ));
    }
    let kind = match tag {
        "PinJoint" => JointKind::Revolute,
        "SliderJoint" => JointKind::Prismatic,
        "WeldJoint" => JointKind::Fixed,
        _ => JointKind::Custom,
    };
    let axes = fixed
        .iter()
        .zip(coords)
        .map(|((k, a), c)| AxisDesc {
            kind: *k,
            axis: Vec3::from(*a),
            coordinate: Some(c.name.clone()),
            function: Function::Identity,
        })
        .collect();
    Ok((kind, axes))
}

/// The axes of a CustomJoint's `<SpatialTransform>` (`rotation1..3`, `translation1..3`).
fn spatial_transform(j: &Node, coords: &[CoordDesc], path: &Path) -> Result<Vec<AxisDesc>> {
    let st = child(j, "SpatialTransform").ok_or_else(|| {
        Error::xml(
            path,
            child_path(j, "SpatialTransform"),
            "a CustomJoint needs a <SpatialTransform>",
        )
    })?;
    let mut axes = Vec::new();
    for (k, ta) in st
        .children()
        .filter(|n| n.is_element() && n.tag_name().name() == "TransformAxis")
        .enumerate()
    {
        let at = element_path(&ta);
        let kind = match ta.attribute("name").map(str::trim) {
            Some("rotation1" | "rotation2" | "rotation3") => AxisKind::Rotation,
            Some("translation1" | "translation2" | "translation3") => AxisKind::Translation,
            None if k < 3 => AxisKind::Rotation,
            None if k < 6 => AxisKind::Translation,
            other => {
                return Err(Error::xml(
                    path,
                    at,
                    format!(
                        "transform axis '{}' (expected rotation1..3 or translation1..3)",
                        other.unwrap_or("")
                    ),
                ));
            }
        };
        let names: Vec<String> = child_text(&ta, "coordinates")
            .unwrap_or_default()
            .split_whitespace()
            .map(str::to_string)
            .collect();
        let coordinate = match names.as_slice() {
            [] => None,
            [n] => {
                if !coords.iter().any(|c| &c.name == n) {
                    return Err(Error::xml(
                        path,
                        child_path(&ta, "coordinates"),
                        format!("coordinate '{n}' is not a coordinate of this joint"),
                    ));
                }
                Some(n.clone())
            }
            _ => {
                return Err(Error::Unsupported {
                    what: format!(
                        "{}: {}: a transform axis driven by several coordinates ({})",
                        path.display(),
                        child_path(&ta, "coordinates"),
                        names.join(", ")
                    ),
                });
            }
        };
        let axis = vec3_or(&ta, "axis", path, [f64::NAN; 3])?;
        if !(axis.iter().all(|v| v.is_finite()) && axis.norm() > 1e-12) {
            return Err(Error::xml(
                path,
                child_path(&ta, "axis"),
                "missing or zero axis",
            ));
        }
        // Without a function OpenSim moves nothing along the axis (checked with OpenSim 4.6).
        let function = match function_element(&ta, &["coordinates", "axis"]) {
            None => Function::Linear {
                slope: 0.0,
                intercept: 0.0,
            },
            Some(f) => parse_function(&f, path)?,
        };
        if coordinate.is_none() && !function.is_constant() {
            return Err(Error::xml(
                path,
                at,
                "a transform axis without a coordinate must have a constant function",
            ));
        }
        axes.push(AxisDesc {
            kind,
            axis: axis.normalize(),
            coordinate,
            function,
        });
    }
    Ok(axes)
}

/// An OpenSim 4 joint of the JointSet.
fn read_joint(j: &Node, frames: &Frames, path: &Path) -> Result<JointDesc> {
    let name = required_name(j, path)?;
    let owner = component_path(j);
    let socket = |tag: &str| {
        child(j, tag).ok_or_else(|| {
            Error::xml(
                path,
                child_path(j, tag),
                format!("joint '{name}' has no <{tag}>"),
            )
        })
    };
    let parent = frames.resolve_socket(&socket("socket_parent_frame")?, &owner, path)?;
    let child_socket = socket("socket_child_frame")?;
    let child_frame = frames.resolve_socket(&child_socket, &owner, path)?;
    let Base::Body(child) = child_frame.base else {
        return Err(Error::Unsupported {
            what: format!(
                "{}: {}: joint '{name}' has the ground as its child (reversed joints are not supported)",
                path.display(),
                element_path(&child_socket)
            ),
        });
    };
    let coordinates = read_coordinates(j, path)?;
    let (kind, axes) = joint_axes(j, &coordinates, path)?;
    Ok(JointDesc {
        name,
        kind,
        parent,
        child,
        child_from_joint: child_frame.base_from_frame,
        coordinates,
        axes,
        tag: j.tag_name().name().to_string(),
        at: element_path(j),
    })
}

/// An OpenSim 3 joint inside its child body.
fn read_joint_v3(
    j: &Node,
    child: &str,
    ground: &str,
    bodies: &HashSet<String>,
    path: &Path,
) -> Result<JointDesc> {
    let name = required_name(j, path)?;
    if child_bool(j, "reverse", false, path)? {
        return Err(Error::Unsupported {
            what: format!(
                "{}: {}: reversed joints",
                path.display(),
                child_path(j, "reverse")
            ),
        });
    }
    let parent_name = child_name(j, "parent_body")
        .ok_or_else(|| Error::xml(path, child_path(j, "parent_body"), "missing parent body"))?;
    let base = if parent_name == ground {
        Base::Ground
    } else if bodies.contains(&parent_name) {
        Base::Body(parent_name)
    } else {
        return Err(Error::xml(
            path,
            child_path(j, "parent_body"),
            format!("parent body '{parent_name}' is not in the BodySet"),
        ));
    };
    let frame = |loc: &str, ori: &str| -> Result<Transform> {
        let t = vec3_or(j, loc, path, [0.0; 3])?;
        let o = vec3_or(j, ori, path, [0.0; 3])?;
        Ok(Transform::new(body_fixed_xyz([o.x, o.y, o.z]), t))
    };
    let parent_from_joint = frame("location_in_parent", "orientation_in_parent")?;
    let child_from_joint = if child_numbers(j, "location_in_child", path)?.is_some() {
        frame("location_in_child", "orientation_in_child")?
    } else {
        frame("location", "orientation")?
    };
    let coordinates = read_coordinates(j, path)?;
    let (kind, axes) = joint_axes(j, &coordinates, path)?;
    Ok(JointDesc {
        name,
        kind,
        parent: Frame {
            base,
            base_from_frame: parent_from_joint,
        },
        child: child.to_string(),
        child_from_joint,
        coordinates,
        axes,
        tag: j.tag_name().name().to_string(),
        at: element_path(j),
    })
}

/// A `CoordinateCouplerConstraint`.
fn read_coupler(
    c: &Node,
    declared: &HashMap<String, (usize, String)>,
    path: &Path,
) -> Result<CouplerDesc> {
    let name = required_name(c, path)?;
    let at = element_path(c);
    let indep: Vec<String> = child_text(c, "independent_coordinate_names")
        .unwrap_or_default()
        .split_whitespace()
        .map(str::to_string)
        .collect();
    let [indep] = indep.as_slice() else {
        return Err(Error::Unsupported {
            what: format!(
                "{}: {}: coupler '{name}' has {} independent coordinates (rea supports exactly one)",
                path.display(),
                child_path(c, "independent_coordinate_names"),
                indep.len()
            ),
        });
    };
    let dep = child_name(c, "dependent_coordinate_name").ok_or_else(|| {
        Error::xml(
            path,
            child_path(c, "dependent_coordinate_name"),
            "missing dependent coordinate",
        )
    })?;
    for (n, tag) in [
        (indep, "independent_coordinate_names"),
        (&dep, "dependent_coordinate_name"),
    ] {
        if !declared.contains_key(n) {
            return Err(Error::xml(
                path,
                child_path(c, tag),
                format!("unknown coordinate '{n}'"),
            ));
        }
    }
    if indep == &dep {
        return Err(Error::xml(path, at, "a coordinate coupled to itself"));
    }
    let fnode = child(c, "coupled_coordinates_function")
        .and_then(|f| function_element(&f, &[]))
        .ok_or_else(|| {
            Error::xml(
                path,
                child_path(c, "coupled_coordinates_function"),
                "missing coupling function",
            )
        })?;
    let f = parse_function(&fnode, path)?;
    let scale = child_number(c, "scale_factor", path)?.unwrap_or(1.0);
    // OpenSim: dependent = scale_factor * f(independent) (checked with OpenSim 4.6).
    let g = if scale == 1.0 {
        f
    } else {
        Function::Multiplier {
            scale,
            inner: Box::new(f),
        }
    };
    Ok(CouplerDesc {
        name,
        at,
        dependent: dep,
        independent: indep.clone(),
        function: g,
    })
}
