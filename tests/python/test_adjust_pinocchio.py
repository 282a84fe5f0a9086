"""The inertial-parameter regressor of the model adjustment (issue 16, rea_core::adjust)
against Pinocchio: rea's regressor times rea's parameters is the wrench Pinocchio's RNEA
transmits from the ground into the tree (the pelvis/root wrench), on the models of
test_core_pinocchio.py (random trees and the built-in model exported as URDF).
Tolerance: test_core_pinocchio's (round-off of two implementations)."""

from __future__ import annotations

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio", reason="Pinocchio (PyPI 'pin') is the oracle here")

from test_core_pinocchio import close, pair, root_wrench  # noqa: E402,F401  (fixture)


def test_regressor_times_parameters_is_pinocchios_root_wrench(pair):  # noqa: F811
    p = pair.rea.inertial_parameters()
    for q, qd, qdd in pair.states(16):
        y = pair.rea.inertial_regressor(q, qd, qdd)
        assert y.shape == (pair.rea.n_segments, 6, 10)
        w = np.einsum("sij,sj->i", y, p)
        # root_wrench reads the placements oMi, which Pinocchio's rnea does not update.
        pin.forwardKinematics(pair.pin, pair.data, pair.to_pin(q))
        pin.rnea(pair.pin, pair.data, pair.to_pin(q), pair.to_pin(qd), pair.to_pin(qdd))
        # rea's rows are [F; M], root_wrench gives [force; moment] too.
        close(w, root_wrench(pair), "regressor x parameters vs Pinocchio root wrench")
