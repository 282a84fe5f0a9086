//! `rea demo` and `rea run` end to end through the binary: the demo's own lab files, run
//! again from given coordinates (`--kinematics`, as from OpenSim's IK) with and without
//! markers; residuals vanish; missing motion input exits with code 2 and writes nothing.
#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};
use std::process::Command;

fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rea-cli-run-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn rea(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_rea"))
        .args(args)
        .output()
        .unwrap()
}

fn summary(out: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap()
}

fn max_residual_after(s: &serde_json::Value) -> f64 {
    ["FX", "FY", "FZ", "MX", "MY", "MZ"]
        .iter()
        .map(|c| s["residuals_after"][c]["max"].as_f64().unwrap().abs())
        .fold(0.0, f64::max)
}

#[test]
fn run_from_given_kinematics_with_and_without_markers() {
    let d = temp_dir("kin");
    let demo = d.join("demo");
    let o = rea(&["demo", "--out", demo.to_str().unwrap(), "--quiet"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let input = demo.join("input");
    let (trc, grf, xml) = (
        input.join("demo_walk.trc"),
        input.join("demo_walk_grf.mot"),
        input.join("demo_walk_grf.xml"),
    );
    // The demo's IK result (degrees, OpenSim layout) as the given kinematics.
    let ik = demo.join("standard/ik.mot");
    for (tag, with_markers) in [("kin-only", false), ("kin-markers", true)] {
        let out = d.join(tag);
        let mut args = vec![
            "run",
            "--kinematics",
            ik.to_str().unwrap(),
            "--grf",
            grf.to_str().unwrap(),
            "--external-loads",
            xml.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--quiet",
        ];
        if with_markers {
            args.extend(["--markers", trc.to_str().unwrap()]);
        }
        let o = rea(&args);
        assert!(
            o.status.success(),
            "{tag}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        let s = summary(&out);
        assert!(
            max_residual_after(&s) < 1e-6,
            "{tag}: {}",
            s["residuals_after"]
        );
        // Markers tracked only when given.
        assert_eq!(
            s["marker_error_rea"].is_object(),
            with_markers,
            "{tag}: {}",
            s["marker_error_rea"]
        );
    }
    // No motion at all: exit 2, nothing written.
    let out = d.join("none");
    let o = rea(&[
        "run",
        "--grf",
        grf.to_str().unwrap(),
        "--external-loads",
        xml.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--kinematics"));
    assert!(!out.exists());
    let _ = std::fs::remove_dir_all(&d);
}
