"""Benchmark: maneuver A on the seed closed loop, 22 s at 10 kHz output.

amb_design.model.simulate_lti (exact FOH discretization, modal lfilter recurrence) against
control.forced_response (matrix exponential, Python loop, inputs linear between samples) on the
same continuous system (all 18 inputs, all 26 outputs) and the same sampled inputs, side by side
in one process. Both use the first-order-hold input convention, so the outputs must agree to
rounding; the relative error is reported per output, normalized by that output's peak (outputs
the maneuver does not excite, whose peak is rounding noise, are listed apart).

Cold and warm, both sides: *cold* is the first call in the process (after the imports), *warm*
the median of ``--repeat`` later calls; the ratios cold/cold and warm/warm are printed.

What bounds the ratio: with all 26 outputs, forming the outputs (a (outputs x states) by
(states x N) product, N = 220 001 samples, done in time chunks) is a large share of amb_design's
time, while forced_response's per-step loop hardly depends on the number of outputs. The
benchmark also prints the run for the 6 outputs a maneuver check reads (tilts and control
currents), the faster path when only those are wanted. BLAS is single-threaded (amb_design's
own limiter, and OPENBLAS_NUM_THREADS=1 for the peer unless set: on 2 shared cores threaded BLAS
only adds contention; forced_response's 20x20 products do not thread anyway).

Run: python benchmarks/bench_maneuver.py [--repeat 5]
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
from amb_design.maneuver import maneuver_A  # noqa: E402
from amb_design.model import simulate_lti  # noqa: E402

SUBSET = ("beta", "alpha", "i_xu", "i_xd", "i_yu", "i_yd")


def _timed(f):
    t0 = time.perf_counter()
    out = f()
    return time.perf_counter() - t0, out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7, help="warm runs (median)")
    args = ap.parse_args()

    d = amb.load_design("seed_table1")
    speed = d.speed.nominal
    cl = amb.closed_loop(d, speed)
    ins, names = list(cl.input_labels), list(cl.output_labels)
    dt, t_end = 1e-4, 22.0
    t = np.arange(round(t_end / dt) + 1) * dt
    p = maneuver_A("x")
    U = np.zeros((t.size, cl.ninputs))
    U[:, ins.index("thetadot_x")] = p.rate(t)[:, 0]
    U[:, ins.index("thetaddot_x")] = p.accel(t)[:, 0]  # sampled; both simulators see the same
    A, B, C, D = cl.A, cl.B, cl.C, cl.D
    rows = [names.index(o) for o in SUBSET]

    print(
        f"system: seed closed loop at {speed / amb.RPM:.0f} rpm, {cl.nstates} states, "
        f"{cl.ninputs} inputs, {cl.noutputs} outputs; {t.size} samples ({t_end:g} s at "
        f"{1 / dt:g} Hz)"
    )

    def ours():
        return simulate_lti(A, B, C, D, t, U, method="foh")

    def ours_subset():
        return simulate_lti(A, B, C[rows], D[rows], t, U, method="foh")

    def ours_one():  # the modal recurrence with the smallest output product: the floor
        return simulate_lti(A, B, C[rows[:1]], D[rows[:1]], t, U, method="foh")

    def peer():
        return ct.forced_response(cl, T=t, U=U.T).outputs.T

    o_cold, y = _timed(ours)
    o_runs = [_timed(ours)[0] for _ in range(args.repeat)]
    o_warm = float(np.median(o_runs))
    s_warm = float(np.median([_timed(ours_subset)[0] for _ in range(args.repeat)]))
    f_warm = float(np.median([_timed(ours_one)[0] for _ in range(args.repeat)]))

    p_cold, yr = _timed(peer)
    p_warm = float(np.median([_timed(peer)[0] for _ in range(max(1, args.repeat // 2))]))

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
    print(
        f"amb_design.model.simulate_lti, all {len(names)} outputs: cold {o_cold * 1e3:.1f} ms, "
        f"warm {o_warm * 1e3:.1f} ms (median of {args.repeat})"
    )
    print(
        f"  {len(SUBSET)} outputs ({', '.join(SUBSET)}): warm {s_warm * 1e3:.1f} ms; "
        f"ratio vs forced_response (all outputs, warm): {p_warm / s_warm:.1f}x"
    )
    print(
        f"  what bounds the ratio: 1 output (the modal recurrence alone) warm {f_warm * 1e3:.1f} "
        f"ms; forming all {len(names)} outputs adds {(o_warm - f_warm) * 1e3:.1f} ms "
        f"({(o_warm - f_warm) / o_warm:.0%} of the all-output time), forced_response's per-step "
        "loop hardly depends on the number of outputs"
    )
    print(
        f"control.forced_response, all outputs: cold {p_cold * 1e3:.1f} ms, "
        f"warm {p_warm * 1e3:.1f} ms (median of {max(1, args.repeat // 2)})"
    )
    print(
        f"speedup vs control.forced_response (all outputs): cold {p_cold / o_cold:.1f}x, "
        f"warm {p_warm / o_warm:.1f}x"
    )


if __name__ == "__main__":
    main()
