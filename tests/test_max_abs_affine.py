"""max_abs_affine (the feedforward trade-off's worst peak per lambda) against the plain loop:
the same floats, bit for bit, on random data, unsorted lambdas, repeated lambdas and a sample
set where one line dominates."""

from __future__ import annotations

import numpy as np
import pytest

from amb_design.feedforward.robust import max_abs_affine


@pytest.mark.parametrize("stride", [1, 3, 6, 50])
@pytest.mark.parametrize("case", range(4))
def test_equals_the_plain_loop_exactly(case, stride):
    rng = np.random.default_rng(case)
    a, b = rng.normal(size=(2, 7, 300))
    if case == 1:  # a response that lambda cancels: the maximum moves across samples
        b = -a + 0.01 * rng.normal(size=a.shape)
    if case == 2:  # one dominant sample
        a[3, 17] = 40.0
    lams = rng.uniform(-0.5, 1.5, 37) if case == 3 else np.round(np.linspace(0, 1.2, 61), 6)
    if case == 3:
        lams[5] = lams[9]  # a repeated lambda
    want = np.array([np.abs(a + x * b).max() for x in lams])
    np.testing.assert_array_equal(max_abs_affine(a, b, lams, stride=stride), want)
