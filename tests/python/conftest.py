"""Fixtures shared by the Python API tests of issues 14 and 18 (test_schemas.py,
test_usability.py)."""

from __future__ import annotations

import pytest

import rea


@pytest.fixture(scope="session")
def lab(tmp_path_factory):
    """The built-in synthetic walking (2.2 s) as lab files (TRC, GRF .mot, ExternalLoads),
    ``rea.run`` on its first gait cycle with the stage progress recorded, saved into
    ``out/``: ``(dir, files, result, progress calls)``."""
    from test_rea_api import MODEL, write_lab_files

    d = tmp_path_factory.mktemp("lab")
    t = rea.synthesize(MODEL, duration=2.2)
    write_lab_files(d, t)
    files = dict(markers=d / "trial.trc", grf=d / "grf.mot", external_loads=d / "grf.xml")
    calls: list = []
    res = rea.run(MODEL, **files, window="cycle", on_progress=lambda *a: calls.append(a))
    res.save(d / "out")
    return d, files, res, calls
