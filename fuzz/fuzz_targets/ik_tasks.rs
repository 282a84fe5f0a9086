//! IKTaskSet and IK set-up readers: never panic.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use rea_core::io::ik_tasks::{IkSetup, IkTaskSet};

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let _ = IkTaskSet::from_str(text, Path::new("fuzz.xml"));
    let _ = IkSetup::from_str(text, Path::new("fuzz.xml"));
});
