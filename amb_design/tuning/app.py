"""The tuning app: sliders over the fast view, and its update step without widgets.

:func:`tuning_update` is one step (values -> design -> :func:`~amb_design.tuning.evaluate`);
:func:`tuning_app` wraps it in ipywidgets.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from ..design import Design, load_design
from ..errors import InputError
from .design_io import tuned_design, tuning_values, write_tuned_design
from .view import TuningResult, evaluate

__all__ = ["synchronous_html", "tuning_app", "tuning_update"]


def tuning_update(
    design: Design, values: Mapping[str, float], **evaluate_kw
) -> tuple[Design, TuningResult]:
    """One step of the tuning app, without widgets: apply ``values`` and evaluate.

    The maneuver runs at the tuned nominal speed (``values["speed_rpm"]`` if given) with
    the feedforward factor ``values["lam"]`` if given, else feedback alone (lambda = 0).

    Parameters
    ----------
    design : Design
        The design the values are applied to.
    values : mapping
        As :func:`tuned_design`.
    **evaluate_kw
        Passed to :func:`evaluate` (``speeds``, ``maneuver``, ``margins`` ...).

    Returns
    -------
    (Design, TuningResult)

    Examples
    --------
    >>> import amb_design as amb
    >>> from amb_design.tuning import tuning_update
    >>> d, r = tuning_update(amb.load_design(), {"kD": 0.025, "lam": 0.5})
    >>> d.controller.channels[0].kD, r.lam
    (0.025, 0.5)
    """
    new = tuned_design(design, values)
    lam = float(values.get("lam", 0.0))
    return new, evaluate(new, lam=lam, **evaluate_kw)


def _slider_ranges(values: dict[str, float], design: Design) -> dict[str, tuple]:
    """(min, max, step) of each slider around the design's values."""

    def around(v, lo=0.2, hi=3.0, floor=0.0):
        v = max(v, floor)
        return (lo * v, hi * v, v / 100.0)

    kI = values["kI"]
    return {
        "kP": around(values["kP"], floor=1e-3),
        "kI": (0.0, max(5.0 * kI, 1.0), max(kI, 0.2) / 50.0),
        "kD": around(values["kD"], floor=1e-5),
        "N": around(values["N"], floor=1.0),
        "speed_rpm": (design.speed.min_rpm, design.speed.max_rpm, 10.0),
        "lam": (0.0, 1.5, 0.05),
        "notch_gain": (0.5, max(50.0, values["notch_gain"]), 0.5),
        "notch_fraction": (0.05, 1.0, 0.05),
    }


def synchronous_html(design: Design) -> str:
    """The synchronous load at the nominal speed, with the design's controller (its notch if
    enabled) and with the notch added: an HTML table for the app."""
    from ..analysis.synchronous import synchronous

    s = synchronous(design, [design.speed.nominal]).summary()
    rows = "".join(
        f"<tr><td>{lab}</td><td>{r['current_a']:.3g}</td><td>{r['current_fraction']:.2f}</td>"
        f"<td>{r['displacement_um']:.1f}</td><td>{r['zone']}</td></tr>"
        for lab, r in (("this design", s), ("with the notch", s["notch"]))
    )
    return (
        f"<b>1X load at {s['speed_rpm']:.0f} rpm</b> (unbalance and runout)<table><tr><th></th>"
        "<th>current (A)</th><th>of range</th><th>displacement (um)</th><th>ISO 14839-2</th>"
        f"</tr>{rows}</table>"
    )


def tuning_app(
    design: Design | str = "seed_table1",
    *,
    path: str = "tuned_design.toml",
    lam: float | None = None,
    speeds=None,
):
    """An ipywidgets app: sliders for kP, kI, kD, N, rotor speed and lambda, and the
    speed-tracking notch (on/off, gain, fraction); the sensitivity peak and zone per channel,
    the Campbell diagram and the maneuver A response with its limits (all with the notch in
    the loop when it is on), and the 1X load with and without the notch, re-evaluated on each
    change; a button that writes the tuned design to TOML, and a "tune" button that runs
    :func:`amb_design.tune.tune` from the current values (the sliders take the tuned gains;
    the before/after sensitivity is shown below).

    Parameters
    ----------
    design : Design or str
        The starting design (or a preset name / path for :func:`amb_design.load_design`).
    path : str
        Default file name of the tuned design (editable in the app).
    lam : float, optional
        Starting value of the lambda slider (0 = feedback alone); default the design's
        ``feedforward.lambda``. The written design carries the slider's value.
    speeds : array_like, optional
        Speeds of the sweep (rad/s), default 50 over the design's range.

    Returns
    -------
    ipywidgets.VBox
        The app; its ``.update(values)`` re-evaluates without the sliders (as the sliders
        do) and ``.state`` holds the last ``{"design", "result"}``.

    Raises
    ------
    ImportError
        If ipywidgets is not installed (``pip install amb_design[notebook]``).
    InputError
        For a design whose controller has no shared PID gains to slide (a user ``ss`` or
        ``tf`` system, or a gain schedule).
    """
    try:
        import ipywidgets as W
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError(
            "tuning_app needs ipywidgets (and IPython): pip install amb_design[notebook]"
        ) from exc
    import matplotlib.pyplot as plt

    from ..report import figure_bytes

    base = load_design(design) if isinstance(design, str | Path) else design
    if not isinstance(base, Design):
        raise InputError("design", f"expected a Design or preset name; got {type(design)}")
    if base.controller.type != "pid" or base.controller.schedule is not None:
        raise InputError(
            "design",
            "the tuning app's sliders set the shared PID gains; this design's controller is "
            + (
                f"a user {base.controller.type!r} system"
                if base.controller.type != "pid"
                else "gain-scheduled (controller.schedule)"
            )
            + ": evaluate it with amb_design.tuning.evaluate or the report",
        )
    vals = tuning_values(base)
    if lam is not None:
        vals["lam"] = float(lam)
    rng = _slider_ranges(vals, base)
    labels = {
        "kP": "kP",
        "kI": "kI (1/s)",
        "kD": "kD (s)",
        "N": "N (rad/s)",
        "speed_rpm": "speed (rpm)",
        "lam": "lambda",
        "notch_gain": "notch gain (1/s)",
        "notch_fraction": "notch fraction",
    }
    style = {"description_width": "90px"}
    layout = W.Layout(width="420px")
    sliders = {}
    for k, (lo, hi, st) in rng.items():
        fmt = ".0f" if k in ("N", "speed_rpm") else ".4g"
        sliders[k] = W.FloatSlider(
            value=vals[k],
            min=lo,
            max=hi,
            step=st,
            description=labels[k],
            continuous_update=False,
            readout_format=fmt,
            style=style,
            layout=layout,
        )
    sliders["notch"] = W.Checkbox(
        value=bool(vals["notch"]), description="speed-tracking notch", style=style, layout=layout
    )
    table = W.HTML()
    # the dashboard is a PNG in an Image widget, not a display() into an Output widget: a
    # headless runner (nbclient, nbconvert --execute) mimics a front end for Output widgets by
    # writing to the kernel's shell socket while it waits on that socket for the cell's reply,
    # and can miss the reply until its timeout (or forever without one)
    plot_out = W.Image(format="png")
    status = W.HTML()
    fname = W.Text(value=str(path), description="TOML file", style=style, layout=layout)
    button = W.Button(description="write tuned design", icon="save", button_style="primary")
    tune_button = W.Button(
        description="tune",
        icon="magic",
        tooltip="amb_design.tune: shared PID gains over the speed range and the uncertainty box",
    )
    tune_out = W.Image(format="png")  # before/after sensitivity of the last tune
    state: dict = {}

    def update(values=None):
        v = {k: float(s.value) for k, s in sliders.items()} if values is None else dict(values)
        try:
            d, r = tuning_update(base, v, speeds=speeds)
        except Exception as exc:  # shown in the app, never swallowed silently
            status.value = f"<span style='color:#c62828'>{type(exc).__name__}: {exc}</span>"
            return None
        state["design"], state["result"] = d, r
        table.value = r._repr_html_() + synchronous_html(d)
        status.value = ""
        fig = r.plot()
        plot_out.value = figure_bytes(fig, "png", dpi=80)
        plt.close(fig)
        return r

    def on_change(_change):
        update()

    def on_write(_b):
        d = state.get("design")
        if d is None:
            status.value = "<span style='color:#c62828'>nothing evaluated yet</span>"
            return
        try:
            p = write_tuned_design(d, fname.value)
        except Exception as exc:
            status.value = f"<span style='color:#c62828'>{type(exc).__name__}: {exc}</span>"
            return
        status.value = (
            f"wrote <code>{p}</code>: check it with <code>python -m amb_design.gates --design "
            f"{p}</code> and <code>python -m amb_design.report --design {p}</code>"
        )

    def on_tune(_b=None, goals=None):
        """Run :func:`amb_design.tune.tune` (shared PID gains) from the current design, set
        the sliders to the tuned gains and show the before/after sensitivity."""
        from ..tune import TuneGoals, tune

        d = state.get("design")
        if d is None:
            status.value = "<span style='color:#c62828'>nothing evaluated yet</span>"
            return None
        status.value = "tuning (about half a minute) ..."
        try:
            r = tune(d, goals or TuneGoals())
        except Exception as exc:  # shown in the app
            status.value = f"<span style='color:#c62828'>{type(exc).__name__}: {exc}</span>"
            return None
        state["tune"] = r
        for k in ("kP", "kI", "kD"):
            sl = sliders[k]
            sl.unobserve(on_change, names="value")
            sl.max = max(sl.max, 1.5 * r.gains[k])
            sl.value = r.gains[k]
            sl.observe(on_change, names="value")
        update()
        fig, ax = plt.subplots(figsize=(7, 3.5))
        r.plot(ax=ax)
        tune_out.value = figure_bytes(fig, "png", dpi=80)
        plt.close(fig)
        c = r.certificate
        status.value = (
            f"tuned in {r.elapsed_s:.0f} s: "
            + ", ".join(f"{k} {v:.4g}" for k, v in r.gains.items())
            + f"; worst exact |S| {c.worst_peak_s:.3f} at {c.worst_where} "
            + ("(certified)" if c.certified else "<b>(not certified: the best reached)</b>")
        )
        return r

    for s in sliders.values():
        s.observe(on_change, names="value")
    button.on_click(on_write)
    tune_button.on_click(on_tune)
    controls = W.VBox([*sliders.values(), W.HBox([fname, button]), tune_button, status])
    app = W.VBox([W.HBox([controls, table]), plot_out, tune_out])
    app.update = update
    app.state = state
    app.sliders = sliders
    app.write = on_write
    app.tune = on_tune
    update()
    return app
