"""Report sections built on the analysis, maneuver and feedforward packages."""

from __future__ import annotations

SECTIONS: list = []
