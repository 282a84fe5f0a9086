//! MarkerSet XML reader: never panics; whatever it accepts, the writer writes (OpenSim 4
//! form) and the reader reads back identically.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use rea_core::io::marker_set;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(m) = marker_set::parse_marker_set_str(text, Path::new("fuzz.xml")) else {
        return;
    };
    let written =
        marker_set::to_xml_string(&m).expect("markers the reader accepted must be writable");
    let back = marker_set::parse_marker_set_str(&written, Path::new("fuzz.xml"))
        .expect("written markers must read back");
    assert_eq!(back, m);
});
