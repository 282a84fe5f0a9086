//! `.osim` reader: never panics on any text; whatever model it builds, the `.osim` writer
//! runs without panicking, and a model it writes reads back with the same coordinate names
//! and markers.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use rea_core::io::osim::{model_to_osim_string, osim_from_str};

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(o) = osim_from_str(text, Path::new("fuzz.osim")) else {
        return;
    };
    // Writing may refuse (names OpenSim rejects, functions it cannot hold), never panic.
    let Ok(written) = model_to_osim_string(&o.model) else {
        return;
    };
    let back =
        osim_from_str(&written, Path::new("fuzz.osim")).expect("a model rea wrote must read back");
    // Coordinates as a set: a joint written as a chain of CustomJoints (axes one
    // SpatialTransform cannot hold) reads back with its coordinates listed link by link.
    let names = |m: &rea_core::model::Model| {
        let mut c: Vec<String> = m.coordinates.iter().map(|c| c.name.clone()).collect();
        c.sort();
        (
            c,
            m.markers.iter().map(|c| c.name.clone()).collect::<Vec<_>>(),
        )
    };
    assert_eq!(names(&back.model), names(&o.model));
});
