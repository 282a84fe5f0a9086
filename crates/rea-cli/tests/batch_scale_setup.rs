//! `rea batch --scale-setup` (issue 20) on subject01 of ../shared/data (skipped with a visible
//! reason when absent): the flag's set-up scales every trial whose manifest row has no
//! `scale_setup`, a row's own set-up wins, and `--summarize` refuses the flag.
#![allow(clippy::unwrap_used)]

mod common;

use std::path::Path;

use common::{rea, shared_dir, stderr, temp_dir};

/// The sum of the `<mass>` values of an `.osim` text (its bodies' masses).
fn total_mass(osim: &Path) -> f64 {
    let text = std::fs::read_to_string(osim).unwrap();
    text.split("<mass>")
        .skip(1)
        .map(|s| {
            s.split("</mass>")
                .next()
                .unwrap()
                .trim()
                .parse::<f64>()
                .unwrap()
        })
        .sum()
}

#[test]
fn the_flag_scales_the_trials_without_a_scale_setup() {
    let Some(data) = shared_dir() else {
        return;
    };
    let d = temp_dir("batch-scale-flag");
    let f = |n: &str| data.join(n).display().to_string();
    // A second set-up: subject01's with 80 kg and its files by absolute path.
    let mut own = std::fs::read_to_string(data.join("subject01_Setup_Scale.xml")).unwrap();
    for name in [
        "gait2354_simbody.osim",
        "gait2354_Scale_MarkerSet.xml",
        "subject01_static.trc",
    ] {
        own = own.replace(&format!(" {name} "), &format!(" {} ", f(name)));
    }
    own = own.replace("72.60000000", "80");
    std::fs::write(d.join("own_Setup_Scale.xml"), own).unwrap();
    let trial = |name: &str, setup: &str| {
        format!(
            "{name},{},{setup},{},{},{},0.6,0.7,none\n",
            f("gait2354_simbody.osim"),
            f("subject01_walk1.trc"),
            f("subject01_walk1_grf.mot"),
            f("subject01_walk1_grf.xml")
        )
    };
    std::fs::write(
        d.join("study.csv"),
        format!(
            "trial,model,scale_setup,markers,grf,external_loads,start,end,optimize\n{}{}",
            trial("flag", ""),
            trial("own", "own_Setup_Scale.xml")
        ),
    )
    .unwrap();
    let out = d.join("out");
    let (study, setup) = (d.join("study.csv"), f("subject01_Setup_Scale.xml"));
    let o = rea(&[
        "batch",
        study.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--scale-setup",
        &setup,
        "--quiet",
    ]);
    assert!(matches!(o.status.code(), Some(0 | 4)), "{}", stderr(&o));
    let scaled = |t: &str| out.join(format!(".rea-batch/scaled/{t}/scaled_model.osim"));
    assert!((total_mass(&scaled("flag")) - 72.6).abs() <= 1e-9);
    assert!((total_mass(&scaled("own")) - 80.0).abs() <= 1e-9);
    let o = rea(&[
        "batch",
        "--summarize",
        out.to_str().unwrap(),
        "--scale-setup",
        &setup,
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--scale-setup"), "{}", stderr(&o));
}
