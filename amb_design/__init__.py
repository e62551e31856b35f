"""amb_design: design, check and certify the levitation controller of a magnetically suspended
flywheel, and the feedforward that keeps its rotor centred while the spacecraft maneuvers.

Data flow: design (TOML) -> model -> analysis / maneuver / feedforward -> report / gates.

Design
    load_design, design_from_dict, dump_design, list_presets, Design
Model
    plant_at, closed_loop, closed_loop_family, mechanical_model
Errors
    DesignError, InputError, SolverFailure, LimitError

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
from .errors import DesignError, InputError, LimitError, SolverFailure
from .model import closed_loop, closed_loop_family, mechanical_model, plant_at

__version__ = "0.1.0"

__all__ = [
    "CHANNELS",
    "RPM",
    "Design",
    "DesignError",
    "InputError",
    "LimitError",
    "SolverFailure",
    "closed_loop",
    "closed_loop_family",
    "design_from_dict",
    "dump_design",
    "list_presets",
    "load_design",
    "mechanical_model",
    "plant_at",
]
