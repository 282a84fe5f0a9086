"""OpenSim 4.6 as an oracle for rea's readers and writers, from Python.

The storage and TRC readers/writers are the bindings' `rea.read_storage`, `rea.read_trc`,
`rea.write_trc`. ExternalLoads and MarkerSet have no Python reader objects yet (their tests
are skipped; `rea.read_grf` and `Model.from_urdf(markers=...)` use them). The same
cross-checks also run from Rust:
tests/rust/io_formats.rs compares rea against facts about the files that OpenSim agrees on
(see tests/python/opensim_oracle_facts.py), and tests/rust/io_formats/opensim.rs has OpenSim
read the files rea writes (set REA_OPENSIM_PYTHON).
"""

import math
import os

import pytest

rea = pytest.importorskip("rea", reason="rea Python bindings not built yet")
osim = pytest.importorskip("opensim")

DATA = os.path.join(os.path.dirname(__file__), "..", "..", "..", "shared", "data",
                    "opensim-gait2354-subject01")

pytestmark = pytest.mark.skipif(not os.path.isdir(DATA), reason=f"shared data absent: {DATA}")


def _path(name):
    return os.path.join(DATA, name)


@pytest.mark.parametrize("name", ["subject01_walk1_ik.mot", "subject01_walk1_grf.mot"])
def test_storage_matches_opensim(name):
    ours = rea.read_storage(_path(name))
    theirs = osim.TimeSeriesTable(_path(name))
    assert ours.labels == list(theirs.getColumnLabels())
    assert list(ours.time) == pytest.approx(list(theirs.getIndependentColumn()), abs=0)
    for j, label in enumerate(ours.labels):
        col = theirs.getDependentColumn(label)
        assert ours.column(label)[0] == col[0]
        assert ours.column(label)[-1] == col[col.size() - 1]


@pytest.mark.parametrize("name", ["subject01_walk1.trc", "subject01_static.trc"])
def test_trc_matches_opensim_in_metres(name):
    ours = rea.read_trc(_path(name))
    theirs = osim.TimeSeriesTableVec3(_path(name))  # in the file's units (mm)
    assert ours.names == list(theirs.getColumnLabels())
    assert ours.positions.shape == (theirs.getNumRows(), theirs.getNumColumns(), 3)
    for i in (0, theirs.getNumRows() - 1):
        row = theirs.getRowAtIndex(i)
        for j in range(theirs.getNumColumns()):
            for k in range(3):
                want = row[j][k] / 1000.0
                got = ours.positions[i, j, k]
                assert (math.isnan(want) and math.isnan(got)) or got == pytest.approx(want, rel=1e-15)


@pytest.mark.skip(reason="no Python ExternalLoads reader object yet (rea.read_grf uses it)")
def test_external_loads_match_opensim():
    ours = rea.io.read_external_loads(_path("subject01_walk1_grf.xml"))
    theirs = osim.ExternalLoads(_path("subject01_walk1_grf.xml"), True)
    assert [f.name for f in ours.forces] == [theirs.get(i).getName() for i in range(theirs.getSize())]
    for f, i in zip(ours.forces, range(theirs.getSize())):
        assert f.force_identifier == theirs.get(i).getForceIdentifier()
        assert f.applied_to_body == theirs.get(i).get_applied_to_body()


@pytest.mark.skip(reason="no Python MarkerSet reader object yet (Model.from_urdf(markers=...) uses it)")
@pytest.mark.parametrize("name", ["gait2354_Scale_MarkerSet.xml", "subject01_simbody.osim"])
def test_marker_set_matches_opensim(name):
    ours = rea.io.read_marker_set(_path(name))
    if name.endswith(".osim"):
        model = osim.Model(_path(name))  # keep alive while its MarkerSet is used
        theirs = model.getMarkerSet()
    else:
        theirs = osim.MarkerSet(_path(name))
    assert len(ours) == theirs.getSize()
    for m, i in zip(ours, range(theirs.getSize())):
        t = theirs.get(i)
        assert m.name == t.getName()
        assert "/bodyset/" + m.parent == t.getParentFrameName()
        assert list(m.location) == pytest.approx([t.get_location()[k] for k in range(3)], abs=0)


def test_opensim_reads_rea_written_trc(tmp_path):
    markers = rea.read_trc(_path("subject01_walk1.trc"))
    out = tmp_path / "walk1.trc"
    rea.write_trc(out, markers.positions, markers.names, markers.rate, units=markers.units, time=markers.time)
    theirs = osim.TimeSeriesTableVec3(str(out))
    assert theirs.getNumRows() == 151 and theirs.getNumColumns() == 41
