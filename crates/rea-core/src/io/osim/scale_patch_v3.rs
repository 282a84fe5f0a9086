//! Scaling an OpenSim 3 `.osim` document in place (`Version` < 30500, e.g. the Rajagopal
//! 2015 model): the same values as [`super::scale_patch`] changes in an OpenSim 4 document,
//! in the OpenSim 3 layout, so that the result stays an OpenSim 3 document that OpenSim 4.6
//! upgrades on loading exactly as it upgrades the generic model. For a body with factors
//! `s` and its `<Joint>` (inside the body, the joint's child):
//! - `location_in_parent` ⊙ the parent body's factors, `location` (or `location_in_child`)
//!   ⊙ the body's own: OpenSim 4.6 turns both into `PhysicalOffsetFrame`s on upgrading and
//!   scales each by its base body (`PhysicalOffsetFrame::extendScale`). The values scaled
//!   are the 6-significant-digit ones OpenSim computes with after upgrading
//!   (`joints::upgrade_rounded`);
//! - a `CustomJoint`'s translation functions times `|axis| · s_parent` (wrapped in a
//!   `MultiplierFunction` in OpenSim 3's form, `<function><MultiplierFunction><function>
//!   ...</function><scale>k</scale></MultiplierFunction></function>`, as OpenSim 3 itself
//!   writes scaled models);
//! - `<mass>`, `<mass_center>` and `inertia_xx` ... `inertia_yz`: the values given;
//! - the `VisibleObject`'s `<scale_factors>` ⊙ `s` (display only);
//! - the `<MarkerSet>` in OpenSim 3's form (`<body>`), by [`marker_set_xml`].
//!
//! OpenSim 4.6 (and rea's reader, to stay equal to it) reads an OpenSim 3 file's joint
//! frames and `inertia_xx` ... through 6 significant digits; the scaled file's values are
//! rounded so when read, i.e. up to 5e-7 relative from the full-precision values OpenSim's
//! ScaleTool writes into its OpenSim 4 output (documented in docs/scaling.md).

use std::path::Path;

use roxmltree::Node;

use super::super::marker_set::MarkerSpec;
use super::super::xml::{child, child_name, child_path, escape, objects};
use super::joints::upgrade_rounded;
use super::read::INERTIA_TAGS;
use super::scale_patch::{
    Edit, OsimPatch, format_number, join, mul, translation_function_edits, vec3,
};
use crate::error::{Error, Result};

/// The scaling edits of an OpenSim 3 document (see the module docs).
pub(super) fn scaling_edits(
    text: &str,
    model: &Node,
    path: &Path,
    patch: &OsimPatch,
) -> Result<Vec<Edit>> {
    let mut edits = Vec::new();
    let bodies = child(model, "BodySet")
        .map(|s| objects(&s, "Body"))
        .unwrap_or_default();
    for b in &bodies {
        let name = b.attribute("name").unwrap_or("");
        let own = patch.factors.get(name).copied();
        if let Some(v) = patch.bodies.get(name) {
            let values = [
                ("mass", format_number(v.mass)),
                ("mass_center", join(v.mass_center)),
            ]
            .into_iter()
            .chain(
                INERTIA_TAGS
                    .iter()
                    .zip(v.inertia)
                    .map(|(t, x)| (*t, format_number(x))),
            );
            for (tag, value) in values {
                let c = child(b, tag).ok_or_else(|| {
                    Error::xml(
                        path,
                        child_path(b, tag),
                        "missing: the scaled value has no place (OpenSim 3 layout expected)",
                    )
                })?;
                edits.push((c.range(), format!("<{tag}>{value}</{tag}>")));
            }
        }
        if let Some(j) = child(b, "Joint").and_then(|j| j.children().find(Node::is_element)) {
            let parent = child_name(&j, "parent_body").and_then(|p| patch.factors.get(&p));
            if let Some(s) = parent {
                edits.extend(location_edit(&j, "location_in_parent", *s, path)?);
                if j.tag_name().name() == "CustomJoint" {
                    edits.extend(translation_function_edits(text, &j, *s, true, path)?);
                }
            }
            if let Some(s) = own {
                let tag = if child(&j, "location_in_child").is_some() {
                    "location_in_child"
                } else {
                    "location"
                };
                edits.extend(location_edit(&j, tag, s, path)?);
            }
        }
        if let (Some(s), Some(sf)) = (
            own,
            child(b, "VisibleObject").and_then(|v| child(&v, "scale_factors")),
        ) {
            let v = vec3(&sf.parent_element().unwrap_or(*b), "scale_factors", path)?;
            edits.push((
                sf.range(),
                format!("<scale_factors>{}</scale_factors>", join(mul(v, s))),
            ));
        }
    }
    Ok(edits)
}

/// The edit of a joint frame location `tag` of `joint` (absent: OpenSim's 0 0 0, nothing to
/// scale).
fn location_edit(joint: &Node, tag: &str, s: [f64; 3], path: &Path) -> Result<Option<Edit>> {
    let Some(c) = child(joint, tag) else {
        return Ok(None);
    };
    let v = vec3(joint, tag, path)?.map(upgrade_rounded);
    Ok(Some((
        c.range(),
        format!("<{tag}>{}</{tag}>", join(mul(v, s))),
    )))
}

/// The markers as an OpenSim 3 `<MarkerSet>` element (`<body>` names the parent). Names
/// must be unique and non-empty, parents body names, locations finite (as
/// [`super::super::marker_set::to_xml_string`] checks).
pub(super) fn marker_set_xml(markers: &[MarkerSpec]) -> Result<String> {
    // The same checks as the OpenSim 4 writer.
    super::super::marker_set::to_xml_string(markers)?;
    let mut s = String::from("<MarkerSet>\n\t\t\t<objects>\n");
    for m in markers {
        s.push_str(&format!(
            "\t\t\t\t<Marker name=\"{}\">\n\
             \t\t\t\t\t<body>{}</body>\n\
             \t\t\t\t\t<location>{}</location>\n\
             \t\t\t\t\t<fixed>{}</fixed>\n\
             \t\t\t\t</Marker>\n",
            escape(&m.name),
            escape(&m.parent),
            join(m.location),
            m.fixed
        ));
    }
    s.push_str("\t\t\t</objects>\n\t\t\t<groups />\n\t\t</MarkerSet>");
    Ok(s)
}
