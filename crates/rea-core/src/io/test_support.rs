//! Test support shared by the formats' `tests.rs`: the checks of a parse error's place and
//! message, and the inputs of the readers' never-panic properties (a good file with some
//! characters replaced, and a prefix of it).

use std::fmt::Debug;
use std::path::Path;

use crate::error::{Error, Result};

/// Asserts that `parsed` (a reader's result for the file `path`) is a Parse error at
/// `line` (and `column` unless None) whose message contains `needle`.
pub(crate) fn assert_parse_error<T: Debug>(
    parsed: Result<T>,
    path: &str,
    line: usize,
    column: Option<usize>,
    needle: &str,
) {
    match parsed {
        Err(Error::Parse {
            path: p,
            line: l,
            column: c,
            msg,
        }) => {
            assert_eq!(p, Path::new(path));
            assert_eq!(l, line, "line in '{msg}'");
            if let Some(col) = column {
                assert_eq!(c, col, "column in '{msg}'");
            }
            assert!(msg.contains(needle), "'{msg}' should contain '{needle}'");
        }
        other => panic!("expected a parse error, got {other:?}"),
    }
}

/// `good` with, for each `(pos, c)` of `edits` in turn, the character at `pos % len`
/// replaced by `c` (`good` itself when empty).
pub(crate) fn mutated(good: &str, edits: &[(usize, char)]) -> String {
    let mut chars: Vec<char> = good.chars().collect();
    for &(pos, c) in edits {
        let n = chars.len();
        if n > 0 {
            chars[pos % n] = c;
        }
    }
    chars.into_iter().collect()
}

/// The first `n` characters of `s` (all of it when it is shorter).
pub(crate) fn char_prefix(s: &str, n: usize) -> &str {
    let cut_at = s.char_indices().nth(n).map_or(s.len(), |(i, _)| i);
    &s[..cut_at]
}
