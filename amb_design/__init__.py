"""amb_design: design, check and certify the levitation controller of a magnetically suspended
flywheel, and the feedforward that keeps its rotor centred while the spacecraft maneuvers.

Data flow: design (TOML) -> model -> analysis / maneuver / feedforward -> report / gates.

Design
    load_design, design_from_dict, dump_design, list_presets, Design
Model
    plant_at, closed_loop, closed_loop_family, mechanical_model
Analysis (``amb_design.analysis``)
    analyze, campbell, sensitivity, margins, worst_case, loop_responses
Maneuvers (``amb_design.maneuver``)
    maneuver_A, maneuver_B, rate_profile, profile_from_csv, simulate, maneuver_envelope
Feedforward (``amb_design.feedforward``)
    feedforward_compensator, feedforward_closed_loop, robust_lambda, tradeoff_curve,
    identify_lambda, update_lambda, LambdaUpdater, synthetic_telemetry, Telemetry,
    telemetry_from_csv, envelope_gains
Tuning (``amb_design.tune``)
    tune, TuneGoals, TuneResult; ``python -m amb_design.tune --design D --out tuned.toml``
Report and gates
    ``python -m amb_design.report``, ``python -m amb_design.gates``
Errors
    DesignError, InputError, SolverFailure, LimitError; SpeedWarning (a speed far above the
    design's range: rpm passed as rad/s?)

The subpackages load on first use (``amb.simulate`` imports ``amb_design.maneuver``), so
``import amb_design`` stays light.

Examples
--------
>>> import amb_design as amb
>>> d = amb.load_design("seed_table1")
>>> r = amb.simulate(d, amb.maneuver_A("x"))
>>> round(r.summary()["peak_current_a"], 2)
0.3

All quantities are SI inside (m, kg, s, A, N, rad, rad/s); rpm, deg, Hz and um appear only
in design files, plots and reports.
"""

from .design import (
    CHANNELS,
    RPM,
    Design,
    design_from_dict,
    dump_design,
    list_presets,
    load_design,
)
from .errors import DesignError, InputError, LimitError, SolverFailure, SpeedWarning

__version__ = "0.1.0"

# Imported on first use, so that reading a design (and refusing a bad one, or a bad --out)
# does not wait for python-control and SciPy to import.
_LAZY = {
    "closed_loop": "model",
    "closed_loop_family": "model",
    "mechanical_model": "model",
    "plant_at": "model",
    "analyze": "analysis",
    "campbell": "analysis",
    "sensitivity": "analysis",
    "margins": "analysis",
    "worst_case": "analysis",
    "loop_responses": "analysis",
    "maneuver_A": "maneuver",
    "maneuver_B": "maneuver",
    "rate_profile": "maneuver",
    "profile_from_csv": "maneuver",
    "simulate": "maneuver",
    "maneuver_envelope": "maneuver",
    "feedforward_compensator": "feedforward",
    "feedforward_closed_loop": "feedforward",
    "robust_lambda": "feedforward",
    "tradeoff_curve": "feedforward",
    "identify_lambda": "feedforward",
    "update_lambda": "feedforward",
    "LambdaUpdater": "feedforward",
    "synthetic_telemetry": "feedforward",
    "Telemetry": "feedforward",
    "telemetry_from_csv": "feedforward",
    "envelope_gains": "feedforward",
    "tune": "tune",
    "TuneGoals": "tune",
    "TuneResult": "tune",
}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module 'amb_design' has no attribute {name!r}")


def __dir__():
    return sorted([*globals(), *_LAZY])


__all__ = [
    *sorted(_LAZY),
    "CHANNELS",
    "RPM",
    "Design",
    "DesignError",
    "InputError",
    "LimitError",
    "SolverFailure",
    "SpeedWarning",
    "design_from_dict",
    "dump_design",
    "list_presets",
    "load_design",
]
