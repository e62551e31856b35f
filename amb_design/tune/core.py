"""``tune(design, goals)``: shared PID (and tilt cross-feedback) gains by convex-concave steps
over speeds x frequencies x uncertainty-box vertices, certified by the library's exact checks.

The plant of each (box point, speed) comes from the engine: the closed loop's output
sensitivity ``S0`` at the design's own controller ``K0`` gives ``G = (S0^-1 - I) K0^-1``
(counts/count, ``S = (I + G K)^-1``), and the loop's response of the sensors to the base rate
``thetadot_x`` gives the open-loop maneuver input ``Gd = S0^-1 H0``. Nothing of the chain is
rebuilt here.

Loop (deterministic):

1. Start at the design's gains, a few speeds, a log grid of frequencies, the nominal point and
   the box vertices at the top speed.
2. Convex-concave steps (:func:`amb_design.tune.ccp.ccp`) to a stationary point.
3. Certificate: the exact peak |S| over frequency (Hamiltonian, the library's
   :func:`~amb_design.analysis.uncertainty.evaluate_point`) at the nominal point and every box
   vertex over a speed grid, and the box gate's search. Each violated (point, speed,
   frequency) joins the constraint points; repeat until the certificate holds or the rounds
   run out (then the result says it is not certified and where it fails).
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import sys
import time
from dataclasses import dataclass, field

import numpy as np

from .._repr import short_repr
from ..design import CHANNELS, MAX_SPEED_RPM, RPM, Design
from ..errors import DesignError, InputError
from ..model.blas import blas1
from . import ccp as _ccp
from .structure import GAINS, basis, gains_of, structure_gains, unit_designs

__all__ = ["TuneGoals", "TuneResult", "tune"]

_SCALE = np.array([1.0, 1.0, 1e-3, 1e-4, 1e-7])  # trust-region floor per gain (GAINS units)
_LOWER = np.array([0.0, 0.0, 0.0, -np.inf, -np.inf])


@dataclass(frozen=True)
class TuneGoals:
    """What :func:`tune` asks of the gains.

    Attributes
    ----------
    max_sensitivity : float or None
        Required largest ISO 14839-3 |S| of every channel (default: 0.97 times the zone A/B
        boundary ``limits.sensitivity_zones[0]``, 2.91 for the default 3), over the speed range
        and, with ``box``, over the ``[uncertainty]`` box.
    speed_rpm : (float, float) or None
        The speed range (rpm) tuned for and written into the result (default: the design's).
    structure : str
        ``"pid"`` (shared kP, kI, kD) or ``"pid+cross"`` (and the speed-scaled tilt
        cross-feedback kP, kD).
    objective : str
        ``"maneuver"`` (default): minimize the largest peak tilt of maneuver A at the
        nominal and the top speed (normalized by the start's), its time response written
        through the loop's frequency response (:func:`maneuver_peak`, linear in the
        sensitivity); ``"compliance"``: minimize the largest tilt compliance to the base rate at
        ``maneuver_omega`` over the tuning speeds (normalized by the start's), a proxy for
        the maneuver tilt that the result then measures by simulation; ``"kP"``: maximize kP.
    maneuver_omega : float
        Frequency (rad/s) of the maneuver proxy (default 1: maneuver A's 1 s rate ramp).
    box : bool
        Include the uncertainty box.
    n_speeds, n_freqs : int
        Initial tuning speeds and frequencies (more are added from the certificate).
    n_cert_speeds : int
        Speeds of the certificate's grid (the gates use 21 plus refinement).
    max_rounds : int
        Certificate rounds.
    stable_to_rpm : float, "start" or None
        Keep the nominal loop stable up to this speed (rpm, above the range): ``"start"``
        (default) asks for :data:`STABLE_MARGIN` times the start's first unstable speed
        (none: nothing asked),
        so that tuning never trades the stability range away.
    max_steps : int
        Convex-concave steps per certificate round.
    max_gain_ratio : float or None
        Each tuned PID gain at most this multiple of the start's (a noise/current ceiling on
        the loop gain); None: no ceiling.

    Examples
    --------
    >>> from amb_design.tune import TuneGoals
    >>> g = TuneGoals(structure="pid+cross", speed_rpm=(0.0, 6000.0))
    >>> g.objective, g.box
    ('maneuver', True)
    """

    max_sensitivity: float | None = None
    speed_rpm: tuple[float, float] | None = None
    structure: str = "pid"
    objective: str = "maneuver"
    maneuver_omega: float = 1.0
    box: bool = True
    n_speeds: int = 4
    n_freqs: int = 60
    n_cert_speeds: int = 21
    max_rounds: int = 6
    stable_to_rpm: float | str | None = "start"
    max_gain_ratio: float | None = None
    max_steps: int = 25

    def __post_init__(self):
        structure_gains(self.structure)
        if self.objective not in ("maneuver", "compliance", "kP"):
            raise InputError(
                "goals.objective",
                f"expected 'maneuver', 'compliance' or 'kP'; got {self.objective!r}",
            )
        ms = self.max_sensitivity
        if ms is not None and not (isinstance(ms, int | float) and math.isfinite(ms) and ms > 1):
            raise InputError("goals.max_sensitivity", f"expected a number > 1; got {ms!r}")
        gr = self.max_gain_ratio
        if gr is not None and not (isinstance(gr, int | float) and math.isfinite(gr) and gr >= 1):
            raise InputError(
                "goals.max_gain_ratio",
                f"expected a finite number >= 1 (the gains may not fall below the start's); "
                f"got {gr!r}",
            )
        if self.speed_rpm is not None:
            lo, hi = self.speed_rpm
            if not (0 <= lo <= hi and math.isfinite(hi)):
                raise InputError(
                    "goals.speed_rpm", f"expected 0 <= min <= max rpm; got {self.speed_rpm!r}"
                )
        for n, lo in (("n_speeds", 1), ("n_freqs", 4), ("n_cert_speeds", 2), ("max_rounds", 1)):
            v = getattr(self, n)
            if not isinstance(v, int) or v < lo:
                raise InputError(f"goals.{n}", f"expected an integer >= {lo}; got {v!r}")
        if not (math.isfinite(self.maneuver_omega) and self.maneuver_omega > 0):
            raise InputError(
                "goals.maneuver_omega", f"expected rad/s > 0; got {self.maneuver_omega!r}"
            )


@short_repr
@dataclass(frozen=True)
class Certificate:
    """The exact checks of the tuned design (recomputed by the library, not the optimizer).

    Attributes
    ----------
    certified : bool
        Every checked point stable with |S| below ``zone_limit``.
    worst_peak_s : float
        Largest exact |S| found over the nominal point, the box vertices and the box search
        at the certificate speeds.
    worst_where : str
    nominal_peak_s : float
        Largest exact |S| at the nominal parameters over the certificate speeds.
    n_points : int
        Box points x speeds checked.
    zone_limit : float
        The |S| the certificate holds the result to: the goal's ``max_sensitivity`` when
        given, else the zone A/B boundary.
    stable_to_rpm : float or None
        Speed (rpm) up to which the nominal loop was asked stable (proved by
        :func:`~amb_design.analysis.speed_stability` when certified).
    first_unstable_rpm : float or None
        Where it was found unstable below that speed (None: it was not).
    """

    certified: bool
    worst_peak_s: float
    worst_where: str
    nominal_peak_s: float
    n_points: int
    zone_limit: float
    stable_to_rpm: float | None = None
    first_unstable_rpm: float | None = None

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


@short_repr
@dataclass(frozen=True)
class TuneResult:
    """The result of :func:`tune`.

    Attributes
    ----------
    design : Design
        The tuned design (the start's with the tuned gains and the goals' speed range).
    start : Design
        The start, on the same speed range.
    gains : dict
        Tuned gains by name (GAINS units: kP, kI 1/s, kD s, cross_kP s/rad, cross_kD s^2/rad).
    start_gains : dict
    history : tuple of Step
        One record per convex-concave step.
    certificate : Certificate
    rounds : int
        Certificate rounds used.
    elapsed_s, cpu_s : float
    goals : TuneGoals
    """

    design: Design
    start: Design
    gains: dict
    start_gains: dict
    history: tuple
    certificate: Certificate
    rounds: int
    elapsed_s: float
    cpu_s: float
    goals: TuneGoals = field(repr=False)

    def to_dict(self) -> dict:
        return {
            "design": self.design.name,
            "gains": dict(self.gains),
            "start_gains": dict(self.start_gains),
            "certificate": self.certificate.to_dict(),
            "rounds": self.rounds,
            "n_steps": len(self.history),
            "history": [dataclasses.asdict(s) for s in self.history],
            "elapsed_s": self.elapsed_s,
            "cpu_s": self.cpu_s,
            "goals": dataclasses.asdict(self.goals),
        }

    def plot(self, ax=None, speeds_rpm=None):
        """Before/after: the largest channel |S| over frequency at the nominal parameters,
        at the lowest and highest speed of the range (exact frequency responses of the engine
        on a plotting grid)."""
        import matplotlib.pyplot as plt

        from ..analysis.loops import frequency_responses
        from ..model import frequency_grid

        if ax is None:
            _, ax = plt.subplots(figsize=(7, 4))
        sp = (
            np.array(
                speeds_rpm
                if speeds_rpm is not None
                else [self.design.speed.min_rpm, self.design.speed.max_rpm]
            )
            * RPM
        )
        w = frequency_grid(self.design, 600)
        io = [f"d_sensor_{c}" for c in CHANNELS], [f"sensor_{c}" for c in CHANNELS]
        for d, style, lab in ((self.start, "--", "start"), (self.design, "-", "tuned")):
            H = frequency_responses(d, sp, w, *io)
            for j, W in enumerate(sp):
                m = np.abs(np.diagonal(H[j], axis1=-2, axis2=-1)).max(-1)
                ax.semilogx(w / (2 * np.pi), m, style, label=f"{lab}, {W / RPM:.0f} rpm")
        ax.axhline(self.certificate.zone_limit, color="k", lw=0.8, label="zone A/B")
        ax.set_xlabel("frequency (Hz)")
        ax.set_ylabel("max channel |S| (nominal)")
        ax.legend(fontsize=8)
        return ax


# --------------------------------------------------------------------------------------------
def _box_points(design: Design, box: bool) -> list[dict]:
    pts = [{}]
    if box and design.uncertainty:
        names = sorted(design.uncertainty)
        for ends in itertools.product(*(design.uncertainty[n] for n in names)):
            pts.append(dict(zip(names, (float(v) for v in ends), strict=True)))
    return pts


def _key(p: dict) -> tuple:
    return tuple(sorted(p.items()))


class _Plants:
    """Engine frequency responses of the loop at box points, turned into plants G."""

    def __init__(self, design: Design, k0: np.ndarray):
        self.design = design
        self.k0 = k0
        self.units = unit_designs(design)
        self._basis: dict = {}
        self._fam: dict = {}
        self._designs: dict = {}

    def _family(self, p: dict):
        from ..model import closed_loop_family

        key = _key(p)
        if key not in self._fam:
            d = self.design.with_params(p) if p else self.design
            self._designs[key] = d
            self._fam[key] = closed_loop_family(d)
        return self._designs[key], self._fam[key]

    def plant(self, p: dict, speed: float, omega: np.ndarray, maneuver: bool = False):
        from ..analysis.loops import frequency_responses
        from ..model import counts_per_metre

        d, fam = self._family(p)
        ins = [f"d_sensor_{c}" for c in CHANNELS] + (["thetadot_x"] if maneuver else [])
        H = frequency_responses(
            d, [speed], omega, ins, [f"sensor_{c}" for c in CHANNELS], family=fam
        )[0]
        S0 = H[..., :4]
        key = (float(speed), np.asarray(omega).tobytes())
        if key not in self._basis:
            self._basis[key] = basis(self.units, omega, speed)
        B = self._basis[key]
        K0 = np.tensordot(self.k0, B, axes=(0, 0))
        Si = np.linalg.inv(S0)
        G = (Si - np.eye(4)) @ np.linalg.inv(K0)
        Gd = None
        if maneuver:
            Gd = np.einsum("fij,fj->fi", Si, H[..., 4] * counts_per_metre(d))
        return G, B, Gd


#: "Above the start's first unstable speed": the tuned loop must be stable up to this factor
#: times it (proved by the speed certificate), 0.5 % above.
STABLE_MARGIN = 1.005

#: Above the speed range the |S| of the nominal loop may grow to this factor times the
#: start's (a Nyquist distance kept from -1 while the gains move; stability itself is checked
#: exactly).
HIGH_SPEED_LOOSENESS = 2.0

#: Periodic grid of the maneuver's time response: period (s, several maneuver durations, so
#: that the slowest closed-loop mode of the start has decayed before the next period) and
#: the highest frequency kept (rad/s; the rate profile's spectrum falls as 1/w^2).
MANEUVER_PERIOD = 144.0
MANEUVER_WMAX = 60.0
_TILT = np.array([[0.5, -0.5, 0, 0], [0, 0, 0.5, -0.5]], complex)


def maneuver_peak(plants, speed: float, k_ref, profile=None, times=None) -> _ccp.TimePeak:
    """Maneuver A's tilt error (counts, (e_u - e_d)/2 about both axes) at ``speed`` as a
    :class:`~amb_design.tune.ccp.TimePeak`: the rate profile's FFT on a periodic grid of
    :data:`MANEUVER_PERIOD`, the loop's frequency response from the engine; normalized by
    the peak at gains ``k_ref`` (None: not normalized)."""
    from ..maneuver import maneuver_A

    prof = profile or maneuver_A("x")
    M = 1 << 15
    t = np.arange(M) * (MANEUVER_PERIOD / M)
    U = np.fft.rfft(prof.rate(t)[:, 0] if prof.rate(t).ndim == 2 else prof.rate(t))
    K = int(MANEUVER_WMAX * MANEUVER_PERIOD / (2 * np.pi))
    kk = np.arange(1, K + 1)
    w = 2 * np.pi * kk / MANEUVER_PERIOD
    if times is None:
        times = np.linspace(0.0, 1.5 * prof.duration, 271)
    C = (2.0 / M) * U[kk][None, :] * np.exp(1j * np.outer(times, w))
    G, B, Gd = plants.plant({}, speed, w, maneuver=True)
    tp = _ccp.TimePeak(G, B, Gd, _TILT, C)
    if k_ref is not None:
        ref = float(np.max(np.abs(tp.response(np.asarray(k_ref, float)))))
        tp = dataclasses.replace(tp, ref=ref if ref > 0 else 1.0)
    return tp


def _design_with(design: Design, k: np.ndarray, names, speed_rpm) -> Design:
    ch = {"controller.kP": float(k[0]), "controller.kI": float(k[1]), "controller.kD": float(k[2])}
    if "cross_kP" in names:
        ch["controller.cross.kP"] = float(k[3])
        ch["controller.cross.kD"] = float(k[4])
    ch["speed.min_rpm"] = float(speed_rpm[0])
    ch["speed.max_rpm"] = float(speed_rpm[1])
    # the file's own nominal rpm (the rad/s round trip would write 3000.0000000000005)
    nom_file = design.to_dict().get("speed", {}).get("nominal_rpm", design.speed.nominal_rpm)
    nom = min(max(float(nom_file), speed_rpm[0]), speed_rpm[1])
    ch["speed.nominal_rpm"] = float(nom)
    return design.updated(ch)


def _certify(d: Design, points: list[dict], speeds: np.ndarray, limit: float, search: bool):
    """Exact peaks at the points over ``speeds``; returns (violations, worst, where, nominal)."""
    from ..analysis.uncertainty import evaluate_point

    viol, worst, where, nominal = [], 0.0, "", 0.0
    for p in points:
        r = evaluate_point(d, p, speeds)
        pk = float(r["peak"]) if r["stable"] else math.inf
        if not p:
            nominal = pk
        if pk > worst:
            worst, where = (
                pk,
                f"{_fmt(p)}; {r['speed'] / RPM:.0f} rpm, {r['omega'] / (2 * np.pi):.4g} Hz",
            )
        viol.append((pk, p, float(r["speed"]), float(r["omega"]), bool(r["stable"])))
    if search and d.uncertainty:
        from ..analysis.uncertainty import worst_case

        wc = worst_case(d, speeds=speeds, margins=False, multiloop=False)
        pk = float(wc.worst_peak)
        p = dict(wc.worst_params)
        if wc.unstable_params is not None:
            pk = math.inf
            p = dict(wc.unstable_params)
        if pk > worst:
            worst, where = pk, f"{_fmt(p)}; {wc.worst_speed / RPM:.0f} rpm (box search)"
        viol.append((pk, p, float(wc.worst_speed), float(wc.worst_omega), math.isfinite(pk)))
    return viol, worst, where, nominal


def _fmt(p: dict) -> str:
    return "nominal" if not p else ", ".join(f"{k}={v:.4g}" for k, v in sorted(p.items()))


@blas1  # small dense products: one BLAS thread (the machine's cores are the caller's)
def tune(design: Design, goals: TuneGoals | None = None, *, progress=None) -> TuneResult:
    """Tune the shared gains of ``design`` (see :mod:`amb_design.tune`).

    Parameters
    ----------
    design : Design
        The start (continuous controller, shared gains).
    goals : TuneGoals, optional
    progress : callable or bool, optional
        Called with one line per step; ``True`` prints them to stderr.

    Returns
    -------
    TuneResult

    Examples
    --------
    A cheap goal: nominal parameters, two speeds, one certificate round, no stability range
    above the speeds. The exact check then finds the peak the two-speed grid missed, and
    says so (the result is the best reached, not certified); the preset
    ``seed_table1_tuned`` is the full run (``python -m amb_design.tune``, its file's header):

    >>> import amb_design as amb
    >>> goals = amb.TuneGoals(box=False, n_speeds=2, max_rounds=1, stable_to_rpm=None)
    >>> r = amb.tune(amb.load_design("seed_table1"), goals)
    >>> r.certificate.certified, r.certificate.worst_peak_s > r.certificate.zone_limit
    (False, True)
    """
    goals = goals or TuneGoals()
    if not isinstance(design, Design):
        raise InputError("design", f"expected a Design; got {type(design).__name__}")
    if not isinstance(goals, TuneGoals):
        raise InputError("goals", f"expected TuneGoals; got {type(goals).__name__}")
    if design.notch.enable:
        raise DesignError(
            "notch.enable", "the tuner tunes the loop without the notch; got enable = true"
        )
    if design.base.model == "coupled":
        raise DesignError(
            "base.model",
            "the tuner tunes the loop on a prescribed base (its maneuver objective reads the "
            "base rates); got 'coupled'",
        )
    names = structure_gains(goals.structure)
    k0 = gains_of(design)
    if progress is True:

        def progress(msg):
            print(msg, file=sys.stderr, flush=True)

    say = progress or (lambda msg: None)
    t0, c0 = time.perf_counter(), time.process_time()
    rng = goals.speed_rpm or (design.speed.min_rpm, design.speed.max_rpm)
    start = _design_with(design, k0, names if k0[3:].any() else ("kP",), rng)
    zone = float(design.limits.sensitivity_zones[0])
    if goals.max_sensitivity is not None and goals.max_sensitivity > zone:
        raise InputError(
            "goals.max_sensitivity",
            f"must be <= the zone A/B boundary {zone:g} (limits.sensitivity_zones[0]): the "
            f"tuned loop stays in zone A; got {goals.max_sensitivity!r}",
        )
    # the certificate holds the result to the goal asked (default: the zone boundary, with
    # the optimizer aiming 3 % inside it)
    limit = float(goals.max_sensitivity) if goals.max_sensitivity is not None else zone
    Ms = goals.max_sensitivity or 0.97 * zone
    free = np.array([g in names for g in GAINS])
    plants = _Plants(design, k0)
    speeds = np.linspace(rng[0], rng[1], goals.n_speeds) * RPM
    from ..model import frequency_band

    lo, hi = frequency_band(design)
    omega = np.logspace(np.log10(max(lo, 2 * np.pi * 0.5)), np.log10(hi), goals.n_freqs)
    points = _box_points(design, goals.box)
    blocks: list[_ccp.Block] = []
    for W in speeds:
        G, B, _ = plants.plant({}, W, omega)
        blocks.append(_ccp.Block(G, B, tag=({}, W)))
    for p in points[1:]:
        G, B, _ = plants.plant(p, speeds[-1], omega)
        blocks.append(_ccp.Block(G, B, tag=(p, speeds[-1])))
    from ..analysis import speed_stability

    target = None
    ss0 = speed_stability(start, speed_max=MAX_SPEED_RPM * RPM)
    w_start = ss0.first_unstable_speed  # the start's own first unstable speed (or None)
    if goals.stable_to_rpm == "start":
        if w_start is not None:
            # at least the top of the range (a start unstable inside it is no bound)
            target = max(STABLE_MARGIN * w_start, rng[1] * RPM)
    elif goals.stable_to_rpm is not None:
        target = float(goals.stable_to_rpm) * RPM
    hi_speeds = []
    if target is not None and target > speeds[-1]:
        ratio = design.rotor.Jp / design.rotor.Jd
        top = min(target, w_start or target)
        lo_hi = speeds[-1] * 1.05 if speeds[-1] > 0 else top / 8
        Ws = np.concatenate([np.geomspace(lo_hi, 0.97 * top, 8), top * np.array([0.985, 0.995])])
        for W in Ws:
            # plus a dense band at the free rotor's forward whirl (nutation) Jp/Jd W, the mode
            # that leaves first at high speed
            om = np.unique(np.concatenate([omega, ratio * W * np.linspace(0.85, 1.05, 41)]))
            G, B, _ = plants.plant({}, W, om)
            blk = _ccp.Block(G, B, tag=({}, W))
            # a bound the start meets there (feasible at the start); the exact eigenvalue
            # check of every step at 40 speeds up to the target keeps the loop stable
            ms_b = max(Ms, HIGH_SPEED_LOOSENESS * _ccp.peak([blk], k0))
            blocks.append(dataclasses.replace(blk, ms=ms_b))
            hi_speeds.append((W, ms_b))
    obj_blocks, linear = None, None
    if goals.objective == "kP":
        linear = -np.eye(5)[0]
    elif goals.objective == "compliance":
        P = np.array([[0.5, -0.5, 0, 0], [0, 0, 0.5, -0.5]], complex)
        wm = goals.maneuver_omega * np.array([1.0, 1.5])  # the engine wants >= 2 points
        obj_blocks = []
        for W in speeds:
            G, B, Gd = plants.plant({}, W, wm, maneuver=True)
            b = _ccp.Block(G[:1], B[:, :1], Gd[:1], P, 1.0, ("maneuver", W))
            ref = float(np.linalg.norm(_ccp._compliance(b, k0)[0]))
            obj_blocks.append(dataclasses.replace(b, ref=ref if ref > 0 else 1.0))
    else:
        obj_speeds = sorted({float(start.speed.nominal), float(speeds[-1])})
        obj_blocks = [maneuver_peak(plants, W, k0) for W in obj_speeds]
    lower = _LOWER.copy()
    upper = np.full(5, np.inf)
    if goals.max_gain_ratio is not None:
        upper[:3] = np.where(k0[:3] > 0, goals.max_gain_ratio * k0[:3], np.inf)
    lower[1] = k0[1]  # keep at least the start's integral action (its steady-state behaviour)
    cert_speeds = np.linspace(rng[0], rng[1], goals.n_cert_speeds) * RPM
    k = k0.copy()
    history: list = []
    check_speeds = speeds
    if target is not None and target > speeds[-1]:
        check_speeds = np.concatenate([speeds, np.linspace(speeds[-1], target, 41)[1:]])

    def unstable_counts(kk) -> np.ndarray:
        """Unstable nominal closed-loop eigenvalues at the check speeds (exact there)."""
        from ..model import closed_loop_family

        fam = closed_loop_family(_design_with(design, kk, names, rng))
        ev = np.linalg.eigvals(fam.A_stack(check_speeds))
        return np.sum(ev.real >= 0, axis=-1)

    counts = {"now": unstable_counts(k0)}

    def stable_at(kk) -> bool:
        """A step may not add an unstable eigenvalue at any check speed (the start may be
        unstable above its first unstable speed; the certificate asks the target)."""
        c = unstable_counts(kk)
        if np.all(c <= counts["now"]):
            counts["now"] = c  # accepted steps are the last ones checked
            return True
        return False

    def step_line(s):
        say(
            f"tune step {s.iteration:3d} phase {s.phase} max|S| {s.peak_s:.4f} objective "
            f"{s.objective:.5g} trust {s.trust:.3g} {'accepted' if s.accepted else 'rejected'} "
            f"({s.n_points} constraints) "
            + " ".join(f"{n}={v:.5g}" for n, v, f in zip(GAINS, s.gains, free, strict=True) if f)
        )

    cert = None
    best = None
    for rnd in range(1, goals.max_rounds + 1):
        k, history = _ccp.ccp(
            blocks,
            k,
            free,
            lower,
            upper,
            _SCALE,
            Ms,
            obj_blocks=obj_blocks,
            linear=linear,
            history=history,
            progress=step_line,
            stable=stable_at,
            max_iter=goals.max_steps,
        )
        d = _design_with(design, k, names, rng)
        viol, worst, where, nominal = _certify(d, points, cert_speeds, limit, search=goals.box)
        say(
            f"tune round {rnd}: certificate worst |S| {worst:.4f} at {where} "
            f"({time.process_time() - c0:.1f} s CPU)"
        )
        ok = worst < limit
        added = 0
        first_rpm = None
        if target is not None:
            st = speed_stability(d, speed_max=target)
            if not st.stable:
                Wf = float(st.first_unstable_speed)
                first_rpm = Wf / RPM
                added += 3
                say(
                    f"tune round {rnd}: unstable from {Wf / RPM:.0f} rpm (asked: stable to "
                    f"{target / RPM:.0f} rpm)"
                )
                ok = False
                ms_b = max([m for _, m in hi_speeds] or [Ms])
                j = int(np.argmin(np.abs(np.asarray(st.crossing_speeds) - Wf)))
                wc = (
                    float(np.abs(np.asarray(st.crossing_frequencies)[j]))
                    if len(st.crossing_speeds)
                    else 0.0
                )
                om = np.logspace(np.log10(omega[0]), np.log10(omega[-1]), 2 * omega.size)
                if wc > 0:  # the crossing frequency (rad/s): where |1 + L| reaches 0
                    om = np.unique(np.concatenate([om, wc * np.linspace(0.95, 1.05, 11)]))
                for W in (0.97 * Wf, Wf, 1.03 * Wf):
                    G, B, _ = plants.plant({}, W, om)
                    blocks.append(_ccp.Block(G, B, tag=({}, W), ms=ms_b))
                worst = max(worst, math.inf)
                where = f"nominal unstable from {Wf / RPM:.0f} rpm"
        cert = Certificate(
            bool(ok),
            float(worst),
            where,
            float(nominal),
            len(points) * len(cert_speeds),
            limit,
            None if target is None else target / RPM,
            first_rpm,
        )
        if (
            best is None
            or (ok and not best[1].certified)
            or (ok == best[1].certified and worst < best[1].worst_peak_s and not ok)
        ):
            best = (k.copy(), cert)
        if ok:  # the certificate holds: exact |S| below the zone boundary everywhere checked
            best = (k.copy(), cert)
            break
        for pk, p, W, w, stable in viol:
            if pk > Ms * 1.002:
                if stable and math.isfinite(w) and w > 0:
                    om = np.sort(np.concatenate([omega, w * np.array([0.97, 1.0, 1.03])]))
                else:  # unstable there: the whole grid, twice as dense (Nyquist winding)
                    om = np.logspace(np.log10(omega[0]), np.log10(omega[-1]), 2 * omega.size)
                G, B, _ = plants.plant(p, W, om)
                blocks.append(_ccp.Block(G, B, tag=(p, W)))
                added += 1
        if not added:
            break
    k, cert = best
    tuned = _design_with(design, k, names, rng)
    return TuneResult(
        design=tuned,
        start=start,
        gains={n: float(v) for n, v, f in zip(GAINS, k, free, strict=True) if f},
        start_gains={n: float(v) for n, v, f in zip(GAINS, k0, free, strict=True) if f},
        history=tuple(history),
        certificate=cert,
        rounds=rnd,
        elapsed_s=time.perf_counter() - t0,
        cpu_s=time.process_time() - c0,
        goals=goals,
    )
