"""rea's C3D reader and writer against ezc3d (PyPI), on files the tests generate.

ezc3d writes a trial with known force-plate signals (``ezc3d_fixtures.make_trial``: points
with missing samples, analogs with scale/offset/gen_scale, plates of types 2, 2, 4 and 3,
events); rea reads it through the ``c3d_dump`` example (``cargo run --release --example
c3d_dump``; the Python bindings are not used) and must give ezc3d's values. Then rea rewrites
the file (Intel and DEC floats, Intel integers) and ezc3d must read the same trial back.

Tolerances: rea and ezc3d decode the same 4-byte floats and apply the same formulas in
double precision, so reading agrees to ~1e-15 relative (asserted: 1e-9). Files rea writes
store physical analog values as 4-byte floats with scale 1 (ezc3d's fixture stores raw
values with a scale), so a rewrite changes analogs and plate outputs by float32 rounding
(asserted: 1e-6 of each array's range, 1e-5 for COP and free moment); integer files by
the 16-bit grid (1/16000 of the range; 5e-3 for the free moment, see the parameters). Residual values are not compared: ezc3d 1.7.2 reads a point's residual from the high
byte of its fourth word, the C3D guide (and rea) from the low byte; missing points are.
"""

import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

ezc3d = pytest.importorskip(
    "ezc3d", reason="ezc3d is not installed (pip install ezc3d): rea is not compared with it")

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import ezc3d_fixtures as fx  # noqa: E402

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


@pytest.fixture(scope="session")
def rea_dump():
    """Runs the c3d_dump example (built once, release)."""
    if shutil.which("cargo") is None:
        pytest.skip("cargo is not on PATH: cannot build the c3d_dump example")
    subprocess.run(["cargo", "build", "--release", "-q", "-p", "rea-core", "--example", "c3d_dump"],
                   cwd=REPO, check=True)
    cmd = ["cargo", "run", "--release", "-q", "-p", "rea-core", "--example", "c3d_dump", "--"]

    def run(*args):
        out = subprocess.run(cmd + list(args), cwd=REPO, capture_output=True, text=True)
        assert out.returncode == 0, out.stderr
        return out.stdout

    return run


@pytest.fixture(scope="session")
def trial(tmp_path_factory):
    d = tmp_path_factory.mktemp("c3d")
    return fx.make_trial(str(d / "trial.c3d"))


def arr(x):
    return np.array(x, dtype=float)


def rel_dev(ours, theirs):
    """Largest |ours - theirs| over the largest |theirs| (NaN must match NaN)."""
    ours, theirs = arr(ours), arr(theirs)
    assert ours.shape == theirs.shape
    np.testing.assert_array_equal(np.isnan(ours), np.isnan(theirs))
    ok = ~np.isnan(theirs)
    scale = max(np.abs(theirs[ok]).max(initial=0.0), 1e-300)
    return float(np.abs(ours[ok] - theirs[ok]).max(initial=0.0) / scale)


def test_rea_reads_ezc3d_files_as_ezc3d_does(rea_dump, trial):
    ours = json.loads(rea_dump("dump", trial))
    theirs = fx.ezc3d_reading(trial)
    m = ours["markers"]
    assert m["names"] == theirs["point_labels"] == fx.MARKERS
    assert m["rate"] == theirs["point_rate"] == fx.POINT_RATE
    assert m["units"] == "mm"
    assert rel_dev(m["positions"], theirs["points"]) < 1e-12
    missing_ours = np.isnan(arr(m["positions"])[:, :, 0])
    assert missing_ours.sum() == 5 + fx.N_FRAMES  # LHEE frames 5-9, GONE throughout
    np.testing.assert_array_equal(arr(m["residuals"]) < 0, arr(theirs["residuals"]) < 0)

    a = ours["analog"]
    assert a["labels"] == theirs["analog_labels"] == [c[0] for c in fx.CHANNELS]
    assert a["rate"] == theirs["analog_rate"] == fx.ANALOG_RATE
    assert rel_dev(a["data"], theirs["analogs"]) < 1e-12
    # And the physical values are the ones the fixture wrote (float32 storage).
    assert rel_dev(a["data"], fx.analog_signals()) < 1e-6

    assert "plate_error" not in ours, ours.get("plate_error")
    assert [p["type"] for p in ours["plate_outputs"]] == [p["type"] for p in fx.PLATES]
    for k, (o, e) in enumerate(zip(ours["plate_outputs"], theirs["plates"])):
        assert rel_dev(o["force"], e["force"]) < 1e-12, k
        assert rel_dev(o["moment_at_centre"], e["moment"]) < 1e-12, k
        # ezc3d divides by any f.z; rea gives NaN below 10 N: compare where rea has a COP.
        loaded = np.isfinite(arr(o["cop"])[:, 0])
        assert loaded.sum() > 250
        for ours_key, their_key in (("cop", "center_of_pressure"), ("free_moment", "Tz")):
            assert rel_dev(arr(o[ours_key])[loaded], arr(e[their_key])[loaded]) < 1e-12, k
        # The centre is the mean of ezc3d's corners.
        np.testing.assert_allclose(o["centre"], arr(e["corners"]).mean(axis=0), rtol=0,
                                   atol=1e-12)

    assert [(ev["context"], ev["label"]) for ev in ours["events"]] == \
        [(c, l) for c, l, _ in fx.EVENTS]
    np.testing.assert_allclose([ev["time"] for ev in ours["events"]],
                               [ev["time"] for ev in theirs["events"]], rtol=0, atol=0)


def test_plate_outputs_equal_the_known_signals(rea_dump, trial):
    """The chosen force, COP and free moment come back in the lab frame (float32 storage)."""
    ours = json.loads(rea_dump("dump", trial))
    for k, o in enumerate(ours["plate_outputs"]):
        f, cop, tz, idx = fx.plate_truth(k)
        r = fx.plate_axes(fx.PLATES[k]["turn"])
        centre = np.array(fx.PLATES[k]["centre"]) / 1000.0
        np.testing.assert_allclose(arr(o["force"]), f @ r.T, rtol=0, atol=2e-3)
        loaded = np.abs(f[:, 2]) >= 10.0  # rea's default COP threshold
        assert loaded[idx].sum() > 250
        np.testing.assert_array_equal(np.isfinite(arr(o["cop"])[:, 0]), loaded)
        cop_lab = np.column_stack([cop / 1000.0, np.zeros(len(cop))]) @ r.T + centre
        np.testing.assert_allclose(arr(o["cop"])[loaded], cop_lab[loaded], rtol=0, atol=1e-6)
        t_lab = np.column_stack([np.zeros((len(tz), 2)), tz / 1000.0]) @ r.T
        np.testing.assert_allclose(arr(o["free_moment"])[loaded], t_lab[loaded], rtol=0,
                                   atol=2e-3)


# (processor, integer storage, tolerance of stored values, of COP and free moment). The
# free moment of the type-4 plate mixes six channels through CAL and subtracts nearly equal
# moments, so the 16-bit grid of integer files shows there at ~1e-3 of its range.
@pytest.mark.parametrize("variant", [
    ("intel", False, 1e-6, 1e-5), ("dec", False, 1e-6, 1e-5),
    ("intel", True, 1.0 / 16000, 5e-3)])
def test_ezc3d_reads_what_rea_writes(rea_dump, trial, tmp_path, variant):
    processor, integer, tol, derived_tol = variant
    out = str(tmp_path / f"rea_{processor}_{'int' if integer else 'float'}.c3d")
    args = ["rewrite", trial, out, "--processor", processor] + (["--integer"] if integer else [])
    rea_dump(*args)
    ref, new = fx.ezc3d_reading(trial), fx.ezc3d_reading(out)
    assert new["point_labels"] == ref["point_labels"]
    assert new["analog_labels"] == ref["analog_labels"]
    assert new["point_rate"] == ref["point_rate"] and new["analog_rate"] == ref["analog_rate"]
    point_tol = 0.0 if not integer else tol
    assert rel_dev(new["points"], ref["points"]) <= point_tol
    assert rel_dev(new["analogs"], ref["analogs"]) < tol
    assert len(new["plates"]) == len(ref["plates"])
    for k, (n, r) in enumerate(zip(new["plates"], ref["plates"])):
        for key in ("force", "moment"):
            assert rel_dev(n[key], r[key]) < 10 * tol, (k, key)
        loaded = np.isfinite(arr(r["center_of_pressure"])[:, 0]) & \
            (np.abs(arr(r["force"])[:, 2]) > 10.0)
        for key in ("center_of_pressure", "Tz"):
            assert rel_dev(arr(n[key])[loaded], arr(r[key])[loaded]) < derived_tol, (k, key)
        np.testing.assert_allclose(n["corners"], r["corners"], rtol=1e-7, atol=1e-9)
        np.testing.assert_allclose(n["origin"], r["origin"], rtol=1e-7, atol=1e-9)
    assert new["events"] == ref["events"]
    # And rea reads its own file as ezc3d does.
    ours = json.loads(rea_dump("dump", out))
    assert rel_dev(ours["markers"]["positions"], new["points"]) < 1e-12
    assert rel_dev(ours["analog"]["data"], new["analogs"]) < 1e-12
