"""Maneuvers in the time domain: rate profiles, fast exact simulation, limits, envelope."""

from .simulate import discretize, simulate_lti

__all__ = ["discretize", "simulate_lti"]
