"""Limits a maneuver must respect: backup-bearing clearance zones and coil currents.

Displacement: the radial rotor displacement at each bearing plane, ``hypot(x_u, y_u)`` and
``hypot(x_d, y_d)``, against ISO 14839-2 style zone boundaries given as fractions of the
backup-bearing radial clearance (``design.limits.displacement_zones``, default 0.3/0.4/0.5),
and against the clearance itself (contact).

Current: each bearing channel is a differential pair of coils carrying ``i0 + i`` and
``i0 - i`` (bias ``i0`` plus/minus the control current ``i``). The peak coil current
``i0 + |i|`` must stay below ``design.bearings.max_current``; ``|i| > i0`` drives the opposite
coil's current below zero ("bias exhausted"): a real amplifier cannot, and the linearized force
law ``F = Ki*i + Kh*x`` stops holding there.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from .._repr import short_repr
from ..design import CHANNELS, Design
from ..model.ties import argworst

__all__ = ["LimitCrossing", "current_limit", "find_crossings"]


@short_repr
@dataclass(frozen=True)
class LimitCrossing:
    """One limit crossed during a run.

    Attributes
    ----------
    signal : str
        What crossed, e.g. ``"radial_u"`` (radial displacement at the upper bearing) or
        ``"coil_xu"`` (the worse coil of channel xu).
    limit : str
        Which limit, e.g. ``"zone B/C (0.4 x clearance)"``, ``"max coil current"``,
        ``"coil current below zero (bias exhausted)"``.
    threshold : float
        The limit's value (m or A).
    unit : str
        ``"m"`` or ``"A"``.
    first_time : float
        First time the limit is exceeded (s).
    peak : float
        Largest value reached (m or A; for "below zero" the most negative coil current).
    peak_time : float
        Its time (s).
    excess : float
        By how much the peak passes the limit (m or A, > 0).
    time_above : float
        Total time spent beyond the limit (s).
    """

    signal: str
    limit: str
    threshold: float
    unit: str
    first_time: float
    peak: float
    peak_time: float
    excess: float
    time_above: float

    def to_dict(self) -> dict:
        """JSON-ready dict."""
        return {
            k: (float(v) if isinstance(v, (float, np.floating)) else v)
            for k, v in asdict(self).items()
        }

    def __str__(self) -> str:
        if self.unit == "m":
            f = 1e6
            u = "um"
        else:
            f, u = 1.0, "A"
        return (
            f"{self.signal} crosses {self.limit} ({self.threshold * f:.4g} {u}) at "
            f"{self.first_time:.4f} s; peak {self.peak * f:.4g} {u} at {self.peak_time:.4f} s "
            f"(by {self.excess * f:.4g} {u}; {self.time_above:.4g} s beyond)"
        )


def current_limit(design: Design) -> float:
    """Largest control current magnitude (A) that keeps both coils of a pair in [0, max_current].

    ``min(i0, max_current - i0)`` for bias ``i0``.
    """
    b = design.bearings
    return float(min(b.bias_current, b.max_current - b.bias_current))


def _crossing(t, v, threshold, signal, limit, unit, below=False) -> LimitCrossing | None:
    over = v < threshold if below else v > threshold
    if not np.any(over):
        return None
    k0 = int(np.argmax(over))
    kp = argworst(v, largest=not below)
    h = float(t[1] - t[0]) if t.size > 1 else 0.0
    return LimitCrossing(
        signal,
        limit,
        float(threshold),
        unit,
        float(t[k0]),
        float(v[kp]),
        float(t[kp]),
        float(abs(v[kp] - threshold)),
        float(np.count_nonzero(over) * h),
    )


def find_crossings(design: Design, t, bearing, control_current) -> tuple[LimitCrossing, ...]:
    """All limit crossings of a run.

    Parameters
    ----------
    design : Design
    t : (N,) ndarray
        Time (s).
    bearing : (N, 4) ndarray
        Bearing displacements xu, xd, yu, yd (m).
    control_current : (N, 4) ndarray
        Control currents per channel (A), without bias.

    Returns
    -------
    tuple of LimitCrossing
    """
    t = np.asarray(t, float)
    c = design.bearings.clearance
    zones = design.limits.displacement_zones
    radial = {
        "radial_u": np.hypot(bearing[:, 0], bearing[:, 2]),
        "radial_d": np.hypot(bearing[:, 1], bearing[:, 3]),
    }
    out = []
    names = [*(f"zone {a}/{b}" for a, b in ("AB", "BC", "CD"))]
    for sig, v in radial.items():
        for nm, frac in zip(names, zones, strict=True):
            x = _crossing(t, v, frac * c, sig, f"{nm} ({frac:g} x clearance)", "m")
            if x:
                out.append(x)
        x = _crossing(t, v, c, sig, "backup-bearing clearance (contact)", "m")
        if x:
            out.append(x)
    i0 = design.bearings.bias_current
    imax = design.bearings.max_current
    for j, ch in enumerate(CHANNELS):
        a = np.abs(control_current[:, j])
        x = _crossing(t, i0 + a, imax, f"coil_{ch}", "max coil current", "A")
        if x:
            out.append(x)
        x = _crossing(
            t,
            i0 - a,
            0.0,
            f"coil_{ch}",
            "coil current below zero (bias exhausted)",
            "A",
            below=True,
        )
        if x:
            out.append(x)
    return tuple(out)
