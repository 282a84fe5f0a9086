#![allow(clippy::unwrap_used)]

use std::path::Path;

use proptest::prelude::*;

use super::*;
use crate::io::test_support::{char_prefix, mutated};

const GOOD: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<OpenSimDocument Version="20302">
	<ExternalLoads name="Ex2">
		<objects>
			<ExternalForce name="right">
				<isDisabled> false </isDisabled>
				<!--Name of the body the force is applied to.-->
				<applied_to_body> calcn_r </applied_to_body>
				<force_expressed_in_body> ground </force_expressed_in_body>
				<point_expressed_in_body> ground </point_expressed_in_body>
				<force_identifier> ground_force_v </force_identifier>
				<point_identifier> ground_force_p </point_identifier>
				<torque_identifier> ground_torque_ </torque_identifier>
				<data_source_name> Unassigned </data_source_name>
			</ExternalForce>
			<ExternalForce name="left">
				<appliesForce>true</appliesForce>
				<applied_to_body>calcn_l</applied_to_body>
				<force_identifier>1_ground_force_v</force_identifier>
				<point_identifier>1_ground_force_p</point_identifier>
			</ExternalForce>
			<ExternalForce name="off">
				<isDisabled>true</isDisabled>
				<applied_to_body>torso</applied_to_body>
				<force_expressed_in_body>torso</force_expressed_in_body>
			</ExternalForce>
		</objects>
		<groups/>
		<datafile> subject01_walk1_grf.mot </datafile>
		<external_loads_model_kinematics_file> ik.mot </external_loads_model_kinematics_file>
		<lowpass_cutoff_frequency_for_load_kinematics> 6 </lowpass_cutoff_frequency_for_load_kinematics>
	</ExternalLoads>
</OpenSimDocument>
"#;

const PATH_RIGHT: &str =
    "/OpenSimDocument/ExternalLoads[@name='Ex2']/objects/ExternalForce[@name='right']";

fn parse(text: &str) -> Result<ExternalLoads> {
    ExternalLoads::from_str(text, Path::new("grf.xml"))
}

fn assert_xml_err(text: &str, element: &str, needle: &str) {
    match parse(text) {
        Err(Error::Xml {
            path,
            element: e,
            msg,
        }) => {
            assert_eq!(path, Path::new("grf.xml"));
            assert_eq!(e, element, "element path for '{msg}'");
            assert!(msg.contains(needle), "'{msg}' should contain '{needle}'");
        }
        other => panic!("expected an XML error, got {other:?}"),
    }
}

fn grf_table() -> Table {
    let labels = [
        "ground_force_vx",
        "ground_force_vy",
        "ground_force_vz",
        "ground_force_px",
        "ground_force_py",
        "ground_force_pz",
        "1_ground_force_vx",
        "1_ground_force_vy",
        "1_ground_force_vz",
        "1_ground_force_px",
        "1_ground_force_py",
        "1_ground_force_pz",
        "ground_torque_x",
        "ground_torque_y",
        "ground_torque_z",
    ];
    let labels: Vec<String> = labels.iter().map(|s| s.to_string()).collect();
    let n = labels.len();
    let data: Vec<f64> = (0..2 * n).map(|k| k as f64).collect();
    Table::new("grf", labels, vec![0.0, 0.1], data, false).unwrap()
}

#[test]
fn reads_opensim3_and_4_fields() {
    let l = parse(GOOD).unwrap();
    assert_eq!(l.name, "Ex2");
    assert_eq!(l.forces.len(), 3);
    let r = &l.forces[0];
    assert_eq!(r.name, "right");
    assert!(r.applies_force);
    assert_eq!(r.applied_to_body, "calcn_r");
    assert_eq!(r.force_expressed_in_body, "ground");
    assert_eq!(r.force_identifier.as_deref(), Some("ground_force_v"));
    assert_eq!(r.point_identifier.as_deref(), Some("ground_force_p"));
    assert_eq!(r.torque_identifier.as_deref(), Some("ground_torque_"));
    assert_eq!(r.data_source_name, None);
    let left = &l.forces[1];
    assert!(left.applies_force);
    assert_eq!(left.point_expressed_in_body, "ground");
    assert_eq!(left.torque_identifier, None);
    assert!(!l.forces[2].applies_force);
    assert_eq!(l.datafile.as_deref(), Some("subject01_walk1_grf.mot"));
    assert_eq!(
        l.external_loads_model_kinematics_file.as_deref(),
        Some("ik.mot")
    );
    assert_eq!(l.lowpass_cutoff_frequency_for_load_kinematics, Some(6.0));
}

#[test]
fn error_paths_name_the_element() {
    assert_xml_err(
        &GOOD.replace("<applied_to_body> calcn_r </applied_to_body>", ""),
        &format!("{PATH_RIGHT}/applied_to_body"),
        "missing",
    );
    assert_xml_err(
        &GOOD.replace(
            "<isDisabled> false </isDisabled>",
            "<isDisabled>nope</isDisabled>",
        ),
        &format!("{PATH_RIGHT}/isDisabled"),
        "expected true or false",
    );
    assert_xml_err(
        &GOOD.replace("name=\"left\"", "name=\"right\""),
        PATH_RIGHT,
        "duplicate ExternalForce name 'right'",
    );
    assert_xml_err(
        &GOOD.replace("name=\"left\"", ""),
        "/OpenSimDocument/ExternalLoads[@name='Ex2']/objects/ExternalForce",
        "name attribute",
    );
    assert_xml_err(
        &GOOD.replace("> 6 </lowpass", "> six </lowpass"),
        "/OpenSimDocument/ExternalLoads[@name='Ex2']/lowpass_cutoff_frequency_for_load_kinematics",
        "expected a number",
    );
    assert_xml_err(
        "<OpenSimDocument/>",
        "/OpenSimDocument",
        "no <ExternalLoads>",
    );
}

#[test]
fn error_malformed_xml_has_line() {
    match parse(&GOOD.replace("</objects>", "</object>")) {
        Err(Error::Parse { line, .. }) => assert_eq!(line, 27),
        other => panic!("{other:?}"),
    }
}

#[test]
fn contacts_take_xyz_columns() {
    let l = parse(GOOD).unwrap();
    let t = grf_table();
    let c = contacts_from_table(&l, &t).unwrap();
    assert_eq!(c.n_frames(), 2);
    assert_eq!(c.contacts.len(), 2, "the disabled force is skipped");
    let r = c.contact("right").unwrap();
    assert_eq!(r.segment, "calcn_r");
    // Row 1 holds 15..29; ground_force_v{x,y,z} are columns 0..2, torque 12..14.
    assert_eq!(&r.force[1], &[15.0, 16.0, 17.0]);
    assert_eq!(&r.point[0], &[3.0, 4.0, 5.0]);
    assert_eq!(&r.moment[1], &[27.0, 28.0, 29.0]);
    let left = c.contact("left").unwrap();
    assert_eq!(&left.force[0], &[6.0, 7.0, 8.0]);
    assert_eq!(
        left.moment,
        vec![[0.0; 3]; 2],
        "no torque identifier: zero torque"
    );
    assert!(c.contact("off").is_err());
}

#[test]
fn contacts_errors_name_the_force() {
    let t = grf_table();
    let mut l = parse(GOOD).unwrap();
    l.forces[1].force_identifier = Some("2_ground_force_v".into());
    let e = contacts_from_table(&l, &t).unwrap_err().to_string();
    assert!(
        e.contains("2_ground_force_vx") && e.contains("ExternalForce 'left'"),
        "{e}"
    );

    let mut l = parse(GOOD).unwrap();
    l.forces[0].force_expressed_in_body = "calcn_r".into();
    let e = contacts_from_table(&l, &t).unwrap_err();
    assert!(
        matches!(&e, Error::Unsupported { what } if what.contains("'right'") && what.contains("calcn_r")),
        "{e}"
    );

    let mut l = parse(GOOD).unwrap();
    l.forces[1].point_expressed_in_body = "calcn_l".into();
    assert!(matches!(
        contacts_from_table(&l, &t),
        Err(Error::Unsupported { .. })
    ));

    let mut l = parse(GOOD).unwrap();
    l.forces[1].point_identifier = None;
    let e = contacts_from_table(&l, &t).unwrap_err().to_string();
    assert!(
        e.contains("'left'") && e.contains("point_identifier"),
        "{e}"
    );
}

#[test]
fn xml_round_trip() {
    let l = parse(GOOD).unwrap();
    let s = l.to_xml_string().unwrap();
    assert!(s.contains("<OpenSimDocument Version=\"40000\">"));
    assert!(s.contains("<appliesForce>false</appliesForce>"));
    let back = parse(&s).unwrap();
    assert_eq!(back, l);
    let mut bad = l.clone();
    bad.forces[1].name = "right".into();
    assert!(matches!(
        bad.to_xml_string(),
        Err(Error::DuplicateName { .. })
    ));
    let mut odd = l;
    odd.forces[0].name = "a<b&\"c'".into();
    assert_eq!(parse(&odd.to_xml_string().unwrap()).unwrap(), odd);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn never_panics_on_random_text(s in any::<String>()) {
        let _ = parse(&s);
    }

    #[test]
    fn never_panics_on_mutated_file(edits in prop::collection::vec((0usize..2000, any::<char>()), 1..8),
                                    cut in 0usize..2000) {
        let s = mutated(GOOD, &edits);
        if let Ok(l) = parse(&s) {
            let _ = contacts_from_table(&l, &grf_table());
            prop_assert_eq!(parse(&l.to_xml_string().unwrap()).unwrap(), l);
        }
        let _ = parse(char_prefix(&s, cut));
    }
}
