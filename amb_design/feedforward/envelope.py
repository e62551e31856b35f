"""One robust feedforward over the whole operating envelope: speeds x maneuvers x mismatch.

The design points are every (speed, maneuver, mismatch scenario) of a speed grid over the
envelope, the maneuvers (the seed's A and B, or any :class:`~amb_design.maneuver.RateProfile`,
e.g. a CSV history) and a mismatch set. At each point the tilt is affine in the compensator
gains (:mod:`~amb_design.feedforward.response`), and the gains may depend on the speed
through a fixed parametrization, still linear in the decision variables:

* ``"lambda"``: one lambda scaling the design's ``rate_gain`` and ``accel_gain``;
* ``"lambda_affine"``: ``lambda(W) = l0 + l1*W`` (W the rotor speed, rad/s);
* ``"channels"``: one gain per channel of ``basis`` (the seed's two, or the dynamic basis
  with lead terms, :data:`~amb_design.feedforward.DYNAMIC_BASIS`);
* ``"channels_affine"``: each channel's gain ``g0 + g1*W``.

So the worst-case peak tilt over all points is again a linear program (cutting planes,
cvxpy + Clarabel, the solver of :mod:`~amb_design.feedforward.robust`).

Cost. The responses of every point come from one scenario batch per maneuver: the structured
scaling carries the speed like any mismatch factor and the rate channels' responses scale with
the believed speed (:func:`~amb_design.feedforward.scenario_responses` with one speed per
scenario), so the basis responses are computed once per point and reused by every
parametrization and every LP iteration (superposition: the response is linear in the gains).
The work is linear in speeds x maneuvers x scenarios.

Certification. The chosen gains are evaluated on a fresh sample of the same envelope: speeds
drawn uniformly over the range (its two ends always in), mismatch scenarios drawn from the same
box (its vertices at both ends of the range), on every maneuver, tilt and control current. The
worst found is a sample's worst, a lower bound of the true worst over the continuous envelope
(the speed is sampled, not searched), and is labelled so. :func:`certify_envelope` evaluates
any gains on a given sample, e.g. a single-point design's on the envelope's.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from .._repr import deprecated_alias, short_repr
from ..design import RPM, Design
from ..errors import InputError
from ..model.ties import argworst
from .compensator import BASIS, SensorModel, _check_basis, sensor_model
from .mismatch import MismatchSet, mismatch_set
from .response import ResponseSet, TimeGrid, scenario_responses
from .robust import RobustFeedforward, _solve

__all__ = [
    "DESIGN_ENVELOPE_SIZES",
    "ENVELOPE_GAINS",
    "DesignEnvelope",
    "EnvelopeCertification",
    "EnvelopeFeedforward",
    "EnvelopeSample",
    "certify_envelope",
    "design_envelope",
    "envelope_gains",
    "envelope_sample",
]

#: The parametrizations of the gains over speed.
ENVELOPE_GAINS = ("lambda", "lambda_affine", "channels", "channels_affine")


def _profiles(profiles) -> tuple:
    from ..maneuver import RateProfile, maneuver_A, maneuver_B

    if profiles is None:
        profiles = ("A", "B")
    if isinstance(profiles, (str, RateProfile)):
        profiles = (profiles,)
    out = []
    for p in profiles:
        if isinstance(p, RateProfile):
            out.append(p)
        elif p in ("A", "B"):
            out.append((maneuver_A if p == "A" else maneuver_B)("x"))
        else:
            raise InputError("profiles", f"expected 'A', 'B' or RateProfile objects; got {p!r}")
    if not out:
        raise InputError("profiles", "expected at least one maneuver")
    names = [p.name for p in out]
    if len(set(names)) != len(names):
        raise InputError("profiles", f"maneuver names must differ; got {names}")
    return tuple(out)


def _speed_range(design: Design, speeds) -> tuple[float, float]:
    lo, hi = (design.speed.min, design.speed.max) if speeds is None else speeds
    lo, hi = float(lo), float(hi)
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 <= lo <= hi and hi > 0):
        raise InputError(
            "speeds",
            f"expected a range (low, high) of rotor speeds in rad/s, 0 <= low <= high; "
            f"got {speeds!r}",
        )
    return lo, hi


def _gain_map(design: Design, basis, gains: str, W: np.ndarray, W_ref: float) -> np.ndarray:
    """(S, K, q) map from the decision vector to the channel gains at each point's speed."""
    K = len(basis)
    w = W / W_ref
    if gains in ("lambda", "lambda_affine"):
        f = design.feedforward
        u = np.array([{"rate": f.rate_gain, "accel": f.accel_gain}[b] for b in basis])
        cols = [np.broadcast_to(u, (W.size, K))]
        if gains == "lambda_affine":
            cols.append(u[None, :] * w[:, None])
    else:
        cols = [np.broadcast_to(np.eye(K), (W.size, K, K))]
        if gains == "channels_affine":
            cols.append(np.eye(K)[None] * w[:, None, None])
        return np.concatenate(cols, axis=2)
    return np.stack(cols, axis=2)


def _names(basis, gains: str) -> tuple[str, ...]:
    if gains == "lambda":
        return ("lambda",)
    if gains == "lambda_affine":
        return ("l0", "l1")
    if gains == "channels":
        return tuple(basis)
    return tuple(f"{b}_0" for b in basis) + tuple(f"{b}_1" for b in basis)


# --------------------------------------------------------------------------------------------
@short_repr
@dataclass(frozen=True)
class EnvelopeSample:
    """Points of an envelope: a speed (rad/s) and a mismatch scenario each, per maneuver.

    Attributes
    ----------
    speeds : (N,) ndarray
        rad/s.
    scenarios : MismatchSet
        One row per point.
    speed_range : (float, float)
    seed : int or None
    """

    speeds: np.ndarray
    scenarios: MismatchSet
    speed_range: tuple[float, float]
    seed: int | None

    def __len__(self) -> int:
        return int(self.speeds.size)


def envelope_sample(
    design: Design,
    n: int,
    *,
    speeds=None,
    ranges: Mapping[str, tuple[float, float]] | None = None,
    seed: int | None = None,
) -> EnvelopeSample:
    """A fresh sample of an envelope: the mismatch box's vertices at both ends of the speed
    range, then ``n`` points with a speed uniform over the range and a scenario uniform in the
    box.

    Parameters
    ----------
    design : Design
    n : int
        Random points (besides the vertices at the two ends).
    speeds : (float, float), optional
        Speed range (rad/s); the design's by default.
    ranges : mapping, optional
        The mismatch box; the design's ``[feedforward.mismatch]`` (or the default set).
    seed : int, optional
        ``design.feedforward.seed + 1`` by default.

    Examples
    --------
    >>> import amb_design as amb
    >>> s = envelope_sample(amb.load_design(), 10, speeds=(2000 * amb.RPM, 4000 * amb.RPM))
    >>> len(s), round(float(s.speeds.min() / amb.RPM)), round(float(s.speeds.max() / amb.RPM))
    (138, 2000, 4000)
    """
    lo, hi = _speed_range(design, speeds)
    seed = design.feedforward.seed + 1 if seed is None else int(seed)
    if not (isinstance(n, int | np.integer) and n >= 0):
        raise InputError("n", f"expected a whole number >= 0; got {n!r}")
    box = mismatch_set(design, ranges=ranges, n=int(n), seed=seed)
    nv = box.n_vertices
    verts = box.subset(np.arange(nv))
    rnd = box.subset(np.arange(nv, len(box)))
    rng = np.random.default_rng([seed, 1])
    W = np.concatenate([np.full(nv, lo), np.full(nv, hi), lo + (hi - lo) * rng.random(len(rnd))])
    sc = verts.union(verts).union(rnd) if nv else rnd
    return EnvelopeSample(W, sc, (lo, hi), seed)


@short_repr
@dataclass(frozen=True)
class EnvelopeCertification:
    """Gains evaluated on an envelope sample (a lower bound of the envelope's worst case).

    Attributes
    ----------
    n : int
        Points per maneuver.
    profiles : tuple of str
    worst_peak_tilt_rad : float
        rad, over points, maneuvers, grid times and both tilt axes.
    worst_peak_current : float
        A, peak |control current| of any channel.
    worst : dict
        Where the worst tilt was found: speed (rpm), maneuver, scenario.
    worst_current : dict
        Where the worst current was found.
    per_profile : dict
        Maneuver -> (worst tilt rad, worst current A).
    speeds : ndarray
        The sample's speeds (rad/s).
    peak_tilt : ndarray (len(profiles), n)
        Peak tilt (rad) of each point, per maneuver (for the plot).
    seed : int or None
    wall_time : float
        s.
    """

    n: int
    profiles: tuple[str, ...]
    worst_peak_tilt_rad: float
    worst_peak_current: float
    worst: dict
    worst_current: dict
    per_profile: dict
    speeds: np.ndarray = field(repr=False)
    peak_tilt: np.ndarray = field(repr=False)
    seed: int | None = None
    wall_time: float = 0.0

    worst_peak_tilt = deprecated_alias("worst_peak_tilt_rad", "worst_peak_tilt", "rad")

    def to_dict(self) -> dict:
        return {
            "n": self.n,
            "profiles": list(self.profiles),
            "worst_peak_tilt_deg": math.degrees(self.worst_peak_tilt_rad),
            "worst_peak_current_A": float(self.worst_peak_current),
            "worst": dict(self.worst),
            "worst_current": dict(self.worst_current),
            "per_profile": {
                k: {"worst_peak_tilt_deg": math.degrees(a), "worst_peak_current_A": float(b)}
                for k, (a, b) in self.per_profile.items()
            },
            "seed": self.seed,
            "wall_time_s": self.wall_time,
            "method": "sampled envelope (a lower bound of the worst over the continuous range)",
        }

    def plot(self, ax=None, label: str = ""):
        """Peak tilt (deg, log) of each sampled point against its speed (rpm), per maneuver."""
        import matplotlib.pyplot as plt

        fig = plt.figure() if ax is None else ax.figure
        ax = fig.add_subplot() if ax is None else ax
        for k, name in enumerate(self.profiles):
            ax.semilogy(
                self.speeds / RPM,
                np.degrees(self.peak_tilt[k]),
                ".",
                ms=2,
                label=f"{label}{name}",
            )
        ax.set_xlabel("rotor speed (rpm)")
        ax.set_ylabel("peak tilt (deg)")
        ax.legend(loc="best", fontsize=8)
        return fig


@short_repr
@dataclass(frozen=True)
class EnvelopeFeedforward:
    """One robust feedforward over an envelope (see the module docstring).

    Attributes
    ----------
    basis : tuple of str
    gains_kind : str
        One of :data:`ENVELOPE_GAINS`.
    coefficients : dict
        Decision variables by name: ``lambda``; ``l0``, ``l1`` (``l1`` per rad/s); a gain per
        channel; ``<channel>_0``, ``<channel>_1`` (per rad/s).
    speed_range : (float, float)
        rad/s.
    design_speeds : ndarray
        The speed grid of the design points (rad/s).
    profiles : tuple of str
        Maneuver names.
    n_scenarios : int
        Mismatch scenarios per (speed, maneuver).
    worst_peak_tilt_rad : float
        rad, over the design points.
    uncompensated_peak_tilt_rad : float
        rad, the same points without feedforward.
    worst_peak_current : float or None
        A, when currents were evaluated.
    worst : dict
        Where the design points' worst tilt is (speed rpm, maneuver, scenario).
    objective : str
        ``"peak"`` (tilt) or ``"current"``.
    optimum : float
        The LP's optimal value: worst peak tilt (rad) or worst peak current (A).
    status, solver : str
    solve_time, wall_time : float
        s.
    iterations, n_rows : int
    certification : EnvelopeCertification or None
    unit_gains : tuple of float
        The channel gains per unit lambda (the design's ``rate_gain``, ``accel_gain``).
    """

    basis: tuple[str, ...]
    gains_kind: str
    coefficients: dict
    speed_range: tuple[float, float]
    design_speeds: np.ndarray = field(repr=False)
    profiles: tuple[str, ...] = ()
    n_scenarios: int = 0
    worst_peak_tilt_rad: float = 0.0
    uncompensated_peak_tilt_rad: float = 0.0
    worst_peak_current: float | None = None
    worst: dict = field(default_factory=dict)
    objective: str = "peak"
    optimum: float = 0.0
    status: str = ""
    solver: str = "CLARABEL"
    solve_time: float = 0.0
    wall_time: float = 0.0
    iterations: int = 0
    n_rows: int = 0
    certification: EnvelopeCertification | None = None
    unit_gains: tuple[float, ...] = (1.0, 1.0)

    worst_peak_tilt = deprecated_alias("worst_peak_tilt_rad", "worst_peak_tilt", "rad")
    uncompensated_peak_tilt = deprecated_alias(
        "uncompensated_peak_tilt_rad", "uncompensated_peak_tilt", "rad"
    )

    def gains(self, speed: float) -> dict[str, float]:
        """The gain per channel at rotor speed ``speed`` (rad/s)."""
        c, W = self.coefficients, float(speed)
        if self.gains_kind in ("lambda", "lambda_affine"):
            lam = self.lam(W)
            return {b: lam * u for b, u in zip(self.basis, self.unit_gains, strict=True)}
        if self.gains_kind == "channels":
            return {b: float(c[b]) for b in self.basis}
        return {b: float(c[f"{b}_0"] + c[f"{b}_1"] * W) for b in self.basis}

    def lam(self, speed: float) -> float | None:
        """lambda at ``speed`` (rad/s) for the lambda parametrizations, else None."""
        c = self.coefficients
        if self.gains_kind == "lambda":
            return float(c["lambda"])
        if self.gains_kind == "lambda_affine":
            return float(c["l0"] + c["l1"] * speed)
        return None

    def to_dict(self) -> dict:
        lo, hi = self.speed_range
        return {
            "basis": list(self.basis),
            "gains": self.gains_kind,
            "coefficients": {k: float(v) for k, v in self.coefficients.items()},
            "speed_range_rpm": [lo / RPM, hi / RPM],
            "design_speeds_rpm": [float(w / RPM) for w in self.design_speeds],
            "profiles": list(self.profiles),
            "n_scenarios": self.n_scenarios,
            "worst_peak_tilt_deg": math.degrees(self.worst_peak_tilt_rad),
            "uncompensated_peak_tilt_deg": math.degrees(self.uncompensated_peak_tilt_rad),
            "worst_peak_current_A": self.worst_peak_current,
            "worst": dict(self.worst),
            "objective": self.objective,
            "optimum": self.optimum,
            "status": self.status,
            "solver": self.solver,
            "solve_time_s": self.solve_time,
            "wall_time_s": self.wall_time,
            "iterations": self.iterations,
            "n_rows": self.n_rows,
            "certification": None if self.certification is None else self.certification.to_dict(),
        }

    def _repr_html_(self) -> str:
        c = ", ".join(f"{k} = {v:.5g}" for k, v in self.coefficients.items())
        lo, hi = self.speed_range
        cert = ""
        if self.certification is not None:
            cc = self.certification
            cert = (
                f"; certified on {cc.n} points per maneuver: "
                f"{math.degrees(cc.worst_peak_tilt_rad):.4g} deg, {cc.worst_peak_current:.4g} A"
            )
        return (
            f"<b>EnvelopeFeedforward</b> ({self.gains_kind}, {self.solver} {self.status}): {c}; "
            f"{lo / RPM:.0f}-{hi / RPM:.0f} rpm x {list(self.profiles)}: worst peak tilt "
            f"{math.degrees(self.worst_peak_tilt_rad):.4g} deg (uncompensated "
            f"{math.degrees(self.uncompensated_peak_tilt_rad):.4g}){cert}"
        )

    def plot(self, ax=None):
        """The certification sample's peak tilt against speed, per maneuver."""
        if self.certification is None:
            raise InputError("certification", "no certification to plot: certify_n = 0")
        return self.certification.plot(ax)


# --------------------------------------------------------------------------------------------
def _stack(sets: Sequence[ResponseSet]) -> ResponseSet:
    """Response sets of several maneuvers as one (times padded with zeros: a peak objective
    is blind to them)."""
    T = max(r.Y.shape[-1] for r in sets)
    Y = np.concatenate([np.pad(r.Y, [(0, 0)] * 3 + [(0, T - r.Y.shape[-1])]) for r in sets], axis=0)
    sc = sets[0].scenarios
    for r in sets[1:]:
        sc = sc.union(r.scenarios)
    return ResponseSet(
        np.arange(T, dtype=float),
        sets[0].outputs,
        sets[0].basis,
        Y,
        sc,
        max(r.cond_max for r in sets),
        max(r.n_reduced for r in sets),
        np.concatenate([r.speeds for r in sets]),
    )


def envelope_gains(
    design: Design,
    profiles=None,
    *,
    speeds=None,
    n_speeds: int = 5,
    gains: str = "lambda",
    basis: Sequence[str] | None = None,
    scenarios: MismatchSet | None = None,
    n_scenarios: int = 200,
    objective: str = "peak",
    current_limit: float | None = None,
    sensors: SensorModel | None = None,
    grid: TimeGrid | None = None,
    certify_n: int = 0,
    certify_seed: int | None = None,
    **kw,
) -> EnvelopeFeedforward:
    """The feedforward gains minimizing the worst peak tilt over an envelope.

    Parameters
    ----------
    design : Design
        The believed design (continuous or sampled; prescribed or eq21 base).
    profiles : sequence of {"A", "B"} or RateProfile, optional
        The maneuvers (default A and B about x); CSV histories via
        :func:`~amb_design.maneuver.profile_from_csv`.
    speeds : (float, float), optional
        Speed range (rad/s); the design's by default.
    n_speeds : int
        Design speeds, equally spaced over the range, both ends included.
    gains : str
        One of :data:`ENVELOPE_GAINS`.
    basis : sequence of str, optional
        Channels; ``("rate", "accel")`` by default (required by the lambda kinds).
    scenarios : MismatchSet, optional
        Mismatch scenarios used at every design speed and maneuver; else the design's box's
        vertices plus ``n_scenarios`` random ones.
    objective : {"peak", "current"}
    current_limit : float, optional
        A, at every design point and grid time.
    certify_n : int
        Random points per maneuver of the fresh certification sample (0: none).
    **kw
        ``inversion_bandwidth``, ``lead_time``, ``chunk``.

    Returns
    -------
    EnvelopeFeedforward

    Raises
    ------
    SolverFailure, LimitError
        As :func:`~amb_design.feedforward.robust_lambda`.

    Examples
    --------
    >>> import amb_design as amb
    >>> from amb_design.feedforward import mismatch_set
    >>> d = amb.load_design()
    >>> r = envelope_gains(d, ["A"], speeds=(2000 * amb.RPM, 4000 * amb.RPM), n_speeds=2,
    ...                    gains="lambda_affine", scenarios=mismatch_set(d, n=4, seed=0))
    >>> r.status, sorted(r.coefficients), 0.9 < r.lam(3000 * amb.RPM) < 1.1
    ('optimal', ['l0', 'l1'], True)
    """
    t_start = time.perf_counter()
    profs = _profiles(profiles)
    if gains not in ENVELOPE_GAINS:
        raise InputError("gains", f"expected one of {list(ENVELOPE_GAINS)}; got {gains!r}")
    basis = ("rate", "accel") if basis is None else _check_basis(basis)
    if gains.startswith("lambda") and tuple(basis) != ("rate", "accel"):
        raise InputError(
            "basis", f"the lambda kinds scale the seed's channels ('rate', 'accel'); got {basis}"
        )
    if objective not in ("peak", "current"):
        raise InputError("objective", f"expected 'peak' or 'current'; got {objective!r}")
    if not (isinstance(n_speeds, int | np.integer) and n_speeds >= 1):
        raise InputError("n_speeds", f"expected a whole number >= 1; got {n_speeds!r}")
    lo, hi = _speed_range(design, speeds)
    if gains.endswith("_affine") and (n_speeds < 2 or hi == lo):
        raise InputError("n_speeds", "an affine dependence on speed needs >= 2 distinct speeds")
    if current_limit is not None and not (current_limit > 0 and math.isfinite(current_limit)):
        raise InputError("current_limit", f"must be a positive number of A; got {current_limit!r}")
    sensors = sensor_model(design) if sensors is None else sensors
    sc = mismatch_set(design, n=n_scenarios) if scenarios is None else scenarios
    Ws = np.linspace(lo, hi, int(n_speeds)) if n_speeds > 1 else np.array([hi])
    Wref = hi
    # every (speed, scenario) of one maneuver in one batch: one speed per scenario
    rows = np.tile(np.arange(len(sc)), Ws.size)
    pts = sc.subset(rows)
    W = np.repeat(Ws, len(sc))
    currents = objective == "current" or current_limit is not None
    sets = [
        scenario_responses(
            design,
            p,
            pts,
            speed=W,
            basis=basis,
            sensors=sensors,
            grid=grid,
            currents=currents,
            **kw,
        )
        for p in profs
    ]
    rs = _stack(sets)
    Tmap = _gain_map(design, basis, gains, rs.speeds, Wref)
    q = Tmap.shape[-1]
    v0 = np.zeros(q)
    v0[0] = 1.0 if gains.startswith("lambda") else 0.0
    if not gains.startswith("lambda"):
        for k, b in enumerate(basis):
            v0[k] = 1.0 if b in ("rate", "accel") else 0.0
    v, optimum, status, st, it, nrows = _solve(rs, Tmap, objective, current_limit, v0)
    g = np.einsum("skq,q->sk", Tmap, v)
    y = rs.response(g)
    tilt = [rs.index("beta"), rs.index("alpha")]
    pk = np.abs(y[:, tilt]).max(axis=(1, 2))
    wi = argworst(pk)
    n_per = len(pts)
    peak_cur = None
    if currents:
        cur = [j for j, o in enumerate(rs.outputs) if o.startswith("i_")]
        peak_cur = float(np.abs(y[:, cur]).max())
    names = _names(basis, gains)
    coef = {}
    for k, nm in enumerate(names):
        coef[nm] = float(v[k] / Wref) if (nm == "l1" or nm.endswith("_1")) else float(v[k])
    res = EnvelopeFeedforward(
        basis=tuple(basis),
        gains_kind=gains,
        coefficients=coef,
        speed_range=(lo, hi),
        design_speeds=Ws,
        profiles=tuple(p.name for p in profs),
        n_scenarios=len(sc),
        worst_peak_tilt_rad=float(pk.max()),
        uncompensated_peak_tilt_rad=float(np.abs(rs.Y[:, 0, tilt]).max()),
        worst_peak_current=peak_cur,
        worst={
            "speed_rpm": float(rs.speeds[wi] / RPM),
            "maneuver": profs[wi // n_per].name,
            "scenario": pts.scenario(wi % n_per),
        },
        objective=objective,
        optimum=float(optimum),
        status=str(status),
        solve_time=float(st),
        iterations=int(it),
        n_rows=int(nrows),
        unit_gains=(design.feedforward.rate_gain, design.feedforward.accel_gain),
    )
    cert = None
    if certify_n:
        sample = envelope_sample(
            design, int(certify_n), speeds=(lo, hi), ranges=sc.ranges, seed=certify_seed
        )
        cert = certify_envelope(res, design, profs, sample, sensors=sensors, grid=grid, **kw)
    return dataclasses.replace(res, certification=cert, wall_time=time.perf_counter() - t_start)


def certify_envelope(
    result,
    design: Design,
    profiles,
    sample: EnvelopeSample,
    *,
    sensors: SensorModel | None = None,
    grid: TimeGrid | None = None,
    **kw,
) -> EnvelopeCertification:
    """Evaluate gains on every point of an envelope sample, for every maneuver: peak tilt and
    peak control current.

    Parameters
    ----------
    result : EnvelopeFeedforward, RobustFeedforward or mapping
        Gains over speed (an envelope design), constant gains (a single-point design) or a
        mapping channel -> gain.
    design : Design
    profiles : sequence of {"A", "B"} or RateProfile
    sample : EnvelopeSample
        From :func:`envelope_sample`.

    Returns
    -------
    EnvelopeCertification
    """
    t0 = time.perf_counter()
    profs = _profiles(profiles)
    sensors = sensor_model(design) if sensors is None else sensors
    if isinstance(result, EnvelopeFeedforward):
        basis = result.basis
        G = np.array([[result.gains(w)[b] for b in basis] for w in sample.speeds])
    elif isinstance(result, RobustFeedforward):
        basis = result.basis
        G = np.broadcast_to([result.gains[b] for b in basis], (len(sample), len(basis)))
    elif isinstance(result, Mapping):
        basis = _check_basis(tuple(result))
        G = np.broadcast_to([float(result[b]) for b in basis], (len(sample), len(basis)))
    else:
        raise InputError(
            "result",
            f"expected an EnvelopeFeedforward, RobustFeedforward or gains mapping; got "
            f"{type(result).__name__}",
        )
    if any(b not in BASIS for b in basis):  # pragma: no cover - validated above
        raise InputError("basis", f"unknown channels {basis}")
    peak_t, peak_i = [], []
    for p in profs:
        rs = scenario_responses(
            design,
            p,
            sample.scenarios,
            speed=sample.speeds,
            basis=basis,
            sensors=sensors,
            grid=grid,
            currents=True,
            combined_gains=G,
            **kw,
        )
        y = rs.Y[:, 0]
        tilt = [rs.index("beta"), rs.index("alpha")]
        cur = [j for j, o in enumerate(rs.outputs) if o.startswith("i_")]
        peak_t.append(np.abs(y[:, tilt]).max(axis=(1, 2)))
        peak_i.append(np.abs(y[:, cur]).max(axis=(1, 2)))
    pt, pi = np.array(peak_t), np.array(peak_i)
    kt, st = np.unravel_index(argworst(pt), pt.shape)  # tie rule: symmetric scenarios
    ki, si = np.unravel_index(argworst(pi), pi.shape)

    def where(k, s):
        return {
            "speed_rpm": float(sample.speeds[s] / RPM),
            "maneuver": profs[k].name,
            "scenario": sample.scenarios.scenario(int(s)),
        }

    return EnvelopeCertification(
        n=len(sample),
        profiles=tuple(p.name for p in profs),
        worst_peak_tilt_rad=float(pt.max()),
        worst_peak_current=float(pi.max()),
        worst=where(kt, st),
        worst_current=where(ki, si),
        per_profile={p.name: (float(pt[k].max()), float(pi[k].max())) for k, p in enumerate(profs)},
        speeds=np.asarray(sample.speeds),
        peak_tilt=pt,
        seed=sample.seed,
        wall_time=time.perf_counter() - t0,
    )


#: Sizes of :func:`design_envelope`: design speeds, and the most random scenarios per design
#: point and random certification points per maneuver (the design's ``n_scenarios`` and
#: ``n_certify`` when smaller): full, and ``quick`` (the report's --quick).
DESIGN_ENVELOPE_SIZES = {False: (4, 50, 500), True: (2, 10, 50)}


@short_repr
@dataclass(frozen=True)
class DesignEnvelope:
    """The envelope check of a design: the envelope design and, on the same certification
    sample, the single-point robust lambda (maneuver A about x at the nominal speed).

    Attributes
    ----------
    envelope : EnvelopeFeedforward
        lambda over the design's speed range x maneuvers A and B about x x the design's
        mismatch box, certified.
    single_point : RobustFeedforward
        The robust lambda at the nominal speed for maneuver A about x (the seed's setting).
    single_point_certification : EnvelopeCertification
        The single-point lambda evaluated on the envelope's certification sample.
    """

    envelope: EnvelopeFeedforward
    single_point: RobustFeedforward
    single_point_certification: EnvelopeCertification

    def to_dict(self) -> dict:
        e, c, s = self.envelope, self.envelope.certification, self.single_point_certification
        lo, hi = e.speed_range
        return {
            "speed_range_rpm": [lo / RPM, hi / RPM],
            "maneuvers": list(e.profiles),
            "gains": e.gains_kind,
            "lambda": e.lam(hi),
            "design_speeds_rpm": [float(w / RPM) for w in e.design_speeds],
            "n_scenarios": e.n_scenarios,
            "n_certify": c.n,
            "certified_worst_peak_tilt_deg": math.degrees(c.worst_peak_tilt_rad),
            "certified_worst_peak_current_A": c.worst_peak_current,
            "worst": dict(c.worst),
            "single_point_lambda": float(self.single_point.lam),
            "single_point_worst_peak_tilt_deg": math.degrees(s.worst_peak_tilt_rad),
            "single_point_worst_peak_current_A": s.worst_peak_current,
            "method": c.to_dict()["method"],
        }


def design_envelope(
    design: Design,
    *,
    quick: bool = False,
    single_point: RobustFeedforward | None = None,
) -> DesignEnvelope:
    """The envelope check the report and the gates read: lambda over the design's speed range
    x maneuvers A and B about x x its mismatch box (the box's vertices and random scenarios at
    each design speed), certified on a fresh sample of the envelope, beside the single-point
    robust lambda on the same sample. Sizes: :data:`DESIGN_ENVELOPE_SIZES` (capped by the
    design's ``feedforward.n_scenarios`` and ``n_certify``).

    Parameters
    ----------
    design : Design
    quick : bool
        The smaller sizes.
    single_point : RobustFeedforward, optional
        The single-point design, if already computed (else :func:`robust_lambda` of maneuver
        A about x with the design's scenario set).

    Returns
    -------
    DesignEnvelope
    """
    from ..maneuver import maneuver_A
    from .robust import robust_lambda

    n_sp, n_sc, n_cert = DESIGN_ENVELOPE_SIZES[bool(quick)]
    n_sc = min(n_sc, design.feedforward.n_scenarios)
    n_cert = min(n_cert, design.feedforward.n_certify)
    profs = _profiles(("A", "B"))
    env = envelope_gains(
        design,
        profs,
        n_speeds=n_sp,
        n_scenarios=n_sc,
        gains="lambda",
        certify_n=n_cert,
    )
    sample = envelope_sample(
        design, n_cert, speeds=env.speed_range, ranges=mismatch_set(design, n=0).ranges
    )
    sp = robust_lambda(design, maneuver_A("x")) if single_point is None else single_point
    cert = certify_envelope(sp, design, profs, sample)
    return DesignEnvelope(env, sp, cert)
