"""Benchmark: robust lambda over 1000 scenarios + certification on 10,000, against a brute-force
lambda grid that simulates each scenario with ``control.forced_response``.

Run:  python benchmarks/bench_feedforward.py [--subset 2] [--lambdas 25]

The brute force is *measured* on a small subset (``--subset`` scenarios x 2 lambdas) and
*extrapolated* to the full job (``--lambdas`` grid values x the design scenarios, plus one run per
certification scenario); the printed ratio says so. Its peaks are checked against ours on that
subset.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time

import control as ct
import numpy as np

import amb_design as amb
from amb_design.feedforward import (
    feedforward_closed_loop,
    feedforward_compensator,
    mismatch_set,
    robust_lambda,
    scenario_responses,
    sensor_model,
)
from amb_design.maneuver import maneuver_A


def brute_peak(d, prof, W, sc, lam, h):
    """Peak tilt of one scenario at one lambda with control.forced_response (uniform grid)."""
    td = d.with_params({k: sc[k] for k in ("Jp", "Ki", "amp_time_constant") if k in sc})
    sens = dataclasses.replace(
        sensor_model(d), gyro_scale=sc.get("gyro_scale", 1.0), gyro_delay=sc.get("gyro_delay", 0.0)
    )
    K = feedforward_compensator(d, W, lam=lam, sensors=sens)
    S = feedforward_closed_loop(d, W * sc.get("speed", 1.0), K, true_design=td)
    S = S[["beta", "alpha"], ["thetadot_x", "thetaddot_x"]]
    t = np.arange(0.0, prof.duration + 2.0 + h / 2, h)
    u = np.vstack([prof.rate(t)[:, 0], prof.accel(t)[:, 0]])
    r = ct.forced_response(S, T=t, U=u)
    return float(np.abs(r.outputs).max())


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--subset", type=int, default=2, help="scenarios simulated by brute force")
    ap.add_argument("--lambdas", type=int, default=25, help="brute-force lambda grid size")
    ap.add_argument("--h", type=float, default=5e-4, help="brute-force time step (s)")
    ap.add_argument("--repeat", type=int, default=2, help="warm runs of our job (median)")
    args = ap.parse_args(argv)
    d = amb.load_design()
    W = 3000 * amb.RPM
    prof = maneuver_A()
    sc = mismatch_set(d, n=1000, seed=0)
    # cold: the first job in the process (cvxpy's first compile, the first family); warm: the
    # median of --repeat more
    times = []
    for _ in range(1 + args.repeat):
        t0 = time.perf_counter()
        r = robust_lambda(d, prof, speed=W, scenarios=sc, certify_n=10000)
        times.append(time.perf_counter() - t0)
    t_cold, t_job = times[0], float(np.median(times[1:]))
    t_cert = r.certification.wall_time
    print(
        f"amb_design robust lambda: {len(sc)} design scenarios, certification on "
        f"{r.certification.n}: whole job cold {t_cold:.2f} s, warm {t_job:.2f} s (median of "
        f"{args.repeat}; certification {t_cert:.2f} s, solver {r.solve_time * 1e3:.1f} ms, "
        f"{r.iterations} iteration(s))"
    )
    print(
        f"  lambda = {r.lam:.4f}, worst peak tilt {math.degrees(r.worst_peak_tilt_rad):.5g} deg, "
        f"certified {math.degrees(r.certification.worst_peak_tilt_rad):.5g} deg"
    )
    # brute force on a subset
    idx = [r.worst_index] + [int(i) for i in range(100, 100 + args.subset - 1)]
    sub = sc.subset(idx)
    ours = scenario_responses(d, prof, sub, speed=W).Y
    run_times = []
    errs = []
    for j in range(len(sub)):
        for lam in (0.0, r.lam):
            t1 = time.perf_counter()
            pk = brute_peak(d, prof, W, sub.scenario(j), lam, args.h)
            run_times.append(time.perf_counter() - t1)
            y = ours[j, 0] + lam * (ours[j, 1] + ours[j, 2])
            errs.append(abs(pk / np.abs(y).max() - 1))
    runs = len(run_times)
    per_cold = run_times[0]
    per_run = float(np.median(run_times[1:])) if runs > 1 else per_cold
    n_runs_full = args.lambdas * len(sc) + r.certification.n
    t_full = per_run * n_runs_full
    t_full_cold = per_cold + per_run * (n_runs_full - 1)
    print(
        f"control.forced_response brute force: measured {runs} runs ({args.h * 1e3:g} ms grid), "
        f"first run {per_cold:.2f} s, then {per_run:.2f} s per run (median); peaks agree with "
        f"ours to {max(errs):.1e} (relative; forced_response interpolates the acceleration step "
        "linearly over one step)"
    )
    print(
        f"  EXTRAPOLATED to {args.lambdas} lambdas x {len(sc)} scenarios + "
        f"{r.certification.n} certification runs = {n_runs_full} runs: {t_full / 3600:.1f} h"
    )
    print(
        "ratio (brute force extrapolated / amb_design measured): "
        f"cold {t_full_cold / t_cold:.0f}x, warm {t_full / t_job:.0f}x"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
