"""Loop and sensitivity responses over speed: amb_design vs control.frequency_response.

Both sides evaluate the same systems: at each speed, from the balanced closed loop of the seed
design, the 4x4 output sensitivity d_sensor_* -> sensor_* (its diagonal holds the ISO 14839-3
sensitivities of the four channels, its largest singular value is the MIMO sensitivity) and the
4x4 input sensitivity d_amp_* -> amp_in_* (loops broken at the amplifier inputs).
python-control (no slycot here, so its fallback solves (jw I - A) X = B per frequency) gets
its StateSpace objects prebuilt outside the timing. Accuracy is checked against a direct solve
of (jw I - A) X = B (dense LU, balanced matrices), relative to each SISO response's peak.

Cold and warm, both sides. *Cold* is the first call in the process after the imports: for
amb_design that includes building the closed-loop family of the design (two assemblies, the
balancing), the factorizations and the thread-limiter set-up; for python-control the first
``frequency_response`` calls. *Warm* is the median of ``--repeat`` later calls (amb_design then
reuses the family it keeps for the design object; the factorizations are redone every call).
The ratios are per speed (the peer is timed on a subset of the speeds unless ``--full``).

    python benchmarks/bench_frequency.py            # peer timed on 20 of the 200 speeds
    python benchmarks/bench_frequency.py --full     # peer timed on all 200 speeds

The last lines are ``speedup vs control.frequency_response: cold <x>x, warm <y>x``.
"""

from __future__ import annotations

import argparse
import time

import control as ct
import numpy as np

import amb_design as amb
from amb_design.analysis import frequency_responses
from amb_design.analysis.loopmetrics import LOOP_SIGNALS
from amb_design.model import direct_response, frequency_grid

SYSTEMS = (LOOP_SIGNALS["sensor"], LOOP_SIGNALS["input"])


def _timed(f):
    t0 = time.perf_counter()
    out = f()
    return time.perf_counter() - t0, out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--full", action="store_true", help="time the peer at all speeds")
    ap.add_argument("--speeds", type=int, default=200)
    ap.add_argument("--freqs", type=int, default=2000)
    ap.add_argument("--repeat", type=int, default=5, help="warm runs (median)")
    args = ap.parse_args()

    d = amb.load_design("seed_table1")
    speeds = np.linspace(0.0, 6000.0, args.speeds) * amb.RPM
    w = frequency_grid(d, args.freqs)
    print(
        f"seed design, {speeds.size} speeds 0-6000 rpm x {w.size} frequencies "
        f"{w[0] / 2 / np.pi:.3g}-{w[-1] / 2 / np.pi:.3g} Hz, two 4x4 systems per speed (S, input S)"
    )

    # ---- amb_design: everything included (family, balancing, factorization, evaluation) -------
    def ours():
        return [frequency_responses(d, speeds, w, i, o) for i, o in SYSTEMS]

    t_cold, H = _timed(ours)
    warm = [_timed(ours)[0] for _ in range(args.repeat)]
    t_warm = float(np.median(warm))
    print(
        f"amb_design.analysis.frequency_responses: cold {t_cold:.3f} s, warm {t_warm:.3f} s "
        f"(median of {args.repeat}); per speed cold {1e3 * t_cold / speeds.size:.2f} ms, "
        f"warm {1e3 * t_warm / speeds.size:.2f} ms"
    )

    # ---- the same balanced systems for the peer and for the direct solve ----------------------
    fam = amb.closed_loop_family(d)
    idx = np.arange(speeds.size) if args.full else np.linspace(0, speeds.size - 1, 20).astype(int)
    cases = []  # (speed index, system index, balanced matrices)
    for k in idx:
        for s, (i, o) in enumerate(SYSTEMS):
            cases.append((k, s, fam.select(speeds[k], i, o)))
    peers = [ct.ss(*m) for _, _, m in cases]

    def peer():
        return [ct.frequency_response(p, w) for p in peers]

    p_cold, ref = _timed(peer)
    p_warm = float(np.median([_timed(peer)[0] for _ in range(max(1, args.repeat // 2))]))
    per_cold, per_warm = p_cold / idx.size, p_warm / idx.size
    print(
        f"control.frequency_response (python-control {ct.__version__}), timed on {idx.size} "
        f"speeds: per speed cold {1e3 * per_cold:.2f} ms, warm {1e3 * per_warm:.2f} ms "
        f"(median of {max(1, args.repeat // 2)}); {per_warm * speeds.size:.2f} s for "
        f"{speeds.size} speeds"
    )

    # ---- accuracy vs direct solve, relative to each SISO response's peak ----------------------
    worst_ours = worst_peer = 0.0
    for (k, s, m), r in zip(cases, ref, strict=True):
        Hd = direct_response(*m, 1j * w)
        peak = np.max(np.abs(Hd), axis=0)
        mask = peak > 1e-12 * peak.max()
        e_ours = np.max(np.abs(H[s][k] - Hd), axis=0)[mask] / peak[mask]
        Hp = np.moveaxis(r.complex, -1, 0)
        e_peer = np.max(np.abs(Hp - Hd), axis=0)[mask] / peak[mask]
        worst_ours = max(worst_ours, float(e_ours.max()))
        worst_peer = max(worst_peer, float(e_peer.max()))
    print(
        f"max error vs direct solve, relative to each response's peak "
        f"({idx.size} speeds): amb_design {worst_ours:.2e}, python-control {worst_peer:.2e}"
    )
    print(f"accuracy requirement 1e-9: {'met' if worst_ours < 1e-9 else 'NOT met'}")
    cold = per_cold / (t_cold / speeds.size)
    warm_r = per_warm / (t_warm / speeds.size)
    print(f"speedup vs control.frequency_response: cold {cold:.1f}x, warm {warm_r:.1f}x")


if __name__ == "__main__":
    main()
