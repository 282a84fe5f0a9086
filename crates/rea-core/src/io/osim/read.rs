//! The `.osim` reader (see the module docs of [`super`] for what is read and how).

use std::collections::{HashMap, HashSet};
use std::path::Path;

use roxmltree::Node;

use super::super::marker_set::{self, MarkerSpec};
use super::super::xml::{
    child, child_number, child_numbers, child_path, element_path, objects, parse_document,
    required_name,
};
use super::couplers::{CouplerDesc, fold_couplers, read_couplers, resolve_couplers};
use super::frames::{Base, Frames};
use super::joints::{JointDesc, read_joint, read_joint_v3, upgrade_rounded};
use super::skipped::{Skipped, count_unused, set_members};
use super::{Coupler, OsimModel, vec3_or};
use crate::error::{Error, Result};
use crate::function::Function;
use crate::model::{
    AxisKind, CoordinateKind, CoordinateSpec, CoupledCoordinate, JointSpec, Model, ModelBuilder,
    STANDARD_GRAVITY, SegmentId, SegmentSpec, TransformAxis,
};
use crate::spatial::{Mat3, Vec3};

/// The BodySet.
struct Bodies<'a, 'i> {
    nodes: Vec<Node<'a, 'i>>,
    /// OpenSim 3 layout: the ground is a body and each joint sits in its child body.
    v3: bool,
    ground: String,
    segments: Vec<SegmentSpec>,
    /// Element path of each body by name.
    at: HashMap<String, String>,
}

impl Bodies<'_, '_> {
    fn names(&self) -> HashSet<String> {
        self.at.keys().cloned().collect()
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
    let mut skipped = Skipped::default();
    let bodies = read_bodies(&model, path)?;
    count_unused(&model, path, &mut skipped)?;
    let mut joints = read_joints(&model, &bodies, path)?;
    let couplers = read_couplers(&model, &joints, &mut skipped, path)?;
    let resolved = resolve_couplers(&couplers, path)?;
    let kinds = coupled_kinds(&joints, &couplers);
    fold_couplers(&mut joints, &resolved);
    let markers = read_markers(&model, &bodies, &mut skipped, path)?;
    let built = build(&model, &bodies, &joints, &couplers, &markers, path)?;
    let couplers = couplers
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
    let coupled = couplers
        .iter()
        .zip(&kinds)
        .map(|(c, kind)| CoupledCoordinate {
            name: c.dependent.clone(),
            independent: c.independent,
            function: c.function.clone(),
            kind: *kind,
        })
        .collect();
    let built = built
        .with_coupled(coupled)
        .map_err(|e| Error::xml(path, element_path(&model), e.to_string()))?;
    let mut warnings: Vec<String> = skipped.summary().into_iter().collect();
    warnings.extend(built.inertia_warnings());
    if bodies.v3 {
        warnings.push(
            "OpenSim 3 file: joint frames and inertias rounded to 6 significant digits, as OpenSim 4 rounds them when it upgrades the file (so that the model is the one OpenSim computes with)"
                .to_string(),
        );
    }
    let ball_like: Vec<&str> = joints
        .iter()
        .filter(|j| j.tag == "BallJoint" || j.tag == "FreeJoint")
        .map(|j| j.name.as_str())
        .collect();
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

/// OpenSim's motion type of each dependent coordinate (`None` = Coupled), from the axes it
/// drives as declared: Rotational if it drives a rotation through a `LinearFunction`
/// (identity), else Translational if it drives a translation so, else Coupled (observed
/// with OpenSim 4.6, `Coordinate::getMotionType`: the Rajagopal patellae's `_beta`, which
/// drive a rotation and two translations through splines, are Coupled; coordinates of
/// gait2354 and Rajagopal that drive a rotation linearly are Rotational).
fn coupled_kinds(joints: &[JointDesc], couplers: &[CouplerDesc]) -> Vec<Option<CoordinateKind>> {
    couplers
        .iter()
        .map(|c| {
            let linear = |kind: AxisKind| {
                joints.iter().flat_map(|j| &j.axes).any(|a| {
                    a.kind == kind
                        && a.coordinate.as_deref() == Some(c.dependent.as_str())
                        && matches!(a.function, Function::Identity | Function::Linear { .. })
                })
            };
            if linear(AxisKind::Rotation) {
                Some(CoordinateKind::Rotational)
            } else if linear(AxisKind::Translation) {
                Some(CoordinateKind::Translational)
            } else {
                None
            }
        })
        .collect()
}

fn read_bodies<'a, 'i>(model: &Node<'a, 'i>, path: &Path) -> Result<Bodies<'a, 'i>> {
    let nodes: Vec<Node> = child(model, "BodySet")
        .map(|s| objects(&s, "Body"))
        .unwrap_or_default();
    let v3 = nodes
        .iter()
        .any(|b| child(b, "Joint").is_some_and(|j| j.children().any(|c| c.is_element())));
    let ground = match child(model, "Ground") {
        Some(g) if !v3 => g.attribute("name").unwrap_or("ground").to_string(),
        _ => "ground".to_string(),
    };
    let mut segments = Vec::new();
    let mut at = HashMap::new();
    for b in &nodes {
        let name = required_name(b, path)?;
        if v3 && name == ground {
            continue;
        }
        if name == ground {
            return Err(Error::xml(
                path,
                element_path(b),
                format!("a body may not be called '{ground}' like the ground"),
            ));
        }
        if at.insert(name.clone(), element_path(b)).is_some() {
            return Err(Error::xml(
                path,
                element_path(b),
                format!("duplicate body name '{name}'"),
            ));
        }
        segments.push(read_body(b, &name, path)?);
    }
    Ok(Bodies {
        nodes,
        v3,
        ground,
        segments,
        at,
    })
}

/// The joints with their frames resolved; checks that they form a tree over the bodies.
fn read_joints(model: &Node, bodies: &Bodies, path: &Path) -> Result<Vec<JointDesc>> {
    let names = bodies.names();
    let mut joints = Vec::new();
    if bodies.v3 {
        for b in &bodies.nodes {
            let Some(j) = child(b, "Joint").and_then(|j| j.children().find(Node::is_element))
            else {
                continue;
            };
            let child_name = required_name(b, path)?;
            joints.push(read_joint_v3(
                &j,
                &child_name,
                &bodies.ground,
                &names,
                path,
            )?);
        }
    } else {
        let frames = Frames::new(model, &bodies.ground, names);
        for j in set_members(model, "JointSet") {
            joints.push(read_joint(&j, &frames, path)?);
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
    for s in &bodies.segments {
        if !joint_of.contains_key(s.name.as_str()) {
            return Err(Error::xml(
                path,
                bodies.at[&s.name].clone(),
                format!(
                    "body '{}' has no joint connecting it to its parent or the ground",
                    s.name
                ),
            ));
        }
    }
    let mut declared = HashSet::new();
    for c in joints.iter().flat_map(|j| &j.coordinates) {
        if !declared.insert(c.name.as_str()) {
            return Err(Error::xml(
                path,
                c.at.clone(),
                format!("duplicate coordinate name '{}'", c.name),
            ));
        }
    }
    Ok(joints)
}

/// The MarkerSet; markers fixed to the ground are counted in `skipped`.
fn read_markers(
    model: &Node,
    bodies: &Bodies,
    skipped: &mut Skipped,
    path: &Path,
) -> Result<Vec<MarkerSpec>> {
    let Some(ms) = child(model, "MarkerSet") else {
        return Ok(Vec::new());
    };
    let at: HashMap<String, String> = objects(&ms, "Marker")
        .iter()
        .filter_map(|m| {
            m.attribute("name")
                .map(|n| (n.trim().to_string(), element_path(m)))
        })
        .collect();
    let mut markers = Vec::new();
    for m in marker_set::from_node(&ms, path)? {
        if m.parent == "ground" || m.parent == bodies.ground {
            skipped.add("markers", "Marker on the ground");
            continue;
        }
        if !bodies.at.contains_key(&m.parent) {
            return Err(Error::xml(
                path,
                at.get(&m.name)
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
    Ok(markers)
}

/// Builds the model: segments in BodySet order, coordinates in joint order (dependent
/// coordinates of couplers left out), markers with weight 1.
fn build(
    model: &Node,
    bodies: &Bodies,
    joints: &[JointDesc],
    couplers: &[CouplerDesc],
    markers: &[MarkerSpec],
    path: &Path,
) -> Result<Model> {
    let name = model
        .attribute("name")
        .filter(|n| !n.trim().is_empty())
        .unwrap_or("model");
    let mut b = ModelBuilder::new(name);
    b.gravity(vec3_or(model, "gravity", path, STANDARD_GRAVITY)?);
    let mut seg_ids = HashMap::new();
    for s in &bodies.segments {
        seg_ids.insert(s.name.clone(), b.add_segment(s.clone()));
    }
    add_coordinates(&mut b, joints, couplers, path)?;
    add_joints(&mut b, joints, &seg_ids, path)?;
    for m in markers {
        b.add_marker(&m.name, seg_ids[&m.parent], Vec3::from(m.location), 1.0);
    }
    b.build()
        .map_err(|e| Error::xml(path, element_path(model), e.to_string()))
}

/// The joints' coordinates, in joint order, but the dependent ones of couplers: rotational
/// when they drive a rotation axis; each must drive some axis.
fn add_coordinates(
    b: &mut ModelBuilder,
    joints: &[JointDesc],
    couplers: &[CouplerDesc],
    path: &Path,
) -> Result<()> {
    let axes = || joints.iter().flat_map(|j| j.axes.iter());
    let drives_rotation: HashSet<&str> = axes()
        .filter(|a| a.kind == AxisKind::Rotation)
        .filter_map(|a| a.coordinate.as_deref())
        .collect();
    let drives_any: HashSet<&str> = axes().filter_map(|a| a.coordinate.as_deref()).collect();
    let dependent: HashSet<&str> = couplers.iter().map(|c| c.dependent.as_str()).collect();
    for j in joints {
        for c in j
            .coordinates
            .iter()
            .filter(|c| !dependent.contains(c.name.as_str()))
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
    Ok(())
}

/// The joints with their transform axes, each axis's coordinate resolved by name.
fn add_joints(
    b: &mut ModelBuilder,
    joints: &[JointDesc],
    seg_ids: &HashMap<String, SegmentId>,
    path: &Path,
) -> Result<()> {
    for j in joints {
        let mut axes = Vec::with_capacity(j.axes.len());
        for a in &j.axes {
            let coordinate = match &a.coordinate {
                None => None,
                Some(n) => Some(b.coordinate_by_name(n).ok_or_else(|| {
                    Error::xml(
                        path,
                        j.at.clone(),
                        format!("coordinate '{n}' is not a coordinate of the model"),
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
        b.add_joint(JointSpec {
            name: j.name.clone(),
            kind: j.kind,
            parent: match &j.parent.base {
                Base::Ground => None,
                Base::Body(n) => Some(seg_ids[n]),
            },
            child: seg_ids[&j.child],
            parent_from_joint: j.parent.base_from_frame,
            child_from_joint: j.child_from_joint,
            axes,
        });
    }
    Ok(())
}

/// OpenSim 3's one element per inertia component, in the order of OpenSim 4's `inertia`
/// (Ixx Iyy Izz Ixy Ixz Iyz, kg m²).
pub(super) const INERTIA_TAGS: [&str; 6] = [
    "inertia_xx",
    "inertia_yy",
    "inertia_zz",
    "inertia_xy",
    "inertia_xz",
    "inertia_yz",
];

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
            for (k, tag) in INERTIA_TAGS.iter().enumerate() {
                // Rounded as OpenSim 4 rounds them when it upgrades the file.
                c[k] = upgrade_rounded(child_number(b, tag, path)?.unwrap_or(0.0));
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
