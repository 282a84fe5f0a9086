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

import copy
import dataclasses
import json
import math
import os
import sys
import warnings
from typing import (
    TYPE_CHECKING,
    Any,
    Callable,
    Dict,
    List,
    Mapping,
    Optional,
    Sequence,
    Tuple,
    Union,
)

import numpy as np

from . import _rea
from ._rea import Model, ReaError, UnknownNameError
from ._pickle import _SavedRun, _Versioned, _write_atomic

if TYPE_CHECKING:  # pragma: no cover
    import pandas
    import xarray

    from ._types import FidelityVerdict, GroundReaction, ReaSummary, RunSummary

PathLike = Union[str, "os.PathLike[str]"]
Progress = Callable[[int, int, float], Any]
"""``progress(iteration, evaluations, cost)``: once per optimiser iteration."""
StageProgress = Callable[[str, int, int], Any]
"""``on_progress(stage, done, total)``: ``"IK"`` frames, ``"optimize"`` simulations against
the budget (``max_evaluations``), ``"REA segment"``s of a long window."""

RESIDUAL_LABELS = ("FX", "FY", "FZ", "MX", "MY", "MZ")

# The settings schema comes from Rust: the serde defaults of ReaSettings, IkSettings and
# PipelineSettings (``rea._rea._settings_defaults``).
_DEFAULTS: Dict[str, Dict[str, Any]] = _rea._settings_defaults()
# Top-level keys of PipelineSettings other than "rea" (everything else goes to ReaSettings).
_PIPELINE_KEYS = tuple(k for k in _DEFAULTS["pipeline"] if k != "rea")


def default_settings(kind: str = "pipeline") -> Dict[str, Any]:
    """The default settings, as Rust's serde settings structs define them.

    Parameters
    ----------
    kind : {"pipeline", "rea", "ik"}
        ``"rea"``: the ``ReaSettings`` fields (keyword arguments of :func:`solve` and
        :func:`run`); ``"ik"``: ``IkSettings`` (:func:`inverse_kinematics`, ``ik={...}``);
        ``"pipeline"``: ``PipelineSettings`` (the :func:`run` keywords besides the
        ``ReaSettings`` ones, with ``rea`` and ``ik`` nested).

    Returns
    -------
    dict
        A fresh copy: changing it changes nothing in rea.

    Examples
    --------
    >>> import rea
    >>> rea.default_settings("rea")["max_evaluations"]
    4000
    >>> rea.default_settings()["segment_seconds"]
    1.5
    """
    if kind not in _DEFAULTS:
        raise UnknownNameError(f"unknown settings kind '{kind}' (known: {', '.join(sorted(_DEFAULTS))})")
    return copy.deepcopy(_DEFAULTS[kind])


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

    def __reduce__(self) -> Any:
        # Picklable (raised in a worker process, re-raised in the caller): the message and
        # the result, as __init__ takes them.
        return (type(self), (str(self), self.result))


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


def _finish(result: Any, strict: bool, notes: Sequence[str] = ()) -> None:
    """The one warning channel: ``notes`` (input and pipeline warnings) and the fidelity
    verdict's message are kept on ``result.warnings`` and each issued as a
    :class:`ReaWarning`; a failing verdict raises :class:`FidelityError` when ``strict``
    (after the notes are kept, before any is issued)."""
    messages = list(notes)
    f = result.fidelity or {}
    verdict = f.get("verdict")
    failed: Optional[str] = None
    checks = f.get("checks", [])

    def described(status: str) -> str:
        return "; ".join(_describe_check(c) for c in checks if c.get("status") == status)

    # The warning-level checks are named also when others failed (e.g. an optimiser stopped
    # at its budget): one message per result.
    warned = described("warn")
    if verdict == "fail":
        failed = f"result does not track the measurement: {described('fail')}"
        if warned:
            failed += f"; with warnings: {warned}"
        messages.append(failed + ("" if strict else " (returned because strict=False)"))
    elif verdict == "warn":
        messages.append(f"the result tracks the measurement with warnings: {warned}")
    result.warnings = messages
    if failed is not None and strict:
        raise FidelityError(failed, result)
    for m in messages:
        warnings.warn(m, ReaWarning, stacklevel=3)


def _threads_arg(threads: Optional[int]) -> Optional[int]:
    if threads is None:
        return None
    if not isinstance(threads, int) or isinstance(threads, bool) or threads < 1:
        raise ValueError(f"threads: expected an int >= 1 or None, got {threads!r}")
    return threads


def _check_model(model: Any) -> None:
    """A clear TypeError for what is not a :class:`rea.Model` (an ``opensim.Model``, a path)."""
    if isinstance(model, Model):
        return
    kind = type(model)
    if kind.__module__.split(".")[0] == "opensim":
        raise TypeError(
            f"model is an {kind.__module__}.{kind.__name__}, not a rea.Model: convert it with "
            "rea.Model.from_opensim(model), or read its file with rea.Model.from_osim(path)")
    if isinstance(model, (str, os.PathLike)):
        raise TypeError(
            f"model is a path ({os.fspath(model)!r}), not a rea.Model: read it with "
            "rea.Model.from_osim(path) (or rea.Model.from_urdf(path))")
    raise TypeError(f"model must be a rea.Model, got {kind.__module__}.{kind.__name__}")


def _names_error(what: str, kind: str, unknown: Sequence[str], missing: Sequence[str],
                 known: Sequence[str]) -> UnknownNameError:
    parts = []
    if unknown:
        parts.append(f"not {kind}s of the model: {', '.join(map(str, unknown))}")
    if missing:
        parts.append(f"missing model {kind}s: {', '.join(missing)}")
    return UnknownNameError(f"{what}: {'; '.join(parts)} (the model's {kind}s: {', '.join(known)})")


def _aligned(x: Any, names: Sequence[str], what: str, kind: str) -> Any:
    """A labelled input in model order: a pandas DataFrame (columns) or Series (index), or an
    xarray DataArray (the coordinate of its last dimension) matched to ``names`` by label;
    anything else is returned as it is (numpy arrays keep their positional meaning)."""
    pd = sys.modules.get("pandas")
    xr = sys.modules.get("xarray")
    if pd is not None and isinstance(x, (pd.DataFrame, pd.Series)):
        labels = [str(c) for c in (x.columns if isinstance(x, pd.DataFrame) else x.index)]
        unknown = [c for c in labels if c not in names]
        missing = [n for n in names if n not in labels]
        if unknown or missing:
            raise _names_error(what, kind, unknown, missing, names)
        if len(set(labels)) != len(labels):
            raise _rea.DuplicateNameError(f"{what}: a {kind} appears twice among the labels")
        picked = x[list(names)] if isinstance(x, pd.DataFrame) else x[list(names)]
        picked = picked.to_numpy(dtype=float)
        return picked
    if xr is not None and isinstance(x, xr.DataArray):
        dim = x.dims[-1]
        labels = [str(c) for c in x.coords[dim].values] if dim in x.coords else None
        if labels is None:
            raise UnknownNameError(
                f"{what}: the DataArray's last dimension '{dim}' has no coordinate labels (the model's {kind} names)")
        unknown = [c for c in labels if c not in names]
        missing = [n for n in names if n not in labels]
        if unknown or missing:
            raise _names_error(what, kind, unknown, missing, names)
        return np.asarray(x.sel({dim: list(names)}).values, dtype=float)
    return x


def _aligned_markers(x: Any, names: Sequence[str], what: str = "markers") -> Any:
    """Markers (n, n_markers, 3) from a DataFrame with (marker, axis) MultiIndex columns or
    a DataArray with dimensions (time, marker, axis), in the model's marker order."""
    pd = sys.modules.get("pandas")
    xr = sys.modules.get("xarray")
    if pd is not None and isinstance(x, pd.DataFrame):
        if not isinstance(x.columns, pd.MultiIndex) or x.columns.nlevels != 2:
            raise _rea.ShapeError(
                f"{what}: a DataFrame of markers needs (marker, axis) MultiIndex columns, axis x, y, z")
        labels = list(dict.fromkeys(str(m) for m in x.columns.get_level_values(0)))
        unknown = [c for c in labels if c not in names]
        missing = [n for n in names if n not in labels]
        if unknown or missing:
            raise _names_error(what, "marker", unknown, missing, names)
        axes = list(dict.fromkeys(x.columns.get_level_values(1)))
        lower = [str(a).lower() for a in axes]
        if sorted(lower) != ["x", "y", "z"]:
            raise _rea.ShapeError(f"{what}: the axis level must be x, y, z, got {axes}")
        order = [axes[lower.index(a)] for a in ("x", "y", "z")]
        cols = [(m, a) for m in names for a in order]
        return x[cols].to_numpy(dtype=float).reshape(len(x), len(names), 3)
    if xr is not None and isinstance(x, xr.DataArray):
        if x.ndim != 3:
            raise _rea.ShapeError(f"{what}: a DataArray of markers has dimensions (time, marker, axis)")
        mdim = x.dims[1]
        labels = [str(c) for c in x.coords[mdim].values] if mdim in x.coords else []
        unknown = [c for c in labels if c not in names]
        missing = [n for n in names if n not in labels]
        if unknown or missing:
            raise _names_error(what, "marker", unknown, missing, names)
        return np.asarray(x.sel({mdim: list(names)}).values, dtype=float)
    return x


class _TqdmProgress:
    """``on_progress`` drawing one tqdm bar per stage (``progress=True``)."""

    def __init__(self) -> None:
        from tqdm.auto import tqdm

        self._tqdm = tqdm
        self._bar: Any = None
        self._stage: Optional[str] = None

    def __call__(self, stage: str, done: int, total: int) -> None:
        if stage != self._stage or self._bar is None:
            self.close()
            self._stage = stage
            self._bar = self._tqdm(total=total, desc=stage, leave=False)
        self._bar.total = total
        self._bar.n = min(done, total) if total else done
        self._bar.refresh()

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None


def _callbacks(progress: Any, on_progress: Optional[StageProgress]) -> Tuple[Any, Any, Any]:
    """(per-iteration callable, stage callable, tqdm closer) from ``progress=`` (a callable
    or True) and ``on_progress=``."""
    if progress is True:
        if on_progress is not None:
            raise TypeError("give progress=True or on_progress=..., not both")
        try:
            bar = _TqdmProgress()
        except ImportError:
            warnings.warn("progress=True needs tqdm (pip install tqdm): no progress bar", ReaWarning, stacklevel=3)
            return None, None, None
        return None, bar, bar
    if progress is False:
        progress = None
    if progress is not None and not callable(progress):
        raise TypeError(f"progress must be a callable or True, got {type(progress).__name__}")
    if on_progress is not None and not callable(on_progress):
        raise TypeError(f"on_progress must be a callable, got {type(on_progress).__name__}")
    return progress, on_progress, None


def _frame(time: np.ndarray, data: np.ndarray, columns: Sequence[Any]) -> "pandas.DataFrame":
    import pandas as pd

    cols = pd.MultiIndex.from_tuples(columns) if columns and isinstance(columns[0], tuple) else list(columns)
    return pd.DataFrame(np.asarray(data), columns=cols, index=pd.Index(np.asarray(time), name="time"))


def _dataarray(time: np.ndarray, data: np.ndarray, columns: Sequence[str], kind: str, unit: str) -> "xarray.DataArray":
    import xarray as xr

    return xr.DataArray(
        np.asarray(data), dims=("time", "channel"),
        coords={"time": np.asarray(time), "channel": list(columns)},
        name=kind, attrs={"units": unit},
    )


def _check_names(requested: Sequence[str], known: Sequence[str], kind: str) -> None:
    bad = [c for c in requested if c not in known]
    if bad:
        raise UnknownNameError(f"unknown {kind} {', '.join(map(repr, bad))} (valid: {', '.join(known)})")


def _html_table(rows: Sequence[Tuple[str, str]]) -> str:
    import html

    body = "".join(f"<tr><th style='text-align:left'>{html.escape(k)}</th><td>{html.escape(v)}</td></tr>" for k, v in rows)
    return f"<table>{body}</table>"


class ReaResult(_Versioned):
    """The result of REA on one trial (:func:`solve`, ``RunResult.rea``).

    Arrays are float64 with the time axis first.

    Attributes
    ----------
    time : ndarray, shape (n,)
        Seconds.
    coordinate_names, marker_names : list of str
        Model order.
    q, qd, qdd : ndarray, shape (n, nq)
        The REA motion (rad or m, per s, per s²).
    moments : ndarray, shape (n, nq)
        Inverse dynamics on the REA motion with the adjusted reactions (Nm or N; ≈ 0 on the
        root coordinates); ``moments_before`` the same on the inputs (standard inverse
        dynamics).
    residual_before, residual_after : ndarray, shape (n, 6)
        Pelvis residual ``[FX, FY, FZ, MX, MY, MZ]`` (N, Nm; world axes, moments about the
        root segment's origin) of standard inverse dynamics and of the REA solution.
    marker_errors, marker_errors_before : ndarray, shape (n, n_markers)
        m, NaN where missing ((n, 0) without markers).
    rms_change : ndarray, shape (nq,)
        RMS of q − q'.
    offset : ndarray, shape (3,)
        Estimated marker offset, m.
    contacts : list of rea.GroundReaction
        ``{name, segment, time (n,), on (n,) bool, force, point, moment (n, 3)}``, the
        adjusted reactions (world axes).
    optimizer : dict
        mode, status, n_variables, evaluations, iterations, initial_cost, final_cost,
        history.
    timings : dict
        Seconds per stage.
    reactions : str
        ``"free"`` or ``"feasible"``.
    constraint_stats : list of dict
        Per contact ``{name, frames_in_contact, <kind>: {active_fraction,
        max_free_violation, unit}}`` for the kinds ``unilateral``, ``friction``,
        ``center_of_pressure``, ``free_moment`` (as ``summary()["reactions"]["contacts"]``).
    fidelity : dict
        Does the result track the measurement? ``{"verdict": "pass"|"warn"|"fail",
        "checks": [...], "changes": [...]}`` (the README's "Fidelity checks").
    warnings : list of str
        Every warning of the call that made it (also issued as :class:`ReaWarning`).
    labels : dict
        Column labels of the output files: ``moments`` (``moments.sto``), ``residuals``,
        ``grf`` (``grf.mot``).

    Also ``max_violation``, ``rank_revealing_frames``, ``diverged_at`` (frame or None),
    ``conic_frames``/``conic_fallbacks``/``conic_failures``, ``max_prescribed_violation``.
    """

    #: The ``kind`` values of :meth:`to_dataframe` and :meth:`to_xarray`.
    KINDS = ("kinematics", "speeds", "accelerations", "moments", "moments_before",
             "residuals", "residuals_before", "residuals_after", "reactions", "marker_errors")

    time: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    moments: np.ndarray
    moments_before: np.ndarray
    residual_before: np.ndarray
    residual_after: np.ndarray
    marker_errors: np.ndarray
    marker_errors_before: np.ndarray
    rms_change: np.ndarray
    offset: np.ndarray
    optimizer: Dict[str, Any]
    timings: Dict[str, float]
    max_violation: float
    rank_revealing_frames: int
    diverged_at: Optional[int]
    reactions: str
    conic_frames: int
    conic_fallbacks: int
    conic_failures: int
    max_prescribed_violation: float

    def __init__(self, d: Dict[str, Any]):
        _take(self, d, ("time", "q", "qd", "qdd", "moments", "moments_before", "residual_before",
                        "residual_after", "marker_errors", "marker_errors_before", "rms_change",
                        "offset", "optimizer", "timings", "max_violation", "rank_revealing_frames",
                        "diverged_at", "reactions", "conic_frames", "conic_fallbacks",
                        "conic_failures", "max_prescribed_violation"))
        self.coordinate_names: List[str] = list(d["coordinate_names"])
        self.marker_names: List[str] = list(d["marker_names"])
        self.contacts: List[GroundReaction] = list(d["contacts"])
        self._summary: Dict[str, Any] = d["summary"]
        self.constraint_stats: List[Dict[str, Any]] = copy.deepcopy(self._summary["reactions"]["contacts"])
        self._rotational = np.asarray(d["rotational"], dtype=bool)
        self.fidelity: Dict[str, Any] = d.get("fidelity") or {}
        self.labels: Dict[str, List[str]] = {k: list(v) for k, v in d["labels"].items()}
        self._coordinate_tables: Dict[str, Dict[str, Any]] = d["coordinate_tables"]
        self.warnings: List[str] = []
        # report.html, made in Rust by pipeline::report (the page `rea run` writes).
        self._report_html: Optional[str] = d.get("report_html")

    @property
    def coordinates(self) -> Dict[str, np.ndarray]:
        """The REA coordinates by name.

        Returns
        -------
        dict of str to ndarray
            ``{name: q[:, i]}`` (rad or m).
        """
        return {n: self.q[:, i] for i, n in enumerate(self.coordinate_names)}

    def _degrees(self, x: np.ndarray, degrees: bool) -> np.ndarray:
        x = np.array(x, copy=True)
        if degrees:
            x[:, self._rotational] = np.degrees(x[:, self._rotational])
        return x

    def _reaction_data(self) -> np.ndarray:
        """The adjusted reactions as ``grf.mot`` holds them (force and moment zero off contact)."""
        cols = []
        for c in self.contacts:
            on = np.asarray(c["on"], dtype=bool)[:, None]
            cols += [np.where(on, c["force"], 0.0), c["point"], np.where(on, c["moment"], 0.0)]
        return np.hstack(cols) if cols else np.zeros((self.time.size, 0))

    def _table(self, kind: str, degrees: bool) -> Tuple[List[Any], np.ndarray, str]:
        """(labels, data, unit) of one kind of time series, labels as in the output files."""
        unit = "deg or m" if degrees else "rad or m"
        if kind in self._coordinate_tables:
            # Made by the function that writes the files: the coordinates, then the model's
            # coupled (dependent) coordinates, as kinematics.mot holds them.
            t = self._coordinate_tables[kind]
            per = {"kinematics": "", "speeds": " per s", "accelerations": " per s^2"}[kind]
            return list(t["labels"]), t["degrees" if degrees else "si"], unit + per
        if kind == "moments":
            return self.labels["moments"], self.moments, "Nm or N"
        if kind == "moments_before":
            return self.labels["moments"], self.moments_before, "Nm or N"
        if kind == "residuals_before":
            return self.labels["residuals"], self.residual_before, "N or Nm"
        if kind == "residuals_after":
            return self.labels["residuals"], self.residual_after, "N or Nm"
        if kind == "residuals":
            cols = [(w, lab) for w in ("before", "after") for lab in self.labels["residuals"]]
            return cols, np.hstack([self.residual_before, self.residual_after]), "N or Nm"
        if kind == "reactions":
            return self.labels["grf"], self._reaction_data(), "N, m, Nm"
        if kind == "marker_errors":
            width = self.marker_errors.shape[1]
            return self.marker_names[:width], self.marker_errors, "m"
        raise UnknownNameError(f"unknown kind '{kind}' (valid: {', '.join(self.KINDS)})")

    def to_dataframe(self, kind: Optional[str] = None, degrees: bool = True) -> "pandas.DataFrame":
        """One kind of time series as a pandas DataFrame indexed by ``time``.

        Parameters
        ----------
        kind : str, optional
            One of :attr:`KINDS`: ``"kinematics"`` (``kinematics.mot``: the coordinates,
            then the model's coupled coordinates such as ``knee_angle_r_beta``), ``"speeds"``,
            ``"accelerations"``, ``"moments"`` (``moments.sto``), ``"moments_before"``
            (``standard/moments.sto``: standard inverse dynamics), ``"residuals_before"``
            (``standard/residuals.sto``), ``"residuals_after"``, ``"residuals"`` (both, with
            (before/after, component) columns), ``"reactions"`` (``grf.mot``),
            ``"marker_errors"`` (m). Default (None): the coordinates followed by the
            moments.
        degrees : bool
            Rotational coordinates (and their speeds, accelerations) in degrees, as the
            files hold them.

        Returns
        -------
        pandas.DataFrame
            Columns named exactly as the output files' columns (``pelvis_tx_force``,
            ``knee_angle_r_moment``, ``FX``, ...).
        """
        if kind is None:
            q_labels, q, _ = self._table("kinematics", degrees)
            m_labels, m, _ = self._table("moments", degrees)
            return _frame(self.time, np.hstack([q, m]), list(q_labels) + list(m_labels))
        labels, data, _ = self._table(kind, degrees)
        return _frame(self.time, data, labels)

    def to_xarray(self, kind: str = "kinematics", degrees: bool = True) -> "xarray.DataArray":
        """One kind of time series as an ``xarray.DataArray`` with dimensions
        ``(time, channel)`` (needs xarray).

        Parameters
        ----------
        kind : str
            As :meth:`to_dataframe` (``"residuals"``: channels ``before_FX`` ...).
        degrees : bool
            As :meth:`to_dataframe`.

        Returns
        -------
        xarray.DataArray
            ``attrs["units"]`` names the units.
        """
        labels, data, unit = self._table(kind, degrees)
        flat = ["_".join(c) if isinstance(c, tuple) else c for c in labels]
        return _dataarray(self.time, data, flat, kind, unit)

    def summary(self) -> "ReaSummary":
        """The summary, with the schema of ``summary.json`` (from Rust).

        Returns
        -------
        dict
            Residual statistics (``rms``, ``max``) before and after with the Hicks et al.
            2015 pass mark, kinematic changes, marker errors of the tracked markers
            (``marker_error_ik``, ``marker_error_rea``; IK weight > 0, the untracked apart),
            offset, optimiser report, reactions, fidelity and ``window``.
            JSON-ready (:class:`rea.ReaSummary`).
        """
        return copy.deepcopy(self._summary)  # type: ignore[return-value]

    def save(self, dir: PathLike) -> None:
        """Writes the result into ``dir`` in OpenSim formats, as ``rea run`` lays it out.

        Parameters
        ----------
        dir : str or os.PathLike
            Created if needed. Written: ``kinematics.mot``, ``speeds.sto``,
            ``accelerations.sto`` (degrees), ``moments.sto``, ``grf.mot`` + ``grf.xml``
            (adjusted reactions), ``residuals.sto`` (after REA), ``standard/moments.sto``,
            ``standard/residuals.sto`` (standard inverse dynamics on the inputs),
            ``summary.json``, ``report.html`` (the page of ``rea run``: fidelity, residuals,
            coordinates input vs REA, reactions, moments, marker errors).

        Returns
        -------
        None
        """
        from ._files import ExternalForce, ExternalLoads, write_external_loads, write_storage

        out = os.fspath(dir)
        os.makedirs(os.path.join(out, "standard"), exist_ok=True)
        files = [
            ("kinematics.mot", "kinematics", "Coordinates", True),
            ("speeds.sto", "speeds", "Speeds", True),
            ("accelerations.sto", "accelerations", "Accelerations", True),
            ("moments.sto", "moments", "Inverse Dynamics", False),
            ("residuals.sto", "residuals_after", "Residuals", False),
            (os.path.join("standard", "moments.sto"), "moments_before", "Inverse Dynamics", False),
            (os.path.join("standard", "residuals.sto"), "residuals_before", "Residuals", False),
            ("grf.mot", "reactions", "GRF (REA adjusted)", False),
        ]
        for name, kind, title, deg in files:
            labels, data, _ = self._table(kind, deg)
            write_storage(os.path.join(out, name), self.time, data, labels, in_degrees=deg, name=title)
        forces = []
        grf = self.labels["grf"]
        for k, c in enumerate(self.contacts):
            ids = [grf[9 * k + 3 * j][:-1] for j in range(3)]
            forces.append(ExternalForce(
                name=c["name"], applied_to_body=c["segment"], force_identifier=ids[0],
                point_identifier=ids[1], torque_identifier=ids[2], data_source_name="grf.mot"))
        write_external_loads(os.path.join(out, "grf.xml"), ExternalLoads(forces=forces, datafile="grf.mot"))
        _write_text_atomic(os.path.join(out, "summary.json"), json.dumps(self._summary, indent=2))
        if self._report_html is not None:
            _write_text_atomic(os.path.join(out, "report.html"), self._report_html)

    def to_opensim_tables(self) -> Dict[str, Any]:
        """The time series as OpenSim tables in memory (needs the ``opensim`` package).

        Returns
        -------
        dict of str to opensim.TimeSeriesTable
            One table per kind of :meth:`to_dataframe` that is a file of ``save``
            (``kinematics``, ``speeds``, ``accelerations``, ``moments``,
            ``moments_before``, ``residuals_before``, ``residuals_after``, ``reactions``),
            columns and ``inDegrees`` metadata as in the files.
        """
        import opensim

        out: Dict[str, Any] = {}
        for kind in ("kinematics", "speeds", "accelerations", "moments", "moments_before",
                     "residuals_before", "residuals_after", "reactions"):
            degrees = kind in ("kinematics", "speeds", "accelerations")
            labels, data, _ = self._table(kind, degrees)
            table = opensim.TimeSeriesTable()
            table.setColumnLabels(list(labels))
            for k, t in enumerate(self.time):
                table.appendRow(float(t), opensim.RowVector(np.asarray(data[k], dtype=float).tolist()))
            table.addTableMetaDataString("inDegrees", "yes" if degrees else "no")
            out[kind] = table
        return out

    def plot(self, coordinates: Optional[Sequence[str]] = None, ax: Any = None, degrees: bool = True) -> Any:
        """Coordinates of the REA motion against time.

        Parameters
        ----------
        coordinates : sequence of str, optional
            Coordinate names (default hip, knee and ankle flexion of the right leg);
            an unknown name raises :class:`UnknownNameError` listing the valid ones.
        ax : matplotlib Axes, optional
            Drawn into (default a new figure's axes).
        degrees : bool
            Rotations in degrees.

        Returns
        -------
        matplotlib.axes.Axes
            The axes drawn into.
        """
        coordinates = _default_coordinates(self.coordinate_names, coordinates)
        if ax is None:
            import matplotlib.pyplot as plt

            _, ax = plt.subplots()
        q = self._degrees(self.q, degrees)
        for c in coordinates:
            ax.plot(self.time, q[:, self.coordinate_names.index(c)], label=c)
        ax.set_xlabel("time (s)")
        ax.legend(fontsize=7)
        return ax

    def _summary_rows(self) -> List[Tuple[str, str]]:
        s = self._summary
        after = s["residuals_after"]
        before = s["residuals_before"]
        rows = [
            ("frames", f"{self.time.size} ({self.time[0]:.3f}-{self.time[-1]:.3f} s)"),
            ("fidelity", str(self.fidelity.get("verdict", "?"))),
            ("optimizer", f"{self.optimizer.get('status')} after {self.optimizer.get('evaluations')} simulations"),
        ]
        for c in RESIDUAL_LABELS:
            rows.append((f"residual {c} RMS before -> after",
                         f"{before[c]['rms']:.3g} -> {after[c]['rms']:.3g}"))
        mk = s.get("marker_error_rea")
        if mk and mk.get("mean_rms_mm") is not None:
            rows.append(("marker RMS (tracked), mm", f"{mk['mean_rms_mm']:.2f}"))
        for w in self.warnings:
            rows.append(("warning", w))
        return rows

    def _repr_html_(self) -> str:
        return "<b>rea.ReaResult</b>" + _html_table(self._summary_rows())

    def __repr__(self) -> str:
        after = float(np.max(np.abs(self.residual_after), initial=0.0))
        return (
            f"<rea.ReaResult {self.time.size} frames x {len(self.coordinate_names)} coordinates, "
            f"optimizer {self.optimizer.get('status')}, max |residual after| {after:.3g}, "
            f"fidelity {self.fidelity.get('verdict', '?')}>"
        )


def _write_text_atomic(path: str, text: str) -> None:
    """Writes ``text`` (UTF-8) to ``path`` atomically (:func:`rea._pickle._write_atomic`)."""
    _write_atomic(path, text.encode("utf-8"))


def _default_coordinates(names: Sequence[str], coordinates: Optional[Sequence[str]]) -> List[str]:
    if coordinates is None:
        wanted = ["hip_flexion_r", "knee_angle_r", "ankle_angle_r"]
        return [c for c in wanted if c in names] or list(names[-3:])
    if isinstance(coordinates, str):
        coordinates = [coordinates]
    _check_names(coordinates, names, "coordinate")
    return list(coordinates)


def _take(obj: Any, d: Dict[str, Any], keys: Sequence[str], optional: Sequence[str] = ()) -> None:
    """Sets ``obj.<k>`` to ``d[k]`` for each of ``keys`` and to ``d.get(k)`` for each of
    ``optional`` (the attributes a result class declares, from the dict Rust gives)."""
    for k in keys:
        setattr(obj, k, d[k])
    for k in optional:
        setattr(obj, k, d.get(k))


class IkResult(_Versioned):
    """Marker IK of a trial.

    Attributes
    ----------
    q : ndarray, shape (n, nq)
        Coordinates (rad or m) in ``coordinate_names`` order.
    rms : ndarray, shape (n,)
        RMS marker error per frame, m.
    marker_errors : ndarray, shape (n, n_markers)
        m (NaN where missing or weight 0).
    max_error, max_marker, iterations, n_used : ndarray, shape (n,)
        Largest error (m) and its marker index, solver iterations, markers used.
    time : ndarray or None
        (n,) s on the uniform grid the pipeline resampled the frames to (the grid of
        ``RunResult.rea.time``), when it comes from :func:`run`; ``file_time`` the times
        as in the marker file.
    q_filtered, qd_filtered, qdd_filtered : ndarray or None
        The filtered coordinates and their derivatives (from :func:`run`).
    """

    q: np.ndarray
    rms: np.ndarray
    marker_errors: np.ndarray
    max_error: np.ndarray
    max_marker: np.ndarray
    iterations: np.ndarray
    n_used: np.ndarray
    time: Optional[np.ndarray]
    file_time: Optional[np.ndarray]
    q_filtered: Optional[np.ndarray]
    qd_filtered: Optional[np.ndarray]
    qdd_filtered: Optional[np.ndarray]

    def __init__(self, d: Dict[str, Any], coordinate_names: Sequence[str],
                 rotational: Optional[Sequence[bool]] = None, marker_names: Sequence[str] = ()):
        self.coordinate_names = list(coordinate_names)
        self.marker_names = list(marker_names)
        _take(self, d, ("q", "rms", "marker_errors", "max_error", "max_marker", "iterations", "n_used"),
              optional=("time", "file_time", "q_filtered", "qd_filtered", "qdd_filtered"))
        self._rotational = np.asarray(
            rotational if rotational is not None else [True] * len(self.coordinate_names), dtype=bool)
        # The coordinates followed by the model's coupled coordinates (Rust's
        # pipeline::results::coordinate_table, as standard/ik.mot holds them).
        self._tables: Dict[str, Optional[Dict[str, Any]]] = {
            "ik": d.get("coordinate_table"), "filtered": d.get("filtered_table")}

    def _time(self) -> np.ndarray:
        return self.time if self.time is not None else np.arange(self.q.shape[0], dtype=float)

    def to_dataframe(self, degrees: bool = True, filtered: bool = False) -> "pandas.DataFrame":
        """The IK coordinates as a pandas DataFrame indexed by ``time`` (frame numbers when
        the result has no time).

        Parameters
        ----------
        degrees : bool
            Rotational coordinates in degrees (as ``standard/ik.mot``).
        filtered : bool
            The filtered coordinates (``q_filtered``, from :func:`run`) instead of IK's.

        Returns
        -------
        pandas.DataFrame
            The coordinates, then the model's coupled coordinates (such as
            ``knee_angle_r_beta``), as ``standard/ik.mot`` holds them.
        """
        labels, q = self._table(degrees, filtered)
        return _frame(self._time(), q, labels)

    def _table(self, degrees: bool, filtered: bool) -> Tuple[List[str], np.ndarray]:
        """(labels, data): the coordinates and the coupled coordinates, as the files hold them."""
        q = self.q_filtered if filtered else self.q
        if q is None:
            raise ReaError("this IK result has no filtered coordinates (they come from rea.run)")
        table = self._tables["filtered" if filtered else "ik"]
        if table is not None:
            return list(table["labels"]), np.array(table["degrees" if degrees else "si"], copy=True)
        q = np.array(q, copy=True)
        if degrees:
            q[:, self._rotational] = np.degrees(q[:, self._rotational])
        return list(self.coordinate_names), q

    def save(self, path: PathLike) -> None:
        """Writes the IK coordinates as an OpenSim motion file (degrees, like OpenSim's IK).

        Parameters
        ----------
        path : str or os.PathLike
            The ``.mot`` file: the coordinates, then the model's coupled coordinates (the
            columns of :meth:`to_dataframe`).

        Returns
        -------
        None
        """
        from ._files import write_storage

        labels, q = self._table(True, False)
        write_storage(path, self._time(), q, labels, in_degrees=True, name="Coordinates")

    def __repr__(self) -> str:
        return f"<rea.IkResult {self.q.shape[0]} frames, mean RMS {np.nanmean(self.rms) * 1e3:.2f} mm>"


def _rotational(model: Model) -> List[bool]:
    return [k == "rotational" for k in model.coordinate_kinds]


def solve(
    model: Model,
    time: Any,
    q: Any,
    qd: Any,
    qdd: Any,
    contacts: Optional[Sequence[Mapping[str, Any]]] = None,
    markers: Any = None,
    settings: Optional[Mapping[str, Any]] = None,
    progress: Union[None, bool, Progress] = None,
    reactions: Optional[str] = None,
    *,
    strict: bool = True,
    on_progress: Optional[StageProgress] = None,
    threads: Optional[int] = None,
    **kwargs: Any,
) -> ReaResult:
    """Runs REA (Remy & Thelen 2009) on measured arrays.

    Parameters
    ----------
    model : rea.Model
        The model (an ``opensim.Model``: convert it with :meth:`rea.Model.from_opensim`).
    time : array_like, shape (n,)
        Strictly increasing, s.
    q, qd, qdd : array_like or pandas.DataFrame or xarray.DataArray, shape (n, nq)
        Measured coordinates (rad or m) and their derivatives. numpy arrays are in the
        order of ``model.coordinate_names``; DataFrames (columns) and DataArrays (last
        dimension's labels) are matched to the coordinates by name, and an unknown or
        missing name raises :class:`UnknownNameError`.
    contacts : list of dict, optional
        ``{segment (name or index), force (n, 3) N, point (n, 3) m[, moment (n, 3) Nm,
        on (n,) bool, name]}`` in world axes (``on`` defaults to always, ``moment`` to
        zero, ``name`` to the segment): a :class:`rea.GroundReaction` (its ``time`` is
        not read: the reactions are on the frames ``time``).
    markers : array_like or pandas.DataFrame or xarray.DataArray, optional
        (n, n_markers, 3) m in the model's marker order, NaN where missing; a DataFrame
        with (marker, axis) MultiIndex columns or a DataArray (time, marker, axis) is
        matched by marker name.
    settings : dict, optional
        ``ReaSettings`` fields (:func:`default_settings` ``("rea")``); keyword arguments
        are merged in: ``optimize="pelvis"|"full"|"none"``, ``kp``, ``kv``, ``force_sd``,
        ``max_evaluations``, ``feasible={...}``, ``fidelity={...}`` ...
    progress : callable or bool, optional
        ``progress(iteration, evaluations, cost)`` once per optimiser iteration; ``True``
        shows a tqdm progress bar (when tqdm is installed). If the callable raises, the
        optimisation is cancelled and the exception propagates.
    reactions : {"free", "feasible"}, optional
        The paper's least-squares step, or reactions kept physically possible.
    strict : bool
        A failing fidelity verdict raises :class:`FidelityError` (carrying the result);
        ``False`` returns the result with a :class:`ReaWarning`.
    on_progress : callable, optional
        ``on_progress(stage, done, total)``: ``("optimize", simulations, budget)``.
    threads : int, optional
        Threads of this call (the outer search evaluates its simulations in parallel);
        ``None``: :func:`rea.set_num_threads`'s count (default: the number of cores). The
        result does not depend on it.

    Returns
    -------
    ReaResult
        With ``fidelity`` and ``warnings`` (each warning also issued as
        :class:`ReaWarning`: a warning fidelity verdict, e.g. an optimiser stopped at its
        budget).

    Notes
    -----
    The GIL is released while solving.
    """
    _check_model(model)
    if reactions is not None:
        kwargs["reactions"] = reactions
    names = model.coordinate_names
    q, qd, qdd = (_aligned(x, names, w, "coordinate") for x, w in ((q, "q"), (qd, "qd"), (qdd, "qdd")))
    if markers is not None:
        markers = _aligned_markers(markers, model.marker_names)
    if contacts is not None:
        contacts = [_contact_arg(c, i) for i, c in enumerate(contacts)]
    it, stages, bar = _callbacks(progress, on_progress)
    try:
        d = _rea._solve(model, time, q, qd, qdd, contacts, markers, _settings_json(settings, kwargs), it, stages,
                        threads=_threads_arg(threads))
    finally:
        if bar is not None:
            bar.close()
    result = ReaResult(d)
    _finish(result, strict)
    return result


def _contact_arg(c: Any, i: int) -> Any:
    if not isinstance(c, Mapping):
        return c
    c = dict(c)
    on = c.get("on")
    if on is not None:
        c["on"] = np.asarray(on).astype(np.float64)
    return c


def inverse_kinematics(
    model: Model,
    markers: Any,
    weights: Any = None,
    *,
    progress: Union[None, bool] = None,
    on_progress: Optional[StageProgress] = None,
    **settings: Any,
) -> IkResult:
    """Marker inverse kinematics on every frame.

    Parameters
    ----------
    model : rea.Model
        The model.
    markers : array_like or pandas.DataFrame or xarray.DataArray
        (n, n_markers, 3) m in the model's marker order (NaN missing); labelled inputs are
        matched by marker name (see :func:`solve`).
    weights : array_like or pandas.Series, optional
        (n_markers,), default the model's; 0 = not tracked. A Series is matched by marker
        name.
    progress : bool, optional
        ``True``: a tqdm bar over the frames.
    on_progress : callable, optional
        ``on_progress("IK", frames_done, n_frames)``.
    **settings
        ``IkSettings`` fields (``max_iterations``, ``step_tolerance``, ``cost_tolerance``,
        ``initial_damping``, ``global_starts``).

    Returns
    -------
    IkResult
    """
    _check_model(model)
    markers = _aligned_markers(markers, model.marker_names)
    if weights is not None:
        weights = _aligned(weights, model.marker_names, "weights", "marker")
    _, stages, bar = _callbacks(progress, on_progress)
    try:
        d = _rea._inverse_kinematics(model, markers, weights, _settings_json(None, settings), stages)
    finally:
        if bar is not None:
            bar.close()
    return IkResult(d, model.coordinate_names, _rotational(model), model.marker_names)


def filter(x: Any, cutoff_hz: float, rate_hz: float, order: int = 4) -> np.ndarray:
    """Zero-lag low-pass Butterworth filter along axis 0.

    Parameters
    ----------
    x : array_like, shape (n,) or (n, channels)
        The signal.
    cutoff_hz, rate_hz : float
        Cutoff and sampling frequency, Hz.
    order : int
        The effective order after the forward and backward passes (even; 4 = a 2nd order
        filter run twice, as ``scipy.signal.filtfilt(*butter(2, ...))`` with its default
        odd padding).

    Returns
    -------
    ndarray
        Same shape as ``x``.
    """
    return _rea._filter(x, float(cutoff_hz), float(rate_hz), int(order))


def synthesize(
    model: Model,
    duration: float = 2.2,
    noise_sd: float = 0.0,
    offset: Any = (0.0, 0.0, 0.0),
    seed: int = 0,
    rate_hz: float = 120.0,
    start: float = 0.0,
) -> Dict[str, Any]:
    """The built-in synthetic walking trial (``rea_core::synth``): test and benchmark
    support, not a gait model of any subject.

    Parameters
    ----------
    model : rea.Model
        Must carry the built-in gait's feet (``calcn_r``, ``calcn_l``):
        :meth:`Model.builtin`.
    duration, start, rate_hz : float
        s, s, Hz.
    noise_sd : float
        Gaussian marker noise SD, m.
    offset : array_like, shape (3,)
        Added to every marker, m.
    seed : int
        Noise seed.

    Returns
    -------
    dict
        ``time`` (n,), ``q``, ``qd``, ``qdd``, ``tau`` (n, nq), ``markers`` (n,
        n_markers, 3) with noise and offset, ``markers_true``, ``contacts`` (list of dicts
        as :func:`solve` takes), ``coordinate_names``, ``marker_names``. The motion is
        dynamically consistent with its reactions (``tau`` has zero root forces).
    """
    _check_model(model)
    return _rea._synthesize(model, float(duration), float(noise_sd), offset, int(seed), float(rate_hz), float(start))


class RunResult(_Versioned):
    """The result of :func:`run`.

    Attributes
    ----------
    rea : ReaResult
        REA on the analysed window.
    ik : IkResult
        IK on the whole trial, on the uniform time grid of ``rea.time``.
    warnings : list of str
        Every warning of the run: input notes, the pipeline's, the fidelity verdict's
        (each also issued as :class:`ReaWarning`).
    window : tuple of int
        First and last frame of the analysed window.
    fidelity : dict
        The verdict, as ``summary()["fidelity"]``.
    """

    def __init__(self, native: Any, model: Model):
        self._native = native
        self._model = model
        self.rea = ReaResult(native.rea())
        self.ik = IkResult(native.ik(), model.coordinate_names, _rotational(model), model.marker_names)
        self.warnings: List[str] = list(native.warnings)
        self.window: Tuple[int, int] = tuple(native.window)  # type: ignore[assignment]
        self.fidelity: Dict[str, Any] = self.rea.fidelity

    def __getstate__(self) -> Dict[str, Any]:
        # The native part as its summary and the bytes of the files save() writes
        # (rea._pickle says why).
        state = super().__getstate__()
        state["_native"] = _SavedRun.of(self._native)
        return state

    def __deepcopy__(self, memo: Dict[int, Any]) -> "RunResult":
        # The native part and the model are immutable: shared; the rest copied.
        new = type(self).__new__(type(self))
        memo[id(self)] = new
        for k, v in self.__dict__.items():
            new.__dict__[k] = v if k in ("_native", "_model") else copy.deepcopy(v, memo)
        return new

    def summary(self) -> "RunSummary":
        """The summary ``rea run`` writes as ``summary.json``.

        Returns
        -------
        dict
            Inputs with SHA-256 hashes, settings, residual statistics with Hicks et al.
            2015 pass marks, marker errors, fidelity, ... (:class:`rea.RunSummary`).
        """
        return self._native.summary()  # type: ignore[no-any-return]

    def save(self, dir: PathLike) -> None:
        """Writes the results into ``dir`` exactly as ``rea run --out dir`` does.

        Parameters
        ----------
        dir : str or os.PathLike
            ``kinematics.mot``, ``speeds.sto``, ``accelerations.sto``, ``moments.sto``,
            ``grf.mot``/``grf.xml``, ``summary.json``, ``report.html``, ``standard/``
            (inverse dynamics before REA). Raises :class:`NumericalError` if the REA
            simulation diverged.

        Returns
        -------
        None
        """
        self._native.save(os.fspath(dir))

    def to_dataframe(self, kind: Optional[str] = None, degrees: bool = True) -> "pandas.DataFrame":
        """A time series of the run as a pandas DataFrame indexed by ``time``.

        Parameters
        ----------
        kind : str, optional
            ``"ik"`` (IK on the whole trial), ``"ik_filtered"`` (the filtered coordinates
            REA tracks), or any kind of :meth:`ReaResult.to_dataframe` (the window).
        degrees : bool
            Rotations in degrees.

        Returns
        -------
        pandas.DataFrame
        """
        if kind == "ik":
            return self.ik.to_dataframe(degrees)
        if kind == "ik_filtered":
            return self.ik.to_dataframe(degrees, filtered=True)
        return self.rea.to_dataframe(kind, degrees)

    def to_xarray(self, kind: str = "kinematics", degrees: bool = True) -> "xarray.DataArray":
        """As :meth:`ReaResult.to_xarray` on the window.

        Parameters
        ----------
        kind : str
            A kind of :meth:`ReaResult.to_dataframe`.
        degrees : bool
            Rotations in degrees.

        Returns
        -------
        xarray.DataArray
        """
        return self.rea.to_xarray(kind, degrees)

    def to_opensim_tables(self) -> Dict[str, Any]:
        """As :meth:`ReaResult.to_opensim_tables` on the window.

        Returns
        -------
        dict of str to opensim.TimeSeriesTable
        """
        return self.rea.to_opensim_tables()

    def plot(self, coordinates: Optional[Sequence[str]] = None, ax: Any = None) -> Any:
        """The six pelvis residuals before/after REA and a few coordinates, IK vs REA.

        Parameters
        ----------
        coordinates : sequence of str, optional
            Default hip, knee, ankle flexion of the right leg when present; an unknown
            name raises :class:`UnknownNameError` listing the valid ones.
        ax : array of matplotlib Axes, optional
            ``2 x max(3, len(coordinates))`` axes to draw into (e.g. from
            ``plt.subplots(2, 3)``); default a new figure.

        Returns
        -------
        matplotlib.figure.Figure
        """
        r = self.rea
        names = r.coordinate_names
        coordinates = _default_coordinates(names, coordinates)
        width = max(3, len(coordinates))
        if ax is None:
            import matplotlib.pyplot as plt

            fig, axes = plt.subplots(2, width, figsize=(13, 6.5), squeeze=False)
        else:
            axes = np.asarray(ax, dtype=object)
            if axes.shape != (2, width):
                raise _rea.ShapeError(f"ax: expected a 2 x {width} array of Axes, got shape {axes.shape}")
            fig = axes[0, 0].figure
        for j in range(2):
            a = axes[0, j]
            for i in range(3 * j, 3 * j + 3):
                lab = RESIDUAL_LABELS[i]
                (line,) = a.plot(r.time, r.residual_before[:, i], "--", label=f"{lab} ID")
                a.plot(r.time, r.residual_after[:, i], "-", color=line.get_color(), label=f"{lab} REA")
            a.set_title("pelvis residual " + ("force (N)" if j == 0 else "moment (Nm)"))
            a.set_xlabel("time (s)")
            a.legend(fontsize=7)
        for j in range(2, width):
            axes[0, j].axis("off")
        for j, c in enumerate(coordinates):
            a = axes[1, j]
            i = names.index(c)
            scale = np.degrees(1.0) if r._rotational[i] else 1.0
            if self.ik.time is not None:
                a.plot(self.ik.time, self.ik.q[:, i] * scale, color="0.6", label="IK")
            a.plot(r.time, r.q[:, i] * scale, label="REA")
            a.set_title(c + (" (deg)" if r._rotational[i] else " (m)"))
            a.set_xlabel("time (s)")
            a.legend(fontsize=7)
        for j in range(len(coordinates), width):
            axes[1, j].axis("off")
        if ax is None:
            fig.tight_layout()
        return fig

    def _repr_html_(self) -> str:
        rows = [("window frames", f"{self.window[0]}-{self.window[1]}")] + self.rea._summary_rows()
        rows += [("warning", w) for w in self.warnings if w not in self.rea.warnings]
        return "<b>rea.RunResult</b>" + _html_table(rows)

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
    progress: Union[None, bool, Progress] = None,
    reactions: str = "free",
    *,
    kinematics: Optional[PathLike] = None,
    c3d: Optional[PathLike] = None,
    z_up_to_y_up: bool = False,
    strict: bool = True,
    on_progress: Optional[StageProgress] = None,
    threads: Optional[int] = None,
    **settings: Any,
) -> RunResult:
    """The lab pipeline of ``rea run``: markers (TRC, or the points of a C3D) → IK →
    zero-lag filtering and spline derivatives → reactions → REA.

    Parameters
    ----------
    model : rea.Model
        The model (an ``opensim.Model``: convert it with :meth:`rea.Model.from_opensim`).
    markers : str or os.PathLike, optional
        TRC file.
    grf, external_loads : str or os.PathLike, optional
        The GRF file and the ExternalLoads XML naming its columns; a GRF file alone (or a
        C3D's force plates) is assigned to the feet automatically
        (``summary()["plate_assignments"]``).
    ik_tasks : str or os.PathLike, optional
        An OpenSim IK task set (marker weights, coordinate tasks).
    window : None, "cycle" or (start, end)
        The whole trial, the first gait cycle found from the reactions, or seconds (None
        for open).
    optimize : {"pelvis", "full", "none"}
        What REA's search varies.
    progress : callable or bool, optional
        ``progress(iteration, evaluations, cost)`` per optimiser iteration, or ``True`` for
        a tqdm bar per stage.
    reactions : {"free", "feasible"}
        As in :func:`solve`.
    kinematics : str or os.PathLike, optional
        Coordinates computed elsewhere (e.g. OpenSim's IK ``.mot``) instead of rea's IK;
        markers are then optional. A column for every unlocked model coordinate is needed
        (else :class:`InvalidValueError` naming the missing ones and similar columns).
    c3d : str or os.PathLike, optional
        A C3D trial (points and force plates).
    z_up_to_y_up : bool
        The C3D lab is z-up.
    strict : bool
        As in :func:`solve`; the :class:`FidelityError`'s ``result`` is the complete
        :class:`RunResult` (``save`` still works).
    on_progress : callable, optional
        ``on_progress(stage, done, total)``: ``"IK"`` frames, ``"optimize"`` simulations
        against the budget, ``"REA segment"``s.
    threads : int, optional
        As in :func:`solve`.
    **settings
        ``ReaSettings`` fields, or the pipeline's (``PipelineSettings``:
        :func:`default_settings`): ``filter`` (dict), ``contact_threshold``,
        ``pad_seconds``, ``feet``, ``segment_seconds``, ``lead_seconds``,
        ``plate_foot_distance``, ``ik`` (dict).
    adjust_model : str or dict, optional
        ``"none"`` (default: the mass and torso-COM corrections are estimated and reported
        in ``summary()["model_adjustment"]``, not applied), ``"com"``, ``"mass"``,
        ``"mass+com"``, ``"segments"``, or a dict of ``AdjustSettings`` fields.

    Returns
    -------
    RunResult
    """
    _check_model(model)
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
    it, stages, bar = _callbacks(progress, on_progress)
    try:
        native = _rea._run(
            model,
            path(markers),
            path(grf),
            path(external_loads),
            path(ik_tasks),
            _settings_json(None, pipeline),
            _settings_json(None, settings),
            it,
            kinematics=path(kinematics),
            c3d=path(c3d),
            z_up_to_y_up=z_up_to_y_up,
            on_progress=stages,
            threads=_threads_arg(threads),
        )
    finally:
        if bar is not None:
            bar.close()
    result = RunResult(native, model)
    _finish(result, strict, result.warnings)
    result.rea.warnings = list(result.warnings)
    return result


# --- rea.scale: OpenSim's ScaleTool from its set-up file (issue 20, docs/scaling.md) ---

@dataclasses.dataclass(frozen=True)
class ScaleResult(_Versioned):
    """What :func:`scale` computed and wrote.

    ``factors``: body name -> (3,) scale factors; ``measurements``: measurement name -> its
    factor (``None`` when not used, see ``warnings``); ``static_pose``: coordinate name ->
    value of the static IK (rad or m); ``moved``: markers placed; ``static_errors``: RMS and
    largest marker error of the static pose (m); ``files``: the files written (``model``,
    ``scale_set``, ``markers``, ``motion``); ``model``: the scaled model, read back from
    ``files["model"]``."""

    factors: Dict[str, np.ndarray]
    measurements: Dict[str, Optional[float]]
    static_pose: Dict[str, float]
    moved: List[str]
    static_errors: Optional[Tuple[float, float]]
    warnings: List[str]
    files: Dict[str, Optional[str]]
    model: Model


def scale(setup: PathLike, out: PathLike, *, model: Optional[PathLike] = None,
          static: Optional[PathLike] = None, mass: Optional[float] = None) -> ScaleResult:
    """Scales a generic OpenSim model and places its markers as OpenSim's ScaleTool does.

    Reads the ScaleTool set-up ``setup`` (paths inside relative to its folder) and writes
    the result as ``rea scale`` does (docs/scaling.md).

    Parameters
    ----------
    setup : str or os.PathLike
        OpenSim ScaleTool set-up XML.
    out : str or os.PathLike
        The scaled model with its markers placed (.osim); the scale factors, the placed
        marker set and the static pose are written beside it.
    model : str or os.PathLike, optional
        The generic model, instead of the set-up's.
    static : str or os.PathLike, optional
        The static trial (.trc), instead of the set-up's.
    mass : float, optional
        Subject mass in kg, instead of the set-up's.

    Returns
    -------
    ScaleResult
        Factors, measurements, static pose, placed markers, files and the scaled model.
    """
    d = _rea._scale(
        os.fspath(setup), os.fspath(out),
        None if model is None else os.fspath(model),
        None if static is None else os.fspath(static),
        None if mass is None else float(mass),
    )
    files = {k: (None if v is None else os.fspath(v)) for k, v in d["files"].items()}
    return ScaleResult(
        factors={k: np.asarray(v) for k, v in d["factors"].items()},
        measurements=dict(d["measurements"]),
        static_pose=dict(d["static_pose"]),
        moved=list(d["moved"]),
        static_errors=None if d["static_errors"] is None else tuple(d["static_errors"]),
        warnings=list(d["warnings"]),
        files=files,
        model=Model.from_osim(files["model"]),
    )


def trials_dataframe(
    results: Union[Mapping[str, Any], Sequence[Any]],
    kind: str = "kinematics",
    degrees: bool = True,
    layout: str = "wide",
) -> "pandas.DataFrame":
    """Many trials' results as one pandas DataFrame.

    Parameters
    ----------
    results : dict of str to result, or sequence of results
        :class:`ReaResult` or :class:`RunResult` objects, by trial name (a sequence is
        numbered 0, 1, ...).
    kind : str
        A kind of :meth:`ReaResult.to_dataframe` (or ``"ik"`` for run results).
    degrees : bool
        Rotations in degrees.
    layout : {"wide", "long"}
        ``"wide"``: a (trial, time) MultiIndex and the file's columns; ``"long"``: tidy
        rows ``trial, time, channel, value``.

    Returns
    -------
    pandas.DataFrame
    """
    import pandas as pd

    items = results.items() if isinstance(results, Mapping) else enumerate(results)
    wide = pd.concat({name: r.to_dataframe(kind, degrees) for name, r in items}, names=["trial", "time"])
    if layout == "wide":
        return wide
    if layout == "long":
        if isinstance(wide.columns, pd.MultiIndex):
            wide.columns = ["_".join(map(str, c)) for c in wide.columns]
        return wide.rename_axis(columns="channel").stack().rename("value").reset_index()
    raise UnknownNameError(f"unknown layout '{layout}' (valid: wide, long)")


class Demo(_Versioned):
    """What :func:`demo` made: the demo's input files, model, trial and result.

    Attributes
    ----------
    dir : str
        The folder (``input/`` holds the inputs, the results are beside it).
    inputs : dict of str to str
        Paths: ``markers`` (TRC), ``grf`` (.mot), ``external_loads`` (XML), ``model``
        (``demo_model.osim``), ``ik_tasks`` (``demo_ik_tasks.xml``), as ``rea demo`` writes
        them.
    model : rea.Model
        The built-in model the trial was made with.
    trial : dict
        The synthetic trial (:func:`synthesize`).
    result : RunResult
        :func:`run` on the input files (window ``"cycle"``), saved into ``dir``.
    """

    def __init__(self, dir: str, inputs: Dict[str, str], model: Model, trial: Dict[str, Any], result: RunResult):
        self.dir = dir
        self.inputs = inputs
        self.model = model
        self.trial = trial
        self.result = result

    def __repr__(self) -> str:
        return f"<rea.Demo in {self.dir!r}; {self.result!r}>"


def demo(dir: Optional[PathLike] = None, noise_mm: float = 6.0, seed: int = 1, optimize: str = "pelvis") -> Demo:
    """The demo of ``rea demo`` from Python: the built-in synthetic walking trial written as
    lab files and run through the whole pipeline.

    Parameters
    ----------
    dir : str or os.PathLike, optional
        Output folder (default a new temporary folder): the inputs go to ``dir/input``
        (``demo_walk.trc``, ``demo_walk_grf.mot``, ``demo_walk_grf.xml``,
        ``demo_model.osim``, ``demo_ik_tasks.xml``: the model's marker weights), the
        results into ``dir``: the same files as ``rea demo --out dir`` except the CLI's
        ``manifest.json`` (its atomic result set's record).
    noise_mm : float
        Marker noise SD, mm (the CLI's default 6).
    seed : int
        Noise seed (the CLI's default 1).
    optimize : {"pelvis", "full", "none"}
        As in :func:`run`.

    Returns
    -------
    Demo
        The inputs (paths, model, trial) and the result.
    """
    import tempfile

    from ._files import write_storage, write_trc, ExternalForce, ExternalLoads, write_external_loads

    out = os.fspath(dir) if dir is not None else tempfile.mkdtemp(prefix="rea-demo-")
    inp = os.path.join(out, "input")
    os.makedirs(inp, exist_ok=True)
    model = Model.builtin()
    trial = synthesize(model, duration=2.2, noise_sd=noise_mm * 1e-3, seed=seed)
    inputs = {
        "markers": os.path.join(inp, "demo_walk.trc"),
        "grf": os.path.join(inp, "demo_walk_grf.mot"),
        "external_loads": os.path.join(inp, "demo_walk_grf.xml"),
        "model": os.path.join(inp, "demo_model.osim"),
        "ik_tasks": os.path.join(inp, "demo_ik_tasks.xml"),
    }
    write_trc(inputs["markers"], trial["markers"], trial["marker_names"], 120.0, units="mm", time=trial["time"])
    labels: List[str] = []
    cols: List[np.ndarray] = []
    forces = []
    for c in trial["contacts"]:
        prefix = "1_" if c["segment"].endswith("_l") else ""
        on = np.asarray(c["on"], dtype=bool)[:, None]
        for ident, v in (("ground_force_v", np.where(on, c["force"], 0.0)), ("ground_force_p", c["point"]),
                         ("ground_torque_", np.where(on, c["moment"], 0.0))):
            labels += [f"{prefix}{ident}{ax}" for ax in "xyz"]
            cols.append(v)
        forces.append(ExternalForce(
            name=c["name"], applied_to_body=c["segment"], force_identifier=f"{prefix}ground_force_v",
            point_identifier=f"{prefix}ground_force_p", torque_identifier=f"{prefix}ground_torque_",
            data_source_name="demo_walk_grf.mot"))
    write_storage(inputs["grf"], trial["time"], np.hstack(cols), labels, name="demo_walk_grf")
    write_external_loads(inputs["external_loads"], ExternalLoads(forces=forces, datafile="demo_walk_grf.mot"))
    model.to_osim(inputs["model"])
    # Its marker weights, which an .osim MarkerSet cannot carry (as `rea demo` writes them).
    _rea._write_marker_weight_tasks(model, inputs["ik_tasks"])
    result = run(model, markers=inputs["markers"], grf=inputs["grf"], external_loads=inputs["external_loads"],
                 window="cycle", optimize=optimize)
    result.save(out)
    return Demo(out, inputs, model, trial, result)
