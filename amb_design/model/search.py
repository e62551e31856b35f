"""Grids and searches: the one frequency-grid policy, the speed grid, the root finder and the
peak refinement that every view uses.

Frequency-grid policy
    Log-spaced angular frequencies from 0.01 Hz to ``min(10 kHz, 0.999 * Nyquist)`` for a
    sampled design (Nyquist ``pi/Ts`` rad/s). The low end reaches below the integrator corner,
    where an AMB loop (open-loop unstable) has the phase crossover of its lower gain margin; the
    high end stays just inside the frequencies a sampled loop has. :func:`frequency_grid` gives
    the grid for arrays and plots (any number of points); :func:`search_grid` the grid on which
    every peak and crossing is *searched*: :data:`SEARCH_POINTS` policy points plus nine points
    across each lightly damped closed-loop mode at that speed (``omega_d + c |Re s|``, ``c`` in
    -3..3), so that no resonance falls between grid points. The search grid depends on the
    design and the speed only, never on the grid a caller plots on: every view (analysis,
    tuning, gates, report) finds the same numbers for the same design and speed.

Searches (grid seeded, refined on the exact response)
    :func:`refine_peaks` (two zooms of 65 points between the neighbours of a grid maximum) and
    :func:`illinois` (vectorized Illinois regula falsi on bracketed sign changes) are the only
    peak refinement and root finder of the package. They are *searches*: a peak narrower than
    the grid spacing away from any mode, or two crossings inside one grid interval, can be
    missed. The exact replacements (Hamiltonian eigenvalues for peaks and gain crossovers,
    generalized eigenvalues for crossing speeds) are to plug in at :func:`peak_search` and
    :func:`crossing_search`, the two calls every view goes through.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..design import Design
from ..errors import InputError

__all__ = [
    "F_HIGH_HZ",
    "F_LOW_HZ",
    "SEARCH_POINTS",
    "check_omega",
    "check_speeds",
    "crossing_search",
    "frequency_band",
    "frequency_grid",
    "illinois",
    "peak_search",
    "refine_peaks",
    "search_grid",
    "speed_grid",
]

F_LOW_HZ = 0.01
F_HIGH_HZ = 1e4
#: Fraction of the Nyquist frequency where a sampled design's grids end.
NYQUIST_FRACTION = 0.999
#: Policy points of every search grid (plus the points across each lightly damped mode).
SEARCH_POINTS = 400
MODE_OFFSETS = np.array([-3.0, -1.5, -0.75, -0.25, 0.0, 0.25, 0.75, 1.5, 3.0])
ZOOM_POINTS = 65


# --------------------------------------------------------------------------------------------
# grids
# --------------------------------------------------------------------------------------------
def frequency_band(design: Design) -> tuple[float, float]:
    """(lowest, highest) angular frequency (rad/s) of every frequency grid of ``design``.

    Examples
    --------
    >>> import amb_design as amb
    >>> d = amb.load_design()
    >>> [round(w / (2 * 3.141592653589793), 6) for w in frequency_band(d)]
    [0.01, 10000.0]
    >>> round(frequency_band(d.updated({"controller.Ts": 125e-6}))[1] / (2 * 3.141592653589793))
    3996
    """
    hi = 2 * np.pi * F_HIGH_HZ
    if design.controller.sampled:
        hi = min(hi, NYQUIST_FRACTION * np.pi / design.controller.Ts)
    return 2 * np.pi * F_LOW_HZ, float(hi)


def frequency_grid(design: Design, n: int = 2000) -> np.ndarray:
    """``n`` log-spaced angular frequencies (rad/s) over :func:`frequency_band`."""
    if not (isinstance(n, int | np.integer) and n >= 2):
        raise InputError("n", f"expected an integer >= 2 frequencies; got {n!r}")
    lo, hi = frequency_band(design)
    return np.logspace(np.log10(lo), np.log10(hi), int(n))


def speed_grid(design: Design, n: int = 50) -> np.ndarray:
    """``n`` equally spaced speeds (rad/s) over ``design.speed`` (both ends exact)."""
    if not (isinstance(n, int | np.integer) and n >= 1):
        raise InputError("n", f"expected an integer >= 1 speeds; got {n!r}")
    if n == 1:
        return np.array([float(design.speed.nominal)])
    return np.linspace(design.speed.min, design.speed.max, int(n))


def search_grid(design: Design, s: np.ndarray) -> np.ndarray:
    """Per-speed search grids (S, F) from the continuous-equivalent poles ``s`` (S, n) (rad/s).

    :data:`SEARCH_POINTS` policy points plus nine points across each lightly damped mode
    (``|Re s| < 0.5 |s|``) inside the band; sorted, padded with the band's top to
    ``SEARCH_POINTS + 9 * (n // 2)`` points.
    """
    s = np.atleast_2d(np.asarray(s, complex))
    S = s.shape[0]
    lo, hi = frequency_band(design)
    base = frequency_grid(design, SEARCH_POINTS)
    wd = np.abs(s.imag)
    sig = np.maximum(np.abs(s.real), 1e-3 * wd)
    light = (s.imag > 0) & (wd > lo) & (wd < hi) & (np.abs(s.real) < 0.5 * np.abs(s))
    pts = wd[:, :, None] + sig[:, :, None] * MODE_OFFSETS[None, None, :]
    pts = np.sort(np.where(light[:, :, None], pts, np.inf).reshape(S, -1), axis=1)
    # a fixed length (at most n/2 modes with Im s > 0): the grid of one speed does not depend
    # on which other speeds are searched with it
    pts = pts[:, : max(s.shape[1] // 2, 1) * MODE_OFFSETS.size]
    pts = np.clip(np.where(np.isfinite(pts), pts, hi), lo, hi)
    return np.sort(np.concatenate([np.broadcast_to(base, (S, base.size)), pts], axis=1), axis=1)


def check_speeds(speeds, field: str = "speeds") -> np.ndarray:
    """Validate a 1-D array of finite speeds (rad/s)."""
    arr = np.atleast_1d(np.asarray(speeds, dtype=float))
    if arr.ndim != 1 or arr.size == 0:
        raise InputError(field, f"expected a non-empty 1-D array of speeds (rad/s); got {speeds!r}")
    if not np.all(np.isfinite(arr)):
        raise InputError(field, f"speeds must be finite (rad/s); got {arr}")
    return arr


def check_omega(omega, design: Design, field: str = "freqs") -> np.ndarray:
    """Validate angular frequencies (rad/s): positive, increasing, at most Nyquist if sampled."""
    arr = np.atleast_1d(np.asarray(omega, dtype=float))
    if arr.ndim != 1 or arr.size < 2:
        raise InputError(field, f"expected a 1-D array of >= 2 frequencies (rad/s); got {omega!r}")
    if not (np.all(np.isfinite(arr)) and np.all(arr > 0) and np.all(np.diff(arr) > 0)):
        raise InputError(field, "frequencies must be finite, > 0 rad/s and increasing")
    Ts = design.controller.Ts
    if Ts > 0 and arr[-1] > np.pi / Ts * (1 + 1e-12):
        raise InputError(
            field,
            f"frequencies must be <= the Nyquist frequency pi/Ts = {np.pi / Ts:g} rad/s; got up "
            f"to {arr[-1]:g} rad/s (amb_design.model.frequency_grid ends at "
            f"{NYQUIST_FRACTION:g} of it)",
        )
    return arr


# --------------------------------------------------------------------------------------------
# root finder and peak refinement
# --------------------------------------------------------------------------------------------
def illinois(
    f: Callable, a, b, fa, fb, xtol: float = 1e-12, iters: int = 80, bracket: bool = False
):
    """Vectorized Illinois (modified regula falsi) on brackets ``[a, b]`` with ``fa*fb <= 0``.

    ``f`` maps an array of abscissae (one per bracket) to values. Converges superlinearly;
    stops when every bracket is below ``xtol`` relative or hits an exact zero. Returns the last
    iterate of each bracket, or with ``bracket=True`` the final brackets ``(a, b, fa, fb)``
    (``fa``, ``fb`` carry the signs of ``f`` at the ends, not always its values).

    Examples
    --------
    >>> import numpy as np
    >>> r = illinois(lambda x: x**2 - 2.0, np.array([1.0]), np.array([2.0]), [-1.0], [2.0])
    >>> bool(abs(r[0] - np.sqrt(2)) < 1e-12)
    True
    """
    a, b, fa, fb = (np.array(v, dtype=float) for v in (a, b, fa, fb))
    live = np.ones(b.shape, bool)
    for _ in range(iters):
        # a converged bracket is frozen: each bracket's iterates depend on it alone, so a crossing
        # found in a batch of many is the same to the last bit as found alone
        idx = np.flatnonzero(live)
        if not idx.size:
            break
        ai, bi, fai, fbi = a[idx], b[idx], fa[idx], fb[idx]
        with np.errstate(divide="ignore", invalid="ignore"):
            c = bi - fbi * (bi - ai) / (fbi - fai)
        lo, hi = np.minimum(ai, bi), np.maximum(ai, bi)
        c = np.where(np.isfinite(c) & (c > lo) & (c < hi), c, 0.5 * (ai + bi))
        full = np.array(b, dtype=float)
        full[idx] = c
        fc = np.asarray(f(full), dtype=float)[idx]
        same = np.signbit(fc) == np.signbit(fbi)
        a[idx] = np.where(same, ai, bi)
        fa[idx] = np.where(same, 0.5 * fai, fbi)
        b[idx], fb[idx] = c, fc
        live[idx] = ~((np.abs(c - a[idx]) <= xtol * np.abs(c)) | (fc == 0))
    return (a, b, fa, fb) if bracket else b


def refine_peaks(f: Callable, omega: np.ndarray, vals: np.ndarray):
    """Refine the maxima of sampled curves by two zooms of 65 points between grid neighbours.

    Parameters
    ----------
    f : callable
        ``f(w)`` evaluates all P curves at ``w`` of shape (P, Z).
    omega : ndarray (P, F)
        Grids (rad/s), increasing along each row.
    vals : ndarray (P, F)
        Curve values on the grids.

    Returns
    -------
    (peak (P,), omega_peak (P,))
    """
    omega = np.atleast_2d(omega)
    vals = np.atleast_2d(vals)
    P, F = vals.shape
    r = np.arange(P)
    i = np.argmax(vals, axis=1)
    best = vals[r, i].astype(float)
    wbest = omega[r, i].astype(float)
    lo = omega[r, np.maximum(i - 1, 0)]
    hi = omega[r, np.minimum(i + 1, F - 1)]
    t = np.linspace(0.0, 1.0, ZOOM_POINTS)
    for _ in range(2):
        w = np.exp(np.log(lo)[:, None] + np.log(hi / lo)[:, None] * t[None, :])
        m = f(w)
        k = np.argmax(m, axis=1)
        mk = m[r, k]
        better = mk > best
        best = np.where(better, mk, best)
        wbest = np.where(better, w[r, k], wbest)
        lo = w[r, np.maximum(k - 1, 0)]
        hi = w[r, np.minimum(k + 1, ZOOM_POINTS - 1)]
    return best, wbest


def peak_search(f: Callable, omega: np.ndarray, vals: np.ndarray):
    """The peak of each curve over frequency: grid maximum refined (:func:`refine_peaks`).

    The single entry point of every peak over frequency in the package; an exact
    (Hamiltonian-eigenvalue) routine replaces this search here.
    """
    return refine_peaks(f, omega, vals)


def crossing_search(make: Callable, omega: np.ndarray, g: np.ndarray, keep=None):
    """Frequencies where the real curves ``g`` (P, F) change sign on the grids ``omega`` (P, F),
    refined by :func:`illinois` on the exact curves.

    ``make(rows)`` returns the exact evaluator ``h(w)`` of curves ``rows`` (one abscissa per
    row); ``keep(rows, i)`` may drop brackets (grid interval ``i`` of curve ``rows``) before
    refining. Returns (rows (Q,), omega (Q,)): the curve index and frequency of each crossing.
    The single entry point of every crossing over frequency; an exact (Hamiltonian) routine
    replaces this search here.
    """
    rows, i = np.nonzero(np.signbit(g[:, :-1]) != np.signbit(g[:, 1:]))
    if keep is not None and rows.size:
        sel = keep(rows, i)
        rows, i = rows[sel], i[sel]
    if not rows.size:
        return rows, np.zeros(0)
    w = illinois(make(rows), omega[rows, i], omega[rows, i + 1], g[rows, i], g[rows, i + 1])
    return rows, w
