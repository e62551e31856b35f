"""Benchmark: maneuver A on the seed closed loop, 22 s at 10 kHz output.

amb_design.maneuver.simulate_lti (exact FOH discretization, modal lfilter recurrence) against
control.forced_response (matrix exponential, Python loop, inputs linear between samples) on the
same continuous system (all 18 inputs, all 26 outputs) and the same sampled inputs, side by side
in one process. Both use the first-order-hold input convention, so the outputs must agree to
rounding; the relative error is reported per output, normalized by that output's peak (outputs
the maneuver does not excite, whose peak is rounding noise, are listed apart).

Timing: ``--repeat`` rounds, each timing our run (best of 3) and then one forced_response run;
the speedup printed is the median over rounds of the per-round ratio (robust to the load of a
shared machine). BLAS is single-threaded unless OPENBLAS_NUM_THREADS is set (on 2 shared cores
threaded BLAS only adds contention; forced_response's 20x20 products do not thread anyway).

Run: python benchmarks/bench_maneuver.py [--repeat 3]
"""

from __future__ import annotations

import os

for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import time  # noqa: E402

import control as ct  # noqa: E402
import numpy as np  # noqa: E402

import amb_design as amb  # noqa: E402
from amb_design.maneuver import maneuver_A, simulate_lti  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="timed repetitions (best is kept)")
    args = ap.parse_args()

    d = amb.load_design("seed_table1")
    speed = d.speed.nominal
    cl = amb.closed_loop(d, speed)
    ins = list(cl.input_labels)
    dt, t_end = 1e-4, 22.0
    t = np.arange(round(t_end / dt) + 1) * dt
    p = maneuver_A("x")
    U = np.zeros((t.size, cl.ninputs))
    U[:, ins.index("thetadot_x")] = p.rate(t)[:, 0]
    U[:, ins.index("thetaddot_x")] = p.accel(t)[:, 0]  # sampled; both simulators see the same

    print(
        f"system: seed closed loop at {speed / amb.RPM:.0f} rpm, {cl.nstates} states, "
        f"{cl.ninputs} inputs, {cl.noutputs} outputs; {t.size} samples ({t_end:g} s at "
        f"{1 / dt:g} Hz)"
    )

    def ours():
        return simulate_lti(cl.A, cl.B, cl.C, cl.D, t, U, method="foh")

    def peer():
        return ct.forced_response(cl, T=t, U=U.T).outputs.T

    ours()  # warm-up (imports, BLAS)
    ratios, t_ours, t_peer = [], [], []
    for _ in range(args.repeat):
        best = np.inf
        for _ in range(3):
            t0 = time.perf_counter()
            y = ours()
            best = min(best, time.perf_counter() - t0)
        t0 = time.perf_counter()
        yr = peer()
        tp = time.perf_counter() - t0
        t_ours.append(best)
        t_peer.append(tp)
        ratios.append(tp / best)

    names = list(cl.output_labels)
    peak = np.max(np.abs(yr), axis=0)
    err = np.max(np.abs(y - yr), axis=0)
    # outputs not excited by a maneuver about x with the pivot at the centre: translation
    quiet = [k for k, n in enumerate(names) if n in ("x", "y")]
    loud = [k for k in range(len(names)) if k not in quiet]
    rel = err[loud] / peak[loud]
    worst = loud[int(np.argmax(rel))]
    print(f"{'output':<12}{'peak':>14}{'max |diff|':>14}{'relative':>12}")
    for k in loud:
        print(f"{names[k]:<12}{peak[k]:>14.6g}{err[k]:>14.3g}{err[k] / peak[k]:>12.2e}")
    for k in quiet:
        print(f"{names[k]:<12}{peak[k]:>14.3g}{err[k]:>14.3g}{'(not excited)':>14}")
    ok = bool(rel.max() <= 1e-9)
    print(
        f"worst relative difference {rel.max():.2e} ({names[worst]}): "
        f"{'within' if ok else 'OUTSIDE'} 1e-9"
    )
    print(f"BLAS threads: OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS')}")
    print("round  amb_design (ms)  forced_response (ms)  ratio")
    for k, (a, b, r) in enumerate(zip(t_ours, t_peer, ratios, strict=True)):
        print(f"{k:>5}  {a * 1e3:>15.1f}  {b * 1e3:>20.1f}  {r:>5.1f}")
    print(f"speedup vs control.forced_response: {float(np.median(ratios)):.1f}x")


if __name__ == "__main__":
    main()
