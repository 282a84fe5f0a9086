"""Lab files: the Python facade of rea's readers and writers (``rea-core``'s ``io``).

* Markers: TRC (:func:`read_trc` → :class:`TrcData`, :func:`write_trc`).
* Tables: OpenSim storage ``.mot``/``.sto`` (:func:`read_storage` → :class:`StorageTable`,
  :func:`write_storage`).
* Ground reactions: a GRF table with the ExternalLoads XML naming its columns
  (:func:`read_grf`, :func:`write_grf`); the XML alone (:func:`read_external_loads` →
  :class:`ExternalLoads`, :func:`write_external_loads`).
* Models' markers: OpenSim MarkerSet XML (:func:`read_marker_set` → list of
  :class:`MarkerSpec`, :func:`write_marker_set`); IK task sets (:func:`read_ik_tasks`).
* C3D (:func:`read_c3d` → :class:`C3dData`, :func:`write_c3d`), with the conversion to the
  OpenSim files :func:`rea.run` reads (:meth:`C3dData.to_markers`, :meth:`C3dData.to_grf`).

Everything is SI inside (m, N, N m, s); files keep OpenSim's conventions (TRC in its own
units, ``inDegrees`` headers). Parsing errors are :class:`rea.ParseError` (path, line,
column) or :class:`rea.XmlError` (path, element path); missing files ``FileNotFoundError``.
Writers write atomically (a temporary file renamed over the target).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import _rea

PathLike = Union[str, "os.PathLike[str]"]


def _points_frame(time: Any, positions: Any, names: Sequence[str]) -> Any:
    import pandas as pd

    cols = pd.MultiIndex.from_product([list(names), ["x", "y", "z"]], names=["marker", "axis"])
    p = np.asarray(positions, dtype=float)
    return pd.DataFrame(p.reshape(p.shape[0], -1), columns=cols, index=pd.Index(np.asarray(time), name="time"))


class TrcData:
    """Markers read from a TRC file: ``positions`` (n_frames, n_markers, 3) in metres (NaN
    missing), ``names``, ``rate`` Hz, ``camera_rate``, ``time`` (n,) s, ``frame_numbers``,
    ``units`` (the file's original units, converted from)."""

    def __init__(self, d: Dict[str, Any]):
        self.positions: np.ndarray = d["positions"]
        self.names: List[str] = list(d["names"])
        self.rate: float = d["rate"]
        self.camera_rate: float = d["camera_rate"]
        self.time: np.ndarray = d["time"]
        self.frame_numbers: List[int] = list(d["frame_numbers"])
        self.units: str = d["units"]
        self.file_name: str = d["file_name"]

    def to_dataframe(self) -> Any:
        """The markers as a pandas DataFrame indexed by ``time``.

        Returns
        -------
        pandas.DataFrame
            (marker, axis) MultiIndex columns, axis ``x``, ``y``, ``z``, metres (NaN
            missing): the layout :func:`rea.solve` and :func:`rea.inverse_kinematics`
            match to the model's markers by name.
        """
        return _points_frame(self.time, self.positions, self.names)

    def write(self, path: PathLike, units: Optional[str] = None) -> None:
        """Writes the markers as TRC in ``units`` (default the original ``units``)."""
        write_trc(path, self.positions, self.names, self.rate, units or self.units, self.time)

    def __repr__(self) -> str:
        return f"<rea.TrcData {self.positions.shape[0]} frames x {len(self.names)} markers at {self.rate:g} Hz>"


class StorageTable:
    """An OpenSim storage table (.mot/.sto): ``time`` (n,), ``labels`` (m, without time),
    ``data`` (n, m) as in the file (degrees if ``in_degrees``), ``name``, ``metadata``."""

    def __init__(self, d: Dict[str, Any]):
        self.name: str = d["name"]
        self.labels: List[str] = list(d["labels"])
        self.time: np.ndarray = d["time"]
        self.data: np.ndarray = d["data"]
        self.in_degrees: bool = d["in_degrees"]
        self.metadata: List[Tuple[str, str]] = list(d["metadata"])

    def column(self, label: str) -> np.ndarray:
        """One column by label (:class:`UnknownNameError` if absent)."""
        try:
            return self.data[:, self.labels.index(label)]
        except ValueError:
            raise _rea.UnknownNameError(f"unknown column '{label}'") from None

    def to_dataframe(self):
        """A pandas DataFrame indexed by time with the labels as columns."""
        import pandas as pd

        return pd.DataFrame(self.data, columns=self.labels, index=pd.Index(self.time, name="time"))

    def write(self, path: PathLike) -> None:
        """Writes the table as an OpenSim storage file (the header keeps ``name`` and
        ``in_degrees``; values as they are)."""
        write_storage(path, self.time, self.data, self.labels, self.in_degrees, self.name)

    def __repr__(self) -> str:
        return f"<rea.StorageTable '{self.name}' {self.data.shape[0]} rows x {len(self.labels)} columns>"


def read_trc(path: PathLike) -> TrcData:
    """Reads a TRC marker file (positions converted to metres).

    Parameters
    ----------
    path : str or os.PathLike
        The TRC file.

    Returns
    -------
    TrcData
    """
    return TrcData(_rea._read_trc(os.fspath(path)))


def read_storage(path: PathLike) -> StorageTable:
    """Reads an OpenSim storage file (.mot/.sto, versions 1 and 2).

    Parameters
    ----------
    path : str or os.PathLike
        The ``.mot``/``.sto`` file.

    Returns
    -------
    StorageTable
    """
    return StorageTable(_rea._read_storage(os.fspath(path)))


def read_grf(mot: PathLike, external_loads: PathLike) -> List[Dict[str, Any]]:
    """The reactions of a GRF file as its ExternalLoads XML names them: one dict per enabled
    ExternalForce ``{name, body, time (n,), force (n, 3) N, point (n, 3) m, torque (n, 3)
    Nm}`` (world/ground axes, as in the file).

    Parameters
    ----------
    mot : str or os.PathLike
        The GRF table.
    external_loads : str or os.PathLike
        The ExternalLoads XML naming its columns.

    Returns
    -------
    list of dict
    """
    return list(_rea._read_grf(os.fspath(mot), os.fspath(external_loads)))


def write_trc(path: PathLike, positions, names: Sequence[str], rate: float, units: str = "mm", time=None) -> None:
    """Writes markers ``positions`` (n_frames, n_markers, 3) in metres (NaN = missing) as a
    TRC file in ``units`` (``"mm"``, ``"cm"``, ``"m"``); ``time`` defaults to ``k / rate``.

    Parameters
    ----------
    path : str or os.PathLike
        The file to write.
    positions : array_like, shape (n_frames, n_markers, 3)
        Metres, NaN missing.
    names : sequence of str
        Marker names.
    rate : float
        Frame rate, Hz.
    units : {"mm", "cm", "m"}
        Units in the file.
    time : array_like, shape (n_frames,), optional
        Default ``k / rate``.

    Returns
    -------
    None
    """
    _rea._write_trc(os.fspath(path), positions, list(names), float(rate), units, time)


def write_storage(path: PathLike, time, data, labels: Sequence[str], in_degrees: bool = False, name: str = "") -> None:
    """Writes an OpenSim storage file: ``data`` (n, len(labels)) with ``time`` (n,) as the
    first column; ``in_degrees`` is the header flag (values are written as given); ``name``
    defaults to the file stem.

    Parameters
    ----------
    path : str or os.PathLike
        The file to write.
    time : array_like, shape (n,)
        s.
    data : array_like, shape (n, len(labels))
        Values as they are to be written.
    labels : sequence of str
        Column labels (without time).
    in_degrees : bool
        The header's ``inDegrees`` flag.
    name : str
        Table name (default the file stem).

    Returns
    -------
    None
    """
    _rea._write_storage(os.fspath(path), time, data, list(labels), bool(in_degrees), name)


# ----------------------------------------------------------------------------- ExternalLoads


@dataclass
class ExternalForce:
    """One ``<ExternalForce>`` of an ExternalLoads file (OpenSim's property names). The
    identifiers are column-name prefixes of the GRF table (``x``, ``y``, ``z`` appended)."""

    name: str
    applied_to_body: str
    force_identifier: Optional[str] = None
    point_identifier: Optional[str] = None
    torque_identifier: Optional[str] = None
    applies_force: bool = True
    force_expressed_in_body: str = "ground"
    point_expressed_in_body: str = "ground"
    data_source_name: Optional[str] = None


@dataclass
class ExternalLoads:
    """An OpenSim ExternalLoads file: ``forces`` (list of :class:`ExternalForce`, file
    order), ``datafile`` (the GRF file as written, relative to the XML's folder),
    ``external_loads_model_kinematics_file``, ``lowpass_cutoff_frequency_for_load_kinematics``
    (Hz; None when absent or negative, OpenSim's "no filtering")."""

    forces: List[ExternalForce] = field(default_factory=list)
    name: str = "externalloads"
    datafile: Optional[str] = None
    external_loads_model_kinematics_file: Optional[str] = None
    lowpass_cutoff_frequency_for_load_kinematics: Optional[float] = None

    @classmethod
    def _from_native(cls, d: Dict[str, Any]) -> "ExternalLoads":
        forces = [ExternalForce(**f) for f in d.pop("forces")]
        return cls(forces=forces, **d)

    def write(self, path: PathLike) -> None:
        """Writes the loads as OpenSim 4 ExternalLoads XML (atomically)."""
        write_external_loads(path, self)

    def __len__(self) -> int:
        return len(self.forces)

    def __getitem__(self, key: Union[int, str]) -> ExternalForce:
        """A force by index or by name (:class:`UnknownNameError` if absent)."""
        if isinstance(key, str):
            for f in self.forces:
                if f.name == key:
                    return f
            raise _rea.UnknownNameError(
                f"unknown ExternalForce '{key}' (known: {', '.join(f.name for f in self.forces)})")
        return self.forces[key]


def read_external_loads(path: PathLike) -> ExternalLoads:
    """Reads an OpenSim ExternalLoads XML file (OpenSim 3 and 4 layouts).

    Parameters
    ----------
    path : str or os.PathLike
        The ExternalLoads XML.

    Returns
    -------
    ExternalLoads
    """
    return ExternalLoads._from_native(_rea._read_external_loads(os.fspath(path)))


def write_external_loads(path: PathLike, loads: ExternalLoads) -> None:
    """Writes :class:`ExternalLoads` as OpenSim 4 XML (atomically).

    Parameters
    ----------
    path : str or os.PathLike
        The file to write.
    loads : ExternalLoads
        The loads.

    Returns
    -------
    None
    """
    _rea._write_external_loads(os.fspath(path), loads)


def write_grf(
    mot: PathLike,
    external_loads: PathLike,
    contacts: Sequence[Mapping[str, Any]],
    name: str = "GRF",
) -> None:
    """Writes reactions as OpenSim reads them: a GRF table ``mot`` and the ExternalLoads
    XML naming its columns (the inverse of :func:`read_grf`, which reads them back).

    ``contacts``: one dict per reaction ``{name, body, time (n,), force (n, 3) N, point
    (n, 3) m[, torque (n, 3) N m]}`` in ground axes, all on the same time. Columns are
    ``{name}_force_vx/vy/vz``, ``{name}_force_px/py/pz`` for every contact, then
    ``{name}_torque_x/y/z`` (the layout of OpenSim's example GRF files); the XML's
    ``datafile`` is ``mot`` relative to the XML's folder.

    Parameters
    ----------
    mot : str or os.PathLike
        The GRF table to write.
    external_loads : str or os.PathLike
        The ExternalLoads XML to write.
    contacts : sequence of dict
        One per reaction (see above).
    name : str
        Table name.

    Returns
    -------
    None
    """
    contacts = list(contacts)
    if not contacts:
        raise _rea.InvalidValueError("write_grf: no contacts to write")
    time = np.asarray(contacts[0]["time"], dtype=float)
    n = time.shape[0]
    cols: List[np.ndarray] = []
    labels: List[str] = []
    torques: List[np.ndarray] = []
    torque_labels: List[str] = []
    forces = []
    for i, c in enumerate(contacts):
        cname = str(c["name"])
        t = np.asarray(c["time"], dtype=float)
        if t.shape != time.shape or not np.array_equal(t, time):
            raise _rea.ShapeError(f"contacts[{i}] ('{cname}'): time differs from contacts[0]'s")
        arrays = {}
        for key in ("force", "point", "torque"):
            v = c.get(key)
            v = np.zeros((n, 3)) if v is None and key == "torque" else np.asarray(v, dtype=float)
            if v.shape != (n, 3):
                raise _rea.ShapeError(
                    f"contacts[{i}] ('{cname}') {key}: expected shape ({n}, 3), got {v.shape}")
            arrays[key] = v
        cols += [arrays["force"], arrays["point"]]
        labels += [f"{cname}_force_v{a}" for a in "xyz"] + [f"{cname}_force_p{a}" for a in "xyz"]
        torques.append(arrays["torque"])
        torque_labels += [f"{cname}_torque_{a}" for a in "xyz"]
        forces.append(ExternalForce(
            name=cname, applied_to_body=str(c["body"]), force_identifier=f"{cname}_force_v",
            point_identifier=f"{cname}_force_p", torque_identifier=f"{cname}_torque_"))
    data = np.hstack(cols + torques)
    xml_dir = os.path.dirname(os.path.abspath(os.fspath(external_loads)))
    datafile = os.path.relpath(os.path.abspath(os.fspath(mot)), xml_dir)
    # Both are checked before either is written: the table by its own constructor (through
    # write_storage), the loads here (the native writer validates names and frames).
    write_storage(mot, time, data, labels + torque_labels, False, name)
    write_external_loads(external_loads, ExternalLoads(forces=forces, datafile=datafile))


# ----------------------------------------------------------------------------- MarkerSet


@dataclass
class MarkerSpec:
    """A marker of an OpenSim MarkerSet: ``parent`` is the body name (``/bodyset/``
    stripped; ``ground`` for the ground), ``location`` (3,) m in the body frame, ``fixed``
    (OpenSim's marker-placement flag)."""

    name: str
    parent: str
    location: np.ndarray
    fixed: bool = False

    def __post_init__(self):
        self.location = np.asarray(self.location, dtype=float)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, MarkerSpec):
            return NotImplemented
        return (self.name, self.parent, self.fixed) == (other.name, other.parent, other.fixed) and bool(
            np.array_equal(self.location, other.location))


def read_marker_set(path: PathLike) -> List[MarkerSpec]:
    """Reads the first ``<MarkerSet>`` of a file: a marker set file or an ``.osim`` model
    (OpenSim 3 ``<body>`` and 4 ``<socket_parent_frame>`` forms).

    Parameters
    ----------
    path : str or os.PathLike
        A MarkerSet file or an ``.osim`` model.

    Returns
    -------
    list of MarkerSpec
    """
    return [MarkerSpec(n, p, np.array(loc), fixed) for n, p, loc, fixed in _rea._read_marker_set(os.fspath(path))]


def write_marker_set(path: PathLike, markers: Sequence[Union[MarkerSpec, Tuple[Any, ...]]]) -> None:
    """Writes an OpenSim 4 MarkerSet XML file (atomically) from :class:`MarkerSpec` or
    ``(name, parent, (x, y, z)[, fixed])`` tuples (``Model.markers`` tuples work too: their
    fourth item, the weight, has no place in a MarkerSet and is ignored).

    Parameters
    ----------
    path : str or os.PathLike
        The file to write.
    markers : sequence of MarkerSpec or tuple
        The markers.

    Returns
    -------
    None
    """
    entries = []
    for i, m in enumerate(markers):
        if isinstance(m, MarkerSpec):
            entries.append((m.name, m.parent, m.location, bool(m.fixed)))
        elif isinstance(m, (tuple, list)) and len(m) in (3, 4):
            fixed = bool(m[3]) if len(m) == 4 and isinstance(m[3], (bool, np.bool_)) else False
            entries.append((str(m[0]), str(m[1]), m[2], fixed))
        else:
            raise TypeError(f"markers[{i}]: expected a MarkerSpec or (name, parent, (x, y, z)[, fixed]), got {m!r}")
    _rea._write_marker_set(os.fspath(path), entries)


# ----------------------------------------------------------------------------- IK tasks


@dataclass
class IkMarkerTask:
    """An ``<IKMarkerTask>``: marker ``name``, ``apply``, ``weight``."""

    name: str
    apply: bool = True
    weight: float = 1.0


@dataclass
class IkCoordinateTask:
    """An ``<IKCoordinateTask>``: ``value_type`` is ``default_value``, ``manual_value`` or
    ``from_file``; ``value`` (rad or m) is used with ``manual_value``."""

    name: str
    apply: bool = True
    weight: float = 1.0
    value_type: str = "default_value"
    value: float = 0.0


@dataclass
class IkTaskSet:
    """An OpenSim IKTaskSet: ``marker_tasks`` and ``coordinate_tasks`` in file order."""

    name: str = ""
    marker_tasks: List[IkMarkerTask] = field(default_factory=list)
    coordinate_tasks: List[IkCoordinateTask] = field(default_factory=list)

    def marker_weights(self, names: Sequence[str]) -> np.ndarray:
        """IK weight per marker of ``names`` (e.g. ``model.marker_names``): the task's weight,
        0 without a task or with ``apply`` false (what ``rea run --ik-tasks`` uses)."""
        tasks = {t.name: t for t in self.marker_tasks}
        return np.array([tasks[n].weight if n in tasks and tasks[n].apply else 0.0 for n in names])


def read_ik_tasks(path: PathLike) -> IkTaskSet:
    """Reads an IKTaskSet: a task set file, or the tasks of an InverseKinematicsTool set-up.

    Parameters
    ----------
    path : str or os.PathLike
        A task set file or an InverseKinematicsTool set-up.

    Returns
    -------
    IkTaskSet
    """
    d = _rea._read_ik_tasks(os.fspath(path))
    return IkTaskSet(
        name=d["name"],
        marker_tasks=[IkMarkerTask(*t) for t in d["marker_tasks"]],
        coordinate_tasks=[IkCoordinateTask(*t) for t in d["coordinate_tasks"]],
    )


# ----------------------------------------------------------------------------- C3D


@dataclass(eq=False)
class ForcePlate:
    """A force platform of a C3D file: the ``FORCE_PLATFORM`` parameters as stored (lengths
    in m) and, when computed, its lab-frame outputs at the analog rate.

    Parameters: ``plate_type`` (2, 3, 4 are turned into forces), ``corners`` (4, 3) m lab
    frame, ``origin`` (3,) as written (plate frame), ``channels`` 0-based analog channel
    indices, ``cal_matrix`` (6, 6) or None, ``cop_poly`` (12,) or None: type 3's Kistler
    centre-of-pressure correction (``FORCE_PLATFORM:FPCOPPOLY``), coefficients for lengths
    in m.

    Outputs (None unless read with ``force_plates=True``): ``time`` (n,), ``force``,
    ``moment_at_centre``, ``moment_at_lab_origin`` (n, 3) N and N m, ``cop`` (n, 3) m (NaN
    where |Fz| is below ``cop_min_force``), ``free_moment`` (n, 3) N m (along the plate
    normal; NaN with the COP), ``centre`` (3,) m, ``lab_from_plate`` (3, 3)."""

    plate_type: int
    corners: np.ndarray
    origin: np.ndarray
    channels: List[int]
    cal_matrix: Optional[np.ndarray] = None
    cop_poly: Optional[np.ndarray] = None
    time: Optional[np.ndarray] = None
    force: Optional[np.ndarray] = None
    moment_at_centre: Optional[np.ndarray] = None
    moment_at_lab_origin: Optional[np.ndarray] = None
    cop: Optional[np.ndarray] = None
    free_moment: Optional[np.ndarray] = None
    centre: Optional[np.ndarray] = None
    lab_from_plate: Optional[np.ndarray] = None


@dataclass
class C3dEvent:
    """A C3D event: ``context`` (``Left``, ``Right``, ``General``...), ``label`` (``Foot
    Strike``...), ``time`` s on the time base of the points."""

    context: str
    label: str
    time: float


class C3dData:
    """A C3D trial in SI units (what :func:`read_c3d` returns, and what :func:`write_c3d`
    writes).

    * ``points`` (n_frames, n_points, 3) m, NaN where missing; ``residuals`` (n_frames,
      n_points) as the file stores them, in ``point_units`` (−1 where missing); ``missing``
      (n_frames, n_points) bool;
      ``point_labels``, ``point_rate`` Hz, ``point_time`` (n_frames,) s, ``first_frame``,
      ``point_units`` (the file's ``POINT:UNITS``, converted from).
    * ``analogs`` (n_samples, n_channels) in physical units (scale, offset and gen_scale
      applied); ``analog_labels``, ``analog_units``, ``analog_descriptions``, ``analog_rate``
      Hz (a whole multiple of ``point_rate``), ``analog_time`` (n_samples,) s.
    * ``force_plates`` (list of :class:`ForcePlate`), ``events`` (list of :class:`C3dEvent`).

    Built from arrays, it can be written: ``C3dData(points, labels, rate, analogs=...,
    analog_labels=..., analog_rate=...)``.
    """

    def __init__(
        self,
        points,
        point_labels: Sequence[str],
        point_rate: float,
        *,
        residuals=None,
        first_frame: int = 1,
        point_units: str = "mm",
        analogs=None,
        analog_labels: Sequence[str] = (),
        analog_units: Sequence[str] = (),
        analog_descriptions: Sequence[str] = (),
        analog_rate: Optional[float] = None,
        force_plates: Sequence[ForcePlate] = (),
        events: Sequence[C3dEvent] = (),
    ):
        self.points: np.ndarray = np.asarray(points, dtype=float)
        self.point_labels: List[str] = list(point_labels)
        self.point_rate: float = float(point_rate)
        n = self.points.shape[0] if self.points.ndim == 3 else 0
        self.residuals: Optional[np.ndarray] = (
            None if residuals is None else np.asarray(residuals, dtype=float))
        self.first_frame: int = int(first_frame)
        self.point_units: str = point_units
        self.point_time: np.ndarray = (self.first_frame - 1 + np.arange(n)) / self.point_rate
        self.analog_labels: List[str] = list(analog_labels)
        self.analogs: np.ndarray = (
            np.zeros((0, len(self.analog_labels))) if analogs is None else np.asarray(analogs, dtype=float))
        self.analog_units: List[str] = list(analog_units)
        self.analog_descriptions: List[str] = list(analog_descriptions)
        self.analog_rate: float = float(point_rate if analog_rate is None else analog_rate)
        self.analog_time: np.ndarray = (
            (self.first_frame - 1) / self.point_rate + np.arange(self.analogs.shape[0]) / self.analog_rate)
        self.force_plates: List[ForcePlate] = list(force_plates)
        self.events: List[C3dEvent] = list(events)
        self.file_name: str = ""

    @classmethod
    def _from_native(cls, d: Dict[str, Any], file_name: str) -> "C3dData":
        self = cls.__new__(cls)
        for key in ("points", "residuals", "point_labels", "point_rate", "point_time", "first_frame",
                    "point_units", "analogs", "analog_labels", "analog_units", "analog_descriptions",
                    "analog_rate", "analog_time"):
            setattr(self, key, d[key])
        self.force_plates = [ForcePlate(**p) for p in d["force_plates"]]
        self.events = [C3dEvent(**e) for e in d["events"]]
        self.file_name = file_name
        return self

    @property
    def missing(self) -> np.ndarray:
        """(n_frames, n_points) bool: the point is missing in that frame."""
        return np.isnan(self.points[..., 0])

    def to_dataframe(self, kind: str = "points") -> Any:
        """The points or the analog channels as a pandas DataFrame indexed by ``time``.

        Parameters
        ----------
        kind : {"points", "analogs"}
            ``"points"``: (point, axis) MultiIndex columns, metres (as
            :meth:`TrcData.to_dataframe`); ``"analogs"``: one column per analog label, in
            physical units, on ``analog_time``.

        Returns
        -------
        pandas.DataFrame
        """
        if kind == "points":
            return _points_frame(self.point_time, self.points, self.point_labels)
        if kind == "analogs":
            import pandas as pd

            return pd.DataFrame(np.asarray(self.analogs), columns=list(self.analog_labels),
                                index=pd.Index(np.asarray(self.analog_time), name="time"))
        raise _rea.UnknownNameError(f"unknown kind '{kind}' (valid: points, analogs)")

    def to_markers(self) -> TrcData:
        """The points as :class:`TrcData` (what :func:`read_trc` returns for the same
        markers), e.g. ``c3d.to_markers().write("trial.trc")`` for :func:`rea.run`."""
        n = self.points.shape[0]
        return TrcData({
            "positions": self.points, "names": self.point_labels, "rate": self.point_rate,
            "camera_rate": self.point_rate, "time": self.point_time,
            "frame_numbers": list(range(self.first_frame, self.first_frame + n)),
            "units": self.point_units if self.point_units in ("mm", "cm", "m") else "mm",
            "file_name": self.file_name,
        })

    def to_grf(
        self,
        bodies: Union[None, Mapping[int, str], Sequence[Optional[str]]] = None,
        cop_min_force: float = 10.0,
        datafile: Optional[str] = None,
    ) -> Tuple[StorageTable, ExternalLoads]:
        """The force plates as OpenSim ground reactions, as ``rea convert`` writes them: a
        GRF table (columns ``{k}_ground_force_v*``, ``{k}_ground_force_p*``,
        ``{k}_ground_torque_*`` for plate k = 1, 2, ...; lab axes; zeros where |Fz| <
        ``cop_min_force``) and the ExternalLoads naming its columns, plate k applied to
        ``bodies[k]`` (a mapping from the 1-based plate number, or a list in plate order;
        unassigned plates get the placeholder body ``plate{k}``, which OpenSim and
        :func:`rea.run` reject until it is named). ``datafile`` is written into the XML
        (the GRF file name as seen from the XML's folder)."""
        n_plates = len(self.force_plates)
        if bodies is None:
            listed: List[Optional[str]] = [None] * n_plates
        elif isinstance(bodies, Mapping):
            listed = [None] * n_plates
            for k, b in bodies.items():
                if not (isinstance(k, int) and 1 <= k <= n_plates):
                    raise _rea.InvalidValueError(
                        f"bodies: plate {k!r} is not a plate number 1..{n_plates}")
                listed[k - 1] = b
        else:
            listed = list(bodies)
        table, loads = _rea._c3d_grf(self, listed, float(cop_min_force), datafile)
        return StorageTable(table), ExternalLoads._from_native(loads)

    def __repr__(self) -> str:
        return (f"<rea.C3dData {self.points.shape[0]} frames x {len(self.point_labels)} points at "
                f"{self.point_rate:g} Hz, {len(self.analog_labels)} analog channels at {self.analog_rate:g} Hz, "
                f"{len(self.force_plates)} force plates, {len(self.events)} events>")


def read_c3d(path: PathLike, force_plates: bool = True, cop_min_force: float = 10.0) -> C3dData:
    """Reads a C3D file (Intel, DEC or MIPS; integer or float storage) into SI units.

    With ``force_plates`` each plate of type 2, 3 or 4 also gets its lab-frame force, COP
    and free moment (``cop_min_force`` N: the smallest |Fz| with a COP); a file with a plate
    of another type then raises :class:`UnsupportedError` naming it: read it with
    ``force_plates=False`` to get the points and analogs alone.

    Parameters
    ----------
    path : str or os.PathLike
        The C3D file.
    force_plates : bool
        Compute the plates' lab-frame outputs.
    cop_min_force : float
        Smallest |Fz| with a centre of pressure, N.

    Returns
    -------
    C3dData
    """
    p = os.fspath(path)
    d = _rea._read_c3d(p, bool(force_plates), float(cop_min_force))
    return C3dData._from_native(d, os.path.basename(p))


def write_c3d(path: PathLike, data: C3dData, processor: str = "intel", integer: bool = False) -> None:
    """Writes a :class:`C3dData` as C3D (atomically): points in ``data.point_units``,
    analogs as physical values (scale 1), the ``FORCE_PLATFORM`` parameters and the events.
    ``processor``: ``"intel"``, ``"dec"`` or ``"mips"``; ``integer`` stores 16-bit integers
    on a power-of-two grid instead of 4-byte floats. Force-plate outputs are not stored
    (C3D keeps the analog signals; a reader recomputes them).

    Parameters
    ----------
    path : str or os.PathLike
        The file to write.
    data : C3dData
        The trial.
    processor : {"intel", "dec", "mips"}
        Number format.
    integer : bool
        16-bit integers instead of floats.

    Returns
    -------
    None
    """
    _rea._write_c3d(os.fspath(path), data, processor, bool(integer))
