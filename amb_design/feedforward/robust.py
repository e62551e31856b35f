"""The feedforward gains that survive model mismatch: a convex program over scenarios.

For fixed scenarios the tilt is affine in the compensator gains (``tilt = r0 + sum g_k r_k``,
:mod:`amb_design.feedforward.response`), so the gains minimizing the worst-case peak tilt over
all scenarios and grid times are a linear program (epigraph ``|r0 + R g| <= tau``); the worst-case
RMS tilt is a second-order cone program (per scenario ``||L_s [g; 1]|| <= tau`` with ``L_s`` a
square root of the scenario's Gram matrix, exact over the whole grid); the worst-case peak
control current is again an LP. A current limit enters as linear constraints. The peak problems
are solved by cutting planes: an LP on a working set of (scenario, time) rows, then the rows
the full evaluation finds violated are added, until none is (tolerance 1e-7 relative).

cvxpy builds the problem once with ``cp.Parameter`` rows (capacity doubled if exceeded) and
re-solves it; the solver is Clarabel, named explicitly. A status other than ``optimal`` raises
:class:`~amb_design.errors.SolverFailure` (with ``.status``); an infeasible current limit raises
:class:`~amb_design.errors.LimitError` (a ``ValueError``: the request cannot be met).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import cvxpy as cp
import numpy as np

from .._repr import deprecated_alias, short_repr
from ..design import Design
from ..errors import InputError, LimitError, SolverFailure
from ..model.speedcheck import speed_checked
from ..model.ties import argworst
from .compensator import SensorModel, sensor_model
from .mismatch import MismatchSet, mismatch_set
from .response import ResponseSet, TimeGrid, scenario_responses

__all__ = [
    "Certification",
    "RobustFeedforward",
    "TradeoffCurve",
    "certify",
    "max_abs_affine",
    "robust_gains",
    "robust_lambda",
    "tradeoff_curve",
]

OBJECTIVES = ("peak", "rms", "current")
DYNAMIC_BASIS = ("rate", "accel", "rate_lead", "accel_lead", "rate_lead2")


@short_repr
@dataclass(frozen=True)
class Certification:
    """The chosen gains evaluated on a fresh, larger scenario sample.

    Attributes
    ----------
    n : int
        Scenarios evaluated.
    worst_peak_tilt_rad : float
        Worst peak tilt found (rad), max over scenarios, grid times and both tilt axes.
    worst_scenario : dict
    optimized_peak_tilt_rad : float
        The design's worst case on its own scenarios (rad), for comparison.
    seed : int or None
    wall_time : float
        s.
    """

    n: int
    worst_peak_tilt_rad: float
    worst_scenario: dict
    optimized_peak_tilt_rad: float
    seed: int | None
    wall_time: float

    worst_peak_tilt = deprecated_alias("worst_peak_tilt_rad", "worst_peak_tilt", "rad")
    optimized_peak_tilt = deprecated_alias("optimized_peak_tilt_rad", "optimized_peak_tilt", "rad")

    def to_dict(self) -> dict:
        return {
            "n": self.n,
            "worst_peak_tilt_deg": math.degrees(self.worst_peak_tilt_rad),
            "optimized_peak_tilt_deg": math.degrees(self.optimized_peak_tilt_rad),
            "worst_scenario": dict(self.worst_scenario),
            "seed": self.seed,
            "wall_time_s": self.wall_time,
        }


@short_repr
@dataclass(frozen=True)
class RobustFeedforward:
    """Result of a robust feedforward design.

    Attributes
    ----------
    basis : tuple of str
        Channels.
    gains : dict
        Gain per channel.
    lam : float or None
        lambda, when the seed's channels were tied (``robust_lambda``).
    objective : str
        ``"peak"``, ``"rms"`` or ``"current"``.
    worst : float
        Optimal value: worst-case peak tilt (rad), RMS tilt (rad) or peak current (A).
    worst_peak_tilt_rad : float
        Worst-case peak tilt at the chosen gains over the design scenarios (rad).
    nominal_peak_tilt_rad : float
        Peak tilt of the nominal scenario (no mismatch) at the chosen gains (rad).
    uncompensated_peak_tilt_rad : float
        Worst-case peak tilt with no feedforward (rad).
    worst_peak_current : float or None
        Worst-case peak control current (A), if currents were evaluated.
    worst_scenario : dict
        The scenario attaining ``worst``.
    worst_index : int
    status, solver : str
    solve_time : float
        Solver time summed over the cutting-plane iterations (s).
    wall_time : float
        Whole design, responses included (s).
    iterations : int
    n_scenarios, n_rows : int
        Scenarios; constraint rows in the final LP.
    current_limit : float or None
        A.
    t, worst_tilt_rad, worst_tilt_uncompensated_rad : ndarray
        Grid (s) and tilt (rad) of the worst scenario with and without feedforward (beta axis).
    certification : Certification or None
    """

    basis: tuple[str, ...]
    gains: dict
    lam: float | None
    objective: str
    worst: float
    worst_peak_tilt_rad: float
    nominal_peak_tilt_rad: float
    uncompensated_peak_tilt_rad: float
    worst_peak_current: float | None
    worst_scenario: dict
    worst_index: int
    status: str
    solver: str
    solve_time: float
    wall_time: float
    iterations: int
    n_scenarios: int
    n_rows: int
    current_limit: float | None
    t: np.ndarray = field(repr=False)
    worst_tilt_rad: np.ndarray = field(repr=False)
    worst_tilt_uncompensated_rad: np.ndarray = field(repr=False)
    certification: Certification | None = None

    worst_peak_tilt = deprecated_alias("worst_peak_tilt_rad", "worst_peak_tilt", "rad")
    nominal_peak_tilt = deprecated_alias("nominal_peak_tilt_rad", "nominal_peak_tilt", "rad")
    uncompensated_peak_tilt = deprecated_alias(
        "uncompensated_peak_tilt_rad", "uncompensated_peak_tilt", "rad"
    )
    worst_tilt = deprecated_alias("worst_tilt_rad", "worst_tilt", "rad")
    worst_tilt_uncompensated = deprecated_alias(
        "worst_tilt_uncompensated_rad", "worst_tilt_uncompensated", "rad"
    )

    def to_dict(self) -> dict:
        return {
            "basis": list(self.basis),
            "gains": {k: float(v) for k, v in self.gains.items()},
            "lambda": None if self.lam is None else float(self.lam),
            "objective": self.objective,
            "worst": float(self.worst),
            "worst_peak_tilt_deg": math.degrees(self.worst_peak_tilt_rad),
            "nominal_peak_tilt_deg": math.degrees(self.nominal_peak_tilt_rad),
            "uncompensated_peak_tilt_deg": math.degrees(self.uncompensated_peak_tilt_rad),
            "worst_peak_current_A": None
            if self.worst_peak_current is None
            else float(self.worst_peak_current),
            "worst_scenario": dict(self.worst_scenario),
            "status": self.status,
            "solver": self.solver,
            "solve_time_s": float(self.solve_time),
            "wall_time_s": float(self.wall_time),
            "iterations": int(self.iterations),
            "n_scenarios": int(self.n_scenarios),
            "n_rows": int(self.n_rows),
            "current_limit_A": self.current_limit,
            "certification": None if self.certification is None else self.certification.to_dict(),
        }

    def _repr_html_(self) -> str:
        g = ", ".join(f"{k} = {v:.4f}" for k, v in self.gains.items())
        c = ""
        if self.certification is not None:
            c = (
                f"; certified on {self.certification.n}: "
                f"{math.degrees(self.certification.worst_peak_tilt_rad):.3e} deg"
            )
        return (
            f"<b>RobustFeedforward</b> ({self.objective}, {self.solver} {self.status}): {g}; "
            f"worst peak tilt {math.degrees(self.worst_peak_tilt_rad):.3e} deg over "
            f"{self.n_scenarios} scenarios (uncompensated "
            f"{math.degrees(self.uncompensated_peak_tilt_rad):.3e} deg){c}"
        )

    def plot(self, ax=None):
        """Tilt of the worst scenario with and without the feedforward (deg vs s)."""
        import matplotlib.pyplot as plt

        fig = plt.figure() if ax is None else ax.figure
        ax = fig.add_subplot() if ax is None else ax
        ax.plot(self.t, np.degrees(self.worst_tilt_uncompensated_rad), label="no feedforward")
        ax.plot(self.t, np.degrees(self.worst_tilt_rad), label="robust feedforward")
        ax.set_xlabel("time (s)")
        ax.set_ylabel("tilt beta (deg)")
        ax.set_title("worst mismatch scenario")
        ax.legend()
        return fig


@short_repr
@dataclass(frozen=True)
class TradeoffCurve:
    """Worst-case and nominal peak tilt against lambda.

    Attributes
    ----------
    lam : ndarray
    worst_peak_tilt_rad, nominal_peak_tilt_rad : ndarray
        rad.
    robust_lam : float or None
        The robust choice (LP optimum).
    robust_worst_rad : float or None
        Its worst case (rad).
    n_scenarios : int
    """

    lam: np.ndarray
    worst_peak_tilt_rad: np.ndarray
    nominal_peak_tilt_rad: np.ndarray
    robust_lam: float | None
    robust_worst_rad: float | None
    n_scenarios: int

    worst_peak_tilt = deprecated_alias("worst_peak_tilt_rad", "worst_peak_tilt", "rad")
    nominal_peak_tilt = deprecated_alias("nominal_peak_tilt_rad", "nominal_peak_tilt", "rad")
    robust_worst = deprecated_alias("robust_worst_rad", "robust_worst", "rad")

    def at(self, lam: float) -> tuple[float, float]:
        """(worst, nominal) peak tilt at ``lam`` (rad), interpolated linearly between the grid."""
        return (
            float(np.interp(lam, self.lam, self.worst_peak_tilt_rad)),
            float(np.interp(lam, self.lam, self.nominal_peak_tilt_rad)),
        )

    def to_dict(self) -> dict:
        return {
            "lambda": self.lam.tolist(),
            "worst_peak_tilt_deg": np.degrees(self.worst_peak_tilt_rad).tolist(),
            "nominal_peak_tilt_deg": np.degrees(self.nominal_peak_tilt_rad).tolist(),
            "robust_lambda": self.robust_lam,
            "robust_worst_deg": None
            if self.robust_worst_rad is None
            else math.degrees(self.robust_worst_rad),
            "n_scenarios": self.n_scenarios,
        }

    def plot(self, ax=None):
        """Peak tilt (deg, log scale) vs lambda with the seed's 0, 0.5, 1 and the robust choice;
        legend outside the axes."""
        import matplotlib.pyplot as plt

        from .._plot import fix_margins, legend_right, plain_log

        own = ax is None
        fig = plt.figure(figsize=(8.0, 4.4)) if own else ax.figure
        ax = fig.add_subplot() if own else ax
        ax.semilogy(self.lam, np.degrees(self.worst_peak_tilt_rad), label="worst case over the set")
        ax.semilogy(self.lam, np.degrees(self.nominal_peak_tilt_rad), "--", label="nominal model")
        for k, lm in enumerate((0.0, 0.5, 1.0)):
            w, n = self.at(lm)
            ax.plot(
                [lm],
                [math.degrees(w)],
                "ko",
                ms=4,
                label="seed's lambda 0, 0.5, 1 (worst)" if k == 0 else None,
            )
            ax.plot(
                [lm],
                [max(math.degrees(n), 1e-12)],
                "ks",
                ms=4,
                mfc="none",
                label="seed's lambda 0, 0.5, 1 (nominal)" if k == 0 else None,
            )
        if self.robust_lam is not None:
            ax.plot(
                [self.robust_lam],
                [math.degrees(self.robust_worst_rad)],
                "r*",
                ms=10,
                label=f"robust lambda = {self.robust_lam:.3f}",
            )
        ax.set_xlabel("feedforward gain lambda (-)")
        ax.set_ylabel("peak tilt (deg)")
        plain_log(ax.yaxis)
        ax.set_title(
            f"Feedforward trade-off: peak tilt vs lambda ({self.n_scenarios} mismatch scenarios)",
            fontsize=10,
        )
        ax.grid(True, which="both", alpha=0.3)
        legend_right(ax)
        if own:
            fix_margins(fig, right=2.5)
        return fig


# --------------------------------------------------------------------------------------------
class _LP:
    """min tau s.t. |h + G v| <= tau on working rows; |hi + Gi v| <= limit."""

    def __init__(self, q: int, cap: int, cap_i: int, objective: str, limit: float | None):
        self.q, self.cap, self.cap_i, self.objective = q, cap, cap_i, objective
        self.v = cp.Variable(q)
        self.tau = cp.Variable()
        self.G = cp.Parameter((cap, q))
        self.h = cp.Parameter(cap)
        e = self.G @ self.v + self.h  # the objective's rows (tilt, or current)
        cons = [e <= self.tau, -e <= self.tau]
        if cap_i:  # current-limit rows
            self.Gi = cp.Parameter((cap_i, q))
            self.hi = cp.Parameter(cap_i)
            ei = self.Gi @ self.v + self.hi
            cons += [ei <= limit, -ei <= limit]
        self.prob = cp.Problem(cp.Minimize(self.tau), cons)

    def solve(self, G, h, Gi=None, hi=None):
        Gp = np.zeros((self.cap, self.q))
        hp = np.zeros(self.cap)
        Gp[: len(h)] = G
        hp[: len(h)] = h
        self.G.value, self.h.value = Gp, hp
        if self.cap_i:
            Gq = np.zeros((self.cap_i, self.q))
            hq = np.zeros(self.cap_i)
            if hi is not None:
                Gq[: len(hi)] = Gi
                hq[: len(hi)] = hi
            self.Gi.value, self.hi.value = Gq, hq
        _clarabel(self.prob)
        return self.prob


def _clarabel(prob) -> None:
    """Solve with Clarabel, named explicitly; a solver crash becomes a typed SolverFailure."""
    try:
        prob.solve(solver=cp.CLARABEL)
    except cp.error.SolverError as exc:
        raise SolverFailure(f"Clarabel failed: {exc}", status="solver_error") from exc


def _raise_status(prob, limit):
    st = prob.status
    if st == cp.OPTIMAL:
        return
    if st in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE) and limit is not None:
        raise LimitError(
            f"current_limit = {limit:g} A cannot be met by any gains over the scenario set "
            f"(solver status {st!r}); the bearing torque must come from some current"
        )
    raise SolverFailure(f"feedforward design: Clarabel returned status {st!r}", status=st)


def _peaks(Y: np.ndarray, rows) -> tuple[np.ndarray, np.ndarray]:
    """Per scenario: max |Y| over (rows, t), and the flat (p, t) index."""
    a = np.abs(Y[:, rows, :]).reshape(Y.shape[0], -1)
    j = np.argmax(a, axis=1)
    return a[np.arange(Y.shape[0]), j], j


def _solve(
    rs: ResponseSet,
    Tmap: np.ndarray,
    objective: str,
    current_limit: float | None,
    v0: np.ndarray,
    max_iter: int = 40,
    tol: float = 1e-7,
):
    """Cutting-plane / SOCP solve; returns (v, value, status, solve_time, iterations, rows).

    ``Tmap`` (K, q) maps the decision vector to the channel gains, or (S, K, q) one map per
    scenario (gains that depend on the scenario's speed)."""
    Y = rs.Y
    S, _, _p, T = Y.shape
    q = Tmap.shape[-1]
    tilt = [rs.index("beta"), rs.index("alpha")]
    cur = [j for j, o in enumerate(rs.outputs) if o.startswith("i_")]
    if (objective == "current" or current_limit is not None) and not cur:
        raise InputError("currents", "the responses carry no currents; evaluate with currents=True")
    if Tmap.ndim == 3:
        Yv = np.einsum("skpt,skq->sqpt", Y[:, 1:], Tmap)  # (S, q, p, T)
    else:
        Yv = np.einsum("skpt,kq->sqpt", Y[:, 1:], Tmap)
    Y0 = Y[:, 0]
    ys = max(np.abs(Y0[:, tilt]).max(), 1e-300)
    isc = max(np.abs(Y0[:, cur]).max(), 1e-300) if cur else 1.0
    lim_n = None if current_limit is None else current_limit / isc

    def resp(v):
        return Y0 + np.einsum("q,sqpt->spt", v, Yv)

    def rows_of(s, flat, outs):
        pp, tt = np.unravel_index(flat, (len(outs), T))
        po = np.asarray(outs)[pp]
        return Yv[s, :, po, tt], Y0[s, po, tt]

    solve_time = 0.0
    if objective == "rms":
        w = np.gradient(rs.t)
        w = w / w.sum()
        Z = np.concatenate([Yv[:, :, tilt], Y0[:, None, tilt]], axis=1) / ys  # (S, q+1, 2, T)
        Gm = np.einsum("sapt,sbpt,t->sab", Z, Z, w)
        ev, U = np.linalg.eigh(Gm)
        L = np.sqrt(np.maximum(ev, 0.0))[:, :, None] * np.transpose(U, (0, 2, 1))  # (S,q+1,q+1)
        v = cp.Variable(q)
        tau = cp.Variable()
        vv = cp.hstack([v, np.ones(1)])
        Lp = cp.Parameter((S * (q + 1), q + 1))
        Lp.value = L.reshape(S * (q + 1), q + 1)
        E = cp.reshape(Lp @ vv, (S, q + 1), order="C")
        cons = [cp.norm(E, 2, axis=1) <= tau]
        rows_i = []
        prob = None
        for it in range(1, max_iter + 1):
            extra = []
            if lim_n is not None and rows_i:
                Gi = np.array([r[0] for r in rows_i]) / isc
                hi = np.array([r[1] for r in rows_i]) / isc
                extra = [Gi @ v + hi <= lim_n, -(Gi @ v + hi) <= lim_n]
            prob = cp.Problem(cp.Minimize(tau), cons + extra)
            _clarabel(prob)
            solve_time += prob.solver_stats.solve_time or 0.0
            _raise_status(prob, current_limit)
            vs = np.asarray(v.value)
            if lim_n is None:
                return vs, float(tau.value) * ys, prob.status, solve_time, it, S
            yi = resp(vs)
            pk, j = _peaks(yi / isc, cur)
            bad = np.flatnonzero(pk > lim_n * (1 + tol))
            if bad.size == 0:
                return vs, float(tau.value) * ys, prob.status, solve_time, it, S + len(rows_i)
            for s in bad[np.argsort(-pk[bad])][:500]:
                rows_i.append(rows_of(s, j[s], cur))
        raise SolverFailure("cutting planes did not converge", status="max_iterations")

    # peak objectives: cutting planes
    main = tilt if objective == "peak" else cur
    msc = ys if objective == "peak" else isc
    rows_m: list = []
    rows_i: list = []
    seen_m, seen_i = set(), set()

    def add(store, seen, s, flat, outs):
        key = (int(s), int(flat))
        if key in seen:
            return False
        seen.add(key)
        store.append(rows_of(s, flat, outs))
        return True

    for vv in (np.zeros(q), v0):
        pk, j = _peaks(resp(vv), main)
        for s in range(S):
            add(rows_m, seen_m, s, j[s], main)
    cap = max(1024, 2 * len(rows_m))
    cap_i = 0 if lim_n is None or objective == "current" else 1024
    lp = _LP(q, cap, cap_i, objective, lim_n)
    for it in range(1, max_iter + 1):
        if len(rows_m) > lp.cap or (cap_i and len(rows_i) > lp.cap_i):
            lp = _LP(
                q,
                2 * max(lp.cap, len(rows_m)),
                2 * max(lp.cap_i, len(rows_i)) if cap_i else 0,
                objective,
                lim_n,
            )
        G = np.array([r[0] for r in rows_m]) / msc
        h = np.array([r[1] for r in rows_m]) / msc
        if lp.cap_i:
            Gi = np.array([r[0] for r in rows_i]).reshape(-1, q) / isc
            hi = np.array([r[1] for r in rows_i]).reshape(-1) / isc
        else:
            Gi = hi = None
        prob = lp.solve(G, h, Gi, hi)
        solve_time += prob.solver_stats.solve_time or 0.0
        _raise_status(prob, current_limit)
        vs = np.asarray(lp.v.value)
        tau = float(lp.tau.value)
        yv = resp(vs)
        pk, j = _peaks(yv / msc, main)
        bad = np.flatnonzero(pk > tau * (1 + tol) + 1e-12)
        newrows = 0
        for s in bad[np.argsort(-pk[bad])][:2000]:
            newrows += add(rows_m, seen_m, s, j[s], main)
        if lim_n is not None and objective != "current":
            pki, ji = _peaks(yv / isc, cur)
            badi = np.flatnonzero(pki > lim_n * (1 + tol))
            for s in badi[np.argsort(-pki[badi])][:2000]:
                newrows += add(rows_i, seen_i, s, ji[s], cur)
        if newrows == 0:
            if objective == "current" and lim_n is not None and tau > lim_n * (1 + 1e-6):
                raise LimitError(
                    f"current_limit = {current_limit:g} A cannot be met: the least worst-case "
                    f"peak current is {tau * isc:.4g} A"
                )
            return vs, tau * msc, prob.status, solve_time, it, len(rows_m) + len(rows_i)
    raise SolverFailure("cutting planes did not converge", status="max_iterations")


def _setup(design, profile, speed, sensors, scenarios, grid, currents, basis, **kw):
    sensors = sensor_model(design) if sensors is None else sensors
    scenarios = mismatch_set(design) if scenarios is None else scenarios
    rs = scenario_responses(
        design,
        profile,
        scenarios,
        speed=speed,
        basis=basis,
        sensors=sensors,
        grid=grid,
        currents=currents,
        **kw,
    )
    return sensors, scenarios, rs


def _nominal(scenarios: MismatchSet, sensors: SensorModel) -> MismatchSet:
    vals = []
    for n in scenarios.names:
        vals.append(sensors.gyro_delay if n == "gyro_delay" else 1.0)
    return MismatchSet(scenarios.names, np.array([vals]), dict(scenarios.ranges), 0, None)


def _design(
    design: Design,
    profile,
    basis: Sequence[str],
    Tmap: np.ndarray,
    v0: np.ndarray,
    *,
    speed,
    objective,
    current_limit,
    scenarios,
    sensors,
    grid,
    certify_n,
    certify_seed,
    lam_mode,
    **kw,
) -> RobustFeedforward:
    t_start = time.perf_counter()
    if objective not in OBJECTIVES:
        raise InputError("objective", f"expected one of {list(OBJECTIVES)}; got {objective!r}")
    if current_limit is not None and not (current_limit > 0 and math.isfinite(current_limit)):
        raise InputError("current_limit", f"must be a positive number of A; got {current_limit!r}")
    currents = objective == "current" or current_limit is not None
    sensors, scenarios, rs = _setup(
        design, profile, speed, sensors, scenarios, grid, currents, basis, **kw
    )
    v, val, status, st, it, nrows = _solve(rs, Tmap, objective, current_limit, v0)
    g = Tmap @ v
    y = rs.response(g)
    tilt = [rs.index("beta"), rs.index("alpha")]
    pk = np.abs(y[:, tilt]).max(axis=(1, 2))
    # the worst scenario under the tie rule (amb_design.model.ties): first among equal ones
    if objective == "peak":
        wi = argworst(pk)
    elif objective == "rms":
        w = np.gradient(rs.t) / np.ptp(rs.t)
        wi = argworst(np.einsum("spt,t->s", y[:, tilt] ** 2, w))
    else:
        cur = [j for j, o in enumerate(rs.outputs) if o.startswith("i_")]
        wi = argworst(np.abs(y[:, cur]).max(axis=(1, 2)))
    peak_cur = None
    if currents:
        cur = [j for j, o in enumerate(rs.outputs) if o.startswith("i_")]
        peak_cur = float(np.abs(y[:, cur]).max())
    nom = scenario_responses(
        design,
        profile,
        _nominal(scenarios, sensors),
        speed=speed,
        basis=basis,
        sensors=sensors,
        grid=grid,
        combined_gains=g,
        **kw,
    )
    nominal_peak = float(np.abs(nom.Y[0, 0, :2]).max())
    gains = dict(zip(basis, (float(x) for x in g), strict=True))
    cert = None
    res = RobustFeedforward(
        basis=tuple(basis),
        gains=gains,
        lam=float(v[0]) if lam_mode else None,
        objective=objective,
        worst=float(val),
        worst_peak_tilt_rad=float(pk.max()),
        nominal_peak_tilt_rad=nominal_peak,
        uncompensated_peak_tilt_rad=float(np.abs(rs.Y[:, 0, tilt]).max()),
        worst_peak_current=peak_cur,
        worst_scenario=scenarios.scenario(wi),
        worst_index=wi,
        status=str(status),
        solver="CLARABEL",
        solve_time=float(st),
        wall_time=0.0,
        iterations=int(it),
        n_scenarios=len(scenarios),
        n_rows=int(nrows),
        current_limit=current_limit,
        t=rs.t,
        worst_tilt_rad=y[wi, 0],
        worst_tilt_uncompensated_rad=rs.Y[wi, 0, 0],
    )
    if certify_n:
        cert = certify(
            res,
            design,
            profile,
            n=certify_n,
            seed=certify_seed,
            speed=speed,
            sensors=sensors,
            ranges=scenarios.ranges,
            grid=grid,
            **kw,
        )
    import dataclasses

    return dataclasses.replace(res, certification=cert, wall_time=time.perf_counter() - t_start)


@speed_checked()
def robust_lambda(
    design: Design,
    profile,
    *,
    speed: float | None = None,
    objective: str = "peak",
    current_limit: float | None = None,
    scenarios: MismatchSet | None = None,
    sensors: SensorModel | None = None,
    grid: TimeGrid | None = None,
    certify_n: int | None = 0,
    certify_seed: int | None = None,
    **kw,
) -> RobustFeedforward:
    """The seed's compensator with the lambda that minimizes the worst case over mismatch.

    The channel gains are tied: ``rate = lambda*rate_gain``, ``accel = lambda*accel_gain``
    (``design.feedforward``).

    Parameters
    ----------
    design : Design
        Believed design.
    profile : RateProfile
        Maneuver (e.g. ``amb_design.maneuver.profiles.maneuver_A()``).
    speed : float, optional
        Nominal rotor speed (rad/s).
    objective : {"peak", "rms", "current"}
        Worst-case peak tilt, RMS tilt over the grid, or peak control current.
    current_limit : float, optional
        Bound on |control current| of every channel at every grid time and scenario (A).
    scenarios : MismatchSet, optional
        Design scenarios; :func:`mismatch_set` of the design by default.
    sensors : SensorModel, optional
    grid : TimeGrid, optional
    certify_n : int, optional
        Fresh scenarios for :func:`certify` (0: none).
    certify_seed : int, optional
        Seed of that sample (``design.feedforward.seed + 1`` by default).
    **kw
        ``inversion_bandwidth``, ``lead_time``, ``chunk`` for the responses.

    Returns
    -------
    RobustFeedforward

    Raises
    ------
    SolverFailure
        Clarabel status other than optimal (``.status`` carries it).
    LimitError
        ``current_limit`` cannot be met.

    Examples
    --------
    >>> import amb_design as amb
    >>> from amb_design.maneuver.profiles import maneuver_A
    >>> from amb_design.feedforward import mismatch_set
    >>> d = amb.load_design()
    >>> sc = mismatch_set(d, n=20, seed=0)
    >>> r = robust_lambda(d, maneuver_A(), scenarios=sc)
    >>> r.status, 0.8 < r.lam < 1.2
    ('optimal', True)
    """
    f = design.feedforward
    basis = ("rate", "accel")
    Tmap = np.array([[f.rate_gain], [f.accel_gain]])
    return _design(
        design,
        profile,
        basis,
        Tmap,
        np.array([1.0]),
        speed=speed,
        objective=objective,
        current_limit=current_limit,
        scenarios=scenarios,
        sensors=sensors,
        grid=grid,
        certify_n=certify_n,
        certify_seed=certify_seed,
        lam_mode=True,
        **kw,
    )


@speed_checked()
def robust_gains(
    design: Design,
    profile,
    *,
    basis: Sequence[str] = DYNAMIC_BASIS,
    speed: float | None = None,
    objective: str = "peak",
    current_limit: float | None = None,
    scenarios: MismatchSet | None = None,
    sensors: SensorModel | None = None,
    grid: TimeGrid | None = None,
    certify_n: int | None = 0,
    certify_seed: int | None = None,
    **kw,
) -> RobustFeedforward:
    """Independent gains on a basis of compensator channels, minimizing the worst case.

    With ``basis=("rate", "accel")`` the two seed channels get separate gains; the default
    (:data:`DYNAMIC_BASIS`) adds lead terms (rate advanced by one and two derivatives, the
    acceleration by one, time scale ``lead_time`` = 1 ms) that absorb gyro delay and amplifier
    mismatch: the *dynamic feedforward*. Parameters, returns and errors as
    :func:`robust_lambda`.

    Examples
    --------
    >>> import amb_design as amb
    >>> from amb_design.maneuver.profiles import maneuver_A
    >>> from amb_design.feedforward import mismatch_set
    >>> d = amb.load_design()
    >>> r = robust_gains(d, maneuver_A(), basis=("rate", "accel"),
    ...                  scenarios=mismatch_set(d, n=10, seed=0))
    >>> sorted(r.gains)
    ['accel', 'rate']
    """
    from .compensator import _check_basis

    basis = _check_basis(basis)
    K = len(basis)
    v0 = np.array([1.0 if b in ("rate", "accel") else 0.0 for b in basis])
    return _design(
        design,
        profile,
        basis,
        np.eye(K),
        v0,
        speed=speed,
        objective=objective,
        current_limit=current_limit,
        scenarios=scenarios,
        sensors=sensors,
        grid=grid,
        certify_n=certify_n,
        certify_seed=certify_seed,
        lam_mode=False,
        **kw,
    )


def certify(
    result: RobustFeedforward,
    design: Design,
    profile,
    *,
    scenarios: MismatchSet | None = None,
    n: int | None = None,
    seed: int | None = None,
    ranges=None,
    speed: float | None = None,
    sensors: SensorModel | None = None,
    grid: TimeGrid | None = None,
    **kw,
) -> Certification:
    """Evaluate chosen gains on a fresh, larger scenario sample (vertices included).

    Parameters
    ----------
    result : RobustFeedforward
    design, profile
        As for the design.
    scenarios : MismatchSet, optional
        The certification set; else ``n`` (``design.feedforward.n_certify``) random scenarios
        with ``seed`` (``design.feedforward.seed + 1``) from ``ranges`` (the design's set).

    Returns
    -------
    Certification
    """
    t0 = time.perf_counter()
    if scenarios is None:
        n = design.feedforward.n_certify if n is None else n
        seed = design.feedforward.seed + 1 if seed is None else seed
        scenarios = mismatch_set(design, ranges=ranges, n=n, seed=seed)
    sensors = sensor_model(design) if sensors is None else sensors
    g = [result.gains[b] for b in result.basis]
    rs = scenario_responses(
        design,
        profile,
        scenarios,
        speed=speed,
        basis=result.basis,
        sensors=sensors,
        grid=grid,
        combined_gains=g,
        **kw,
    )
    pk = np.abs(rs.Y[:, 0, :2]).max(axis=(1, 2))
    wi = argworst(pk)
    return Certification(
        n=len(scenarios),
        worst_peak_tilt_rad=float(pk[wi]),
        worst_scenario=scenarios.scenario(wi),
        optimized_peak_tilt_rad=result.worst_peak_tilt_rad,
        seed=scenarios.seed,
        wall_time=time.perf_counter() - t0,
    )


@speed_checked()
def max_abs_affine(a, b, lams, stride: int = 6) -> np.ndarray:
    """``[max |a + lam b| for lam in lams]`` (``a``, ``b`` arrays of one shape), exactly (the
    same floats as the plain loop), with most of the loop's passes over the data skipped.

    ``|a_i + lam b_i|`` is convex in ``lam``, so on ``[l1, l2]`` it is at most the larger of
    its two end values. Every ``stride``-th ``lam`` (sorted) is evaluated on all the data; in
    between, a sample whose end-value bound is below a lower bound of the maximum (the
    end-points' maximizers evaluated inside) cannot be the maximum and is skipped.

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> a, b, lams = rng.normal(size=(3, 500)), rng.normal(size=(3, 500)), np.linspace(0, 2, 41)
    >>> bool(np.array_equal(max_abs_affine(a, b, lams), [np.abs(a + x * b).max() for x in lams]))
    True
    """
    A, B = np.asarray(a, float).ravel(), np.asarray(b, float).ravel()
    lams = np.asarray(lams, float)
    out = np.empty(lams.size)
    if not A.size or lams.size <= 2:
        for n, lm in enumerate(lams):
            out[n] = np.abs(A + lm * B).max() if A.size else -np.inf
        return out
    order = np.argsort(lams, kind="stable")
    ends = sorted({*range(0, lams.size, max(1, int(stride))), lams.size - 1})
    prev = None  # (index, |a + lam b|, its argmax) at the previous end (one array held)
    for e in ends:
        f = np.abs(A + lams[order[e]] * B)
        i = int(np.argmax(f))
        out[order[e]] = f[i]
        if prev is not None and e - prev[0] >= 2:
            e1, f1, i1 = prev
            inner = lams[order[e1 + 1 : e]]
            cand = np.array([i1, i])
            lower = np.abs(A[cand][None] + inner[:, None] * B[cand][None]).max(axis=1).min()
            # a relative 1e-12 of slack: the bound holds for exact numbers, floats may round
            keep = np.flatnonzero(np.maximum(f1, f) >= lower * (1 - 1e-12))
            Ak, Bk = A[keep], B[keep]
            for n, lm in zip(order[e1 + 1 : e], inner, strict=True):
                out[n] = np.abs(Ak + lm * Bk).max()
        prev = (e, f, i)
    return out


def tradeoff_curve(
    design: Design,
    profile,
    lams: Sequence[float] | None = None,
    *,
    scenarios: MismatchSet | None = None,
    robust: RobustFeedforward | None = None,
    speed: float | None = None,
    sensors: SensorModel | None = None,
    grid: TimeGrid | None = None,
    **kw,
) -> TradeoffCurve:
    """Worst-case (over ``scenarios``) and nominal peak tilt vs lambda (seed compensator).

    Parameters
    ----------
    lams : sequence of float, optional
        Default ``linspace(0, 1.2, 121)``.
    robust : RobustFeedforward, optional
        A :func:`robust_lambda` result to mark.

    Examples
    --------
    >>> import amb_design as amb
    >>> from amb_design.maneuver.profiles import maneuver_A
    >>> from amb_design.feedforward import mismatch_set
    >>> d = amb.load_design()
    >>> c = tradeoff_curve(d, maneuver_A(), [0.0, 0.5, 1.0], scenarios=mismatch_set(d, n=5))
    >>> bool(c.worst_peak_tilt_rad[2] < c.worst_peak_tilt_rad[1] < c.worst_peak_tilt_rad[0])
    True
    """
    lams = np.linspace(0.0, 1.2, 121) if lams is None else np.asarray(lams, float)
    f = design.feedforward
    sensors = sensor_model(design) if sensors is None else sensors
    scenarios = mismatch_set(design) if scenarios is None else scenarios
    basis = ("rate", "accel")
    u = np.array([f.rate_gain, f.accel_gain])
    out = []
    for sc in (scenarios, _nominal(scenarios, sensors)):
        rs = scenario_responses(
            design, profile, sc, speed=speed, basis=basis, sensors=sensors, grid=grid, **kw
        )
        Y0 = rs.Y[:, 0, :2]
        Y1 = np.einsum("k,skpt->spt", u, rs.Y[:, 1:, :2])
        out.append(max_abs_affine(Y0, Y1, lams))
    return TradeoffCurve(
        lam=lams,
        worst_peak_tilt_rad=out[0],
        nominal_peak_tilt_rad=out[1],
        robust_lam=None if robust is None or robust.lam is None else float(robust.lam),
        robust_worst_rad=None if robust is None else float(robust.worst_peak_tilt_rad),
        n_scenarios=len(scenarios),
    )
