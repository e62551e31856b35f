"""The figure rules of :mod:`amb_design._plot`, checked on a drawn matplotlib Figure.

``problems(fig)`` lists what a figure breaks, in words (empty: it follows the rules):

* a title (an axes title or a suptitle);
* every axis label names one quantity with its unit in parentheses at the end, ``(Hz)`` on
  every frequency axis, ``µm`` rather than ``um``;
* no text leaves the figure (nothing clipped at the edge of the PNG);
* legends sit outside every axes (they hide no data);
* ISO zone labels ("zone A") sit inside their axes.

Extents are compared in pixels at the figure's own dpi with a 1.5 px allowance: antialiased
text extents are rounded to whole pixels by the renderer, and a legend placed against the axes
(``borderaxespad=0``) may touch it.
"""

from __future__ import annotations

import re

TOL_PX = 1.5
_UNIT = re.compile(r"\([^()]+\)\s*$")


def _overlap(a, b) -> bool:
    return min(a.x1, b.x1) - max(a.x0, b.x0) > TOL_PX and min(a.y1, b.y1) - max(a.y0, b.y0) > TOL_PX


def _inside(inner, outer) -> bool:
    return (
        inner.x0 >= outer.x0 - TOL_PX
        and inner.x1 <= outer.x1 + TOL_PX
        and inner.y0 >= outer.y0 - TOL_PX
        and inner.y1 <= outer.y1 + TOL_PX
    )


def problems(fig) -> list[str]:
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    if not isinstance(fig.canvas, FigureCanvasAgg):
        FigureCanvasAgg(fig)
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    out = []
    sup = fig._suptitle.get_text() if getattr(fig, "_suptitle", None) is not None else ""
    if not sup and not any(ax.get_title() for ax in fig.axes):
        out.append("no title")
    data_axes = [ax for ax in fig.axes if ax.get_visible() and ax.axison]
    for ax in data_axes:
        for which, lab in (("x", ax.get_xlabel()), ("y", ax.get_ylabel())):
            if not lab:
                continue
            if not _UNIT.search(lab):
                out.append(f"{which} label {lab!r}: no unit in parentheses")
            unit = _UNIT.search(lab)
            if (
                re.search(r"frequency|Im\(s\)|Re\(s\)", lab)
                and unit
                and unit.group(0).strip()
                in (
                    "(rad/s)",
                    "(1/s)",
                )
            ):
                out.append(f"{which} label {lab!r}: a frequency axis not in Hz")
            if re.search(r"\bum\b", lab):
                out.append(f"{which} label {lab!r}: 'um' for micrometres")
    fb = fig.bbox
    for ax in data_axes:  # what is drawn of it: labels, drawn tick labels, title, legend
        if not _inside(ax.get_tightbbox(renderer), fb):
            name = ax.get_title() or ax.get_ylabel() or ax.get_xlabel()
            out.append(f"axes {name!r}: its drawing leaves the figure")
        for t in ax.texts:
            zone = re.fullmatch(r"zone [A-D]", t.get_text()) and t.get_visible()
            if zone and not _inside(t.get_window_extent(renderer), ax.bbox):
                out.append(f"label {t.get_text()!r} outside its axes")
    for t in fig.texts + ([fig._suptitle] if getattr(fig, "_suptitle", None) else []):
        shown = t.get_visible() and t.get_text().strip()
        if shown and not _inside(t.get_window_extent(renderer), fb):
            out.append(f"text {t.get_text()!r} leaves the figure")
    legends = [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
    legends += list(fig.legends)
    for leg in legends:
        lb = leg.get_window_extent(renderer)
        for ax in data_axes:
            if _overlap(lb, ax.bbox):
                labels = [x.get_text() for x in leg.get_texts()][:3]
                out.append(f"legend {labels} over an axes")
                break
    return out
