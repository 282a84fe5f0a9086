"""docs/python-tutorial.md runs: its ``python`` blocks are executed in order in one
namespace, in a temporary folder, on the shared subject01 data; the figures it saves must
exist. Skips, with the reason shown, when the shared data or matplotlib is missing."""

from __future__ import annotations

import os
import re
import warnings

import pytest

import rea

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
TUTORIAL = os.path.join(ROOT, "docs", "python-tutorial.md")
DATA = os.path.abspath(os.path.join(ROOT, "..", "shared", "data", "opensim-gait2354-subject01"))


def test_the_python_tutorial_runs(tmp_path, monkeypatch):
    pytest.importorskip("matplotlib")
    pytest.importorskip("pandas")
    if not os.path.isdir(DATA):
        pytest.skip(f"shared data {DATA} not found (clone ../shared beside the repository)")
    with open(TUTORIAL, encoding="utf-8") as fh:
        blocks = re.findall(r"^```python\n(.*?)^```", fh.read(), flags=re.S | re.M)
    assert len(blocks) >= 5
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("REA_SUBJECT01", DATA)
    namespace: dict = {"__name__": "tutorial"}
    with warnings.catch_warnings(record=True) as caught:
        # The tutorial shows rea's warnings (subject01's TRC has rounded time stamps): all
        # of them ReaWarnings, and all kept on run.warnings.
        warnings.simplefilter("always")
        for i, code in enumerate(blocks):
            exec(compile(code, f"{TUTORIAL}, block {i + 1}", "exec"), namespace)
    issued = [str(w.message) for w in caught if issubclass(w.category, rea.ReaWarning)]
    assert issued and set(issued) <= set(namespace["run"].warnings), [str(w.message) for w in caught]
    for fig in ("subject01_overview.png", "subject01_knee.png"):
        assert (tmp_path / fig).stat().st_size > 10_000, fig
    assert (tmp_path / "subject01_out" / "summary.json").is_file()
