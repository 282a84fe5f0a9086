//! ExternalLoads XML reader: never panics; whatever it accepts, the writer writes and the
//! reader reads back identically.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use rea_core::io::external_loads::ExternalLoads;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(l) = ExternalLoads::from_str(text, Path::new("fuzz.xml")) else {
        return;
    };
    let written = l
        .to_xml_string()
        .expect("loads the reader accepted must be writable");
    let back = ExternalLoads::from_str(&written, Path::new("fuzz.xml"))
        .expect("written loads must read back");
    assert_eq!(back, l);
});
