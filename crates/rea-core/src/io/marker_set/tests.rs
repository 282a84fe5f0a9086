#![allow(clippy::unwrap_used)]
// Coordinates copied verbatim from an .osim (17 significant digits).
#![allow(clippy::excessive_precision)]

use std::path::Path;

use proptest::prelude::*;

use super::*;
use crate::io::test_support::{char_prefix, mutated};

/// OpenSim 3 layout (as gait2354_Scale_MarkerSet.xml).
const V3: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<OpenSimDocument Version="20302">
	<MarkerSet name="gait2354_Scale">
	<objects>
		<Marker name="Sternum">
			<!--Body segment in the model on which the marker resides.-->
			<body> torso </body>
			<location>       0.07000000       0.30000000       0.00000000 </location>
			<fixed> false </fixed>
			<VisibleObject name=""><scale_factors> 1 1 1 </scale_factors></VisibleObject>
		</Marker>
		<Marker name="R.Heel">
			<body> calcn_r </body>
			<location> -0.02 0.02 -0.01 </location>
			<fixed> true </fixed>
		</Marker>
	</objects>
	<groups/>
	</MarkerSet>
</OpenSimDocument>
"#;

/// OpenSim 4 layout, inside a model.
const V4: &str = r#"<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="40000">
	<Model name="subject01">
		<BodySet name="bodyset"><objects /></BodySet>
		<MarkerSet name="markerset">
			<objects>
				<Marker name="Sternum">
					<socket_parent_frame>/bodyset/torso</socket_parent_frame>
					<location>0.103606 0.31243900000000002 1.0431799999999999e-06</location>
					<fixed>false</fixed>
				</Marker>
				<Marker name="Lab">
					<socket_parent_frame>/ground</socket_parent_frame>
					<location>1 2 3</location>
				</Marker>
			</objects>
			<groups />
		</MarkerSet>
	</Model>
</OpenSimDocument>
"#;

const M_STERNUM: &str =
    "/OpenSimDocument/MarkerSet[@name='gait2354_Scale']/objects/Marker[@name='Sternum']";

fn parse(text: &str) -> Result<Vec<MarkerSpec>> {
    parse_marker_set_str(text, Path::new("ms.xml"))
}

fn assert_xml_err(text: &str, element: &str, needle: &str) {
    match parse(text) {
        Err(Error::Xml {
            path,
            element: e,
            msg,
        }) => {
            assert_eq!(path, Path::new("ms.xml"));
            assert_eq!(e, element, "element path for '{msg}'");
            assert!(msg.contains(needle), "'{msg}' should contain '{needle}'");
        }
        other => panic!("expected an XML error, got {other:?}"),
    }
}

#[test]
fn reads_opensim3_body_form() {
    let m = parse(V3).unwrap();
    assert_eq!(m.len(), 2);
    assert_eq!(m[0].name, "Sternum");
    assert_eq!(m[0].parent, "torso");
    assert_eq!(m[0].location, [0.07, 0.3, 0.0]);
    assert!(!m[0].fixed);
    assert_eq!(m[1].parent, "calcn_r");
    assert!(m[1].fixed);
}

#[test]
fn reads_opensim4_socket_form_inside_a_model() {
    let m = parse(V4).unwrap();
    assert_eq!(m.len(), 2);
    assert_eq!(m[0].parent, "torso");
    assert_eq!(
        m[0].location,
        [0.103606, 0.31243900000000002, 1.0431799999999999e-06]
    );
    assert_eq!(m[1].parent, "ground");
    assert!(!m[1].fixed, "default");
}

#[test]
fn from_node_works_on_a_found_element() {
    let doc = roxmltree::Document::parse(V4).unwrap();
    let node = doc
        .descendants()
        .find(|n| n.has_tag_name("MarkerSet"))
        .unwrap();
    assert_eq!(from_node(&node, Path::new("m.osim")).unwrap().len(), 2);
}

#[test]
fn errors_name_the_element() {
    assert_xml_err(
        &V3.replace("0.30000000       0.00000000", "0.3"),
        &format!("{M_STERNUM}/location"),
        "expected 3 finite numbers",
    );
    assert_xml_err(
        &V3.replace("0.30000000", "abc"),
        &format!("{M_STERNUM}/location"),
        "word 2: expected a number, got 'abc'",
    );
    assert_xml_err(
        &V3.replace("<body> torso </body>", ""),
        M_STERNUM,
        "no parent",
    );
    assert_xml_err(
        &V3.replace("<fixed> false </fixed>", "<fixed>perhaps</fixed>"),
        &format!("{M_STERNUM}/fixed"),
        "true or false",
    );
    assert_xml_err(
        &V3.replace("R.Heel", "Sternum"),
        M_STERNUM,
        "duplicate marker name 'Sternum'",
    );
    assert_xml_err(
        "<OpenSimDocument><Model/></OpenSimDocument>",
        "/OpenSimDocument",
        "no <MarkerSet>",
    );
    let e = parse(&V4.replace("/bodyset/torso", "/bodyset/torso/offset")).unwrap_err();
    assert!(
        matches!(&e, Error::Unsupported { what } if what.contains("Marker[@name='Sternum']/socket_parent_frame")),
        "{e}"
    );
    assert!(matches!(
        parse("<a><b></a>"),
        Err(Error::Parse { line: 1, .. })
    ));
}

#[test]
fn empty_marker_set_is_empty() {
    assert!(
        parse(
            "<OpenSimDocument><MarkerSet name='markerset'><objects/></MarkerSet></OpenSimDocument>"
        )
        .unwrap()
        .is_empty()
    );
}

#[test]
fn writer_round_trips_in_opensim4_form() {
    let m = parse(V3).unwrap();
    let s = to_xml_string(&m).unwrap();
    assert!(s.contains("<OpenSimDocument Version=\"40000\">\n\t<MarkerSet name=\"markerset\">\n\t\t<objects>\n\t\t\t<Marker name=\"Sternum\">"), "{s}");
    assert!(s.contains("<socket_parent_frame>/bodyset/torso</socket_parent_frame>"));
    assert!(s.contains("<fixed>true</fixed>"));
    assert_eq!(parse(&s).unwrap(), m);
    let g = parse(V4).unwrap();
    assert_eq!(parse(&to_xml_string(&g).unwrap()).unwrap(), g);
    let mut bad = m.clone();
    bad[1].name = "Sternum".into();
    assert!(matches!(
        to_xml_string(&bad),
        Err(Error::DuplicateName { .. })
    ));
    bad[1].name = "x".into();
    bad[1].location[0] = f64::NAN;
    assert!(matches!(
        to_xml_string(&bad),
        Err(Error::InvalidValue { .. })
    ));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn never_panics_on_random_text(s in any::<String>()) {
        let _ = parse(&s);
    }

    #[test]
    fn never_panics_on_mutated_file(edits in prop::collection::vec((0usize..900, any::<char>()), 1..8),
                                    cut in 0usize..900, v4 in any::<bool>()) {
        let base = if v4 { V4 } else { V3 };
        let s = mutated(base, &edits);
        if let Ok(m) = parse(&s) {
            prop_assert_eq!(parse(&to_xml_string(&m).unwrap()).unwrap(), m);
        }
        let _ = parse(char_prefix(&s, cut));
    }

    #[test]
    fn round_trip_random_locations(loc in prop::array::uniform3(-10.0f64..10.0), fixed in any::<bool>()) {
        let m = vec![MarkerSpec { name: "m".into(), parent: "pelvis".into(), location: loc, fixed }];
        prop_assert_eq!(parse(&to_xml_string(&m).unwrap()).unwrap(), m);
    }
}
