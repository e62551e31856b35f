"""analyze(): the bundle the report and gates consume; docstring examples run."""

import doctest
import importlib
import json

import numpy as np
import pytest

import amb_design as amb
import amb_design.analysis as an
from amb_design.analysis import analyze


@pytest.fixture(scope="module")
def result(seed):
    return analyze(seed, speeds=np.linspace(0, 6000, 7) * amb.RPM, worst_case_check=False)


def test_keys_are_stable_and_json(result):
    d = result.to_dict()
    json.dumps(d)
    assert d["schema_version"] == 1
    assert set(d) == {
        "schema_version",
        "design",
        "speeds_rpm",
        "modes",
        "stability",
        "sensitivity",
        "margins",
        "input_margins",
        "worst_case",
        "elapsed_s",
    }
    assert set(d["modes"][0]) >= {"speed_rpm", "freq_hz", "damping_ratio", "whirl"}
    assert set(d["stability"]) >= {"stable", "min_damping_ratio", "first_unstable_speed_rpm"}
    assert set(d["sensitivity"]["channels"]["xu"]) == {
        "peak",
        "peak_db",
        "freq_hz",
        "speed_rpm",
        "zone",
    }
    assert {"channel", "zone"} <= set(d["sensitivity"]["worst"])
    assert set(d["margins"]["channels"]["xu"]) >= {
        "gain_margin_db",
        "phase_margin_deg",
        "delay_margin_s",
        "disk_margin",
    }
    assert d["worst_case"] is None  # not requested


def test_matches_the_separate_analyses(seed, result):
    speeds = result.campbell.speeds
    s = an.sensitivity(seed, speeds=speeds)
    m = an.margins(seed, speeds=speeds)
    # The same analyses run batched (analyze) and one by one: equal up to evaluation order
    # (BLAS blocking, peak refinement started from bitwise-different neighbours), not to the
    # last ulp; 1e-9 relative is far below any reported digit. Zones and labels are equal.
    from _tolerance import assert_tree_close

    assert_tree_close(result.sensitivity.to_dict(), s.to_dict(), rtol=1e-9)
    np.testing.assert_allclose(result.margins.disk_margin, m.disk_margin, rtol=1e-9)
    assert result.stable and result.to_dict()["sensitivity"]["worst"]["zone"] == "B"


def test_overview_plot(result):
    from matplotlib.figure import Figure

    assert isinstance(result.plot(), Figure)
    assert "zone" in result._repr_html_()


def test_uncertainty_box_runs_the_worst_case(seed):
    d = seed.updated({"uncertainty": {"Ki": [0.9, 1.1]}})
    r = analyze(d, speeds=[0.0], freqs=np.logspace(-1, 4.5, 300), input_loops=False, n_check=5)
    assert r.worst_case is not None and r.input_margins is None
    assert r.to_dict()["worst_case"]["checked_on"] == 5


@pytest.mark.parametrize(
    "name",
    ["modes", "loops", "loopmetrics", "zones", "robustness", "uncertainty", "overview", ""],
)
def test_docstring_examples_run(name):
    module = importlib.import_module("amb_design.analysis" + (f".{name}" if name else ""))
    res = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert res.failed == 0
