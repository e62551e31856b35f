"""Base-motion profiles: the seed's maneuvers A and B, general trapezoidal rate profiles, CSV.

A profile is a body-rate history of the base about x and y (rad/s), *piecewise linear* between
breakpoints. Its angular acceleration is the exact derivative (piecewise constant, right-
continuous at breakpoints) and its attitude angle the exact integral (piecewise quadratic), so
rate, acceleration and angle are always consistent.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field

import numpy as np

from .._repr import short_repr
from ..errors import InputError

__all__ = [
    "RateProfile",
    "centripetal_acceleration",
    "maneuver_A",
    "maneuver_B",
    "profile_from_csv",
    "rate_profile",
]

_AXES = ("x", "y", "both")


@short_repr
@dataclass(frozen=True)
class RateProfile:
    """A piecewise-linear base-rate history about x and y.

    Attributes
    ----------
    times : (K,) ndarray
        Strictly increasing breakpoint times (s), ``times[0] >= 0``. Before the first breakpoint
        the rate is ``rates[0]``; after the last, ``rates[-1]``.
    rates : (K, 2) ndarray
        Body rates (thetadot_x, thetadot_y) at the breakpoints (rad/s).
    name : str
        Label, e.g. ``"A (x)"``.
    method : str
        How the profile was made (states the resampling of CSV input).
    """

    times: np.ndarray
    rates: np.ndarray
    name: str = ""
    method: str = "piecewise-linear rate between breakpoints"
    _angles: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        t = np.asarray(self.times, float).ravel()
        r = np.asarray(self.rates, float).reshape(-1, 2)
        if t.size < 2 or r.shape[0] != t.size:
            raise InputError(
                "times",
                f"expected >= 2 breakpoints with one rate pair each; got "
                f"{t.size} times and {r.shape[0]} rate rows",
            )
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(r))):
            raise InputError("rates", "breakpoints must be finite")
        if np.any(np.diff(t) <= 0):
            k = int(np.flatnonzero(np.diff(t) <= 0)[0]) + 1
            raise InputError(
                "times", f"must increase strictly; t[{k}] = {t[k]} s <= t[{k - 1}] = {t[k - 1]} s"
            )
        t.setflags(write=False)
        r.setflags(write=False)
        object.__setattr__(self, "times", t)
        object.__setattr__(self, "rates", r)
        # angle at breakpoints (trapezoid = exact for piecewise-linear rate)
        ang = np.zeros_like(r)
        ang[1:] = np.cumsum(0.5 * (r[1:] + r[:-1]) * np.diff(t)[:, None], axis=0)
        ang += r[0] * t[0]  # constant rate before the first breakpoint, from t = 0
        ang.setflags(write=False)
        object.__setattr__(self, "_angles", ang)

    # ---- evaluation ----------------------------------------------------------------------
    @property
    def breakpoints(self) -> np.ndarray:
        """Breakpoint times (s)."""
        return self.times

    @property
    def duration(self) -> float:
        """Time of the last breakpoint (s): the maneuver is over."""
        return float(self.times[-1])

    @property
    def slopes(self) -> np.ndarray:
        """(K-1, 2) angular accelerations on each segment (rad/s^2)."""
        return np.diff(self.rates, axis=0) / np.diff(self.times)[:, None]

    def rate(self, t) -> np.ndarray:
        """Body rates (N, 2) at times ``t`` (s), rad/s."""
        t = np.atleast_1d(np.asarray(t, float))
        return np.column_stack([np.interp(t, self.times, self.rates[:, j]) for j in (0, 1)])

    def accel(self, t) -> np.ndarray:
        """Angular accelerations (N, 2) at ``t`` (rad/s^2): the right derivative of the rate."""
        t = np.atleast_1d(np.asarray(t, float))
        k = np.searchsorted(self.times, t, side="right") - 1
        inside = (k >= 0) & (k < self.times.size - 1)
        out = np.zeros((t.size, 2))
        out[inside] = self.slopes[k[inside]]
        return out

    def angle(self, t) -> np.ndarray:
        """Attitude angles (N, 2) at ``t`` (rad), the exact integral of the rate from t = 0."""
        t = np.atleast_1d(np.asarray(t, float))
        tb, rb, ab = self.times, self.rates, self._angles
        k = np.clip(np.searchsorted(tb, t, side="right") - 1, 0, tb.size - 1)
        dt = t - tb[k]
        a = np.where((k < tb.size - 1)[:, None], self.accel(t), 0.0)
        before = t < tb[0]
        out = ab[k] + rb[k] * dt[:, None] + 0.5 * a * dt[:, None] ** 2
        out[before] = rb[0] * t[before, None]
        return out

    def scaled(self, factor: float) -> RateProfile:
        """The same profile with every rate (and so acceleration and angle) times ``factor``."""
        return RateProfile(
            self.times, self.rates * float(factor), f"{self.name} x{factor:g}", self.method
        )

    def __add__(self, other: RateProfile) -> RateProfile:
        """Superpose two profiles (union of breakpoints)."""
        t = np.union1d(self.times, other.times)
        return RateProfile(
            t, self.rate(t) + other.rate(t), f"{self.name}+{other.name}", self.method
        )

    # ---- output --------------------------------------------------------------------------
    def to_dict(self) -> dict:
        """JSON-ready dict (SI)."""
        return {
            "name": self.name,
            "method": self.method,
            "times_s": [float(v) for v in self.times],
            "rate_x_rad_s": [float(v) for v in self.rates[:, 0]],
            "rate_y_rad_s": [float(v) for v in self.rates[:, 1]],
            "duration_s": self.duration,
        }

    def plot(self, ax=None):
        """Rate, acceleration and angle about x and y. Returns the Figure.

        ``ax`` may be one Axes (rates only) or a sequence of three Axes.
        """
        import matplotlib.pyplot as plt

        if ax is None:
            fig, axes = plt.subplots(3, 1, sharex=True, figsize=(7, 6))
        elif np.ndim(ax) == 0:
            axes = [ax]
            fig = ax.figure
        else:
            axes = list(ax)
            fig = axes[0].figure
        t = np.linspace(0.0, self.duration * 1.1 + 1e-9, 2000)
        t = np.union1d(t, self.times)
        lab = ("x", "y")
        for j in (0, 1):
            axes[0].plot(t, np.degrees(self.rate(t)[:, j]), label=f"rate {lab[j]}")
        axes[0].set_ylabel("rate (deg/s)")
        axes[0].legend(loc="best")
        if len(axes) > 1:
            for j in (0, 1):
                axes[1].step(t, np.degrees(self.accel(t)[:, j]), where="post")
            axes[1].set_ylabel("accel (deg/s$^2$)")
        if len(axes) > 2:
            for j in (0, 1):
                axes[2].plot(t, np.degrees(self.angle(t)[:, j]))
            axes[2].set_ylabel("angle (deg)")
        axes[-1].set_xlabel("time (s)")
        axes[0].set_title(f"maneuver {self.name}")
        return fig

    def _repr_html_(self) -> str:
        peak = np.max(np.abs(self.rates), axis=0)
        amax = np.max(np.abs(self.slopes), axis=0)
        return (
            f"<b>RateProfile {self.name}</b>: duration {self.duration:.3f} s, "
            f"peak rate x/y {peak[0]:.4g}/{peak[1]:.4g} rad/s, "
            f"peak accel x/y {amax[0]:.4g}/{amax[1]:.4g} rad/s^2"
        )


def _axis_weights(axis: str) -> np.ndarray:
    if axis not in _AXES:
        raise InputError("axis", f"expected one of {_AXES}; got {axis!r}")
    return {"x": np.array([1.0, 0.0]), "y": np.array([0.0, 1.0]), "both": np.array([1.0, 1.0])}[
        axis
    ]


def rate_profile(
    accel: float,
    peak_rate: float = 0.1,
    start: float = 4.0,
    reverse: float = 10.0,
    axis: str = "x",
    name: str = "",
) -> RateProfile:
    """The seed's maneuver shape (Section 4.1) with any acceleration and peak rate.

    Zero rate until ``start``; accelerate at ``accel`` to ``peak_rate``; hold; at ``reverse``
    accelerate at ``-accel`` to ``-peak_rate``; hold until the final deceleration at ``accel``
    ends at zero rate *and* zero angle.

    Parameters
    ----------
    accel : float
        Magnitude of the angular acceleration (rad/s^2), > 0.
    peak_rate : float
        Peak rate (rad/s), > 0.
    start : float
        Start of the first acceleration (s), >= 0.
    reverse : float
        Start of the reversal (s); must leave the first ramp complete (``reverse >= start +
        peak_rate/accel``).
    axis : {"x", "y", "both"}
        About which body axis; ``"both"`` applies the same profile about x and y.

    Returns
    -------
    RateProfile

    Notes
    -----
    With ramp time ``T = peak_rate/accel`` and first hold ``H = reverse - start - T``, the
    reversal (``2T``) adds no net angle, so a negative hold of the same length ``H`` followed by
    the final ramp ``T`` returns the angle exactly to zero. For maneuver A (0.1 rad/s^2,
    0.1 rad/s) the breakpoints are 4, 5, 10, 12, 17, 18 s, as the seed says.

    Examples
    --------
    >>> p = rate_profile(0.1, 0.1)
    >>> [float(v) for v in p.times]
    [0.0, 4.0, 5.0, 10.0, 12.0, 17.0, 18.0]
    >>> bool(abs(p.angle(18.0)[0, 0]) < 1e-12)
    True
    """
    for fld, v in (("accel", accel), ("peak_rate", peak_rate)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise InputError(fld, f"must be a finite number > 0; got {v!r}")
    if not (math.isfinite(start) and start >= 0):
        raise InputError("start", f"must be >= 0 s; got {start!r}")
    T = peak_rate / accel
    if not reverse >= start + T - 1e-12:
        raise InputError(
            "reverse",
            f"must be >= start + peak_rate/accel = {start + T:.6g} s; got {reverse!r}",
        )
    w = _axis_weights(axis)
    H = reverse - start - T
    # angle after first ramp+hold: peak*(T/2 + H); the reversal adds 0 net (antisymmetric ramp);
    # negative hold H2 and last ramp (-peak*T/2) must cancel: peak*(T/2 + H) - peak*(H2 + T/2) = 0
    H2 = H
    tb = [
        0.0,
        start,
        start + T,
        reverse,
        reverse + 2 * T,
        reverse + 2 * T + H2,
        reverse + 3 * T + H2,
    ]
    rb = [0.0, 0.0, peak_rate, peak_rate, -peak_rate, -peak_rate, 0.0]
    if start == 0.0:
        tb, rb = tb[1:], rb[1:]
    tb_arr, idx = np.unique(np.round(np.array(tb), 12), return_index=True)
    rates = np.array(rb)[idx][:, None] * w[None, :]
    return RateProfile(tb_arr, rates, name or f"a={accel:g} ({axis})")


def maneuver_A(axis: str = "x", **kw) -> RateProfile:
    """The seed's maneuver A: 0.1 rad/s^2 to 0.1 rad/s (see :func:`rate_profile`).

    Examples
    --------
    >>> maneuver_A().duration
    18.0
    """
    kw.setdefault("name", f"A ({axis})")
    return rate_profile(kw.pop("accel", 0.1), kw.pop("peak_rate", 0.1), axis=axis, **kw)


def maneuver_B(axis: str = "x", **kw) -> RateProfile:
    """The seed's maneuver B: 0.2 rad/s^2 to 0.1 rad/s (see :func:`rate_profile`).

    Examples
    --------
    >>> [float(v) for v in maneuver_B().times]
    [0.0, 4.0, 4.5, 10.0, 11.0, 16.5, 17.0]
    """
    kw.setdefault("name", f"B ({axis})")
    return rate_profile(kw.pop("accel", 0.2), kw.pop("peak_rate", 0.1), axis=axis, **kw)


def centripetal_acceleration(rates: np.ndarray, r) -> np.ndarray:
    """x, y components of ``thetadot x (thetadot x r)`` (m/s^2) for body rates about x and y.

    Parameters
    ----------
    rates : (N, 2) ndarray
        Body rates thetadot_x, thetadot_y (rad/s); the rate about z is taken as zero.
    r : sequence of 3 float
        Flywheel centre from the spacecraft centre of mass (m).

    Returns
    -------
    (N, 2) ndarray
        ``a_x = wy (wx ry - wy rx)``, ``a_y = -wx (wx ry - wy rx)``. The z component (axial)
        is not a bearing load of the radial model. An offset along z alone gives zero.

    Examples
    --------
    >>> centripetal_acceleration(np.array([[0.0, 1.0]]), (1.0, 0.0, 0.0)).tolist()
    [[-1.0, 0.0]]
    """
    rates = np.atleast_2d(np.asarray(rates, float))
    rx, ry, _ = (float(v) for v in r)
    wx, wy = rates[:, 0], rates[:, 1]
    vz = wx * ry - wy * rx
    return np.column_stack([wy * vz, -wx * vz])


# ---- CSV ---------------------------------------------------------------------------------
_TIME_UNITS = {"s": 1.0, "ms": 1e-3}
_RATE_UNITS = {"rad_s": 1.0, "deg_s": math.pi / 180.0, "rad/s": 1.0, "deg/s": math.pi / 180.0}
_ANGLE_UNITS = {"rad": 1.0, "deg": math.pi / 180.0}


def _parse_header(cols: list[str], path: str):
    names = [c.strip().lower() for c in cols]
    if len(names) != 3:
        raise InputError(
            f"{path} (header)",
            f"expected 3 columns (time, x, y), e.g. 'time_s, rate_x_rad_s, rate_y_rad_s' or "
            f"'time_s, angle_x_deg, angle_y_deg'; got {cols}",
        )
    tname = names[0]
    if not tname.startswith("time_"):
        raise InputError(f"{path}: column 1", f"expected 'time_<unit>'; got {cols[0]!r}")
    tu = tname[len("time_") :]
    if tu not in _TIME_UNITS:
        raise InputError(
            f"{path}: column {cols[0]!r}",
            f"unknown time unit {tu!r}; expected one of {sorted(_TIME_UNITS)}",
        )
    kinds = []
    scales = []
    for j, (nm, raw) in enumerate(zip(names[1:], cols[1:], strict=True), start=2):
        ax = "xy"[j - 2]
        for kind, units in (("rate", _RATE_UNITS), ("angle", _ANGLE_UNITS)):
            pre = f"{kind}_{ax}_"
            if nm.startswith(pre):
                u = nm[len(pre) :]
                if u not in units:
                    raise InputError(
                        f"{path}: column {raw!r}",
                        f"unknown unit {u!r} for {kind}; expected one of {sorted(units)}",
                    )
                kinds.append(kind)
                scales.append(units[u])
                break
        else:
            raise InputError(
                f"{path}: column {j}",
                f"expected 'rate_{ax}_<unit>' or 'angle_{ax}_<unit>'; got {raw!r}",
            )
    if kinds[0] != kinds[1]:
        raise InputError(f"{path}: header", f"mixed columns {cols[1:]}: give rates or angles")
    return _TIME_UNITS[tu], kinds[0], np.array(scales)


#: Longest history a CSV profile may hold (s): one hour; and most rows (samples).
MAX_CSV_DURATION = 3600.0
MAX_CSV_ROWS = 1_000_000


def profile_from_csv(path: str | os.PathLike, name: str | None = None) -> RateProfile:
    """Read a base-motion history from a CSV file.

    The header names the columns and their units: ``time_s`` (or ``time_ms``) and either
    ``rate_x_<u>, rate_y_<u>`` with ``<u>`` in ``rad_s, deg_s`` or ``angle_x_<u>, angle_y_<u>``
    with ``<u>`` in ``rad, deg``. Lines starting with ``#`` are comments; blank lines are
    skipped. The file is UTF-8, with or without a byte-order mark. Error messages give the line
    number in the file (comments and blank lines counted).

    Bounds, checked while reading (before the history is stored): at most
    ``MAX_CSV_ROWS`` = 1 000 000 samples, times within [0, ``MAX_CSV_DURATION``] = 3600 s, a
    file of at most 64 MiB. (A maneuver run over the history holds at most
    ``amb_design.maneuver.response.MAX_SAMPLES`` output samples.)

    Resampling (stated in ``RateProfile.method``):

    * rates: linear between the file's samples (the file's times are the breakpoints); the
      acceleration is the exact derivative of that piecewise-linear rate.
    * angles: a not-a-knot cubic spline through the angles, differentiated at the file's times;
      the rate is linear between those times (so the profile's angle is the integral of that
      rate and differs from the spline by O(dt^3) per sample interval).

    Raises
    ------
    InputError
        Unknown or missing columns or units, bytes that are not UTF-8, non-numeric or
        non-finite values (naming line and column), a time outside [0, 3600] s, non-increasing
        time, more than 1 000 000 rows, fewer than 2 rows (4 for angles).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> f = pathlib.Path(tempfile.mkdtemp()) / "m.csv"
    >>> _ = f.write_text("time_s,rate_x_deg_s,rate_y_deg_s\\n0,0,0\\n1,5.7,0\\n2,0,0\\n")
    >>> p = profile_from_csv(f)
    >>> round(float(p.rate(1.0)[0, 0]), 4)
    0.0995
    """
    from .._csv import read_numeric_csv

    path = os.fspath(path)
    parsed: dict = {}

    def on_header(cells: list[str], where: str) -> None:
        parsed["units"] = _parse_header(cells, where)
        parsed["time_column"] = cells[0].strip()

    def check_row(vals: list[float], where: str) -> None:
        t = vals[0] * parsed["units"][0]
        if not 0.0 <= t <= MAX_CSV_DURATION:
            raise InputError(
                f"{where}, column {parsed['time_column']!r}",
                f"time must be >= 0 and <= {MAX_CSV_DURATION:g} s (the longest history read); "
                f"got {vals[0]:g}",
            )

    csvf = read_numeric_csv(
        path, 3, on_header=on_header, max_rows=MAX_CSV_ROWS, check_row=check_row
    )
    tscale, kind, scales = parsed["units"]
    arr = csvf.data
    nmin = 2 if kind == "rate" else 4
    if arr.shape[0] < nmin:
        raise InputError(
            path, f"expected at least {nmin} data rows for {kind}s; got {arr.shape[0]}"
        )
    t = arr[:, 0] * tscale
    dtt = np.diff(t)
    if np.any(dtt <= 0):
        k = int(np.flatnonzero(dtt <= 0)[0]) + 1
        raise InputError(
            csvf.where(k, 0),
            f"time must increase strictly; got {float(arr[k, 0]):g} after {float(arr[k - 1, 0]):g}",
        )
    vals = arr[:, 1:] * scales[None, :]
    label = name or os.path.splitext(os.path.basename(path))[0]
    if kind == "rate":
        return RateProfile(t, vals, label, "CSV rates, linear between the file's samples")
    from scipy.interpolate import CubicSpline

    cs = CubicSpline(t, vals, axis=0, bc_type="not-a-knot")
    rates = cs(t, 1)
    return RateProfile(
        t,
        rates,
        label,
        "CSV angles: not-a-knot cubic spline, differentiated at the file's samples; "
        "rate linear between samples",
    )
