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
#   of the differential pair, and bearing displacement against the clearance zones;
# * the synchronous (1X) load of the unbalance at the nominal speed, with and without the
#   speed-tracking notch (its switch, gain and fraction are sliders too).

# %%
# %matplotlib inline
import tempfile
from pathlib import Path

import numpy as np
from IPython.display import display

import amb_design as amb
from amb_design.analysis.synchronous import synchronous
from amb_design.feedforward import LambdaUpdater, synthetic_telemetry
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
# ## The tune button, and the tuned preset
#
# The app's **tune** button runs `amb.tune` from the sliders' values: convex-concave steps on
# the ISO 14839-3 sensitivity over the speed range and the `[uncertainty]` box, each result
# certified by the library's exact checks (about half a minute), and puts the tuned gains on
# the sliders with the before/after sensitivity below the app. The shipped preset
# `seed_table1_tuned` is the same tool's result from the seed over 0-6000 rpm with the tilt
# cross-feedback (`python -m amb_design.tune ... --structure pid+cross`, the command is in its
# file). Before and after, over the same speeds:

# %%
tuned_preset = amb.load_design("seed_table1_tuned")
seed_6000 = design.updated({"speed.max_rpm": 6000.0})
for name, d in (("seed over 0-6000 rpm", seed_6000), ("seed_table1_tuned", tuned_preset)):
    r = evaluate(d)
    w, m = r.worst, r.maneuver_summary()
    print(
        f"{name}: worst |S| {w['peak']:.3f} (zone {w['zone']}), peak tilt "
        f"{m['peak_tilt_deg']:.4f} deg (maneuver A at {d.speed.nominal_rpm:.0f} rpm)"
    )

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
# ## The speed-tracking notch
#
# The app's checkbox puts the generalized notch (unbalance force rejection, `[notch]` in the
# design file) in the loop; its gain (1/s: how fast the notch poles decay) and fraction (the
# share of the controller's 1X action it removes) have sliders. Every number above then has the
# filter in the loop, and the table beside them shows the 1X load at the nominal speed with and
# without it. The seed's Table 1 unbalance (read as static, at the rotor centre) needs 0.64 A of
# 1X current at 3000 rpm, more than the 0.5 A linear range; the notch removes the current, and
# the rotor then whirls about its inertia axis, pushed out by the negative stiffness: a
# displacement in ISO 14839-2 zone D. Current and displacement trade against each other.

# %%
sync = synchronous(design)
s = sync.summary()
for label, r in (("own controller", s), ("with the notch", s["notch"])):
    print(
        f"{label}: {r['current_a']:.3g} A ({r['current_fraction']:.2f} of the range), "
        f"{r['displacement_um']:.1f} um, zone {r['zone']} at {r['speed_rpm']:.0f} rpm"
    )
sync_fig = sync.plot()

# %%
notched, notched_result = tuning_update(design, {"notch": 1.0}, maneuver=None)
w = notched_result.worst
print(
    f"with the notch: worst |S| {w['peak']:.3f} (zone {w['zone']}), min damping "
    f"{notched_result.min_damping:.3f}"
)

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

# %% [markdown]
# ## Lambda from flight data
#
# The seed ends with "the optimal compensation factor lambda can be identified through
# iterative tuning". `identify_lambda` does it from a logged maneuver: the gyro samples the
# compensator read, the coil currents, the lambda flown. Here the logs are made by the model
# (`synthetic_telemetry`) for a true plant that differs from the design (current stiffness
# x1.07, polar inertia x0.96, gyro scale x1.01) with gyro and current noise; each maneuver is
# flown with the lambda the previous one recommended (`LambdaUpdater`). The optimum for that
# plant is near 0.96 / (1.01 * 1.07) = 0.888: the estimate reaches it in one maneuver and the
# update stays there. A real log is read with `amb.telemetry_from_csv(path, lam=...)`, or from
# the command line: `python -m amb_design.feedforward identify --telemetry log.csv`.

# %%
truth = {"Ki": 1.07, "Jp": 0.96, "gyro_scale": 1.01}
noise = {"gyro": 1e-4, "current": 2e-3}  # rad/s, A: white, at the 1 kHz log rate
maneuver = amb.maneuver_A("x", start=0.5, reverse=6.5)  # maneuver A, 0.5 s of rest first
updater = LambdaUpdater(design, lam=1.0)
for k in range(3):
    log = synthetic_telemetry(design, truth, maneuver, updater.lam, t_end=8.5, noise=noise, seed=k)
    est = updater.update(log)
    lo, hi = est.ci[0]
    print(f"maneuver {k + 1}: flown {log.lam:.4f} -> estimate {est.lam:.4f} [{lo:.4f}, {hi:.4f}]")
history_fig = updater.history.plot()
