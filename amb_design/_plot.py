"""What every figure of the package shares: coinciding curves drawn once, ISO zones shaded and
labelled inside the frame, readable log ticks, legends outside the data, fixed margins.

Rules the figures follow (and ``tests/test_figures.py`` checks):

* one quantity and one unit per axis; Hz on every frequency axis; a title on every figure;
* curves of several channels (or modes) that agree within :data:`COINCIDE_RTOL` of the largest
  value drawn are drawn once and labelled ``xu = xd = yu = yd``;
* zones are shaded bands labelled inside the frame; clipping is stated on the figure;
* legends sit outside the axes (right or below), so they hide no data;
* margins are fixed in inches (no layout engine: it costs a second draw of every figure).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

__all__ = [
    "COINCIDE_RTOL",
    "LINESTYLES",
    "RASTER_DPI",
    "ZONE_COLORS",
    "coinciding",
    "fix_margins",
    "joined",
    "legend_below",
    "legend_right",
    "mark_lone_points",
    "note_empty_axes",
    "plain_log",
    "shade_zones",
]

#: Resolution (dpi) of the PNG figures the report writes (an 8 in figure is 880 px wide).
RASTER_DPI = 110
#: Curves agreeing within this fraction of the largest |value| drawn are drawn once.
COINCIDE_RTOL = 1e-6
#: Line styles cycled over channels that do not coincide (near-equal curves stay visible).
LINESTYLES = ("-", "--", "-.", ":")
#: Zone colours (the report's table colours).
ZONE_COLORS = {"A": "#d9f2dc", "B": "#f4f1c9", "C": "#f8dfc4", "D": "#f5c6c2"}


def coinciding(names: Sequence[str], curves: Sequence, rtol: float = COINCIDE_RTOL):
    """Group curves that coincide: [(names, curve), ...] in the order of ``names``.

    Two curves coincide when ``max |a - b| <= rtol * max_k max |curve_k|`` (finite values;
    NaN where the other is NaN); each group keeps its first member's curve.

    Examples
    --------
    >>> import numpy as np
    >>> g = coinciding(["xu", "xd", "yu"], [np.ones(3), np.ones(3) * (1 + 1e-9), np.zeros(3)])
    >>> [n for n, _ in g]
    [['xu', 'xd'], ['yu']]
    """
    arrs = [np.asarray(c, dtype=float) for c in curves]
    fin = [np.abs(a[np.isfinite(a)]) for a in arrs]
    scale = max((float(f.max()) for f in fin if f.size), default=0.0)
    tol = rtol * scale
    groups: list[tuple[list[str], np.ndarray]] = []
    for n, a in zip(names, arrs, strict=True):
        for members, rep in groups:
            if rep.shape != a.shape:
                continue
            na, nr = np.isnan(a), np.isnan(rep)
            if np.array_equal(na, nr) and (
                not (~na).any() or float(np.max(np.abs(a[~na] - rep[~na]))) <= tol
            ):
                members.append(n)
                break
        else:
            groups.append(([n], a))
    return groups


def joined(names: Sequence[str], sep: str = " = ") -> str:
    """``"xu = xd = yu = yd"``; for whirl modes ``"forward = backward translation"``."""
    names = list(names)
    if len(names) > 1:
        tails = {n.split(" ", 1)[1] if " " in n else "" for n in names}
        if len(tails) == 1 and "" not in tails:
            return sep.join(n.split(" ", 1)[0] for n in names) + " " + tails.pop()
    return sep.join(names)


def fix_margins(
    fig,
    left: float = 0.8,
    right: float = 0.25,
    top: float = 0.45,
    bottom: float = 0.55,
    hspace: float | None = None,
    wspace: float | None = None,
) -> None:
    """Margins in inches (robust to the figure size), set once: no layout engine.

    Each edge is moved to a quarter pixel at :data:`RASTER_DPI` (by less than a pixel): an
    axes edge on a whole or half pixel is a tie for the renderer's pixel snapping, which
    last-bit differences between machines then break either way."""
    w, h = fig.get_size_inches()

    def quarter(inches: float) -> float:
        return (math.floor(inches * RASTER_DPI) + 0.25) / RASTER_DPI

    kw = {
        "left": quarter(left) / w,
        "right": 1 - quarter(right) / w,
        "top": 1 - quarter(top) / h,
        "bottom": quarter(bottom) / h,
    }
    if hspace is not None:
        kw["hspace"] = hspace
    if wspace is not None:
        kw["wspace"] = wspace
    fig.subplots_adjust(**kw)


def _g(x, _pos=None) -> str:
    if x == 0:
        return "0"
    s = f"{x:g}"
    return s.replace("e-0", "e-").replace("e+0", "e").replace("e+", "e")


def plain_log(axis, minor: Sequence[float] = (2.0, 5.0)) -> None:
    """Log ticks with plain labels (0.01, 0.1, 1, 10: no mathtext), minor ticks only at
    ``minor`` multiples (labelled too when the axis spans less than two decades)."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    axis.set_major_locator(LogLocator(base=10.0, numticks=12))
    axis.set_major_formatter(FuncFormatter(_g))
    axis.set_minor_locator(LogLocator(base=10.0, subs=tuple(minor), numticks=12))
    lo, hi = sorted(axis.get_view_interval())
    span = math.log10(hi / lo) if lo > 0 and hi > 0 else 99.0
    axis.set_minor_formatter(FuncFormatter(_g) if span < 2.0 else NullFormatter())


def shade_zones(
    ax,
    limits: Sequence[float],
    orientation: str = "horizontal",
    names: str = "ABCD",
    top: float | None = None,
    label: bool = True,
) -> None:
    """Shade the ISO zones (A below ``limits[0]``, B, C, D above ``limits[-1]``) as bands and
    label each visible band inside the frame ("zone A"). ``orientation`` "horizontal": the
    zone variable is on the y axis; "vertical": on the x axis. The view is extended to show
    the start of the last zone (``top``: at least this far)."""
    import matplotlib.transforms as mtransforms

    horiz = orientation == "horizontal"
    get = ax.get_ylim if horiz else ax.get_xlim
    setl = ax.set_ylim if horiz else ax.set_xlim
    log = (ax.get_yscale() if horiz else ax.get_xscale()) == "log"
    lo, hi = get()
    want = max(hi, top if top is not None else limits[-1] * (1.6 if log else 1.1))
    setl(lo, want)
    lo, hi = get()
    edges = [lo, *limits, max(hi, limits[-1])]
    trans = (
        mtransforms.blended_transform_factory(ax.transAxes, ax.transData)
        if horiz
        else mtransforms.blended_transform_factory(ax.transData, ax.transAxes)
    )
    for z, a, b in zip(names, edges[:-1], edges[1:], strict=False):
        a, b = max(a, lo), min(b, hi)
        if b <= a:
            continue
        span = ax.axhspan if horiz else ax.axvspan
        span(a, b, color=ZONE_COLORS[z], alpha=0.55, lw=0, zorder=0)
        if not label:
            continue
        mid = math.sqrt(a * b) if log and a > 0 else 0.5 * (a + b)
        if horiz:
            ax.text(
                0.995,
                mid,
                f"zone {z}",
                transform=trans,
                ha="right",
                va="center",
                fontsize=8,
                color="0.25",
                zorder=1,
            )
        else:
            ax.text(
                mid,
                0.985,
                f"zone {z}",
                transform=trans,
                ha="center",
                va="top",
                fontsize=8,
                color="0.25",
                zorder=1,
            )
    setl(lo, hi)
    if log and label:  # the zone limits as labelled ticks (log axes have none there)
        axis = ax.yaxis if horiz else ax.xaxis
        ticks = [t for t in axis.get_majorticklocs() if lo <= t <= hi]
        axis.set_ticks(sorted({*ticks, *(x for x in limits if lo <= x <= hi)}))
        axis.set_major_formatter(_formatter())
        setl(lo, hi)


def _formatter():
    from matplotlib.ticker import FuncFormatter

    return FuncFormatter(_g)


def _title(ax, title: str | None) -> str | None:
    """The legend title, with the coincidence note when a label joins curves with " = "."""
    import re

    labels = ax.get_legend_handles_labels()[1]
    if any(re.search(r"[A-Za-z_]\w* = [A-Za-z_]", lab) for lab in labels):
        note = f"a = b: equal within {_g(COINCIDE_RTOL)}"
        return f"{title}\n{note}" if title else note
    return title


def legend_right(ax, title: str | None = None, **kw):
    """Legend outside the axes, to the right (leave ``right`` margin for it); none when
    nothing is labelled."""
    if not ax.get_legend_handles_labels()[1]:
        return None
    kw.setdefault("fontsize", 8)
    title = _title(ax, title)
    return ax.legend(
        loc="upper left",
        bbox_to_anchor=(1.01, 1.0),
        borderaxespad=0.0,
        title=title,
        title_fontsize=8,
        frameon=False,
        **kw,
    )


def legend_below(ax, ncol: int = 4, title: str | None = None, gap: float = 0.5, **kw):
    """Legend outside the axes, ``gap`` inches below them (under the x label; leave
    ``bottom`` margin for it). Call it after the figure's margins are set. None when nothing
    is labelled."""
    if not ax.get_legend_handles_labels()[1]:
        return None
    kw.setdefault("fontsize", 8)
    title = _title(ax, title)
    h = ax.get_position().height * ax.figure.get_size_inches()[1]
    return ax.legend(
        loc="upper center",
        bbox_to_anchor=(0.5, -gap / max(h, 0.1)),
        borderaxespad=0.0,
        ncol=ncol,
        title=title,
        title_fontsize=8,
        frameon=False,
        **kw,
    )


def _finite_points(line) -> int:
    """How many points of ``line`` are finite in x and y; -1 when its data are not numbers
    (units, dates) or x and y differ in length (neither lone nor empty)."""
    try:
        x = np.asarray(line.get_xdata(orig=True), float)
        y = np.asarray(line.get_ydata(orig=True), float)
    except (TypeError, ValueError):
        return -1
    if x.shape != y.shape:
        return -1
    return int(np.sum(np.isfinite(x) & np.isfinite(y)))


def mark_lone_points(fig) -> int:
    """Give a marker to every line of ``fig`` with a single finite point and none (a curve
    over one speed draws nothing otherwise); returns how many."""
    n = 0
    for ax in fig.axes:
        for line in ax.get_lines():
            if line.get_marker() not in (None, "", "None", " ", "none"):
                continue
            if _finite_points(line) == 1:
                line.set_marker("o")
                line.set_markersize(4)
                n += 1
    return n


def note_empty_axes(fig) -> int:
    """Write "nothing to draw" inside every axes of ``fig`` whose lines hold no finite point
    (the package draws undefined values, those of an unstable loop, as nan); returns how many
    axes it labelled."""
    n = 0
    for ax in fig.axes:
        lines = [ln for ln in ax.get_lines() if ln.get_transform() == ax.transData]  # data
        if not lines or ax.collections or ax.images:
            continue
        if all(_finite_points(line) == 0 for line in lines):
            ax.text(
                0.5,
                0.5,
                "nothing to draw: not defined at any point shown\n"
                "(the closed loop is unstable there)",
                transform=ax.transAxes,
                ha="center",
                va="center",
                fontsize=9,
                color="0.3",
                bbox={"fc": "white", "ec": "0.8", "lw": 0.5},
                zorder=5,
            )
            n += 1
    return n
