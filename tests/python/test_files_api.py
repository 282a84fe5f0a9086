"""The lab-file facade (rea/_files.py): bad input gives the documented exception naming the
field, file, line or element, never a crash. Values are checked against OpenSim and ezc3d
in test_io_opensim_oracle.py and test_c3d_ezc3d.py; here only the API contract."""

import numpy as np
import pytest

rea = pytest.importorskip("rea", reason="rea Python bindings not built (maturin develop)")


def loads():
    return rea.ExternalLoads(forces=[rea.ExternalForce(
        name="right", applied_to_body="calcn_r", force_identifier="r_v", point_identifier="r_p")])


def test_external_loads_round_trip_and_field_errors(tmp_path):
    p = tmp_path / "loads.xml"
    rea.write_external_loads(p, loads())
    assert rea.read_external_loads(p) == loads()
    bad = loads()
    bad.forces[0].applied_to_body = 3
    with pytest.raises(TypeError, match=r"forces\[0\]\.applied_to_body must be a str"):
        rea.write_external_loads(p, bad)
    bad = loads()
    bad.lowpass_cutoff_frequency_for_load_kinematics = "six"
    with pytest.raises(TypeError, match="lowpass_cutoff_frequency_for_load_kinematics"):
        rea.write_external_loads(p, bad)
    with pytest.raises(TypeError, match="forces"):
        rea.write_external_loads(p, object())


def test_xml_reader_errors_name_file_and_element(tmp_path):
    p = tmp_path / "not_loads.xml"
    p.write_text('<?xml version="1.0"?>\n<OpenSimDocument Version="40000"><Model name="m"/></OpenSimDocument>\n')
    with pytest.raises(rea.XmlError) as e:
        rea.read_external_loads(p)
    assert e.value.path == str(p) and e.value.element
    with pytest.raises(rea.XmlError):
        rea.read_marker_set(p)
    q = tmp_path / "broken.xml"
    q.write_text("<OpenSimDocument>\n  <ExternalLoads>\n    <objects>\n</OpenSimDocument>\n")
    with pytest.raises(rea.ParseError) as e:
        rea.read_external_loads(q)
    assert e.value.line >= 1 and e.value.path == str(q)
    with pytest.raises(FileNotFoundError):
        rea.read_ik_tasks(tmp_path / "missing.xml")


def test_marker_set_writer_inputs(tmp_path):
    p = tmp_path / "markers.xml"
    model = rea.Model.builtin()
    rea.write_marker_set(p, model.markers)  # Model.markers tuples: the weight is dropped
    back = rea.read_marker_set(p)
    assert [m.name for m in back] == model.marker_names
    assert all(not m.fixed for m in back)
    rea.write_marker_set(p, [("m", "pelvis", (0.1, 0.2, 0.3), True)])
    assert rea.read_marker_set(p) == [rea.MarkerSpec("m", "pelvis", [0.1, 0.2, 0.3], True)]
    with pytest.raises(TypeError, match=r"markers\[0\]"):
        rea.write_marker_set(p, ["m"])
    with pytest.raises(rea.ShapeError, match="location"):
        rea.write_marker_set(p, [("m", "pelvis", (0.1, 0.2))])
    with pytest.raises(rea.InvalidValueError):
        rea.write_marker_set(p, [("m", "pelvis", (0.1, np.nan, 0.0))])


def test_write_grf_checks_its_contacts(tmp_path):
    t = np.linspace(0.0, 1.0, 11)
    c = {"name": "r", "body": "calcn_r", "time": t, "force": np.ones((11, 3)), "point": np.zeros((11, 3))}
    rea.write_grf(tmp_path / "g.mot", tmp_path / "g.xml", [c])
    (back,) = rea.read_grf(tmp_path / "g.mot", tmp_path / "g.xml")
    np.testing.assert_array_equal(back["torque"], 0.0)  # torque defaults to zero
    with pytest.raises(rea.InvalidValueError):
        rea.write_grf(tmp_path / "g.mot", tmp_path / "g.xml", [])
    with pytest.raises(rea.ShapeError, match="time"):
        rea.write_grf(tmp_path / "g.mot", tmp_path / "g.xml", [c, dict(c, name="l", time=t + 1)])
    with pytest.raises(rea.ShapeError, match="force"):
        rea.write_grf(tmp_path / "g.mot", tmp_path / "g.xml", [dict(c, force=np.ones((10, 3)))])


def test_c3d_writer_inputs(tmp_path):
    p = str(tmp_path / "x.c3d")
    pts = np.zeros((4, 2, 3))
    with pytest.raises(TypeError, match="point_labels"):
        rea.write_c3d(p, object())
    with pytest.raises(rea.ShapeError, match="analogs"):
        rea.write_c3d(p, rea.C3dData(pts, ["a", "b"], 10.0, analogs=np.zeros((8, 3)),
                                     analog_labels=["x", "y"], analog_rate=20.0))
    with pytest.raises(rea.InvalidValueError, match="multiple"):
        rea.write_c3d(p, rea.C3dData(pts, ["a", "b"], 10.0, analogs=np.zeros((6, 1)),
                                     analog_labels=["x"], analog_rate=15.0))
    plate = rea.ForcePlate(plate_type=2, corners=np.zeros((3, 3)), origin=np.zeros(3), channels=[0])
    with pytest.raises(rea.ShapeError, match="corners"):
        rea.write_c3d(p, rea.C3dData(pts, ["a", "b"], 10.0, force_plates=[plate]))
    with pytest.raises(rea.DuplicateNameError):
        rea.write_c3d(p, rea.C3dData(pts, ["a", "a"], 10.0))
    with pytest.raises(rea.InvalidValueError, match="units"):
        rea.write_c3d(p, rea.C3dData(pts, ["a", "b"], 10.0, point_units="inch"))
    c = rea.C3dData(pts, ["a", "b"], 10.0)
    with pytest.raises(rea.InvalidValueError):
        c.to_grf()  # no plates: nothing for a GRF table
    rea.write_c3d(p, c)
    assert rea.read_c3d(p).points.shape == (4, 2, 3)
