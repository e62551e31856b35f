"""The value <-> design mapping of the tuning app: slider values of a design, a design from
values, and the tuned design written to TOML (what the report and the gates read)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path

from ..design import Design, load_design
from ..errors import InputError

__all__ = ["TUNING_KEYS", "tuned_design", "tuning_values", "write_tuned_design"]

#: Slider name -> dotted design key (file units) that :func:`tuned_design` sets.
TUNING_KEYS = {
    "kP": "controller.kP",
    "kI": "controller.kI",
    "kD": "controller.kD",
    "N": "controller.N",
    "speed_rpm": "speed.nominal_rpm",
    "lam": "feedforward.lambda",
    "notch": "notch.enable",
    "notch_gain": "notch.gain",
    "notch_fraction": "notch.fraction",
}
#: Values that are switches (0 or 1 in the value mapping, a boolean in the design).
_SWITCHES = ("notch",)


def tuning_values(design: Design) -> dict[str, float]:
    """The slider values of a design: kP, kI (1/s), kD (s), N (rad/s) of channel xu,
    speed_rpm (nominal, rpm), lam (feedforward lambda), and the speed-tracking notch: notch
    (1.0 enabled, 0.0 not), notch_gain (1/s), notch_fraction.

    Examples
    --------
    >>> import amb_design as amb
    >>> from amb_design.tuning import tuning_values
    >>> tuning_values(amb.load_design())["kD"]
    0.02
    """
    nan = float("nan")  # a user (ss, tf) controller has no PID gains
    g = design.controller.channels[0] if design.controller.channels else None
    return {
        "kP": float(g.kP) if g else nan,
        "kI": float(g.kI) if g else nan,
        "kD": float(g.kD) if g else nan,
        "N": float(g.N) if g else nan,
        "speed_rpm": float(design.speed.nominal_rpm),
        "lam": float(design.feedforward.lam),
        "notch": float(design.notch.enable),
        "notch_gain": float(design.notch.gain),
        "notch_fraction": float(design.notch.fraction),
    }


def _check_values(values: Mapping[str, float]) -> dict[str, float]:
    if not isinstance(values, Mapping):
        raise InputError("values", f"expected a mapping; got {type(values).__name__}")
    bad = [k for k in values if k not in TUNING_KEYS]
    if bad:
        raise InputError("values", f"unknown key {bad[0]!r}; expected among {list(TUNING_KEYS)}")
    out = {}
    for k, v in values.items():
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise InputError(f"values.{k}", f"expected a finite number; got {v!r}")
        out[k] = float(v)
    return out


def tuned_design(design: Design, values: Mapping[str, float]) -> Design:
    """``design`` with tuning values applied (shared PID gains, nominal speed, lambda).

    Parameters
    ----------
    design : Design
    values : mapping
        Any of ``kP``, ``kI`` (1/s), ``kD`` (s), ``N`` (rad/s), ``speed_rpm`` (rpm), ``lam``,
        ``notch`` (0 or 1), ``notch_gain`` (1/s), ``notch_fraction``.
        The gains set every channel's shared gain (``controller.kP`` ...); per-channel
        overrides in the design file, if any, still win.

    Returns
    -------
    Design
        Re-validated by :meth:`Design.updated` (a bad value raises ``DesignError``).
    """
    vals = _check_values(values)
    ctrl = design.controller
    for k in ("kP", "kI", "kD", "N"):
        if k not in vals:
            continue
        if ctrl.type != "pid":
            raise InputError(
                f"values.{k}",
                f"a PID gain; the design's controller is a user {ctrl.type!r} system "
                "(controller.type), which has none",
            )
        if ctrl.schedule is not None and ctrl.schedule.has(k):
            raise InputError(
                f"values.{k}",
                f"the design schedules {k} over speed (controller.schedule.{k}), which "
                "replaces the constant gain; change the schedule instead",
            )
    for k in _SWITCHES:
        if k in vals:
            if vals[k] not in (0.0, 1.0):
                raise InputError(f"values.{k}", f"expected 0 or 1 (off or on); got {vals[k]!r}")
            vals[k] = bool(vals[k])
    return design.updated({TUNING_KEYS[k]: v for k, v in vals.items()})


def write_tuned_design(design: Design, path) -> Path:
    """Write ``design`` to a TOML file and check that it loads back equal.

    The file is what ``python -m amb_design.report --design FILE`` and
    ``python -m amb_design.gates --design FILE`` read.

    Returns
    -------
    pathlib.Path
    """
    from .._output import write_owned
    from ..design import design_text

    # a button click must not replace the user's own file: only one amb_design wrote
    # (its first line the '# written by amb_design' header) or a new one
    p = write_owned(
        path, design_text(design), "path", lambda b: b.startswith(b"# written by amb_design")
    )
    back = load_design(p)
    if back != design:  # pragma: no cover - dump_design guarantees a round trip
        raise InputError("path", f"{p} does not load back to the same design")
    return p
