"""Frequency-domain analysis over rotor speed: whirl modes, loops, sensitivity, margins.

Every analysis works on the closed loop of :func:`amb_design.closed_loop` (full controller,
amplifier, delay and sampling), balanced once per design (see ``_core``), and returns a frozen
result with ``.plot(ax=None)`` and ``.to_dict()``. Speeds are rad/s, frequencies rad/s inside;
rpm and Hz appear in plots and dicts only.

Modes
    campbell, CampbellResult, first_unstable_speed, eigen_sweep, max_growth
Loops
    loop_responses, LoopResponse, loop_system, frequency_responses, nyquist_stability,
    NyquistResult
Sensitivity (ISO 14839-3)
    sensitivity, SensitivityResult, iso_zone
Margins
    margins, MarginsResult, siso_margins, SisoMargins, disk_gain_phase, mu_lower_bound
Worst case over the uncertainty box
    worst_case, WorstCaseResult, evaluate_point
Everything for report and gates
    analyze, AnalysisResult
Numerical core
    speed_family, SpeedFamily, resolvent_at, direct_response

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

from ._core import SpeedFamily, direct_response, resolvent_at, speed_family
from .analyze import AnalysisResult, analyze
from .loops import (
    LoopResponse,
    NyquistResult,
    frequency_responses,
    loop_responses,
    loop_system,
    nyquist_stability,
)
from .margins import (
    MarginsResult,
    SisoMargins,
    disk_gain_phase,
    margins,
    mu_lower_bound,
    siso_margins,
)
from .modes import CampbellResult, campbell, eigen_sweep, first_unstable_speed, max_growth
from .sensitivity import SensitivityResult, iso_zone, sensitivity
from .worst_case import WorstCaseResult, evaluate_point, worst_case

__all__ = [
    "AnalysisResult",
    "CampbellResult",
    "LoopResponse",
    "MarginsResult",
    "NyquistResult",
    "SensitivityResult",
    "SisoMargins",
    "SpeedFamily",
    "WorstCaseResult",
    "analyze",
    "campbell",
    "direct_response",
    "disk_gain_phase",
    "eigen_sweep",
    "evaluate_point",
    "first_unstable_speed",
    "frequency_responses",
    "iso_zone",
    "loop_responses",
    "loop_system",
    "margins",
    "max_growth",
    "mu_lower_bound",
    "nyquist_stability",
    "resolvent_at",
    "sensitivity",
    "siso_margins",
    "speed_family",
    "worst_case",
]
