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
    assert_same_trial(new, ref, integer, tol, derived_tol)
    # And rea reads its own file as ezc3d does.
    ours = json.loads(rea_dump("dump", out))
    assert rel_dev(ours["markers"]["positions"], new["points"]) < 1e-12
    assert rel_dev(ours["analog"]["data"], new["analogs"]) < 1e-12


def assert_same_trial(new, ref, integer, tol, derived_tol):
    """ezc3d's reading `new` of a file rea wrote equals its reading `ref` of the original,
    to the storage tolerances of the module docs."""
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


# ----------------------------------------------------------------------------- the bindings
# The same comparisons through rea's Python API (rea.read_c3d, rea.write_c3d, C3dData).


@pytest.fixture(scope="session")
def rea_py():
    return pytest.importorskip("rea", reason="rea Python bindings not built (maturin develop)")


def test_read_c3d_matches_ezc3d(rea_py, trial):
    c = rea_py.read_c3d(trial)
    theirs = fx.ezc3d_reading(trial)
    assert c.point_labels == theirs["point_labels"] == fx.MARKERS
    assert c.point_rate == theirs["point_rate"] == fx.POINT_RATE
    assert c.point_units == "mm" and c.first_frame == 1
    assert c.points.shape == (fx.N_FRAMES, len(fx.MARKERS), 3) and c.points.dtype == np.float64
    assert rel_dev(c.points, theirs["points"]) < 1e-12
    np.testing.assert_allclose(c.point_time, np.arange(fx.N_FRAMES) / fx.POINT_RATE, rtol=0, atol=1e-15)
    # Missing: LHEE frames 5-9 and GONE throughout; the residual word says the same.
    assert c.missing.sum() == 5 + fx.N_FRAMES
    np.testing.assert_array_equal(c.missing, np.isnan(arr(theirs["points"])[:, :, 0]))
    np.testing.assert_array_equal(c.residuals < 0, arr(theirs["residuals"]) < 0)
    np.testing.assert_array_equal(c.missing, c.residuals < 0)

    assert c.analog_labels == theirs["analog_labels"] == [ch[0] for ch in fx.CHANNELS]
    assert c.analog_units == [ch[1] for ch in fx.CHANNELS]
    assert c.analog_rate == theirs["analog_rate"] == fx.ANALOG_RATE
    assert c.analogs.shape == (fx.N_SAMPLES, len(fx.CHANNELS))
    assert rel_dev(c.analogs, theirs["analogs"]) < 1e-12
    assert rel_dev(c.analogs, fx.analog_signals()) < 1e-6
    np.testing.assert_allclose(np.diff(c.analog_time), 1.0 / fx.ANALOG_RATE, rtol=1e-12)

    assert [p.plate_type for p in c.force_plates] == [p["type"] for p in fx.PLATES]
    for k, (p, e) in enumerate(zip(c.force_plates, theirs["plates"])):
        assert p.force.shape == (fx.N_SAMPLES, 3)
        assert rel_dev(p.force, e["force"]) < 1e-12, k
        assert rel_dev(p.moment_at_centre, e["moment"]) < 1e-12, k
        loaded = np.isfinite(p.cop[:, 0])
        assert loaded.sum() > 250
        assert rel_dev(p.cop[loaded], arr(e["center_of_pressure"])[loaded]) < 1e-12, k
        assert rel_dev(p.free_moment[loaded], arr(e["Tz"])[loaded]) < 1e-12, k
        np.testing.assert_allclose(p.corners, e["corners"], rtol=0, atol=1e-12)
        np.testing.assert_allclose(p.centre, arr(e["corners"]).mean(axis=0), rtol=0, atol=1e-12)
        np.testing.assert_allclose(p.moment_at_lab_origin, p.moment_at_centre + np.cross(p.centre, p.force),
                                   rtol=0, atol=1e-9)
    assert [(ev.context, ev.label, ev.time) for ev in c.events] == \
        [(ev["context"], ev["label"], ev["time"]) for ev in theirs["events"]]
    assert "60 frames" in repr(c)


def test_read_c3d_cop_threshold_and_plates_off(rea_py, trial):
    c = rea_py.read_c3d(trial, cop_min_force=0.0)
    e = fx.ezc3d_reading(trial)["plates"][0]
    # Without a threshold rea's COP is ezc3d's wherever ezc3d's is finite (|Fz| > 0).
    finite = np.isfinite(arr(e["center_of_pressure"])[:, 0]) & (np.abs(arr(e["force"])[:, 2]) > 1e-9)
    assert rel_dev(c.force_plates[0].cop[finite], arr(e["center_of_pressure"])[finite]) < 1e-9
    bare = rea_py.read_c3d(trial, force_plates=False)
    assert all(p.force is None for p in bare.force_plates) and len(bare.force_plates) == 4
    assert bare.force_plates[2].cal_matrix.shape == (6, 6)
    with pytest.raises(rea_py.SettingsError):
        rea_py.read_c3d(trial, cop_min_force=-1.0)


@pytest.mark.parametrize("variant", [
    ("intel", False, 1e-6, 1e-5), ("dec", False, 1e-6, 1e-5),
    ("intel", True, 1.0 / 16000, 5e-3)])
def test_ezc3d_reads_what_write_c3d_writes(rea_py, trial, tmp_path, variant):
    processor, integer, tol, derived_tol = variant
    out = str(tmp_path / f"py_{processor}_{'int' if integer else 'float'}.c3d")
    rea_py.write_c3d(out, rea_py.read_c3d(trial), processor=processor, integer=integer)
    assert_same_trial(fx.ezc3d_reading(out), fx.ezc3d_reading(trial), integer, tol, derived_tol)


def test_mips_file_reads_as_the_intel_file(rea_py, trial, tmp_path):
    """ezc3d 1.7.2 refuses MIPS (big-endian) files, so there is no oracle here: the same
    trial written big-endian must read back bit for bit as the Intel file does."""
    c = rea_py.read_c3d(trial)
    intel, mips = str(tmp_path / "intel.c3d"), str(tmp_path / "mips.c3d")
    rea_py.write_c3d(intel, c)
    rea_py.write_c3d(mips, c, processor="mips")
    a, b = rea_py.read_c3d(intel), rea_py.read_c3d(mips)
    for key in ("points", "residuals", "analogs"):
        np.testing.assert_array_equal(getattr(a, key), getattr(b, key))
    with open(mips, "rb") as f:
        head = f.read(1024)
    assert head[512 + 3] == 86  # processor code 83 + 3 = MIPS


def test_c3d_built_from_arrays_is_read_by_ezc3d(rea_py, tmp_path):
    rng = np.random.default_rng(5)
    n, spf = 25, 4
    points = rng.uniform(-1.0, 2.0, (n, 3, 3))
    points[3:6, 1] = np.nan
    analogs = rng.normal(0.0, 50.0, (n * spf, 2))
    c = rea_py.C3dData(points, ["A", "B", "C"], 50.0, point_units="m", first_frame=11,
                       analogs=analogs, analog_labels=["emg", "sync"], analog_units=["V", "V"],
                       analog_rate=200.0,
                       events=[rea_py.C3dEvent("Left", "Foot Strike", 0.25)])
    out = str(tmp_path / "built.c3d")
    rea_py.write_c3d(out, c)
    e = ezc3d.c3d(out)
    assert e["parameters"]["POINT"]["LABELS"]["value"] == ["A", "B", "C"]
    assert e["parameters"]["POINT"]["UNITS"]["value"] == ["m"]
    assert e["header"]["points"]["first_frame"] == 10  # ezc3d counts from 0
    theirs = e["data"]["points"][:3].transpose(2, 1, 0)
    np.testing.assert_array_equal(np.isnan(theirs), np.isnan(points))
    ok = ~np.isnan(points)
    # 4-byte float storage.
    np.testing.assert_allclose(theirs[ok], points[ok], rtol=2 ** -23, atol=0)
    np.testing.assert_allclose(e["data"]["analogs"][0].T, analogs, rtol=2 ** -23, atol=1e-12)
    assert float(e["header"]["analogs"]["frame_rate"]) == 200.0
    assert e["parameters"]["EVENT"]["LABELS"]["value"] == ["Foot Strike"]
    back = rea_py.read_c3d(out)
    np.testing.assert_array_equal(back.points, points.astype(np.float32).astype(float))
    np.testing.assert_allclose(back.point_time, (10 + np.arange(n)) / 50.0, rtol=1e-15)
    with pytest.raises(rea_py.ShapeError):
        rea_py.write_c3d(out, rea_py.C3dData(points, ["A", "B"], 50.0))
    with pytest.raises(rea_py.InvalidValueError):
        rea_py.write_c3d(out, c, processor="sparc")


def test_c3d_to_opensim_files(rea_py, trial, tmp_path):
    """C3D -> TRC + GRF .mot + ExternalLoads, as `rea convert` writes them; rea's own
    readers (those rea.run uses) get ezc3d's forces back where the plates are loaded."""
    c = rea_py.read_c3d(trial)
    trc = tmp_path / "trial.trc"
    c.to_markers().write(trc)
    m = rea_py.read_trc(trc)
    assert m.names == fx.MARKERS and m.units == "mm" and m.rate == fx.POINT_RATE
    np.testing.assert_array_equal(np.isnan(m.positions), c.missing[:, :, None].repeat(3, axis=2))
    ok = ~np.isnan(c.points)
    np.testing.assert_allclose(m.positions[ok], c.points[ok], rtol=1e-15, atol=0)

    table, loads = c.to_grf({1: "calcn_r", 2: "calcn_l"}, datafile="grf.mot")
    assert [f.applied_to_body for f in loads.forces] == ["calcn_r", "calcn_l", "plate3", "plate4"]
    assert table.labels[:3] == ["1_ground_force_vx", "1_ground_force_vy", "1_ground_force_vz"]
    table.write(tmp_path / "grf.mot")
    loads.write(tmp_path / "grf.xml")
    grf = rea_py.read_grf(tmp_path / "grf.mot", tmp_path / "grf.xml")
    theirs = fx.ezc3d_reading(trial)["plates"]
    for k, g in enumerate(grf):
        p = c.force_plates[k]
        loaded = np.isfinite(p.cop[:, 0])
        assert rel_dev(g["force"][loaded], arr(theirs[k]["force"])[loaded]) < 1e-12
        assert rel_dev(g["point"][loaded], arr(theirs[k]["center_of_pressure"])[loaded]) < 1e-12
        assert np.all(g["force"][~loaded] == 0.0)
    with pytest.raises(rea_py.InvalidValueError):
        c.to_grf({5: "calcn_r"})


def test_read_c3d_errors(rea_py, trial, tmp_path):
    with pytest.raises(FileNotFoundError):
        rea_py.read_c3d(tmp_path / "missing.c3d")
    with open(trial, "rb") as f:
        data = f.read()
    cut = tmp_path / "cut.c3d"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(rea_py.ParseError) as e:
        rea_py.read_c3d(cut)
    assert "truncated" in str(e.value) and e.value.path == str(cut) and e.value.line > 0
    junk = tmp_path / "junk.c3d"
    junk.write_bytes(b"\x02\x51" + bytes(1000))
    with pytest.raises(rea_py.ParseError, match="not a C3D file"):
        rea_py.read_c3d(junk)
