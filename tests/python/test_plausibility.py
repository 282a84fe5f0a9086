"""Issue 15 through Python: ``rea.run`` refuses inputs that parse but cannot be right with
``rea.InvalidValueError`` (a ``ValueError``), naming the file, what was found and what was
expected, as ``rea run`` does (the same checks, rea_core::plausibility; the CLI catalogue is
crates/rea-cli/tests/bad_inputs.rs). Inputs: the synthetic trial written as lab files."""

from __future__ import annotations

import re

import numpy as np
import pytest

import rea
from test_rea_api import MODEL, write_lab_files


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    d = tmp_path_factory.mktemp("plausibility")
    t = rea.synthesize(MODEL, duration=2.2)
    write_lab_files(d, t)
    return d, t


def run(d, markers=None, grf=None, xml=None):
    return rea.run(
        MODEL,
        markers=markers or d / "trial.trc",
        grf=grf or d / "grf.mot",
        external_loads=xml or d / "grf.xml",
        window="cycle",
        optimize="none",
    )


def test_metres_labelled_mm_is_a_units_problem(lab, tmp_path):
    d, t = lab
    p = tmp_path / "metres.trc"
    rea.write_trc(p, t["markers"] / 1000.0, t["marker_names"], 120.0, units="mm")
    with pytest.raises(rea.InvalidValueError, match=r"metres\.trc: marker units.*units problem.*look like m while the header says Units mm"):
        run(d, markers=p)


def test_nan_in_the_reactions_names_column_and_rows(lab, tmp_path):
    d, _ = lab
    lines = (d / "grf.mot").read_text().split("\n")
    h = lines.index("endheader") + 1
    col = lines[h].split("\t").index("ground_force_vy")
    for k in range(40, 46):
        f = lines[h + 1 + k].split("\t")
        f[col] = "NaN"
        lines[h + 1 + k] = "\t".join(f)
    p = tmp_path / "nan.mot"
    p.write_text("\n".join(lines))
    with pytest.raises(ValueError, match=r"nan\.mot: reaction 'right' column 'ground_force_vy'.*data rows 41-46"):
        run(d, grf=p)


def test_a_static_trial_is_refused(lab, tmp_path):
    d, t = lab
    p = tmp_path / "static.trc"
    still = np.repeat(t["markers"][:1], t["markers"].shape[0], axis=0)
    rea.write_trc(p, still, t["marker_names"], 120.0, units="mm")
    with pytest.raises(rea.InvalidValueError, match=r"static\.trc: motion: a static trial"):
        run(d, markers=p)


def test_header_rate_against_the_time_column(lab, tmp_path):
    d, _ = lab
    lines = (d / "trial.trc").read_text().split("\n")
    f = lines[2].split("\t")
    f[0] = "60"
    lines[2] = "\t".join(f)
    p = tmp_path / "rate.trc"
    p.write_text("\n".join(lines))
    with pytest.raises(rea.InvalidValueError, match=r"rate\.trc: header DataRate: DataRate 60 Hz \(expected the rate of the time column \(120"):
        run(d, markers=p)


def test_external_loads_without_external_force(lab, tmp_path):
    d, _ = lab
    text = (d / "grf.xml").read_text()
    p = tmp_path / "empty.xml"
    p.write_text(re.sub(r"<objects>.*</objects>", "<objects />", text, flags=re.S))
    with pytest.raises(rea.ReaError, match=r"empty\.xml: ExternalLoads .*no ExternalForce"):
        run(d, xml=p)

