//! `rea convert`: a C3D written by rea-core becomes TRC, GRF .mot and ExternalLoads that
//! rea-core's OpenSim readers accept and combine; bad input exits with code 2.
#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};
use std::process::Command;

use rea_core::io::c3d::{Analogs, C3dData, ForcePlate, write_c3d};
use rea_core::io::external_loads::{ExternalLoads, contacts_from_table};
use rea_core::io::storage::Table;
use rea_core::io::trc::Markers;

fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rea-cli-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// 10 frames at 100 Hz of 2 markers, one type-2 plate at 200 Hz pressing 500 N at its centre.
fn trial(path: &Path) {
    let nf = 10;
    let markers = Markers {
        names: vec!["A".into(), "B".into()],
        rate: 100.0,
        camera_rate: 100.0,
        time: (0..nf).map(|i| i as f64 / 100.0).collect(),
        frame_numbers: (1..=nf as i64).collect(),
        positions: (0..nf * 6).map(|i| 0.001 * i as f64).collect(),
        original_units: "mm".into(),
        orig_data_rate: 100.0,
        orig_data_start_frame: 1,
        orig_num_frames: nf as i64,
        file_name: String::new(),
    };
    let ns = 2 * nf;
    let mut data = Vec::new();
    for i in 0..ns {
        let fz = if i >= 5 { -500.0 } else { 0.0 };
        // Fx Fy Fz (N), Mx My Mz (N mm); sensor origin at the surface centre: COP there.
        data.extend([10.0, 0.0, fz, 0.0, 0.0, 0.0]);
    }
    let d = C3dData {
        markers,
        residuals: Vec::new(),
        analog: Analogs {
            labels: ["Fx", "Fy", "Fz", "Mx", "My", "Mz"]
                .map(String::from)
                .to_vec(),
            units: ["N", "N", "N", "Nmm", "Nmm", "Nmm"]
                .map(String::from)
                .to_vec(),
            descriptions: Vec::new(),
            rate: 200.0,
            time: (0..ns).map(|i| i as f64 / 200.0).collect(),
            data,
        },
        force_plates: vec![ForcePlate {
            plate_type: 2,
            corners: [
                [0.2, -0.3, 0.0],
                [-0.2, -0.3, 0.0],
                [-0.2, 0.3, 0.0],
                [0.2, 0.3, 0.0],
            ],
            origin: [0.0, 0.0, 0.0],
            channels: (0..6).collect(),
            cal_matrix: None,
            cop_poly: None,
        }],
        events: Vec::new(),
    };
    write_c3d(path, &d).unwrap();
}

fn rea(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_rea"))
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn convert_writes_files_that_read_back_and_combine() {
    let dir = temp_dir("convert");
    let c3d = dir.join("t.c3d");
    trial(&c3d);
    let (trc, mot, xml) = (
        dir.join("t.trc"),
        dir.join("t_grf.mot"),
        dir.join("t_grf.xml"),
    );
    let out = rea(&[
        "convert",
        c3d.to_str().unwrap(),
        "--markers",
        trc.to_str().unwrap(),
        "--grf",
        mot.to_str().unwrap(),
        "--external-loads",
        xml.to_str().unwrap(),
        "--assign",
        "1=calcn_r",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let m = Markers::read(&trc).unwrap();
    assert_eq!(m.names, ["A", "B"]);
    assert_eq!(m.original_units, "mm");
    assert!((m.positions[4] - 0.004).abs() < 1e-9);
    let table = Table::read(&mot).unwrap();
    assert_eq!(table.n_rows(), 20);
    let loads = ExternalLoads::read(&xml).unwrap();
    assert_eq!(loads.datafile.as_deref(), Some("t_grf.mot"));
    assert_eq!(loads.forces[0].applied_to_body, "calcn_r");
    let contacts = contacts_from_table(&loads, &table).unwrap();
    let c = contacts.contact("plate1").unwrap();
    // Plate z points down (corners numbered clockwise from above): Fz -500 N is 500 N up.
    assert!((c.force[10][2] - 500.0).abs() < 1e-3);
    assert!((c.force[10][0] - 10.0).abs() < 1e-4);
    assert!(c.point[10].iter().all(|v| v.abs() < 1e-9));
    assert!(
        c.force[0].iter().all(|v| *v == 0.0),
        "unloaded samples are zero"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn convert_exits_2_on_bad_input() {
    let dir = temp_dir("convert-bad");
    let c3d = dir.join("t.c3d");
    trial(&c3d);
    let bytes = std::fs::read(&c3d).unwrap();
    let cut = dir.join("cut.c3d");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let trc = dir.join("x.trc");
    for args in [
        vec![
            "convert",
            cut.to_str().unwrap(),
            "--markers",
            trc.to_str().unwrap(),
        ],
        vec!["convert", c3d.to_str().unwrap()],
        vec![
            "convert",
            c3d.to_str().unwrap(),
            "--external-loads",
            "x.xml",
        ],
        vec![
            "convert",
            dir.join("missing.c3d").to_str().unwrap(),
            "--markers",
            "x.trc",
        ],
    ] {
        let out = rea(&args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        assert!(String::from_utf8_lossy(&out.stderr).starts_with("rea: error: "));
    }
    let out = rea(&[
        "convert",
        cut.to_str().unwrap(),
        "--markers",
        trc.to_str().unwrap(),
    ]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("truncated"));
    assert!(!trc.exists(), "nothing is written on failure");
    std::fs::remove_dir_all(&dir).ok();
}
