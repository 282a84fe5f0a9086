"""rea's core algorithms against Pinocchio, an independent implementation.

Random trees *without* coordinate functions (URDF joints are linear in their coordinate) are
exported with ``Model.to_urdf`` and loaded with ``pinocchio.buildModelFromUrdf`` (fixed base at
the link ``ground``). rea's URDF export names every URDF joint after its coordinate, so
coordinates map by joint name (``model.joints[i].idx_q``) and segments by link name
(``getFrameId``, ``data.oMf``).

Tolerance: 1e-9 relative to the size of the compared quantity. Both sides are exact
recursive algorithms in double precision on the same model, so their results differ only by
round-off (observed ~1e-13); 1e-9 leaves room for the conditioning of the mass matrix in
forward dynamics while still catching any modelling difference, which shows at 1e-3 or more.
Forward dynamics solves M q̈ = b; its round-off grows with the condition number of M, which
random multi-axis joints push past 1e10 near singular poses, so those comparisons use
max(1e-9, 100 eps cond(M)) (the standard forward-error bound of a backward-stable solve).
The URDF text carries every number with Rust's shortest round-trip formatting, so the
export loses nothing.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest

import rea

pin = pytest.importorskip("pinocchio", reason="Pinocchio (PyPI 'pin') is the oracle here")

RTOL = 1e-9

# (seed, n_segments, floating) of random trees: small and large, fixed and 6-DOF-chain roots;
# and the built-in full-body model.
CASES = [(0, 2, True), (1, 5, True), (2, 8, False), (3, 12, True), (4, 15, False), (5, 20, True), "builtin"]
N_STATES = 3


def close(actual, expected, what="", rtol=RTOL):
    """|actual - expected| <= rtol * max(1, max |expected|) elementwise."""
    actual = np.asarray(actual, dtype=float)
    expected = np.asarray(expected, dtype=float)
    assert actual.shape == expected.shape, (what, actual.shape, expected.shape)
    scale = max(1.0, float(np.max(np.abs(expected), initial=0.0)))
    err = float(np.max(np.abs(actual - expected), initial=0.0))
    assert err <= rtol * scale, f"{what}: max error {err:.3e} (scale {scale:.3e}, rtol {rtol:.1e})"


def solve_rtol(pair, q):
    """Tolerance for results of a solve with the mass matrix at q (see the module docs)."""
    return max(RTOL, 100 * np.finfo(float).eps * np.linalg.cond(pair.rea.mass_matrix(q)))


class Pair:
    """A rea model, the same model in Pinocchio, and the index maps between them."""

    def __init__(self, model: rea.Model, urdf_path: str, root):
        self.rea = model
        # Names of the six coordinates of a free root chain (None: the root is not free).
        self.root = root
        self.pin = pin.buildModelFromUrdf(urdf_path)
        self.pin.gravity = pin.Motion(np.asarray(model.gravity), np.zeros(3))
        self.data = self.pin.createData()
        assert self.pin.nq == self.pin.nv == model.nq
        # idx[i]: Pinocchio's q index of rea coordinate i.
        self.idx = np.array(
            [self.pin.joints[self.pin.getJointId(name)].idx_q for name in model.coordinate_names]
        )
        assert sorted(self.idx) == list(range(model.nq))
        self.frame = [self.pin.getFrameId(name) for name in model.segment_names]
        links = {l.get("name"): l for l in ET.parse(urdf_path).getroot().iter("link")}
        self.local_coms = [
            np.array([float(v) for v in links[n].find("inertial/origin").get("xyz").split()])
            for n in model.segment_names
        ]

    def to_pin(self, v):
        out = np.empty(self.rea.nq)
        out[self.idx] = v
        return out

    def from_pin(self, v):
        return np.asarray(v)[self.idx]

    def states(self, seed):
        rng = np.random.default_rng(seed)
        nq = self.rea.nq
        for _ in range(N_STATES):
            yield (
                rng.uniform(-1.2, 1.2, nq),
                rng.uniform(-2.0, 2.0, nq),
                rng.uniform(-5.0, 5.0, nq),
            )

    def wrenches(self, seed, q):
        """Three random world wrenches on random segments, as rea dicts and Pinocchio fext."""
        rng = np.random.default_rng(seed + 1000)
        rotations, origins = self.rea.segment_poses(q)
        out = []
        fext = pin.StdVec_Force()
        for _ in range(self.pin.njoints):
            fext.append(pin.Force.Zero())
        for _ in range(3):
            s = int(rng.integers(self.rea.n_segments))
            local = rng.uniform(-0.3, 0.3, 3)
            point = rotations[s] @ local + origins[s]
            force = rng.uniform(-100.0, 100.0, 3)
            moment = rng.uniform(-10.0, 10.0, 3)
            out.append(
                {"segment": self.rea.segment_names[s], "point": point, "force": force, "moment": moment}
            )
            # Pinocchio: fext[j] acts on joint j's body, expressed in the joint frame.
            j = self.pin.frames[self.frame[s]].parentJoint
            world = pin.Force(force, moment + np.cross(point, force))
            fext[j] = fext[j] + self.data.oMi[j].actInv(world)
        return out, fext


_PAIRS: dict = {}


def case_id(case):
    if case == "builtin":
        return "builtin"
    seed, n, floating = case
    return f"seed{seed}-n{n}-{'floating' if floating else 'fixed'}"


@pytest.fixture(params=CASES, ids=case_id)
def pair(request, tmp_path_factory):
    case = request.param
    if case not in _PAIRS:
        if case == "builtin":
            model = rea.Model.builtin(1.75, 72.0)
            # Ground -> pelvis: translations X, Y, Z then rotations Z, X, Y (paper Table 1).
            root = ["pelvis_tx", "pelvis_ty", "pelvis_tz", "pelvis_tilt", "pelvis_list", "pelvis_rotation"]
        else:
            seed, n, floating = case
            model = rea.Model.random(seed, n, functions=False, floating=floating)
            # Random trees with floating=True start with translations x, y, z then rotations
            # x, y, z (coordinates q0..q5).
            root = [f"q{i}" for i in range(6)] if floating else None
        path = tmp_path_factory.mktemp("urdf") / f"{model.name}.urdf"
        model.to_urdf(str(path))
        _PAIRS[case] = Pair(model, str(path), root)
    return _PAIRS[case]


def test_segment_poses(pair):
    for q, _, _ in pair.states(1):
        rotations, origins = pair.rea.segment_poses(q)
        pin.framesForwardKinematics(pair.pin, pair.data, pair.to_pin(q))
        for s, fid in enumerate(pair.frame):
            omf = pair.data.oMf[fid]
            close(rotations[s], omf.rotation, f"rotation of {pair.rea.segment_names[s]}")
            close(origins[s], omf.translation, f"origin of {pair.rea.segment_names[s]}")


def test_marker_positions(pair):
    for q, _, _ in pair.states(2):
        pin.framesForwardKinematics(pair.pin, pair.data, pair.to_pin(q))
        markers = pair.rea.marker_positions(q)
        for k, (name, segment, location, _) in enumerate(pair.rea.markers):
            omf = pair.data.oMf[pair.frame[pair.rea.segment_names.index(segment)]]
            close(markers[k], omf.act(np.array(location)), f"marker {name}")


def test_point_jacobians(pair):
    rng = np.random.default_rng(3)
    for q, _, _ in pair.states(3):
        qp = pair.to_pin(q)
        pin.computeJointJacobians(pair.pin, pair.data, qp)
        pin.updateFramePlacements(pair.pin, pair.data)
        for s, fid in enumerate(pair.frame):
            point = rng.uniform(-0.3, 0.3, 3)
            j_rea = pair.rea.jacobian(q, s, point)
            # Pinocchio: [linear at the frame origin; angular], world axes.
            j_pin = pin.getFrameJacobian(pair.pin, pair.data, fid, pin.LOCAL_WORLD_ALIGNED)
            omf = pair.data.oMf[fid]
            r = omf.rotation @ point  # frame origin -> point, world axes
            lin = j_pin[:3] + np.cross(j_pin[3:].T, r).T  # v_P = v_O + w x r
            expected = np.vstack([j_pin[3:], lin])[:, pair.idx]
            close(j_rea, expected, f"jacobian of {pair.rea.segment_names[s]}")


def test_bias_accelerations(pair):
    rng = np.random.default_rng(4)
    for q, qd, _ in pair.states(4):
        qp, vp = pair.to_pin(q), pair.to_pin(qd)
        pin.forwardKinematics(pair.pin, pair.data, qp, vp, np.zeros(pair.rea.nq))
        pin.updateFramePlacements(pair.pin, pair.data)
        for s, fid in enumerate(pair.frame):
            point = rng.uniform(-0.3, 0.3, 3)
            a_rea = pair.rea.bias_acceleration(q, qd, s, point)
            # The point as a frame of its own: classical acceleration of its origin.
            omf = pair.data.oMf[fid]
            v = pin.getFrameVelocity(pair.pin, pair.data, fid, pin.LOCAL_WORLD_ALIGNED)
            a = pin.getFrameAcceleration(pair.pin, pair.data, fid, pin.LOCAL_WORLD_ALIGNED)
            r = omf.rotation @ point
            w, alpha = v.angular, a.angular
            v_p = v.linear + np.cross(w, r)
            # Spatial acceleration at P plus w x v_P (spatial -> classical).
            a_p = a.linear + np.cross(alpha, r) + np.cross(w, v_p)
            close(a_rea, np.concatenate([alpha, a_p]), f"bias acceleration of segment {s}")


def test_inverse_dynamics(pair):
    for q, qd, qdd in pair.states(5):
        tau = pair.rea.inverse_dynamics(q, qd, qdd)
        expected = pin.rnea(pair.pin, pair.data, pair.to_pin(q), pair.to_pin(qd), pair.to_pin(qdd))
        close(tau, pair.from_pin(expected), "rnea")


def test_inverse_dynamics_with_external_wrenches(pair):
    for k, (q, qd, qdd) in enumerate(pair.states(6)):
        pin.forwardKinematics(pair.pin, pair.data, pair.to_pin(q))
        wrenches, fext = pair.wrenches(k, q)
        tau = pair.rea.inverse_dynamics(q, qd, qdd, wrenches)
        expected = pin.rnea(
            pair.pin, pair.data, pair.to_pin(q), pair.to_pin(qd), pair.to_pin(qdd), fext
        )
        close(tau, pair.from_pin(expected), "rnea with external forces")
        # The same through the Jacobians: tau = tau_0 - sum J(point)^T w.
        tau0 = pair.rea.inverse_dynamics(q, qd, qdd)
        jtw = np.zeros(pair.rea.nq)
        rotations, origins = pair.rea.segment_poses(q)
        for w in wrenches:
            s = pair.rea.segment_names.index(w["segment"])
            local = rotations[s].T @ (w["point"] - origins[s])
            jac = pair.rea.jacobian(q, w["segment"], local)
            jtw += jac.T @ np.concatenate([w["moment"], w["force"]])
        close(tau, tau0 - jtw, "rnea with external forces vs J^T w")


def test_mass_matrix(pair):
    for q, _, _ in pair.states(7):
        m_rea = pair.rea.mass_matrix(q)
        m_pin = pin.crba(pair.pin, pair.data, pair.to_pin(q))
        m_pin = np.triu(m_pin) + np.triu(m_pin, 1).T  # Pinocchio fills the upper triangle
        close(m_rea, m_pin[np.ix_(pair.idx, pair.idx)], "crba")


def test_forward_dynamics(pair):
    rng = np.random.default_rng(8)
    for q, qd, _ in pair.states(8):
        tau = rng.uniform(-20.0, 20.0, pair.rea.nq)
        qdd = pair.rea.forward_dynamics(q, qd, tau)
        expected = pin.aba(pair.pin, pair.data, pair.to_pin(q), pair.to_pin(qd), pair.to_pin(tau))
        close(qdd, pair.from_pin(expected), "aba", solve_rtol(pair, q))


def test_forward_dynamics_with_external_wrenches(pair):
    rng = np.random.default_rng(9)
    for k, (q, qd, _) in enumerate(pair.states(9)):
        pin.forwardKinematics(pair.pin, pair.data, pair.to_pin(q))
        wrenches, fext = pair.wrenches(10 + k, q)
        tau = rng.uniform(-20.0, 20.0, pair.rea.nq)
        qdd = pair.rea.forward_dynamics(q, qd, tau, wrenches)
        expected = pin.aba(
            pair.pin, pair.data, pair.to_pin(q), pair.to_pin(qd), pair.to_pin(tau), fext
        )
        close(qdd, pair.from_pin(expected), "aba with external forces", solve_rtol(pair, q))


def test_center_of_mass(pair):
    # Segments welded to the ground are lumped into the universe, which computeTotalMass omits.
    pin_mass = pin.computeTotalMass(pair.pin) + pair.pin.inertias[0].mass
    assert pair.rea.total_mass == pytest.approx(pin_mass, rel=1e-12)
    for q, _, _ in pair.states(10):
        qp = pair.to_pin(q)
        # Pinocchio's COM also leaves out the universe's (welded) inertia: add it back.
        com = pin.centerOfMass(pair.pin, pair.data, qp)
        m0, c0 = pair.pin.inertias[0].mass, pair.pin.inertias[0].lever
        m1 = pin.computeTotalMass(pair.pin)
        close(pair.rea.center_of_mass(q), (m1 * com + m0 * c0) / (m1 + m0), "com")
        # Each segment's COM: the URDF link's inertial origin placed by Pinocchio's frame.
        pin.framesForwardKinematics(pair.pin, pair.data, qp)
        expected = [pair.data.oMf[f].act(c) for f, c in zip(pair.frame, pair.local_coms)]
        close(pair.rea.com_positions(q), np.array(expected), "segment COMs")


def test_momentum(pair):
    for q, qd, _ in pair.states(11):
        h = pair.rea.momentum(q, qd)
        hg = pin.computeCentroidalMomentum(pair.pin, pair.data, pair.to_pin(q), pair.to_pin(qd))
        com = pair.data.com[0]
        angular = hg.angular + np.cross(com, hg.linear)  # about the world origin
        close(h, np.concatenate([angular, hg.linear]), "momentum")


def root_wrench(pair, fext=None):
    """World spatial force (about the origin), [force; moment], that the ground supplies to
    the model after a Pinocchio RNEA: what it transmits through the joints attached to the
    universe, plus the load of segments welded to the ground (Pinocchio lumps them into the
    universe's inertia and leaves them out of its RNEA): their weight against gravity, minus
    the external forces on them."""
    total = pin.Force.Zero()
    for j in range(1, pair.pin.njoints):
        if pair.pin.parents[j] == 0:
            total = total + pair.data.oMi[j].act(pair.data.f[j])
    total = total + pair.pin.inertias[0] * pin.Motion(-pair.pin.gravity.linear, np.zeros(3))
    if fext is not None:
        total = total - fext[0]
    return np.concatenate([total.linear, total.angular])


def test_whole_body_equations_equal_the_ground_wrench(pair):
    """A x - f is minus the wrench Pinocchio's RNEA transmits from the ground into the tree,
    for any accelerations and contact wrenches (paper eq. 1-2 as Newton-Euler for the whole
    body)."""
    for k, (q, qd, qdd) in enumerate(pair.states(12)):
        pin.forwardKinematics(pair.pin, pair.data, pair.to_pin(q))
        wrenches, fext = pair.wrenches(20 + k, q)
        points = np.array([w["point"] for w in wrenches])
        a, f = pair.rea.whole_body_equations(q, qd, points)
        assert a.shape == (6, 6 * len(wrenches) + pair.rea.nq) and f.shape == (6,)
        x = np.concatenate([np.concatenate([w["force"], w["moment"]]) for w in wrenches] + [qdd])
        pin.rnea(pair.pin, pair.data, pair.to_pin(q), pair.to_pin(qd), pair.to_pin(qdd), fext)
        close(a @ x - f, -root_wrench(pair, fext), "A x - f vs ground wrench")
        # Flight (no contacts): f alone is the ground wrench at zero acceleration.
        a0, f0 = pair.rea.whole_body_equations(q, qd, np.zeros((0, 3)))
        pin.rnea(pair.pin, pair.data, pair.to_pin(q), pair.to_pin(qd), np.zeros(pair.rea.nq))
        close(f0, root_wrench(pair), "f vs ground wrench at zero acceleration")
        close(a0, a[:, 6 * len(wrenches) :], "A's acceleration columns do not depend on contacts")


def test_whole_body_equations_hold_for_free_root_dynamics(pair):
    """With zero force on the six root coordinates (a free-floating 'pelvis'), the
    accelerations Pinocchio's ABA gives for known contact wrenches satisfy A x = f."""
    if pair.root is None:
        pytest.skip("needs a free 6-DOF root chain (random tree with floating=True)")
    root = [pair.rea.coordinate_names.index(n) for n in pair.root]
    kinds = sorted(pair.pin.joints[pair.pin.getJointId(n)].shortname() for n in pair.root)
    assert kinds == sorted(f"JointModel{k}" for k in ("PX", "PY", "PZ", "RX", "RY", "RZ")), kinds
    rng = np.random.default_rng(13)
    for k, (q, qd, _) in enumerate(pair.states(13)):
        pin.forwardKinematics(pair.pin, pair.data, pair.to_pin(q))
        wrenches, fext = pair.wrenches(30 + k, q)
        tau = rng.uniform(-20.0, 20.0, pair.rea.nq)
        tau[root] = 0.0  # nothing acts between the ground and the root segment
        qdd = pair.from_pin(
            pin.aba(pair.pin, pair.data, pair.to_pin(q), pair.to_pin(qd), pair.to_pin(tau), fext)
        )
        points = np.array([w["point"] for w in wrenches])
        a, f = pair.rea.whole_body_equations(q, qd, points)
        x = np.concatenate([np.concatenate([w["force"], w["moment"]]) for w in wrenches] + [qdd])
        # x holds ABA's accelerations: their round-off scales with cond(M) (module docs).
        scale = np.abs(a[:, 6 * len(wrenches) :]).max() * np.abs(qdd).max()
        close(a @ x, f, "A x = f", solve_rtol(pair, q) * max(1.0, scale / max(1.0, np.abs(f).max())))


def test_batched_calls_match_single_frames(pair):
    rng = np.random.default_rng(14)
    n = 5
    q = rng.uniform(-1.0, 1.0, (n, pair.rea.nq))
    qd = rng.uniform(-1.0, 1.0, (n, pair.rea.nq))
    qdd = rng.uniform(-1.0, 1.0, (n, pair.rea.nq))
    markers = pair.rea.marker_positions(q)
    tau = pair.rea.inverse_dynamics(q, qd, qdd)
    back = pair.rea.forward_dynamics(q, qd, tau)
    rot, org = pair.rea.segment_poses(q)
    for k in range(n):
        np.testing.assert_array_equal(markers[k], pair.rea.marker_positions(q[k]))
        np.testing.assert_array_equal(tau[k], pair.rea.inverse_dynamics(q[k], qd[k], qdd[k]))
        r1, o1 = pair.rea.segment_poses(q[k])
        np.testing.assert_array_equal(rot[k], r1)
        np.testing.assert_array_equal(org[k], o1)
        close(back[k], qdd[k], "forward(inverse(qdd)) = qdd", solve_rtol(pair, q[k]))
