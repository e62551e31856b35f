"""Tune the levitation controller's shared gains (issue 15): convex-concave steps on the ISO
14839-3 sensitivity over speeds x frequencies x the uncertainty box, certified by the
library's exact checks.

    tune, TuneGoals, TuneResult, Certificate

``python -m amb_design.tune --design D --out tuned.toml`` writes the tuned design.
"""

from .core import Certificate, TuneGoals, TuneResult, tune

__all__ = ["Certificate", "TuneGoals", "TuneResult", "tune"]
