"""A user's script, checked by ``mypy --strict`` against rea's stubs and inline types
(tests/python/test_typing.py); it is type-checked, not run."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

import rea


def analyse(path: str) -> float:
    model: rea.Model = rea.Model.builtin(height=1.80, mass=75.0)
    names: list[str] = model.coordinate_names
    trial = rea.synthesize(model, duration=1.0)
    res: rea.ReaResult = rea.solve(
        model, trial["time"], trial["q"], trial["qd"], trial["qdd"],
        contacts=trial["contacts"], markers=trial["markers"], optimize="pelvis",
        on_progress=lambda stage, done, total: None,
    )
    s: rea.ReaSummary = res.summary()
    peak: float = s["residuals_after"]["FY"]["max"]
    tracked = s["marker_error_rea"]
    if tracked is not None and tracked["mean_rms_mm"] is not None:
        peak += tracked["mean_rms_mm"]
    q: npt.NDArray[np.float64] = res.q
    settings: rea.ReaSettings = {"max_evaluations": 200, "kp": 100.0}
    defaults = rea.default_settings("rea")
    run: rea.RunResult = rea.run(model, markers=path, grf=path, window="cycle", **settings)
    summary: rea.RunSummary = run.summary()
    verdict: str = summary["fidelity"]["verdict"]
    run.save("out")
    ik: rea.IkResult = rea.inverse_kinematics(model, trial["markers"])
    demo: rea.Demo = rea.demo()
    return peak + float(q[0, names.index("knee_angle_r")]) + len(verdict) + len(defaults) + float(ik.rms[0]) + len(demo.inputs)
