"""``rea.scale`` (issue 20): the Python entry point of the ScaleTool, on subject01 of
../shared/data (skipped, with the reason, when absent). The agreement with OpenSim itself is
``test_scale_opensim.py``; here: the call, its result object and the files written."""

import os

import numpy as np
import pytest

import rea

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.abspath(os.path.join(HERE, "..", "..", "..", "shared", "data",
                                    "opensim-gait2354-subject01"))
SETUP = os.path.join(DATA, "subject01_Setup_Scale.xml")


def test_scale_subject01(tmp_path):
    if not os.path.exists(SETUP):
        pytest.skip(f"shared data {SETUP} not found (clone ../shared beside the repository)")
    r = rea.scale(SETUP, tmp_path / "subject01.osim", mass=75.0)
    assert isinstance(r, rea.ScaleResult)
    # OpenSim 4.6's factor of the pelvis measurement (its log).
    assert abs(r.measurements["pelvis"] - 1.0245770378331935) <= 1e-12
    np.testing.assert_allclose(r.factors["femur_r"], [1.14724] * 3)
    assert abs(r.model.total_mass - 75.0) <= 1e-9
    assert len(r.moved) == 39 and r.static_errors[0] < 0.05
    assert set(r.static_pose) >= {"pelvis_tilt", "knee_angle_r"}
    for k in ("model", "scale_set", "markers", "motion"):
        assert os.path.exists(r.files[k]), k
    assert any("patella_r" in w for w in r.warnings)


def test_scale_errors_are_rea_errors(tmp_path):
    bad = tmp_path / "bad.xml"
    bad.write_text("<OpenSimDocument><ScaleTool><ModelScaler><scaling_order>x</scaling_order>"
                   "</ModelScaler></ScaleTool></OpenSimDocument>")
    with pytest.raises(rea.ReaError, match="scaling_order"):
        rea.scale(bad, tmp_path / "out.osim")
    with pytest.raises(OSError):
        rea.scale(tmp_path / "missing.xml", tmp_path / "out.osim")
