"""The model and its evaluation engine: the layer every other layer asks.

Plant and chain
    plant_at, mechanical_model, MechanicalModel, bearing_transform, sensor_transform,
    closed_loop, controller_block, counts_per_metre
The family over speed (continuous and sampled, named signals, balancing)
    closed_loop_family, ClosedLoopFamily
The engine (:mod:`~amb_design.model.engine`: eigen-decomposition with the one conditioning rule,
frequency responses modal or Schur; :mod:`~amb_design.model.propagate`: time propagation)
    eigen, Eigen, factorize, Responses, family_responses, direct_response, participation,
    simulate_lti, discretize, propagate_segments
Synchronous (nX) response over speed bands (stability: :func:`amb_design.analysis.speed_stability`)
    solve_at, pencil_solve, family_synchronous
Speed-tracking notch (:mod:`~amb_design.model.notch`)
    notch_schedule, free_rotor_criticals
Grids and searches (:mod:`~amb_design.model.search`: the one frequency-grid policy, the root
finder, the peak refinement)
    frequency_grid, frequency_band, speed_grid, search_grid, illinois, refine_peaks
Speeds passed in the wrong unit (rpm as rad/s)
    warn_speed, speed_checked, SPEED_WARN_FACTOR
The tie rule of every "worst" (:mod:`~amb_design.model.ties`)
    argworst, worst_key, TIE_RTOL
BLAS threads
    single_blas_thread

``amb_design.model`` imports nothing from the layers above it (analysis, maneuver, feedforward,
tuning, gates, report); ``tests/test_architecture.py`` keeps it so.
"""

from .blas import single_blas_thread
from .chain import closed_loop, controller_block, counts_per_metre, notch_schedule
from .engine import (
    EIG_COND_LIMIT,
    Eigen,
    Responses,
    direct_response,
    eigen,
    factorize,
    family_responses,
    family_synchronous,
    participation,
    pencil_solve,
    solve_at,
)
from .family import ClosedLoopFamily, closed_loop_family
from .notch import free_rotor_criticals
from .plant import MechanicalModel, bearing_transform, mechanical_model, plant_at, sensor_transform
from .propagate import discretize, propagate_segments, simulate_lti
from .search import (
    check_omega,
    check_speeds,
    frequency_band,
    frequency_grid,
    illinois,
    refine_peaks,
    search_grid,
    speed_grid,
)
from .speedcheck import SPEED_WARN_FACTOR, speed_checked, warn_speed
from .ties import TIE_RTOL, argworst, ranked, worst_key

__all__ = [
    "EIG_COND_LIMIT",
    "SPEED_WARN_FACTOR",
    "TIE_RTOL",
    "ClosedLoopFamily",
    "Eigen",
    "MechanicalModel",
    "Responses",
    "argworst",
    "bearing_transform",
    "check_omega",
    "check_speeds",
    "closed_loop",
    "closed_loop_family",
    "controller_block",
    "counts_per_metre",
    "direct_response",
    "discretize",
    "eigen",
    "factorize",
    "family_responses",
    "family_synchronous",
    "free_rotor_criticals",
    "frequency_band",
    "frequency_grid",
    "illinois",
    "mechanical_model",
    "notch_schedule",
    "participation",
    "pencil_solve",
    "plant_at",
    "propagate_segments",
    "ranked",
    "refine_peaks",
    "search_grid",
    "sensor_transform",
    "simulate_lti",
    "single_blas_thread",
    "solve_at",
    "speed_checked",
    "speed_grid",
    "warn_speed",
    "worst_key",
]
