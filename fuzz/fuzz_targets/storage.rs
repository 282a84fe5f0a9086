//! Storage (.sto/.mot) reader: never panics; whatever it accepts, the writer writes and the
//! reader reads back identically (NaN equal to NaN; an empty name is written as `table`).
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use rea_core::io::storage::Table;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(t) = Table::from_str(text, Path::new("fuzz.sto")) else {
        return;
    };
    let written = t
        .to_sto_string()
        .expect("a table the reader accepted must be writable");
    let back =
        Table::from_str(&written, Path::new("fuzz.sto")).expect("written table must read back");
    let name = if t.name.trim().is_empty() {
        "table"
    } else {
        t.name.trim()
    };
    assert_eq!(back.name, name);
    assert_eq!(back.labels, t.labels);
    assert_eq!(back.time, t.time);
    assert_eq!(back.metadata, t.metadata);
    assert_eq!(back.in_degrees, t.in_degrees);
    assert!(
        back.data
            .iter()
            .zip(&t.data)
            .all(|(a, b)| a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan()))
    );
});
