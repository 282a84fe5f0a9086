"""The adjusted model of `rea run --adjust-model` (issue 16) loads in OpenSim 4.6 and its
body masses and centres of mass are what summary.json's model_adjustment says (the built-in
synthetic trial of `rea demo`, its model written as .osim). Tolerance 1e-12 relative: the
numbers are written with round-trip digits."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

osim = pytest.importorskip("opensim", reason="OpenSim 4.6 (PyPI 'opensim') is the oracle here")

ROOT = Path(__file__).resolve().parents[2]


def rea_binary() -> str:
    target = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    exe = target / "release" / "rea"
    if exe.exists():
        return str(exe)
    found = shutil.which("rea")
    if found is None:
        pytest.skip("the rea binary is not built (cargo build --release -p rea-cli)")
    return found


def test_adjusted_osim_loads_in_opensim_with_the_summarys_masses_and_coms(tmp_path):
    rea = rea_binary()
    demo = tmp_path / "demo"
    subprocess.run([rea, "demo", "--out", str(demo), "--quiet"], check=True)
    inp = demo / "input"
    out = tmp_path / "adjusted"
    subprocess.run(
        [
            rea, "run", "--model", str(inp / "demo_model.osim"),
            "--markers", str(inp / "demo_walk.trc"),
            "--grf", str(inp / "demo_walk_grf.mot"),
            "--external-loads", str(inp / "demo_walk_grf.xml"),
            "--ik-tasks", str(inp / "demo_ik_tasks.xml"),
            "--cycle", "--adjust-model", "mass+com", "--out", str(out), "--quiet",
        ],
        check=True,
    )
    adj = json.loads((out / "summary.json").read_text())["model_adjustment"]
    assert adj["applied"] is True
    model = osim.Model(str(out / "model_adjusted.osim"))
    model.initSystem()
    total = 0.0
    bodies = model.getBodySet()
    for i in range(bodies.getSize()):
        total += bodies.get(i).getMass()
    assert total == pytest.approx(adj["total_mass_kg"]["after"], rel=1e-12)
    for name, seg in adj["segments"].items():
        body = bodies.get(name)
        assert body.getMass() == pytest.approx(seg["mass_kg"]["after"], rel=1e-12), name
        c = body.getMassCenter()
        np.testing.assert_allclose(
            [c.get(0), c.get(1), c.get(2)], seg["com_m"]["after"], rtol=1e-12, atol=1e-15, err_msg=name
        )
    # The torso COM moved (the estimate is applied, not just reported).
    t = adj["segments"]["torso"]["com_m"]
    assert t["after"] != t["before"]
