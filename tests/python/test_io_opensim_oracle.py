"""OpenSim 4.6 as an oracle for rea's readers and writers, from Python.

rea's bindings (`rea.read_storage`, `read_trc`, `read_grf`, `read_external_loads`,
`read_marker_set`, `read_ik_tasks` and the writers) against OpenSim's own Python API on
../shared/data/opensim-gait2354-subject01: `TimeSeriesTable`/`Storage` (IK and GRF storage
files), `TimeSeriesTableVec3`/`MarkerData` (TRC), `ExternalLoads` + `ExternalForce` on the
subject's model (GRF values per sample), `MarkerSet`, `InverseKinematicsTool`'s IKTaskSet;
then OpenSim reads the files rea writes. The same cross-checks also run from Rust:
tests/rust/io_formats.rs compares rea against facts about the files that OpenSim agrees on
(see tests/python/opensim_oracle_facts.py), and tests/rust/io_formats/opensim.rs has OpenSim
read the files rea writes (set REA_OPENSIM_PYTHON).

Tolerances: both sides parse the same decimal text with correctly rounded conversions, so
storage values are compared exactly; TRC positions are converted from mm (one division,
1 ulp: rel 1e-15). OpenSim's ExternalForce evaluates interpolating functions of the table's
columns: at the sample times they reproduce the samples up to rounding (asserted 1e-9 of
each signal's largest magnitude, and 1e-12 N / m absolute for zero samples).
"""

import os

import numpy as np
import pytest

rea = pytest.importorskip("rea", reason="rea Python bindings not built yet")
osim = pytest.importorskip("opensim", reason="the opensim package is not importable")

DATA = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "..", "shared",
                    "data", "opensim-gait2354-subject01")

pytestmark = pytest.mark.skipif(not os.path.isdir(DATA), reason=f"shared data absent: {DATA}")


@pytest.fixture(autouse=True)
def quiet_opensim():
    osim.Logger.setLevelString("Off")


def _path(name):
    return os.path.join(DATA, name)


def _vec3(v):
    return np.array([v.get(i) for i in range(3)])


def _matrix(table):
    """A table's values as numpy; `table` must stay referenced while `getMatrix()`'s view
    is copied (SWIG returns a view into it: a temporary table would be freed first)."""
    return np.array(table.getMatrix().to_numpy(), copy=True)


def _trc_metres(table, per_m):
    """A TimeSeriesTableVec3 as an (n_frames, n_markers, 3) array in metres."""
    flat = table.flatten()
    return _matrix(flat).reshape(table.getNumRows(), table.getNumColumns(), 3) / per_m


# ----------------------------------------------------------------------------- storage


@pytest.mark.parametrize("name", ["subject01_walk1_ik.mot", "subject01_walk1_grf.mot"])
def test_storage_matches_opensim(name):
    ours = rea.read_storage(_path(name))
    theirs = osim.TimeSeriesTable(_path(name))
    assert ours.labels == list(theirs.getColumnLabels())
    np.testing.assert_array_equal(ours.time, np.array(theirs.getIndependentColumn()))
    np.testing.assert_array_equal(ours.data, _matrix(theirs))
    # The older Storage class: the inDegrees flag and the same numbers.
    st = osim.Storage(_path(name))
    assert ours.in_degrees == st.isInDegrees()
    assert st.getSize() == ours.data.shape[0]
    for i in (0, st.getSize() // 2, st.getSize() - 1):
        row = st.getStateVector(i)
        assert row.getTime() == ours.time[i]
        np.testing.assert_array_equal([row.getData().get(j) for j in range(row.getSize())], ours.data[i])
    df = ours.to_dataframe()
    assert list(df.columns) == ours.labels and df.shape == ours.data.shape


def test_opensim_reads_rea_written_storage(tmp_path):
    ours = rea.read_storage(_path("subject01_walk1_ik.mot"))
    out = tmp_path / "ik.mot"
    ours.write(out)
    theirs = osim.TimeSeriesTable(str(out))
    assert list(theirs.getColumnLabels()) == ours.labels
    np.testing.assert_array_equal(_matrix(theirs), ours.data)
    np.testing.assert_array_equal(np.array(theirs.getIndependentColumn()), ours.time)
    assert osim.Storage(str(out)).isInDegrees() == ours.in_degrees


# ----------------------------------------------------------------------------- TRC


@pytest.mark.parametrize("name", ["subject01_walk1.trc", "subject01_static.trc"])
def test_trc_matches_opensim_in_metres(name):
    ours = rea.read_trc(_path(name))
    theirs = osim.TimeSeriesTableVec3(_path(name))  # in the file's units (mm)
    assert ours.names == list(theirs.getColumnLabels())
    assert ours.units == theirs.getTableMetaDataAsString("Units") == "mm"
    assert ours.rate == float(theirs.getTableMetaDataAsString("DataRate"))
    want = _trc_metres(theirs, 1000.0)
    assert ours.positions.shape == want.shape
    np.testing.assert_array_equal(np.isnan(ours.positions), np.isnan(want))
    ok = ~np.isnan(want)
    np.testing.assert_allclose(ours.positions[ok], want[ok], rtol=1e-15, atol=0)
    np.testing.assert_array_equal(ours.time, np.array(theirs.getIndependentColumn()))


@pytest.mark.parametrize("name", ["subject01_walk1.trc", "subject01_static.trc"])
def test_trc_matches_opensim_marker_data(name):
    """OpenSim's MarkerData (used by its IK and scaling tools), converted to metres."""
    ours = rea.read_trc(_path(name))
    md = osim.MarkerData(_path(name))
    assert md.getUnits().getAbbreviation() == ours.units
    assert md.getDataRate() == ours.rate and md.getCameraRate() == ours.camera_rate
    names = md.getMarkerNames()
    assert [names.get(j) for j in range(names.getSize())] == ours.names
    md.convertToUnits(osim.Units("m"))
    assert md.getNumFrames() == ours.positions.shape[0]
    for i in range(md.getNumFrames()):
        fr = md.getFrame(i)
        assert fr.getFrameTime() == pytest.approx(ours.time[i], abs=1e-12)
        got = np.array([_vec3(fr.getMarker(j)) for j in range(len(ours.names))])
        np.testing.assert_array_equal(np.isnan(got), np.isnan(ours.positions[i]))
        ok = ~np.isnan(got)
        np.testing.assert_allclose(ours.positions[i][ok], got[ok], rtol=1e-15, atol=0)


def test_opensim_reads_rea_written_trc(tmp_path):
    markers = rea.read_trc(_path("subject01_walk1.trc"))
    for units, per_m in (("mm", 1000.0), ("m", 1.0)):
        out = tmp_path / f"walk1_{units}.trc"
        markers.write(out, units=units)
        theirs = osim.TimeSeriesTableVec3(str(out))
        assert theirs.getNumRows() == 151 and theirs.getNumColumns() == 41
        assert list(theirs.getColumnLabels()) == markers.names
        got = _trc_metres(theirs, per_m)
        np.testing.assert_array_equal(np.isnan(got), np.isnan(markers.positions))
        ok = ~np.isnan(got)
        # The writer prints the shortest decimal that reads back as the same double in
        # the file's units: one unit conversion each way.
        np.testing.assert_allclose(got[ok], markers.positions[ok], rtol=1e-15, atol=0)


# ----------------------------------------------------------------------------- GRF


def _opensim_forces(xml, mot):
    """OpenSim's ExternalForces of `xml`, fed by the Storage `mot`, connected to the subject's
    model (an ExternalForce only evaluates its data once connected)."""
    model = osim.Model(_path("subject01_simbody.osim"))
    loads = osim.ExternalLoads(str(xml), True)
    storage = osim.Storage(str(mot))
    names = []
    for i in range(loads.getSize()):
        f = loads.get(i).clone()
        f.setDataSource(storage)
        model.addForce(f)
        names.append(f.getName())
    model.initSystem()
    forces = [osim.ExternalForce.safeDownCast(model.getForceSet().get(n)) for n in names]
    time = np.array([storage.getStateVector(i).getTime() for i in range(storage.getSize())])
    # The forces point into the model and the storage: keep both alive with them.
    return forces, time, (model, loads, storage)


def _assert_grf_matches_opensim(ours, forces, time, _keep=None):
    assert [c["name"] for c in ours] == [f.getName() for f in forces]
    for c, f in zip(ours, forces):
        assert c["body"] == f.get_applied_to_body()
        np.testing.assert_array_equal(c["time"], time)
        for key, get in (("force", f.getForceAtTime), ("point", f.getPointAtTime),
                         ("torque", f.getTorqueAtTime)):
            theirs = np.array([_vec3(get(t)) for t in time])
            scale = np.abs(theirs).max(axis=0)
            dev = np.abs(c[key] - theirs).max(axis=0)
            assert np.all(dev <= np.maximum(1e-9 * scale, 1e-12)), (c["name"], key, dev, scale)


def test_grf_matches_opensim_external_forces():
    mot, xml = _path("subject01_walk1_grf.mot"), _path("subject01_walk1_grf.xml")
    ours = rea.read_grf(mot, xml)
    _assert_grf_matches_opensim(ours, *_opensim_forces(xml, mot))
    assert {c["body"] for c in ours} == {"calcn_r", "calcn_l"}
    # Stance: the right foot carries more than body weight at some sample.
    assert ours[0]["force"][:, 1].max() > 700


def test_opensim_reads_rea_written_grf(tmp_path):
    ours = rea.read_grf(_path("subject01_walk1_grf.mot"), _path("subject01_walk1_grf.xml"))
    mot, xml = tmp_path / "data" / "grf.mot", tmp_path / "grf.xml"
    mot.parent.mkdir()
    rea.write_grf(mot, xml, ours)
    assert rea.read_external_loads(xml).datafile == os.path.join("data", "grf.mot")
    _assert_grf_matches_opensim(ours, *_opensim_forces(xml, mot))
    # And rea reads its own pair back unchanged.
    again = rea.read_grf(mot, xml)
    for a, b in zip(ours, again):
        for key in ("time", "force", "point", "torque"):
            np.testing.assert_array_equal(a[key], b[key])


# ----------------------------------------------------------------------------- ExternalLoads


def _assert_loads_match(ours, theirs):
    assert len(ours) == theirs.getSize()
    assert ours.name == theirs.getName()
    assert ours.datafile == theirs.getDataFileName()
    for f, i in zip(ours.forces, range(theirs.getSize())):
        t = theirs.get(i)
        assert f.name == t.getName()
        assert f.applies_force == t.get_appliesForce()
        assert f.applied_to_body == t.get_applied_to_body()
        assert f.force_expressed_in_body == t.get_force_expressed_in_body()
        assert f.point_expressed_in_body == t.get_point_expressed_in_body()
        # Optional properties are absent in the files rea writes without them (OpenSim then
        # has an empty property; its getters throw); rea reads OpenSim's placeholder
        # data source "Unassigned" as None.
        def optional(prop, getter):
            return getter() if t.getPropertyByName(prop).size() > 0 else None

        assert f.force_identifier == optional("force_identifier", t.getForceIdentifier)
        assert f.point_identifier == optional("point_identifier", t.getPointIdentifier)
        assert f.torque_identifier == optional("torque_identifier", t.getTorqueIdentifier)
        source = optional("data_source_name", t.get_data_source_name)
        assert f.data_source_name == (None if source == "Unassigned" else source)


def test_external_loads_match_opensim():
    ours = rea.read_external_loads(_path("subject01_walk1_grf.xml"))
    theirs = osim.ExternalLoads(_path("subject01_walk1_grf.xml"), True)
    _assert_loads_match(ours, theirs)
    assert ours["left"].applied_to_body == "calcn_l"
    with pytest.raises(rea.UnknownNameError):
        ours["middle"]


def test_opensim_reads_rea_written_external_loads(tmp_path):
    ours = rea.read_external_loads(_path("subject01_walk1_grf.xml"))
    ours.forces[1].applies_force = False
    ours.forces.append(rea.ExternalForce(name="hand", applied_to_body="hand_r",
                                         force_identifier="h_v", point_identifier="h_p"))
    out = tmp_path / "loads.xml"
    ours.write(out)
    _assert_loads_match(ours, osim.ExternalLoads(str(out), True))
    assert rea.read_external_loads(out) == ours


# ----------------------------------------------------------------------------- MarkerSet


def _opensim_marker_set(name):
    if name.endswith(".osim"):
        model = osim.Model(_path(name))
        return model, model.getMarkerSet()  # keep the model alive while its set is used
    return None, osim.MarkerSet(_path(name))


def _assert_markers_match(ours, theirs):
    assert len(ours) == theirs.getSize()
    for m, i in zip(ours, range(theirs.getSize())):
        t = theirs.get(i)
        assert m.name == t.getName()
        assert "/bodyset/" + m.parent == t.getParentFrameName()
        np.testing.assert_array_equal(m.location, _vec3(t.get_location()))
        assert m.fixed == t.get_fixed()


@pytest.mark.parametrize("name", ["gait2354_Scale_MarkerSet.xml", "subject01_simbody.osim"])
def test_marker_set_matches_opensim(name):
    ours = rea.read_marker_set(_path(name))
    _keep, theirs = _opensim_marker_set(name)
    _assert_markers_match(ours, theirs)


def test_opensim_reads_rea_written_marker_set(tmp_path):
    ours = rea.read_marker_set(_path("gait2354_Scale_MarkerSet.xml"))
    ours[0].fixed = True
    out = tmp_path / "markers.xml"
    rea.write_marker_set(out, ours)
    _assert_markers_match(ours, osim.MarkerSet(str(out)))
    assert rea.read_marker_set(out) == ours


# ----------------------------------------------------------------------------- IK tasks


def test_ik_tasks_match_opensim():
    ours = rea.read_ik_tasks(_path("subject01_Setup_IK.xml"))
    tool = osim.InverseKinematicsTool(_path("subject01_Setup_IK.xml"))
    theirs = tool.getIKTaskSet()
    markers, coords = [], []
    for i in range(theirs.getSize()):
        t = theirs.get(i)
        if osim.IKMarkerTask.safeDownCast(t) is not None:
            markers.append((t.getName(), t.getApply(), t.getWeight()))
        else:
            c = osim.IKCoordinateTask.safeDownCast(t)
            vt = {osim.IKCoordinateTask.DefaultValue: "default_value",
                  osim.IKCoordinateTask.ManualValue: "manual_value",
                  osim.IKCoordinateTask.FromFile: "from_file"}[c.getValueType()]
            coords.append((c.getName(), c.getApply(), c.getWeight(), vt, c.getValue()))
    assert [(t.name, t.apply, t.weight) for t in ours.marker_tasks] == markers
    assert [(t.name, t.apply, t.weight, t.value_type, t.value) for t in ours.coordinate_tasks] == coords
    assert len(markers) > 20 and len(coords) > 0
    # Weights per model marker, as `rea run --ik-tasks` uses them.
    model = rea.Model.from_osim(_path("subject01_simbody.osim"))
    w = ours.marker_weights(model.marker_names)
    by_name = {n: (a, wt) for n, a, wt in markers}
    for name, wi in zip(model.marker_names, w):
        a, wt = by_name.get(name, (False, 0.0))
        assert wi == (wt if a else 0.0)
