//! Scaling an `.osim` document in place: the values OpenSim's `Model::scale` changes are
//! rewritten in the original text and everything else is kept byte for byte (muscles,
//! geometry, comments), so that the result stays loadable by OpenSim. Used by
//! [`crate::scale`].
//!
//! What is rewritten, for a body with scale factors `s = (sx, sy, sz)` (OpenSim 4.6,
//! `Model::scale` and the components' `extendScale`):
//! - every `PhysicalOffsetFrame`'s `<translation>` whose parent frame has that body as its
//!   base: `translation ⊙ s` (joint frames in the parent and in the child);
//! - every `CustomJoint` whose parent frame has that body as its base: each translation
//!   axis' function `f` becomes `MultiplierFunction(f, |axis| · s)` (an existing
//!   `MultiplierFunction` has its `<scale>` multiplied); a `LinearFunction` with slope 1
//!   and intercept 0 is a degree of freedom and is left alone (`SpatialTransform::scale`);
//! - the body's `<mass>`, `<mass_center>` and `<inertia>`: the values given (computed by
//!   [`crate::scale`]);
//! - the body's `attached_geometry` `<scale_factors>`: `⊙ s` (display only);
//! - the `<MarkerSet>`: replaced by the markers given;
//! - the `<Model name=...>`: the name given.
//!
//! Not rewritten (OpenSim scales them; rea's dynamics do not use them): muscle and other
//! path points, wrap objects, contact geometry locations. An OpenSim 3 file (`Version` <
//! 30500: joints inside their child bodies, `inertia_xx` ...) is patched in its own layout
//! by [`super::scale_patch_v3`] and stays an OpenSim 3 file (OpenSim 4.6 upgrades it when it
//! loads it, as it upgrades the generic one).

use std::collections::{HashMap, HashSet};
use std::path::Path;

use roxmltree::Node;

use super::super::marker_set::{self, MarkerSpec};
use super::super::xml::{child, child_numbers, child_path, element_path, parse_document};
use super::frames::{Base, Frames, component_path};
use super::functions::function_element;
use crate::error::{Error, Result};

/// New inertial properties of one body (OpenSim's units and order).
#[derive(Clone, Debug, PartialEq)]
pub struct BodyValues {
    pub mass: f64,
    /// Centre of mass in the body frame, m.
    pub mass_center: [f64; 3],
    /// About the centre of mass: Ixx Iyy Izz Ixy Ixz Iyz, kg m².
    pub inertia: [f64; 6],
}

/// What to write into the document.
#[derive(Clone, Debug, Default)]
pub struct OsimPatch {
    /// Scale factors by body name (bodies not listed are not scaled).
    pub factors: HashMap<String, [f64; 3]>,
    /// New inertial properties by body name (bodies not listed are kept).
    pub bodies: HashMap<String, BodyValues>,
    /// The model's new marker set (`None`: kept).
    pub markers: Option<Vec<MarkerSpec>>,
    /// The model's new name (`None`: kept).
    pub name: Option<String>,
}

/// A byte range of the document and its replacement.
pub(super) type Edit = (std::ops::Range<usize>, String);

/// Applies `patch` to the `.osim` `text` (see the module docs); `path` is for messages.
/// An OpenSim 3 document (`Version` < 30500) is patched in its own layout
/// ([`super::scale_patch_v3`]) and stays an OpenSim 3 document.
pub fn patch_osim(text: &str, path: &Path, patch: &OsimPatch) -> Result<String> {
    let doc = parse_document(text, path)?;
    let root = doc.root_element();
    let version: f64 = root
        .attribute("Version")
        .and_then(|v| v.trim().parse().ok())
        .unwrap_or(0.0);
    let v3 = version < 30500.0;
    let model = child(&root, "Model").ok_or_else(|| {
        Error::xml(
            path,
            element_path(&root),
            "no <Model> element under the root",
        )
    })?;
    let mut edits = if v3 {
        super::scale_patch_v3::scaling_edits(text, &model, path, patch)?
    } else {
        scaling_edits(text, &model, path, patch)?
    };
    if let Some(markers) = &patch.markers {
        let element = if v3 {
            super::scale_patch_v3::marker_set_xml(markers)?
        } else {
            let doc_text = marker_set::to_xml_string(markers)?;
            let start = doc_text.find("<MarkerSet").unwrap_or(0);
            let end = doc_text
                .rfind("</MarkerSet>")
                .map(|e| e + "</MarkerSet>".len())
                .unwrap_or(doc_text.len());
            doc_text[start..end].to_string()
        };
        match child(&model, "MarkerSet") {
            Some(ms) => edits.push((ms.range(), element)),
            None => {
                let end_tag = text[model.range()].rfind("</Model>").ok_or_else(|| {
                    Error::xml(path, element_path(&model), "no closing </Model> tag")
                })?;
                let at = model.range().start + end_tag;
                edits.push((at..at, format!("{element}\n\t")));
            }
        }
    }

    // The model's name: the attribute in its start tag.
    if let Some(new_name) = &patch.name {
        let r = model.range();
        let tag_end = text[r.clone()].find('>').unwrap_or(0);
        let start_tag = &text[r.start..r.start + tag_end];
        if let Some(i) = start_tag.find("name=") {
            let q = start_tag.as_bytes().get(i + 5).copied().unwrap_or(b'"') as char;
            let v0 = r.start + i + 6;
            if let Some(len) = text[v0..].find(q) {
                edits.push((v0..v0 + len, super::super::xml::escape(new_name)));
            }
        }
    }
    apply_edits(text, edits, path)
}

/// `text` with the non-overlapping `edits` applied.
fn apply_edits(text: &str, mut edits: Vec<Edit>, path: &Path) -> Result<String> {
    edits.sort_by_key(|(r, _)| r.start);
    for w in edits.windows(2) {
        if w[0].0.end > w[1].0.start {
            return Err(Error::model(format!(
                "{}: overlapping edits while scaling (bytes {:?} and {:?})",
                path.display(),
                w[0].0,
                w[1].0
            )));
        }
    }
    let mut out = String::with_capacity(text.len() + 4096);
    let mut at = 0;
    for (r, s) in &edits {
        out.push_str(&text[at..r.start]);
        out.push_str(s);
        at = r.end;
    }
    out.push_str(&text[at..]);
    Ok(out)
}

/// The scaling edits of an OpenSim 4 document: offset frames, CustomJoint translation
/// functions, inertial values and attached geometry (see the module docs).
fn scaling_edits(text: &str, model: &Node, path: &Path, patch: &OsimPatch) -> Result<Vec<Edit>> {
    let ground = child(model, "Ground")
        .and_then(|g| g.attribute("name"))
        .unwrap_or("ground")
        .to_string();
    let body_nodes: Vec<Node> = child(model, "BodySet")
        .and_then(|s| child(&s, "objects"))
        .map(|o| {
            o.children()
                .filter(|c| c.is_element() && c.tag_name().name() == "Body")
                .collect()
        })
        .unwrap_or_default();
    let names: HashSet<String> = body_nodes
        .iter()
        .filter_map(|b| b.attribute("name").map(str::to_string))
        .collect();
    let frames = Frames::new(model, &ground, names.clone());
    let mut edits: Vec<Edit> = Vec::new();
    let cx = Joints {
        model,
        frames: &frames,
        patch,
        path,
    };
    offset_frame_edits(&cx, &mut edits)?;
    custom_joint_edits(text, &cx, &mut edits)?;
    for b in &body_nodes {
        body_edits(b, patch, path, &mut edits)?;
    }
    Ok(edits)
}

/// What the frame and joint edits read: the model element, its frames, the patch and the
/// file's path (for messages).
struct Joints<'c, 'a, 'i> {
    model: &'c Node<'a, 'i>,
    frames: &'c Frames<'a, 'i>,
    patch: &'c OsimPatch,
    path: &'c Path,
}

/// The factors of the body a frame is based on (`None` on the ground or a body without).
fn base_factors(patch: &OsimPatch, base: &Base) -> Option<[f64; 3]> {
    match base {
        Base::Body(b) => patch.factors.get(b).copied(),
        Base::Ground => None,
    }
}

/// The elements called `tag` anywhere under `model`, in document order.
fn elements_named<'a, 'i>(model: &Node<'a, 'i>, tag: &str) -> impl Iterator<Item = Node<'a, 'i>> {
    model
        .descendants()
        .filter(move |n| n.is_element() && n.tag_name().name() == tag)
}

/// Offset frames: translation ⊙ s of the parent's base body.
fn offset_frame_edits(cx: &Joints, edits: &mut Vec<Edit>) -> Result<()> {
    for f in elements_named(cx.model, "PhysicalOffsetFrame") {
        let Some(socket) = child(&f, "socket_parent") else {
            continue;
        };
        let parent = cx
            .frames
            .resolve_socket(&socket, &component_path(&f), cx.path)?;
        let (Some(s), Some(t)) = (
            base_factors(cx.patch, &parent.base),
            child(&f, "translation"),
        ) else {
            continue;
        };
        let v = vec3(&f, "translation", cx.path)?;
        edits.push((
            t.range(),
            format!("<translation>{}</translation>", join(mul(v, s))),
        ));
    }
    Ok(())
}

/// CustomJoint translation functions, by the parent frame's base body.
fn custom_joint_edits(text: &str, cx: &Joints, edits: &mut Vec<Edit>) -> Result<()> {
    for j in elements_named(cx.model, "CustomJoint") {
        let Some(socket) = child(&j, "socket_parent_frame") else {
            continue;
        };
        let parent = cx
            .frames
            .resolve_socket(&socket, &component_path(&j), cx.path)?;
        let Some(s) = base_factors(cx.patch, &parent.base) else {
            continue;
        };
        edits.extend(translation_function_edits(text, &j, s, false, cx.path)?);
    }
    Ok(())
}

/// Body `b`: its new inertial values (`mass`, `mass_center`, `inertia`, which must be in
/// place) and its attached geometry's `scale_factors` times the body's factors.
fn body_edits(b: &Node, patch: &OsimPatch, path: &Path, edits: &mut Vec<Edit>) -> Result<()> {
    let name = b.attribute("name").unwrap_or("");
    if let Some(v) = patch.bodies.get(name) {
        for (tag, value) in [
            ("mass", format_number(v.mass)),
            ("mass_center", join(v.mass_center)),
            ("inertia", v.inertia.map(format_number).join(" ")),
        ] {
            let c = child(b, tag).ok_or_else(|| {
                Error::xml(
                    path,
                    child_path(b, tag),
                    "missing: the scaled value has no place (OpenSim 4 layout expected)",
                )
            })?;
            if tag == "inertia" {
                let n = child_numbers(b, "inertia", path)?.unwrap_or_default().len();
                if n != 6 {
                    return Err(Error::xml(
                        path,
                        child_path(b, tag),
                        format!("expected 6 values (Ixx Iyy Izz Ixy Ixz Iyz), got {n}"),
                    ));
                }
            }
            edits.push((c.range(), format!("<{tag}>{value}</{tag}>")));
        }
    }
    if let (Some(s), Some(g)) = (patch.factors.get(name), child(b, "attached_geometry")) {
        for sf in g
            .children()
            .filter(Node::is_element)
            .filter_map(|m| child(&m, "scale_factors"))
        {
            let parent = sf.parent_element().unwrap_or(g);
            let v = vec3(&parent, "scale_factors", path)?;
            edits.push((
                sf.range(),
                format!("<scale_factors>{}</scale_factors>", join(mul(v, *s))),
            ));
        }
    }
    Ok(())
}

/// The edits that scale the translation functions of the CustomJoint `joint` whose parent
/// frame's base body has the factors `s` (OpenSim's `SpatialTransform::scale`): each
/// `translation` TransformAxis' function times `|axis| · s`.
pub(super) fn translation_function_edits(
    text: &str,
    joint: &Node,
    s: [f64; 3],
    v3: bool,
    path: &Path,
) -> Result<Vec<Edit>> {
    let mut edits = Vec::new();
    let Some(st) = child(joint, "SpatialTransform") else {
        return Ok(edits);
    };
    for ta in st.children().filter(|c| {
        c.is_element()
            && c.tag_name().name() == "TransformAxis"
            && c.attribute("name")
                .is_some_and(|n| n.starts_with("translation"))
    }) {
        let axis = vec3(&ta, "axis", path)?;
        let k = axis[0].abs() * s[0] + axis[1].abs() * s[1] + axis[2].abs() * s[2];
        let Some(fun) = function_element(&ta, &["coordinates", "axis"]) else {
            continue;
        };
        edits.push(scaled_function(text, &fun, k, v3, path)?);
    }
    Ok(edits)
}

/// The edit that multiplies the function element `fun` by `k`.
fn scaled_function(text: &str, fun: &Node, k: f64, v3: bool, path: &Path) -> Result<Edit> {
    match fun.tag_name().name() {
        "LinearFunction" => {
            let c = child_numbers(fun, "coefficients", path)?.unwrap_or_default();
            if c.as_slice() == [1.0, 0.0] {
                // A degree of freedom: not scaled.
                return Ok((fun.range().start..fun.range().start, String::new()));
            }
        }
        "MultiplierFunction" => {
            if let Some(sc) = child(fun, "scale") {
                let old = child_numbers(fun, "scale", path)?
                    .and_then(|v| v.first().copied())
                    .unwrap_or(1.0);
                return Ok((
                    sc.range(),
                    format!("<scale>{}</scale>", format_number(old * k)),
                ));
            }
        }
        _ => {}
    }
    // Wrap: the original element without its property name, inside a MultiplierFunction
    // (OpenSim 4: the property name on the MultiplierFunction; OpenSim 3: inside the
    // `<function>` element that stays around it, as OpenSim 3 writes it).
    let original = &text[fun.range()];
    let inner = original.replacen(" name=\"function\"", "", 1);
    let indent = "\t";
    let name = if v3 { "" } else { " name=\"function\"" };
    Ok((
        fun.range(),
        format!(
            "<MultiplierFunction{name}>\n{indent}<function>\n{indent}{inner}\n{indent}</function>\n{indent}<scale>{}</scale>\n{indent}</MultiplierFunction>",
            format_number(k)
        ),
    ))
}

pub(super) fn vec3(node: &Node, tag: &str, path: &Path) -> Result<[f64; 3]> {
    match child_numbers(node, tag, path)? {
        Some(v) if v.len() == 3 && v.iter().all(|x| x.is_finite()) => Ok([v[0], v[1], v[2]]),
        other => Err(Error::xml(
            path,
            child_path(node, tag),
            format!("expected 3 finite numbers, got {other:?}"),
        )),
    }
}

pub(super) fn mul(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] * b[0], a[1] * b[1], a[2] * b[2]]
}

/// Shortest representation that reads back to the same double.
pub(super) fn format_number(x: f64) -> String {
    format!("{x:?}")
}

pub(super) fn join(v: [f64; 3]) -> String {
    v.map(format_number).join(" ")
}
