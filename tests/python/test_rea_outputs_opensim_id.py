"""OpenSim 4.6's inverse dynamics on rea's REA outputs leaves no residual at the pelvis.

rea (`rea run`, the binary, on the shared lab files) writes its REA solution: coordinates
(kinematics.mot), speeds (speeds.sto), accelerations (accelerations.sto) and the adjusted
ground reactions (grf.mot + grf.xml). Per frame, OpenSim is put in rea's state (q, u) and
its InverseDynamicsSolver computes the generalized forces for rea's udot with rea's
adjusted reactions as OpenSim ExternalLoads (read by OpenSim from rea's grf.xml); muscles
and the other model forces are off, as OpenSim's ID tool leaves them out. The six pelvis
generalized forces are the residuals: REA's promise is that they vanish.

Cases: each dataset's whole gait cycles of issue 12 (subject01 0.4-1.6 and 0.5-2.0 s, the
BMClab running trial 0.05-0.75 s), markers in with the lab's IK set-up, `--optimize pelvis`
and `full`.

- subject01 (Gait2354): OpenSim's solver directly. Bound 1e-6 N / N m (the issue's).
- bmclab (Rajagopal 2015, walker knees): OpenSim 4.6's CustomJoint velocity term is wrong
  when several rotations follow one coordinate (test_osim_opensim.py::
  test_simbody_custom_joint_hdot_differs_from_fd), so OpenSim's solver on a correct state
  leaves a residual that is its own error. What is checked there is **the Lagrangian
  oracle** (Lagrange's equations from OpenSim's mass matrix, kinetic energy and its solver
  at u = 0, which includes gravity and the external loads; no Simbody velocity term) with
  rea's q, u, udot and reactions: pelvis < 1e-6. OpenSim's own solver's pelvis residual on
  the same states is printed and must be what the oracle says OpenSim's error is (their
  difference), i.e. it is not rea's.

Skips, with the reason shown, when `opensim` cannot be imported or ../shared is absent.
"""

import os
import subprocess

import numpy as np
import pytest

osim = pytest.importorskip("opensim", reason="the opensim package is not importable")

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.abspath(os.path.join(HERE, "..", ".."))
SHARED = os.path.abspath(os.path.join(ROOT, "..", "shared", "data"))

PELVIS = ["pelvis_tilt", "pelvis_list", "pelvis_rotation", "pelvis_tx", "pelvis_ty", "pelvis_tz"]
# The bound on OpenSim's ID of rea's outputs, N / N m.
RESIDUAL_TOL = 1e-6


def shared(dataset, name):
    p = os.path.join(SHARED, dataset, name)
    if not os.path.isfile(p):
        pytest.skip(f"shared data {p} not found (clone ../shared beside the repository)")
    return p


def rea_run(out, *args):
    """rea's binary on the shared files (built by cargo if needed)."""
    subprocess.run(
        ["cargo", "run", "--quiet", "--release", "-p", "rea-cli", "--", "run", "--quiet",
         *args, "--out", str(out)],
        cwd=ROOT, check=True)


def read(model, path):
    """(labels, rows [time, values...]) of an OpenSim Storage, with OpenSim's conversion of
    degrees (which converts only Rotational coordinates, as rea writes them)."""
    sto = osim.Storage(str(path))
    if sto.isInDegrees():
        model.getSimbodyEngine().convertDegreesToRadians(sto)
    labels = [sto.getColumnLabels().get(i) for i in range(sto.getColumnLabels().getSize())]
    rows = []
    for k in range(sto.getSize()):
        v = sto.getStateVector(k).getData()
        rows.append([sto.getStateVector(k).getTime()] + [v.get(i) for i in range(v.getSize())])
    return labels[1:], np.array(rows)


class OpenSimWithLoads:
    """An OpenSim model with its forces off and rea's adjusted reactions (grf.xml, read by
    OpenSim) as ExternalLoads."""

    def __init__(self, model_path, grf_xml):
        osim.Logger.setLevelString("Off")
        self.model = osim.Model(model_path)
        fs = self.model.getForceSet()
        for i in range(fs.getSize()):
            fs.get(i).set_appliesForce(False)
        # OpenSim resolves the ExternalLoads' datafile against the working directory.
        cwd = os.getcwd()
        os.chdir(os.path.dirname(grf_xml))
        try:
            loads = osim.ExternalLoads(grf_xml, True)
            self.model.addModelComponent(loads)
            self.state = self.model.initSystem()
        finally:
            os.chdir(cwd)
        self.coords = self.model.getCoordinateSet()
        self.nu = self.state.getNU()
        self.uindex = {}
        for i in range(self.coords.getSize()):
            c = self.coords.get(i)
            self.state.setU(osim.Vector(self.nu, 0.0))
            c.setSpeedValue(self.state, 1.0)
            u = self.state.getU()
            self.uindex[c.getName()] = [k for k in range(self.nu) if u.get(k) == 1.0][0]

    def set_state(self, t, q, u):
        """Coordinates by name (locked ones too: the solver ignores the locks)."""
        self.state.setTime(t)
        for name, v in q.items():
            c = self.coords.get(name)
            c.setLocked(self.state, False)
            c.setValue(self.state, v, False)
        for name, v in u.items():
            self.coords.get(name).setSpeedValue(self.state, v)
        self.model.realizeVelocity(self.state)

    def q_u(self):
        st = self.state
        return (np.array([st.getQ().get(i) for i in range(self.nu)]),
                np.array([st.getU().get(i) for i in range(self.nu)]))

    def solve(self, udot):
        tau = osim.InverseDynamicsSolver(self.model).solve(self.state, osim.Vector(list(udot)))
        return np.array([tau.get(i) for i in range(self.nu)])

    def put(self, q, u):
        self.state.setQ(osim.Vector(list(q)))
        self.state.setU(osim.Vector(list(u)))
        self.model.realizeVelocity(self.state)

    def lagrangian(self, udot, h=2e-5):
        """Lagrange's equations from OpenSim's positions alone (see test_osim_opensim.py::
        lagrangian_inverse_dynamics): solver at u = 0 (M udot + gravity - external loads)
        + d/dt(M u) - dT/dq, the derivatives by central differences with Richardson
        extrapolation (h and h/2, truncation O(h^4)). h is small because the walker knee's
        functions are cubic splines of the knee angle: a difference across a knot has an
        O(h^2) error that extrapolation does not remove, and the step along q + h u moves
        the knee by h |u| (up to 15 rad/s here). Measured: h = 1e-3 gave 8e-4 N at the pelvis
        on one frame (a knot), 2e-9 .. 6e-9 on the others."""
        matter = self.model.getMatterSubsystem()
        q0, u0 = self.q_u()

        def m_times_u(q):
            self.put(q, u0)
            out = osim.Vector()
            matter.multiplyByM(self.state, osim.Vector(list(u0)), out)
            return np.array([out.get(i) for i in range(self.nu)])

        def kinetic(q):
            self.put(q, u0)
            return matter.calcKineticEnergy(self.state)

        def derivatives(h):
            mdot_u = (m_times_u(q0 + h * u0) - m_times_u(q0 - h * u0)) / (2 * h)
            dT = np.zeros(self.nu)
            for i in range(self.nu):
                e = np.zeros(self.nu)
                e[i] = h
                dT[i] = (kinetic(q0 + e) - kinetic(q0 - e)) / (2 * h)
            return mdot_u - dT

        velocity = (4 * derivatives(h / 2) - derivatives(h)) / 3
        self.put(q0, np.zeros(self.nu))
        static = self.solve(udot)
        self.put(q0, u0)
        return static + velocity


def rea_states(om, out):
    """rea's (time, q, u, udot by name) per output frame."""
    (lq, q), (lu, u), (la, a) = (read(om.model, out / f) for f in
                                 ["kinematics.mot", "speeds.sto", "accelerations.sto"])
    names = [om.coords.get(i).getName() for i in range(om.coords.getSize())]
    for labels in (lq, lu, la):
        assert sorted(labels) == sorted(names), set(names) ^ set(labels)
    assert np.allclose(q[:, 0], u[:, 0]) and np.allclose(q[:, 0], a[:, 0])
    for k in range(len(q)):
        yield (q[k, 0], dict(zip(lq, q[k, 1:])), dict(zip(lu, u[k, 1:])),
               dict(zip(la, a[k, 1:])))


def pelvis_residuals(om, out, oracle):
    """Largest |pelvis generalized force| per frame of OpenSim's solver and (if `oracle`) of
    the Lagrangian oracle, on rea's states and reactions."""
    solver, lagrange = [], []
    for t, q, u, a in rea_states(om, out):
        om.set_state(t, q, u)
        udot = np.zeros(om.nu)
        for name, v in a.items():
            udot[om.uindex[name]] = v
        pelvis = [om.uindex[n] for n in PELVIS]
        solver.append(np.abs(om.solve(udot)[pelvis]).max())
        if oracle:
            lagrange.append(np.abs(om.lagrangian(udot)[pelvis]).max())
    return np.array(solver), np.array(lagrange)


# Each dataset's whole gait cycles as issue 12 names them, with the lab's IK set-up (marker
# weights and coordinate tasks), `--optimize pelvis` (the default) and `full`: the real
# pipeline, markers in and REA out. `oracle`: OpenSim's own solver is wrong on the model
# (walker knees), so the Lagrangian oracle is the check and the solver's error is shown.
CASES = [
    ("opensim-gait2354-subject01", "subject01_simbody.osim", "subject01_walk1.trc",
     "subject01_walk1_grf.mot", "subject01_walk1_grf.xml", "subject01_Setup_IK.xml",
     (0.4, 1.6), False),
    ("opensim-gait2354-subject01", "subject01_simbody.osim", "subject01_walk1.trc",
     "subject01_walk1_grf.mot", "subject01_walk1_grf.xml", "subject01_Setup_IK.xml",
     (0.5, 2.0), False),
    ("bmclab-rajagopal2015-run", "Rajagopal2015_scaled.osim", "motion_capture_run.trc",
     "grf_run.mot", "grf_run.xml", "run_Setup_IK.xml", (0.05, 0.75), True),
]


@pytest.mark.parametrize("optimize", ["pelvis", "full"])
@pytest.mark.parametrize("case", CASES, ids=lambda c: f"{c[0]}-{c[6][0]}-{c[6][1]}")
def test_opensim_id_on_rea_outputs(tmp_path, case, optimize):
    d, model_file, trc, grf, xml, ik_setup, (start, end), oracle = case
    model = shared(d, model_file)
    out = tmp_path / "out"
    rea_run(out, "--model", model, "--markers", shared(d, trc), "--grf", shared(d, grf),
            "--external-loads", shared(d, xml), "--ik-tasks", shared(d, ik_setup),
            "--start", str(start), "--end", str(end), "--optimize", optimize)
    om = OpenSimWithLoads(model, str(out / "grf.xml"))
    solver, lagrange = pelvis_residuals(om, out, oracle=oracle)
    n_expected = int((end - start) * 60) - 2  # at least 60 Hz
    if not oracle:
        print(f"{d} {start}-{end} {optimize}: OpenSim's ID on rea's outputs, largest pelvis "
              f"residual {solver.max():.2e} over {len(solver)} frames")
        assert len(solver) >= n_expected
        assert solver.max() < RESIDUAL_TOL, solver
        return
    print(f"{d} {start}-{end} {optimize}: largest pelvis residual on rea's outputs over "
          f"{len(lagrange)} frames: Lagrangian oracle {lagrange.max():.2e}; OpenSim 4.6's "
          f"solver (its CustomJoint error) {solver.max():.2e}")
    assert len(lagrange) >= n_expected
    assert lagrange.max() < RESIDUAL_TOL, lagrange
    # OpenSim's solver leaves its walker-knee velocity-term error (issue 13: 0.27-0.68 N
    # where rea reports 1e-13); if that vanished OpenSim has fixed its CustomJoint and this
    # test should check OpenSim's solver directly, as for subject01.
    assert solver.max() > 1e3 * RESIDUAL_TOL, solver


def test_opensim_id_on_rea_outputs_of_a_planar_pelvis(tmp_path):
    """subject01's model with its out-of-plane pelvis coordinates locked (pelvis_list,
    pelvis_rotation, pelvis_tz: a planar root, as 2-D gait models have): OpenSim's ID on
    rea's outputs leaves no generalized force on the three free pelvis coordinates (what
    OpenSim reports as such a model's residuals; the locked ones carry the joint's
    constraint load), and REA keeps every joint angle within 1 deg RMS of the pipeline's
    coordinates. Before, REA held all six whole-body equations and pushed the out-of-plane
    loads into the joints (lumbar bending 23.7 deg off, fidelity fail)."""
    import json
    import re

    d = "opensim-gait2354-subject01"
    with open(shared(d, "subject01_simbody.osim")) as f:
        text = f.read()
    locked = ["pelvis_list", "pelvis_rotation", "pelvis_tz"]
    for name in locked:
        i = text.index(f'<Coordinate name="{name}"')
        j = text.index("</Coordinate>", i)
        block = re.sub(r"<locked>\s*false\s*</locked>", "<locked>true</locked>", text[i:j])
        block = re.sub(r"<default_value>[^<]*</default_value>", "<default_value>0</default_value>", block)
        text = text[:i] + block + text[j:]
    model = tmp_path / "planar.osim"
    model.write_text(text)
    out = tmp_path / "out"
    rea_run(out, "--model", str(model), "--markers", shared(d, "subject01_walk1.trc"),
            "--grf", shared(d, "subject01_walk1_grf.mot"),
            "--external-loads", shared(d, "subject01_walk1_grf.xml"),
            "--ik-tasks", shared(d, "subject01_Setup_IK.xml"), "--start", "0.4", "--end", "1.6")
    om = OpenSimWithLoads(str(model), str(out / "grf.xml"))
    free = [om.uindex[n] for n in PELVIS if n not in locked]
    worst = []
    for t, q, u, a in rea_states(om, out):
        om.set_state(t, q, u)
        udot = np.zeros(om.nu)
        for name, v in a.items():
            udot[om.uindex[name]] = v
        worst.append(np.abs(om.solve(udot)[free]).max())
    worst = np.array(worst)
    print(f"planar pelvis: OpenSim's ID on rea's outputs, largest free-pelvis generalized "
          f"force {worst.max():.2e} over {len(worst)} frames")
    assert len(worst) >= 70 and worst.max() < RESIDUAL_TOL, worst
    with open(out / "summary.json") as f:
        fidelity = json.load(f)["fidelity"]
    assert fidelity["verdict"] != "fail", fidelity["checks"]
    angles = [c for c in fidelity["changes"] if c["unit"] == "deg"]
    assert max(c["rms"] for c in angles) < 1.0, angles
