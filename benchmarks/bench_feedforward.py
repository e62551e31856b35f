"""Benchmark: robust lambda over 1000 scenarios + certification on 10,000, against a brute-force
lambda grid that simulates each scenario with ``control.forced_response``; then one lambda over the
whole envelope (2000-4000 rpm x maneuvers A and B x the seed's mismatch box), certified on a fresh
sample of the envelope beside the single-point lambda, against the same brute force.

Run:  python benchmarks/bench_feedforward.py [--subset 2] [--lambdas 25] [--env-speeds 5]
          [--env-scenarios 200] [--env-certify 2000]

The brute force is *measured* on a small subset (``--subset`` scenarios x 2 lambdas) and
*extrapolated* to the full job (``--lambdas`` grid values x the design scenarios, plus one run per
certification scenario); the printed ratio says so. Its peaks are checked against ours on that
subset. For the envelope the brute force is extrapolated the same way: ``--lambdas`` values at
every (speed, maneuver, scenario) design point plus one run per certification point and design,
at the measured time per run of each maneuver.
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
    certify_envelope,
    envelope_gains,
    envelope_sample,
    feedforward_closed_loop,
    feedforward_compensator,
    mismatch_set,
    robust_lambda,
    scenario_responses,
    sensor_model,
)
from amb_design.maneuver import maneuver_A, maneuver_B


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
    ap.add_argument("--env-speeds", type=int, default=5, help="envelope design speeds")
    ap.add_argument("--env-scenarios", type=int, default=200, help="random scenarios per point")
    ap.add_argument(
        "--env-certify", type=int, default=2000, help="certification points per maneuver"
    )
    ap.add_argument("--no-envelope", action="store_true", help="skip the envelope part")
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
    import os

    print(f"load average {os.getloadavg()[0]:.2f} (1 min) on {os.cpu_count()} cores")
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
    if not args.no_envelope:
        envelope(args, d, r, per_run)
    return 0


def envelope(args, d, single, per_run_A):
    """One lambda over 2000-4000 rpm x {A, B} x the seed's mismatch box, certified on a fresh
    envelope sample, beside the single-point lambda on the same sample."""
    rng = (2000 * amb.RPM, 4000 * amb.RPM)
    profs = (maneuver_A(), maneuver_B())
    cpu0 = time.process_time()
    t0 = time.perf_counter()
    env = envelope_gains(
        d,
        profs,
        speeds=rng,
        n_speeds=args.env_speeds,
        n_scenarios=args.env_scenarios,
        certify_n=args.env_certify,
    )
    t_env = time.perf_counter() - t0
    c = env.certification
    sample = envelope_sample(d, args.env_certify, speeds=rng)
    t1 = time.perf_counter()
    sp = certify_envelope(single, d, profs, sample)
    t_sp = time.perf_counter() - t1
    t_job, cpu_job = time.perf_counter() - t0, time.process_time() - cpu0
    n_pts = env.n_scenarios * env.design_speeds.size * len(profs)
    print(
        f"amb_design envelope: {rng[0] / amb.RPM:.0f}-{rng[1] / amb.RPM:.0f} rpm "
        f"({env.design_speeds.size} design speeds) x maneuvers A, B x {env.n_scenarios} "
        f"scenarios of the seed's box = {n_pts} design points; certified on {c.n} fresh points "
        f"per maneuver: whole job {t_job:.2f} s wall, {cpu_job:.2f} s CPU (design + its "
        f"certification {t_env:.2f} s, of which certification {c.wall_time:.2f} s; the single "
        f"point on the same sample {t_sp:.2f} s; solver {env.solve_time * 1e3:.1f} ms, "
        f"{env.iterations} iteration(s))"
    )
    print(
        f"  envelope lambda = {env.coefficients['lambda']:.4f}: certified worst peak tilt "
        f"{math.degrees(c.worst_peak_tilt_rad):.5g} deg, worst peak current "
        f"{c.worst_peak_current:.4g} A (at {c.worst['speed_rpm']:.0f} rpm, maneuver "
        f"{c.worst['maneuver']})"
    )
    print(
        f"  single-point lambda = {single.lam:.4f} (3000 rpm, maneuver A): on the same sample "
        f"{math.degrees(sp.worst_peak_tilt_rad):.5g} deg, {sp.worst_peak_current:.4g} A (at "
        f"{sp.worst['speed_rpm']:.0f} rpm, maneuver {sp.worst['maneuver']}); "
        f"uncompensated {math.degrees(env.uncompensated_peak_tilt_rad):.5g} deg over the design "
        "points"
    )
    # the brute force: one forced_response run of maneuver B at the top speed, timed
    scB = envelope_sample(d, 0, speeds=(rng[1], rng[1])).scenarios.scenario(0)
    tb = time.perf_counter()
    brute_peak(d, profs[1], rng[1], scB, single.lam, args.h)
    per_run_B = time.perf_counter() - tb
    per_run = 0.5 * (per_run_A + per_run_B)
    n_runs = args.lambdas * n_pts + 2 * 2 * c.n
    t_full = per_run * n_runs
    print(
        f"control.forced_response brute force: measured {per_run_A:.2f} s (A) and "
        f"{per_run_B:.2f} s (B) per run; EXTRAPOLATED to {args.lambdas} lambdas x {n_pts} design "
        f"points + 2 x 2 x {c.n} certification runs = {n_runs} runs: {t_full / 3600:.1f} h"
    )
    print(f"ratio (brute force extrapolated / amb_design measured): {t_full / t_job:.0f}x")


if __name__ == "__main__":
    sys.exit(main())
