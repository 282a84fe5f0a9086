"""rea's IK is OpenSim's IK carried to convergence (bmclab running trial, Rajagopal 2015).

OpenSim's IK of run_Setup_IK.xml (accuracy 1e-5, the shipped run_ik.mot) leaves pro_sup_r/l
at 83.6-87.4 deg where rea has 90 deg (the clamped bound), and ankle_angle_r 0.6 deg off.
OpenSim (AssemblySolver) turns clamped coordinate ranges into bounds of the Assembler,
which with the couplers' constraints present uses IPOPT, an interior-point method that stops
at `accuracy` and never sits on a bound. Here OpenSim's own IK of the same set-up is run
with accuracy 1e-8 (each frame from the previous one, as always): then pro_sup goes to its
bound and every coordinate agrees with rea's IK within the issue's target, 0.5 deg / 0.5 mm
RMS (measured <= 0.2 deg and 0.1 mm). tests/rust/datasets.rs
(ik_matches_opensim_ik_on_every_dataset) checks the shipped run_ik.mot against rea without running OpenSim.

Skips, with the reason shown, when `opensim` cannot be imported or ../shared is absent.
"""

import os
import subprocess

import numpy as np
import pytest

osim = pytest.importorskip("opensim", reason="the opensim package is not importable")

import scale_oracle  # noqa: E402  (imports opensim)

# A .mot as written (degrees for rotations, the coupled coordinates as OpenSim writes them).
read_mot = scale_oracle.read_table

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.abspath(os.path.join(HERE, "..", ".."))
DATA = os.path.abspath(os.path.join(ROOT, "..", "shared", "data", "bmclab-rajagopal2015-run"))


def shared(name):
    p = os.path.join(DATA, name)
    if not os.path.isfile(p):
        pytest.skip(f"shared data {p} not found (clone ../shared beside the repository)")
    return p


def test_opensim_ik_converged_agrees_with_rea(tmp_path, monkeypatch):
    model_path = shared("Rajagopal2015_scaled.osim")
    setup = shared("run_Setup_IK.xml")
    out = tmp_path / "rea"
    subprocess.run(
        ["cargo", "run", "--quiet", "--release", "-p", "rea-cli", "--", "run", "--quiet",
         "--model", model_path, "--markers", shared("motion_capture_run.trc"),
         "--grf", shared("grf_run.mot"), "--external-loads", shared("grf_run.xml"),
         "--ik-tasks", setup, "--optimize", "none", "--start", "0.05", "--end", "0.3",
         "--out", str(out)],
        cwd=ROOT, check=True)
    # OpenSim resolves the set-up's model and marker files against the working directory.
    monkeypatch.chdir(DATA)
    osim.Logger.setLevelString("Off")
    tool = osim.InverseKinematicsTool(setup)
    tool.set_accuracy(1e-8)
    tool.setStartTime(0.0)  # from the trial's first frame, as run_ik.mot
    tool.setEndTime(0.3)
    tool.set_results_directory(str(tmp_path / "osim"))
    tool.set_report_marker_locations(False)
    ik = tmp_path / "ik_1e-8.mot"
    tool.setOutputMotionFileName(str(ik))
    assert tool.run()
    lr, rea = read_mot(out / "standard" / "ik.mot")
    lo, theirs = read_mot(ik)
    rows = [int(np.argmin(np.abs(theirs[:, 0] - t))) for t in rea[:, 0]]
    assert np.abs(theirs[rows, 0] - rea[:, 0]).max() < 1e-3  # rounded TRC stamps vs 150 Hz
    model = osim.Model(model_path)
    coords = model.getCoordinateSet()
    worst = {}
    for i in range(coords.getSize()):
        c = coords.get(i)
        name = c.getName()
        d = rea[:, lr.index(name)] - theirs[rows, lo.index(name)]
        rms = float(np.sqrt(np.mean(d ** 2)))
        translational = c.getMotionType() == osim.Coordinate.Translational
        worst[name] = (rms * 1e3, "mm") if translational else (rms, "deg")
    for name, (v, unit) in worst.items():
        print(f"{name:20} rea - OpenSim(accuracy 1e-8) RMS {v:.4f} {unit}")
    bad = {n: v for n, v in worst.items() if not v[0] < 0.5}
    assert not bad, bad
    # The point of the test: OpenSim's converged pro_sup is at the bound, as rea's.
    for side in "rl":
        assert theirs[rows, lo.index(f"pro_sup_{side}")].min() > 89.5
