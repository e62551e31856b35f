"""Benchmark: one re-evaluation of the tuning app (a slider moved) on the seed design.

A re-evaluation is what :func:`amb_design.tuning.tuning_update` does after a slider change:
the design is rebuilt with the new value (``Design.updated``, re-validated), its closed-loop
family rebuilt and balanced, and :func:`amb_design.tuning.evaluate` run: sensitivity peaks,
ISO zones and gain/phase/disk margins of the 4 channels over 50 speeds, the Campbell modes,
and maneuver A at the nominal speed (1 ms output step).

Peer, side by side in the same process: the separate calls a user would make,
``amb_design.analysis.sensitivity`` and ``amb_design.analysis.margins`` over the same 50
speeds (with their 2000-frequency plotting grids and the multiloop bounds) plus
``amb_design.maneuver.simulate`` of maneuver A (default 0.2 ms step). The tuning view reads the
same engine (``analysis.loop_metrics``), so its peaks and margins are *identical* to the
peer's (checked in the run); only the maneuver step differs (1 ms vs the default).

Cold and warm: the first re-evaluation in the process (cold) and the median of ``--repeat``
more, each with a different kD (0.018-0.024 s); the peer likewise (first run, median of
``--peer-repeat``). The machine is shared (2 cores): the medians are the numbers to quote.

Run: python benchmarks/bench_tuning.py [--repeat 15] [--peer-repeat 3]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import amb_design as amb
from amb_design.analysis import margins, sensitivity
from amb_design.maneuver import maneuver_A, simulate
from amb_design.tuning import evaluate, tuning_update


def _median_ms(ts) -> float:
    return float(np.median(ts) * 1e3)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=15, help="timed re-evaluations")
    ap.add_argument("--peer-repeat", type=int, default=3, help="timed peer runs")
    args = ap.parse_args()

    d0 = amb.load_design("seed_table1")
    kds = np.linspace(0.018, 0.024, args.repeat + 1)
    ts, parts = [], []
    for kd in kds:
        t0 = time.perf_counter()
        _, res = tuning_update(d0, {"kD": float(kd)})
        ts.append(time.perf_counter() - t0)
        parts.append(res.timings_ms)
    cold, warm = ts[0] * 1e3, _median_ms(ts[1:])
    n_states = res.campbell.all_eigenvalues.shape[1]
    print(
        f"design: seed_table1, {n_states} closed-loop states; 50 speeds "
        f"{d0.speed.min_rpm:.0f}-{d0.speed.max_rpm:.0f} rpm; maneuver A (x) at "
        f"{d0.speed.nominal_rpm:.0f} rpm, {res.maneuver.t.size} samples (dt 1 ms, "
        f"{res.maneuver.t[-1]:.0f} s)"
    )
    med = {k: float(np.median([p[k] for p in parts[1:]])) for k in parts[0]}
    print(
        f"ours  re-evaluation (updated design + family + 50-speed sensitivity/margins + "
        f"Campbell + maneuver A): cold {cold:.1f} ms, warm median {warm:.1f} ms, min "
        f"{min(ts[1:]) * 1e3:.1f} ms over {args.repeat} runs"
    )
    print(
        "      parts (warm median ms): "
        + ", ".join(f"{k} {v:.1f}" for k, v in med.items() if k != "total")
    )

    # ---- peer ---------------------------------------------------------------------------------
    d = d0.updated({"controller.kD": 0.021})
    sp = np.linspace(d.speed.min, d.speed.max, 50)
    t_all = []
    for k in range(args.peer_repeat + 1):
        dk = d0.updated({"controller.kD": 0.021 + 1e-4 * k}) if k else d
        t0 = time.perf_counter()
        ref_s = sensitivity(dk, speeds=sp)
        ref_m = simulate(dk, maneuver_A("x"))
        ref_g = margins(dk, speeds=sp)
        t_all.append(time.perf_counter() - t0)
        if k == 0:
            first = (ref_s, ref_m, ref_g)
    p_cold, p_warm = t_all[0] * 1e3, _median_ms(t_all[1:])
    print(
        f"peer  analysis.sensitivity + analysis.margins (50 speeds) + maneuver.simulate (A, dt "
        f"0.2 ms): cold {p_cold:.0f} ms, warm median {p_warm:.0f} ms"
    )
    print(f"speedup: cold {p_cold / cold:.1f}x, warm {p_warm / warm:.1f}x")

    # ---- same numbers? ------------------------------------------------------------------------
    ref_s, ref_m, ref_g = first
    fast = evaluate(d, speeds=sp)
    same = bool(
        np.array_equal(fast.peak, ref_s.peak)
        and np.array_equal(fast.gain_margin_db, ref_g.gain_margin_db)
        and np.array_equal(fast.phase_margin_deg, ref_g.phase_margin_deg)
        and np.array_equal(fast.disk_margin, ref_g.disk_margin)
    )
    a, b = fast.maneuver.summary(), ref_m.summary()
    dt_err = {
        k: abs(a[k] / b[k] - 1)
        for k in ("peak_tilt_deg", "peak_current_a", "peak_bearing_displacement_um")
    }
    print(f"peaks, zones and margins identical to the analysis package's: {same}")
    print(
        "maneuver peaks, 1 ms vs default 0.2 ms step (rel diff): "
        + ", ".join(f"{k} {v:.1e}" for k, v in dt_err.items())
    )
    print(f"re-evaluation: cold {cold:.1f} ms, warm {warm:.1f} ms")


if __name__ == "__main__":
    main()
