//! TRC reader: never panics; whatever it accepts, the writer writes (in the original units)
//! and the reader reads back identically (NaN equal to NaN).
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use rea_core::io::trc::Markers;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(m) = Markers::from_str(text, Path::new("fuzz.trc")) else {
        return;
    };
    let written = m
        .to_trc_string()
        .expect("markers the reader accepted must be writable");
    let mut back =
        Markers::from_str(&written, Path::new("fuzz.trc")).expect("written markers must read back");
    assert_eq!(back.positions.len(), m.positions.len());
    assert!(
        back.positions
            .iter()
            .zip(&m.positions)
            .all(|(a, b)| a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan()))
    );
    let mut m = m;
    back.positions.clear();
    m.positions.clear();
    assert_eq!(back, m);
});
