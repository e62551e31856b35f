"""A gate's result and how pass/fail is decided (used by the checks and by GateReport)."""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["ZONES", "GateResult", "gate"]

ZONES = "ABCD"


@dataclass(frozen=True)
class GateResult:
    """One gate.

    Attributes
    ----------
    name : str
        E.g. ``"stable_over_speed_range"``, ``"sensitivity_zone"``, ``"min_phase_margin_deg"``.
    passed : bool
    measured, limit : float or str
        The measured value and the limit (same units, stated in ``unit``); ``measured`` is
        ``"unstable"`` where the closed loop is unstable and the number is not defined.
    op : str
        ``">="``, ``"<="`` or ``"=="``: how ``measured`` must relate to ``limit``.
    unit : str
    where : str
        Where the governing value was found (speed, channel, frequency, parameter vector).
    detail : str
        Extra context (the value in other units, the bounds).
    basis : str
        What the verdict rests on: what is proved and what is searched (e.g. "exact over
        frequency; searched over speed: a lower bound on the worst").
    group : str
        ``"nominal"``, ``"box"``, ``"maneuver"`` or ``"feedforward"``.
    """

    name: str
    passed: bool
    measured: float | str | None
    limit: float | str | None
    op: str
    unit: str = ""
    where: str = ""
    detail: str = ""
    basis: str = ""
    group: str = "nominal"

    @staticmethod
    def fmt(x) -> str:
        """A measured value or limit as the line prints it."""
        if isinstance(x, float):
            return "inf" if math.isinf(x) else f"{x:.4g}"
        return str(x)

    def line(self) -> str:
        """One line: status, name, measured value, limit, where, details and basis."""
        f = self.fmt
        u = f" {self.unit}" if self.unit else ""
        status = "PASS" if self.passed else "FAIL"
        s = f"{status}  {self.name:<32} {f(self.measured)}{u} (limit {self.op} {f(self.limit)}{u})"
        if self.where:
            s += f"  at {self.where}"
        if self.detail:
            s += f"  [{self.detail}]"
        if self.basis:
            s += f"  ({self.basis})"
        return s


def _cmp(measured, op: str, limit) -> bool:
    if measured is None or (isinstance(measured, str) and op != "=="):
        return False
    if isinstance(measured, float) and math.isnan(measured):
        return False
    if op == ">=":
        return measured >= limit
    if op == "<=":
        return measured <= limit
    return measured == limit


def gate(
    name, measured, op, limit, unit="", where="", detail="", basis="", group="nominal"
) -> GateResult:
    """Build a GateResult, deciding pass/fail from the comparison."""
    return GateResult(
        name, _cmp(measured, op, limit), measured, limit, op, unit, where, detail, basis, group
    )
