"""CI stability-margin gates: ``python -m amb_design.gates``.

>>> import amb_design as amb
>>> from amb_design.gates import evaluate_gates
>>> rep = evaluate_gates(amb.load_design("seed_table1"))   # doctest: +SKIP
>>> rep.passed                                             # doctest: +SKIP
True
"""

from .core import GateReport, GateResult, evaluate_gates

__all__ = ["GateReport", "GateResult", "evaluate_gates"]
