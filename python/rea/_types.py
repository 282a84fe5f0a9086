"""Typed views of the dicts rea returns and takes (``TypedDict``s for type checkers).

The dicts themselves are made in Rust: the summaries by ``rea_core::pipeline::results``
(``rea_summary``, ``summary``: exactly what ``summary.json`` holds), the settings by serde
from the settings structs (``ReaSettings``, ``IkSettings``, ``PipelineSettings``;
:func:`rea.default_settings` returns their defaults). These classes only name the keys;
``tests/python/test_schemas.py`` checks them against the dicts Rust makes, so they cannot
drift from the files the CLI writes.
"""

from __future__ import annotations

from typing import Any, Dict, List, Optional, Tuple, TypedDict, Union

__all__ = [
    "ConstraintStat",
    "ContactReactionStats",
    "CoordinateCutoff",
    "FidelityChange",
    "FidelityCheck",
    "FidelityVerdict",
    "GroundReaction",
    "IkSettings",
    "InputFile",
    "MarkerErrorStats",
    "OptimizerReport",
    "PipelineSettings",
    "ReaSettings",
    "ReaSummary",
    "ReactionConsistency",
    "ReactionSummary",
    "ResidualComponent",
    "ResidualStats",
    "RunSummary",
    "UntrackedMarkerErrorStats",
    "WindowSummary",
]


class GroundReaction(TypedDict):
    """One ground reaction as a time series (Rust's ``rea_core::contact::GroundReaction``):
    ``name``, the ``segment`` it acts on (name), ``time`` (n,) s, ``on`` (n,) bool (acts at
    the sample; forces off it are ignored), ``force`` (n, 3) N at ``point`` (n, 3) m plus the
    free ``moment`` (n, 3) Nm, world axes. ``ReaResult.contacts`` (the adjusted reactions)
    and the synthetic trial's ``contacts`` are lists of them; :func:`rea.solve` takes them
    back (``time`` is then the frames' own)."""

    name: str
    segment: str
    time: Any
    on: Any
    force: Any
    point: Any
    moment: Any


class ResidualComponent(TypedDict):
    """One residual component over the window: ``rms`` and ``max`` of ``|.|`` (N or Nm)."""

    rms: float
    max: float


class ResidualStats(TypedDict):
    """The six pelvis residual components and the Hicks et al. (2015) pass mark."""

    FX: ResidualComponent
    FY: ResidualComponent
    FZ: ResidualComponent
    MX: ResidualComponent
    MY: ResidualComponent
    MZ: ResidualComponent
    hicks_2015_pass: bool


class UntrackedMarkerErrorStats(TypedDict):
    """Marker errors of the untracked markers (IK weight 0), mm; None without any."""

    mean_rms_mm: Optional[float]
    max_mm: Optional[float]
    n_markers: int


class MarkerErrorStats(TypedDict):
    """Marker errors of the tracked markers (IK weight > 0): mean over frames of the
    per-frame RMS and the maximum, mm; ``untracked`` the same for the others."""

    mean_rms_mm: Optional[float]
    max_mm: Optional[float]
    n_markers: int
    untracked: Optional[UntrackedMarkerErrorStats]


class FidelityCheck(TypedDict):
    """One fidelity check (rotations in deg, lengths in mm)."""

    name: str
    value: Optional[float]
    threshold: Optional[float]
    unit: str
    status: str
    coordinate: Optional[str]
    coordinates: List[str]
    warn_threshold: Optional[float]
    fail_threshold: Optional[float]
    detail: Optional[str]


class FidelityChange(TypedDict):
    """A coordinate's (or root origin axis') change from the measured motion."""

    name: str
    unit: str
    rms: Optional[float]
    max: Optional[float]
    max_frame: int
    first: Optional[float]
    last: Optional[float]


class ReactionConsistency(TypedDict):
    """Do the reactions and the markers agree? Per world axis (x, y, z), the RMS distance
    (mm) between the measured motion's whole-body centre of mass and the path the
    measured reactions (``com_misfit_measured_mm``) or REA's reactions
    (``com_misfit_rea_mm``) allow, initial position and velocity fitted; and how far REA's
    total reaction force is from the measured one (N, RMS and largest, plate calibration
    included). A misfit is None along a world axis the model's root cannot translate
    (a planar pelvis's z): the root joint carries that force."""

    com_misfit_measured_mm: List[Optional[float]]
    com_misfit_rea_mm: List[Optional[float]]
    force_change_rms_n: List[float]
    force_change_max_n: List[float]
    frames: int


class FidelityVerdict(TypedDict):
    """Does the result track the measurement? ``verdict`` is ``"pass"``, ``"warn"`` or
    ``"fail"``; ``consistency`` is None without measured reactions (``rea.solve``)."""

    verdict: str
    checks: List[FidelityCheck]
    changes: List[FidelityChange]
    consistency: Optional[ReactionConsistency]


class OptimizerReport(TypedDict):
    """How the optimiser ended (``status``: ``"Converged"``, ``"MaxEvaluations"``, ...)."""

    mode: str
    status: str
    n_variables: int
    evaluations: int
    iterations: int
    initial_cost: float
    final_cost: float
    history: List[Any]


class ConstraintStat(TypedDict):
    """How often a constraint of the feasible step was active and how far the free step
    would have violated it."""

    active_fraction: float
    max_free_violation: float
    unit: str


class ContactReactionStats(TypedDict):
    """Per contact: the frames in contact and each constraint's statistics."""

    name: str
    frames_in_contact: int
    unilateral: ConstraintStat
    friction: ConstraintStat
    center_of_pressure: ConstraintStat
    free_moment: ConstraintStat


class ReactionSummary(TypedDict):
    """The reaction step: mode and the conic solver's counts."""

    mode: str
    conic_frames: int
    conic_fallbacks: int
    conic_failures: int
    max_prescribed_violation: float
    contacts: List[ContactReactionStats]


class WindowSummary(TypedDict):
    """The analysed frames (first, last: indices into the input frames) and times, s."""

    frames: Tuple[int, int]
    start_s: Optional[float]
    end_s: Optional[float]


class ReaSummary(TypedDict):
    """``ReaResult.summary()``: the keys of ``summary.json`` that depend on the REA result
    alone (``rea_core::pipeline::results::rea_summary``) and the ``window``."""

    window: WindowSummary
    residuals_before: ResidualStats
    residuals_after: ResidualStats
    residual_frame: str
    rms_kinematic_change: Dict[str, Dict[str, float]]
    root_origin_change_net_of_offset_mm: Optional[List[float]]
    fidelity: FidelityVerdict
    marker_error_ik: Optional[MarkerErrorStats]
    marker_error_rea: Optional[MarkerErrorStats]
    offset_m: List[float]
    plate_calibration: Dict[str, float]
    optimizer: OptimizerReport
    max_equation_violation: float
    rank_revealing_frames: int
    reactions: ReactionSummary
    diverged_at_frame: Optional[int]


class InputFile(TypedDict):
    """An input file of a run with its SHA-256."""

    role: str
    path: str
    sha256: str


class CoordinateCutoff(TypedDict):
    """The low-pass cutoff the coordinates were filtered with (``[filter]
    coordinate_cutoff``): Hz, why, and the residual-analysis cutoff of every channel analysed
    (empty unless residual analysis was made)."""

    hz: float
    source: str
    residual_analysis_hz: List[Dict[str, Any]]


class RunSummary(ReaSummary):
    """``RunResult.summary()``: ``summary.json`` as ``rea run`` writes it."""

    rea_version: str
    model: Dict[str, Any]
    inputs: List[InputFile]
    settings: PipelineSettings
    plate_assignments: List[Dict[str, Any]]
    flight: Dict[str, Any]
    coordinate_cutoff: CoordinateCutoff
    model_adjustment: Optional[Dict[str, Any]]
    warnings: List[str]
    timings_s: Dict[str, Any]


class IkSettings(TypedDict, total=False):
    """The fields of ``rea_core::ik::IkSettings`` (keyword arguments of
    :func:`rea.inverse_kinematics`; ``ik={...}`` of :func:`rea.run`)."""

    coordinate_tasks: List[Any]
    cost_tolerance: float
    global_starts: List[float]
    initial_damping: float
    max_iterations: int
    root_rigid_fit: bool
    step_tolerance: float


class ReaSettings(TypedDict, total=False):
    """The fields of ``rea_core::rea::ReaSettings`` (keyword arguments of
    :func:`rea.solve` and :func:`rea.run`); units, defaults and sources in its Rust docs."""

    acceleration_covariance: List[Any]
    acceleration_sd: Dict[str, float]
    calibration_bound: List[float]
    calibration_scale: List[float]
    calibration_sd: List[float]
    continuation_seconds: float
    coordinate_tasks: List[Any]
    coordinate_weights: Dict[str, float]
    cost: str
    divergence_bound: float
    estimate_offset: bool
    f_tol: float
    feasible: Dict[str, Any]
    fidelity: Dict[str, Any]
    adjust_model: Dict[str, Any]
    force_sd: float
    initial_state_sd: List[float]
    jacobian: str
    joint_acceleration_sd: float
    joint_translation_acceleration_sd: float
    kp: float
    kv: float
    marker_weights: Dict[str, float]
    max_evaluations: int
    method: str
    moment_sd: float
    offset: List[float]
    offset_bound: List[float]
    offset_scale: float
    optimize: str
    prescribed_accelerations: List[Any]
    prior_weight: float
    q_scale: List[float]
    qd_scale: List[float]
    reactions: str
    root_rotation_acceleration_sd: float
    root_translation_acceleration_sd: float
    rotation_weight: float
    substeps: int
    translation_weight: float
    vertical_moment_sd: float
    x_tol: float


class PipelineSettings(TypedDict, total=False):
    """The fields of ``rea_core::pipeline::PipelineSettings`` (keyword arguments of
    :func:`rea.run` besides the ``ReaSettings`` ones; ``window`` is its own argument)."""

    contact_threshold: float
    feet: List[str]
    filter: Dict[str, Any]
    ik: IkSettings
    lead_seconds: float
    pad_seconds: float
    plate_foot_distance: float
    rea: ReaSettings
    segment_seconds: float
    window: Union[str, Dict[str, Any]]
