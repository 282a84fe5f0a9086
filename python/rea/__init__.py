"""rea: the Residual Elimination Algorithm for gait biomechanics (Remy & Thelen 2009).

The articulated-body model and its algorithms (kinematics, Jacobians, inverse and forward
dynamics, the six whole-body equations of the paper) are implemented in Rust (``rea-core``)
and exposed here through :class:`Model`; REA itself through :func:`solve` (arrays) and
:func:`run` (lab files: TRC markers, GRF .mot, ExternalLoads XML), with :func:`inverse_kinematics`,
:func:`filter`, the lab-file readers/writers and :func:`synthesize` (test support). Arrays are float64 numpy arrays in SI units and
radians; batched calls take the time axis first, ``q`` of shape ``(n_frames, nq)``.

Errors: every error rea raises is a :class:`ReaError`; the subclasses also derive from the
builtin a Python user would expect (:class:`ShapeError` is a ``ValueError``,
:class:`UnknownNameError` a ``KeyError``, ...). Missing or unreadable files raise the builtin
``FileNotFoundError`` / ``OSError``.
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
    IkResult,
    ReaResult,
    RunResult,
    StorageTable,
    TrcData,
    filter,
    inverse_kinematics,
    read_grf,
    read_storage,
    read_trc,
    run,
    solve,
    synthesize,
    write_storage,
    write_trc,
)

__all__ = [
    "DuplicateNameError",
    "IkResult",
    "InvalidValueError",
    "Model",
    "ModelError",
    "NumericalError",
    "ParseError",
    "ReaError",
    "ReaResult",
    "RunResult",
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
    "read_grf",
    "read_storage",
    "read_trc",
    "run",
    "solve",
    "synthesize",
    "write_storage",
    "write_trc",
]
