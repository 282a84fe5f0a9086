#![allow(clippy::unwrap_used)]

use std::path::Path;

use proptest::prelude::*;

use super::write::to_file_units;
use super::*;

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
    match parse(text) {
        Err(Error::Parse {
            path,
            line: l,
            column: c,
            msg,
        }) => {
            assert_eq!(path, Path::new("m.trc"));
            assert_eq!(l, line, "line in '{msg}'");
            if let Some(col) = column {
                assert_eq!(c, col, "column in '{msg}'");
            }
            assert!(msg.contains(needle), "'{msg}' should contain '{needle}'");
        }
        other => panic!("expected a parse error, got {other:?}"),
    }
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
    assert_parse_err(
        &GOOD.replace("\tB\t\t\tC", "\t\tB\t\tC"),
        4,
        Some(7),
        "names must be 3 fields apart",
    );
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
    assert_parse_err(&text, 5, Some(1), "coordinate labels line");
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
        let mut chars: Vec<char> = GOOD.chars().collect();
        for (pos, c) in edits {
            let n = chars.len();
            if n > 0 { chars[pos % n] = c; }
        }
        let s: String = chars.into_iter().collect();
        if let Ok(m) = parse(&s) {
            // Whatever the reader accepts, the writer writes and the reader reads back.
            let back = parse(&m.to_trc_string().unwrap()).unwrap();
            prop_assert!(same(&back.positions, &m.positions));
            let (mut b, mut a) = (back, m);
            b.positions.clear();
            a.positions.clear();
            prop_assert_eq!(b, a);
        }
        let cut_at = s.char_indices().nth(cut).map_or(s.len(), |(i, _)| i);
        let _ = parse(&s[..cut_at]);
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
