"""REA, IK, filtering, the lab pipeline and lab files: the Python facade of ``rea._rea``.

The native functions (``rea._rea._solve`` ...) return dicts of float64 arrays; this module
turns them into plain result objects (arrays and names, ``to_dataframe``, ``summary``,
``save``), as ``/work/shared/STYLE.md`` "Python API" asks. Settings are dicts or keyword
arguments with the field names of the Rust settings structs (``ReaSettings``,
``IkSettings``, ``PipelineSettings``); they are serialized to JSON here and deserialized by
serde in Rust, so a Python setting means exactly what the Rust/TOML setting means. An
unknown key raises :class:`rea.SettingsError` naming it.
"""

from __future__ import annotations

import json
import math
import os
import warnings
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import _rea
from ._rea import Model, ReaError

PathLike = Union[str, "os.PathLike[str]"]
Progress = Callable[[int, int, float], Any]

RESIDUAL_LABELS = ("FX", "FY", "FZ", "MX", "MY", "MZ")
# Top-level keys of PipelineSettings other than "rea" (everything else goes to ReaSettings).
_PIPELINE_KEYS = (
    "filter",
    "contact_threshold",
    "pad_seconds",
    "window",
    "ik",
    "feet",
    "plate_foot_distance",
)


def _plain(value: Any) -> Any:
    """Settings values as JSON-ready Python objects (numpy arrays/scalars, tuples)."""
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, np.ndarray):
        return _plain(value.tolist())
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def _settings_json(settings: Optional[Mapping[str, Any]], kwargs: Mapping[str, Any]) -> str:
    merged: Dict[str, Any] = {}
    if settings is not None:
        if not isinstance(settings, Mapping):
            raise TypeError(f"settings must be a dict, got {type(settings).__name__}")
        merged.update(settings)
    merged.update(kwargs)
    return json.dumps(_plain(merged), allow_nan=False)


def _rms(x: np.ndarray, axis: int = 0) -> np.ndarray:
    return np.sqrt(np.nanmean(np.square(x), axis=axis))


def _residual_stats(r: np.ndarray) -> Dict[str, Dict[str, float]]:
    return {
        label: {"rms": float(_rms(r[:, i])), "peak": float(np.max(np.abs(r[:, i]), initial=0.0))}
        for i, label in enumerate(RESIDUAL_LABELS)
    }


CONSTRAINT_KINDS = ("unilateral", "friction", "center_of_pressure", "free_moment")


def _constraint_stats(name: str, st: Mapping[str, Any]) -> Dict[str, Any]:
    frames = int(st["frames"])
    out: Dict[str, Any] = {"name": name, "frames": frames}
    for k, kind in enumerate(CONSTRAINT_KINDS):
        out[kind] = {
            "active_fraction": st["active_frames"][k] / max(frames, 1),
            "max_free_violation": float(st["max_free_violation"][k]),
        }
    return out


class ReaWarning(UserWarning):
    """A result that tracks the measurement only with warnings (fidelity verdict
    ``"warn"``), or a failing one returned with ``strict=False``."""


class FidelityError(ReaError):
    """The result does not track the measurement (fidelity verdict ``"fail"``, the checks
    of ``rea_core::fidelity``; the README's "Fidelity checks"). ``result`` is the complete
    result (:class:`RunResult` from :func:`run`, :class:`ReaResult` from :func:`solve`),
    ``fidelity`` its verdict dict; pass ``strict=False`` to get the result returned
    instead."""

    def __init__(self, message: str, result: Any):
        super().__init__(message)
        self.result = result
        self.fidelity: Dict[str, Any] = result.fidelity


def _describe_check(c: Mapping[str, Any]) -> str:
    def num(v: Any) -> str:
        if v is None:
            return "non-finite"
        return f"{v:.2e}" if v != 0 and abs(v) < 1e-2 else f"{v:.2f}"

    unit = c.get("unit", "")
    text = f"{c['name']} {num(c.get('value'))} {unit} (limit {num(c.get('threshold'))} {unit})"
    names = list(c.get("coordinates") or [])
    if names:
        text += ": " + ", ".join(names[:3]) + (f" and {len(names) - 3} more" if len(names) > 3 else "")
    elif c.get("coordinate"):
        text += f": {c['coordinate']}"
    if c.get("detail"):
        text += f" [{c['detail']}]"
    return text


def _enforce_fidelity(result: Any, strict: bool) -> None:
    """Raises :class:`FidelityError` on a failing verdict when ``strict``; otherwise warns
    (:class:`ReaWarning`) on a failing or warning verdict."""
    f = result.fidelity
    if not f:
        return
    verdict = f.get("verdict")
    if verdict not in ("warn", "fail"):
        return
    flagged = [c for c in f.get("checks", []) if c.get("status") == verdict]
    detail = "; ".join(_describe_check(c) for c in flagged)
    if verdict == "fail":
        message = f"result does not track the measurement: {detail}"
        if strict:
            raise FidelityError(message, result)
        warnings.warn(message + " (returned because strict=False)", ReaWarning, stacklevel=3)
    else:
        warnings.warn(f"the result tracks the measurement with warnings: {detail}", ReaWarning, stacklevel=3)


class ReaResult:
    """The result of REA on one trial (:func:`solve`, ``RunResult.rea``).

    Arrays are float64 with the time axis first. Attributes:

    * ``time`` (n,) s; ``coordinate_names`` (nq); ``marker_names``.
    * ``q``, ``qd``, ``qdd`` (n, nq): the REA motion (rad or m, per s, per s²).
    * ``moments`` (n, nq): inverse dynamics on the REA motion with the adjusted reactions
      (Nm or N; ≈ 0 on the root coordinates); ``moments_before`` the same on the inputs.
    * ``residual_before``, ``residual_after`` (n, 6): pelvis residual ``[FX, FY, FZ, MX, MY,
      MZ]`` (N, Nm; world axes, moments about the root segment's origin) of standard inverse
      dynamics on the inputs and of the REA solution.
    * ``marker_errors``, ``marker_errors_before`` (n, n_markers) m, NaN where missing
      ((n, 0) without markers); ``rms_change`` (nq,) RMS of q − q'; ``offset`` (3,) m.
    * ``contacts``: list of dicts ``{name, segment, on (n,) bool, force, point, moment
      (n, 3)}``, the adjusted reactions (world axes).
    * ``optimizer`` (dict: mode, status, n_variables, evaluations, iterations,
      initial_cost, final_cost, history), ``timings`` (dict, s), ``max_violation``,
      ``rank_revealing_frames``, ``diverged_at`` (frame or None).
    * ``reactions`` (``"free"`` or ``"feasible"``); ``constraint_stats``: per contact a dict
      ``{name, frames, <kind>: {active_fraction, max_free_violation}}`` for the kinds
      ``unilateral`` (N), ``friction`` (N), ``center_of_pressure`` (Nm: normal force times
      the distance outside the support polygon) and ``free_moment`` (Nm): how often the
      feasible step's constraint was active and how far the free step would have violated
      it; ``conic_frames``/``conic_fallbacks``/``conic_failures`` (frames where a solver
      ran / where rea's dense solver fell back to Clarabel / where both failed);
      ``max_prescribed_violation`` (m/s² or rad/s²).
    * ``fidelity``: does the result track the measurement? ``{"verdict": "pass"|"warn"|"fail",
      "checks": [{"name", "value", "threshold", "unit", "status", "coordinate",
      "coordinates", "warn_threshold", "fail_threshold", "detail"}, ...], "changes": [...]}``
      (rotations in deg, lengths in mm; the README's "Fidelity checks").
    """

    def __init__(self, d: Dict[str, Any]):
        self.time: np.ndarray = d["time"]
        self.coordinate_names: List[str] = list(d["coordinate_names"])
        self.marker_names: List[str] = list(d["marker_names"])
        self.q: np.ndarray = d["q"]
        self.qd: np.ndarray = d["qd"]
        self.qdd: np.ndarray = d["qdd"]
        self.moments: np.ndarray = d["moments"]
        self.moments_before: np.ndarray = d["moments_before"]
        self.residual_before: np.ndarray = d["residual_before"]
        self.residual_after: np.ndarray = d["residual_after"]
        self.marker_errors: np.ndarray = d["marker_errors"]
        self.marker_errors_before: np.ndarray = d["marker_errors_before"]
        self.rms_change: np.ndarray = d["rms_change"]
        self.offset: np.ndarray = d["offset"]
        self.contacts: List[Dict[str, Any]] = list(d["contacts"])
        self.optimizer: Dict[str, Any] = d["optimizer"]
        self.timings: Dict[str, float] = d["timings"]
        self.max_violation: float = d["max_violation"]
        self.rank_revealing_frames: int = d["rank_revealing_frames"]
        self.diverged_at: Optional[int] = d["diverged_at"]
        self.reactions: str = d["reactions"]
        self.constraint_stats: List[Dict[str, Any]] = [
            _constraint_stats(c["name"], st) for c, st in zip(self.contacts, d["constraint_stats"])
        ]
        self.conic_frames: int = d["conic_frames"]
        self.conic_fallbacks: int = d["conic_fallbacks"]
        self.conic_failures: int = d["conic_failures"]
        self.max_prescribed_violation: float = d["max_prescribed_violation"]
        self._rotational = np.asarray(d["rotational"], dtype=bool)
        self.fidelity: Dict[str, Any] = d.get("fidelity") or {}

    @property
    def coordinates(self) -> Dict[str, np.ndarray]:
        """``{name: q[:, i]}``."""
        return {n: self.q[:, i] for i, n in enumerate(self.coordinate_names)}

    def to_dataframe(self, degrees: bool = True):
        """A pandas DataFrame indexed by time: the coordinates (rotational ones in degrees
        if ``degrees``) then ``<coordinate>_moment`` (Nm or N). pandas is imported here."""
        import pandas as pd

        q = np.array(self.q, copy=True)
        if degrees:
            q[:, self._rotational] = np.degrees(q[:, self._rotational])
        cols: Dict[str, np.ndarray] = {n: q[:, i] for i, n in enumerate(self.coordinate_names)}
        for i, n in enumerate(self.coordinate_names):
            cols[f"{n}_moment"] = self.moments[:, i]
        return pd.DataFrame(cols, index=pd.Index(self.time, name="time"))

    def summary(self) -> Dict[str, Any]:
        """Residual RMS/peak before and after, kinematic changes, marker errors, offset and
        the optimiser's report, as a JSON-ready dict."""
        change = {
            n: ({"deg": float(np.degrees(v))} if rot else {"mm": float(v * 1e3)})
            for n, v, rot in zip(self.coordinate_names, self.rms_change, self._rotational)
        }

        def markers(e: np.ndarray):
            if e.size == 0:
                return None
            per_frame = _rms(e, axis=1)
            return {
                "mean_rms_mm": float(np.nanmean(per_frame) * 1e3),
                "max_mm": float(np.nanmax(e, initial=0.0) * 1e3),
            }

        return {
            "frames": int(self.time.size),
            "start_s": float(self.time[0]),
            "end_s": float(self.time[-1]),
            "residuals_before": _residual_stats(self.residual_before),
            "residuals_after": _residual_stats(self.residual_after),
            "rms_kinematic_change": change,
            "marker_error_before": markers(self.marker_errors_before),
            "marker_error_rea": markers(self.marker_errors),
            "offset_m": [float(v) for v in self.offset],
            "optimizer": {k: v for k, v in self.optimizer.items() if k != "history"},
            "max_equation_violation": float(self.max_violation),
            "reactions": {
                "mode": self.reactions,
                "conic_frames": self.conic_frames,
                "conic_fallbacks": self.conic_fallbacks,
                "conic_failures": self.conic_failures,
                "contacts": self.constraint_stats,
            },
            "diverged_at_frame": self.diverged_at,
            "fidelity": self.fidelity,
            "timings_s": dict(self.timings),
        }

    def __repr__(self) -> str:
        after = float(np.max(np.abs(self.residual_after), initial=0.0))
        return (
            f"<rea.ReaResult {self.time.size} frames x {len(self.coordinate_names)} coordinates, "
            f"optimizer {self.optimizer.get('status')}, max |residual after| {after:.3g}, "
            f"fidelity {self.fidelity.get('verdict', '?')}>"
        )


class IkResult:
    """Marker IK of a trial: ``q`` (n, nq), ``rms`` (n,) m, ``marker_errors`` (n, n_markers)
    m (NaN where missing or weight 0), ``max_error`` (n,), ``max_marker`` (n,) index,
    ``iterations`` (n,), ``n_used`` (n,); ``time`` (n,) and the filtered coordinates
    ``q_filtered``/``qd_filtered``/``qdd_filtered`` when it comes from :func:`run`."""

    def __init__(self, d: Dict[str, Any], coordinate_names: Sequence[str]):
        self.coordinate_names = list(coordinate_names)
        self.q: np.ndarray = d["q"]
        self.rms: np.ndarray = d["rms"]
        self.marker_errors: np.ndarray = d["marker_errors"]
        self.max_error: np.ndarray = d["max_error"]
        self.max_marker: np.ndarray = d["max_marker"]
        self.iterations: np.ndarray = d["iterations"]
        self.n_used: np.ndarray = d["n_used"]
        self.time: Optional[np.ndarray] = d.get("time")
        self.q_filtered: Optional[np.ndarray] = d.get("q_filtered")
        self.qd_filtered: Optional[np.ndarray] = d.get("qd_filtered")
        self.qdd_filtered: Optional[np.ndarray] = d.get("qdd_filtered")

    def __repr__(self) -> str:
        return f"<rea.IkResult {self.q.shape[0]} frames, mean RMS {np.nanmean(self.rms) * 1e3:.2f} mm>"


def solve(
    model: Model,
    time,
    q,
    qd,
    qdd,
    contacts: Optional[Sequence[Mapping[str, Any]]] = None,
    markers=None,
    settings: Optional[Mapping[str, Any]] = None,
    progress: Optional[Progress] = None,
    reactions: Optional[str] = None,
    *,
    strict: bool = True,
    **kwargs: Any,
) -> ReaResult:
    """Runs REA (Remy & Thelen 2009) on measured arrays.

    ``time`` (n,) strictly increasing s; ``q``, ``qd``, ``qdd`` (n, nq) in the order of
    ``model.coordinate_names`` (rad or m); ``contacts`` a list of dicts ``{segment (name or
    index), force (n, 3) N, point (n, 3) m[, moment (n, 3) Nm, on (n,) bool, name]}`` in
    world axes (``on`` defaults to always, ``moment`` to zero, ``name`` to the segment);
    ``markers`` (n, n_markers, 3) m in the model's marker order, NaN where missing.

    ``settings`` (dict) and keyword arguments are ``ReaSettings`` fields, e.g.
    ``optimize="pelvis"|"full"|"none"``, ``kp``, ``kv``, ``force_sd``, ``max_evaluations``.
    ``reactions="free"`` (the paper's least-squares step) or ``"feasible"`` (reactions kept
    physically possible; ``feasible={...}`` sets the constraints: ``friction_coefficient``,
    ``center_of_pressure``, ``support_margin``, ``free_moment``, ``solver="dense"|"clarabel"``,
    ``warm_start``, ...).
    ``progress(iteration, evaluations, cost)`` is called once per optimiser iteration; if it
    raises, the optimisation is cancelled and the exception propagates. The GIL is released
    while solving.

    The result is judged against ``q`` and ``markers`` (``result.fidelity``; limits in the
    ``fidelity={...}`` setting, the fields of ``FidelitySettings``): a failing verdict raises
    :class:`FidelityError` carrying the result, unless ``strict=False``, which returns it
    with a :class:`ReaWarning` (as a warning verdict always does).
    """
    if reactions is not None:
        kwargs["reactions"] = reactions
    if contacts is not None:
        contacts = [_contact_arg(c, i) for i, c in enumerate(contacts)]
    d = _rea._solve(model, time, q, qd, qdd, contacts, markers, _settings_json(settings, kwargs), progress)
    result = ReaResult(d)
    _enforce_fidelity(result, strict)
    return result


def _contact_arg(c: Any, i: int) -> Any:
    if not isinstance(c, Mapping):
        return c
    c = dict(c)
    on = c.get("on")
    if on is not None:
        c["on"] = np.asarray(on).astype(np.float64)
    return c


def inverse_kinematics(model: Model, markers, weights=None, **settings: Any) -> IkResult:
    """Marker IK on every frame: ``markers`` (n, n_markers, 3) m in the model's marker order
    (NaN missing), ``weights`` (n_markers,) (default the model's; 0 = not tracked).
    Keyword arguments are ``IkSettings`` fields (``max_iterations``, ``step_tolerance``,
    ``cost_tolerance``, ``initial_damping``, ``global_starts``)."""
    d = _rea._inverse_kinematics(model, markers, weights, _settings_json(None, settings))
    return IkResult(d, model.coordinate_names)


def filter(x, cutoff_hz: float, rate_hz: float, order: int = 4) -> np.ndarray:
    """Zero-lag low-pass Butterworth along axis 0 of a (n,) or (n, channels) array:
    ``order`` is the effective order after the forward and backward passes (even; 4 = a 2nd
    order filter run twice, as ``scipy.signal.filtfilt(*butter(2, ...))`` with its default
    odd padding)."""
    return _rea._filter(x, float(cutoff_hz), float(rate_hz), int(order))


def synthesize(
    model: Model,
    duration: float = 2.2,
    noise_sd: float = 0.0,
    offset=(0.0, 0.0, 0.0),
    seed: int = 0,
    rate_hz: float = 120.0,
    start: float = 0.0,
) -> Dict[str, Any]:
    """The built-in synthetic walking trial (``rea_core::synth``) — test and benchmark
    support, not a gait model of any subject. The motion is dynamically consistent with its
    reactions: ``tau`` has zero root forces. Returns a dict: ``time`` (n,), ``q``, ``qd``,
    ``qdd``, ``tau`` (n, nq), ``markers`` (n, n_markers, 3) with Gaussian noise of SD
    ``noise_sd`` m plus ``offset`` m, ``markers_true``, ``contacts`` (list of dicts as
    :func:`solve` takes), ``coordinate_names``, ``marker_names``. ``model`` must carry the
    built-in gait's feet (``calcn_r``, ``calcn_l``): :meth:`Model.builtin`."""
    return _rea._synthesize(model, float(duration), float(noise_sd), offset, int(seed), float(rate_hz), float(start))


class RunResult:
    """The result of :func:`run`: ``rea`` (:class:`ReaResult` on the analysed window),
    ``ik`` (:class:`IkResult` on the whole trial), ``warnings``, ``window`` (first, last
    frame), ``fidelity`` (the verdict dict, as ``summary()["fidelity"]``), ``summary()``
    (the ``summary.json`` dict), ``save(dir)``, ``plot()``."""

    def __init__(self, native: Any, model: Model):
        self._native = native
        self._model = model
        self.rea = ReaResult(native.rea())
        self.ik = IkResult(native.ik(), model.coordinate_names)
        self.warnings: List[str] = list(native.warnings)
        self.window: Tuple[int, int] = tuple(native.window)
        self.fidelity: Dict[str, Any] = self.rea.fidelity

    def summary(self) -> Dict[str, Any]:
        """The summary ``rea run`` writes as ``summary.json`` (inputs with SHA-256 hashes,
        settings, residual statistics with Hicks et al. 2015 pass marks, ...)."""
        return self._native.summary()

    def save(self, dir: PathLike) -> None:
        """Writes the results into ``dir`` exactly as ``rea run --out dir`` does:
        ``kinematics.mot``, ``moments.sto``, ``grf.mot``/``grf.xml``, ``residuals.sto``,
        ``summary.json``, ``report.html``, ``standard/`` (inverse dynamics before REA).
        Raises :class:`NumericalError` if the REA simulation diverged."""
        self._native.save(os.fspath(dir))

    def plot(self, coordinates: Optional[Sequence[str]] = None):
        """A matplotlib Figure: the six pelvis residuals before/after REA, and a few
        coordinates (default hip, knee, ankle flexion of the right leg when present) IK vs
        REA. matplotlib is imported here."""
        import matplotlib.pyplot as plt

        r = self.rea
        names = r.coordinate_names
        if coordinates is None:
            wanted = ["hip_flexion_r", "knee_angle_r", "ankle_angle_r"]
            coordinates = [c for c in wanted if c in names] or names[-3:]
        fig, axes = plt.subplots(2, max(3, len(coordinates)), figsize=(13, 6.5), squeeze=False)
        for j in range(2):
            ax = axes[0, j]
            sl = slice(3 * j, 3 * j + 3)
            for i, lab in zip(range(3 * j, 3 * j + 3), RESIDUAL_LABELS[sl]):
                (line,) = ax.plot(r.time, r.residual_before[:, i], "--", label=f"{lab} ID")
                ax.plot(r.time, r.residual_after[:, i], "-", color=line.get_color(), label=f"{lab} REA")
            ax.set_title("pelvis residual " + ("force (N)" if j == 0 else "moment (Nm)"))
            ax.set_xlabel("time (s)")
            ax.legend(fontsize=7)
        for j in range(2, axes.shape[1]):
            axes[0, j].axis("off")
        t_ik = self.ik.time if self.ik.time is not None else None
        for j, c in enumerate(coordinates):
            ax = axes[1, j]
            i = names.index(c)
            scale = np.degrees(1.0) if r._rotational[i] else 1.0
            if t_ik is not None:
                ax.plot(t_ik, self.ik.q[:, i] * scale, color="0.6", label="IK")
            ax.plot(r.time, r.q[:, i] * scale, label="REA")
            ax.set_title(c + (" (deg)" if r._rotational[i] else " (m)"))
            ax.set_xlabel("time (s)")
            ax.legend(fontsize=7)
        for j in range(len(coordinates), axes.shape[1]):
            axes[1, j].axis("off")
        fig.tight_layout()
        return fig

    def __repr__(self) -> str:
        return f"<rea.RunResult window frames {self.window}, {len(self.warnings)} warnings; {self.rea!r}>"


def _window_arg(window: Any) -> Any:
    if window is None or window == "all":
        return "all"
    if window == "cycle":
        return "cycle"
    if isinstance(window, (tuple, list)) and len(window) == 2:
        start, end = (
            -1e308 if window[0] is None or window[0] == -math.inf else float(window[0]),
            1e308 if window[1] is None or window[1] == math.inf else float(window[1]),
        )
        return {"range": {"start": start, "end": end}}
    raise TypeError(f"window must be None, 'cycle' or (start, end) in s, got {window!r}")


def run(
    model: Model,
    markers: Optional[PathLike] = None,
    grf: Optional[PathLike] = None,
    external_loads: Optional[PathLike] = None,
    ik_tasks: Optional[PathLike] = None,
    window: Union[None, str, Tuple[Optional[float], Optional[float]]] = None,
    optimize: str = "pelvis",
    progress: Optional[Progress] = None,
    reactions: str = "free",
    *,
    kinematics: Optional[PathLike] = None,
    c3d: Optional[PathLike] = None,
    z_up_to_y_up: bool = False,
    strict: bool = True,
    **settings: Any,
) -> RunResult:
    """The lab pipeline of ``rea run``: markers (TRC, or the points of a C3D) → IK →
    zero-lag filtering and spline derivatives → reactions → REA.

    Reactions: the GRF file named by the ExternalLoads XML; a GRF file alone or a C3D's force
    plates are assigned to the feet automatically (``summary["plate_assignments"]``).
    ``kinematics``: coordinates computed elsewhere (e.g. OpenSim's IK ``.mot``) instead of
    rea's IK; markers are then optional. ``z_up_to_y_up``: the C3D lab is z-up.
    ``window``: None (whole trial), ``"cycle"`` (the first gait cycle found from the
    reactions) or ``(start, end)`` s (None for open). ``optimize``: ``"pelvis"``, ``"full"``
    or ``"none"``. ``reactions``: ``"free"`` or ``"feasible"`` (as in :func:`solve`).
    Keyword arguments are ``ReaSettings`` fields, or the pipeline's
    ``filter`` (dict), ``contact_threshold``, ``pad_seconds``, ``feet``,
    ``plate_foot_distance``, ``ik`` (dict). ``adjust_model``: ``"none"`` (default: the
    mass and torso-COM corrections are estimated and reported in
    ``summary()["model_adjustment"]``, not applied), ``"com"``, ``"mass"``, ``"mass+com"``,
    ``"segments"``, or a dict of ``AdjustSettings`` fields.

    The result is judged against the measurement (``result.fidelity``, limits in
    ``fidelity={...}``): a failing verdict raises :class:`FidelityError` whose ``result`` is
    the complete :class:`RunResult` (``save`` still works), unless ``strict=False``, which
    returns it with a :class:`ReaWarning` (as a warning verdict always does)."""
    pipeline = {k: settings.pop(k) for k in list(settings) if k in _PIPELINE_KEYS}
    # adjust_model="mass+com" is short for adjust_model={"mode": "mass+com"} (issue 16).
    if isinstance(settings.get("adjust_model"), str):
        settings["adjust_model"] = {"mode": settings["adjust_model"]}
    if "window" in pipeline:
        raise TypeError("give the window as the 'window' argument")
    pipeline["window"] = _window_arg(window)
    settings["optimize"] = optimize
    settings["reactions"] = reactions
    path = lambda p: None if p is None else os.fspath(p)  # noqa: E731
    native = _rea._run(
        model,
        path(markers),
        path(grf),
        path(external_loads),
        path(ik_tasks),
        _settings_json(None, pipeline),
        _settings_json(None, settings),
        progress,
        kinematics=path(kinematics),
        c3d=path(c3d),
        z_up_to_y_up=z_up_to_y_up,
    )
    result = RunResult(native, model)
    _enforce_fidelity(result, strict)
    return result
