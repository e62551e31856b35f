"""Mismatch sets: what the compensator believes against what the plant is.

A scenario is one value per mismatch parameter (``amb_design.design.MISMATCH_PARAMETERS``):
factors *true/believed* for ``Jp, Jd, Ki, amp_time_constant``; the true gyro scale factor
``gyro_scale`` (multiplies the sensor model's); the true gyro delay ``gyro_delay`` (s, absolute,
replaces the sensor model's); and ``speed``, the true rotor speed over the compensator's nominal
belief ``speed`` (the compensator itself uses ``speed*(1 + speed_error)``).
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from .._repr import short_repr
from ..design import MISMATCH_PARAMETERS, Design
from ..errors import InputError

__all__ = ["DEFAULT_MISMATCH", "MismatchSet", "format_scenario", "mismatch_set"]

#: The default mismatch set, used when the design has no ``[feedforward.mismatch]``: Jp +-5 %,
#: Ki +-10 %, amplifier time constant +-30 %, gyro scale +-2 %, gyro delay 0-2 ms, speed
#: estimate +-1 %. Chosen as typical of a flywheel whose inertia is known from CAD, whose
#: current stiffness is identified to 10 %, with a MEMS/fibre-optic gyro on a 1 kHz bus.
DEFAULT_MISMATCH = {
    "Jp": (0.95, 1.05),
    "Ki": (0.9, 1.1),
    "amp_time_constant": (0.7, 1.3),
    "gyro_scale": (0.98, 1.02),
    "gyro_delay": (0.0, 2e-3),
    "speed": (0.99, 1.01),
}

_NEUTRAL = {
    "Jp": 1.0,
    "Jd": 1.0,
    "Ki": 1.0,
    "amp_time_constant": 1.0,
    "gyro_scale": 1.0,
    "gyro_delay": None,
    "speed": 1.0,
}


@short_repr
def format_scenario(scenario: Mapping[str, float]) -> str:
    """A mismatch scenario in words: factors as ``Ki x1.1``, the gyro delay in ms.

    Examples
    --------
    >>> format_scenario({"Jp": 0.95, "Ki": 1.1, "gyro_delay": 0.002})
    'Jp x0.95, Ki x1.1, gyro delay 2 ms'
    """
    return ", ".join(
        f"gyro delay {v * 1e3:.4g} ms" if k == "gyro_delay" else f"{k} x{v:.4g}"
        for k, v in scenario.items()
    )


@short_repr
@dataclass(frozen=True)
class MismatchSet:
    """A finite set of mismatch scenarios.

    Attributes
    ----------
    names : tuple of str
        Parameter names (columns of ``values``).
    values : (S, P) ndarray
        One scenario per row (factors; ``gyro_delay`` in s).
    ranges : dict
        The box the scenarios come from.
    n_vertices : int
        The first ``n_vertices`` rows are the box's vertices.
    seed : int or None
        Random seed of the sampled rows.
    """

    names: tuple[str, ...]
    values: np.ndarray
    ranges: Mapping[str, tuple[float, float]]
    n_vertices: int
    seed: int | None

    def __len__(self) -> int:
        return int(self.values.shape[0])

    def scenario(self, i: int) -> dict[str, float]:
        """Scenario ``i`` as a dict name -> value."""
        return {n: float(v) for n, v in zip(self.names, self.values[i], strict=True)}

    def column(self, name: str, default: float) -> np.ndarray:
        """Values of parameter ``name`` (``default`` where the set does not vary it)."""
        if name in self.names:
            return self.values[:, self.names.index(name)]
        return np.full(len(self), float(default))

    def union(self, other: MismatchSet) -> MismatchSet:
        """Rows of both sets (same parameter names)."""
        if self.names != other.names:
            raise InputError("mismatch", f"parameter names differ: {self.names} vs {other.names}")
        return MismatchSet(
            self.names,
            np.vstack([self.values, other.values]),
            dict(self.ranges),
            self.n_vertices,
            self.seed,
        )

    def subset(self, idx) -> MismatchSet:
        """Rows ``idx``."""
        return MismatchSet(
            self.names, self.values[np.asarray(idx)], dict(self.ranges), 0, self.seed
        )

    def to_dict(self) -> dict:
        return {
            "names": list(self.names),
            "ranges": {k: [float(a), float(b)] for k, (a, b) in self.ranges.items()},
            "n": len(self),
            "n_vertices": self.n_vertices,
            "seed": self.seed,
        }


def mismatch_set(
    design: Design | None = None,
    *,
    ranges: Mapping[str, tuple[float, float]] | None = None,
    n: int | None = None,
    seed: int | None = None,
    vertices: bool = True,
    nominal: bool = False,
) -> MismatchSet:
    """Sample a mismatch set: the box's vertices plus ``n`` uniform random scenarios.

    Parameters
    ----------
    design : Design, optional
        Supplies ``feedforward.mismatch`` (if ``ranges`` is None; :data:`DEFAULT_MISMATCH` when
        the design has none), ``n_scenarios`` and ``seed``.
    ranges : mapping, optional
        name -> (low, high); names from ``MISMATCH_PARAMETERS``.
    n : int, optional
        Number of random scenarios (besides the vertices).
    seed : int, optional
        Seed of ``numpy.random.default_rng``.
    vertices : bool
        Include the 2^P vertices of the box first.
    nominal : bool
        Include the neutral scenario (all factors 1, the lowest delay) first.

    Examples
    --------
    >>> s = mismatch_set(ranges={"Jp": (0.9, 1.1)}, n=3, seed=1)
    >>> len(s), s.n_vertices, s.scenario(0)
    (5, 2, {'Jp': 0.9})
    """
    if ranges is None:
        ranges = (design.feedforward.mismatch if design is not None else None) or DEFAULT_MISMATCH
    ranges = dict(ranges)
    for k, (lo, hi) in ranges.items():
        if k not in MISMATCH_PARAMETERS:
            raise InputError(
                f"mismatch.{k}", f"unknown parameter; expected one of {sorted(MISMATCH_PARAMETERS)}"
            )
        if not (np.isfinite(lo) and np.isfinite(hi) and lo <= hi):
            raise InputError(f"mismatch.{k}", f"expected a finite [low, high]; got {(lo, hi)}")
        if k == "gyro_delay" and lo < 0:
            raise InputError(f"mismatch.{k}", f"delay must be >= 0 s; got {(lo, hi)}")
        if k != "gyro_delay" and lo <= 0:
            raise InputError(f"mismatch.{k}", f"factors must be > 0; got {(lo, hi)}")
    if n is None:
        n = design.feedforward.n_scenarios if design is not None else 1000
    if seed is None:
        seed = design.feedforward.seed if design is not None else 0
    if not (isinstance(n, int | np.integer) and n >= 0):
        raise InputError("n", f"expected a whole number >= 0; got {n!r}")
    names = tuple(ranges)
    lo = np.array([ranges[k][0] for k in names], float)
    hi = np.array([ranges[k][1] for k in names], float)
    rows = []
    if nominal:
        rows.append(np.array([1.0 if k != "gyro_delay" else ranges[k][0] for k in names]))
    nv = 0
    if vertices and names:
        V = np.array(list(itertools.product(*[(a, b) for a, b in zip(lo, hi, strict=True)])))
        rows.extend(V)
        nv = V.shape[0]
    rng = np.random.default_rng(seed)
    R = lo + (hi - lo) * rng.random((int(n), len(names)))
    vals = np.vstack([np.array(rows).reshape(-1, len(names)), R]) if names else np.zeros((0, 0))
    return MismatchSet(names, vals, ranges, nv, int(seed))
