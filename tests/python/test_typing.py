"""Issue 18: ``mypy --strict`` on a user script using the public API passes with rea's stubs
(``_rea.pyi``), inline types (``_api.py``, ``_files.py``) and ``TypedDict``s (``_types.py``)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))


def test_mypy_strict_on_a_user_script():
    pytest.importorskip("mypy")
    script = os.path.join(HERE, "typing", "user_script.py")
    r = subprocess.run([sys.executable, "-m", "mypy", "--strict", "--no-incremental", "--cache-dir", os.devnull, script],
                       cwd=os.path.join(HERE, "typing"), capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
