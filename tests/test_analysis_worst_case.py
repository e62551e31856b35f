"""Worst case over a parameter box: search beats the sample, stability, reporting."""

import json

import numpy as np
import pytest

import amb_design as amb
from amb_design.analysis import evaluate_point, worst_case
from amb_design.errors import DesignError, InputError

SPEEDS = np.array([0.0, 3000.0]) * amb.RPM


@pytest.fixture(scope="module")
def wc(seed):
    box = {"Ki": (0.8, 1.2), "Kh": (0.9, 1.1), "delay": (0.0, 5e-5)}
    return worst_case(seed, box, speeds=SPEEDS, n_check=40, seed=1, maxiter=8)


def test_worst_found_beats_nominal_sample_and_vertices(seed, wc):
    assert wc.worst_peak >= wc.nominal_peak
    assert wc.search_beats_sample
    assert np.all(wc.worst_peak >= wc.check_peaks * (1 - 1e-9))
    # every vertex was a start, so the worst is at least the worst vertex
    import itertools

    verts = itertools.product((0.8, 1.2), (0.9, 1.1), (0.0, 5e-5))
    peaks = [
        evaluate_point(seed, dict(zip(("Ki", "Kh", "delay"), v, strict=True)), SPEEDS)["peak"]
        for v in verts
    ]
    assert wc.worst_peak >= max(peaks) * (1 - 1e-12)
    # physical sense: less current stiffness, more negative stiffness, more delay is worse
    assert wc.worst_params["Ki"] == pytest.approx(0.8)
    assert wc.worst_params["delay"] == pytest.approx(5e-5)


def test_reported_point_reproduces(seed, wc):
    r = evaluate_point(seed, wc.worst_params, SPEEDS)
    assert r["peak"] == pytest.approx(wc.worst_peak, rel=1e-9)


def test_dict_statement_and_plot(wc):
    from matplotlib.figure import Figure

    d = wc.to_dict()
    json.dumps(d)
    assert d["checked_on"] == 40 and d["stability"]["all_stable"]
    assert "worst found" in d["statement"] and "checked on 40" in d["statement"]
    assert d["worst_found"]["zone"] in "ABCD"
    assert isinstance(wc.plot(), Figure)


def test_unstable_box_is_reported(seed):
    r = worst_case(seed, {"Ki": (0.01, 1.0)}, speeds=SPEEDS[:1], n_check=10, maxiter=2)
    assert not r.all_stable
    assert not np.isfinite(r.worst_peak)
    assert r.to_dict()["worst_found"]["zone"] == "D"
    assert "unstable" in r.statement


def test_seeded_sample_is_reproducible(seed):
    kw = {"speeds": SPEEDS[:1], "n_check": 8, "maxiter": 1, "seed": 7}
    a = worst_case(seed, {"Jp": (0.9, 1.1)}, **kw)
    b = worst_case(seed, {"Jp": (0.9, 1.1)}, **kw)
    np.testing.assert_array_equal(a.check_peaks, b.check_peaks)


@pytest.mark.parametrize(
    ("box", "exc", "match"),
    [
        ({}, InputError, "empty"),
        ({"bogus": (0.9, 1.1)}, DesignError, "bogus"),
        ({"Ki": (1.1, 0.9)}, InputError, "low <= high"),
    ],
)
def test_rejects_bad_boxes(seed, box, exc, match):
    with pytest.raises(exc, match=match):
        worst_case(seed, box, speeds=SPEEDS[:1], n_check=1)
