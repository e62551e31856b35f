"""Frequency-domain analysis over rotor speed: whirl modes, loops, sensitivity, margins.

Every analysis is a view of the model layer: the closed-loop family over speed
(:func:`amb_design.closed_loop_family`: full controller, amplifier, delay and sampling, balanced
once per design) evaluated by the engine (:mod:`amb_design.model.engine`), with the one
frequency-grid policy, root finder and peak refinement of :mod:`amb_design.model.search`. Each
returns a frozen result with ``.plot(ax=None)`` and ``.to_dict()``. Speeds are rad/s,
frequencies rad/s inside; rpm and Hz appear in plots and dicts only.

Modules: ``modes`` (Campbell), ``loops``, ``loopmetrics`` (the per-speed peak and margins every
view reads), ``zones`` (ISO 14839-3 sensitivity), ``robustness`` (margins, multiloop bounds),
``uncertainty`` (worst case over the box), ``overview`` (analyze).

Modes and stability over the continuous speed range
    campbell, CampbellResult, first_unstable_speed, eigen_sweep, max_growth, speed_stability,
    SpeedStability, nutation_mode, NutationMode
Loops
    loop_responses, LoopResponse, loop_system, frequency_responses, nyquist_stability,
    NyquistResult
Sensitivity (ISO 14839-3)
    sensitivity, SensitivityResult, iso_zone
Margins
    margins, MarginsResult, disk_gain_phase, mu_lower_bound, loop_metrics, LoopMetrics,
    multiloop_at, MultiloopAtSpeed
The worst over speed (grid and a local refinement)
    worst_over_speed, OverSpeed, SpeedWorst
Worst case over the uncertainty box
    worst_case, WorstCaseResult, BoxWorst, evaluate_point
Everything for report and gates
    analyze, AnalysisResult

Examples
--------
>>> import amb_design as amb
>>> from amb_design.analysis import campbell, sensitivity
>>> d = amb.load_design("seed_table1")
>>> campbell(d).stable
True
>>> sensitivity(d, speeds=[0.0]).worst["zone"]
'A'
"""

from .extremes import OverSpeed, SpeedWorst, worst_over_speed
from .loopmetrics import LoopMetrics, disk_gain_phase, loop_metrics
from .loops import (
    LoopResponse,
    NyquistResult,
    frequency_responses,
    loop_responses,
    loop_system,
    nyquist_stability,
)
from .modes import CampbellResult, campbell, eigen_sweep, first_unstable_speed, max_growth
from .overview import AnalysisResult, analyze
from .robustness import MarginsResult, MultiloopAtSpeed, margins, mu_lower_bound, multiloop_at
from .stability import NutationMode, SpeedStability, nutation_mode, speed_stability
from .uncertainty import BoxWorst, WorstCaseResult, evaluate_point, worst_case
from .zones import SensitivityResult, iso_zone, sensitivity

__all__ = [
    "AnalysisResult",
    "BoxWorst",
    "CampbellResult",
    "LoopMetrics",
    "LoopResponse",
    "MarginsResult",
    "MultiloopAtSpeed",
    "NutationMode",
    "NyquistResult",
    "OverSpeed",
    "SensitivityResult",
    "SpeedStability",
    "SpeedWorst",
    "WorstCaseResult",
    "analyze",
    "campbell",
    "disk_gain_phase",
    "eigen_sweep",
    "evaluate_point",
    "first_unstable_speed",
    "frequency_responses",
    "iso_zone",
    "loop_metrics",
    "loop_responses",
    "loop_system",
    "margins",
    "max_growth",
    "mu_lower_bound",
    "multiloop_at",
    "nutation_mode",
    "nyquist_stability",
    "sensitivity",
    "speed_stability",
    "worst_case",
    "worst_over_speed",
]
