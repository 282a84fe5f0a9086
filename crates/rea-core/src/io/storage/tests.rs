#![allow(clippy::unwrap_used)]

use std::path::Path;

use proptest::prelude::*;

use super::*;
use crate::io::test_support::{assert_parse_error, char_prefix, mutated};

const GOOD: &str = "Coordinates\nversion=1\nnRows=3\nnColumns=3\ninDegrees=yes\n\
Units are S.I. units (second, meters, Newtons, ...)\nDataType=double\nendheader\n\
time\tknee\tpelvis_tx\n\
0.0\t10.5\t0.6\n\
0.01\t11.0\t0.61\n\
0.02\t12.0\t0.62\n";

fn parse(text: &str) -> Result<Table> {
    Table::from_str(text, Path::new("t.sto"))
}

/// Asserts `text` fails with a Parse error at `line` (and `column` unless None) whose
/// message contains `needle`.
fn assert_parse_err(text: &str, line: usize, column: Option<usize>, needle: &str) {
    assert_parse_error(parse(text), "t.sto", line, column, needle);
}

#[test]
fn reads_a_version_1_file() {
    let t = parse(GOOD).unwrap();
    assert_eq!(t.name, "Coordinates");
    assert_eq!(t.labels, vec!["knee", "pelvis_tx"]);
    assert_eq!(t.time, vec![0.0, 0.01, 0.02]);
    assert_eq!(t.n_rows(), 3);
    assert_eq!(t.n_cols(), 2);
    assert!(t.in_degrees);
    assert_eq!(t.column("knee").unwrap(), vec![10.5, 11.0, 12.0]);
    assert_eq!(t.row(1).unwrap(), &[11.0, 0.61]);
    assert_eq!(t.get(2, 1), Some(0.62));
    assert_eq!(t.get(3, 0), None);
    assert_eq!(
        t.metadata,
        vec![("DataType".to_string(), "double".to_string())]
    );
    let e = t.column("hip").unwrap_err().to_string();
    assert!(e.contains("hip") && e.contains("knee"), "{e}");
}

#[test]
fn reads_opensim4_variant_without_name_line() {
    let text = "inDegrees=no\nDataType=double\nversion=3\nOpenSimVersion=4.6-2026\nendheader\n\
                time\ta\tb\n0\t1.5\tnan\n0.1\t2.5\t9.999999999999999e-21\n";
    let t = parse(text).unwrap();
    assert_eq!(t.name, "");
    assert!(!t.in_degrees);
    assert!(t.get(0, 1).unwrap().is_nan());
    assert_eq!(t.get(1, 1), "9.999999999999999e-21".parse().ok());
    assert_eq!(
        t.metadata,
        vec![
            ("DataType".into(), "double".into()),
            ("OpenSimVersion".into(), "4.6-2026".into())
        ]
    );
}

#[test]
fn reads_whitespace_separated_crlf_and_trailing_tabs() {
    let text =
        "name\t\t\r\nnRows=2\t\t\r\nendheader\t\r\ntime  a  b\r\n 0  1  2 \r\n 1  3  4\r\n\r\n";
    let t = parse(text).unwrap();
    assert_eq!(t.name, "name");
    assert_eq!(t.data, vec![1.0, 2.0, 3.0, 4.0]);
}

#[test]
fn error_no_endheader() {
    assert_parse_err("Coordinates\nversion=1\nnRows=3\n", 4, None, "endheader");
    assert_parse_err("", 1, None, "endheader");
}

#[test]
fn error_no_labels_or_no_data() {
    assert_parse_err("x\nendheader\n\n", 2, None, "no column labels");
    assert_parse_err("x\nendheader\ntime\ta\n", 3, None, "no data rows");
}

#[test]
fn error_first_label_not_time() {
    assert_parse_err("x\nendheader\nframe\ta\n0\t1\n", 3, Some(1), "'time'");
}

#[test]
fn error_duplicate_and_empty_labels() {
    assert_parse_err(
        "x\nendheader\ntime\ta\tb\ta\n0\t1\t2\t3\n",
        3,
        Some(4),
        "duplicate column label 'a'",
    );
    assert_parse_err(
        "x\nendheader\ntime\ta\t\tb\n0\t1\t2\t3\n",
        3,
        Some(3),
        "empty column label",
    );
}

#[test]
fn error_wrong_field_count() {
    let text = GOOD.replace("0.01\t11.0\t0.61\n", "0.01\t11.0\n");
    assert_parse_err(
        &text,
        11,
        None,
        "expected 3 fields (time and 2 columns), got 2",
    );
}

#[test]
fn error_non_numeric_field() {
    let text = GOOD.replace("0.01\t11.0\t0.61\n", "0.01\t11.0\tabc\n");
    assert_parse_err(
        &text,
        11,
        Some(3),
        "column 'pelvis_tx'): expected a number, got 'abc'",
    );
}

#[test]
fn error_time_not_increasing() {
    let text = GOOD.replace("0.02\t12.0", "0.01\t12.0");
    assert_parse_err(&text, 12, Some(1), "not greater than");
    let text = GOOD.replace("0.02\t12.0", "nan\t12.0");
    assert_parse_err(&text, 12, Some(1), "finite");
}

/// nRows and nColumns were checked against the data ("nRows=4 but the file has 3 data
/// rows"), refusing files OpenSim 4.6 reads (its `Storage` and `TimeSeriesTable` take the
/// rows and labels that are there, checked in tests/python/test_io_opensim_oracle.py).
#[test]
fn regression_storage_header_counts_absent_or_wrong() {
    let want = parse(GOOD).unwrap();
    for text in [
        GOOD.replace("nRows=3", "nRows=4"),
        GOOD.replace("nColumns=3", "nColumns=24"),
        GOOD.replace("nRows=3", "nRows=three"),
        GOOD.replace("nRows=3\nnColumns=3\n", ""),
    ] {
        assert_eq!(parse(&text).unwrap(), want, "{text}");
    }
    let text = GOOD.replace("inDegrees=yes", "inDegrees=maybe");
    assert_parse_err(&text, 5, None, "inDegrees: expected yes or no");
}

/// The old header of BMClab's `grf_run.mot`: `name <path>`, `datacolumns`, `datarows`,
/// `range`, `endheader`, a blank line, labels padded with spaces, a trailing tab on every
/// line and no final newline. The trailing tab of the label line was an "empty column
/// label" before.
#[test]
fn regression_storage_old_header_padded_labels_trailing_tabs() {
    let text = "name H:\\OpenSim\\Running Data\\grf_run.mot\ndatacolumns 3\ndatarows 2\n\
                range 0 8.166667e-01\nendheader\n\n      time\t   a_vx\t    b\t\n\
                0.00000000\t   1.5\t  2.0\t\n  0.00333333\t 3.0\t 4.0\t";
    let t = parse(text).unwrap();
    assert_eq!(t.name, "H:\\OpenSim\\Running Data\\grf_run.mot");
    assert_eq!(t.labels, vec!["a_vx", "b"]);
    assert_eq!(t.time, vec![0.0, 0.00333333]);
    assert_eq!(t.data, vec![1.5, 2.0, 3.0, 4.0]);
    assert!(t.metadata.is_empty());
    // A trailing tab is not a missing value, but an empty field inside a row still is.
    assert_parse_err(
        &text.replace("\t 3.0\t", "\t\t"),
        9,
        Some(2),
        "field 2 (column 'a_vx'): expected a number, got ''",
    );
}

/// `endheader` in any case and blank lines before the labels and between the rows.
#[test]
fn endheader_any_case_and_blank_lines() {
    let want = parse(GOOD).unwrap();
    for text in [
        GOOD.replace("endheader", "EndHeader"),
        GOOD.replace("endheader", "ENDHEADER  "),
        GOOD.replace("endheader\n", "endheader\n\n\n"),
        GOOD.replace("\n0.01", "\n\n0.01"),
        GOOD.replace('\n', "\r\n"),
        GOOD.trim_end().to_string(),
    ] {
        assert_eq!(parse(&text).unwrap(), want, "{text:?}");
    }
}

#[test]
fn error_second_header() {
    // The layout of OpenSim 4.6 RRA's states file (two headers, the first with nRows=0).
    let text = "UNKNOWN\nversion=1\nnRows=0\nnColumns=1\ninDegrees=no\nendheader\ntime\n\
                endheader\ntime\ta\n0.75\t1\n";
    assert_parse_err(text, 8, Some(1), "second 'endheader'");
}

#[test]
fn write_read_round_trip_is_exact() {
    let mut t = parse(GOOD).unwrap();
    t.data[0] = 1.0 / 3.0;
    t.data[1] = -1e-300;
    t.data[2] = f64::NAN;
    let s = t.to_sto_string().unwrap();
    assert!(s.starts_with("Coordinates\nversion=1\nnRows=3\nnColumns=3\ninDegrees=yes\nDataType=double\nendheader\ntime\tknee\tpelvis_tx\n"), "{s}");
    let back = parse(&s).unwrap();
    assert_eq!(back.labels, t.labels);
    assert_eq!(back.time, t.time);
    assert_eq!(back.metadata, t.metadata);
    for (a, b) in back.data.iter().zip(&t.data) {
        assert!(a == b || (a.is_nan() && b.is_nan()), "{a} vs {b}");
    }
}

#[test]
fn writer_validates() {
    let e = Table::new(
        "x",
        vec!["a".into(), "a".into()],
        vec![0.0],
        vec![1.0, 2.0],
        false,
    );
    assert!(matches!(e, Err(Error::DuplicateName { .. })));
    let e = Table::new("x", vec!["a".into()], vec![0.0, 1.0], vec![1.0], false);
    assert!(matches!(e, Err(Error::ShapeMismatch { .. })));
    let e = Table::new("x", vec!["a".into()], vec![1.0, 0.0], vec![1.0, 2.0], false);
    assert!(matches!(e, Err(Error::InvalidValue { .. })));
    let e = Table::new("x", vec!["time".into()], vec![0.0], vec![1.0], false);
    assert!(matches!(e, Err(Error::InvalidValue { .. })));
    let mut t = Table::new("", vec!["a b".into()], vec![0.0], vec![1.0], false).unwrap();
    assert!(t.to_sto_string().unwrap().starts_with("table\n"));
    t.labels[0] = "a\tb".into();
    assert!(t.to_sto_string().is_err());
}

#[test]
fn degree_conversion_touches_only_flagged_columns() {
    let mut t = Table::new(
        "x",
        vec!["rot".into(), "tx".into()],
        vec![0.0],
        vec![std::f64::consts::PI, 0.5],
        false,
    )
    .unwrap();
    to_degrees_columns(&mut t, &[true, false]).unwrap();
    assert!(t.in_degrees);
    assert!((t.data[0] - 180.0).abs() < 1e-12);
    assert_eq!(t.data[1], 0.5);
    assert!(to_degrees_columns(&mut t, &[true, false]).is_err());
    assert!(to_radians_columns(&mut t, &[true]).is_err());
    to_radians_columns(&mut t, &[true, false]).unwrap();
    assert!(!t.in_degrees);
    assert!((t.data[0] - std::f64::consts::PI).abs() < 1e-15);
}

#[test]
fn write_goes_to_disk_atomically() {
    let dir = std::env::temp_dir().join(format!("rea-sto-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("t.sto");
    let t = parse(GOOD).unwrap();
    t.write(&p).unwrap();
    assert_eq!(Table::read(&p).unwrap(), t);
    let _ = std::fs::remove_dir_all(&dir);
}

/// Equal tables, NaN equal to NaN; an empty name is written as `table`.
fn same_table(a: &Table, b: &Table) -> bool {
    let name_b = if b.name.trim().is_empty() {
        "table"
    } else {
        b.name.trim()
    };
    a.name == name_b
        && a.labels == b.labels
        && a.time == b.time
        && a.in_degrees == b.in_degrees
        && a.metadata == b.metadata
        && a.data.len() == b.data.len()
        && a.data
            .iter()
            .zip(&b.data)
            .all(|(x, y)| x.to_bits() == y.to_bits() || (x.is_nan() && y.is_nan()))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn never_panics_on_random_text(s in "(?s)[a-zA-Z0-9=.+\\- \t\r\n]{0,300}") {
        let _ = parse(&s);
    }

    #[test]
    fn never_panics_on_random_unicode(s in any::<String>()) {
        let _ = parse(&s);
    }

    #[test]
    fn never_panics_on_mutated_file(edits in prop::collection::vec((0usize..400, any::<char>()), 1..8),
                                    cut in 0usize..400) {
        let s = mutated(GOOD, &edits);
        if let Ok(t) = parse(&s) {
            // Whatever the reader accepts, the writer writes and the reader reads back.
            let back = parse(&t.to_sto_string().unwrap()).unwrap();
            prop_assert!(same_table(&back, &t), "{:?}\n{:?}", back, t);
        }
        let _ = parse(char_prefix(&s, cut));
    }

    #[test]
    fn round_trip_random_values(values in prop::collection::vec(any::<f64>(), 6)) {
        let t = Table::new("r", vec!["a".into(), "b".into(), "c".into()], vec![0.0, 0.5], values, false).unwrap();
        let back = parse(&t.to_sto_string().unwrap()).unwrap();
        for (a, b) in back.data.iter().zip(&t.data) {
            prop_assert!(a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan()));
        }
    }
}
