# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # Interactive tuning of the levitation controller
#
# Move a slider, see the margins and the maneuver response change. This notebook is kept as a
# plain-text jupytext "percent" file, `studies/tuning.py` (the source); `studies/tuning.ipynb`
# is generated from it with `jupytext --to ipynb studies/tuning.py`.
#
# Open it with `pip install -e ".[notebook]" jupyterlab` then `jupyter lab studies/tuning.ipynb`.
#
# What is evaluated on each change (`amb_design.tuning.evaluate`; its time per part is printed
# below):
#
# * the ISO 14839-3 sensitivity peak |S| of every channel over 50 speeds of the design's
#   range, and its zone (A < 3 <= B < 4 <= C < 5 <= D);
# * the loop-at-a-time gain, phase and balanced disk margins (loop broken at each sensor);
# * the closed-loop whirl modes (Campbell diagram) and the smallest damping ratio;
# * maneuver A (0.1 rad/s^2 to 0.1 rad/s about x) at the nominal speed, optionally with the
#   base-motion feedforward scaled by lambda: tilt, control currents against the linear range
#   of the differential pair, and bearing displacement against the clearance zones.

# %%
# %matplotlib inline
import tempfile
from pathlib import Path

import numpy as np
from IPython.display import display

import amb_design as amb
from amb_design.gates.__main__ import main as gates_main
from amb_design.report import report_analysis
from amb_design.tuning import evaluate, tuning_app, tuning_update, write_tuned_design

design = amb.load_design("seed_table1")
print(design.name, "-", design.description)

# %% [markdown]
# ## The seed design, evaluated once

# %%
result = evaluate(design)
display(result)

# %%
fig = result.plot()

# %%
print("time per part (ms):", {k: round(v, 1) for k, v in result.timings_ms.items()})

# %% [markdown]
# ## The report's numbers, exactly
#
# The tuning view is not a second engine: its peaks and margins are
# `amb_design.analysis.loop_metrics`, which the report and the gates read too. The analysis the
# report makes of the same speeds gives the same numbers to the last bit.

# %%
rep = report_analysis(design, result.speeds, quick=True)
same = (
    np.array_equal(rep.sensitivity.peak, result.peak)
    and np.array_equal(rep.margins.gain_margin_db, result.gain_margin_db)
    and np.array_equal(rep.margins.phase_margin_deg, result.phase_margin_deg)
    and np.array_equal(rep.margins.disk_margin, result.disk_margin)
)
w = rep.sensitivity.worst
print(
    f"report: worst |S| {w['peak']:.6f} ({w['channel']}, {w['freq_hz']:.3f} Hz, "
    f"{w['speed_rpm']:.0f} rpm); tuning: {result.worst['peak']:.6f}; identical: {same}"
)

# %% [markdown]
# ## The app
#
# Sliders for the shared PID gains kP, kI (1/s), kD (s), the derivative filter N (rad/s), the
# rotor speed of the maneuver run (rpm, saved as the nominal speed) and the feedforward factor
# lambda (0 = feedback alone). Each change re-evaluates (on release of the slider). The button
# writes the tuned design to the TOML file named beside it, which
# `python -m amb_design.gates --design FILE` and `python -m amb_design.report --design FILE`
# accept. (In a static rendering of this notebook the widgets do not respond.)

# %%
# start from feedback alone (lambda = 0; the seed design's own lambda is 1)
app = tuning_app(design, lam=0.0, path="tuned_design.toml")
display(app)

# %% [markdown]
# ## A changed kD, without the widgets
#
# `tuning_update` is the app's update step as a plain function: it applies slider values to the
# design and evaluates. A larger derivative gain adds damping to the tilt modes.

# %%
tuned, tuned_result = tuning_update(design, {"kD": 0.03})
for name, r in (("seed kD = 0.02", result), ("tuned kD = 0.03", tuned_result)):
    w, m = r.worst, r.maneuver_summary()
    print(
        f"{name}: worst |S| {w['peak']:.3f} ({w['channel']}, zone {w['zone']}), "
        f"min damping {r.min_damping:.3f}, min phase margin "
        f"{np.min(np.abs(r.phase_margin_deg)):.1f} deg, peak tilt {m['peak_tilt_deg']:.4f} deg, "
        f"peak current {m['peak_current_a']:.3f} A"
    )
tuned_fig = tuned_result.plot()

# %% [markdown]
# ## Writing the tuned design, and checking it
#
# The tuned design is written to TOML in a temporary folder, loaded back, and run through the
# CI gates (exit status 0: every gate passes; 1: a gate fails; 2: cannot evaluate).

# %%
with tempfile.TemporaryDirectory() as tmp:
    path = write_tuned_design(tuned, Path(tmp) / "tuned_design.toml")
    back = amb.load_design(path)
    assert back == tuned
    print(f"{path.name} loads back equal; controller kD = {back.controller.channels[0].kD}")
    status = gates_main(["--design", str(path)])
    print("gates exit status:", status)
