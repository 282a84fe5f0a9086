//! C3D reader: never panics on any bytes; whatever it accepts, the force-plate outputs and
//! the writer run without panicking, and what the writer writes reads back.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use rea_core::io::c3d::{WriteOptions, c3d_bytes, force_plate_outputs, parse_c3d};

fuzz_target!(|data: &[u8]| {
    let Ok(d) = parse_c3d(data, Path::new("fuzz.c3d")) else {
        return;
    };
    let _ = force_plate_outputs(&d);
    if let Ok(bytes) = c3d_bytes(&d, &WriteOptions::default()) {
        parse_c3d(&bytes, Path::new("fuzz.c3d")).expect("written C3D must read back");
    }
});
