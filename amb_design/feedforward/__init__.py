"""Feedforward compensation of base motion and the robust choice of its gains (seed Section 5).

Compensator
    feedforward_compensator, feedforward_closed_loop, torque_distribution, amplifier_inverse,
    SensorModel, sensor_model, BASIS
Mismatch and responses
    mismatch_set, MismatchSet, DEFAULT_MISMATCH, scenario_responses, ResponseSet, TimeGrid
Robust design (cvxpy + Clarabel)
    robust_lambda, robust_gains, certify, tradeoff_curve, RobustFeedforward, Certification,
    TradeoffCurve, DYNAMIC_BASIS
"""

from .compensator import (
    BASIS,
    SensorModel,
    amplifier_inverse,
    feedforward_closed_loop,
    feedforward_compensator,
    sensor_model,
    torque_distribution,
)
from .mismatch import DEFAULT_MISMATCH, MismatchSet, mismatch_set
from .response import ResponseSet, TimeGrid, scenario_responses
from .robust import (
    DYNAMIC_BASIS,
    Certification,
    RobustFeedforward,
    TradeoffCurve,
    certify,
    robust_gains,
    robust_lambda,
    tradeoff_curve,
)

__all__ = [
    "BASIS",
    "DEFAULT_MISMATCH",
    "DYNAMIC_BASIS",
    "Certification",
    "MismatchSet",
    "ResponseSet",
    "RobustFeedforward",
    "SensorModel",
    "TimeGrid",
    "TradeoffCurve",
    "amplifier_inverse",
    "certify",
    "feedforward_closed_loop",
    "feedforward_compensator",
    "mismatch_set",
    "robust_gains",
    "robust_lambda",
    "scenario_responses",
    "sensor_model",
    "torque_distribution",
    "tradeoff_curve",
]
