"""Models: the speed-dependent plant, the electromechanical chain, the closed loop."""

from .closed_loop import (
    ClosedLoopFamily,
    closed_loop,
    closed_loop_family,
    controller_block,
    counts_per_metre,
)
from .plant import MechanicalModel, bearing_transform, mechanical_model, plant_at, sensor_transform

__all__ = [
    "ClosedLoopFamily",
    "MechanicalModel",
    "bearing_transform",
    "closed_loop",
    "closed_loop_family",
    "controller_block",
    "counts_per_metre",
    "mechanical_model",
    "plant_at",
    "sensor_transform",
]
