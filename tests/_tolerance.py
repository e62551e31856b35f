"""Comparing nested results (dicts, lists, numbers, strings) with a stated tolerance."""

from __future__ import annotations

import math


def assert_tree_close(a, b, rtol: float, atol: float = 0.0, path: str = "") -> None:
    """``a`` and ``b`` have the same structure, equal strings/booleans/None, and numbers within
    ``atol + rtol * |b|`` (NaN equals NaN, infinities must match)."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys(), path
        for k in a:
            assert_tree_close(a[k], b[k], rtol, atol, f"{path}.{k}")
    elif isinstance(a, list | tuple):
        assert isinstance(b, list | tuple) and len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_tree_close(x, y, rtol, atol, f"{path}[{i}]")
    elif isinstance(a, bool) or a is None or isinstance(a, str):
        assert a == b, f"{path}: {a!r} != {b!r}"
    else:
        x, y = float(a), float(b)
        if math.isnan(x) or math.isnan(y):
            assert math.isnan(x) and math.isnan(y), f"{path}: {x} != {y}"
        elif math.isinf(x) or math.isinf(y):
            assert x == y, f"{path}: {x} != {y}"
        else:
            assert abs(x - y) <= atol + rtol * abs(y), f"{path}: {x} != {y} (rtol {rtol})"
