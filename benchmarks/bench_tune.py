"""Benchmark: ``amb.tune`` on the seed (PID + cross-feedback over 0-6000 rpm, the derivation of
``seed_table1_tuned``) against a brute-force grid over the same five gains that checks every
candidate as the tuner's certificate does, with ``control.frequency_response``.

What the grid does per candidate: the sensitivity ``d_sensor_xu -> sensor_xu`` of the closed loop
(``amb.closed_loop``) at the nominal parameters and the 32 box vertices, at the certificate's 21
speeds, on ``--freqs`` frequencies (its peak on that grid: a lower bound, where the tuner's
certificate is exact over frequency). It is *measured* on ``--subset`` (design, speed, vertex)
evaluations and *extrapolated* to ``--grid`` values per gain (``grid**5`` candidates x 21 x 33
evaluations); the printed ratio says so. A grid that coarse would still not find the tuner's
optimum between its points. At the tuner's gains both sides' peak |S| at the certificate's worst
point are printed side by side.

Run: python benchmarks/bench_tune.py [--grid 5] [--subset 12] [--freqs 200]
"""

from __future__ import annotations

import argparse
import itertools
import time

import control as ct
import numpy as np

import amb_design as amb
from amb_design.tune import TuneGoals


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grid", type=int, default=5, help="grid values per gain")
    ap.add_argument("--subset", type=int, default=12, help="evaluations timed for the peer")
    ap.add_argument("--freqs", type=int, default=200, help="peer frequency grid")
    args = ap.parse_args()

    seed = amb.load_design("seed_table1")
    goals = TuneGoals(structure="pid+cross", speed_rpm=(0.0, 6000.0))
    t0 = time.perf_counter()
    r = amb.tune(seed, goals)
    cold = time.perf_counter() - t0
    t0 = time.perf_counter()
    amb.tune(seed, goals)
    warm = time.perf_counter() - t0
    print(
        f"amb.tune (pid + cross, 0-6000 rpm): {'certified' if r.certificate.certified else 'NOT'}"
        f" worst exact |S| {r.certificate.worst_peak_s:.4f}; cold {cold:.2f} s, warm {warm:.2f} s"
    )

    # the peer: one (design, speed, vertex) evaluation with python-control
    tuned = r.design
    box = tuned.uncertainty
    names = sorted(box)
    vertices = [{}] + [
        dict(zip(names, ends, strict=True)) for ends in itertools.product(*(box[n] for n in names))
    ]
    speeds = np.linspace(0.0, 6000.0, goals.n_cert_speeds) * amb.RPM
    omega = np.logspace(np.log10(2 * np.pi * 0.5), np.log10(2 * np.pi * 5000.0), args.freqs)

    def peer_peak(design, params, speed) -> float:
        d = design.with_params(params) if params else design
        S = amb.closed_loop(d, speed)["sensor_xu", "d_sensor_xu"]
        return float(np.max(np.abs(ct.frequency_response(S, omega).complex)))

    rng = np.random.default_rng(0)
    picks = [
        (vertices[int(rng.integers(len(vertices)))], float(speeds[int(rng.integers(len(speeds)))]))
        for _ in range(args.subset)
    ]
    t0 = time.perf_counter()
    for p, w in picks:
        peer_peak(tuned, p, w)
    per_eval = (time.perf_counter() - t0) / args.subset
    n_cand = args.grid**5
    n_eval = n_cand * len(vertices) * len(speeds)
    peer_total = n_eval * per_eval
    print(
        f"brute-force grid with control.frequency_response: {per_eval * 1e3:.1f} ms per (design, "
        f"speed, vertex) on {args.freqs} frequencies, measured on {args.subset}; {args.grid}^5 = "
        f"{n_cand} candidates x {len(speeds)} speeds x {len(vertices)} points = {n_eval} "
        f"evaluations: {peer_total:.3g} s extrapolated ({peer_total / 86400:.3g} days)"
    )

    # side by side at the tuner's gains, where its certificate found the worst |S|
    top = speeds[-1]
    worst_peer = max(peer_peak(tuned, p, top) for p in vertices)
    print(
        f"at the tuned gains, 6000 rpm, nominal + 32 vertices, channel xu: grid peak |S| "
        f"{worst_peer:.4f} (python-control, {args.freqs} frequencies: a lower bound) vs the "
        f"certificate's exact {r.certificate.worst_peak_s:.4f} ({r.certificate.worst_where})"
    )
    print(
        f"speedup vs brute-force grid (extrapolated): cold {peer_total / cold:.3g}x, "
        f"warm {peer_total / warm:.3g}x"
    )


if __name__ == "__main__":
    main()
