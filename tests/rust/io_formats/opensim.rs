//! OpenSim as an oracle for rea's writers: rea writes each format, OpenSim 4.6 reads it.
//!
//! Runs only when `REA_OPENSIM_PYTHON` names a Python with the `opensim` package, e.g.
//! `REA_OPENSIM_PYTHON=/work/main/.venv/bin/python cargo test -p rea-core --test io_formats`;
//! otherwise it says so and returns.

use std::collections::HashMap;
use std::process::Command;

use rea_core::io::external_loads::ExternalLoads;
use rea_core::io::marker_set;
use rea_core::io::storage::Table;
use rea_core::io::trc::Markers;

use super::{close, shared_dir, temp_dir};

const SCRIPT: &str = r#"
import math, sys
import opensim as osim
osim.Logger.setLevelString("Off")
d = sys.argv[1]
t = osim.TimeSeriesTable(d + "/ik.mot")
print("sto_rows", t.getNumRows()); print("sto_cols", t.getNumColumns())
print("sto_cell", repr(t.getRowAtIndex(72)[22]))
print("sto_label", t.getColumnLabels()[9])
print("sto_in_degrees", int(osim.Storage(d + "/ik.mot").isInDegrees()))
m = osim.TimeSeriesTableVec3(d + "/walk1.trc")
print("trc_rows", m.getNumRows()); print("trc_cols", m.getNumColumns())
print("trc_units", m.getTableMetaDataAsString("Units"))
print("trc_first_x", repr(m.getRowAtIndex(0)[0][0]))
print("trc_last_label", m.getColumnLabels()[m.getNumColumns() - 1])
g = osim.TimeSeriesTableVec3(d + "/gaps.trc")
print("gaps_nan", int(math.isnan(g.getRowAtIndex(1)[1][0])))
print("gaps_value", repr(g.getRowAtIndex(1)[0][2]))
l = osim.ExternalLoads(d + "/loads.xml", True)
print("loads_n", l.getSize()); print("loads_datafile", l.getDataFileName())
print("loads_right_force", l.get(0).getForceIdentifier())
print("loads_left_body", l.get(1).get_applied_to_body())
ms = osim.MarkerSet(d + "/markers.xml")
print("ms_n", ms.getSize()); print("ms_parent", ms.get(0).getParentFrameName())
print("ms_loc_y", repr(ms.get(38).get_location()[1]))
"#;

#[test]
fn opensim_reads_what_rea_writes() {
    let Some(python) = std::env::var_os("REA_OPENSIM_PYTHON") else {
        eprintln!(
            "SKIPPED: set REA_OPENSIM_PYTHON to a Python with `opensim` to cross-check writers"
        );
        return;
    };
    let Some(dir) = shared_dir() else { return };
    let tmp = temp_dir("opensim");
    let mut ik = Table::read(&dir.join("subject01_walk1_ik.mot")).unwrap();
    // Extra header lines as OpenSim 4 writes them must not disturb OpenSim 3/4 readers.
    ik.metadata.push(("DataType".into(), "double".into()));
    ik.metadata.push(("OpenSimVersion".into(), "4.6".into()));
    ik.write(&tmp.join("ik.mot")).unwrap();
    let walk = Markers::read(&dir.join("subject01_walk1.trc")).unwrap();
    walk.write(&tmp.join("walk1.trc")).unwrap();
    // Two frames of two markers, the second marker missing in frame 2.
    let gaps = Markers {
        names: vec!["A".into(), "B".into()],
        rate: 100.0,
        camera_rate: 100.0,
        time: vec![0.0, 0.01],
        frame_numbers: vec![1, 2],
        positions: vec![
            0.1,
            0.2,
            0.3,
            0.4,
            0.5,
            0.6,
            0.7,
            0.8,
            0.9,
            f64::NAN,
            f64::NAN,
            f64::NAN,
        ],
        original_units: "mm".into(),
        orig_data_rate: 100.0,
        orig_data_start_frame: 1,
        orig_num_frames: 2,
        file_name: "gaps.trc".into(),
    };
    gaps.write(&tmp.join("gaps.trc")).unwrap();
    let loads = ExternalLoads::read(&dir.join("subject01_walk1_grf.xml")).unwrap();
    loads.write(&tmp.join("loads.xml")).unwrap();
    let markers = marker_set::read(&dir.join("subject01_simbody.osim")).unwrap();
    marker_set::write(&tmp.join("markers.xml"), &markers).unwrap();

    let out = Command::new(python)
        .arg("-c")
        .arg(SCRIPT)
        .arg(&tmp)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "OpenSim failed:\n{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let facts: HashMap<&str, &str> = stdout.lines().filter_map(|l| l.split_once(' ')).collect();
    let num = |k: &str| facts[k].parse::<f64>().unwrap();
    assert_eq!(facts["sto_rows"], "73");
    assert_eq!(facts["sto_cols"], "23");
    assert_eq!(facts["sto_label"], ik.labels[9]);
    assert_eq!(
        num("sto_cell"),
        ik.get(72, 22).unwrap(),
        "exact: shortest round-trip digits"
    );
    assert_eq!(facts["sto_in_degrees"], "1");
    assert_eq!(facts["trc_rows"], "151");
    assert_eq!(facts["trc_cols"], "41");
    assert_eq!(facts["trc_units"], "mm");
    assert!(close(num("trc_first_x"), 617.24762));
    assert_eq!(facts["trc_last_label"], "Top.Head");
    assert_eq!(facts["gaps_nan"], "1", "empty fields read as NaN");
    assert!(close(num("gaps_value"), 900.0));
    assert_eq!(facts["loads_n"], "2");
    assert_eq!(facts["loads_datafile"], "subject01_walk1_grf.mot");
    assert_eq!(facts["loads_right_force"], "ground_force_v");
    assert_eq!(facts["loads_left_body"], "calcn_l");
    assert_eq!(facts["ms_n"], "39");
    assert_eq!(facts["ms_parent"], "/bodyset/torso");
    assert!(close(num("ms_loc_y"), 0.00906907));
    let _ = std::fs::remove_dir_all(&tmp);
}
