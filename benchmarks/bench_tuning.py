"""Benchmark: one re-evaluation of the tuning app (a slider moved) on the seed design.

A re-evaluation is what :func:`amb_design.tuning.tuning_update` does after a slider change:
the design is rebuilt with the new value (``Design.updated``, re-validated), its closed-loop
family rebuilt and balanced, and :func:`amb_design.tuning.evaluate` run: sensitivity peaks,
ISO zones and gain/phase/disk margins of the 4 channels over 50 speeds, the Campbell modes,
and maneuver A at the nominal speed (1 ms output step). Warm start: the modules are imported
and one evaluation has run before timing (as in the app after its first draw).

Peer, side by side in the same process: the straightforward route a user would take,
``amb_design.analysis.sensitivity`` over the same 50 speeds (2000-frequency grid, per-speed
factorization) plus ``amb_design.maneuver.simulate`` of maneuver A (default 0.2 ms step);
and the same plus ``amb_design.analysis.margins``. The fast numbers are checked against the
peer's in the same run (relative differences printed).

Timing: ``--repeat`` re-evaluations, each with a different kD (0.018-0.024 s), median and
min reported; the peer is timed ``--peer-repeat`` times. The machine is shared (2 cores):
the median is the number to quote. Last line: ``re-evaluation: <ms> ms`` (median).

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
    r = evaluate(d0)  # warm: imports, first figure-free evaluation
    n_states = r.campbell.all_eigenvalues.shape[1]
    print(
        f"design: seed_table1, {n_states} closed-loop states; 50 speeds "
        f"{d0.speed.min_rpm:.0f}-{d0.speed.max_rpm:.0f} rpm; maneuver A (x) at "
        f"{d0.speed.nominal_rpm:.0f} rpm, {r.maneuver.t.size} samples (dt 1 ms, "
        f"{r.maneuver.t[-1]:.0f} s)"
    )

    # ---- ours: slider value -> new design -> evaluate ---------------------------------------
    kds = np.linspace(0.018, 0.024, args.repeat)
    ts, parts = [], []
    for kd in kds:
        t0 = time.perf_counter()
        _, res = tuning_update(d0, {"kD": float(kd)})
        ts.append(time.perf_counter() - t0)
        parts.append(res.timings_ms)
    ours = _median_ms(ts)
    med = {k: float(np.median([p[k] for p in parts])) for k in parts[0]}
    print(
        f"ours  re-evaluation (updated design + family + 50-speed sensitivity/margins + "
        f"Campbell + maneuver A): median {ours:.1f} ms, min {min(ts) * 1e3:.1f} ms "
        f"over {args.repeat} runs"
    )
    print(
        "      parts (median ms): "
        + ", ".join(f"{k} {v:.1f}" for k, v in med.items() if k != "total")
    )

    # ---- peer ---------------------------------------------------------------------------------
    d = d0.updated({"controller.kD": 0.021})
    sp = np.linspace(d.speed.min, d.speed.max, 50)
    t_s, t_m, t_g = [], [], []
    for _ in range(args.peer_repeat):
        t0 = time.perf_counter()
        ref_s = sensitivity(d, speeds=sp)
        t1 = time.perf_counter()
        ref_m = simulate(d, maneuver_A("x"))
        t2 = time.perf_counter()
        ref_g = margins(d, speeds=sp)
        t3 = time.perf_counter()
        t_s.append(t1 - t0)
        t_m.append(t2 - t1)
        t_g.append(t3 - t2)
    peer = _median_ms(np.add(t_s, t_m))
    peer_g = _median_ms(np.add(np.add(t_s, t_m), t_g))
    print(
        f"peer  analysis.sensitivity (50 speeds) + maneuver.simulate (A, dt 0.2 ms): median "
        f"{peer:.0f} ms ({_median_ms(t_s):.0f} + {_median_ms(t_m):.0f}); "
        f"+ analysis.margins: {peer_g:.0f} ms"
    )
    print(
        f"speedup: {peer / ours:.1f}x vs sensitivity + simulate; {peer_g / ours:.1f}x with margins"
    )

    # ---- same numbers? ------------------------------------------------------------------------
    fast = evaluate(d, speeds=sp)
    rel = float(np.max(np.abs(fast.peak / ref_s.peak - 1)))
    zones_equal = all(
        fast.channel_summary(c)["zone"] == ref_s.channel_summary(c)["zone"] for c in amb.CHANNELS
    )
    gm = float(np.max(np.abs(fast.gain_margin_db / ref_g.gain_margin_db - 1)))
    pm = float(np.max(np.abs(fast.phase_margin_deg / ref_g.phase_margin_deg - 1)))
    dm = float(np.max(np.abs(fast.disk_margin / ref_g.disk_margin - 1)))
    a, b = fast.maneuver.summary(), ref_m.summary()
    dt_err = {
        k: abs(a[k] / b[k] - 1)
        for k in ("peak_tilt_deg", "peak_current_a", "peak_bearing_displacement_um")
    }
    print(
        f"agreement: |S| peaks max rel diff {rel:.1e}, zones equal: {zones_equal}; "
        f"margins max rel diff GM {gm:.1e}, PM {pm:.1e}, disk {dm:.1e}"
    )
    print(
        "maneuver peaks, 1 ms vs default 0.2 ms step (rel diff): "
        + ", ".join(f"{k} {v:.1e}" for k, v in dt_err.items())
    )
    print(f"re-evaluation: {ours:.1f} ms")


if __name__ == "__main__":
    main()
