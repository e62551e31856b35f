"""Feedforward compensation of base motion and the robust choice of its gains (seed Section 5)."""

from .compensator import (
    BASIS,
    SensorModel,
    amplifier_inverse,
    feedforward_closed_loop,
    feedforward_compensator,
    sensor_model,
    torque_distribution,
)

__all__ = [
    "BASIS",
    "SensorModel",
    "amplifier_inverse",
    "feedforward_closed_loop",
    "feedforward_compensator",
    "sensor_model",
    "torque_distribution",
]
