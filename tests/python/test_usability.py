"""Issue 18: Python that a gait researcher enjoys. One section per point of the issue, in
its order; each test failed before the point was built.

Inputs: rea.synthesize (the built-in synthetic gait, dynamically consistent with its
reactions) and its lab files (tests/python/test_rea_api.py's write_lab_files).
"""

from __future__ import annotations

import inspect
import json
import os
import warnings

import numpy as np
import pytest

import rea
from test_rea_api import solve_args, trial, write_lab_files  # noqa: F401  (trial: a fixture)

MODEL = rea.Model.builtin(1.75, 72.0)
NAMES = MODEL.coordinate_names


def solve(t, **kw):
    return rea.solve(MODEL, **solve_args(t, **kw))


# ------------------------------------------------------------------ 1. labelled inputs


def test_dataframe_inputs_are_aligned_by_column_label(trial):
    pd = pytest.importorskip("pandas")
    ref = solve(trial, optimize="none")
    frames = {k: pd.DataFrame(trial[k], columns=NAMES).iloc[:, ::-1] for k in ("q", "qd", "qdd")}
    res = solve(trial, optimize="none", **frames)
    np.testing.assert_array_equal(res.moments, ref.moments)
    # numpy arrays keep their positional meaning.
    np.testing.assert_array_equal(solve(trial, optimize="none", q=np.asarray(trial["q"])).moments, ref.moments)
    with pytest.raises(rea.UnknownNameError, match="knee_flexion_r.*missing model coordinates: knee_angle_r"):
        solve(trial, q=frames["q"].rename(columns={"knee_angle_r": "knee_flexion_r"}))
    with pytest.raises(rea.UnknownNameError, match="missing model coordinates: ankle_angle_l"):
        solve(trial, qd=frames["qd"].drop(columns="ankle_angle_l"))


def test_marker_frames_and_dataarrays_are_aligned_by_name(trial):
    pd = pytest.importorskip("pandas")
    ref = rea.inverse_kinematics(MODEL, trial["markers_true"][:4])
    cols = pd.MultiIndex.from_product([MODEL.marker_names, ["x", "y", "z"]])
    df = pd.DataFrame(trial["markers_true"][:4].reshape(4, -1), columns=cols)
    shuffled = df[[c for m in MODEL.marker_names[::-1] for c in [(m, "x"), (m, "y"), (m, "z")]]]
    np.testing.assert_array_equal(rea.inverse_kinematics(MODEL, shuffled).q, ref.q)
    with pytest.raises(rea.UnknownNameError, match="missing model markers"):
        rea.inverse_kinematics(MODEL, df.drop(columns=MODEL.marker_names[3], level=0))
    xr = pytest.importorskip("xarray")
    q = xr.DataArray(trial["q"][:, ::-1], dims=("time", "coordinate"), coords={"coordinate": NAMES[::-1]})
    np.testing.assert_array_equal(solve(trial, optimize="none", q=q).q[0], solve(trial, optimize="none").q[0])
    m = xr.DataArray(trial["markers_true"][:4, ::-1], dims=("time", "marker", "axis"),
                     coords={"marker": MODEL.marker_names[::-1]})
    np.testing.assert_array_equal(rea.inverse_kinematics(MODEL, m).q, ref.q)


# ------------------------------------------------------------------ 2. one warning channel


def test_non_convergence_warns_and_is_kept_on_the_result(trial, lab):
    with pytest.warns(rea.ReaWarning, match="optimizer_not_converged") as w:
        r = solve(trial, markers=trial["markers_true"] + 0.002, max_evaluations=3)
    assert r.optimizer["status"] == "MaxEvaluations"
    assert any("optimizer_not_converged" in m for m in r.warnings)
    assert [str(x.message) for x in w if issubclass(x.category, rea.ReaWarning)] == r.warnings
    _, files, _, _ = lab
    # A whole-trial run stopped at its budget: warned, and on run.warnings, even when
    # other checks fail (strict=False returns the result).
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        res = rea.run(MODEL, **files, max_evaluations=3, strict=False)
    assert any(issubclass(x.category, rea.ReaWarning) and "optimizer_not_converged" in str(x.message) for x in w)
    assert res.rea.optimizer["status"] == "MaxEvaluations"
    assert any("optimizer_not_converged" in m for m in res.warnings)
    assert res.rea.warnings == res.warnings
    with pytest.raises(rea.FidelityError) as e:
        rea.run(MODEL, **files, max_evaluations=3)
    assert any("optimizer_not_converged" in m for m in e.value.result.warnings)


def test_input_notes_are_rea_warnings(lab, tmp_path):
    d, files, _, _ = lab
    ik = rea.read_storage(d / "out" / "standard" / "ik.mot")
    # An extra column with a name close to a coordinate's: a note, kept and issued.
    rea.write_storage(tmp_path / "k.mot", ik.time, np.hstack([ik.data, ik.data[:, :1]]),
                      ik.labels + ["pelvis_tlit"], in_degrees=True)
    with pytest.warns(rea.ReaWarning, match="pelvis_tlit"):
        res = rea.run(MODEL, grf=files["grf"], external_loads=files["external_loads"], kinematics=tmp_path / "k.mot")
    assert any("pelvis_tlit" in m for m in res.warnings)


# ------------------------------------------------------------------ 3. kinematics file names


def test_a_wrong_coordinate_name_in_a_kinematics_file_is_an_error(lab, tmp_path):
    d, files, _, _ = lab
    ik = rea.read_storage(d / "out" / "standard" / "ik.mot")
    labels = ["hip_flexon_r" if x == "hip_flexion_r" else x for x in ik.labels]
    rea.write_storage(tmp_path / "k.mot", ik.time, ik.data, labels, in_degrees=True)
    with pytest.raises(rea.InvalidValueError, match="hip_flexion_r.*hip_flexon_r"):
        rea.run(MODEL, grf=files["grf"], external_loads=files["external_loads"], kinematics=tmp_path / "k.mot")
    # With correct names and no markers: no word about markers missing from the data.
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        res = rea.run(MODEL, grf=files["grf"], external_loads=files["external_loads"],
                      kinematics=d / "out" / "standard" / "ik.mot", strict=False)
    assert not [m for m in res.warnings + [str(x.message) for x in w] if "not in the marker data" in m]


# ------------------------------------------------------------------ 4. tidy data


def test_to_dataframe_kinds_are_the_output_files(lab):
    pytest.importorskip("pandas")
    d, _, res, _ = lab
    out = d / "out"
    for kind, f in (("kinematics", "kinematics.mot"), ("speeds", "speeds.sto"),
                    ("accelerations", "accelerations.sto"), ("moments", "moments.sto"),
                    ("moments_before", "standard/moments.sto"), ("residuals_before", "standard/residuals.sto"),
                    ("reactions", "grf.mot")):
        t = rea.read_storage(out / f)
        df = res.to_dataframe(kind)
        assert list(df.columns) == t.labels[: df.shape[1]], kind
        assert df.index.name == "time"
        np.testing.assert_allclose(df.index.to_numpy(), t.time, atol=1e-9)
        scale = max(1.0, float(np.abs(t.data).max()))
        np.testing.assert_allclose(df.to_numpy(), t.data[:, : df.shape[1]], rtol=0, atol=1e-6 * scale, err_msg=kind)
    both = res.to_dataframe("residuals")
    assert list(both.columns.get_level_values(0)[:1]) == ["before"] and both.shape[1] == 12
    np.testing.assert_array_equal(both["after"].to_numpy(), res.to_dataframe("residuals_after").to_numpy())
    with pytest.raises(rea.UnknownNameError, match="valid: kinematics"):
        res.to_dataframe("nope")


def test_kinematics_frames_hold_the_coupled_coordinates_as_the_files_do(tmp_path):
    """Rajagopal 2015 (real data, shared): its knee couplers give kinematics.mot columns
    beyond the model coordinates (OpenSim's tools expect them); the DataFrames have them."""
    pytest.importorskip("pandas")
    d = os.path.join(os.path.dirname(__file__), "..", "..", "..", "shared", "data", "bmclab-rajagopal2015-run")
    if not os.path.isdir(d):
        pytest.skip(f"shared data {d} not found (clone ../shared beside the repository)")
    model = rea.Model.from_osim(os.path.join(d, "Rajagopal2015_scaled.osim"))
    assert model.couplers
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", rea.ReaWarning)
        res = rea.run(model, kinematics=os.path.join(d, "run_ik.mot"), grf=os.path.join(d, "grf_run.mot"),
                      external_loads=os.path.join(d, "grf_run.xml"), window=(0.3, 0.4), optimize="none",
                      strict=False)
    res.save(tmp_path / "out")
    for kind, f in (("kinematics", "kinematics.mot"), ("speeds", "speeds.sto"), ("accelerations", "accelerations.sto")):
        t = rea.read_storage(tmp_path / "out" / f)
        df = res.to_dataframe(kind)
        assert list(df.columns) == t.labels and len(t.labels) == model.nq + len(model.couplers), kind
        np.testing.assert_allclose(df.to_numpy(), t.data, rtol=0, atol=1e-6 * max(1.0, np.abs(t.data).max()))
    dependent = model.couplers[0][1]
    k = res.to_dataframe("kinematics", degrees=False)
    assert k[dependent].iloc[0] == pytest.approx(model.coupled_coordinates(res.rea.q[0])[dependent])


def test_ik_time_is_the_uniform_grid_of_the_results(tmp_path):
    t = rea.synthesize(MODEL, duration=1.2)
    write_lab_files(tmp_path, t)
    # Times rounded to 1 ms in the file, as many lab systems write them.
    m = rea.read_trc(tmp_path / "trial.trc")
    rea.write_trc(tmp_path / "r.trc", m.positions, m.names, m.rate, units="mm", time=np.round(m.time, 3))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", rea.ReaWarning)
        res = rea.run(MODEL, markers=tmp_path / "r.trc", grf=tmp_path / "grf.mot",
                      external_loads=tmp_path / "grf.xml", window=(0.2, 0.9), optimize="none", strict=False)
    a, b = res.window
    np.testing.assert_allclose(res.ik.time, np.arange(m.time.size) / 120.0, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(res.ik.time[a : b + 1], res.rea.time)
    np.testing.assert_array_equal(res.ik.file_time, np.round(m.time, 3))


def test_many_trials_in_one_frame(lab, trial):
    pd = pytest.importorskip("pandas")
    _, _, res, _ = lab
    other = solve(trial, optimize="none")
    wide = rea.trials_dataframe({"walk": res, "synthetic": other}, "moments")
    assert wide.index.names == ["trial", "time"]
    assert wide.loc["synthetic"].shape == (trial["time"].size, MODEL.nq)
    np.testing.assert_array_equal(wide.loc["walk"].to_numpy(), res.to_dataframe("moments").to_numpy())
    long = rea.trials_dataframe([res, other], "residuals", layout="long")
    assert list(long.columns) == ["trial", "time", "channel", "value"]
    assert set(long["channel"]) == {f"{w}_{c}" for w in ("before", "after") for c in ("FX", "FY", "FZ", "MX", "MY", "MZ")}
    assert isinstance(long, pd.DataFrame) and len(long) == 12 * (res.rea.time.size + trial["time"].size)


def test_to_xarray(lab):
    xr = pytest.importorskip("xarray")
    _, _, res, _ = lab
    da = res.to_xarray("moments")
    assert isinstance(da, xr.DataArray) and da.dims == ("time", "channel")
    np.testing.assert_array_equal(da.sel(channel="pelvis_tx_force").values,
                                  res.rea.moments[:, NAMES.index("pelvis_tx")])
    assert list(res.rea.to_xarray("residuals").channel.values[:2]) == ["before_FX", "before_FY"]


# ------------------------------------------------------------------ 5. docstrings


def _public_members(obj):
    for name, member in inspect.getmembers(obj):
        if name.startswith("_") or not any(name in vars(k) for k in obj.__mro__ if k.__module__.startswith("rea")):
            continue
        if inspect.isfunction(member) or inspect.ismethoddescriptor(member) or isinstance(member, property) \
                or inspect.isbuiltin(member) or type(member).__name__ == "getset_descriptor":
            yield name, member


def _numpydoc_gaps(name, f):
    """What numpydoc sections ``f``'s docstring lacks: Parameters (when it takes any) and
    Returns."""
    import re

    doc = f.__doc__ or ""
    try:
        params = [p for p in inspect.signature(f).parameters if p not in ("self", "cls")]
    except (TypeError, ValueError):
        params = []
    gaps = []
    if params and not re.search(r"Parameters\n\s*-{10}", doc):
        gaps.append(f"{name} (Parameters)")
    if not re.search(r"Returns\n\s*-{7}", doc):
        gaps.append(f"{name} (Returns)")
    return gaps


def test_every_public_class_method_and_property_has_a_docstring():
    missing, no_sections = [], []
    for name in rea.__all__:
        obj = getattr(rea, name)
        if name.startswith("_") or isinstance(obj, str):
            continue
        if not (obj.__doc__ or "").strip():
            missing.append(name)
        if inspect.isclass(obj):
            for mname, m in _public_members(obj):
                if not (getattr(m, "__doc__", None) or "").strip():
                    missing.append(f"{name}.{mname}")
                # numpydoc sections on the methods of the model and of the results.
                if (obj is rea.Model or obj.__module__ == "rea._api") and not isinstance(m, property) \
                        and type(m).__name__ != "getset_descriptor":
                    no_sections += _numpydoc_gaps(f"{name}.{mname}", m)
        # ... and on the facade's functions.
        if inspect.isfunction(obj) and getattr(obj, "__module__", "") in ("rea._api", "rea._files"):
            no_sections += _numpydoc_gaps(name, obj)
    assert not missing, f"no docstring: {missing}"
    assert not no_sections, f"no numpydoc Parameters/Returns: {no_sections}"
    assert "See the stubs" not in rea.Model.__doc__


# ------------------------------------------------------------------ 6. clear errors


def test_an_opensim_model_is_refused_with_the_way_out(trial):
    opensim = pytest.importorskip("opensim")
    with pytest.raises(TypeError, match="rea.Model.from_opensim"):
        rea.solve(opensim.Model(), trial["time"], trial["q"], trial["qd"], trial["qdd"])
    with pytest.raises(TypeError, match="from_osim"):
        rea.run("model.osim", markers="x.trc")


def test_plot_names_the_valid_coordinates(lab):
    mpl = pytest.importorskip("matplotlib")
    mpl.use("Agg")
    import matplotlib.pyplot as plt

    _, _, res, _ = lab
    with pytest.raises(rea.UnknownNameError, match="knee_flexion_r.*valid: .*knee_angle_r"):
        res.plot(["knee_flexion_r"])
    with pytest.raises(rea.UnknownNameError, match="knee_angle_r"):
        res.rea.plot(["knee_flexion_r"])
    plt.close("all")


# ------------------------------------------------------------------ 7. progress


def test_progress_reports_stages_with_totals(lab, trial):
    _, _, res, calls = lab
    stages = {c[0] for c in calls}
    assert {"IK", "optimize"} <= stages, stages
    ik = [c for c in calls if c[0] == "IK"]
    assert ik[-1][1] == ik[-1][2] == res.ik.q.shape[0]
    opt = [c for c in calls if c[0] == "optimize"]
    budget = rea.default_settings("rea")["max_evaluations"]
    assert all(total == budget and 0 < done <= budget for _, done, total in opt)
    seen = []
    rea.inverse_kinematics(MODEL, trial["markers_true"][:5], on_progress=lambda *a: seen.append(a))
    assert seen[-1] == ("IK", 5, 5)


def test_progress_true_draws_a_tqdm_bar(trial, capsys):
    pytest.importorskip("tqdm")
    r = solve(trial, markers=trial["markers_true"] + 0.002, progress=True)
    assert r.optimizer["evaluations"] > 0
    assert "optimize" in capsys.readouterr().err


# ------------------------------------------------------------------ 8. save and demo


def test_solve_results_save_like_run_results(trial, lab, tmp_path):
    _, _, run_res, _ = lab
    r = solve(trial, markers=trial["markers_true"], optimize="pelvis")
    r.save(tmp_path / "s")
    for f in ("kinematics.mot", "speeds.sto", "accelerations.sto", "moments.sto", "grf.mot", "grf.xml",
              "standard/moments.sto", "standard/residuals.sto", "summary.json"):
        assert (tmp_path / "s" / f).is_file(), f
    k = rea.read_storage(tmp_path / "s" / "kinematics.mot")
    assert k.in_degrees and k.labels == NAMES
    np.testing.assert_allclose(np.radians(k.column("knee_angle_r")), r.coordinates["knee_angle_r"], atol=1e-9)
    assert rea.read_storage(tmp_path / "s" / "moments.sto").labels == run_res.rea.labels["moments"]
    assert json.loads((tmp_path / "s" / "summary.json").read_text()) == r.summary()
    grf = rea.read_grf(tmp_path / "s" / "grf.mot", tmp_path / "s" / "grf.xml")
    on = r.contacts[0]["on"]
    np.testing.assert_allclose(grf[0]["force"][on], r.contacts[0]["force"][on], atol=1e-9)
    r.plot()
    ik = rea.inverse_kinematics(MODEL, trial["markers_true"][:3])
    ik.save(tmp_path / "ik.mot")
    assert rea.read_storage(tmp_path / "ik.mot").labels == NAMES


def test_demo_returns_its_inputs_with_the_model_and_its_result(tmp_path):
    d = rea.demo(tmp_path / "demo")
    for role in ("markers", "grf", "external_loads", "model"):
        assert os.path.isfile(d.inputs[role]), role
    assert os.path.basename(d.inputs["model"]) == "demo_model.osim"
    m = rea.Model.from_osim(d.inputs["model"])
    assert m.coordinate_names == NAMES and m.nq == 27
    assert isinstance(d.result, rea.RunResult) and d.result.fidelity["verdict"] == "pass"
    assert (tmp_path / "demo" / "summary.json").is_file()
    assert d.trial["markers"].shape[1] == MODEL.n_markers


# ------------------------------------------------------------------ notebooks, OpenSim


def test_repr_html_and_plot_into_given_axes(lab):
    mpl = pytest.importorskip("matplotlib")
    mpl.use("Agg")
    import matplotlib.pyplot as plt

    _, _, res, _ = lab
    html = res._repr_html_()
    assert "fidelity" in html and "pass" in html and "<table>" in html
    assert "fidelity" in res.rea._repr_html_()
    fig, axes = plt.subplots(2, 3)
    assert res.plot(ax=axes) is fig
    assert axes[1, 0].has_data()
    fig2, ax = plt.subplots()
    assert res.rea.plot(["knee_angle_r"], ax=ax) is ax and ax.has_data()
    plt.close("all")


def test_opensim_models_and_tables_in_memory(lab, tmp_path):
    opensim = pytest.importorskip("opensim")
    _, _, res, _ = lab
    MODEL.to_osim(tmp_path / "m.osim")
    converted = rea.Model.from_opensim(opensim.Model(str(tmp_path / "m.osim")))
    assert converted.coordinate_names == NAMES and converted.n_markers == MODEL.n_markers
    q = MODEL.default_q + 0.1
    np.testing.assert_allclose(converted.marker_positions(q), MODEL.marker_positions(q), atol=1e-9)
    tables = res.to_opensim_tables()
    k = tables["kinematics"]
    assert isinstance(k, opensim.TimeSeriesTable)
    assert list(k.getColumnLabels()) == NAMES and k.getNumRows() == res.rea.time.size
    assert k.getTableMetaDataAsString("inDegrees") == "yes"
    i = NAMES.index("knee_angle_r")
    assert k.getDependentColumnAtIndex(i)[3] == pytest.approx(np.degrees(res.rea.q[3, i]))
    assert list(tables["moments"].getColumnLabels()) == res.rea.labels["moments"]
