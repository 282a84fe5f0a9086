"""`rea run --c3d` end to end on other labs' C3D files (issue 13).

The files of ``../shared/data/c3d-samples`` (BTS.c3d: y-up lab, 22 Davis-protocol markers,
52 % of the samples missing, 6 plates; Qualisys.c3d: z-up lab, 55 markers, 2 plates, gait
events) with the models a lab would bring: the marker sets, scaling set-ups and IK tasks that
``tests/fixtures/c3d_samples/make_c3d_sample_models.py`` generates for the generic Gait2354
(its doc says where each landmark comes from, which window, static frame and mass). Per file:
``rea convert`` (the static frame as TRC) -> ``rea scale`` -> ``rea run --c3d`` on the
window, then the run is checked against what must hold whatever the fidelity verdict:

- the run completes (exit 0, or 4 with summary.json's verdict ``fail`` and the failing
  checks named on stderr); the figures are printed (``-s``) for docs/c3d.md;
- residual-free: the largest residual force and moment after REA < 1e-6 N, N m;
- the standard pipeline's pelvis residuals (measured reactions) of plausible size: not zero
  (> 1 N RMS: a real trial's markers and plates never agree exactly) and below a third of
  the body weight (RMS): subject01's are 11-25 N for 71 kg (README of its data);
- the reactions are ezc3d's plates: rea's adjusted reactions (grf.mot) against the sum of
  ezc3d's plate forces assigned to each foot (ezc3d's own reading, turned into OpenSim's
  axes as ``--z-up-to-y-up`` says, resampled on rea's frames): REA changes them by its
  bounded calibration (5 % gain, 2 deg tilt) and per-frame adjustment, so the vertical force
  agrees to 10 % of the body weight (RMS) and each foot's load starts and ends where the
  plate's does (within 2 frames);
- FP_Type3.c3d (2 frames) is refused with exit 2, saying it is too short.

Skipped with a reason without the shared data, ezc3d or cargo. Cost: 13 s wall at load 7
on the 2-vCPU VM (five scalings and five REA runs: three ~1 s windows and the two files' whole
trials, which rea cuts to the part the plates cover), once rea is built.
"""

import json
import os
import re
import sys

import numpy as np
import pytest

ezc3d = pytest.importorskip(
    "ezc3d", reason="ezc3d is not installed (pip install ezc3d): rea is not compared with it")

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SHARED = os.path.join(REPO, "..", "shared", "data")
SAMPLES = os.path.join(SHARED, "c3d-samples")
GENERIC = os.path.join(SHARED, "opensim-gait2354-subject01", "gait2354_simbody.osim")
FIXTURES = os.path.join(REPO, "tests", "fixtures", "c3d_samples")
# (file, fixture prefix, which window of c3d_samples.json): Qualisys' gait cycle (with its
# 0.095 s of unmeasured push-off), Qualisys' fully measured part of it, BTS' cycle.
# None: no window (the whole trial, which rea cuts to the part the plates cover).
CASES = [("Qualisys.c3d", "qualisys", "window"), ("Qualisys.c3d", "qualisys", "measured_window"),
         ("BTS.c3d", "bts", "window"), ("Qualisys.c3d", "qualisys", None), ("BTS.c3d", "bts", None)]
GRAVITY = 9.80665

sys.path.insert(0, FIXTURES)
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import make_c3d_sample_models as gen  # noqa: E402
from test_c3d_samples_ezc3d import rea_cli  # noqa: E402,F401 (the fixture: rea built once)


def need(path):
    if not os.path.exists(path):
        pytest.skip(f"shared data {path} not found; clone shared/ beside the repository")
    return path


def facts():
    with open(os.path.join(FIXTURES, "c3d_samples.json")) as f:
        return json.load(f)


def test_fixtures_are_what_the_generator_writes():
    """The committed marker sets, set-ups and trial facts are the script's output (no hand
    edits, no drift from the files they were derived from)."""
    need(SAMPLES)
    for name, text in gen.outputs(gen.trial_facts()).items():
        with open(os.path.join(FIXTURES, name)) as f:
            assert f.read() == text, f"{name}: run make_c3d_sample_models.py again"


def test_every_marker_of_the_marker_sets_is_in_its_c3d():
    need(SAMPLES)
    for c3d, protocol in (("Qualisys.c3d", gen.QUALISYS), ("BTS.c3d", gen.BTS)):
        labels = ezc3d.c3d(os.path.join(SAMPLES, c3d))["parameters"]["POINT"]["LABELS"]["value"]
        assert set(protocol) <= set(labels), set(protocol) - set(labels)
        # Each marker of the set, under the name rea reads its label as.
        with open(os.path.join(FIXTURES, f"{c3d.split('.')[0].lower()}_gait2354_markers.xml")) as f:
            text = f.read()
        for label in protocol:
            assert f'<Marker name="{gen.opensim_name(label)}">' in text, label


@pytest.fixture(scope="module", params=CASES, ids=[f"{c[0]}-{c[2] or 'whole'}" for c in CASES])
def run(request, rea_cli, tmp_path_factory):
    c3d, name, window = request.param
    path = need(os.path.join(SAMPLES, c3d))
    need(GENERIC)
    f = facts()[c3d]
    d = tmp_path_factory.mktemp(name)
    axes = ["--z-up-to-y-up"] if f["z_up_to_y_up"] else []
    conv = rea_cli("convert", path, "--markers", d / "trial.trc", *axes)
    assert conv.returncode == 0, conv.stderr
    scale = rea_cli("scale", "--setup", os.path.join(FIXTURES, f"{name}_Setup_Scale.xml"),
                    "--model", GENERIC, "--static", d / "trial.trc", "--out", d / "scaled.osim")
    assert scale.returncode == 0, scale.stderr
    span = [] if window is None else ["--start", str(f[window][0]), "--end", str(f[window][1])]
    res = rea_cli("run", "--c3d", path, *axes, "--model", d / "scaled.osim",
                  "--ik-tasks", os.path.join(FIXTURES, f"{name}_ik_tasks.xml"),
                  *span, "--out", d / "out", "--json")
    summary = None
    if (d / "out" / "summary.json").exists():
        with open(d / "out" / "summary.json") as fh:
            summary = json.load(fh)
    what = "whole trial" if window is None else f"{window} {f[window][0]}-{f[window][1]} s"
    return dict(c3d=f"{c3d} {what}", path=path, facts=f, dir=d, scale=scale, res=res,
                summary=summary, whole=window is None)


def read_storage(path):
    with open(path) as f:
        lines = f.read().splitlines()
    k = next(i for i, line in enumerate(lines) if line.strip().lower() == "endheader")
    labels = lines[k + 1].split("\t")
    data = np.array([[float(v) for v in line.split("\t")] for line in lines[k + 2:] if line.strip()])
    return labels, data


def figures(s):
    """The fidelity figures of a summary, for the report."""
    fid = s["fidelity"]
    checks = {c["name"]: c for c in fid["checks"]}
    out = {"verdict": fid["verdict"],
           "failing": [c["name"] for c in fid["checks"] if c["status"] == "fail"],
           "warning": [c["name"] for c in fid["checks"] if c["status"] == "warn"]}
    for n in ("marker_rms", "marker_rms_increase", "rotation_rms_change", "rotation_max_change",
              "translation_rms_change", "translation_max_change", "residual_after"):
        if n in checks:
            out[n] = (checks[n]["value"], checks[n].get("unit"), checks[n].get("coordinate"))
    return out


def test_run_c3d_completes_residual_free(run):
    res, s = run["res"], run["summary"]
    print(f"\n{run['c3d']}: rea scale:\n{run['scale'].stdout}")
    assert res.returncode in (0, 4), (res.returncode, res.stderr)
    assert s is not None
    print(json.dumps(figures(s), indent=1))
    print("marker error IK", s["marker_error_ik"], "\nREA", s["marker_error_rea"])
    print("pelvis origin change net of offset mm", s["root_origin_change_net_of_offset_mm"],
          "offset m", s["offset_m"], "calibration", s["plate_calibration"])
    print("residuals before", {k: v for k, v in s["residuals_before"].items()})
    print("residuals after", {k: v for k, v in s["residuals_after"].items()})
    if res.returncode == 4:
        assert s["fidelity"]["verdict"] == "fail"
        for name in figures(s)["failing"]:
            assert name in res.stderr, (name, res.stderr)
    else:
        assert s["fidelity"]["verdict"] in ("pass", "warn")
    # Residual-free (REA's promise), whatever the verdict.
    for comp, v in s["residuals_after"].items():
        if isinstance(v, dict):
            assert v["max"] < 1e-6, (comp, v)
    assert s["fidelity"]["checks"][-1]["name"] == "residual_after"


def test_plates_go_to_the_feet_the_file_says(run):
    """Each loaded plate's stance goes to the foot the file itself says (Qualisys' strike
    events, BTS' heel markers): c3d_samples.json's plate_feet, found without rea."""
    s = run["summary"]
    assert s is not None
    got = {a["plate"]: a["foot"] for a in s["plate_assignments"]}
    assert got == run["facts"]["plate_feet"], s["plate_assignments"]


def test_standard_residuals_are_of_plausible_size(run):
    s = run["summary"]
    assert s is not None
    weight = run["facts"]["mass"] * GRAVITY
    labels, data = read_storage(run["dir"] / "out" / "standard" / "residuals.sto")
    forces = [j for j, l in enumerate(labels) if l.upper().startswith("F")]
    assert len(forces) == 3, labels
    rms = np.sqrt((data[:, forces] ** 2).mean(axis=0))
    print(f"\n{run['c3d']}: standard residual forces RMS {rms.round(1)} N "
          f"(body weight {weight:.0f} N)")
    assert np.linalg.norm(rms) > 1.0, rms
    assert np.linalg.norm(rms) < weight / 3.0, rms


def ezc3d_plates(path):
    """ezc3d's force plates of the file (its own reading) and their sample times, s."""
    c = ezc3d.c3d(path, extract_forceplat_data=True)
    rate = c["parameters"]["POINT"]["RATE"]["value"][0]
    t0 = c["header"]["points"]["first_frame"] / rate
    plates = c["data"]["platform"]
    n = plates[0]["force"].shape[1]
    return t0 + np.arange(n) / (rate * n / c["data"]["points"].shape[2]), plates


def ezc3d_feet(path, z_up, assignments):
    """ezc3d's plate forces and centres of pressure in OpenSim's axes (turned as
    --z-up-to-y-up says), summed per foot of rea's assignment: {foot: (time, force (n, 3)
    N, [(plate time mask, cop (n, 3) m, vertical force)])}."""
    t, plates = ezc3d_plates(path)
    n = t.size

    def axes(v):
        v = v.T.copy()
        return np.stack([v[:, 0], v[:, 2], -v[:, 1]], axis=1) if z_up else v

    feet = {}
    for a in assignments:
        k = int(a["plate"].replace("plate", "")) - 1
        f = axes(plates[k]["force"])
        cop = axes(plates[k]["center_of_pressure"]) / 1000.0
        force, cops = feet.get(a["foot"], (np.zeros((n, 3)), []))
        feet[a["foot"]] = (force + f, cops + [((t >= a["start"]) & (t <= a["end"]), cop, f[:, 1])])
    return t, feet


def test_reactions_are_ezc3ds_plates_within_reas_adjustment(run):
    """rea's adjusted reactions (grf.mot) against ezc3d's plates: REA may change the measured
    reactions by its calibration (gain within 5 %, tilts within 2 deg, offset) and its small
    per-frame adjustment, so per foot the force agrees to 5 % of the body weight (RMS, each
    axis), each foot is loaded on the same frames (vertical force above 20 N; within 2 frames
    of a loading onset or end), and the centre
    of pressure stays within 10 mm (RMS, where the plate carries more than 100 N)."""
    s = run["summary"]
    assert s is not None
    weight = run["facts"]["mass"] * GRAVITY
    labels, d = read_storage(run["dir"] / "out" / "grf.mot")
    t = d[:, 0]
    ta, feet = ezc3d_feet(run["path"], run["facts"]["z_up_to_y_up"], s["plate_assignments"])
    for foot, (force, cops) in feet.items():
        ours = d[:, [labels.index(f"{foot}_ground_force_v{a}") for a in "xyz"]]
        theirs = np.stack([np.interp(t, ta, force[:, j]) for j in range(3)], axis=1)
        rms = np.sqrt(((ours - theirs) ** 2).mean(axis=0))
        print(f"\n{run['c3d']} {foot}: force RMS difference {rms.round(2)} N "
              f"({(100 * rms / weight).round(2)} % of the body weight)")
        assert (rms < 0.05 * weight).all(), rms
        # Loaded on the same frames, but for the frames next to a loading onset or end
        # (within 2 frames, the module docs: rea thresholds its 50 Hz filtered reactions).
        on_ours, on_theirs = ours[:, 1] > 20.0, theirs[:, 1] > 20.0
        edges = np.flatnonzero(np.diff(on_theirs.astype(int)))
        for k in np.flatnonzero(on_ours != on_theirs):
            assert edges.size and np.abs(edges - k).min() <= 2, (foot, t[k], edges)
        point = d[:, [labels.index(f"{foot}_ground_force_p{a}") for a in "xyz"]]
        for mask, cop, vertical in cops:
            loaded = (np.interp(t, ta, np.abs(vertical)) > 100.0) & (np.interp(t, ta, mask) > 0.5)
            c = np.stack([np.interp(t, ta, np.nan_to_num(cop[:, j])) for j in range(3)], axis=1)
            dev = np.sqrt(((point[loaded] - c[loaded]) ** 2).mean(axis=0))
            print(f"   centre of pressure RMS difference {(1000 * dev).round(2)} mm")
            assert loaded.any() and (dev < 0.010).all(), dev


def plates_loaded_span(path, z_up, threshold=20.0):
    """First and last time (s) any plate of the file carries more than `threshold` N
    vertically, by ezc3d's own reading."""
    t, plates = ezc3d_plates(path)
    loaded = np.zeros(t.size, dtype=bool)
    for p in plates:
        vertical = p["force"][2] if z_up else p["force"][1]
        loaded |= np.abs(vertical) > threshold
    return t[loaded][0], t[loaded][-1]


def test_the_analysed_window_is_the_one_asked_or_the_part_the_plates_cover(run):
    """An explicit window is analysed as asked. No window: the frames at the trial's ends
    where the subject walks on the floor off the plates are left out, with a warning, and the
    rest tracks the measurement. Before session 9 both files' whole trials failed: the body
    fell where no plate held it (Qualisys: REA marker RMS 245 mm, the pelvis 1.16 m off at the
    end; BTS: 1365 mm)."""
    res, s = run["res"], run["summary"]
    assert s is not None, res.stderr
    w = s["window"]
    frame = 1.0 / 100.0 if "BTS" in run["c3d"] else 1.0 / 200.0
    if not run["whole"]:
        assert not any("not the whole trial" in x for x in s["warnings"]), s["warnings"]
        start, end = run["facts"][run["c3d"].split()[1]]
        assert w["start_s"] >= start - 1e-9 and w["start_s"] - start < frame, (w, start)
        assert w["end_s"] <= end + 1e-9 and end - w["end_s"] < frame, (w, end)
        return
    assert res.returncode == 0, (res.returncode, res.stderr)
    trim = [x for x in s["warnings"] if "not the whole trial" in x]
    assert len(trim) == 1, s["warnings"]
    # It names the spans left out and why, one mean acceleration each over the whole span
    # (a supported body: above the -g/2 of flight; measured BTS +0.0 and -0.1 m/s², Qualisys
    # +2.1 over its 0.075 s before the plates and +0.3), not the parts noise cuts them into
    # (session 10: BTS' warning listed 7 parts of its 52 %-missing walk off the plates, at +33
    # and +71 m/s² among them).
    spans = re.search(r"left out (.*?), where no reaction is measured", trim[0])
    assert spans, trim[0]
    spans = spans.group(1).split(" and ")
    assert 1 <= len(spans) <= 2 and all(re.fullmatch(r"\d+\.\d{3}-\d+\.\d{3} s", x)
                                        for x in spans), trim[0]
    means = [float(x) for x in re.findall(r"([+-]\d+\.\d) m/s²", trim[0])]
    assert len(means) == len(spans) + 1 and all(-4.9 < m < 4.9 for m in means[:-1]), trim[0]
    for x in spans:  # each span borders the analysed window
        t0, t1 = (float(v) for v in x[:-2].split("-"))
        assert abs(t1 + frame - w["start_s"]) < 1e-6 or abs(t0 - frame - w["end_s"]) < 1e-6, \
            (x, w)
    assert s["fidelity"]["verdict"] in ("pass", "warn"), figures(s)
    first, last = plates_loaded_span(run["path"], run["facts"]["z_up_to_y_up"])
    print(f"\n{run['c3d']}: analysed {w['start_s']:.3f}-{w['end_s']:.3f} s, plates loaded "
          f"{first:.3f}-{last:.3f} s (ezc3d); {json.dumps(figures(s))}")
    # Within 3 frames of ezc3d's span (rea thresholds the plates after a 50 Hz low-pass).
    assert abs(w["start_s"] - first) <= 3 * frame + 1e-9, (w, first)
    assert abs(w["end_s"] - last) <= 3 * frame + 1e-9, (w, last)


def test_a_two_frame_c3d_is_refused_as_too_short(rea_cli, tmp_path):
    """FP_Type3.c3d has 2 frames: `rea run --c3d` says it is too short, how many frames it
    has and how many are needed (exit 2), whatever the model; before issue 13 the error was
    about the marker names, or "a static trial" with a model carrying its markers."""
    path = need(os.path.join(SAMPLES, "FP_Type3.c3d"))
    need(GENERIC)
    res = rea_cli("run", "--c3d", path, "--model", GENERIC, "--out", tmp_path / "out")
    assert res.returncode == 2, (res.returncode, res.stderr)
    assert "FP_Type3.c3d: motion: too short: 2 frames over 4.6600-4.6640 s" in res.stderr, \
        res.stderr
    assert "at least 6 frames" in res.stderr, res.stderr
    assert not (tmp_path / "out").exists()
