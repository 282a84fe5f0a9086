//! OpenSim MarkerSet XML: a standalone marker set file (e.g. `gait2354_Scale_MarkerSet.xml`)
//! or the `<MarkerSet>` inside an `.osim` model.
//!
//! Both forms of the parent are read:
//!
//! ```xml
//! <Marker name="Sternum">                                      OpenSim 4
//!   <socket_parent_frame>/bodyset/torso</socket_parent_frame>
//!   <location>0.07 0.3 0</location>
//!   <fixed>false</fixed>
//! </Marker>
//! <Marker name="Sternum">                                      OpenSim 3
//!   <body> torso </body>
//!   <location> 0.07 0.3 0 </location>
//!   <fixed> false </fixed>
//! </Marker>
//! ```
//!
//! The writer produces the OpenSim 4 form.

use std::collections::HashMap;
use std::path::Path;

use roxmltree::Node;

use super::xml::{
    child_bool, child_name, child_numbers, child_path, element_path, escape, find_element, objects,
    parse_document, required_name,
};
use crate::error::{Error, Result};

/// A marker of a model: where it sits on which body.
#[derive(Debug, Clone, PartialEq)]
pub struct MarkerSpec {
    /// Marker name (unique in the set).
    pub name: String,
    /// Name of the body it is fixed to (`/bodyset/` prefix stripped; `ground` for ground).
    pub parent: String,
    /// Position in the parent body's frame, m (`0 0 0` when the file has no `<location>`,
    /// OpenSim's default).
    pub location: [f64; 3],
    /// `<fixed>`: kept in place by the marker placement of scaling (default `false`).
    pub fixed: bool,
}

/// Reads a MarkerSet from a file (a marker set file or a model: the first `<MarkerSet>`).
pub fn read(path: &Path) -> Result<Vec<MarkerSpec>> {
    super::read_parsed(path, parse_marker_set_str)
}

/// Parses the first `<MarkerSet>` element found anywhere in the XML `text`; `path` is used
/// in error messages only. A document without one is an error.
pub fn parse_marker_set_str(text: &str, path: &Path) -> Result<Vec<MarkerSpec>> {
    let doc = parse_document(text, path)?;
    let node = find_element(&doc, "MarkerSet").ok_or_else(|| {
        Error::xml(
            path,
            element_path(&doc.root_element()),
            "no <MarkerSet> element in the document",
        )
    })?;
    from_node(&node, path)
}

/// Reads the markers of a `<MarkerSet>` element (for the `.osim` importer).
///
/// Errors ([`Error::Xml`] with the element path): a marker without a name or without a
/// parent (`<socket_parent_frame>` or `<body>`), a location that is not 3 finite numbers,
/// a `<fixed>` that is not a boolean, duplicate names; a parent frame that is not a body
/// (e.g. an offset frame) is [`Error::Unsupported`].
pub fn from_node(node: &Node, path: &Path) -> Result<Vec<MarkerSpec>> {
    let mut out: Vec<MarkerSpec> = Vec::new();
    let mut seen = HashMap::new();
    for m in objects(node, "Marker") {
        let name = required_name(&m, path)?;
        if seen.insert(name.clone(), ()).is_some() {
            return Err(Error::xml(
                path,
                element_path(&m),
                format!("duplicate marker name '{name}'"),
            ));
        }
        let parent = if let Some(frame) = child_name(&m, "socket_parent_frame") {
            body_of_frame(&frame).ok_or_else(|| Error::Unsupported {
                what: format!(
                    "{}: {}: parent frame '{frame}' is not a body of /bodyset or ground",
                    path.display(),
                    child_path(&m, "socket_parent_frame")
                ),
            })?
        } else if let Some(body) = child_name(&m, "body") {
            if body.contains('/') {
                return Err(Error::xml(
                    path,
                    child_path(&m, "body"),
                    format!("body name '{body}' contains '/'"),
                ));
            }
            body
        } else {
            return Err(Error::xml(
                path,
                element_path(&m),
                "no parent: expected <socket_parent_frame> (OpenSim 4) or <body> (OpenSim 3)",
            ));
        };
        let location = match child_numbers(&m, "location", path)? {
            None => [0.0; 3],
            Some(v) => match v.as_slice() {
                [x, y, z] if v.iter().all(|c| c.is_finite()) => [*x, *y, *z],
                _ => {
                    return Err(Error::xml(
                        path,
                        child_path(&m, "location"),
                        format!(
                            "expected 3 finite numbers (m), got {} values {v:?}",
                            v.len()
                        ),
                    ));
                }
            },
        };
        let fixed = child_bool(&m, "fixed", false, path)?;
        out.push(MarkerSpec {
            name,
            parent,
            location,
            fixed,
        });
    }
    // An empty <MarkerSet> (as in an unscaled model) is an empty set, not an error.
    Ok(out)
}

/// The body named by an OpenSim 4 frame path: `/bodyset/NAME`, `../bodyset/NAME`,
/// `bodyset/NAME` or `/ground`; `None` for any other frame.
fn body_of_frame(frame: &str) -> Option<String> {
    let rest = ["/bodyset/", "../bodyset/", "bodyset/"]
        .iter()
        .find_map(|p| frame.strip_prefix(p));
    let name = match rest {
        Some(r) => r,
        None if frame == "/ground" || frame == "ground" || frame == "../ground" => "ground",
        None => return None,
    };
    (!name.is_empty() && !name.contains('/')).then(|| name.to_string())
}

/// The markers as an OpenSim 4 MarkerSet document (`Version="40000"`, set name `markerset`).
/// Names must be unique and non-empty, parents non-empty, locations finite.
pub fn to_xml_string(markers: &[MarkerSpec]) -> Result<String> {
    let mut seen = HashMap::new();
    for m in markers {
        if m.name.is_empty() || m.parent.is_empty() || m.parent.contains('/') {
            return Err(Error::invalid(
                "marker",
                "a name and a parent body name (without '/')",
                format!("name '{}', parent '{}'", m.name, m.parent),
            ));
        }
        if seen.insert(m.name.as_str(), ()).is_some() {
            return Err(Error::DuplicateName {
                kind: "marker",
                name: m.name.clone(),
            });
        }
        crate::error::check_finite(&format!("location of marker '{}'", m.name), &m.location)?;
    }
    let mut s = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\" ?>\n");
    s.push_str("<OpenSimDocument Version=\"40000\">\n");
    s.push_str("\t<MarkerSet name=\"markerset\">\n\t\t<objects>\n");
    for m in markers {
        let frame = if m.parent == "ground" {
            "/ground".to_string()
        } else {
            format!("/bodyset/{}", m.parent)
        };
        let [x, y, z] = m.location.map(super::text::format_number);
        s.push_str(&format!(
            "\t\t\t<Marker name=\"{}\">\n\
             \t\t\t\t<socket_parent_frame>{}</socket_parent_frame>\n\
             \t\t\t\t<location>{x} {y} {z}</location>\n\
             \t\t\t\t<fixed>{}</fixed>\n\
             \t\t\t</Marker>\n",
            escape(&m.name),
            escape(&frame),
            m.fixed
        ));
    }
    s.push_str("\t\t</objects>\n\t\t<groups />\n\t</MarkerSet>\n</OpenSimDocument>\n");
    Ok(s)
}

/// Writes the markers (see [`to_xml_string`]) atomically to `path`.
pub fn write(path: &Path, markers: &[MarkerSpec]) -> Result<()> {
    super::write_atomic(path, to_xml_string(markers)?.as_bytes())
}

#[cfg(test)]
mod tests;
