#![allow(clippy::unwrap_used)]

use std::path::Path;

use proptest::prelude::*;

use super::write::to_file_units;
use super::*;
use crate::io::test_support::{assert_parse_error, char_prefix, mutated};

/// Three markers, three frames; frame 2 misses marker B (empty fields) and the row of
/// frame 3 stops before marker C (trailing missing), as Motion Analysis writes them.
const GOOD: &str = "PathFileType\t4\t(X/Y/Z)\tsynthetic.trc\n\
DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames\n\
100.00\t100.00\t3\t3\tmm\t100.00\t1\t3\n\
Frame#\tTime\tA\t\t\tB\t\t\tC\t\t\n\
\t\tX1\tY1\tZ1\tX2\tY2\tZ2\tX3\tY3\tZ3\n\
\n\
1\t0.00\t1.0\t2.0\t3.0\t10\t20\t30\t-1\t-2\t-3\t\n\
2\t0.01\t1.5\t2.5\t3.5\t\t\t\t-1\t-2\tNaN\n\
3\t0.02\t2.0\t3.0\t4.0\t11\t21\t31\n";

fn parse(text: &str) -> Result<Markers> {
    Markers::from_str(text, Path::new("m.trc"))
}

fn assert_parse_err(text: &str, line: usize, column: Option<usize>, needle: &str) {
    assert_parse_error(parse(text), "m.trc", line, column, needle);
}

fn same(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len()
        && a.iter()
            .zip(b)
            .all(|(x, y)| x.to_bits() == y.to_bits() || (x.is_nan() && y.is_nan()))
}

#[test]
fn reads_markers_in_metres_with_missing_values() {
    let m = parse(GOOD).unwrap();
    assert_eq!(m.names, vec!["A", "B", "C"]);
    assert_eq!(m.n_frames(), 3);
    assert_eq!(m.n_markers(), 3);
    assert_eq!(m.rate, 100.0);
    assert_eq!(m.original_units, "mm");
    assert_eq!(m.file_name, "synthetic.trc");
    assert_eq!(m.frame_numbers, vec![1, 2, 3]);
    assert_eq!(m.time, vec![0.0, 0.01, 0.02]);
    assert_eq!(m.position(0, 0), Some([0.001, 0.002, 0.003]));
    assert_eq!(m.position(0, 1), Some([0.01, 0.02, 0.03]));
    assert!(m.position(1, 1).unwrap().iter().all(|v| v.is_nan()));
    // C at frame 2 has Z = NaN: the whole marker is missing.
    assert!(m.position(1, 2).unwrap().iter().all(|v| v.is_nan()));
    assert!(m.position(2, 2).unwrap().iter().all(|v| v.is_nan()));
    assert_eq!(m.position(2, 1), Some([0.011, 0.021, 0.031]));
    assert_eq!(m.position(3, 0), None);
    assert_eq!(m.position(0, 3), None);
    assert_eq!(m.trajectory("A").unwrap().len(), 3);
    let e = m.marker_index("Z").unwrap_err().to_string();
    assert!(e.contains("unknown marker 'Z'"), "{e}");
}

#[test]
fn units_convert_to_metres() {
    for (u, scale) in [("m", 1.0), ("cm", 0.01), ("MM", 0.001)] {
        let text = GOOD.replace("\tmm\t", &format!("\t{u}\t"));
        let m = parse(&text).unwrap();
        assert!((m.position(0, 1).unwrap()[0] - 10.0 * scale).abs() < 1e-15);
    }
}

#[test]
fn error_unknown_units() {
    assert_parse_err(
        &GOOD.replace("\tmm\t", "\tinch\t"),
        3,
        Some(5),
        "Units: expected mm, cm or m, got 'inch'",
    );
}

#[test]
fn error_counts_disagree() {
    assert_parse_err(
        &GOOD.replace("\t3\t3\tmm", "\t3\t4\tmm"),
        3,
        Some(4),
        "NumMarkers=4 but line 4 names 3 markers",
    );
    assert_parse_err(
        &GOOD.replace("\t3\t3\tmm", "\t5\t3\tmm"),
        3,
        Some(3),
        "NumFrames=5 but the file has 3 data rows",
    );
}

#[test]
fn error_duplicate_and_misaligned_names() {
    assert_parse_err(
        &GOOD.replace("\tB\t\t\tC", "\tA\t\t\tC"),
        4,
        Some(6),
        "duplicate marker name 'A'",
    );
}

/// Names are not required to sit 3 tabs apart (OpenSim's reader drops empty fields):
/// before, a name padded with a different number of tabs was refused ("names must be 3
/// fields apart").
#[test]
fn regression_trc_names_padded_with_any_tabs() {
    let m = parse(&GOOD.replace("\tB\t\t\tC", "\t\tB\t\tC")).unwrap();
    assert_eq!(m.names, vec!["A", "B", "C"]);
    assert_eq!(m.position(0, 1), Some([0.01, 0.02, 0.03]));
}

#[test]
fn error_non_numeric_fields() {
    assert_parse_err(
        &GOOD.replace("1.5\t2.5", "1.5\tx2.5"),
        8,
        Some(4),
        "marker 'A' Y): expected a number",
    );
    assert_parse_err(&GOOD.replace("2\t0.01", "two\t0.01"), 8, Some(1), "Frame#");
    assert_parse_err(&GOOD.replace("2\t0.01", "2\tsoon"), 8, Some(2), "Time");
    assert_parse_err(
        &GOOD.replace("100.00\t100.00", "fast\t100.00"),
        3,
        Some(1),
        "DataRate",
    );
}

#[test]
fn error_too_many_fields() {
    assert_parse_err(
        &GOOD.replace("11\t21\t31\n", "11\t21\t31\t1\t2\t3\t4\n"),
        9,
        Some(12),
        "expected at most 11 fields",
    );
}

#[test]
fn error_time_not_increasing() {
    assert_parse_err(
        &GOOD.replace("3\t0.02", "3\t0.01"),
        9,
        Some(2),
        "not greater than",
    );
}

#[test]
fn error_truncated_files() {
    let lines: Vec<&str> = GOOD.lines().collect();
    for keep in 0..5 {
        let text = lines[..keep].join("\n");
        assert!(parse(&text).is_err(), "{keep} lines should fail");
    }
    let e = parse(&lines[..3].join("\n")).unwrap_err().to_string();
    assert!(
        e.contains("truncated") && e.contains("marker names line"),
        "{e}"
    );
    assert_parse_err(&lines[..6].join("\n"), 5, None, "no data rows");
    assert_parse_err("Frame#\tTime\n", 1, Some(1), "PathFileType");
    assert_parse_err(
        &GOOD.replace("DataRate\tCameraRate", "Rate\tCameraRate"),
        2,
        None,
        "no DataRate",
    );
}

#[test]
fn error_missing_coordinate_line() {
    let text = GOOD.replace("\t\tX1\tY1\tZ1\tX2\tY2\tZ2\tX3\tY3\tZ3\n", "");
    // Line 5 is then the blank line before the data, skipped; line 6 is a data row.
    assert_parse_err(&text, 6, Some(1), "coordinate labels line");
}

#[test]
fn write_read_round_trip_is_identical() {
    let m = parse(GOOD).unwrap();
    let s = m.to_trc_string().unwrap();
    let back = parse(&s).unwrap();
    assert_eq!(back.names, m.names);
    assert_eq!(back.time, m.time);
    assert_eq!(back.frame_numbers, m.frame_numbers);
    assert!(same(&back.positions, &m.positions));
    assert_eq!(back.original_units, "mm");
    assert_eq!(back.rate, m.rate);
    // Written as the layout OpenSim writes, missing markers as empty fields.
    assert!(
        s.starts_with("PathFileType\t4\t(X/Y/Z)\tsynthetic.trc\nDataRate\tCameraRate\tNumFrames"),
        "{s}"
    );
    assert!(
        s.contains("\n2\t0.01\t1.5\t2.5\t3.5\t\t\t\t\t\t\t\n"),
        "{s}"
    );
    // In metres, then back to mm.
    let in_m = parse(&m.to_trc_string_in("m").unwrap()).unwrap();
    assert_eq!(in_m.original_units, "m");
    assert!(same(&in_m.positions, &m.positions));
    assert!(m.to_trc_string_in("ft").is_err());
}

/// OpenSim 4.6's TRC reader drops the empty field after a row's last tab, so a row whose
/// last marker is missing was one field short for OpenSim ("Unexpected number of columns").
/// Rows now end in a tab, as OpenSim writes them.
#[test]
fn regression_trc_rows_end_in_tab_for_trailing_missing_markers() {
    let s = parse(GOOD).unwrap().to_trc_string().unwrap();
    for row in s.lines().skip(6) {
        assert!(row.ends_with('\t'), "{row:?}");
        assert_eq!(row.split('\t').count(), 2 + 3 * 3 + 1, "{row:?}");
    }
}

#[test]
fn writer_validates() {
    let mut m = parse(GOOD).unwrap();
    m.names[1] = "A".into();
    assert!(matches!(
        m.to_trc_string(),
        Err(Error::DuplicateName { .. })
    ));
    let mut m = parse(GOOD).unwrap();
    m.positions.pop();
    assert!(matches!(
        m.to_trc_string(),
        Err(Error::ShapeMismatch { .. })
    ));
    let mut m = parse(GOOD).unwrap();
    m.rate = 0.0;
    assert!(matches!(m.to_trc_string(), Err(Error::InvalidValue { .. })));
}

#[test]
fn file_unit_conversion_inverts_reading() {
    // Every value read from an mm file is written back to the same digits' float.
    for a in [617.24762, 0.1, 1055.27502, -88.90979, 1e-3, 123456.789] {
        let m = a / 1000.0;
        assert_eq!(to_file_units(m, 1000.0) / 1000.0, m, "{a}");
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn never_panics_on_random_text(s in "(?s)[a-zA-Z0-9#=./()+\\- \t\r\n]{0,300}") {
        let _ = parse(&s);
    }

    #[test]
    fn never_panics_on_random_unicode(s in any::<String>()) {
        let _ = parse(&s);
    }

    #[test]
    fn never_panics_on_mutated_file(edits in prop::collection::vec((0usize..600, any::<char>()), 1..8),
                                    cut in 0usize..600) {
        let s = mutated(GOOD, &edits);
        if let Ok(m) = parse(&s) {
            // Whatever the reader accepts, the writer writes and the reader reads back.
            let back = parse(&m.to_trc_string().unwrap()).unwrap();
            prop_assert!(same(&back.positions, &m.positions));
            let (mut b, mut a) = (back, m);
            b.positions.clear();
            a.positions.clear();
            prop_assert_eq!(b, a);
        }
        let _ = parse(char_prefix(&s, cut));
    }

    #[test]
    fn file_units_invert_reading_for_any_value(bits in any::<u64>(), unit in 0usize..3) {
        let per_metre = [1.0, 100.0, 1000.0][unit];
        let a = f64::from_bits(bits);
        prop_assume!(a.is_finite());
        let m = a / per_metre;
        prop_assert_eq!((to_file_units(m, per_metre) / per_metre).to_bits(), m.to_bits());
    }

    #[test]
    fn round_trip_random_positions(mm in prop::collection::vec(-1e4f64..1e4, 9),
                                   missing in prop::collection::vec(any::<bool>(), 3)) {
        let mut m = parse(GOOD).unwrap();
        for (i, v) in mm.iter().enumerate() {
            m.positions[i] = v / 1000.0;
        }
        for (k, miss) in missing.iter().enumerate() {
            if *miss {
                for c in 0..3 { m.positions[3 * k + c] = f64::NAN; }
            }
        }
        let back = parse(&m.to_trc_string().unwrap()).unwrap();
        prop_assert!(same(&back.positions, &m.positions));
    }
}

/// Issue 13 point 1: `PathFileType  4` (two spaces, then tabs) was refused at 1:1, and a
/// values line with doubled tabs gave "NumMarkers: expected an integer, got ''".
#[test]
fn regression_trc_header_spaces_and_doubled_tabs() {
    let text = GOOD
        .replace("PathFileType\t4\t", "PathFileType  4\t")
        .replace(
            "100.00\t100.00\t3\t3\tmm",
            "100.00\t\t100.00\t\t3\t\t3\t\tmm",
        );
    let m = parse(&text).unwrap();
    assert_eq!(m.file_name, "synthetic.trc");
    assert_eq!(m.names, vec!["A", "B", "C"]);
    assert_eq!(m.rate, 100.0);
}

/// What the header of a TRC file looks like, one choice per variant an exporter makes.
#[derive(Debug, Clone)]
struct HeaderStyle {
    /// Separator of line 1 (`"\t"`, `"  "`, `" \t"`).
    line1_sep: &'static str,
    /// Separator of lines 2 and 3 (`"\t"`, `"\t\t"`, `" "`, `"   "`).
    header_sep: &'static str,
    /// Trailing separator on lines 2 and 3.
    header_trailing: bool,
    /// Values padded with spaces (`NumFrames` as `       3`).
    padded_values: bool,
    /// How many of CameraRate, OrigDataRate, OrigDataStartFrame, OrigNumFrames are kept
    /// (0 = only the four required fields, 4 = all eight).
    optional_fields: usize,
    /// Tabs between two marker names (3 is the canonical layout).
    name_tabs: usize,
    /// A blank line between the names and the X1 Y1 Z1 line.
    blank_before_xyz: bool,
    /// Blank lines between the X1 Y1 Z1 line and the data (0, 1, 2).
    blank_after_xyz: usize,
    /// First `Frame#`.
    first_frame: i64,
    /// Rows end with a tab.
    row_trailing_tab: bool,
    crlf: bool,
    final_newline: bool,
    /// A file name on line 1 (with a space in it).
    file_name: Option<&'static str>,
}

/// Three markers A B C, three frames at 100 Hz: the content of `GOOD`, written in `style`.
fn trc_in_style(st: &HeaderStyle) -> String {
    let keys_all = [
        "DataRate",
        "CameraRate",
        "NumFrames",
        "NumMarkers",
        "Units",
        "OrigDataRate",
        "OrigDataStartFrame",
        "OrigNumFrames",
    ];
    let values_all = ["100.00", "100.00", "3", "3", "mm", "100.00", "1", "3"];
    let optional = [1usize, 5, 6, 7];
    let dropped: Vec<usize> = optional[st.optional_fields..].to_vec();
    let pad = |v: &str| {
        if st.padded_values {
            format!("{v:>8}")
        } else {
            v.to_string()
        }
    };
    let keys: Vec<String> = (0..8)
        .filter(|i| !dropped.contains(i))
        .map(|i| keys_all[i].to_string())
        .collect();
    let values: Vec<String> = (0..8)
        .filter(|i| !dropped.contains(i))
        .map(|i| pad(values_all[i]))
        .collect();
    let trail = if st.header_trailing {
        st.header_sep
    } else {
        ""
    };
    let tabs = "\t".repeat(st.name_tabs);
    let mut lines = vec![
        match st.file_name {
            Some(f) => format!("PathFileType{0}4{0}(X/Y/Z){0}{f}", st.line1_sep),
            None => format!("PathFileType{0}4{0}(X/Y/Z)", st.line1_sep),
        },
        format!("{}{trail}", keys.join(st.header_sep)),
        format!("{}{trail}", values.join(st.header_sep)),
        format!("Frame#\tTime\tA{tabs}B{tabs}C\t\t"),
    ];
    if st.blank_before_xyz {
        lines.push(String::new());
    }
    lines.push("\t\tX1\tY1\tZ1\tX2\tY2\tZ2\tX3\tY3\tZ3".into());
    lines.extend(std::iter::repeat_n(String::new(), st.blank_after_xyz));
    let t = if st.row_trailing_tab { "\t" } else { "" };
    let f = st.first_frame;
    lines.push(format!(
        "{f}\t0.00\t1.0\t2.0\t3.0\t10\t20\t30\t-1\t-2\t-3{t}"
    ));
    lines.push(format!(
        "{}\t0.01\t1.5\t2.5\t3.5\t\t\t\t-1\t-2\tNaN{t}",
        f + 1
    ));
    lines.push(format!("{}\t0.02\t2.0\t3.0\t4.0\t11\t21\t31{t}", f + 2));
    let eol = if st.crlf { "\r\n" } else { "\n" };
    let mut s = lines.join(eol);
    if st.final_newline {
        s.push_str(eol);
    }
    s
}

fn header_style() -> impl Strategy<Value = HeaderStyle> {
    (
        (
            prop::sample::select(vec!["\t", "  ", " \t", " "]),
            prop::sample::select(vec!["\t", "\t\t", " ", "   ", "\t \t"]),
            any::<bool>(),
            any::<bool>(),
            0usize..=4,
            1usize..=5,
        ),
        (
            any::<bool>(),
            0usize..=2,
            -5i64..2000,
            any::<bool>(),
            any::<bool>(),
            any::<bool>(),
            prop::sample::select(vec![
                None,
                Some("trial.trc"),
                Some("C:\\My Data\\run 3.trc"),
            ]),
        ),
    )
        .prop_map(
            |(
                (line1_sep, header_sep, header_trailing, padded_values, optional_fields, name_tabs),
                (
                    blank_before_xyz,
                    blank_after_xyz,
                    first_frame,
                    row_trailing_tab,
                    crlf,
                    final_newline,
                    file_name,
                ),
            )| HeaderStyle {
                line1_sep,
                header_sep,
                header_trailing,
                padded_values,
                optional_fields,
                name_tabs,
                blank_before_xyz,
                blank_after_xyz,
                first_frame,
                row_trailing_tab,
                crlf,
                final_newline,
                file_name,
            },
        )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    /// Every header variant gives the markers of `GOOD` (names, times, positions, rates),
    /// the file's frame numbers and file name.
    #[test]
    fn header_variants_read_as_the_canonical_file(st in header_style()) {
        let text = trc_in_style(&st);
        let want = parse(GOOD).unwrap();
        let m = parse(&text).map_err(|e| TestCaseError::fail(format!("{e}\n{text:?}")))?;
        prop_assert_eq!(&m.names, &want.names);
        prop_assert_eq!(&m.time, &want.time);
        prop_assert!(same(&m.positions, &want.positions));
        prop_assert_eq!(m.rate, 100.0);
        prop_assert_eq!(m.camera_rate, 100.0);
        prop_assert_eq!(m.orig_data_rate, 100.0);
        prop_assert_eq!(m.orig_num_frames, 3);
        prop_assert_eq!(m.orig_data_start_frame, 1);
        let f = st.first_frame;
        prop_assert_eq!(m.frame_numbers, vec![f, f + 1, f + 2]);
        prop_assert_eq!(m.file_name.as_str(), st.file_name.unwrap_or(""));
    }

    /// Broken files in any header style keep their precise errors.
    #[test]
    fn header_variants_keep_errors_for_broken_files(st in header_style()) {
        let text = trc_in_style(&st);
        let eol = if st.crlf { "\r\n" } else { "\n" };
        // NumMarkers says 4.
        let values_line = text.split(eol).nth(2).unwrap().to_string();
        let wrong = values_line.replacen('3', "4", 2).replacen('4', "3", 1);
        let e = parse(&text.replacen(&values_line, &wrong, 1)).unwrap_err().to_string();
        prop_assert!(e.contains("m.trc:3:") && e.contains("NumMarkers=4 but line 4 names 3 markers"), "{}", e);
        // A marker value that is not a number.
        let e = parse(&text.replacen("\t2.5\t", "\t2.5x\t", 1)).unwrap_err().to_string();
        prop_assert!(e.contains("marker 'A' Y): expected a number or an empty field, got '2.5x'"), "{}", e);
        // No X1 Y1 Z1 line.
        let e = parse(&text.replacen("\t\tX1\tY1\tZ1\tX2\tY2\tZ2\tX3\tY3\tZ3", "", 1)).unwrap_err().to_string();
        prop_assert!(e.contains("coordinate labels line") || e.contains("NumFrames"), "{}", e);
    }
}
