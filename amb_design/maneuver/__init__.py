"""Maneuvers in the time domain: rate profiles, fast exact simulation, limits, envelope.

Profiles
    RateProfile, rate_profile, maneuver_A, maneuver_B, profile_from_csv,
    centripetal_acceleration
Simulation
    simulate, ManeuverResult, default_dt; simulate_lti and discretize are the engine's
    (:mod:`amb_design.model.propagate`), re-exported
Limits
    LimitCrossing, find_crossings, current_limit
Envelope
    maneuver_envelope, ManeuverEnvelope, maneuver_peaks, envelope_speeds
"""

from ..model import discretize, simulate_lti
from .envelope import ManeuverEnvelope, envelope_speeds, maneuver_envelope, maneuver_peaks
from .limits import LimitCrossing, current_limit, find_crossings
from .profiles import (
    RateProfile,
    centripetal_acceleration,
    maneuver_A,
    maneuver_B,
    profile_from_csv,
    rate_profile,
)
from .response import ManeuverResult, default_dt, simulate

__all__ = [
    "LimitCrossing",
    "ManeuverEnvelope",
    "ManeuverResult",
    "RateProfile",
    "centripetal_acceleration",
    "current_limit",
    "default_dt",
    "discretize",
    "envelope_speeds",
    "find_crossings",
    "maneuver_A",
    "maneuver_B",
    "maneuver_envelope",
    "maneuver_peaks",
    "profile_from_csv",
    "rate_profile",
    "simulate",
    "simulate_lti",
]
