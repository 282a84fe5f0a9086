"""Pinocchio's figures for the built-in model, for benches/BENCHMARKS.md (same machine, same
run as `cargo bench --bench core`): the built-in model is exported to URDF by rea, loaded with
Pinocchio (PyPI `pin`) and its rnea / crba / forward kinematics timed in a Python loop at a
random state. The Python call overhead is included, so these are upper bounds of Pinocchio's
C++ cost.

    cargo run --release -p rea-cli -- model export --urdf /tmp/rea_builtin.urdf
    python benches/pinocchio_rnea.py /tmp/rea_builtin.urdf
"""

import sys
import time

import numpy as np
import pinocchio as pin


def per_call(f, n=20000):
    f()
    t0 = time.perf_counter()
    for _ in range(n):
        f()
    return (time.perf_counter() - t0) / n * 1e6


def main(path):
    model = pin.buildModelFromUrdf(path)
    model.gravity.linear = np.array([0.0, -9.80665, 0.0])
    data = model.createData()
    rng = np.random.default_rng(1)
    q = rng.uniform(-1.2, 1.2, model.nq)
    v = rng.uniform(-2.0, 2.0, model.nv)
    a = rng.uniform(-5.0, 5.0, model.nv)
    print(f"pinocchio {pin.__version__}: nq = {model.nq}, {model.njoints - 1} joints")
    print(f"forwardKinematics  {per_call(lambda: pin.forwardKinematics(model, data, q)):8.2f} us/call (Python loop)")
    print(f"rnea               {per_call(lambda: pin.rnea(model, data, q, v, a)):8.2f} us/call (Python loop)")
    print(f"crba               {per_call(lambda: pin.crba(model, data, q)):8.2f} us/call (Python loop)")
    print(f"python no-op call  {per_call(lambda: None):8.2f} us/call (loop overhead)")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "/tmp/rea_builtin.urdf")
