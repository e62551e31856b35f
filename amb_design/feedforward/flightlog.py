"""Flight logs as CSV files: :func:`telemetry_from_csv` and :func:`telemetry_to_csv`.

Format (the header names every column and its unit, as the maneuver CSV of
:func:`amb_design.maneuver.profile_from_csv`; columns in any order; ``#`` comment lines and
blank lines skipped; UTF-8 with or without a byte-order mark)::

    # flight 2031-04-02, maneuver A about x, flown at lambda = 1
    t_s, gyro_x_rad_s, gyro_y_rad_s, speed_rpm, i_xu_A, i_xd_A, i_yu_A, i_yd_A
    0.000, 0.0, 0.0, 3000.0, 0.0012, -0.0008, 0.0003, 0.0001
    ...

==================  =================================  ==========================
quantity            column names                       units (suffix)
==================  =================================  ==========================
time                ``t_<u>`` or ``time_<u>``          ``s``, ``ms``
gyro rates          ``gyro_x_<u>``, ``gyro_y_<u>``     ``rad_s``, ``deg_s``
rotor speed         ``speed_<u>`` (or the argument)    ``rad_s``, ``rpm``
control currents    ``i_xu_<u>`` ... ``i_yd_<u>``      ``A``, ``mA``
displacements       ``disp_xu_<u>`` ... ``disp_yd_<u>``  ``m``, ``mm``, ``um``
==================  =================================  ==========================

The gyro columns are the samples the compensator read; the speed is the estimate the
compensator used. The currents (all four, without the bias) and/or the displacements (all
four, at the sensor or the bearing planes) are the measured signals. What was flown (lambda
or the gain per channel) is not in the file: the caller says it. Time must be uniform (the
:class:`~amb_design.feedforward.Telemetry` checks: to 0.1 % of the step) and the log must
start at rest. Errors name the file, the true line number and the column; the file is
bounded (64 MiB, one million rows) before anything large is allocated.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Mapping

import numpy as np

from ..design import CHANNELS, RPM
from ..errors import InputError
from .identify import Telemetry

__all__ = ["MAX_LOG_DURATION", "telemetry_from_csv", "telemetry_to_csv"]

#: Longest log read (s): one day.
MAX_LOG_DURATION = 86400.0

_UNITS = {
    "time": {"s": 1.0, "ms": 1e-3},
    "gyro": {"rad_s": 1.0, "deg_s": math.pi / 180.0},
    "speed": {"rad_s": 1.0, "rpm": RPM},
    "current": {"a": 1.0, "ma": 1e-3},
    "displacement": {"m": 1.0, "mm": 1e-3, "um": 1e-6},
}
_PATTERNS = [
    ("time", None, re.compile(r"^(?:t|time)_(.+)$")),
    ("gyro", "x", re.compile(r"^gyro_x_(.+)$")),
    ("gyro", "y", re.compile(r"^gyro_y_(.+)$")),
    ("speed", None, re.compile(r"^speed_(.+)$")),
    *(("current", c, re.compile(rf"^i_{c}_(.+)$")) for c in CHANNELS),
    *(("displacement", c, re.compile(rf"^disp_{c}_(.+)$")) for c in CHANNELS),
]


def _parse_header(cells: list[str], where: str) -> dict:
    """Column index and unit scale per (quantity, channel)."""
    cols: dict = {}
    for j, raw in enumerate(cells):
        name = raw.strip().lower()
        for q, ch, pat in _PATTERNS:
            m = pat.match(name)
            if m is None:
                continue
            unit = m.group(1)
            if unit not in _UNITS[q]:
                raise InputError(
                    f"{where}, column {raw.strip()!r}",
                    f"unknown unit {unit!r} for {q}; expected one of {sorted(_UNITS[q])}",
                )
            if (q, ch) in cols:
                raise InputError(f"{where}, column {raw.strip()!r}", "given twice")
            cols[(q, ch)] = (j, _UNITS[q][unit])
            break
        else:
            raise InputError(
                f"{where}, column {raw.strip()!r}",
                "unknown column; expected t_<s|ms>, gyro_x_<rad_s|deg_s>, gyro_y_..., "
                "speed_<rad_s|rpm>, i_<xu|xd|yu|yd>_<A|mA>, disp_<xu|xd|yu|yd>_<m|mm|um>",
            )
    for need in (("time", None), ("gyro", "x"), ("gyro", "y")):
        if need not in cols:
            q, ch = need
            raise InputError(where, f"no {q}{'' if ch is None else ' ' + ch} column")
    for q in ("current", "displacement"):
        have = [c for c in CHANNELS if (q, c) in cols]
        if have and len(have) < 4:
            miss = [c for c in CHANNELS if c not in have]
            raise InputError(where, f"{q} columns for {miss} missing (all four or none)")
    if not any((q, CHANNELS[0]) in cols for q in ("current", "displacement")):
        raise InputError(where, "no measured signal: expected i_* (current) or disp_* columns")
    return cols


def telemetry_from_csv(
    path: str | os.PathLike,
    *,
    lam: float | None = None,
    gains: Mapping[str, float] | None = None,
    speed: float | None = None,
    displacement_at: str = "sensor",
    name: str | None = None,
) -> Telemetry:
    """Read a logged maneuver from a CSV file (format in the module docstring).

    Parameters
    ----------
    path : path-like
    lam : float, optional
        The lambda flown; or ``gains``, the gain per channel flown (exactly one).
    gains : mapping, optional
    speed : float, optional
        The rotor speed estimate (rad/s), when the file has no ``speed_*`` column.
    displacement_at : {"sensor", "bearing"}
        Where the ``disp_*`` columns were measured.
    name : str, optional
        Label; the file's name by default.

    Returns
    -------
    Telemetry

    Raises
    ------
    InputError
        Unknown or duplicated columns or units, a missing time, gyro or speed, fewer than four
        current or displacement columns, non-numeric or non-finite cells (naming line and
        column), times outside [0, 1 day], a file over 64 MiB or one million rows, bytes that
        are not UTF-8; and what :class:`Telemetry` refuses (non-uniform time, units out of
        range, both or neither of lam and gains).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> f = pathlib.Path(tempfile.mkdtemp()) / "log.csv"
    >>> _ = f.write_text(
    ...     "t_ms,gyro_x_deg_s,gyro_y_deg_s,speed_rpm,i_xu_mA,i_xd_mA,i_yu_mA,i_yd_mA\\n"
    ...     "0,0,0,3000,0,0,0,0\\n1,0,0,3000,1,-1,0,0\\n2,0.5,0,3000,2,-2,0,0\\n")
    >>> tel = telemetry_from_csv(f, lam=1.0)
    >>> tel.dt, round(float(tel.speed[0]), 2), tel.current[2].tolist()
    (0.001, 314.16, [0.002, -0.002, 0.0, 0.0])
    """
    from .._csv import read_numeric_csv

    path = os.fspath(path)
    parsed: dict = {}

    def on_header(cells, where):
        parsed["cols"] = _parse_header(cells, where)
        parsed["tcol"] = cells[parsed["cols"][("time", None)][0]].strip()

    def check_row(vals, where):
        j, s = parsed["cols"][("time", None)]
        t = vals[j] * s
        if not 0.0 <= t <= MAX_LOG_DURATION:
            raise InputError(
                f"{where}, column {parsed['tcol']!r}",
                f"time must be >= 0 and <= {MAX_LOG_DURATION:g} s; got {vals[j]:g}",
            )

    csvf = read_numeric_csv(path, on_header=on_header, check_row=check_row)
    cols = parsed["cols"]
    data = csvf.data

    def col(q, ch=None):
        j, s = cols[(q, ch)]
        return data[:, j] * s

    t = col("time")
    dtt = np.diff(t)
    if np.any(dtt <= 0):
        k = int(np.flatnonzero(dtt <= 0)[0]) + 1
        raise InputError(
            csvf.where(k, cols[("time", None)][0]),
            f"time must increase strictly; got {t[k]:g} s after {t[k - 1]:g} s",
        )
    if ("speed", None) in cols:
        if speed is not None:
            raise InputError("speed", "the file has a speed column; do not give speed too")
        sp = col("speed")
    elif speed is None:
        raise InputError(path, "no speed_<rad_s|rpm> column: give the rotor speed (speed=)")
    else:
        sp = float(speed)
    cur = (
        np.column_stack([col("current", c) for c in CHANNELS])
        if ("current", CHANNELS[0]) in cols
        else None
    )
    dis = (
        np.column_stack([col("displacement", c) for c in CHANNELS])
        if ("displacement", CHANNELS[0]) in cols
        else None
    )
    return Telemetry(
        t=t,
        gyro=np.column_stack([col("gyro", "x"), col("gyro", "y")]),
        speed=sp,
        current=cur,
        displacement=dis,
        lam=lam,
        gains=gains,
        displacement_at=displacement_at,
        name=os.path.basename(path) if name is None else name,
    )


def telemetry_to_csv(
    telemetry: Telemetry, path: str | os.PathLike, *, comment: str = "", overwrite: bool = False
):
    """Write a :class:`Telemetry` as a CSV file :func:`telemetry_from_csv` reads back (SI
    columns: ``t_s, gyro_x_rad_s, gyro_y_rad_s, speed_rad_s, i_*_A, disp_*_m``; 17
    significant digits, so the round trip is exact). Written whole (a temporary file renamed
    into place); an existing file is replaced only with ``overwrite``.

    Returns
    -------
    pathlib.Path
    """
    from .._output import write_atomic

    if not isinstance(telemetry, Telemetry):
        raise InputError("telemetry", f"expected a Telemetry; got {type(telemetry).__name__}")
    if os.path.lexists(path) and not overwrite:
        raise InputError("path", f"{os.fspath(path)!r} exists; not replaced (overwrite=True)")
    head = ["t_s", "gyro_x_rad_s", "gyro_y_rad_s", "speed_rad_s"]
    cols = [telemetry.t, telemetry.gyro[:, 0], telemetry.gyro[:, 1], telemetry.speed]
    if telemetry.current is not None:
        head += [f"i_{c}_A" for c in CHANNELS]
        cols += list(telemetry.current.T)
    if telemetry.displacement is not None:
        head += [f"disp_{c}_m" for c in CHANNELS]
        cols += list(telemetry.displacement.T)
    M = np.column_stack(cols)
    lines = [f"# {ln}" for ln in comment.splitlines()] if comment else []
    lines.append(",".join(head))
    lines += [",".join(f"{v:.17g}" for v in row) for row in M]
    return write_atomic(path, "\n".join(lines) + "\n")
