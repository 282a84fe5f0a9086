//! URDF reader: never panics on any text (with and without markers); whatever model it
//! builds, the URDF writer runs without panicking and what it writes reads back with the
//! same coordinates.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use rea_core::io::urdf::{MarkerDef, model_from_urdf_str, model_to_urdf_string};
use rea_core::spatial::Vec3;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let g = Vec3::new(0.0, -9.81, 0.0);
    let p = Path::new("fuzz.urdf");
    let marker = [MarkerDef {
        name: "m".into(),
        parent: "base".into(),
        location: [0.0, 0.1, 0.0],
        weight: 1.0,
    }];
    let _ = model_from_urdf_str(text, p, g, &marker);
    let Ok(model) = model_from_urdf_str(text, p, g, &[]) else {
        return;
    };
    let Ok(written) = model_to_urdf_string(&model) else {
        return;
    };
    let back = model_from_urdf_str(&written, p, g, &[]).expect("a URDF rea wrote must read back");
    let coords = |m: &rea_core::model::Model| {
        m.coordinates
            .iter()
            .map(|c| c.name.clone())
            .collect::<Vec<_>>()
    };
    assert_eq!(coords(&back), coords(&model));
});
