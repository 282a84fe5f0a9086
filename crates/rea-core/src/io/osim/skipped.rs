//! Components of an `.osim` file that rea reads past, summed up by category and type.

use std::path::Path;

use roxmltree::Node;

use super::super::xml::{child, child_bool};
use crate::error::Result;

/// Components read past, counted by category and type, in the order first met.
#[derive(Default)]
pub(super) struct Skipped(Vec<(&'static str, String, usize)>);

impl Skipped {
    pub(super) fn add(&mut self, category: &'static str, what: &str) {
        match self
            .0
            .iter_mut()
            .find(|(c, w, _)| *c == category && w == what)
        {
            Some(e) => e.2 += 1,
            None => self.0.push((category, what.to_string(), 1)),
        }
    }
    /// The one warning line, or `None` when nothing was skipped.
    pub(super) fn summary(&self) -> Option<String> {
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

/// The element children of `<objects>` of the child set `set` of `node` (OpenSim's Set
/// layout), in document order.
pub(super) fn set_members<'a, 'i>(node: &Node<'a, 'i>, set: &str) -> Vec<Node<'a, 'i>> {
    child(node, set)
        .and_then(|s| child(&s, "objects"))
        .map(|o| o.children().filter(Node::is_element).collect())
        .unwrap_or_default()
}

/// Counts what the reader does not use anywhere in `model`: attached and OpenSim 3
/// geometry, wrap objects, body components other than frames, forces, controllers, contact
/// geometry, probes, other components and prescribed coordinate motion.
pub(super) fn count_unused(model: &Node, path: &Path, skipped: &mut Skipped) -> Result<()> {
    for n in model.descendants().filter(Node::is_element) {
        match n.tag_name().name() {
            "attached_geometry" | "GeometrySet" => {
                let items = child(&n, "objects").unwrap_or(n);
                for c in items.children().filter(Node::is_element) {
                    skipped.add("geometry", c.tag_name().name());
                }
            }
            "WrapObjectSet" => {
                for c in child(&n, "objects").iter().flat_map(|o| o.children()) {
                    if c.is_element() {
                        skipped.add("wrap objects", c.tag_name().name());
                    }
                }
            }
            "components"
                if n.parent_element()
                    .is_some_and(|p| p.tag_name().name() == "Body") =>
            {
                for c in n.children().filter(Node::is_element) {
                    if c.tag_name().name() != "PhysicalOffsetFrame" {
                        skipped.add("body components", c.tag_name().name());
                    }
                }
            }
            "Coordinate" if child_bool(&n, "prescribed", false, path)? => {
                skipped.add("prescribed motion", "Coordinate");
            }
            _ => {}
        }
    }
    for (set, category) in [
        ("ForceSet", "forces"),
        ("ControllerSet", "controllers"),
        ("ContactGeometrySet", "contact geometry"),
        ("ProbeSet", "probes"),
    ] {
        for c in set_members(model, set) {
            skipped.add(category, c.tag_name().name());
        }
    }
    for c in set_members(model, "ComponentSet") {
        if c.tag_name().name() != "PhysicalOffsetFrame" {
            skipped.add("components", c.tag_name().name());
        }
    }
    Ok(())
}
