"""rea: the Residual Elimination Algorithm for gait biomechanics (Remy & Thelen 2009).

The articulated-body model and its algorithms (kinematics, Jacobians, inverse and forward
dynamics, the six whole-body equations of the paper) are implemented in Rust (``rea-core``)
and exposed here through :class:`Model`; REA itself through :func:`solve` (arrays) and
:func:`run` (lab files: TRC markers, GRF .mot, ExternalLoads XML), with :func:`inverse_kinematics`,
:func:`filter`, the lab-file readers/writers (TRC, storage, GRF + ExternalLoads, MarkerSet, IK
tasks, C3D; :mod:`rea._files`) and :func:`synthesize` (test support). Arrays are float64 numpy arrays in SI units and
radians; batched calls take the time axis first, ``q`` of shape ``(n_frames, nq)``.

Errors: every error rea raises is a :class:`ReaError`; the subclasses also derive from the
builtin a Python user would expect (:class:`ShapeError` is a ``ValueError``,
:class:`UnknownNameError` a ``KeyError``, ...). Missing or unreadable files raise the builtin
``FileNotFoundError`` / ``OSError``. A result that does not track the measurement (fidelity
verdict ``"fail"``) raises :class:`FidelityError` carrying the result (``strict=False`` returns
it); a warning verdict warns with :class:`ReaWarning`.
"""

from ._rea import (
    DuplicateNameError,
    InvalidValueError,
    Model,
    ModelError,
    NumericalError,
    ParseError,
    ReaError,
    SettingsError,
    ShapeError,
    UnknownNameError,
    UnsupportedError,
    XmlError,
    __version__,
)
from ._api import (
    FidelityError,
    IkResult,
    ReaResult,
    ReaWarning,
    RunResult,
    ScaleResult,
    filter,
    inverse_kinematics,
    run,
    scale,
    solve,
    synthesize,
)
from ._files import (
    C3dData,
    C3dEvent,
    ExternalForce,
    ExternalLoads,
    ForcePlate,
    IkCoordinateTask,
    IkMarkerTask,
    IkTaskSet,
    MarkerSpec,
    StorageTable,
    TrcData,
    read_c3d,
    read_external_loads,
    read_grf,
    read_ik_tasks,
    read_marker_set,
    read_storage,
    read_trc,
    write_c3d,
    write_external_loads,
    write_grf,
    write_marker_set,
    write_storage,
    write_trc,
)

__all__ = [
    "C3dData",
    "C3dEvent",
    "DuplicateNameError",
    "ExternalForce",
    "ExternalLoads",
    "FidelityError",
    "ForcePlate",
    "IkCoordinateTask",
    "IkMarkerTask",
    "IkResult",
    "IkTaskSet",
    "InvalidValueError",
    "MarkerSpec",
    "Model",
    "ModelError",
    "NumericalError",
    "ParseError",
    "ReaError",
    "ReaResult",
    "ReaWarning",
    "RunResult",
    "ScaleResult",
    "SettingsError",
    "ShapeError",
    "StorageTable",
    "TrcData",
    "UnknownNameError",
    "UnsupportedError",
    "XmlError",
    "__version__",
    "filter",
    "inverse_kinematics",
    "read_c3d",
    "read_external_loads",
    "read_grf",
    "read_ik_tasks",
    "read_marker_set",
    "read_storage",
    "read_trc",
    "run",
    "scale",
    "solve",
    "synthesize",
    "write_c3d",
    "write_external_loads",
    "write_grf",
    "write_marker_set",
    "write_storage",
    "write_trc",
]
