"""Feedforward compensation of base motion and the robust choice of its gains (seed Section 5).

Compensator
    feedforward_compensator, feedforward_closed_loop, torque_distribution, amplifier_inverse,
    SensorModel, sensor_model, BASIS; coupled_response, CoupledResponse (the coupled base)
Mismatch and responses
    mismatch_set, MismatchSet, DEFAULT_MISMATCH, scenario_responses, ResponseSet, TimeGrid
Robust design (cvxpy + Clarabel)
    robust_lambda, robust_gains, certify, tradeoff_curve, RobustFeedforward, Certification,
    TradeoffCurve, DYNAMIC_BASIS
The whole envelope (speeds x maneuvers x mismatch)
    envelope_gains, certify_envelope, envelope_sample, design_envelope, EnvelopeFeedforward,
    EnvelopeCertification, EnvelopeSample, DesignEnvelope, ENVELOPE_GAINS
Identification from flight data
    identify_lambda, update_lambda, LambdaUpdater, synthetic_telemetry, Telemetry,
    LambdaEstimate, LambdaHistory; flight logs as CSV: telemetry_from_csv, telemetry_to_csv;
    the command line: ``python -m amb_design.feedforward identify``
"""

from .compensator import (
    BASIS,
    CoupledResponse,
    SensorModel,
    amplifier_inverse,
    coupled_response,
    feedforward_closed_loop,
    feedforward_compensator,
    sensor_model,
    torque_distribution,
)
from .envelope import (
    DESIGN_ENVELOPE_SIZES,
    ENVELOPE_GAINS,
    DesignEnvelope,
    EnvelopeCertification,
    EnvelopeFeedforward,
    EnvelopeSample,
    certify_envelope,
    design_envelope,
    envelope_gains,
    envelope_sample,
)
from .flightlog import telemetry_from_csv, telemetry_to_csv
from .identify import (
    LambdaEstimate,
    LambdaHistory,
    LambdaUpdater,
    Telemetry,
    identify_lambda,
    synthetic_telemetry,
    update_lambda,
)
from .mismatch import DEFAULT_MISMATCH, MismatchSet, format_scenario, mismatch_set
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
    "DESIGN_ENVELOPE_SIZES",
    "DYNAMIC_BASIS",
    "ENVELOPE_GAINS",
    "Certification",
    "CoupledResponse",
    "DesignEnvelope",
    "EnvelopeCertification",
    "EnvelopeFeedforward",
    "EnvelopeSample",
    "LambdaEstimate",
    "LambdaHistory",
    "LambdaUpdater",
    "MismatchSet",
    "ResponseSet",
    "RobustFeedforward",
    "SensorModel",
    "Telemetry",
    "TimeGrid",
    "TradeoffCurve",
    "amplifier_inverse",
    "certify",
    "certify_envelope",
    "coupled_response",
    "design_envelope",
    "envelope_gains",
    "envelope_sample",
    "feedforward_closed_loop",
    "feedforward_compensator",
    "format_scenario",
    "identify_lambda",
    "mismatch_set",
    "robust_gains",
    "robust_lambda",
    "scenario_responses",
    "sensor_model",
    "synthetic_telemetry",
    "telemetry_from_csv",
    "telemetry_to_csv",
    "torque_distribution",
    "tradeoff_curve",
    "update_lambda",
]
