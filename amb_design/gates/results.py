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
        E.g. ``"stable"``, ``"sensitivity_zone"``, ``"min_phase_margin_deg"``.
    passed : bool
    measured, limit : float or str
        The measured value and the limit (same units, stated in ``unit``).
    op : str
        ``">="``, ``"<="`` or ``"=="``: how ``measured`` must relate to ``limit``.
    unit : str
    where : str
        Where the governing value was found (speed, channel, frequency, maneuver).
    detail : str
        Extra context (e.g. why a gate was skipped).
    """

    name: str
    passed: bool
    measured: float | str | None
    limit: float | str | None
    op: str
    unit: str = ""
    where: str = ""
    detail: str = ""

    def line(self) -> str:
        """One line: name, measured value, limit, pass/fail, where."""

        def f(x):
            if isinstance(x, float):
                return "inf" if math.isinf(x) else f"{x:.4g}"
            return str(x)

        u = f" {self.unit}" if self.unit else ""
        status = "PASS" if self.passed else "FAIL"
        s = f"{status}  {self.name:<28} {f(self.measured)}{u} (limit {self.op} {f(self.limit)}{u})"
        if self.where:
            s += f"  at {self.where}"
        if self.detail:
            s += f"  [{self.detail}]"
        return s


def _cmp(measured, op: str, limit) -> bool:
    if measured is None:
        return False
    if isinstance(measured, float) and math.isnan(measured):
        return False
    if op == ">=":
        return measured >= limit
    if op == "<=":
        return measured <= limit
    return measured == limit


def gate(name, measured, op, limit, unit="", where="", detail="") -> GateResult:
    """Build a GateResult, deciding pass/fail from the comparison."""
    return GateResult(name, _cmp(measured, op, limit), measured, limit, op, unit, where, detail)
