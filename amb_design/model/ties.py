"""The one tie rule for every "worst" the package picks.

Channels of a symmetric design have the same peak, the same margin, the same maneuver peak, to
the last few bits; which of them a plain ``argmax`` returns then depends on rounding, which
differs from machine to machine (BLAS kernels, CPU). The rule, used wherever a worst channel,
speed, parameter point or limit is picked (sensitivity, margins, worst case over the box,
maneuvers, envelope, tuning view, gates): **among values equal to the extreme within a relative
:data:`TIE_RTOL` (1e-9), the first in order wins** - channels in ``CHANNELS`` order (xu, xd, yu,
yd), speeds in increasing index, arrays in C order (speed-major, then channel).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping

import numpy as np

__all__ = ["TIE_RTOL", "argworst", "ranked", "worst_key"]

#: Values within this relative distance of the extreme count as tied.
TIE_RTOL = 1e-9


def argworst(values, largest: bool = True, rtol: float = TIE_RTOL) -> int:
    """Flat index (C order) of the worst of ``values`` under the tie rule.

    ``largest``: the worst is the maximum (a peak), else the minimum (a margin). NaN never
    wins; an infinite extreme ties only with itself. All-NaN gives 0.

    Examples
    --------
    >>> argworst([2.0, 3.0, 3.0 * (1 + 1e-12), 1.0])   # 3 and 3(1+1e-12) tie: the first
    1
    >>> argworst([[1.0, 5.0], [5.0, 2.0]], largest=False)
    0
    """
    v = np.asarray(values, dtype=float).ravel()
    ok = ~np.isnan(v)
    if not ok.any():
        return 0
    ext = float(v[ok].max() if largest else v[ok].min())
    if not np.isfinite(ext):
        return int(np.flatnonzero(v == ext)[0])
    tol = rtol * abs(ext)
    hit = (v >= ext - tol) if largest else (v <= ext + tol)
    return int(np.flatnonzero(hit & ok)[0])


def worst_key(items: Mapping | Iterable, key: Callable | None = None, largest: bool = True):
    """The worst key of a mapping (by its values, or ``key(k)``) or the worst item of an
    iterable (by ``key(item)``), under the tie rule (first in iteration order wins).

    Examples
    --------
    >>> worst_key({"xu": 2.46, "xd": 2.46 * (1 + 1e-15), "yu": 1.0})
    'xu'
    """
    if isinstance(items, Mapping):
        keys = list(items)
        vals = [items[k] if key is None else key(k) for k in keys]
    else:
        keys = list(items)
        vals = [k if key is None else key(k) for k in keys]
    vals = [np.nan if v is None else float(v) for v in vals]
    return keys[argworst(vals, largest)]


def ranked(values, largest: bool = True, rtol: float = TIE_RTOL) -> list[int]:
    """Indices of ``values`` from the worst down, each next one picked by :func:`argworst`
    among those left: values tied within ``rtol`` keep their order. NaN last.

    Examples
    --------
    >>> ranked([1.0, 3.0, 3.0 * (1 + 1e-12), 2.0])   # the tie keeps its order
    [1, 2, 3, 0]
    """
    v = np.asarray(values, dtype=float).ravel()
    left = list(range(v.size))
    out = []
    while left:
        i = left[argworst(v[left], largest, rtol)]
        out.append(i)
        left.remove(i)
    return out
