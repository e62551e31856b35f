"""Short reprs for result objects: one screen, no arrays.

A result's ``repr`` names its class and its fields; arrays show their shape (and range), long
dicts, lists and strings are cut, nested results show their own short repr on one line, and
the whole is at most :data:`MAX_LINES` lines. The full content stays in the fields,
``to_dict()`` and ``summary()``.
"""

from __future__ import annotations

import dataclasses
import math
import reprlib

import numpy as np

__all__ = [
    "MAX_LINES",
    "SUMMARY_DIGITS",
    "deprecated_alias",
    "round_sig",
    "rounded",
    "short_repr",
    "short_value",
]

#: Significant digits of the numbers a ``summary()`` returns (edge units, for people; the
#: fields keep the exact SI floats).
SUMMARY_DIGITS = 6

#: Lines a result's repr may take at most (one screen).
MAX_LINES = 20
_WIDTH = 96


def round_sig(x, digits: int = SUMMARY_DIGITS):
    """``x`` rounded to ``digits`` significant digits (non-finite and non-float values as they
    are): ``3000.0000000000005`` becomes ``3000.0``.

    Examples
    --------
    >>> round_sig(3000.0000000000005), round_sig(0.056412345678), round_sig(True)
    (3000.0, 0.0564123, True)
    """
    if x is None or isinstance(x, bool | int | str | np.bool_):
        return x
    try:
        f = float(x)
    except (TypeError, ValueError):
        return x
    if not math.isfinite(f) or f == 0.0:
        return f
    return float(f"{f:.{digits}g}")


def rounded(d: dict, digits: int = SUMMARY_DIGITS) -> dict:
    """A summary dict with its floats rounded by :func:`round_sig` (nested dicts and lists
    too)."""

    def r(v):
        if isinstance(v, dict):
            return {k: r(x) for k, x in v.items()}
        if isinstance(v, list | tuple):
            return type(v)(r(x) for x in v)
        return round_sig(v, digits)

    return r(d)


def short_value(v, depth: int = 0) -> str:
    """One-line summary of a field's value."""

    if isinstance(v, np.ndarray):
        if v.size == 0:
            return f"array(shape={v.shape})"
        desc = f"array(shape={v.shape}, dtype={v.dtype}"
        if np.issubdtype(v.dtype, np.number) and not np.iscomplexobj(v):
            fin = v[np.isfinite(v)] if np.issubdtype(v.dtype, np.floating) else v
            if fin.size:
                desc += f", {float(fin.min()):.4g}..{float(fin.max()):.4g}"
        return desc + ")"
    if dataclasses.is_dataclass(v) and not isinstance(v, type):
        return f"{type(v).__name__}(...)"
    if isinstance(v, float):
        return f"{v:.6g}" if math.isfinite(v) else repr(v)
    if isinstance(v, np.floating):
        return f"{float(v):.6g}"
    if isinstance(v, dict):
        if depth > 0 or len(v) > 6:
            keys = ", ".join(map(str, list(v)[:6])) + (", ..." if len(v) > 6 else "")
            return f"{{{len(v)} keys: {keys}}}"
        items = ", ".join(f"{k!r}: {short_value(x, depth + 1)}" for k, x in v.items())
        return "{" + items + "}"
    if isinstance(v, list | tuple):
        if len(v) > 6 or depth > 0:
            return f"<{type(v).__name__} of {len(v)}>"
        inner = ", ".join(short_value(x, depth + 1) for x in v)
        return f"({inner}{',' if len(v) == 1 else ''})" if isinstance(v, tuple) else f"[{inner}]"
    r = reprlib.Repr()
    r.maxstring, r.maxother = 60, 60
    return r.repr(v)


def _repr(self) -> str:
    lines = [f"{type(self).__name__}("]
    fields = [f for f in dataclasses.fields(self) if f.repr]
    for f in fields:
        s = short_value(getattr(self, f.name))
        line = f"    {f.name}={s},"
        if len(line) > _WIDTH:
            line = line[: _WIDTH - 4] + "...,"
        lines.append(line)
    if len(lines) > MAX_LINES - 1:
        cut = len(lines) - (MAX_LINES - 2)
        lines = [*lines[: MAX_LINES - 2], f"    ... ({cut} more fields)"]
    lines.append(")")
    return "\n".join(lines)


def deprecated_alias(new: str, old: str, unit: str):
    """A read-only property ``old`` returning ``self.<new>`` with a ``DeprecationWarning`` (a
    field renamed to carry its unit in its name)."""
    import warnings

    def get(self):
        warnings.warn(
            f"{type(self).__name__}.{old} is deprecated: use {new} (the same value, {unit})",
            DeprecationWarning,
            stacklevel=2,
        )
        return getattr(self, new)

    return property(get, doc=f"Deprecated: :attr:`{new}` ({unit}).")


def short_repr(cls):
    """Class decorator: give a dataclass the short repr (works on frozen dataclasses; put it
    above ``@dataclass``)."""
    cls.__repr__ = _repr
    return cls
