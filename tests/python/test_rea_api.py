"""The REA Python API: rea.solve, rea.run, IK, filtering, the lab-file readers/writers.

Inputs come from rea.synthesize (the built-in synthetic gait, dynamically consistent with its
reactions). Oracles: the known truth of the synthetic trial; Pinocchio (an independent
rigid-body dynamics library) for the pelvis residual of the REA solution; scipy's filtfilt
for the zero-lag filter.

Tolerances: noise-free consistent input must come back within 1e-4 (rad or m; the
optimiser's stopping tolerances are far below) with residuals below 1e-6 (N, Nm: the frame
step eliminates them to round-off, ~1e-10 observed). The Pinocchio residual of the REA
solution is compared at the same 1e-6: two exact recursive algorithms differ by round-off.
"""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

import rea

MODEL = rea.Model.builtin(1.75, 72.0)
ROOT = ["pelvis_tx", "pelvis_ty", "pelvis_tz", "pelvis_tilt", "pelvis_list", "pelvis_rotation"]


@pytest.fixture(scope="module")
def trial():
    return rea.synthesize(MODEL, duration=1.0)


def solve_args(t, **over):
    args = dict(time=t["time"], q=t["q"], qd=t["qd"], qdd=t["qdd"], contacts=t["contacts"])
    args.update(over)
    return args


# ----------------------------------------------------------------------------- synthesize


def test_synthesize_shapes(trial):
    n = trial["time"].size
    assert n == 121
    assert trial["q"].shape == trial["tau"].shape == (n, MODEL.nq)
    assert trial["markers"].shape == (n, MODEL.n_markers, 3)
    assert trial["coordinate_names"] == MODEL.coordinate_names
    assert {c["segment"] for c in trial["contacts"]} == {"calcn_r", "calcn_l"}
    for c in trial["contacts"]:
        assert c["on"].dtype == bool and c["force"].shape == (n, 3)
    # Consistent: no root forces.
    root = [MODEL.coordinate_names.index(c) for c in ROOT]
    assert np.max(np.abs(trial["tau"][:, root])) < 1e-6


# ----------------------------------------------------------------------------- solve


def test_consistent_input_returns_the_truth(trial):
    res = rea.solve(MODEL, markers=trial["markers_true"], optimize="pelvis", **solve_args(trial))
    assert isinstance(res, rea.ReaResult)
    n = trial["time"].size
    assert res.q.shape == res.moments.shape == (n, MODEL.nq)
    assert res.residual_after.shape == res.residual_before.shape == (n, 6)
    assert res.marker_errors.shape == (n, MODEL.n_markers)
    assert np.max(np.abs(res.q - trial["q"])) < 1e-4
    assert np.max(np.abs(res.residual_after)) < 1e-6
    assert np.max(np.abs(res.offset)) < 1e-4
    assert res.coordinate_names == MODEL.coordinate_names
    assert res.optimizer["mode"] == "pelvis"
    assert set(res.timings) >= {"setup", "optimize", "finalize", "total"}
    assert [c["segment"] for c in res.contacts] == [c["segment"] for c in trial["contacts"]]
    s = res.summary()
    json.dumps(s)
    assert s["residuals_after"]["FY"]["max"] < 1e-6


def _pinocchio_pelvis_forces(res, tmp_path):
    """The six pelvis generalized forces of Pinocchio's RNEA on the REA motion with the
    adjusted reactions, per frame."""
    pin = pytest.importorskip("pinocchio", reason="Pinocchio (PyPI 'pin') is the oracle here")
    from test_core_pinocchio import Pair

    path = tmp_path / "builtin.urdf"
    MODEL.to_urdf(str(path))
    pair = Pair(MODEL, str(path), ROOT)
    root = [MODEL.coordinate_names.index(c) for c in ROOT]
    out = np.empty((res.time.size, 6))
    for k in range(res.time.size):
        q = pair.to_pin(res.q[k])
        pin.forwardKinematics(pair.pin, pair.data, q)
        fext = pin.StdVec_Force()
        for _ in range(pair.pin.njoints):
            fext.append(pin.Force.Zero())
        for c in res.contacts:
            if not c["on"][k]:
                continue
            s = MODEL.segment_names.index(c["segment"])
            j = pair.pin.frames[pair.frame[s]].parentJoint
            f, p, m = c["force"][k], c["point"][k], c["moment"][k]
            world = pin.Force(f, m + np.cross(p, f))
            fext[j] = fext[j] + pair.data.oMi[j].actInv(world)
        tau = pin.rnea(pair.pin, pair.data, q, pair.to_pin(res.qd[k]), pair.to_pin(res.qdd[k]), fext)
        out[k] = pair.from_pin(tau)[root]
    return out


def test_residuals_vanish_by_pinocchio(trial, tmp_path):
    # Biased reactions (10 N forward on each foot): standard inverse dynamics has residuals,
    # REA must remove them; Pinocchio checks the REA motion + reactions independently.
    contacts = [dict(c, force=c["force"] + np.where(c["on"][:, None], [10.0, 0.0, 3.0], 0.0)) for c in trial["contacts"]]
    # Without optimisation REA absorbs the bias by bending the motion (the pelvis drifts):
    # residual-free but not the measured motion, so the verdict fails; strict=False returns it.
    with pytest.warns(rea.ReaWarning, match="does not track"):
        res = rea.solve(MODEL, **solve_args(trial, contacts=contacts), optimize="none", strict=False)
    assert res.fidelity["verdict"] == "fail"
    assert np.max(np.abs(res.residual_before[:, :3])) > 5.0
    assert np.max(np.abs(res.residual_after)) < 1e-6
    pelvis = _pinocchio_pelvis_forces(res, tmp_path)
    assert np.max(np.abs(pelvis)) < 1e-6, np.max(np.abs(pelvis), axis=0)
    # And the same forces are rea's own moments on the root coordinates.
    root = [MODEL.coordinate_names.index(c) for c in ROOT]
    assert np.max(np.abs(res.moments[:, root])) < 1e-6


def test_progress_callback_is_called(trial):
    calls = []
    markers = trial["markers_true"] + 0.002
    res = rea.solve(
        MODEL,
        markers=markers,
        progress=lambda i, e, c: calls.append((i, e, c)),
        # All three offset components, as the paper estimates them (rea's default leaves
        # the vertical one out).
        settings={"optimize": "pelvis", "max_evaluations": 600, "offset_bound": [0.05] * 3},
        **solve_args(trial),
    )
    assert calls, "progress was never called"
    it, ev, cost = calls[-1]
    assert isinstance(it, int) and isinstance(ev, int) and isinstance(cost, float)
    assert ev <= res.optimizer["evaluations"]
    # The 2 mm offset is found.
    np.testing.assert_allclose(res.offset, [-0.002] * 3, atol=2e-4)


def test_raising_callback_cancels_and_reraises(trial):
    calls = []

    class Stop(Exception):
        pass

    def progress(i, e, c):
        calls.append(i)
        raise Stop("stop here")

    with pytest.raises(Stop, match="stop here"):
        rea.solve(MODEL, markers=trial["markers_true"] + 0.002, progress=progress, **solve_args(trial))
    assert len(calls) == 1


def test_errors(trial):
    n = trial["time"].size
    with pytest.raises(rea.ShapeError, match="qd"):
        rea.solve(MODEL, **solve_args(trial, qd=trial["qd"][:, :-1]))
    with pytest.raises(rea.ShapeError, match="markers"):
        rea.solve(MODEL, markers=np.zeros((n, 3, 3)), **solve_args(trial))
    with pytest.raises(rea.ShapeError, match="force"):
        bad = [dict(trial["contacts"][0], force=np.zeros((n - 1, 3)))]
        rea.solve(MODEL, **solve_args(trial, contacts=bad))
    with pytest.raises(rea.UnknownNameError, match="nose"):
        rea.solve(MODEL, **solve_args(trial, contacts=[dict(trial["contacts"][0], segment="nose")]))
    with pytest.raises(rea.SettingsError, match="bogus") as e:
        rea.solve(MODEL, bogus=1, **solve_args(trial))
    assert e.value.name == "bogus"
    with pytest.raises(rea.SettingsError) as e:
        rea.solve(MODEL, optimize="sideways", **solve_args(trial))
    assert e.value.name == "optimize"
    with pytest.raises(rea.SettingsError) as e:
        rea.solve(MODEL, kp=-1.0, **solve_args(trial))
    assert e.value.name == "kp"
    t = trial["time"].copy()
    t[5] = t[4]
    with pytest.raises(rea.InvalidValueError, match="time"):
        rea.solve(MODEL, **solve_args(trial, time=t))


def test_to_dataframe(trial):
    pytest.importorskip("pandas")
    res = rea.solve(MODEL, **solve_args(trial), optimize="none")
    df = res.to_dataframe()
    names = MODEL.coordinate_names
    kinds = MODEL.coordinate_kinds
    assert list(df.columns) == names + [f"{n}_{'moment' if k == 'rotational' else 'force'}" for n, k in zip(names, kinds)]
    assert df.shape == (trial["time"].size, 2 * MODEL.nq)
    np.testing.assert_allclose(df["knee_angle_r"], np.degrees(res.coordinates["knee_angle_r"]))
    np.testing.assert_allclose(df["pelvis_tx"], res.coordinates["pelvis_tx"])  # metres stay
    np.testing.assert_allclose(res.to_dataframe(degrees=False)["knee_angle_r"], res.coordinates["knee_angle_r"])


# ----------------------------------------------------------------------------- IK, filter


def test_inverse_kinematics_recovers_the_truth(trial):
    k = slice(0, 8)
    ik = rea.inverse_kinematics(MODEL, trial["markers_true"][k])
    assert ik.q.shape == (8, MODEL.nq)
    assert ik.marker_errors.shape == (8, MODEL.n_markers)
    assert np.max(ik.rms) < 1e-6
    assert np.max(np.abs(ik.q - trial["q"][k])) < 1e-5
    with pytest.raises(rea.SettingsError, match="nope"):
        rea.inverse_kinematics(MODEL, trial["markers_true"][k], nope=3)
    with pytest.raises(rea.ShapeError):
        rea.inverse_kinematics(MODEL, trial["markers_true"][k, :5])


def test_filter_matches_scipy():
    signal = pytest.importorskip("scipy.signal")
    rng = np.random.default_rng(0)
    x = np.cumsum(rng.normal(size=(300, 4)), axis=0)
    b, a = signal.butter(2, 6.0 / (120.0 / 2))
    expected = signal.filtfilt(b, a, x, axis=0)
    np.testing.assert_allclose(rea.filter(x, 6.0, 120.0), expected, rtol=0, atol=1e-9 * np.abs(x).max())
    np.testing.assert_allclose(rea.filter(x[:, 1], 6.0, 120.0), expected[:, 1], rtol=0, atol=1e-9 * np.abs(x).max())
    with pytest.raises(rea.InvalidValueError):
        rea.filter(x, 70.0, 120.0)
    with pytest.raises(rea.ShapeError):
        rea.filter(np.zeros((10, 2, 2)), 6.0, 120.0)


# ----------------------------------------------------------------------------- files


def test_trc_round_trip(tmp_path, trial):
    pos = trial["markers"][:20].copy()
    pos[3, 2] = np.nan
    path = tmp_path / "m.trc"
    rea.write_trc(path, pos, MODEL.marker_names, 120.0, units="mm")
    m = rea.read_trc(path)
    assert m.names == MODEL.marker_names
    assert m.rate == 120.0 and m.units == "mm"
    np.testing.assert_allclose(m.time, np.arange(20) / 120.0, atol=1e-12)
    assert np.isnan(m.positions[3, 2]).all()
    np.testing.assert_array_equal(np.isnan(m.positions), np.isnan(pos))
    np.testing.assert_allclose(m.positions, pos, rtol=0, atol=1e-12)
    with pytest.raises(rea.ShapeError):
        rea.write_trc(path, pos[:, :3], MODEL.marker_names, 120.0)
    with pytest.raises(FileNotFoundError):
        rea.read_trc(tmp_path / "missing.trc")


def test_storage_round_trip(tmp_path):
    time = np.arange(10) / 100.0
    data = np.random.default_rng(1).normal(size=(10, 3))
    path = tmp_path / "t.sto"
    rea.write_storage(path, time, data, ["a", "b", "c"], in_degrees=True, name="tbl")
    t = rea.read_storage(path)
    assert t.labels == ["a", "b", "c"] and t.in_degrees and t.name == "tbl"
    np.testing.assert_array_equal(t.time, time)
    np.testing.assert_array_equal(t.data, data)
    np.testing.assert_array_equal(t.column("b"), data[:, 1])
    with pytest.raises(rea.UnknownNameError):
        t.column("z")
    pytest.importorskip("pandas")
    df = t.to_dataframe()
    assert list(df.columns) == ["a", "b", "c"] and df.index.name == "time"
    with pytest.raises(rea.ShapeError):
        rea.write_storage(path, time, data[:, :2], ["a", "b", "c"])


EXTERNAL_LOADS = """<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="40000">
  <ExternalLoads name="externalloads">
    <objects>
      <ExternalForce name="right">
        <applied_to_body>calcn_r</applied_to_body>
        <force_expressed_in_body>ground</force_expressed_in_body>
        <point_expressed_in_body>ground</point_expressed_in_body>
        <force_identifier>ground_force_v</force_identifier>
        <point_identifier>ground_force_p</point_identifier>
        <torque_identifier>ground_torque_</torque_identifier>
        <data_source_name>grf.mot</data_source_name>
      </ExternalForce>
      <ExternalForce name="left">
        <applied_to_body>calcn_l</applied_to_body>
        <force_expressed_in_body>ground</force_expressed_in_body>
        <point_expressed_in_body>ground</point_expressed_in_body>
        <force_identifier>1_ground_force_v</force_identifier>
        <point_identifier>1_ground_force_p</point_identifier>
        <torque_identifier>1_ground_torque_</torque_identifier>
        <data_source_name>grf.mot</data_source_name>
      </ExternalForce>
    </objects>
    <groups />
    <datafile>grf.mot</datafile>
  </ExternalLoads>
</OpenSimDocument>
"""


def write_lab_files(d, t):
    """The synthetic trial as lab files (TRC in mm, GRF .mot, ExternalLoads XML)."""
    rea.write_trc(d / "trial.trc", t["markers"], t["marker_names"], 120.0, units="mm")
    labels, cols = [], []
    by_seg = {c["segment"]: c for c in t["contacts"]}
    for prefix, seg in [("", "calcn_r"), ("1_", "calcn_l")]:
        c = by_seg[seg]
        on = c["on"][:, None]
        for ident, v in [("ground_force_v", np.where(on, c["force"], 0.0)), ("ground_force_p", c["point"]), ("ground_torque_", np.where(on, c["moment"], 0.0))]:
            labels += [f"{prefix}{ident}{ax}" for ax in "xyz"]
            cols.append(v)
    rea.write_storage(d / "grf.mot", t["time"], np.hstack(cols), labels, name="grf")
    (d / "grf.xml").write_text(EXTERNAL_LOADS)
    return np.hstack(cols), labels


def test_read_grf(tmp_path, trial):
    data, labels = write_lab_files(tmp_path, trial)
    grf = rea.read_grf(tmp_path / "grf.mot", tmp_path / "grf.xml")
    assert [g["name"] for g in grf] == ["right", "left"]
    assert [g["body"] for g in grf] == ["calcn_r", "calcn_l"]
    np.testing.assert_array_equal(grf[1]["force"], data[:, labels.index("1_ground_force_vx") :][:, :3])
    np.testing.assert_array_equal(grf[0]["time"], trial["time"])


@pytest.fixture(scope="module")
def lab_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("lab")
    t = rea.synthesize(MODEL, duration=2.2)
    write_lab_files(d, t)
    calls = []
    res = rea.run(
        MODEL,
        markers=d / "trial.trc",
        grf=d / "grf.mot",
        external_loads=d / "grf.xml",
        window="cycle",
        optimize="pelvis",
        progress=lambda *a: calls.append(a),
    )
    return d, t, res, calls


def test_run_end_to_end(lab_run):
    d, t, res, calls = lab_run
    assert isinstance(res, rea.RunResult) and isinstance(res.rea, rea.ReaResult)
    assert calls
    first, last = res.window
    assert 0 <= first < last < t["time"].size
    np.testing.assert_allclose(res.rea.time, t["time"][first : last + 1])
    assert res.ik.q.shape == (t["time"].size, MODEL.nq)
    assert np.nanmax(res.ik.rms) < 1e-6  # noise-free markers
    # The filtered, spline-differentiated inputs are not exactly consistent; REA makes them so.
    assert np.max(np.abs(res.rea.residual_after)) < 1e-6
    # Small kinematic change: well under 1 deg / 1 cm on every coordinate.
    assert np.max(res.rea.rms_change) < 0.01
    s = res.summary()
    assert {i["role"] for i in s["inputs"]} == {"markers", "grf", "external_loads"}
    assert all(len(i["sha256"]) == 64 for i in s["inputs"])
    assert s["settings"]["rea"]["optimize"] == "pelvis"
    assert s["settings"]["window"] == "cycle"


def test_run_save(lab_run, tmp_path):
    _, _, res, _ = lab_run
    out = tmp_path / "out"
    res.save(out)
    for f in ["kinematics.mot", "moments.sto", "summary.json", "report.html"]:
        assert (out / f).is_file(), f
    k = rea.read_storage(out / "kinematics.mot")
    assert k.labels[: MODEL.nq] == MODEL.coordinate_names
    saved = json.loads((out / "summary.json").read_text())
    assert saved["residuals_after"] == res.summary()["residuals_after"]


def test_run_plot(lab_run):
    mpl = pytest.importorskip("matplotlib")
    mpl.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.figure import Figure

    fig = lab_run[2].plot()
    assert isinstance(fig, Figure)
    assert len([a for a in fig.axes if a.has_data()]) >= 5
    plt.close(fig)


def test_run_from_given_kinematics_and_auto_assigned_plates(lab_run, tmp_path):
    d, t, ref, _ = lab_run
    # The IK result of the reference run as the given kinematics (OpenSim layout, degrees).
    ref.save(tmp_path / "ref")
    ik = tmp_path / "ref" / "standard" / "ik.mot"
    # (standard/ik.mot holds the analysed window only: run all of it.)
    res = rea.run(MODEL, grf=d / "grf.mot", external_loads=d / "grf.xml", kinematics=ik)
    assert np.max(np.abs(res.rea.residual_after)) < 1e-6
    assert {i["role"] for i in res.summary()["inputs"]} == {"kinematics", "grf", "external_loads"}
    # The GRF file alone: its two plates go to the feet the ExternalLoads would name.
    res = rea.run(MODEL, markers=d / "trial.trc", grf=d / "grf.mot", window="cycle")
    feet = {a["plate"]: a["foot"] for a in res.summary()["plate_assignments"]}
    assert feet == {"ground_force": "calcn_r", "1_ground_force": "calcn_l"}
    np.testing.assert_allclose(res.rea.residual_before, ref.rea.residual_before, atol=1e-6)
    with pytest.raises(rea.ReaError, match="motion"):
        rea.run(MODEL, grf=d / "grf.mot")


def test_run_settings_and_errors(tmp_path, trial):
    write_lab_files(tmp_path, trial)
    files = dict(markers=tmp_path / "trial.trc", grf=tmp_path / "grf.mot", external_loads=tmp_path / "grf.xml")
    with pytest.raises(rea.SettingsError) as e:
        rea.run(MODEL, **files, bogus=2)
    assert e.value.name == "bogus"
    with pytest.raises(rea.SettingsError) as e:
        rea.run(MODEL, **files, contact_threshold="x")
    assert e.value.name == "contact_threshold"
    with pytest.raises(FileNotFoundError):
        rea.run(MODEL, markers=tmp_path / "none.trc", grf=files["grf"], external_loads=files["external_loads"])
    res = rea.run(MODEL, **files, window=(0.1, 0.4), optimize="none", filter={"coordinate_cutoff_hz": 8.0})
    assert res.rea.time[0] >= 0.1 - 1e-9 and res.rea.time[-1] <= 0.4 + 1e-9
    assert res.summary()["settings"]["filter"]["coordinate_cutoff_hz"] == 8.0


def test_solve_releases_the_gil(trial):
    import threading

    out = {}
    markers = trial["markers_true"] + 0.002
    th = threading.Thread(
        target=lambda: out.setdefault("res", rea.solve(MODEL, markers=markers, **solve_args(trial)))
    )
    ticks = 0
    th.start()
    while th.is_alive():
        ticks += 1
        th.join(0.001)
    assert "res" in out
    assert ticks > 5, ticks  # the main thread ran while REA was solving


# ----------------------------------------------------------------------------- fidelity


def test_every_result_carries_its_fidelity_verdict(lab_run, trial):
    _, _, res, _ = lab_run
    f = res.fidelity
    assert f["verdict"] == "pass", f
    assert f == res.summary()["fidelity"] == res.rea.fidelity
    names = [c["name"] for c in f["checks"]]
    assert "marker_rms_increase" in names and "rotation_rms_change" in names
    for c in f["checks"]:
        assert {"name", "value", "threshold", "unit", "status"} <= set(c), c
    r = rea.solve(MODEL, markers=trial["markers_true"], optimize="pelvis", **solve_args(trial))
    assert r.fidelity["verdict"] == "pass", r.fidelity
    assert r.summary()["fidelity"] == r.fidelity


def test_a_failing_verdict_raises_fidelity_error_carrying_the_result(tmp_path):
    # The right foot's plate shifted by 0.3 m (its centre of pressure): the moment arm can
    # only be matched by bending the motion. (Markers scaled by 1/1000, the case this test
    # used before, are now refused up front as a units problem: test_plausibility.py.)
    t = rea.synthesize(MODEL, duration=2.2)
    shifted = [
        dict(c, point=c["point"] + np.array([0.3, 0.0, 0.0])) if c["segment"] == "calcn_r" else c
        for c in t["contacts"]
    ]
    write_lab_files(tmp_path, dict(t, contacts=shifted))
    files = dict(markers=tmp_path / "trial.trc", grf=tmp_path / "grf.mot", external_loads=tmp_path / "grf.xml")
    with pytest.raises(rea.FidelityError, match="does not track the measurement") as e:
        rea.run(MODEL, **files, window="cycle")
    assert isinstance(e.value, rea.ReaError)
    res = e.value.result
    assert isinstance(res, rea.RunResult)
    assert e.value.fidelity["verdict"] == res.fidelity["verdict"] == "fail"
    assert {c["name"]: c["status"] for c in res.fidelity["checks"]}["rotation_rms_change"] == "fail"
    # Nothing is lost: the result can still be saved, marked.
    res.save(tmp_path / "out")
    assert json.loads((tmp_path / "out" / "summary.json").read_text())["fidelity"]["verdict"] == "fail"
    with pytest.warns(rea.ReaWarning, match="does not track"):
        res = rea.run(MODEL, **files, window="cycle", strict=False)
    assert res.fidelity["verdict"] == "fail"


def test_fidelity_limits_are_settings(trial):
    args = dict(markers=trial["markers_true"], optimize="pelvis", **solve_args(trial))
    with pytest.warns(rea.ReaWarning, match="rotation_rms_change"):
        r = rea.solve(MODEL, fidelity={"rotation_rms_change": {"warn": 1e-12, "fail": 1.0}}, **args)
    assert r.fidelity["verdict"] == "warn"
    with pytest.raises(rea.FidelityError, match="rotation_rms_change") as e:
        rea.solve(MODEL, fidelity={"rotation_rms_change": {"warn": 1e-12, "fail": 1e-12}}, **args)
    assert isinstance(e.value.result, rea.ReaResult)
    with pytest.raises(rea.SettingsError):
        rea.solve(MODEL, fidelity={"bogus": 1.0}, **args)
