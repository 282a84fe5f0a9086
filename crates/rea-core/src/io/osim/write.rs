//! The `.osim` writer (see the module docs of [`super`]).

use std::collections::{HashMap, HashSet};
use std::fmt::Write as _;

use super::super::text::format_number;
use super::super::xml::escape;
use super::functions::function_xml;
use crate::error::{Error, Result};
use crate::function::Function;
use crate::model::{AxisKind, Joint, Model, TransformAxis};
use crate::spatial::{Transform, Vec3, axis_angle, matrix_to_body_fixed_xyz};

fn v3(v: &Vec3) -> String {
    format!(
        "{} {} {}",
        format_number(v.x),
        format_number(v.y),
        format_number(v.z)
    )
}

/// OpenSim 4 refuses component names with these characters (checked with OpenSim 4.6).
fn check_name(kind: &str, name: &str) -> Result<()> {
    if name.is_empty()
        || name
            .chars()
            .any(|c| c.is_whitespace() || "/\\*+".contains(c))
    {
        return Err(Error::Unsupported {
            what: format!(
                ".osim export: {kind} name '{name}' is empty or has a character OpenSim does not allow in names (whitespace, / \\ * +)"
            ),
        });
    }
    Ok(())
}

/// Unit vectors completing `given` (pairwise non-collinear unit axes, at most 3) to three
/// pairwise non-collinear axes, so that every slot of a SpatialTransform has an axis.
fn fill_axes(given: &[Vec3]) -> Vec<Vec3> {
    let mut out: Vec<Vec3> = given.to_vec();
    match given {
        [] => out.extend([Vec3::x(), Vec3::y(), Vec3::z()]),
        [a] => {
            // The coordinate axis least parallel to `a`, made perpendicular.
            let e = (0..3)
                .map(|i| Vec3::ith(i, 1.0))
                .min_by(|u, v| u.dot(a).abs().total_cmp(&v.dot(a).abs()))
                .unwrap_or(Vec3::x());
            let b = a.cross(&e).normalize();
            out.push(b);
            out.push(a.cross(&b).normalize());
        }
        [a, b] => out.push(a.cross(b).normalize()),
        _ => {}
    }
    out
}

fn collinear(a: &Vec3, b: &Vec3) -> bool {
    a.cross(b).norm() < 1e-9
}

/// The fixed transform of a joint's coordinate-free constant axes (in rea's order:
/// translations, then rotations).
fn constant_transform(axes: &[TransformAxis]) -> Transform {
    let mut t = Transform::identity();
    let trans = axes.iter().filter(|a| a.kind == AxisKind::Translation);
    let rots = axes.iter().filter(|a| a.kind == AxisKind::Rotation);
    for a in trans.chain(rots) {
        let v = a.function.eval(0.0).0;
        let step = match a.kind {
            AxisKind::Translation => Transform::from_translation(a.axis * v),
            AxisKind::Rotation => Transform::from_rotation(axis_angle(&a.axis, v)),
        };
        t = t.compose(&step);
    }
    t
}

fn offset_frame(out: &mut String, name: &str, parent: &str, t: &Transform) {
    let o = matrix_to_body_fixed_xyz(&t.rot);
    let _ = write!(
        out,
        "\t\t\t\t\t\t<PhysicalOffsetFrame name=\"{}\">\n\
         \t\t\t\t\t\t\t<socket_parent>{}</socket_parent>\n\
         \t\t\t\t\t\t\t<translation>{}</translation>\n\
         \t\t\t\t\t\t\t<orientation>{}</orientation>\n\
         \t\t\t\t\t\t</PhysicalOffsetFrame>\n",
        escape(name),
        escape(parent),
        v3(&t.trans),
        v3(&Vec3::from(o))
    );
}

/// A coordinate that drives an axis of a joint other than its own: written as a coordinate
/// of that joint coupled to the original one with the identity.
struct Alias {
    name: String,
    original: String,
}

/// The model as an OpenSim 4 document.
pub(super) fn write(model: &Model) -> Result<String> {
    for s in &model.segments {
        check_name("segment", &s.name)?;
        if s.name == "ground" {
            return Err(Error::Unsupported {
                what: ".osim export: a segment called 'ground' (OpenSim's ground frame)".into(),
            });
        }
    }
    for j in &model.joints {
        check_name("joint", &j.name)?;
    }
    for c in &model.coordinates {
        check_name("coordinate", &c.name)?;
    }
    for m in &model.markers {
        check_name("marker", &m.name)?;
    }
    let mut names: HashSet<String> = model.coordinates.iter().map(|c| c.name.clone()).collect();
    let mut aliases: Vec<Alias> = Vec::new();

    // Joints in the order of their first coordinate, so that OpenSim's coordinate order (by
    // joint) is rea's wherever rea's coordinates are grouped by joint.
    let mut order: Vec<usize> = (0..model.joints.len()).collect();
    let first_coordinate = |j: usize| {
        (0..model.nq())
            .find(|&c| model.coordinates[c].joint.0 == j)
            .unwrap_or(usize::MAX)
    };
    order.sort_by_key(|&j| (first_coordinate(j), j));

    let mut joints_xml = String::new();
    for &ji in &order {
        write_joint(model, ji, &mut names, &mut aliases, &mut joints_xml)?;
    }

    let mut s = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\" ?>\n");
    let _ = writeln!(
        s,
        "<!-- written by rea {} (OpenSim 4 layout; marker weights are not part of .osim) -->",
        env!("CARGO_PKG_VERSION")
    );
    s.push_str("<OpenSimDocument Version=\"40000\">\n");
    let _ = writeln!(s, "\t<Model name=\"{}\">", escape(&model.name));
    s.push_str("\t\t<Ground name=\"ground\" />\n");
    let _ = writeln!(s, "\t\t<gravity>{}</gravity>", v3(&model.gravity));
    s.push_str("\t\t<BodySet name=\"bodyset\">\n\t\t\t<objects>\n");
    for seg in &model.segments {
        let i = &seg.inertia;
        let _ = write!(
            s,
            "\t\t\t\t<Body name=\"{}\">\n\
             \t\t\t\t\t<mass>{}</mass>\n\
             \t\t\t\t\t<mass_center>{}</mass_center>\n\
             \t\t\t\t\t<inertia>{} {} {} {} {} {}</inertia>\n\
             \t\t\t\t</Body>\n",
            escape(&seg.name),
            format_number(seg.mass),
            v3(&seg.com),
            format_number(i[(0, 0)]),
            format_number(i[(1, 1)]),
            format_number(i[(2, 2)]),
            format_number(i[(0, 1)]),
            format_number(i[(0, 2)]),
            format_number(i[(1, 2)])
        );
    }
    s.push_str("\t\t\t</objects>\n\t\t\t<groups />\n\t\t</BodySet>\n");
    s.push_str("\t\t<JointSet name=\"jointset\">\n\t\t\t<objects>\n");
    s.push_str(&joints_xml);
    s.push_str("\t\t\t</objects>\n\t\t\t<groups />\n\t\t</JointSet>\n");
    s.push_str("\t\t<ConstraintSet name=\"constraintset\">\n\t\t\t<objects>\n");
    for a in &aliases {
        let _ = write!(
            s,
            "\t\t\t\t<CoordinateCouplerConstraint name=\"{}_coupler\">\n\
             \t\t\t\t\t<isEnforced>true</isEnforced>\n\
             \t\t\t\t\t<coupled_coordinates_function>\n\
             \t\t\t\t\t\t<LinearFunction name=\"function\"><coefficients>1 0</coefficients></LinearFunction>\n\
             \t\t\t\t\t</coupled_coordinates_function>\n\
             \t\t\t\t\t<independent_coordinate_names>{}</independent_coordinate_names>\n\
             \t\t\t\t\t<dependent_coordinate_name>{}</dependent_coordinate_name>\n\
             \t\t\t\t\t<scale_factor>1</scale_factor>\n\
             \t\t\t\t</CoordinateCouplerConstraint>\n",
            escape(&a.name),
            escape(&a.original),
            escape(&a.name)
        );
    }
    s.push_str("\t\t\t</objects>\n\t\t\t<groups />\n\t\t</ConstraintSet>\n");
    s.push_str("\t\t<MarkerSet name=\"markerset\">\n\t\t\t<objects>\n");
    for m in &model.markers {
        let _ = write!(
            s,
            "\t\t\t\t<Marker name=\"{}\">\n\
             \t\t\t\t\t<socket_parent_frame>/bodyset/{}</socket_parent_frame>\n\
             \t\t\t\t\t<location>{}</location>\n\
             \t\t\t\t\t<fixed>false</fixed>\n\
             \t\t\t\t</Marker>\n",
            escape(&m.name),
            escape(&model.segments[m.segment.0].name),
            v3(&m.location)
        );
    }
    s.push_str("\t\t\t</objects>\n\t\t\t<groups />\n\t\t</MarkerSet>\n");
    s.push_str("\t</Model>\n</OpenSimDocument>\n");
    Ok(s)
}

/// Appends the joint `ji` (a `CustomJoint`, or a `WeldJoint` when it has no coordinate) to
/// `joints_xml`. Coordinates of other joints that drive its axes get an alias coordinate in
/// this joint (recorded in `aliases`, names reserved in `names`).
fn write_joint(
    model: &Model,
    ji: usize,
    names: &mut HashSet<String>,
    aliases: &mut Vec<Alias>,
    joints_xml: &mut String,
) -> Result<()> {
    let seg_frame = |s: Option<crate::model::SegmentId>| match s {
        None => "/ground".to_string(),
        Some(s) => format!("/bodyset/{}", model.segments[s.0].name),
    };
    let j: &Joint = &model.joints[ji];
    let child = &model.segments[j.child.0].name;
    let parent_name = j
        .parent
        .map(|p| model.segments[p.0].name.clone())
        .unwrap_or_else(|| "ground".into());
    let (free, constant): (Vec<&TransformAxis>, Vec<&TransformAxis>) =
        j.axes.iter().partition(|a| a.coordinate.is_some());
    let weld = free.is_empty();
    let parent_from_joint = if weld {
        let c: Vec<TransformAxis> = constant.iter().map(|a| (*a).clone()).collect();
        j.parent_from_joint.compose(&constant_transform(&c))
    } else {
        j.parent_from_joint
    };
    let tag = if weld { "WeldJoint" } else { "CustomJoint" };
    let pf = format!("{parent_name}_offset");
    let cf = format!("{child}_offset");
    let _ = write!(
        joints_xml,
        "\t\t\t\t<{tag} name=\"{}\">\n\
         \t\t\t\t\t<socket_parent_frame>{}</socket_parent_frame>\n\
         \t\t\t\t\t<socket_child_frame>{}</socket_child_frame>\n",
        escape(&j.name),
        escape(&pf),
        escape(&cf)
    );
    // Coordinates of this joint, then aliases of coordinates of other joints.
    let mut coords_xml = String::new();
    let mut local_name: HashMap<usize, String> = HashMap::new();
    for (ci, c) in model.coordinates.iter().enumerate() {
        if c.joint.0 == ji {
            local_name.insert(ci, c.name.clone());
            coordinate_xml(
                &mut coords_xml,
                &c.name,
                c.default,
                c.range,
                c.locked,
                c.clamped,
            );
        }
    }
    for a in &free {
        let Some(ci) = a.coordinate.map(|c| c.0) else {
            continue;
        };
        if local_name.contains_key(&ci) {
            continue;
        }
        let c = &model.coordinates[ci];
        let mut alias = format!("{}_{}", c.name, j.name);
        while !names.insert(alias.clone()) {
            alias.push('_');
        }
        coordinate_xml(&mut coords_xml, &alias, c.default, c.range, false, false);
        aliases.push(Alias {
            name: alias.clone(),
            original: c.name.clone(),
        });
        local_name.insert(ci, alias);
    }
    if weld {
        joints_xml.push_str("\t\t\t\t\t<coordinates />\n");
    } else {
        let _ = write!(
            joints_xml,
            "\t\t\t\t\t<coordinates>\n{coords_xml}\t\t\t\t\t</coordinates>\n"
        );
    }
    joints_xml.push_str("\t\t\t\t\t<frames>\n");
    offset_frame(joints_xml, &pf, &seg_frame(j.parent), &parent_from_joint);
    offset_frame(
        joints_xml,
        &cf,
        &seg_frame(Some(j.child)),
        &j.child_from_joint,
    );
    joints_xml.push_str("\t\t\t\t\t</frames>\n");
    if !weld {
        joints_xml.push_str("\t\t\t\t\t<SpatialTransform>\n");
        for (kind, label) in [
            (AxisKind::Rotation, "rotation"),
            (AxisKind::Translation, "translation"),
        ] {
            let axes: Vec<&TransformAxis> = j.axes.iter().filter(|a| a.kind == kind).collect();
            let dirs: Vec<Vec3> = axes.iter().map(|a| a.axis.normalize()).collect();
            let bad = axes.len() > 3
                || (0..dirs.len())
                    .any(|a| (a + 1..dirs.len()).any(|b| collinear(&dirs[a], &dirs[b])));
            if bad {
                return Err(Error::Unsupported {
                    what: format!(
                        ".osim export: joint '{}' has {} {label} axes, some collinear or more than three; an OpenSim CustomJoint takes three pairwise non-collinear ones",
                        j.name,
                        axes.len()
                    ),
                });
            }
            for (k, dir) in fill_axes(&dirs).iter().enumerate() {
                let (coordinate, function) = match axes.get(k) {
                    Some(a) => (
                        a.coordinate
                            .map(|c| local_name[&c.0].clone())
                            .unwrap_or_default(),
                        a.function.clone(),
                    ),
                    None => (
                        String::new(),
                        Function::Linear {
                            slope: 0.0,
                            intercept: 0.0,
                        },
                    ),
                };
                let fx = function_xml(&function, "function").ok_or_else(|| Error::Unsupported {
                    what: format!(
                        ".osim export: an axis of joint '{}' follows a composition of functions with a non-affine inner function ({function:?}), which OpenSim cannot represent",
                        j.name
                    ),
                })?;
                let _ = write!(
                    joints_xml,
                    "\t\t\t\t\t\t<TransformAxis name=\"{label}{}\">\n\
                     \t\t\t\t\t\t\t<coordinates>{}</coordinates>\n\
                     \t\t\t\t\t\t\t<axis>{}</axis>\n\
                     \t\t\t\t\t\t\t{fx}\n\
                     \t\t\t\t\t\t</TransformAxis>\n",
                    k + 1,
                    escape(&coordinate),
                    v3(dir)
                );
            }
        }
        joints_xml.push_str("\t\t\t\t\t</SpatialTransform>\n");
    }
    let _ = writeln!(joints_xml, "\t\t\t\t</{tag}>");
    Ok(())
}

fn coordinate_xml(
    out: &mut String,
    name: &str,
    default: f64,
    range: [f64; 2],
    locked: bool,
    clamped: bool,
) {
    let _ = write!(
        out,
        "\t\t\t\t\t\t<Coordinate name=\"{}\">\n\
         \t\t\t\t\t\t\t<default_value>{}</default_value>\n\
         \t\t\t\t\t\t\t<default_speed_value>0</default_speed_value>\n\
         \t\t\t\t\t\t\t<range>{} {}</range>\n\
         \t\t\t\t\t\t\t<clamped>{clamped}</clamped>\n\
         \t\t\t\t\t\t\t<locked>{locked}</locked>\n\
         \t\t\t\t\t\t</Coordinate>\n",
        escape(name),
        format_number(default),
        format_number(range[0]),
        format_number(range[1])
    );
}
