//! Small helpers shared by the line-oriented text readers (`storage`, `trc`): line numbering,
//! field splitting and number parsing and formatting. Private to `io`.

/// Lines of `text` with their 1-based line numbers; a leading byte-order mark (files saved by
/// Windows editors) and a trailing `\r` on each line (CRLF files) are removed.
pub(crate) fn numbered_lines(text: &str) -> impl Iterator<Item = (usize, &str)> {
    text.trim_start_matches('\u{feff}')
        .split('\n')
        .enumerate()
        .map(|(i, l)| (i + 1, l.strip_suffix('\r').unwrap_or(l)))
}

/// Splits a trimmed line into fields: on tabs when the line has a tab (each field trimmed,
/// empty fields kept), otherwise on runs of whitespace.
pub(crate) fn split_fields(line: &str) -> Vec<&str> {
    if line.contains('\t') {
        line.split('\t').map(str::trim).collect()
    } else {
        line.split_whitespace().collect()
    }
}

/// Parses a decimal number as written by OpenSim, Motion Analysis and C `printf`: anything
/// Rust's `f64::from_str` accepts (including `nan`, `NaN`, `inf`), plus the Windows C runtime
/// spellings of NaN (`-nan(ind)`, `1.#QNAN`, `-1.#IND`). Returns `None` for anything else.
pub(crate) fn parse_number(s: &str) -> Option<f64> {
    if let Ok(v) = s.parse::<f64>() {
        return Some(v);
    }
    let lower = s.to_ascii_lowercase();
    let body = lower.trim_start_matches(['-', '+']);
    if body.starts_with("nan(") || body.starts_with("1.#qnan") || body.starts_with("1.#ind") {
        return Some(f64::NAN);
    }
    None
}

/// Formats `v` so that parsing the text gives back exactly `v` (shortest round-trip digits),
/// plain decimal for magnitudes in [1e-5, 1e16) and scientific notation otherwise, so that
/// tiny and huge numbers stay short. `NaN`, `inf` and `-inf` are written as such (OpenSim
/// and C `strtod` read them).
pub(crate) fn format_number(v: f64) -> String {
    let a = v.abs();
    if v == 0.0 || !v.is_finite() || (1e-5..1e16).contains(&a) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// Shortens a field for an error message (user files can hold anything).
pub(crate) fn snippet(s: &str) -> String {
    const MAX: usize = 40;
    if s.chars().count() <= MAX {
        s.to_string()
    } else {
        let mut t: String = s.chars().take(MAX).collect();
        t.push_str("...");
        t
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn numbers_parse_in_common_spellings() {
        assert_eq!(parse_number("1.5"), Some(1.5));
        assert_eq!(parse_number("-2e-3"), Some(-2e-3));
        assert!(parse_number("nan").is_some_and(f64::is_nan));
        assert!(parse_number("NaN").is_some_and(f64::is_nan));
        assert!(parse_number("-nan(ind)").is_some_and(f64::is_nan));
        assert!(parse_number("1.#QNAN").is_some_and(f64::is_nan));
        assert_eq!(parse_number("inf"), Some(f64::INFINITY));
        assert_eq!(parse_number("abc"), None);
        assert_eq!(parse_number(""), None);
    }

    #[test]
    fn formatting_round_trips() {
        for v in [
            0.0,
            -0.0,
            1.0,
            0.1,
            1.0 / 3.0,
            1e-20,
            1e-20_f64.next_down(),
            1e300,
            -123456.789,
            f64::MIN_POSITIVE,
            f64::MAX,
            5e-324,
        ] {
            let s = format_number(v);
            assert_eq!(parse_number(&s), Some(v), "{v} -> {s}");
        }
        assert_eq!(format_number(0.5), "0.5");
        assert_eq!(format_number(1e-20), "1e-20");
        assert!(parse_number(&format_number(f64::NAN)).is_some_and(f64::is_nan));
    }

    #[test]
    fn lines_are_numbered_from_one_and_lose_cr() {
        let v: Vec<_> = numbered_lines("a\r\nb\nc").collect();
        assert_eq!(v, vec![(1, "a"), (2, "b"), (3, "c")]);
    }

    #[test]
    fn fields_split_on_tabs_or_whitespace() {
        assert_eq!(split_fields("a\t\tb "), vec!["a", "", "b"]);
        assert_eq!(split_fields("  a   b c"), vec!["a", "b", "c"]);
    }
}
