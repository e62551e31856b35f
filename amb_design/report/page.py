"""The pieces a report section is made of: options, the run's context, sections, figures and
the small HTML helpers (imported by the sections and by the driver, :mod:`.build`)."""

from __future__ import annotations

import html
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..design import RPM, Design
from ..model import speed_grid

__all__ = [
    "QUICK_FIGURES",
    "Context",
    "Figure",
    "ReportOptions",
    "Section",
    "esc",
    "fmt",
    "fmt3",
    "micro",
    "table",
]


@dataclass(frozen=True)
class ReportOptions:
    """What the report computes.

    Attributes
    ----------
    speeds_rpm : tuple of float or None
        Speeds of the speed sweeps (rpm); None for the default grid over the design's range.
    quick : bool
        Coarser grids and fewer scenarios, for a fast look (the gates still run).
    """

    speeds_rpm: tuple[float, ...] | None = None
    quick: bool = False

    def speed_grid(self, design: Design) -> np.ndarray:
        """Speeds (rad/s)."""
        if self.speeds_rpm is not None:
            return np.asarray(self.speeds_rpm, float) * RPM
        return speed_grid(design, 9 if self.quick else 41)


@dataclass
class Figure:
    """A report figure; ``fig`` is a matplotlib Figure or a callable that makes one (built only
    when the figure is rendered)."""

    name: str
    caption: str
    fig: Any
    number: int = 0
    uri: str = ""
    png: bytes = b""
    svg: bytes | None = None

    def figure(self):
        if callable(self.fig) and not hasattr(self.fig, "savefig"):
            self.fig = self.fig()
        return self.fig


#: The figures a --quick report renders.
QUICK_FIGURES = ("campbell", "sensitivity_vs_speed", "maneuver_A", "feedforward_tradeoff")


@dataclass
class Section:
    id: str
    title: str
    html: str = ""
    figures: list[Figure] = field(default_factory=list)


@dataclass
class Context:
    """Shared state of one report run."""

    design: Design
    options: ReportOptions
    speeds: np.ndarray
    metrics: dict = field(default_factory=dict)
    summary: dict = field(default_factory=dict)
    cache: dict = field(default_factory=dict)


# --------------------------------------------------------------------------------------------
# small HTML helpers
# --------------------------------------------------------------------------------------------
def esc(x: Any) -> str:
    return html.escape(str(x))


def fmt(x: Any, spec: str = ".4g", unit: str = "") -> str:
    if x is None:
        return "&ndash;"
    if isinstance(x, float | int | np.floating) and not math.isfinite(float(x)):
        return "&infin;" if float(x) > 0 else "&ndash;"
    if isinstance(x, str):
        return esc(x)
    s = format(float(x), spec)
    return f"{s}&nbsp;{unit}" if unit else s


def table(
    header: Sequence[str], rows: Sequence[Sequence[Any]], left: int = 1, text: Sequence[int] = ()
) -> str:
    """An HTML table; the first ``left`` columns and the columns ``text`` are left-aligned text
    (numbers stay right-aligned)."""

    def is_text(i):
        return i < left or i in text

    h = "".join(f'<th class="{"l" if is_text(i) else ""}">{c}</th>' for i, c in enumerate(header))
    # the header in <thead>: a printed table repeats it on every page it runs onto
    body = []
    for r in rows:
        cells = []
        for i, c in enumerate(r):
            cls = "l" if is_text(i) else ""
            if isinstance(c, tuple):  # (text, css class)
                c, extra = c
                cls = f"{cls} {extra}".strip()
            cells.append(f'<td class="{cls}">{c}</td>')
        body.append("<tr>" + "".join(cells) + "</tr>")
    return f"<table><thead><tr>{h}</tr></thead><tbody>{''.join(body)}</tbody></table>"


def fmt3(x) -> str:
    """A ratio to 3 decimals, but one that would print as 0.000 or -0.000 with its two
    significant digits (a damping ratio of -0.00036 is unstable, not zero).

    >>> fmt3(0.0941), fmt3(-0.000363855), fmt3(0.0)
    ('0.094', '-0.00036', '0.000')
    """
    x = float(x)
    return f"{x:.2g}" if 0 < abs(x) < 5e-4 else f"{x:.3f}"


def micro(text: str) -> str:
    """Plain-text units of the terminal lines (``19.7 um``, ``delay 50 us``) as the page
    writes them (``19.7 µm``, ``delay 50 µs``); only after a number.

    >>> micro("bearing 19.7 um, delay 50 us; 26.3 um of 250 um; sum")
    'bearing 19.7 µm, delay 50 µs; 26.3 µm of 250 µm; sum'
    """
    return re.sub(r"(\d) u([ms])\b", "\\1 \u00b5\\2", text)
