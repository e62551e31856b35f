"""One check for every public entry that takes a rotor speed: rpm passed as rad/s.

Speeds are rad/s inside (SI). ``amb.closed_loop(d, speed=3000)`` meant 3000 rpm and runs at
3000 rad/s = 28 648 rpm without this check. :func:`warn_speed` warns (:class:`~amb_design.
errors.SpeedWarning`, a ``UserWarning``) when a speed is far above the design's range, and says
what the number would be in rpm; :func:`speed_checked` applies it to a function's ``speed`` or
``speeds`` argument once per call from the user (nested calls inside the package do not warn
again).

The rule: ``|speed| > SPEED_WARN_FACTOR * top``, ``top`` the design's largest ``|speed|``
(:attr:`design.speed.min`/``max``, at least 100 rpm so that a standstill design has a range).
A slip of rpm for rad/s multiplies the speed by 60/(2 pi) = 9.55, far past the factor 2; the
design's own ``max_rpm`` passed as rad/s always warns.
"""

from __future__ import annotations

import contextvars
import functools
import inspect
import math
import warnings

import numpy as np

from ..design import RPM, Design
from ..errors import SpeedWarning

__all__ = ["SPEED_WARN_FACTOR", "speed_checked", "warn_speed"]

#: A speed above this multiple of the design's top speed warns.
SPEED_WARN_FACTOR = 2.0
_inside = contextvars.ContextVar("amb_design_speed_checked", default=False)


def _top(design: Design) -> float:
    s = design.speed
    return float(max(abs(s.min), abs(s.max), 100 * RPM))


def warn_speed(design: Design, speed, field: str = "speed", stacklevel: int = 2) -> bool:
    """Warn (``SpeedWarning``) if ``speed`` (rad/s, a number or an array) is far above the
    design's range; returns True if it warned.

    Examples
    --------
    >>> import warnings
    >>> import amb_design as amb
    >>> d = amb.load_design()
    >>> with warnings.catch_warnings(record=True) as w:
    ...     warnings.simplefilter("always")
    ...     warn_speed(d, 3000.0)
    True
    >>> print(w[0].message)  # doctest: +NORMALIZE_WHITESPACE
    speed = 3000 rad/s (28648 rpm) is 7.2 times the top of seed_table1's speed range (4000 rpm);
    rpm passed as rad/s? For 3000 rpm pass 3000 * amb.RPM (speeds are rad/s)
    >>> warn_speed(d, 3000 * amb.RPM)
    False
    """
    if not isinstance(design, Design):
        return False
    try:
        arr = np.abs(np.asarray(speed, dtype=float)).ravel()
    except (TypeError, ValueError):
        return False  # the function's own validation names the bad value
    arr = arr[np.isfinite(arr)]
    if not arr.size:
        return False
    w = float(arr.max())
    top = _top(design)
    if w <= SPEED_WARN_FACTOR * top:
        return False
    msg = (
        f"{field} = {w:.6g} rad/s ({w / RPM:.0f} rpm) is {w / top:.2g} times the top of "
        f"{design.name}'s speed range ({top / RPM:.0f} rpm); rpm passed as rad/s? For "
        f"{w:.6g} rpm pass {w:.6g} * amb.RPM (speeds are rad/s)"
    )
    if math.isclose(w, design.speed.max_rpm, rel_tol=1e-9):
        msg += f"; {w:.6g} is the design's max_rpm"
    warnings.warn(msg, SpeedWarning, stacklevel=stacklevel + 1)
    return True


def speed_checked(*names: str):
    """Decorator: :func:`warn_speed` on the arguments ``names`` (default ``speed`` and
    ``speeds``) against the argument ``design``, once per outermost call."""
    names = names or ("speed", "speeds")

    def deco(fn):
        sig = inspect.signature(fn)

        @functools.wraps(fn)
        def wrapper(*args, **kwargs):
            if _inside.get():
                return fn(*args, **kwargs)
            try:
                bound = sig.bind_partial(*args, **kwargs).arguments
            except TypeError:
                bound = {}
            design = bound.get("design")
            for n in names:
                if bound.get(n) is not None:
                    warn_speed(design, bound[n], n, stacklevel=2)
            token = _inside.set(True)
            try:
                return fn(*args, **kwargs)
            finally:
                _inside.reset(token)

        return wrapper

    return deco
