"""Tune the levitation controller's shared gains (issue 15): convex-concave steps on the ISO
14839-3 sensitivity over speeds x frequencies x the uncertainty box, certified by the
library's exact checks.

    tune, TuneGoals, TuneResult, Certificate

``python -m amb_design.tune --design D --out tuned.toml`` writes the tuned design.

``amb_design.tune`` is both this package and the function: once the package is imported,
Python binds the name ``amb_design.tune`` to it, so the package is callable and calls
:func:`~amb_design.tune.core.tune` (``amb.tune(design, goals)`` works either way).
"""

import sys
import types

from .core import Certificate, TuneGoals, TuneResult, tune

__all__ = ["Certificate", "TuneGoals", "TuneResult", "tune"]


class _CallablePackage(types.ModuleType):
    def __call__(self, *args, **kwargs):
        return tune(*args, **kwargs)


sys.modules[__name__].__class__ = _CallablePackage
