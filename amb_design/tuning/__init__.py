"""Interactive tuning: the fast view of a design, the value <-> design mapping, the widget app.

View (:mod:`~amb_design.tuning.view`)
    evaluate, TuningResult: sensitivity peaks, zones and margins over speed, modes, maneuver;
    the analysis's own numbers (:func:`amb_design.analysis.loop_metrics`)
Values and designs (:mod:`~amb_design.tuning.design_io`)
    TUNING_KEYS, tuning_values, tuned_design, write_tuned_design
App (:mod:`~amb_design.tuning.app`)
    tuning_app, tuning_update

(A convex-concave controller optimizer belongs beside these as ``tuning/optimize.py``.)
"""

from .app import tuning_app, tuning_update
from .design_io import TUNING_KEYS, tuned_design, tuning_values, write_tuned_design
from .view import TuningResult, evaluate

__all__ = [
    "TUNING_KEYS",
    "TuningResult",
    "evaluate",
    "tuned_design",
    "tuning_app",
    "tuning_update",
    "tuning_values",
    "write_tuned_design",
]
