//! OpenSim component paths and frames: the absolute path of a component element, relative
//! socket paths, and the resolution of a frame (`/ground`, `/bodyset/NAME`, or a chain of
//! `PhysicalOffsetFrame`s) to its base body and the base-from-frame transform.

use std::collections::{HashMap, HashSet};
use std::path::Path;

use roxmltree::Node;

use super::super::xml::{child_name, child_path, element_path};
use super::vec3_or;
use crate::error::{Error, Result};
use crate::spatial::{Transform, body_fixed_xyz};

/// What a frame is attached to.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(super) enum Base {
    Ground,
    Body(String),
}

/// A frame resolved to its base: `base_from_frame`.
#[derive(Clone, Debug)]
pub(super) struct Frame {
    pub base: Base,
    pub base_from_frame: Transform,
}

/// The absolute component path of an element, e.g. `/jointset/knee_r/femur_r_offset`: the
/// names of the named ancestors below `<Model>` (a `...Set` without a name counts as its
/// lower-cased tag, as OpenSim names its sets).
pub(super) fn component_path(node: &Node) -> String {
    let mut parts: Vec<String> = Vec::new();
    for n in node.ancestors().filter(Node::is_element) {
        let tag = n.tag_name().name();
        if tag == "Model" {
            break;
        }
        match n.attribute("name") {
            Some(name) => parts.push(name.to_string()),
            None if tag.ends_with("Set") => parts.push(tag.to_ascii_lowercase()),
            None => {}
        }
    }
    parts.reverse();
    format!("/{}", parts.join("/"))
}

/// `reference` (absolute, or relative to the component at `owner`) as a normalized
/// absolute path.
fn absolute(reference: &str, owner: &str) -> String {
    let joined = if reference.starts_with('/') {
        reference.to_string()
    } else {
        format!("{owner}/{reference}")
    };
    let mut out: Vec<&str> = Vec::new();
    for part in joined.split('/') {
        match part {
            "" | "." => {}
            ".." => {
                out.pop();
            }
            p => out.push(p),
        }
    }
    format!("/{}", out.join("/"))
}

/// The frames of one model document.
pub(super) struct Frames<'a, 'i> {
    /// `PhysicalOffsetFrame` elements by absolute component path.
    offsets: HashMap<String, Node<'a, 'i>>,
    ground: String,
    bodies: HashSet<String>,
}

impl<'a, 'i> Frames<'a, 'i> {
    /// Indexes every `PhysicalOffsetFrame` under `model`.
    pub fn new(model: &Node<'a, 'i>, ground: &str, bodies: HashSet<String>) -> Self {
        let offsets = model
            .descendants()
            .filter(|n| n.is_element() && n.tag_name().name() == "PhysicalOffsetFrame")
            .map(|n| (component_path(&n), n))
            .collect();
        Self {
            offsets,
            ground: ground.to_string(),
            bodies,
        }
    }

    /// Resolves the frame named by the text of `socket` (a child element of the component
    /// at path `owner`).
    pub fn resolve_socket(&self, socket: &Node, owner: &str, path: &Path) -> Result<Frame> {
        let reference = super::super::xml::text(socket);
        self.resolve(&reference, owner, &element_path(socket), path, 0)
    }

    fn resolve(
        &self,
        reference: &str,
        owner: &str,
        at: &str,
        path: &Path,
        depth: usize,
    ) -> Result<Frame> {
        if depth > 64 {
            return Err(Error::xml(path, at, "offset frames form a cycle"));
        }
        let abs = absolute(reference, owner);
        let body = |name: &str| Frame {
            base: Base::Body(name.to_string()),
            base_from_frame: Transform::identity(),
        };
        let ground = Frame {
            base: Base::Ground,
            base_from_frame: Transform::identity(),
        };
        if abs == "/ground" || abs == format!("/{}", self.ground) {
            return Ok(ground);
        }
        if let Some(name) = abs.strip_prefix("/bodyset/")
            && self.bodies.contains(name)
        {
            return Ok(body(name));
        }
        if let Some(node) = self.offsets.get(&abs) {
            let own = component_path(node);
            let parent_ref = child_name(node, "socket_parent").ok_or_else(|| {
                Error::xml(
                    path,
                    child_path(node, "socket_parent"),
                    "offset frame without a parent",
                )
            })?;
            let socket_path = child_path(node, "socket_parent");
            let parent = self.resolve(&parent_ref, &own, &socket_path, path, depth + 1)?;
            let t = vec3_or(node, "translation", path, [0.0; 3])?;
            let o = vec3_or(node, "orientation", path, [0.0; 3])?;
            let local = Transform::new(body_fixed_xyz([o.x, o.y, o.z]), t);
            return Ok(Frame {
                base: parent.base,
                base_from_frame: parent.base_from_frame.compose(&local),
            });
        }
        // OpenSim 3 names (converted files keep them): a bare body or ground name.
        if !reference.contains('/') {
            if reference == self.ground || reference == "ground" {
                return Ok(ground);
            }
            if self.bodies.contains(reference) {
                return Ok(body(reference));
            }
        }
        Err(Error::xml(
            path,
            at,
            format!(
                "frame '{reference}' (= {abs}) is not the ground, a body of the BodySet or a PhysicalOffsetFrame"
            ),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn relative_paths_are_resolved_against_the_owner() {
        assert_eq!(
            absolute("ground_offset", "/jointset/j"),
            "/jointset/j/ground_offset"
        );
        assert_eq!(
            absolute("../../bodyset/femur_r", "/jointset/j"),
            "/bodyset/femur_r"
        );
        assert_eq!(absolute("/ground", "/jointset/j"), "/ground");
        assert_eq!(absolute("./a/../b", "/x"), "/x/b");
    }
}
