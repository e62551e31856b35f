"""Benchmark: the maneuver envelope at one speed, by superposition against repeated simulation.

amb_design.maneuver.maneuver_envelope (one unit acceleration-step response per axis, every
trial rate's peaks from six shifted copies of it, secant-bracketed Illinois search) against the
plain way to find the largest allowed rate: bisection on the rate, one
``control.forced_response`` of the whole maneuver per trial (the same closed loop restricted to
the 8 outputs the limits read, the same grid step, inputs linear between samples), side by side
in one process. Both find the largest peak rate about x at 0.1 rad/s^2 that keeps the radial
bearing displacement and the control current inside the limits at the nominal speed, to a
relative 1e-3; the two rates must agree to that tolerance.

Cold and warm for amb_design: *cold* is the first call in the process (after the imports),
*warm* the median of ``--repeat`` later calls. The peer runs once (each of its trials is a full
simulation; its time is the sum). BLAS is single-threaded (OPENBLAS_NUM_THREADS=1 unless set).

Run: python benchmarks/bench_envelope.py [--repeat 5]
"""

from __future__ import annotations

import os

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402

import control as ct  # noqa: E402
import numpy as np  # noqa: E402

import amb_design as amb  # noqa: E402
from amb_design.maneuver import current_limit, default_dt, maneuver_envelope, rate_profile  # noqa: E402

RTOL = 1e-3
ACCEL = 0.1  # rad/s^2 (maneuver A)
HOLD = 5.0  # s


def _timed(f):
    t0 = time.perf_counter()
    out = f()
    return time.perf_counter() - t0, out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="warm runs of amb_design (median)")
    args = ap.parse_args()

    d = amb.load_design("seed_table1")
    speed = d.speed.nominal
    h = default_dt(d, speed)
    d_lim = d.limits.displacement_zones[0] * d.bearings.clearance
    i_lim = current_limit(d)
    cl = amb.closed_loop(d, speed)
    ins, outs = list(cl.input_labels), list(cl.output_labels)
    chans = ("xu", "xd", "yu", "yd")
    rows = [outs.index(c) for c in chans] + [outs.index(f"i_{c}") for c in chans]
    cols = [ins.index("thetadot_x"), ins.index("thetaddot_x")]
    sys = ct.ss(cl.A, cl.B[:, cols], cl.C[rows], cl.D[np.ix_(rows, cols)])
    print(
        f"system: seed closed loop at {speed / amb.RPM:.0f} rpm, {cl.nstates} states, 2 inputs "
        f"(rate, acceleration about x), 8 outputs; grid step {h:g} s; limits "
        f"{d_lim * 1e6:.4g} um radial, {i_lim:.3g} A"
    )

    def ours():
        return maneuver_envelope(d, speeds=[speed], axes=("x",), rtol=RTOL).at_nominal["x"]

    trials = []

    def g(w):
        """max(displacement/limit, current/limit) of the maneuver at peak rate w (one run)."""
        M = max(1, round(w / ACCEL / h))
        a = w / (M * h)  # the ramp time on the grid, as the envelope rounds it
        p = rate_profile(a, w, start=4.0, reverse=4.0 + M * h + HOLD, axis="x")
        t = np.arange(round((p.duration + 4.0) / h) + 1) * h
        U = np.vstack([p.rate(t)[:, 0], p.accel(t)[:, 0]])
        y = ct.forced_response(sys, T=t, U=U).outputs
        r = max(np.hypot(y[0], y[2]).max(), np.hypot(y[1], y[3]).max())
        trials.append(w)
        return max(r / d_lim, np.abs(y[4:]).max() / i_lim)

    def peer():
        lo, hi = 0.0, 0.1
        while g(hi) <= 1.0:  # bracket by doubling from maneuver A's rate
            lo, hi = hi, 2 * hi
        while hi - lo > RTOL * hi:
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if g(mid) <= 1.0 else (lo, mid)
        return lo

    cold, v_ours = _timed(ours)
    warm = statistics.median(_timed(ours)[0] for _ in range(args.repeat))
    t_peer, v_peer = _timed(peer)
    print(f"amb_design: {v_ours:.5f} rad/s, cold {cold:.3f} s, warm {warm:.3f} s (median)")
    print(
        f"peer (bisection, forced_response per trial): {v_peer:.5f} rad/s, {len(trials)} "
        f"trials, {t_peer:.2f} s"
    )
    agree = abs(v_ours / v_peer - 1)
    print(f"rates agree to {agree:.1e} relative (tolerance {RTOL:g})")
    print(f"ratio cold {t_peer / cold:.1f}x, warm {t_peer / warm:.1f}x")


if __name__ == "__main__":
    main()
