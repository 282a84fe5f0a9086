//! The layering of rea-core (issue 14): every `crate::` path in `crates/rea-core/src` names a
//! module of the same or a lower layer of the table in `lib.rs`'s crate doc, same-layer
//! imports form no cycle, and the table, the `mod` declarations of `lib.rs` and the files of
//! `src/` list the same modules. `#[cfg(test)] mod ... { }` blocks and `tests.rs` files are
//! exempt (unit tests may build fixtures from any layer, as the integration tests do).
//!
//! The scan is textual: comments, string and char literals are blanked first, then each
//! `crate::name` and each top-level item of a `crate::{a, b::c}` group is one import of
//! module `name` (or of the module a `pub use` of `lib.rs` re-exports `name` from).

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

fn src_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
}

/// `text` with comments, string literals and char literals replaced by spaces (newlines
/// kept, so byte offsets still give line numbers).
fn blank_non_code(text: &str) -> String {
    let b = text.as_bytes();
    let mut out = b.to_vec();
    let blank = |out: &mut Vec<u8>, from: usize, to: usize| {
        for c in &mut out[from..to] {
            if *c != b'\n' {
                *c = b' ';
            }
        }
    };
    let mut i = 0;
    while i < b.len() {
        let rest = &b[i..];
        if rest.starts_with(b"//") {
            let end = rest
                .iter()
                .position(|&c| c == b'\n')
                .map_or(b.len(), |p| i + p);
            blank(&mut out, i, end);
            i = end;
        } else if rest.starts_with(b"/*") {
            let (mut depth, mut j) = (1, i + 2);
            while j < b.len() && depth > 0 {
                if b[j..].starts_with(b"/*") {
                    depth += 1;
                    j += 2;
                } else if b[j..].starts_with(b"*/") {
                    depth -= 1;
                    j += 2;
                } else {
                    j += 1;
                }
            }
            blank(&mut out, i, j);
            i = j;
        } else if rest.starts_with(b"r\"") || rest.starts_with(b"r#") {
            let hashes = rest[1..].iter().take_while(|&&c| c == b'#').count();
            if rest.get(1 + hashes) != Some(&b'"') {
                i += 1;
                continue;
            }
            let mut close = vec![b'"'];
            close.extend(std::iter::repeat_n(b'#', hashes));
            let start = i + 2 + hashes;
            let end = b[start..]
                .windows(close.len())
                .position(|w| w == close.as_slice())
                .map_or(b.len(), |p| start + p + close.len());
            blank(&mut out, i, end);
            i = end;
        } else if rest[0] == b'"' {
            let mut j = i + 1;
            while j < b.len() && b[j] != b'"' {
                j += if b[j] == b'\\' { 2 } else { 1 };
            }
            blank(&mut out, i, (j + 1).min(b.len()));
            i = j + 1;
        } else if rest[0] == b'\'' {
            // A char literal ('x', '\n', '\u{..}'), or a lifetime ('a) left alone.
            if rest.get(1) == Some(&b'\\') {
                let end = rest[2..]
                    .iter()
                    .position(|&c| c == b'\'')
                    .map_or(b.len(), |p| i + 3 + p);
                blank(&mut out, i, end);
                i = end;
            } else if let Some(len) = std::str::from_utf8(&rest[1..rest.len().min(6)])
                .ok()
                .or_else(|| std::str::from_utf8(&rest[1..rest.len().min(5)]).ok())
                .and_then(|s| s.chars().next())
                .map(char::len_utf8)
                .filter(|&len| rest.get(1 + len) == Some(&b'\''))
            {
                blank(&mut out, i, i + len + 2);
                i += len + 2;
            } else {
                i += 1;
            }
        } else {
            i += 1;
        }
    }
    String::from_utf8(out).expect("only ASCII bytes were replaced")
}

/// The end (exclusive) of the brace block whose `{` is at `open`.
fn block_end(code: &[u8], open: usize) -> usize {
    let mut depth = 0usize;
    for (j, &c) in code.iter().enumerate().skip(open) {
        match c {
            b'{' => depth += 1,
            b'}' => {
                depth -= 1;
                if depth == 0 {
                    return j + 1;
                }
            }
            _ => {}
        }
    }
    code.len()
}

/// `code` with every `#[cfg(test)] mod name { ... }` block blanked.
fn blank_test_modules(code: &str) -> String {
    let mut out = code.as_bytes().to_vec();
    let mut from = 0;
    while let Some(p) = code[from..].find("#[cfg(test)]") {
        let at = from + p;
        let after = code[at + "#[cfg(test)]".len()..].trim_start();
        let after = after.strip_prefix("pub(crate) ").unwrap_or(after);
        if let Some(m) = after.strip_prefix("mod ") {
            let open_rel = m.find(['{', ';']).unwrap_or(m.len());
            if m.as_bytes().get(open_rel) == Some(&b'{') {
                let open = code.len() - m.len() + open_rel;
                let end = block_end(code.as_bytes(), open);
                for c in &mut out[at..end] {
                    if *c != b'\n' {
                        *c = b' ';
                    }
                }
                from = end;
                continue;
            }
        }
        from = at + 1;
    }
    String::from_utf8(out).expect("ASCII blanks")
}

fn is_ident(c: u8) -> bool {
    c.is_ascii_alphanumeric() || c == b'_'
}

fn leading_ident(s: &str) -> Option<&str> {
    let s = s.trim_start();
    let n = s.bytes().take_while(|&c| is_ident(c)).count();
    (n > 0).then(|| &s[..n])
}

/// The first names of every `crate::` path in `code`, with the byte offset of each.
fn crate_paths(code: &str) -> Vec<(usize, String)> {
    let b = code.as_bytes();
    let mut found = Vec::new();
    let mut from = 0;
    while let Some(p) = code[from..].find("crate::") {
        let at = from + p;
        from = at + "crate::".len();
        if at > 0 && is_ident(b[at - 1]) {
            continue;
        }
        let rest = code[from..].trim_start();
        if rest.starts_with('{') {
            let open = code.len() - rest.len();
            let end = block_end(b, open);
            let (mut depth, mut item_start) = (0, open + 1);
            for j in open + 1..end {
                match b[j] {
                    b'{' => depth += 1,
                    b'}' if depth > 0 => depth -= 1,
                    b',' | b'}' if depth == 0 => {
                        if let Some(name) = leading_ident(&code[item_start..j]) {
                            found.push((at, name.to_string()));
                        }
                        item_start = j + 1;
                    }
                    _ => {}
                }
            }
        } else if let Some(name) = leading_ident(rest) {
            found.push((at, name.to_string()));
        }
    }
    found
}

/// The layer table of `lib.rs`'s doc: module -> layer.
fn layer_table(lib: &str) -> BTreeMap<String, u32> {
    let mut table = BTreeMap::new();
    for line in lib.lines().filter_map(|l| l.strip_prefix("//! |")) {
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        let Some(layer) = cells.first().and_then(|c| c.split_whitespace().next()) else {
            continue;
        };
        let Ok(layer) = layer.parse::<u32>() else {
            continue;
        };
        let module = cells[1].trim_matches(|c| c == '[' || c == ']' || c == '`');
        assert!(
            table.insert(module.to_string(), layer).is_none(),
            "module `{module}` is twice in lib.rs's layer table"
        );
    }
    table
}

/// Top-level modules declared in `lib.rs` (`mod x;`, `pub mod x;`, `pub(crate) mod x;`).
fn declared_modules(lib_code: &str) -> BTreeSet<String> {
    lib_code
        .lines()
        .map(str::trim)
        .filter_map(|l| {
            let l = l
                .strip_prefix("pub(crate) ")
                .or(l.strip_prefix("pub "))
                .unwrap_or(l);
            l.strip_prefix("mod ")?
                .strip_suffix(';')
                .map(str::to_string)
        })
        .collect()
}

/// Names `lib.rs` re-exports at the crate root (`pub use m::{A, B};`): name -> module.
fn root_reexports(lib_code: &str) -> BTreeMap<String, String> {
    let mut map = BTreeMap::new();
    for l in lib_code.lines().map(str::trim) {
        let Some(path) = l.strip_prefix("pub use ").and_then(|p| p.strip_suffix(';')) else {
            continue;
        };
        let Some((module, names)) = path.split_once("::") else {
            continue;
        };
        for name in names.trim_matches(|c| c == '{' || c == '}').split(',') {
            let name = name.trim().rsplit("::").next().unwrap_or("").trim();
            if !name.is_empty() {
                map.insert(name.to_string(), module.to_string());
            }
        }
    }
    map
}

/// Top-level modules in the tree: `src/x.rs` (not lib.rs) and `src/x/mod.rs`.
fn tree_modules(src: &Path) -> BTreeSet<String> {
    let mut set = BTreeSet::new();
    for e in std::fs::read_dir(src).expect("read src/") {
        let p = e.expect("dir entry").path();
        let name = p
            .file_name()
            .and_then(|n| n.to_str())
            .unwrap_or("")
            .to_string();
        if p.is_dir() {
            if p.join("mod.rs").is_file() {
                set.insert(name);
            } else {
                assert!(
                    src.join(format!("{name}.rs")).is_file(),
                    "src/{name}/ has neither mod.rs nor a src/{name}.rs"
                );
            }
        } else if let Some(stem) = name.strip_suffix(".rs")
            && stem != "lib"
        {
            set.insert(stem.to_string());
        }
    }
    set
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).expect("read dir") {
        let p = e.expect("dir entry").path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// One import of a module by another: (from, to, "file:line").
type Edge = (String, String, String);

fn imports(src: &Path, reexports: &BTreeMap<String, String>) -> Vec<Edge> {
    let mut files = Vec::new();
    rust_files(src, &mut files);
    files.sort();
    let mut edges = Vec::new();
    for f in files {
        let rel = f.strip_prefix(src).expect("under src").to_path_buf();
        let rel_s = rel.to_string_lossy().replace('\\', "/");
        if rel_s == "lib.rs" || rel.file_name().is_some_and(|n| n == "tests.rs") {
            continue;
        }
        let top = rel_s.split('/').next().unwrap_or("");
        let top = top.strip_suffix(".rs").unwrap_or(top).to_string();
        let text = std::fs::read_to_string(&f).expect("read source");
        let code = blank_test_modules(&blank_non_code(&text));
        for (at, name) in crate_paths(&code) {
            let target = reexports.get(&name).cloned().unwrap_or(name);
            if target != top {
                let line = code[..at].matches('\n').count() + 1;
                edges.push((top.clone(), target, format!("src/{rel_s}:{line}")));
            }
        }
    }
    edges
}

/// A cycle in `graph` (module -> modules it imports), if any.
fn find_cycle(graph: &BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    fn visit(
        n: &str,
        graph: &BTreeMap<String, BTreeSet<String>>,
        state: &mut BTreeMap<String, u8>,
        stack: &mut Vec<String>,
    ) -> Option<Vec<String>> {
        state.insert(n.to_string(), 1);
        stack.push(n.to_string());
        for m in graph.get(n).into_iter().flatten() {
            match state.get(m.as_str()) {
                Some(1) => {
                    let i = stack.iter().position(|s| s == m).unwrap_or(0);
                    let mut cycle = stack[i..].to_vec();
                    cycle.push(m.clone());
                    return Some(cycle);
                }
                Some(_) => {}
                None => {
                    if let Some(c) = visit(m, graph, state, stack) {
                        return Some(c);
                    }
                }
            }
        }
        stack.pop();
        state.insert(n.to_string(), 2);
        None
    }
    let mut state = BTreeMap::new();
    for n in graph.keys() {
        if !state.contains_key(n.as_str())
            && let Some(c) = visit(n, graph, &mut state, &mut Vec::new())
        {
            return Some(c);
        }
    }
    None
}

#[test]
fn the_layer_table_lists_the_modules_of_the_tree() {
    let src = src_dir();
    let lib = std::fs::read_to_string(src.join("lib.rs")).expect("lib.rs");
    let table: BTreeSet<String> = layer_table(&lib).into_keys().collect();
    let declared = declared_modules(&blank_non_code(&lib));
    let tree = tree_modules(&src);
    assert!(!table.is_empty(), "no layer table in lib.rs's crate doc");
    assert_eq!(
        table, declared,
        "lib.rs's layer table vs its `mod` declarations"
    );
    assert_eq!(
        declared, tree,
        "lib.rs's `mod` declarations vs the files of src/"
    );
}

#[test]
fn no_module_imports_a_higher_layer_or_a_cycle() {
    let src = src_dir();
    let lib = std::fs::read_to_string(src.join("lib.rs")).expect("lib.rs");
    let table = layer_table(&lib);
    let reexports = root_reexports(&blank_non_code(&lib));
    let mut problems = Vec::new();
    let mut same_layer: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for (from, to, at) in imports(&src, &reexports) {
        match (table.get(&from), table.get(&to)) {
            (Some(&lf), Some(&lt)) if lt > lf => problems.push(format!(
                "{at}: `{from}` (layer {lf}) imports `{to}` (layer {lt}), a higher layer"
            )),
            (Some(&lf), Some(&lt)) => {
                if lf == lt {
                    same_layer.entry(from).or_default().insert(to);
                }
            }
            (None, _) => problems.push(format!("{at}: module `{from}` is not in the layer table")),
            (_, None) => problems.push(format!(
                "{at}: `crate::{to}` is neither a module of the layer table nor a root re-export"
            )),
        }
    }
    if let Some(cycle) = find_cycle(&same_layer) {
        problems.push(format!("import cycle: {}", cycle.join(" -> ")));
    }
    assert!(
        problems.is_empty(),
        "layering of rea-core:\n{}",
        problems.join("\n")
    );
}

/// The scanner on the cases it must get right: groups, nested groups, literals, comments,
/// test modules and lifetimes.
#[test]
fn the_scanner_finds_paths_in_code_only() {
    let text = r##"
use crate::{a::X, b::{Y, Z}, c};
use crate::d::W; // crate::commented
fn f<'x>(s: &'x str) -> char { let _ = "crate::in_string"; let _ = r#"crate::raw"#; '"' }
/* crate::block */ type T = crate::e::T;
#[cfg(test)]
mod tests { use crate::in_test; }
"##;
    let code = blank_test_modules(&blank_non_code(text));
    let names: Vec<String> = crate_paths(&code).into_iter().map(|(_, n)| n).collect();
    assert_eq!(names, ["a", "b", "c", "d", "e"]);
}
