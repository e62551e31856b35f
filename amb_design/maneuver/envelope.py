"""How agile may the spacecraft be? The maneuver envelope over rotor speed.

For each rotor speed, the largest peak base rate (at a fixed angular acceleration) or the largest
angular acceleration (at a fixed peak rate) of the seed-shaped maneuver that keeps the radial
bearing displacement and the coil currents inside their limits.

Method: exact superposition of linear responses. The seed-shaped maneuver (ramp of the rate to
``w`` in ``T``, hold, reversal to ``-w`` in ``2T``, hold, ramp back to zero in ``T``) has a
piecewise-constant acceleration, so it is the sum of six shifted acceleration steps of size
``+-a = +-w/T``:

    a(t) = a [u(t) - u(t-T) - u(t-T-H) + u(t-3T-H) + u(t-3T-2H) - u(t-4T-2H)]

(``H`` the hold). For the linear closed loop the response is the same sum of shifted copies of
one *basis* response per axis, ``S(t)``: the response of the bearing displacements and control
currents to a unit acceleration step (rate ``t``, acceleration 1 from ``t = 0``). ``S`` is
simulated once per speed and axis with the engine's modal recurrence
(:func:`amb_design.model.simulate_lti`: rate FOH, acceleration ZOH, both exact for these
inputs; a sampled design runs its own discrete loop with the rate held at its mean over each
period, as :func:`~amb_design.maneuver.simulate` does), long enough for the longest maneuver the
search visits. Every candidate rate (or acceleration) then gets its peaks from a weighted sum of
six shifted copies of ``S`` (no new simulation), and the limit is found by a bracketing root
finder (Illinois, :func:`amb_design.model.illinois`) on those exact peaks. A combined maneuver
(``"both"``) uses ``S_x + S_y``.

What is exact and what is rounded: the shifts are whole grid steps, so the ramp time is rounded
to the grid (``T = M dt``; the peak rate ``w`` is kept, the acceleration becomes ``w / (M dt)``,
a relative change ``<= dt / (2T)``), the hold to the nearest grid step; the peaks are those at
the grid points (the default step puts 40 samples in a period of the fastest lightly damped
mode, :func:`~amb_design.maneuver.default_dt`). At those grid points the peaks are what
:func:`~amb_design.maneuver.simulate` gives for the same maneuver, to rounding
(``tests/test_maneuver_envelope.py`` compares them).

Where it is not linear: the limits themselves. The peak responses scale linearly with the rate
at fixed ramp time, but the allowed rate depends on the ramp time through the dynamics, hence
the search. The current limit is affine in the control current (coil = bias +- control); with
``min(i0, max_current - i0)`` it becomes a bound on the control current magnitude. Past that
bound a real amplifier saturates (``simulate(..., nonlinear=True)``) and nothing here applies.
The centripetal input of a pivot offset (``base.pivot_offset``) is quadratic in the rate and is
not part of the envelope (the method string says so when the design has one).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .._repr import short_repr
from ..design import CHANNELS, RPM, Design
from ..errors import InputError, SolverFailure
from ..model import TIE_RTOL, closed_loop_family, illinois, simulate_lti, speed_checked
from ..model.propagate import accel_step_response
from .limits import current_limit
from .profiles import maneuver_A, maneuver_B
from .response import default_dt, simulate

__all__ = ["ManeuverEnvelope", "envelope_speeds", "maneuver_envelope", "maneuver_peaks"]

_KINDS = ("rate", "accel")
_AX = ("x", "y", "both")
#: The six acceleration steps of the seed-shaped maneuver: offset (in ramp lengths M and holds K)
#: and sign. Ramp up over M, hold K, reversal over 2M, hold K, ramp back over M.
_STEPS = ((0, 0, 1.0), (1, 0, -1.0), (1, 1, -1.0), (3, 1, 1.0), (3, 2, 1.0), (4, 2, -1.0))
#: Longest ramp the search visits (s): ramps up to 10 s (kind "rate": the default cap).
T_MAX = 10.0
#: Length of the run after the maneuver ends (s), as :func:`~amb_design.maneuver.simulate`.
TAIL = 4.0


@short_repr
@dataclass(frozen=True)
class ManeuverEnvelope:
    """Allowed maneuver amplitude per rotor speed and axis.

    Attributes
    ----------
    speeds : (S,) ndarray
        Rotor speeds (rad/s).
    kind : str
        ``"rate"``: allowed peak rate (rad/s) at the fixed acceleration ``accel``;
        ``"accel"``: allowed acceleration (rad/s^2) at the fixed peak rate ``peak_rate``.
    axes : tuple of str
    allowed : dict of str to (S,) ndarray
        Per axis, the allowed value (rad/s or rad/s^2). ``inf`` where no limit is reached up to
        the search cap (``cap``).
    limiting : dict of str to list of str
        Per axis and speed, which limit binds (``"displacement"`` or ``"current"``), or
        ``"cap"``: no limit is reached up to the search cap (the allowed value is above it).
    accel, peak_rate : float
        The fixed acceleration (rad/s^2, kind "rate") or peak rate (rad/s, kind "accel") of the
        maneuver.
    displacement_limit, current_limit : float
        Radial displacement (m) and control-current magnitude (A) allowed.
    cap : float
        Upper end of the search (rad/s or rad/s^2).
    nominal_speed : float
        The design's nominal speed (rad/s).
    at_nominal : dict of str to float
        The allowed value at the nominal speed, per axis (computed there exactly).
    method : str
    n_runs : int
        Basis simulations run (one per speed and axis x/y, plus any lengthening).
    n_evaluations : int
        Candidate maneuvers whose peaks were evaluated (each a weighted sum, no simulation).
    """

    speeds: np.ndarray
    kind: str
    axes: tuple[str, ...]
    allowed: dict
    limiting: dict
    accel: float
    peak_rate: float
    displacement_limit: float
    current_limit: float
    cap: float
    nominal_speed: float
    at_nominal: dict
    method: str
    n_runs: int = 0
    n_evaluations: int = 0

    @property
    def unit(self) -> str:
        """Unit of the allowed values."""
        return "rad/s" if self.kind == "rate" else "rad/s^2"

    def to_dict(self) -> dict:
        """JSON-ready dict (SI; speeds also in rpm)."""

        def f(v):
            return None if not math.isfinite(v) else float(v)

        return {
            "kind": self.kind,
            "unit": self.unit,
            "speeds_rpm": [float(s / RPM) for s in self.speeds],
            "allowed": {a: [f(v) for v in self.allowed[a]] for a in self.axes},
            "limiting": {a: list(self.limiting[a]) for a in self.axes},
            "accel_rad_s2": self.accel,
            "peak_rate_rad_s": self.peak_rate,
            "displacement_limit_m": self.displacement_limit,
            "current_limit_a": self.current_limit,
            "cap": self.cap,
            "cap_unit": self.unit,
            "nominal_speed_rpm": self.nominal_speed / RPM,
            "at_nominal": {a: f(v) for a, v in self.at_nominal.items()},
            "method": self.method,
        }

    def plot(self, ax=None, deg: bool = False):
        """Allowed peak rate (or acceleration) vs rotor speed (rpm), log scale.

        Parameters
        ----------
        ax : matplotlib Axes, optional
        deg : bool
            Plot in deg/s (deg/s^2) instead of rad/s (rad/s^2).

        Speeds where no limit is reached up to the search cap are drawn as open triangles at
        the cap, labelled so; the marker says which limit binds (circle: current, square:
        displacement).
        """
        import matplotlib.pyplot as plt
        from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

        from .._plot import COINCIDE_RTOL, LINESTYLES, fix_margins, legend_right

        own = ax is None
        fig = plt.figure(figsize=(8.5, 4.2)) if own else ax.figure
        ax = fig.add_subplot(111) if own else ax
        rpm = self.speeds / RPM
        k = math.degrees(1.0) if deg else 1.0
        unit = ("deg/s" if deg else "rad/s") + ("" if self.kind == "rate" else "²")
        cap_drawn = False
        # axes whose envelopes coincide (same limits reached, rates equal within
        # COINCIDE_RTOL) are drawn once, labelled "about x = about both"
        groups: list[list[str]] = []
        for a in self.axes:
            va = np.asarray(self.allowed[a], float)
            for g in groups:
                vb = np.asarray(self.allowed[g[0]], float)
                same_fin = np.array_equal(np.isfinite(va), np.isfinite(vb))
                fa = np.isfinite(va)
                if (
                    same_fin
                    and list(self.limiting[a]) == list(self.limiting[g[0]])
                    and np.all(np.abs(va[fa] - vb[fa]) <= COINCIDE_RTOL * np.abs(vb[fa]))
                ):
                    g.append(a)
                    break
            else:
                groups.append([a])
        first = np.asarray(self.allowed[groups[0][0]], float)
        for n, g in enumerate(groups):
            a = g[0]
            col = f"C{n}"
            v = np.asarray(self.allowed[a], float)
            fin = np.isfinite(v)
            label = " = ".join(f"about {b}" for b in g)
            both = fin & np.isfinite(first)
            if n and both.any():  # near but not equal: say how near (the curves overlap)
                rel = float(np.max(np.abs(v[both] - first[both]) / np.abs(first[both])))
                if rel < 0.01:
                    label += f"\n(within {100 * rel:.2g} % of about {groups[0][0]})"
            ax.plot(
                rpm[fin],
                k * v[fin],
                color=col,
                lw=1.2,
                ls=LINESTYLES[n % 4],
                label=label,
            )
            lim = np.array(self.limiting[a], dtype=object)
            for why, mk in (("current", "o"), ("displacement", "s")):
                sel = fin & (lim == why)
                if sel.any():
                    ax.plot(rpm[sel], k * v[sel], mk, color=col, ms=4, ls="none")
            if (~fin).any():
                lab = f"no limit up to the search cap ({k * self.cap:.3g} {unit})"
                ax.plot(
                    rpm[~fin],
                    np.full(int((~fin).sum()), k * self.cap),
                    "^",
                    mfc="none",
                    color=col,
                    ms=6,
                    ls="none",
                    label=None if cap_drawn else lab,
                )
                cap_drawn = True
        ax.axvline(self.nominal_speed / RPM, color="grey", ls=":", lw=0.8, label="nominal speed")
        seen = {w for a in self.axes for w in self.limiting[a]}
        for why, mk in (("current", "o"), ("displacement", "s")):
            if why in seen:
                ax.plot([], [], "k" + mk, ms=4, ls="none", label=f"limited by the {why}")
        ax.set_xlabel("rotor speed (rpm)")
        name = "peak base rate" if self.kind == "rate" else "base acceleration"
        ax.set_ylabel(f"allowed {name} ({unit})")
        if self.kind == "rate":
            fixed = f"at acceleration {k * self.accel:.3g} {'deg/s²' if deg else 'rad/s²'}"
        else:
            fixed = f"at peak rate {k * self.peak_rate:.3g} {'deg/s' if deg else 'rad/s'}"
        ax.set_title(f"Maneuver envelope: largest allowed {name} {fixed}", fontsize=10)
        ax.set_yscale("log")
        ax.yaxis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
        ax.yaxis.set_major_formatter(FuncFormatter(lambda y, _: f"{y:g}"))
        ax.yaxis.set_minor_formatter(NullFormatter())
        legend_right(ax)
        ax.grid(True, which="both", alpha=0.3)
        if own:
            fix_margins(fig, right=2.9)
        return fig

    def _repr_html_(self) -> str:
        vals = ", ".join(f"{a}: {v:.4g} {self.unit}" for a, v in self.at_nominal.items())
        return (
            f"<b>ManeuverEnvelope</b> ({self.kind}) at {self.nominal_speed / RPM:.0f} rpm: {vals}"
        )


# --------------------------------------------------------------------------------------------
# the basis and the superposition
# --------------------------------------------------------------------------------------------
class _Basis:
    """Unit acceleration-step responses at one speed: bearing xu, xd, yu, yd (m) and control
    currents (A) per rad/s^2, rows; simulated once per axis and lengthened only if a candidate
    needs a longer run."""

    def __init__(self, design: Design, speed: float, h: float, n_max: int):
        fam = closed_loop_family(design)
        A, B, C, D = fam.at(speed)
        rows = fam.output_index([*CHANNELS, *(f"i_{c}" for c in CHANNELS)])
        self._sys = {}
        for ax in ("x", "y"):
            cols = fam.input_index([f"thetadot_{ax}", f"thetaddot_{ax}"])
            self._sys[ax] = (A, B[:, cols], C[rows], D[np.ix_(rows, cols)])
        self.h, self.dt, self.n_max = h, fam.dt, n_max
        self._S: dict[str, np.ndarray] = {}
        self.runs = 0

    def _run(self, axis: str, n: int) -> np.ndarray:
        h = self.h
        A, B, C, D = self._sys[axis]
        self.runs += 1
        if not self.dt and not np.any(D):
            try:  # closed form per mode (exact at the grid points, as the recurrence)
                return accel_step_response(A, B, C, h, n)
            except SolverFailure:
                pass  # ill-conditioned or unstable: the recurrence below copes
        k = np.arange(n)
        # rate = t from t = 0 (a sampled loop holds its mean over each period), acceleration 1
        rate = (k + 0.5) * h if self.dt else k * h
        U = np.column_stack([rate, np.ones(n)])
        Y = simulate_lti(A, B, C, D, k * h, U, method=["foh", "zoh"], dt=self.dt)
        return np.ascontiguousarray(Y.T)

    def get(self, axis: str, n: int) -> np.ndarray:
        """(8, >= n) responses of ``axis`` ("x", "y" or "both" = x + y)."""
        S = self._S.get(axis)
        if S is not None and S.shape[1] >= n:
            return S
        # run a quarter longer than asked (the search's next trials are close), never past the
        # longest maneuver the search can visit
        n_run = max(n, min(self.n_max, int(1.25 * n)))
        if axis == "both":
            x, y = self.get("x", n_run), self.get("y", n_run)
            m = min(x.shape[1], y.shape[1])
            S = x[:, :m] + y[:, :m]
        else:
            S = self._run(axis, n_run)
        self._S[axis] = S
        return S


def _superposed_peaks(S: np.ndarray, M: int, K: int, tail: int, block: int = 8192):
    """Peak radial displacement and control current of the maneuver per unit acceleration.

    ``S`` (8, N) holds the unit-step responses; ``M``, ``K``, ``tail`` the ramp, hold and tail
    lengths in grid steps. The response is the sum of the six shifted, signed copies of ``S``
    (:data:`_STEPS`), formed ``block`` samples at a time in small buffers (they stay in cache);
    returns (max over time and bearing planes of the radial displacement, max over time and
    channels of |control current|), both per rad/s^2 of acceleration.
    """
    n = 4 * M + 2 * K + tail + 1
    offs = [(m * M + k * K, sgn) for m, k, sgn in _STEPS]
    buf = np.empty((8, min(block, n)))
    sq = np.empty((2, buf.shape[1]))
    r2 = i_max = 0.0
    for k0 in range(0, n, block):
        k1 = min(n, k0 + block)
        y = buf[:, : k1 - k0]
        y[...] = S[:, k0:k1]
        for o, sgn in offs[1:]:
            if o >= k1:
                break
            a = max(k0, o)
            op = np.add if sgn > 0 else np.subtract
            op(y[:, a - k0 :], S[:, a - o : k1 - o], out=y[:, a - k0 :])
        q = sq[:, : k1 - k0]
        np.multiply(y[0:2], y[0:2], out=q)  # xu^2, xd^2
        q += y[2:4] * y[2:4]  # + yu^2, yd^2: radial^2 at the u and d planes
        r2 = max(r2, float(q.max()))
        i_max = max(i_max, float(y[4:].max()), -float(y[4:].min()))
    return math.sqrt(r2), i_max


def _grid_step(design: Design, speed: float, dt: float | None, hold: float) -> float:
    """The grid step (s): ``dt``, else the default step at ``speed`` (at most 1 ms), halved
    until the hold is a whole number of steps (a sampled design: Ts, the hold rounded)."""
    if design.controller.sampled:
        return float(design.controller.Ts)
    if dt is not None:
        return float(dt)
    h = min(default_dt(design, speed), 1e-3)
    while abs(hold / h - round(hold / h)) > 1e-6:
        h /= 2
    return h


def _largest(G, floor: float, cap: float, v0: float, rtol: float):
    """Largest v in (floor, cap] with ``max(G(v)) <= 1``: (v, binding limit), None if even the
    cap is allowed, (0.0, why) if nothing above the floor is.

    ``G(v)`` returns (displacement / limit, current / limit), both growing with v. Each trial
    is the secant prediction of ``max(G) = 1`` from the last two trials (from one trial: the
    peaks taken proportional to v), placed ``rtol / 3`` on the side of the limit not yet seen,
    so that two trials usually bracket it to ``rtol``; when a prediction does not, Illinois
    (:func:`amb_design.model.illinois`) on ``max(G) - 1`` to ``rtol`` in v finishes, keeping the
    final bracket: the feasible end is what an envelope returns.
    """
    memo: dict[float, tuple[float, float]] = {}

    def g(v):
        if v not in memo:
            memo[v] = G(v)
        return memo[v]

    def f(v):
        return max(g(v)) - 1.0

    def binding(v):
        gd, gi = g(v)
        return "displacement" if gd >= gi else "current"  # tie: displacement, stated

    lo = hi = None  # feasible (f <= 0) and infeasible (f > 0) trials closest to the limit
    flo = fhi = 0.0
    pts: list[tuple[float, float]] = []
    v = min(max(v0, floor), cap)
    if v <= floor:
        v = floor + (cap - floor) * 1e-3
    for _ in range(40):
        fv = f(v)
        pts.append((v, fv))
        if fv <= 0 and (lo is None or v > lo):
            lo, flo = v, fv
        if fv > 0 and (hi is None or v < hi):
            hi, fhi = v, fv
        if lo is not None and lo >= cap:
            return None
        if hi is not None and hi <= floor:
            return 0.0, "peak rate too large at any acceleration"
        if lo is not None and hi is not None:
            break
        # predict max(G) = 1: secant through the last two trials, else proportional
        if len(pts) >= 2 and pts[-1][1] != pts[-2][1]:
            (v1, f1), (v2, f2) = pts[-2], pts[-1]
            vp = v2 - f2 * (v2 - v1) / (f2 - f1)
        else:
            vp = v / (1.0 + fv) if fv > -1.0 else np.inf
        side = 1.0 + rtol / 3 if hi is None else 1.0 - rtol / 3
        vp *= side
        # keep the step sane: within /4 and x8 (a prediction past the cap goes to the cap),
        # strictly towards the unseen side
        vp = min(max(vp, v / 4), 8 * v) if vp < cap else cap
        if hi is None:
            vp = max(vp, v * (1 + rtol / 3))
            if v < cap <= vp or vp > cap:
                vp = cap
        else:
            vp = min(vp, v * (1 - rtol / 3))
            if vp < floor:
                vp = floor
            if vp < 1e-9 * v0:
                return 0.0, binding(hi)
        v = vp
    else:  # pragma: no cover - 40 trials without a bracket: G does not grow with v
        raise SolverFailure("maneuver envelope: no bracket of the limit in 40 trials")
    if hi - lo > rtol * hi:
        a, b, fa, fb = illinois(
            lambda x: np.array([f(float(x[0]))]), [lo], [hi], [flo], [fhi], rtol, 200, True
        )
        (lo, _), (hi, _) = sorted(
            ((float(a[0]), float(fa[0])), (float(b[0]), float(fb[0]))), key=lambda e: e[1] > 0
        )  # the feasible end (f <= 0) first
    return lo, binding(hi)


def envelope_speeds(design: Design, n: int = 7) -> np.ndarray:
    """``n`` speeds (rad/s) over the design's range plus the nominal speed, unless a grid point
    equals it within 1e-9 relative (the grid's own point is kept: 3000 rpm appears once).

    Examples
    --------
    >>> import amb_design as amb
    >>> (envelope_speeds(amb.load_design(), 9) / amb.RPM).round(6).tolist()
    [0.0, 500.0, 1000.0, 1500.0, 2000.0, 2500.0, 3000.0, 3500.0, 4000.0]
    """
    sp = design.speed
    grid = np.linspace(sp.min, sp.max, n)
    if np.any(np.isclose(grid, sp.nominal, rtol=1e-9, atol=1e-9)):
        return grid
    return np.sort(np.append(grid, sp.nominal))


@speed_checked("speeds")
def maneuver_envelope(
    design: Design,
    speeds: Sequence[float] | None = None,
    kind: str = "rate",
    axes: Sequence[str] = ("x", "y", "both"),
    accel: float = 0.1,
    peak_rate: float = 0.1,
    displacement_fraction: float | None = None,
    start: float = 4.0,
    hold: float = 5.0,
    dt: float | None = None,
    cap: float | None = None,
    rtol: float = 1e-3,
) -> ManeuverEnvelope:
    """The maneuver envelope: allowed peak rate or acceleration per rotor speed and axis.

    Parameters
    ----------
    design : Design
        A prescribed or eq21 base model.
    speeds : sequence of float, optional
        Rotor speeds (rad/s); default 7 speeds over the design's range, plus the nominal unless
        it is one of them.
    kind : {"rate", "accel"}
        ``"rate"``: largest peak rate at the fixed ``accel``; ``"accel"``: largest
        acceleration at the fixed ``peak_rate``.
    axes : sequence of {"x", "y", "both"}
    accel : float
        Angular acceleration of the maneuver (rad/s^2) for kind "rate" (default maneuver A).
    peak_rate : float
        Peak rate (rad/s) for kind "accel" (default maneuver A).
    displacement_fraction : float, optional
        Allowed radial bearing displacement as a fraction of the backup clearance; default the
        ISO zone A/B boundary ``design.limits.displacement_zones[0]``.
    start, hold : float
        Start of the maneuver and length of each constant-rate hold (s) (5 s as in maneuver A).
        The start does not change the peaks (the loop is at rest before it).
    dt : float, optional
        Grid step (s); default :func:`default_dt` at each speed (at most 1 ms); ``Ts`` for a
        sampled design.
    cap : float, optional
        Search cap: default ``min(1 rad/s, 10 s * accel)`` (kind "rate": ramps up to 10 s) or
        10 rad/s^2 (kind "accel", searched down to ``peak_rate / 10 s``).
    rtol : float
        Relative tolerance of the root finder (Illinois) on the limit.

    Returns
    -------
    ManeuverEnvelope

    Examples
    --------
    >>> import amb_design as amb
    >>> env = maneuver_envelope(amb.load_design(), speeds=[3000 * amb.RPM], axes=("x",))
    >>> 0 < env.at_nominal["x"] < 1, env.n_runs
    (True, 1)
    """
    if kind not in _KINDS:
        raise InputError("kind", f"expected one of {_KINDS}; got {kind!r}")
    bad = [a for a in axes if a not in _AX]
    if bad or not axes:
        raise InputError("axes", f"expected a non-empty subset of {_AX}; got {tuple(axes)}")
    for nm, v in (("accel", accel), ("peak_rate", peak_rate), ("hold", hold), ("rtol", rtol)):
        if not (math.isfinite(v) and v > 0):
            raise InputError(nm, f"must be > 0; got {v!r}")
    if not math.isfinite(start) or start < 0:
        raise InputError("start", f"must be >= 0 s; got {start!r}")
    if design.base.model == "coupled":
        raise InputError("design.base.model", "the envelope needs a prescribed or eq21 base")
    sp = design.speed
    if speeds is None:
        speeds = envelope_speeds(design)
    speeds = np.asarray(speeds, float).ravel()
    if speeds.size == 0 or not np.all(np.isfinite(speeds)):
        raise InputError("speeds", "expected finite speeds (rad/s)")
    frac = (
        design.limits.displacement_zones[0]
        if displacement_fraction is None
        else float(displacement_fraction)
    )
    d_lim = frac * design.bearings.clearance
    i_lim = current_limit(design)
    if cap is None:
        cap = min(1.0, accel * T_MAX) if kind == "rate" else 10.0
    cap = float(cap)
    floor = 0.0 if kind == "rate" else peak_rate / T_MAX
    allowed = {a: np.full(speeds.size, np.inf) for a in axes}
    limiting = {a: ["cap"] * speeds.size for a in axes}
    runs = evals = 0
    guess = {a: peak_rate if kind == "rate" else accel for a in axes}

    for i, s in enumerate(speeds):
        h = _grid_step(design, float(s), dt, hold)
        K, tail = round(hold / h), round(TAIL / h)
        M_max = round(T_MAX / h) + 1
        basis = _Basis(design, float(s), h, 4 * M_max + 2 * K + tail + 1)
        done: set[str] = set()
        for a in axes:

            def G(v, a=a, h=h, K=K, tail=tail, basis=basis):
                nonlocal evals
                w = v if kind == "rate" else peak_rate  # peak rate (rad/s)
                acc = accel if kind == "rate" else v  # acceleration (rad/s^2)
                M = max(1, round(w / acc / h))
                S = basis.get(a, 4 * M + 2 * K + tail + 1)
                evals += 1
                pd, pi = _superposed_peaks(S, M, K, tail)
                alpha = w / (M * h)  # the acceleration on the grid (ramp time rounded)
                return alpha * pd / d_lim, alpha * pi / i_lim

            found = _largest(G, floor, cap, guess[a], rtol)
            if found is None:
                continue
            v, why = found
            allowed[a][i] = v
            limiting[a][i] = why
            if v > 0:
                guess[a] = v
                for other in axes:  # the other axes at this speed start from it too
                    if other not in done:
                        guess[other] = v
            done.add(a)
        runs += basis.runs
    k_nom = int(np.argmin(np.abs(speeds - sp.nominal)))
    if not math.isclose(speeds[k_nom], sp.nominal, rel_tol=1e-9, abs_tol=1e-9):
        nom = maneuver_envelope(
            design,
            [sp.nominal],
            kind,
            axes,
            accel,
            peak_rate,
            displacement_fraction,
            start,
            hold,
            dt,
            cap,
            rtol,
        )
        at_nom = nom.at_nominal
        runs += nom.n_runs
        evals += nom.n_evaluations
    else:
        at_nom = {a: float(allowed[a][k_nom]) for a in axes}
    offset = design.base.model == "prescribed" and any(design.base.pivot_offset)
    method = (
        "exact superposition of six shifted unit acceleration-step responses, simulated once "
        "per speed and axis (modal recurrence; default dt per speed), Illinois root finder to "
        f"rtol {rtol:g}; ramp time rounded to the grid; limits: radial displacement "
        f"{frac:g} x clearance = {d_lim * 1e6:.4g} um, control current {i_lim:.4g} A "
        "(both coils in [0, max_current])"
        + (
            "; the centripetal input of the pivot offset (quadratic in the rate) is not included"
            if offset
            else ""
        )
    )
    return ManeuverEnvelope(
        speeds=speeds,
        kind=kind,
        axes=tuple(axes),
        allowed=allowed,
        limiting=limiting,
        accel=float(accel),
        peak_rate=float(peak_rate),
        displacement_limit=d_lim,
        current_limit=i_lim,
        cap=cap,
        nominal_speed=sp.nominal,
        at_nominal=at_nom,
        method=method,
        n_runs=runs,
        n_evaluations=evals,
    )


@speed_checked()
def maneuver_peaks(
    design: Design,
    name: str = "A",
    speeds: Sequence[float] | None = None,
    axes: Sequence[str] = ("x", "y"),
    dt: float | None = None,
) -> dict:
    """Worst peaks of the seed's maneuver ``name`` ("A" or "B") over speeds and axes.

    ``dt`` is the output step of the runs (s; default :func:`default_dt`); the runs are exact
    at the grid points, so a coarser step only samples the peaks more sparsely.

    Returns a dict: ``peak_bearing_displacement_m`` (m, radial), ``displacement_channel``
    (``radial_u``/``radial_d`` and axis), ``displacement_time_s`` (s), ``peak_coil_current_a``
    (A, bias + |control|), ``current_channel``, ``current_time_s`` (s), ``speed_rad_s`` (of the
    worst displacement), ``peak_tilt_rad`` (rad), ``current_speed_rad_s`` (rad/s).

    Examples
    --------
    >>> import amb_design as amb
    >>> p = maneuver_peaks(amb.load_design(), "A", speeds=[3000 * amb.RPM], axes=("x",))
    >>> p["peak_coil_current_a"] > amb.load_design().bearings.bias_current
    True
    """
    makers = {"A": maneuver_A, "B": maneuver_B}
    if name not in makers:
        raise InputError("name", f"expected one of {sorted(makers)}; got {name!r}")
    sp = design.speed
    if speeds is None:
        speeds = np.union1d(np.linspace(sp.min, sp.max, 5), [sp.nominal])
    best = {"peak_bearing_displacement_m": -1.0, "peak_coil_current_a": -1.0, "peak_tilt_rad": 0.0}
    for s in speeds:
        for ax in axes:
            r = simulate(design, makers[name](ax), speed=float(s), dt=dt)
            pk = r.peaks
            for plane in ("radial_u", "radial_d"):
                v, tt = pk[plane]
                # the tie rule (amb_design.model.ties): a later one must exceed by 1e-9
                if abs(v) > best["peak_bearing_displacement_m"] * (1 + TIE_RTOL):
                    best.update(
                        peak_bearing_displacement_m=abs(v),
                        displacement_channel=f"{plane} ({name} about {ax})",
                        displacement_time_s=tt,
                        speed_rad_s=float(s),
                    )
            for c in CHANNELS:
                v, tt = pk[f"i_{c}"]
                if r.bias_current + abs(v) > best["peak_coil_current_a"] * (1 + TIE_RTOL):
                    best.update(
                        peak_coil_current_a=r.bias_current + abs(v),
                        current_channel=f"{c} ({name} about {ax})",
                        current_time_s=tt,
                        current_speed_rad_s=float(s),
                    )
            tl = max(abs(pk["beta"][0]), abs(pk["alpha"][0]))
            best["peak_tilt_rad"] = max(best["peak_tilt_rad"], tl)
    return best
