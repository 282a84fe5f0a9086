#![allow(clippy::unwrap_used)]

use std::path::Path;

use proptest::prelude::*;

use super::*;
use crate::io::test_support::{char_prefix, mutated};

const SETUP: &str = r#"<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="30000">
	<InverseKinematicsTool name="subject01">
		<model_file>subject01_simbody.osim</model_file>
		<constraint_weight>20</constraint_weight>
		<IKTaskSet name="gait2354_IK">
			<objects>
				<IKMarkerTask name="Sternum">
					<!--Whether or not this task will be used during inverse kinematics solve.-->
					<apply>true</apply>
					<weight>1</weight>
				</IKMarkerTask>
				<IKMarkerTask name="R.ASIS">
					<apply> false </apply>
					<weight>       10.00000000 </weight>
				</IKMarkerTask>
				<IKCoordinateTask name="subtalar_angle_r">
					<apply>true</apply>
					<weight>1000</weight>
					<value_type>default_value</value_type>
					<value>0</value>
				</IKCoordinateTask>
				<IKCoordinateTask name="knee_angle_r">
					<weight>5</weight>
					<value_type>manual_value</value_type>
					<value>-0.5</value>
				</IKCoordinateTask>
			</objects>
			<groups />
		</IKTaskSet>
		<marker_file>subject01_walk1.trc</marker_file>
		<coordinate_file></coordinate_file>
		<time_range> 0.4 1.6</time_range>
		<output_motion_file>subject01_walk1_ik.mot</output_motion_file>
	</InverseKinematicsTool>
</OpenSimDocument>
"#;

const TASKS: &str = "/OpenSimDocument/InverseKinematicsTool[@name='subject01']/IKTaskSet[@name='gait2354_IK']/objects";

fn setup(text: &str) -> Result<IkSetup> {
    IkSetup::from_str(text, Path::new("ik.xml"))
}

fn assert_xml_err(r: Result<impl std::fmt::Debug>, element: &str, needle: &str) {
    match r {
        Err(Error::Xml {
            path,
            element: e,
            msg,
        }) => {
            assert_eq!(path, Path::new("ik.xml"));
            assert_eq!(e, element, "element path for '{msg}'");
            assert!(msg.contains(needle), "'{msg}' should contain '{needle}'");
        }
        other => panic!("expected an XML error, got {other:?}"),
    }
}

#[test]
fn reads_tasks_and_setup_fields() {
    let s = setup(SETUP).unwrap();
    assert_eq!(s.tool, "InverseKinematicsTool");
    assert_eq!(s.name, "subject01");
    assert_eq!(s.model_file.as_deref(), Some("subject01_simbody.osim"));
    assert_eq!(s.marker_file.as_deref(), Some("subject01_walk1.trc"));
    assert_eq!(s.coordinate_file, None, "empty element");
    assert_eq!(
        s.output_motion_file.as_deref(),
        Some("subject01_walk1_ik.mot")
    );
    assert_eq!(s.time_range, Some([0.4, 1.6]));
    assert_eq!(s.tasks_file, None);
    let t = &s.tasks;
    assert_eq!(t.name, "gait2354_IK");
    assert_eq!(t.marker_tasks.len(), 2);
    assert_eq!(
        t.marker_tasks[0],
        IkMarkerTask {
            name: "Sternum".into(),
            apply: true,
            weight: 1.0
        }
    );
    assert_eq!(t.marker_task("R.ASIS").unwrap().weight, 10.0);
    assert!(!t.marker_task("R.ASIS").unwrap().apply);
    let c = t.coordinate_task("subtalar_angle_r").unwrap();
    assert_eq!(
        (c.weight, c.value_type, c.value),
        (1000.0, CoordinateValueType::DefaultValue, 0.0)
    );
    let k = t.coordinate_task("knee_angle_r").unwrap();
    assert!(k.apply, "default");
    assert_eq!(
        (k.value_type, k.value),
        (CoordinateValueType::ManualValue, -0.5)
    );
    assert_eq!(k.value_type.as_str(), "manual_value");
}

#[test]
fn standalone_task_set_and_marker_placer() {
    let standalone = "<OpenSimDocument><IKTaskSet name='t'><objects>\
        <IKMarkerTask name='a'/></objects></IKTaskSet></OpenSimDocument>";
    let t = IkTaskSet::from_str(standalone, Path::new("t.xml")).unwrap();
    assert_eq!(
        t.marker_tasks,
        vec![IkMarkerTask {
            name: "a".into(),
            apply: true,
            weight: 1.0
        }]
    );
    let scale = "<OpenSimDocument><ScaleTool name='s'><MarkerPlacer name=''>\
        <IKTaskSet name='t'><objects/></IKTaskSet><marker_file> static.trc </marker_file>\
        <coordinate_file> Unassigned </coordinate_file>\
        <time_range> 1 1.01 </time_range></MarkerPlacer></ScaleTool></OpenSimDocument>";
    let s = setup(scale).unwrap();
    assert_eq!(s.tool, "MarkerPlacer");
    assert_eq!(s.marker_file.as_deref(), Some("static.trc"));
    assert_eq!(s.coordinate_file, None);
    assert_eq!(s.time_range, Some([1.0, 1.01]));
}

#[test]
fn tasks_file_attribute_is_reported_and_loaded() {
    let dir = std::env::temp_dir().join(format!("rea-ik-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(
        dir.join("tasks.xml"),
        "<OpenSimDocument><IKTaskSet><objects><IKMarkerTask name='m'><weight>2</weight></IKMarkerTask></objects></IKTaskSet></OpenSimDocument>",
    )
    .unwrap();
    let text = "<OpenSimDocument><InverseKinematicsTool><IKTaskSet file='tasks.xml'/></InverseKinematicsTool></OpenSimDocument>";
    assert_eq!(
        setup(text).unwrap().tasks_file.as_deref(),
        Some("tasks.xml")
    );
    std::fs::write(dir.join("setup.xml"), text).unwrap();
    let s = IkSetup::read(&dir.join("setup.xml")).unwrap();
    assert_eq!(s.tasks.marker_task("m").unwrap().weight, 2.0);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn errors_name_the_element() {
    assert_xml_err(
        setup(&SETUP.replace("<weight>1</weight>", "<weight>-1</weight>")),
        &format!("{TASKS}/IKMarkerTask[@name='Sternum']/weight"),
        "non-negative",
    );
    assert_xml_err(
        setup(&SETUP.replace("<weight>1</weight>", "<weight>heavy</weight>")),
        &format!("{TASKS}/IKMarkerTask[@name='Sternum']/weight"),
        "expected a number",
    );
    assert_xml_err(
        setup(&SETUP.replace("manual_value", "guess")),
        &format!("{TASKS}/IKCoordinateTask[@name='knee_angle_r']/value_type"),
        "default_value, manual_value or from_file",
    );
    assert_xml_err(
        setup(&SETUP.replace("name=\"R.ASIS\"", "name=\"Sternum\"")),
        &format!("{TASKS}/IKMarkerTask[@name='Sternum']"),
        "duplicate IKMarkerTask name 'Sternum'",
    );
    assert_xml_err(
        setup(&SETUP.replace("name=\"R.ASIS\"", "")),
        &format!("{TASKS}/IKMarkerTask"),
        "name attribute",
    );
    assert_xml_err(
        setup(&SETUP.replace("<apply> false </apply>", "<apply>maybe</apply>")),
        &format!("{TASKS}/IKMarkerTask[@name='R.ASIS']/apply"),
        "true or false",
    );
    assert_xml_err(
        setup(&SETUP.replace(" 0.4 1.6", "1.6 0.4")),
        "/OpenSimDocument/InverseKinematicsTool[@name='subject01']/time_range",
        "first <= last",
    );
    assert_xml_err(
        setup("<OpenSimDocument/>"),
        "/OpenSimDocument",
        "no <InverseKinematicsTool>",
    );
    assert_xml_err(
        IkTaskSet::from_str("<a/>", Path::new("ik.xml")),
        "/a",
        "no <IKTaskSet>",
    );
    assert!(matches!(setup("<a>"), Err(Error::Parse { line: 1, .. })));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn never_panics_on_random_text(s in any::<String>()) {
        let _ = setup(&s);
        let _ = IkTaskSet::from_str(&s, Path::new("x"));
    }

    #[test]
    fn never_panics_on_mutated_file(edits in prop::collection::vec((0usize..1500, any::<char>()), 1..8),
                                    cut in 0usize..1500) {
        let s = mutated(SETUP, &edits);
        let _ = setup(&s);
        let _ = setup(char_prefix(&s, cut));
        let _ = IkTaskSet::from_str(char_prefix(&s, cut), Path::new("x"));
    }
}
