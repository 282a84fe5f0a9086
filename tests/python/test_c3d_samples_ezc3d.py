"""rea's reading of other labs' C3D files against ezc3d 1.7.2 (issue 13 point 6).

The three files of ``../shared/data/c3d-samples`` (see its README): BTS (6 type-2 plates,
52 % of the point samples missing, Nmm moments), Qualisys (2 type-2 plates, cropped: the
first frame is not 1, 69 analog channels) and a Qualisys file with Kistler type-3 plates
(8 channels each). rea reads them through the ``c3d_dump`` example (as
``test_c3d_ezc3d.py`` does; the Python bindings are not needed) and must give ezc3d's
markers (missing samples included; the labels as OpenSim names, ``r asis`` as ``r_asis``),
analogs, rates, frame counts and each plate's force, moment, centre of pressure and free
moment. Then ``rea convert`` writes the OpenSim files, and ``rea run --c3d`` with the
built-in model refuses them with exit 2: BTS and Qualisys with a message that names the
data's markers (the built-in model has none of these labs' markers; the runs with the marker
sets a lab would bring are tests/python/test_c3d_samples_run.py), FP_Type3 (2 frames) saying
it is too short.

Tolerances: both readers decode the same 4-byte floats and apply the same formulas in
double precision, so values agree to ~1e-15 relative (asserted: 1e-9 of each array's
range), the Kistler plates' COP polynomial (``FORCE_PLATFORM:FPCOPPOLY``) included; their
free moment is compared as ``check_kistler_plate`` says. Centres of pressure and free moments are compared where rea gives them (vertical
force of at least rea's 10 N threshold, below which rea says NaN and ezc3d divides by any
force). The files are read from the shared folder and skipped with a reason when it is
absent; nothing is copied into the repository.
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
sys.path.insert(0, os.path.join(REPO, "tests", "fixtures", "c3d_samples"))
from make_c3d_sample_models import opensim_name  # noqa: E402

SAMPLES = os.path.join(REPO, "..", "shared", "data", "c3d-samples")

# (file, markers, point rate, frames, analog channels, analog rate, plate types, loaded
# plates with their peak vertical force in N from the README, within 2 %).
FILES = [
    ("BTS.c3d", 22, 100.0, 675, 44, 1000.0, [2] * 6, {0: 662, 3: 637, 4: 589}),
    ("Qualisys.c3d", 55, 200.0, 340, 69, 2000.0, [2, 2], {0: 808, 1: 840}),
    ("FP_Type3.c3d", 34, 250.0, 2, 16, 1000.0, [3, 3], {0: 887}),
]


def sample(name):
    path = os.path.join(SAMPLES, name)
    if not os.path.isfile(path):
        pytest.skip(f"shared C3D sample {path} not found; clone shared/ beside the repository")
    return path


@pytest.fixture(scope="session")
def rea_dump():
    if shutil.which("cargo") is None:
        pytest.skip("cargo is not on PATH: cannot build the c3d_dump example")
    subprocess.run(["cargo", "build", "--release", "-q", "-p", "rea-core", "--example", "c3d_dump"],
                   cwd=REPO, check=True)
    exe = os.path.join(REPO, "target", "release", "examples", "c3d_dump")

    def run(*args):
        out = subprocess.run([exe] + list(args), cwd=REPO, capture_output=True, text=True)
        assert out.returncode == 0, out.stderr
        return json.loads(out.stdout)

    return run


@pytest.fixture(scope="session")
def rea_cli():
    if shutil.which("cargo") is None:
        pytest.skip("cargo is not on PATH: cannot build the rea binary")
    subprocess.run(["cargo", "build", "--release", "-q", "-p", "rea-cli"], cwd=REPO, check=True)
    exe = os.path.join(REPO, "target", "release", "rea")

    def run(*args):
        return subprocess.run([exe] + list(args), cwd=REPO, capture_output=True, text=True)

    return run


def opensim_names(labels):
    """ezc3d's labels as rea names its markers (io/c3d `opensim_name`)."""
    return [opensim_name(s) for s in labels]


def _none_to_nan(x):
    if isinstance(x, list):
        return [_none_to_nan(v) for v in x]
    return np.nan if x is None else x


def rel_dev(ours, theirs):
    """Largest |ours - theirs| over the largest |theirs|; NaN must sit where ezc3d's does."""
    ours = np.array(_none_to_nan(ours), dtype=float)
    theirs = np.array(_none_to_nan(theirs), dtype=float)
    assert ours.shape == theirs.shape
    np.testing.assert_array_equal(np.isnan(ours), np.isnan(theirs))
    ok = ~np.isnan(theirs)
    scale = max(np.abs(theirs[ok]).max(initial=0.0), 1e-300)
    return float(np.abs(ours[ok] - theirs[ok]).max(initial=0.0) / scale)


@pytest.mark.parametrize("spec", FILES, ids=[f[0] for f in FILES])
def test_rea_reads_other_labs_c3d_as_ezc3d_does(rea_dump, spec):
    name, n_markers, rate, n_frames, n_channels, analog_rate, types, loaded = spec
    path = sample(name)
    ours = rea_dump("dump", path)
    theirs = fx.ezc3d_reading(path)
    e = ezc3d.c3d(path)

    m = ours["markers"]
    assert m["names"] == opensim_names(theirs["point_labels"]) and len(m["names"]) == n_markers
    if name == "BTS.c3d":
        assert "r asis" in theirs["point_labels"] and "r_asis" in m["names"]
    assert m["rate"] == theirs["point_rate"] == rate
    assert m["units"] == "mm"
    pos = np.array(_none_to_nan(m["positions"]), dtype=float)
    assert pos.shape == (n_frames, n_markers, 3)
    # Frame numbers: ezc3d counts from 0, the C3D header (and rea) from 1.
    assert m["first_frame"] == e["header"]["points"]["first_frame"] + 1
    np.testing.assert_allclose(m["time"][0], m["first_frame"] / rate - 1.0 / rate, rtol=0,
                               atol=1e-12)
    assert rel_dev(m["positions"], theirs["points"]) < 1e-9
    missing = np.isnan(pos[:, :, 0])
    if name == "BTS.c3d":
        assert 0.50 < missing.mean() < 0.54, missing.mean()  # README: 52 % missing
    np.testing.assert_array_equal(missing, np.isnan(np.array(_none_to_nan(theirs["points"]),
                                                             dtype=float)[:, :, 0]))

    a = ours["analog"]
    assert a["labels"] == theirs["analog_labels"] and len(a["labels"]) == n_channels
    assert a["rate"] == theirs["analog_rate"] == analog_rate
    data = np.array(_none_to_nan(a["data"]), dtype=float)
    assert data.shape == (n_frames * int(analog_rate / rate), n_channels)
    assert rel_dev(a["data"], theirs["analogs"]) < 1e-9

    assert "plate_error" not in ours, ours.get("plate_error")
    assert [p["type"] for p in ours["plate_outputs"]] == types
    assert len(theirs["plates"]) == len(types)
    for k, (o, t) in enumerate(zip(ours["plate_outputs"], theirs["plates"])):
        force = np.array(o["force"], dtype=float)
        assert rel_dev(o["force"], t["force"]) < 1e-9, k
        assert rel_dev(o["moment_at_centre"], t["moment"]) < 1e-9, k
        np.testing.assert_allclose(o["centre"], np.array(t["corners"]).mean(axis=0), rtol=0,
                                   atol=1e-9)
        cop = np.array(_none_to_nan(o["cop"]), dtype=float)
        on = np.isfinite(cop[:, 0])
        if k in loaded:
            peak = np.abs(force).max(axis=0).max()
            assert abs(peak - loaded[k]) < 0.02 * loaded[k], (k, peak)
            assert on.any(), k
            cop_t = np.array(_none_to_nan(t["center_of_pressure"]), dtype=float)[on]
            assert rel_dev(cop[on], cop_t) < 1e-9, k
            free = np.array(_none_to_nan(o["free_moment"]), dtype=float)[on]
            tz = np.array(_none_to_nan(t["Tz"]), dtype=float)[on]
            if types[k] != 3:
                assert rel_dev(free, tz) < 1e-9, k
                continue
            check_kistler_plate(o, t, on, cop[on], free, tz)
        else:
            assert np.abs(force).max() < 20.0, (k, np.abs(force).max())


def check_kistler_plate(o, t, on, cop, free, tz):
    """A type-3 plate of a file with ``FORCE_PLATFORM:FPCOPPOLY`` (FP_Type3.c3d): both
    readers apply Kistler's COP polynomial, so the COPs agree (asserted above, 1e-9; measured
    1e-16 relative: both evaluate the same float32 inputs in double precision). The free
    moment: ezc3d's ``Tz`` is the whole moment about the corrected COP, M + F x (COP - centre),
    whose tangential part F_n (dy, -dx) (0.40 N m here) is the sensors' moment error the
    correction removes; rea's is its normal component (Kistler's Tz, the force_plate module
    docs). Asserted: rea's free moment is the normal part of ezc3d's, ezc3d's is rea's
    moment about rea's COP, and the correction is material (the COP moved by more than
    0.3 mm from the sensors' -My/Fz, Mx/Fz; measured 0.44 mm)."""
    r = np.array(o["lab_from_plate"], dtype=float)
    n = r[:, 2]
    assert rel_dev(free, (tz @ n)[:, None] * n) < 1e-9
    force = np.array(o["force"], dtype=float)[on]
    m_c = np.array(o["moment_at_centre"], dtype=float)[on]
    arm = cop - np.array(o["centre"], dtype=float)
    assert rel_dev(m_c + np.cross(force, arm), tz) < 1e-9
    f_p, m_p = force @ r, m_c @ r  # plate frame
    raw = np.column_stack([-m_p[:, 1] / f_p[:, 2], m_p[:, 0] / f_p[:, 2]])
    moved = np.linalg.norm(raw - (arm @ r)[:, :2], axis=1).max()
    assert 3e-4 < moved < 1e-2, moved
    tangential = np.linalg.norm(tz - (tz @ n)[:, None] * n, axis=1).max()
    assert 0.1 < tangential < 1.0, tangential
    assert o["type"] == 3 and len(t["Tz"]) == len(o["free_moment"])


def test_bts_has_a_y_up_lab_and_qualisys_a_z_up_one(rea_dump):
    """The vertical force sits on y in BTS's lab, on z in Qualisys's (README): what
    `--z-up-to-y-up` is for."""
    bts = np.array(rea_dump("dump", sample("BTS.c3d"))["plate_outputs"][0]["force"])
    qtm = np.array(rea_dump("dump", sample("Qualisys.c3d"))["plate_outputs"][0]["force"])
    assert np.abs(bts).max(axis=0).argmax() == 1
    assert np.abs(qtm).max(axis=0).argmax() == 2


def read_trc(path):
    """A TRC's marker labels and positions (frames x markers x 3), empty fields as NaN."""
    with open(path) as f:
        lines = f.read().splitlines()
    labels = [s for s in lines[3].split("\t")[2:] if s]
    rows = []
    for line in lines[5:]:
        if not line.strip():
            continue
        fields = line.split("\t")[2:2 + 3 * len(labels)]
        fields += [""] * (3 * len(labels) - len(fields))
        rows.append([float(v) if v.strip() else np.nan for v in fields])
    return labels, np.array(rows).reshape(len(rows), len(labels), 3)


@pytest.mark.parametrize("spec", FILES, ids=[f[0] for f in FILES])
def test_convert_and_run_on_other_labs_c3d(rea_cli, tmp_path, spec):
    name, n_markers, rate, n_frames = spec[:4]
    path = sample(name)
    trc, mot, xml = tmp_path / "m.trc", tmp_path / "grf.mot", tmp_path / "grf.xml"
    out = rea_cli("convert", path, "--markers", str(trc), "--grf", str(mot),
                  "--external-loads", str(xml))
    assert out.returncode == 0, out.stderr
    labels, pos = read_trc(trc)
    theirs = fx.ezc3d_reading(path)
    assert labels == opensim_names(theirs["point_labels"])
    ref = np.array(_none_to_nan(theirs["points"]), dtype=float) * 1000.0  # TRC in mm
    assert pos.shape == ref.shape
    np.testing.assert_array_equal(np.isnan(pos), np.isnan(ref))
    ok = ~np.isnan(ref)
    # The TRC's decimal text: rea writes enough digits for float32 values in mm.
    np.testing.assert_allclose(pos[ok], ref[ok], rtol=1e-6, atol=1e-6)
    assert mot.stat().st_size > 0 and xml.stat().st_size > 0

    # The built-in model has none of these labs' markers: `rea run --c3d` is an input error
    # (exit 2) naming the data's markers, and writes nothing; FP_Type3's 2 frames are
    # refused first, as too short (issue 13: before, it was called "a static trial" once a
    # model had its markers).
    res = rea_cli("run", "--c3d", path, "--out", str(tmp_path / "run"))
    assert res.returncode == 2, (res.returncode, res.stderr)
    if n_frames < 6:
        assert f"too short: {n_frames} frames" in res.stderr, res.stderr
        assert "at least 6 frames" in res.stderr, res.stderr
        assert name in res.stderr, res.stderr
    else:
        assert "expected at least 3 of the model's markers" in res.stderr, res.stderr
        assert "--marker-set" in res.stderr, res.stderr
        assert theirs["point_labels"][0] in res.stderr, res.stderr
    assert not (tmp_path / "run" / "summary.json").exists()
