//! Helpers shared by the OpenSim XML readers and writers (`external_loads`, `marker_set`,
//! `ik_tasks`): parsing with positioned errors, element paths for messages, typed child
//! values, escaping. Private to `io`.

use std::path::Path;

use roxmltree::{Document, Node};

use crate::error::{Error, Result};

/// Parses an XML document; a syntax error becomes [`Error::Parse`] with the 1-based line
/// and column roxmltree reports.
pub(crate) fn parse_document<'a>(text: &'a str, path: &Path) -> Result<Document<'a>> {
    Document::parse(text).map_err(|e| {
        let pos = e.pos();
        Error::parse(
            path,
            pos.row as usize,
            pos.col as usize,
            format!("not well-formed XML: {e}"),
        )
    })
}

/// The element path of `node` for error messages, e.g.
/// `/OpenSimDocument/ExternalLoads/objects/ExternalForce[@name='right']/force_identifier`.
pub(crate) fn element_path(node: &Node) -> String {
    let mut parts: Vec<String> = node
        .ancestors()
        .filter(Node::is_element)
        .map(|n| match n.attribute("name") {
            Some(name) => format!("{}[@name='{}']", n.tag_name().name(), name),
            None => n.tag_name().name().to_string(),
        })
        .collect();
    parts.reverse();
    format!("/{}", parts.join("/"))
}

/// The path of a child `tag` of `node`, whether or not the child exists (for "missing" errors).
pub(crate) fn child_path(node: &Node, tag: &str) -> String {
    format!("{}/{tag}", element_path(node))
}

/// The first child element of `node` called `tag`.
pub(crate) fn child<'a, 'i>(node: &Node<'a, 'i>, tag: &str) -> Option<Node<'a, 'i>> {
    node.children()
        .find(|c| c.is_element() && c.tag_name().name() == tag)
}

/// All text directly inside `node` (comments skipped), trimmed.
pub(crate) fn text(node: &Node) -> String {
    let s: String = node
        .children()
        .filter(Node::is_text)
        .filter_map(|c| c.text())
        .collect();
    s.trim().to_string()
}

/// The trimmed text of child `tag`, or `None` when the child is absent.
pub(crate) fn child_text(node: &Node, tag: &str) -> Option<String> {
    child(node, tag).map(|c| text(&c))
}

/// The text of child `tag` as an optional name: absent, empty and OpenSim's `Unassigned`
/// all mean "not set".
pub(crate) fn child_name(node: &Node, tag: &str) -> Option<String> {
    child_text(node, tag).filter(|s| !s.is_empty() && s != "Unassigned")
}

/// The boolean in child `tag` (`true`/`false`, any case, or `1`/`0`); `default` when absent.
pub(crate) fn child_bool(node: &Node, tag: &str, default: bool, path: &Path) -> Result<bool> {
    let Some(c) = child(node, tag) else {
        return Ok(default);
    };
    let t = text(&c);
    match t.to_ascii_lowercase().as_str() {
        "true" | "1" => Ok(true),
        "false" | "0" => Ok(false),
        _ => Err(Error::xml(
            path,
            element_path(&c),
            format!("expected true or false, got '{}'", super::text::snippet(&t)),
        )),
    }
}

/// The whitespace-separated numbers in child `tag`, or `None` when the child is absent.
/// A word that is not a number is an error naming the element.
pub(crate) fn child_numbers(node: &Node, tag: &str, path: &Path) -> Result<Option<Vec<f64>>> {
    let Some(c) = child(node, tag) else {
        return Ok(None);
    };
    let t = text(&c);
    let mut v = Vec::new();
    for (i, w) in t.split_whitespace().enumerate() {
        match super::text::parse_number(w) {
            Some(x) => v.push(x),
            None => {
                return Err(Error::xml(
                    path,
                    element_path(&c),
                    format!(
                        "word {}: expected a number, got '{}'",
                        i + 1,
                        super::text::snippet(w)
                    ),
                ));
            }
        }
    }
    Ok(Some(v))
}

/// One finite number in child `tag`, or `None` when the child is absent.
pub(crate) fn child_number(node: &Node, tag: &str, path: &Path) -> Result<Option<f64>> {
    match child_numbers(node, tag, path)? {
        None => Ok(None),
        Some(v) => match v.as_slice() {
            [x] if x.is_finite() => Ok(Some(*x)),
            _ => Err(Error::xml(
                path,
                child_path(node, tag),
                format!("expected one finite number, got {} values {v:?}", v.len()),
            )),
        },
    }
}

/// Child elements of `<objects>` under `node` (OpenSim's Set layout) with tag `tag`.
pub(crate) fn objects<'a, 'i>(node: &Node<'a, 'i>, tag: &str) -> Vec<Node<'a, 'i>> {
    match child(node, "objects") {
        Some(o) => o
            .children()
            .filter(|c| c.is_element() && c.tag_name().name() == tag)
            .collect(),
        None => Vec::new(),
    }
}

/// The `name` attribute of an element; missing or empty is an error.
pub(crate) fn required_name(node: &Node, path: &Path) -> Result<String> {
    match node.attribute("name").map(str::trim) {
        Some(n) if !n.is_empty() => Ok(n.to_string()),
        _ => Err(Error::xml(
            path,
            element_path(node),
            "missing or empty name attribute",
        )),
    }
}

/// The first element called `tag` in the document, in document order (the root included).
pub(crate) fn find_element<'a, 'i>(doc: &'a Document<'i>, tag: &str) -> Option<Node<'a, 'i>> {
    doc.descendants()
        .find(|n| n.is_element() && n.tag_name().name() == tag)
}

/// Escapes text for use inside XML element content or a double-quoted attribute. Tabs and
/// line breaks become character references, which XML parsers keep as they are (a literal
/// one would be normalized to a space in an attribute, `\r` to `\n` everywhere).
pub(crate) fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '\t' => out.push_str("&#9;"),
            '\n' => out.push_str("&#10;"),
            '\r' => out.push_str("&#13;"),
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            _ => out.push(c),
        }
    }
    out
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn element_paths_name_the_objects() {
        let doc =
            Document::parse("<A><objects><B name='x'><c> 1 2 </c><d>yes</d></B></objects></A>")
                .unwrap();
        let c = find_element(&doc, "c").unwrap();
        assert_eq!(element_path(&c), "/A/objects/B[@name='x']/c");
        let b = find_element(&doc, "B").unwrap();
        let p = Path::new("f.xml");
        assert_eq!(child_numbers(&b, "c", p).unwrap(), Some(vec![1.0, 2.0]));
        let e = child_bool(&b, "d", true, p).unwrap_err().to_string();
        assert!(e.contains("/A/objects/B[@name='x']/d"), "{e}");
        assert!(child_number(&b, "c", p).is_err());
    }

    #[test]
    fn syntax_errors_have_line_and_column() {
        let e = parse_document("<a>\n<b></a>", Path::new("f.xml")).unwrap_err();
        match e {
            Error::Parse { line, column, .. } => {
                assert_eq!(line, 2);
                assert!(column > 0);
            }
            other => panic!("{other}"),
        }
    }

    #[test]
    fn escaping() {
        assert_eq!(escape("a<b>&\"'"), "a&lt;b&gt;&amp;&quot;&apos;");
    }
}
