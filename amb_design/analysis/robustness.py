"""Stability margins per channel over speed: classical, disk (loop at a time) and multiloop.

Loop at a time, for the loop ``L_c = 1/S_c - 1`` of channel c broken at its sensor (or at its
amplifier input) with the other loops closed:

Exact over frequency at each speed (:func:`~amb_design.analysis.loopmetrics.loop_metrics`):

* **gain margins on both sides**: the loop-gain factors at which a closed-loop pole reaches
  the stability boundary (an eigenvalue problem in the gain: ``1 + k L(jw) = 0`` at the
  phase crossovers, the imaginary zeros of ``L(s) - L(-s)``, the unstable count checked
  between them). AMB loops are open-loop unstable, so there is a factor below 1 (how much the
  gain may *drop*, ``gain_margin_down_db``) and one above 1 (how much it may *rise*,
  ``gain_margin_up_db``); ``gain_margin_db`` is the smaller (python-control's nearest-to-0-dB
  choice).
* **phase margin**: ``angle(L) + 180 deg`` wrapped to (-180, 180] at each gain crossover
  (``|L| = 1``, the imaginary eigenvalues of the Hamiltonian of L), the one of smallest
  magnitude.
* **delay margin**: the smallest extra loop delay ``tau = mod(angle(L) + pi, 2 pi) / w_c`` over
  the gain crossovers.
* **disk margin** (skew ``sigma``, python-control's convention): ``alpha = 1/max_w |S + (sigma
  - 1)/2|``; with ``sigma = 1`` it is ``1/max|S|``, the ISO 14839-3 quantity; the default
  ``sigma = 0`` is the balanced disk. Disk-based gain and phase margins follow from ``alpha``
  as in ``control.disk_margins``.

The loop-at-a-time numbers are :func:`~amb_design.analysis.loopmetrics.loop_metrics`'s (the same
in every view of the package); they depend on the design and the speed, not on ``freqs``.

Multiloop (simultaneous, independent disk perturbations in all four loops) goes beyond
python-control, whose MIMO ``disk_margins`` needs slycot's ``ab13md``. Two kinds of numbers:

* per speed, a GRID ESTIMATE for the plot: ``1/min_D sigma_max(D M D^-1)`` on the plotting
  grid ``freqs``, ``M = S + (sigma - 1)/2 I``, D diagonal from Osborne balancing polished by
  BFGS. A grid can miss the peak, so this is not a bound (on the seed at 4000 rpm it is above
  the true margin);
* at the speed of the smallest grid estimate, the exact bounds of
  :func:`amb_design.model.exact.multiloop_disk_margin` (``multiloop``): a PROVED lower bound
  (a constant-D scaled H-infinity norm over all frequencies) and an upper bound from a
  destabilizing perturbation (a counterexample). Over speed it is a search (that speed is the
  worst of the grid estimates).

At a speed where the closed loop is unstable every margin is reported as 0 (no margin).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from .._lazy import lazy_module
from .._repr import short_repr
from ..design import CHANNELS, RPM, Design
from ..errors import InputError
from ..model import (
    argworst,
    check_omega,
    check_speeds,
    closed_loop_family,
    family_responses,
    frequency_grid,
    speed_grid,
)
from ..model.blas import blas1
from ..model.speedcheck import speed_checked
from .loopmetrics import LoopMetrics, check_loop, disk_gain_phase, loop_metrics

ct = lazy_module("control")

__all__ = [
    "MarginsResult",
    "MultiloopAtSpeed",
    "disk_gain_phase",
    "margins",
    "margins_result",
    "mu_lower_bound",
    "multiloop_at",
]


def _osborne(M: np.ndarray, iters: int = 20) -> np.ndarray:
    """Diagonal scalings d (..., n) balancing row and column norms of M (..., n, n)."""
    A = np.abs(M)
    n = A.shape[-1]
    d = np.ones(A.shape[:-1])
    off = ~np.eye(n, dtype=bool)
    for _ in range(iters):
        B = A * d[..., :, None] / d[..., None, :]
        r = np.sqrt(np.sum(np.where(off, B, 0) ** 2, axis=-1))
        cn = np.sqrt(np.sum(np.where(off, B, 0) ** 2, axis=-2))
        ok = (r > 0) & (cn > 0)
        d = d * np.where(ok, np.sqrt(np.where(ok, cn, 1) / np.where(ok, r, 1)), 1.0)
    return d / d[..., :1]


def _smax(M):
    ev = np.linalg.eigvalsh(np.conj(np.swapaxes(M, -1, -2)) @ M)
    return np.sqrt(np.maximum(ev[..., -1], 0.0))


def _scaled(M, d):
    return M * d[..., :, None] / d[..., None, :]


def _polish(M: np.ndarray, d0: np.ndarray) -> float:
    """min over D of sigma_max(D M D^-1), BFGS on log d (first entry fixed)."""

    def f(x):
        d = np.exp(np.concatenate([[0.0], x]))
        return float(np.log(_smax(_scaled(M, d))))

    x0 = np.log(d0[1:] / d0[0])
    r = minimize(f, x0, method="BFGS", options={"gtol": 1e-7, "maxiter": 200})
    return float(np.exp(min(r.fun, f(x0))))


def mu_lower_bound(M: np.ndarray, n_starts: int = 4, seed: int = 0) -> float:
    """Lower bound of the complex diagonal mu of M: max over diagonal unitary U of rho(M U).

    For complex scalar blocks ``mu(M) = max_U rho(M U)`` (the maximum is not always found, so
    this is a lower bound); Nelder-Mead over the phases from ``n_starts`` seeded starts.
    """
    n = M.shape[0]
    rng = np.random.default_rng(seed)

    def f(th):
        U = np.exp(1j * np.concatenate([[0.0], th]))
        return -float(np.max(np.abs(np.linalg.eigvals(M * U[None, :]))))

    best = -f(np.zeros(n - 1))
    for _ in range(n_starts):
        r = minimize(
            f,
            rng.uniform(0, 2 * np.pi, n - 1),
            method="Nelder-Mead",
            options={"xatol": 1e-9, "fatol": 1e-12, "maxiter": 2000},
        )
        best = max(best, -float(r.fun))
    return best


def multiloop_bound(Mg: np.ndarray, max_polish: int = 20):
    """Per-speed upper bounds of max_w mu(M) for M in Mg (S, F, n, n).

    Returns (D-scaled bound (S,), unscaled bound (S,), frequency index of the D-scaled
    maximum (S,)).

    The unscaled bound is max_w sigma_max(M). Exact singular values are computed only where
    they can matter (``sigma_max <= ||M||_F`` prunes the rest). The D-scaled bound uses Osborne
    scaling on the candidates that can reach the maximum, then BFGS polishes at the largest
    entries until the overall maximum is a polished value (or ``max_polish`` polishes).
    """
    nS, nF = Mg.shape[:2]
    fro = np.sqrt(np.sum(Mg.real**2 + Mg.imag**2, axis=(2, 3)))
    bound = fro.copy()  # a valid upper bound of sigma_max everywhere; exact where computed
    exact = np.zeros((nS, nF), bool)

    def make_exact(mask):
        k, f = np.nonzero(mask & ~exact)
        if k.size:
            bound[k, f] = _smax(Mg[k, f])
            exact[k, f] = True

    def top_mask(vals, m):
        t = np.zeros((nS, nF), bool)
        np.put_along_axis(t, np.argsort(vals, axis=1)[:, -min(m, nF) :], True, axis=1)
        return t

    make_exact(top_mask(fro, 32))
    thr = np.max(np.where(exact, bound, -np.inf), axis=1)
    make_exact(fro >= thr[:, None])
    un_max = np.max(np.where(exact, bound, -np.inf), axis=1)
    # D-scaled: Osborne where the (unscaled) bound can reach the provisional maximum
    ub = bound.copy()
    scaled = np.zeros((nS, nF), bool)

    def make_scaled(mask):
        k, f = np.nonzero(mask & ~scaled)
        if k.size:
            M = Mg[k, f]
            ub[k, f] = np.minimum(_smax(_scaled(M, _osborne(M))), bound[k, f])
            scaled[k, f] = True

    make_scaled(top_mask(np.where(exact, bound, 0.0), 32))
    thr = np.max(np.where(scaled, ub, -np.inf), axis=1)
    make_scaled(bound >= thr[:, None])
    per_speed = ub.max(axis=1)
    polished = np.zeros((nS, nF), bool)
    for _ in range(max_polish):
        k = int(np.argmax(per_speed))
        f = int(np.argmax(ub[k]))
        if polished[k, f]:
            break
        M = Mg[k, f]
        ub[k, f] = min(ub[k, f], _polish(M, _osborne(M)))
        polished[k, f] = True
        per_speed[k] = ub[k].max()
    return per_speed, un_max, np.argmax(ub, axis=1)


@short_repr
@dataclass(frozen=True)
class MultiloopAtSpeed:
    """Exact bounds on the multiloop disk margin at one speed (see :func:`multiloop_at`).

    Attributes
    ----------
    speed : float
        rad/s.
    loop : str
    skew : float
    alpha_lower : float
        PROVED at this speed, over all frequencies: every simultaneous, independent disk
        perturbation of the loops smaller than this keeps the loop stable.
    alpha_upper : float
        From a counterexample (``perturbation``, at ``frequency_upper``): the margin is at most
        this.
    frequency_upper : float
        rad/s.
    perturbation, loop_multipliers : ndarray (complex)
        The destabilizing perturbation and the same as loop gain/phase factors.
    gain_margin_db, phase_margin_deg : float
        The disk-based gain and phase margins of ``alpha_lower``.
    n_speeds : int
        Grid speeds this one was chosen from (the smallest grid estimate): over speed a search.
    raw : MultiloopDiskMargin
    """

    speed: float
    loop: str
    skew: float
    alpha_lower: float
    alpha_upper: float
    frequency_upper: float
    perturbation: np.ndarray
    loop_multipliers: np.ndarray
    gain_margin_db: float
    phase_margin_deg: float
    n_speeds: int
    raw: object

    @property
    def bound(self) -> str:
        """What is proved and what is searched."""
        return (
            f"proved >= {self.alpha_lower:.6g} at {self.speed / RPM:.6g} rpm over all "
            f"frequencies (constant-D scaled H-infinity norm); a destabilizing perturbation "
            f"gives <= {self.alpha_upper:.6g}; over speed searched (the smallest grid estimate "
            f"of {self.n_speeds} speeds)"
        )


def multiloop_at(
    fam, speed: float, loop: str = "sensor", skew: float = 0.0, n_speeds: int = 1
) -> MultiloopAtSpeed:
    """Exact multiloop disk-margin bounds of the loops broken at ``loop`` at ``speed`` (rad/s):
    :func:`amb_design.model.exact.multiloop_disk_margin` on the family's balanced 4 x 4
    sensitivity. The closed loop must be stable there (InputError otherwise)."""
    from ..model.exact import multiloop_disk_margin

    A, B, C, D = fam.select(float(speed), *check_loop(loop))
    r = multiloop_disk_margin(A, B, C, D, fam.dt, skew=skew)
    gm, pm = disk_gain_phase(r.alpha_lower, skew)
    return MultiloopAtSpeed(
        speed=float(speed),
        loop=loop,
        skew=float(skew),
        alpha_lower=float(r.alpha_lower),
        alpha_upper=float(r.alpha_upper),
        frequency_upper=float(r.frequency_upper),
        perturbation=r.perturbation,
        loop_multipliers=r.loop_multipliers,
        gain_margin_db=gm,
        phase_margin_deg=pm,
        n_speeds=int(n_speeds),
        raw=r,
    )


@short_repr
@dataclass(frozen=True)
class MarginsResult:
    """Margins over speed (see :func:`margins`).

    Attributes
    ----------
    speeds : ndarray (S,)
        rad/s.
    loop : str
        ``"sensor"`` (ISO arrangement) or ``"input"`` (broken at the amplifier input).
    skew : float
        Disk-margin skew.
    gain_margin_db, phase_margin_deg, delay_margin_s, disk_margin : ndarray (S, 4)
        Loop at a time (phase margin signed; its magnitude is what counts).
    gain_upper, gain_lower : ndarray (S, 4)
        Destabilizing gain factors above / below 1.
    disk_gain_margin_db, disk_phase_margin_deg : ndarray (S, 4)
    multiloop_disk_margin : ndarray (S,)
        GRID ESTIMATE (plot) of the simultaneous disk margin of all four loops (D-scaled mu
        bound on the plotting grid; not a bound: the grid can miss the peak).
    multiloop_disk_margin_unstructured : ndarray (S,)
        1 / max sigma_max(S + (skew - 1)/2 I) on the same grid (more conservative).
    stable : ndarray (S,) bool
    multiloop_disk_margin_upper : float
        Upper bound of the multiloop disk margin (a counterexample): ``multiloop.alpha_upper``
        when computed, else 1/mu_lower on the grid at the worst grid estimate.
    multiloop : MultiloopAtSpeed or None
        The exact bounds at the speed of the smallest grid estimate (None when not computed or
        the loop is unstable somewhere on the grid).
    lm : LoopMetrics or None
        The per-speed numbers these come from.
    """

    speeds: np.ndarray
    loop: str
    skew: float
    gain_margin_db: np.ndarray
    gain_upper: np.ndarray
    gain_lower: np.ndarray
    phase_margin_deg: np.ndarray
    delay_margin_s: np.ndarray
    disk_margin: np.ndarray
    disk_gain_margin_db: np.ndarray
    disk_phase_margin_deg: np.ndarray
    multiloop_disk_margin: np.ndarray
    multiloop_disk_margin_unstructured: np.ndarray
    stable: np.ndarray
    channels: tuple[str, ...] = CHANNELS
    multiloop_disk_margin_upper: float = np.inf
    multiloop: MultiloopAtSpeed | None = None
    gain_margin_down_db: np.ndarray | None = None
    gain_margin_up_db: np.ndarray | None = None
    lm: LoopMetrics | None = None

    def channel_summary(self, channel: str) -> dict:
        """Worst over speeds of one channel: {gain_margin_db, phase_margin_deg, delay_margin_s,
        disk_margin, disk_gain_margin_db, disk_phase_margin_deg, and the speeds (rpm) where the
        gain, phase and disk margins are smallest}."""
        j = self.channels.index(channel)
        # where: the tie rule (amb_design.model.ties), the first speed among equal margins;
        # the values: the extremes
        kg = argworst(self.gain_margin_db[:, j], largest=False)
        kp = argworst(np.abs(self.phase_margin_deg[:, j]), largest=False)
        kd = argworst(self.disk_margin[:, j], largest=False)
        kpx = int(np.argmin(np.abs(self.phase_margin_deg[:, j])))  # the value: the extreme
        kd_, ku_ = kg, kg
        out_2 = {}
        if self.gain_margin_down_db is not None:
            kd_ = argworst(self.gain_margin_down_db[:, j], largest=False)
            ku_ = argworst(self.gain_margin_up_db[:, j], largest=False)
            out_2 = {
                "gain_margin_down_db": _f(np.min(self.gain_margin_down_db[:, j])),
                "gain_margin_down_speed_rpm": float(self.speeds[kd_] / RPM),
                "gain_margin_up_db": _f(np.min(self.gain_margin_up_db[:, j])),
                "gain_margin_up_speed_rpm": float(self.speeds[ku_] / RPM),
            }
        return {
            **out_2,
            "gain_margin_db": _f(np.min(self.gain_margin_db[:, j])),
            "gain_margin_speed_rpm": float(self.speeds[kg] / RPM),
            "gain_upper": _f(np.min(self.gain_upper[:, j])),
            "gain_lower": _f(np.max(self.gain_lower[:, j])),
            "phase_margin_deg": _f(self.phase_margin_deg[kpx, j]),
            "phase_margin_speed_rpm": float(self.speeds[kp] / RPM),
            "delay_margin_s": _f(np.min(self.delay_margin_s[:, j])),
            "disk_margin": _f(np.min(self.disk_margin[:, j])),
            "disk_margin_speed_rpm": float(self.speeds[kd] / RPM),
            "disk_gain_margin_db": _f(np.min(self.disk_gain_margin_db[:, j])),
            "disk_phase_margin_deg": _f(np.min(self.disk_phase_margin_deg[:, j])),
        }

    @property
    def worst(self) -> dict:
        """Worst over channels and speeds of each margin (and the multiloop bounds: the proved
        lower bound at the worst speed when computed, else the grid estimate)."""
        ml = self.multiloop
        return {
            **(
                {
                    "gain_margin_down_db": _f(np.min(self.gain_margin_down_db)),
                    "gain_margin_up_db": _f(np.min(self.gain_margin_up_db)),
                }
                if self.gain_margin_down_db is not None
                else {}
            ),
            "gain_margin_db": _f(np.min(self.gain_margin_db)),
            "phase_margin_deg": _f(np.min(np.abs(self.phase_margin_deg))),
            "delay_margin_s": _f(np.min(self.delay_margin_s)),
            "disk_margin": _f(np.min(self.disk_margin)),
            "multiloop_disk_margin": _f(
                ml.alpha_lower if ml is not None else np.min(self.multiloop_disk_margin)
            ),
            "multiloop_disk_margin_unstructured": _f(
                np.min(self.multiloop_disk_margin_unstructured)
            ),
        }

    def to_dict(self) -> dict:
        """Plain dict: ``loop``, ``skew``, ``speeds_rpm``, ``channels``: {c: channel_summary},
        ``worst`` (see :attr:`worst`), ``multiloop``: {disk_margin (D-scaled lower bound, worst
        over speeds), disk_margin_unstructured, speed_rpm, disk_gain_margin_db,
        disk_phase_margin_deg}, ``multiloop_disk_margin`` per speed, ``stable``.
        Infinite margins are None."""
        k = argworst(self.multiloop_disk_margin, largest=False)
        ml = self.multiloop
        alpha = ml.alpha_lower if ml is not None else self.multiloop_disk_margin[k]
        return {
            "loop": self.loop,
            "skew": float(self.skew),
            "speeds_rpm": [float(x) for x in self.speeds / RPM],
            "channels": {c: self.channel_summary(c) for c in self.channels},
            "worst": self.worst,
            "multiloop": {
                "disk_margin": _f(alpha),
                "proved": ml is not None,
                "disk_margin_grid_estimate": _f(self.multiloop_disk_margin[k]),
                "disk_margin_unstructured": _f(self.multiloop_disk_margin_unstructured.min()),
                "disk_margin_upper": _f(self.multiloop_disk_margin_upper),
                "speed_rpm": float((ml.speed if ml is not None else self.speeds[k]) / RPM),
                "disk_gain_margin_db": _f(disk_gain_phase(alpha, self.skew)[0]),
                "disk_phase_margin_deg": _f(disk_gain_phase(alpha, self.skew)[1]),
            },
            "multiloop_disk_margin": [_f(x) for x in self.multiloop_disk_margin],
            "stable": bool(np.all(self.stable)),
        }

    def _repr_html_(self) -> str:
        def g(x, spec):
            return "-" if x is None else format(x, spec)

        rows = "".join(
            f"<tr><td>{c}</td><td>{g(r['gain_margin_db'], '.2f')}</td>"
            f"<td>{g(r['phase_margin_deg'], '.2f')}</td>"
            f"<td>{g(None if r['delay_margin_s'] is None else r['delay_margin_s'] * 1e6, '.0f')}"
            f"</td><td>{g(r['disk_margin'], '.3f')}</td></tr>"
            for c, r in ((c, self.channel_summary(c)) for c in self.channels)
        )
        return (
            f"<b>Margins ({self.loop} loops)</b><table><tr><th>ch</th><th>GM dB</th>"
            f"<th>PM deg</th><th>delay margin us</th><th>disk</th></tr>{rows}</table>"
        )

    def plot(self, ax=None):
        """Gain margin (dB), phase margin (deg) and disk margin (-) vs speed (rpm), one panel
        each (``ax``: three Axes, or None for a new Figure); the gain margin two-sided (how far
        the loop gain may drop, solid, and rise, dashed) where both are known; coinciding
        channels drawn once and labelled ``xu = xd = yu = yd``; the multiloop disk margin (all
        four loops at once, the grid estimate) in the disk panel."""
        from .._plot import LINESTYLES, coinciding, fix_margins, joined, legend_right

        own = ax is None
        if own:
            from matplotlib.figure import Figure

            fig = Figure(figsize=(8.0, 7.2))
            axes = fig.subplots(3, 1, sharex=True)
        else:
            axes = list(ax)
            if len(axes) != 3:
                raise InputError("ax", f"expected three Axes (GM, PM, disk); got {len(axes)}")
            fig = axes[0].figure
        rpm = self.speeds / RPM
        ok = np.asarray(self.stable, bool)  # an unstable speed has no margins: not drawn
        two_sided = self.gain_margin_down_db is not None and self.gain_margin_up_db is not None
        gm = (
            (
                (self.gain_margin_down_db, "drop"),
                (self.gain_margin_up_db, "rise"),
            )
            if two_sided
            else ((self.gain_margin_db, ""),)
        )
        rows = (
            (gm, "gain margin (dB)"),
            (((np.abs(self.phase_margin_deg), ""),), "phase margin (deg)"),
            (((self.disk_margin, ""),), "disk margin (-)"),
        )
        for n, (a, (series, ylabel)) in enumerate(zip(axes, rows, strict=True)):
            for side, (vals, what) in enumerate(series):
                v = np.where(np.isfinite(vals) & ok[:, None], vals, np.nan)
                groups = coinciding(self.channels, [v[:, j] for j in range(v.shape[1])])
                for g, (names, c) in enumerate(groups):
                    j = self.channels.index(names[0])
                    label = f"{joined(names)} ({what})" if what else joined(names)
                    a.plot(rpm, c, color=f"C{j}", ls=LINESTYLES[(g + side) % 4], label=label)
            a.set_ylabel(ylabel)
            a.grid(True, alpha=0.3)
            lo, hi = a.get_ylim()
            span = (1.0, 2.0, 0.05)[n]
            if hi - lo < span:  # a nearly flat margin: show it flat, not magnified
                mid = 0.5 * (lo + hi)
                a.set_ylim(mid - span / 2, mid + span / 2)
        ml = np.where(
            np.isfinite(self.multiloop_disk_margin) & ok, self.multiloop_disk_margin, np.nan
        )
        axes[2].plot(rpm, ml, "k-.", label="multiloop\n(all loops at once,\ngrid estimate)")
        axes[2].set_xlabel("rotor speed (rpm)")
        where = "sensor" if self.loop == "sensor" else "amplifier input"
        bad = int(np.sum(~ok))
        axes[0].set_title(
            f"Loop-at-a-time margins vs rotor speed, loops broken at the {where}"
            + (f"\nnot drawn: {bad} of {ok.size} speeds where the loop is unstable" if bad else ""),
            fontsize=10,
        )
        legend_right(
            axes[0],
            title="channel (gain margin:\nhow far it may drop, rise)" if two_sided else "channel",
        )
        legend_right(axes[2])
        if own:
            fix_margins(fig, right=2.2 if two_sided else 1.9, hspace=0.15, top=0.6 if bad else 0.45)
        return fig


def _f(x) -> float | None:
    x = float(x)
    return x if np.isfinite(x) else None


@speed_checked()
@blas1
def margins(
    design: Design,
    speeds=None,
    freqs=None,
    *,
    loop: str = "sensor",
    skew: float = 0.0,
    controller: ct.LTI | None = None,
    max_polish: int = 20,
    exact_multiloop: bool = True,
) -> MarginsResult:
    """Loop-at-a-time and multiloop margins of every channel over speed.

    Parameters
    ----------
    design : Design
    speeds : array_like, optional
        Rotor speeds (rad/s); default 50 over ``design.speed``.
    freqs : array_like, optional
        Angular frequencies (rad/s) of the multiloop bounds and plots; default
        :func:`amb_design.model.frequency_grid` (the loop-at-a-time margins do not depend on
        it: they are searched on the design's search grid and refined).
    loop : {"sensor", "input"}
        Where each loop is broken.
    skew : float
        Disk-margin skew (0 balanced, 1 = 1/max|S|).
    controller : control.LTI, optional
    max_polish : int
        BFGS polishes of the multiloop D-scaling of the grid estimates.
    exact_multiloop : bool
        Also the exact multiloop bounds (proved lower bound, counterexample) at the speed of
        the smallest grid estimate (:func:`multiloop_at`; about 0.3 s).

    Returns
    -------
    MarginsResult

    Examples
    --------
    >>> import amb_design as amb
    >>> from amb_design.analysis import margins
    >>> m = margins(amb.load_design(), speeds=[0.0])
    >>> m.gain_margin_db.shape
    (1, 4)
    >>> bool(m.phase_margin_deg[0, 0] > 30)
    True
    """
    if loop not in ("sensor", "input"):
        raise InputError("loop", f"expected 'sensor' or 'input'; got {loop!r}")
    if not (isinstance(skew, int | float) and -1.0 <= skew <= 1.0):
        raise InputError("skew", f"expected a number in [-1, 1]; got {skew!r}")
    speeds = speed_grid(design) if speeds is None else check_speeds(speeds)
    omega = frequency_grid(design) if freqs is None else check_omega(freqs, design)
    fam = closed_loop_family(design, controller)
    lm = loop_metrics(fam, speeds, loop, skew)
    res = family_responses(fam, speeds, *check_loop(loop))
    return margins_result(
        lm,
        np.stack([res.block(k, omega) for k in range(speeds.size)]),
        max_polish,
        family=fam if exact_multiloop else None,
    )


def margins_result(
    lm: LoopMetrics, H: np.ndarray, max_polish: int = 20, family=None
) -> MarginsResult:
    """The :class:`MarginsResult` view of loop metrics ``lm`` and the 4x4 sensitivities ``H``
    (S, F, 4, 4) on the plotting grid (the multiloop grid estimates are taken on that grid);
    with ``family`` also the exact multiloop bounds at the speed of the smallest estimate."""
    skew = lm.skew
    M = H + 0.5 * (skew - 1.0) * np.eye(4)
    ub, un, fidx = multiloop_bound(M, max_polish)
    g = lm.growth
    upper = np.inf
    ml = None
    if np.all(g <= 0):
        k = int(np.argmax(ub))
        if family is not None:
            # the grid estimates rank the speeds only roughly (the plotting grid can miss the
            # frequency that decides): the exact bounds at the smallest estimate, the smallest
            # SISO disk margin and the ends of the range; the smallest proved bound is reported
            dm = np.where(np.isfinite(lm.disk_margin), lm.disk_margin, np.inf).min(axis=1)
            ks = sorted({k, int(np.argmin(dm)), 0, lm.speeds.size - 1})
            ml = min(
                (
                    multiloop_at(family, lm.speeds[j], lm.loop, skew, n_speeds=lm.speeds.size)
                    for j in ks
                ),
                key=lambda m: m.alpha_lower,
            )
            upper = ml.alpha_upper
        else:
            upper = 1.0 / mu_lower_bound(M[k, fidx[k]])
    return MarginsResult(
        speeds=lm.speeds,
        loop=lm.loop,
        skew=float(skew),
        gain_margin_db=lm.gain_margin_db,
        gain_upper=lm.gain_upper,
        gain_lower=lm.gain_lower,
        phase_margin_deg=lm.phase_margin_deg,
        delay_margin_s=lm.delay_margin_s,
        disk_margin=lm.disk_margin,
        disk_gain_margin_db=lm.disk_gain_margin_db,
        disk_phase_margin_deg=lm.disk_phase_margin_deg,
        multiloop_disk_margin=np.where(g > 0, 0.0, 1.0 / ub),
        multiloop_disk_margin_unstructured=np.where(g > 0, 0.0, 1.0 / un),
        multiloop_disk_margin_upper=float(upper) if np.all(g <= 0) else 0.0,
        stable=g <= 0,
        multiloop=ml,
        gain_margin_down_db=lm.gain_margin_down_db,
        gain_margin_up_db=lm.gain_margin_up_db,
        lm=lm,
    )
