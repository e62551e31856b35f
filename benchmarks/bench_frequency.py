"""Loop and sensitivity responses over speed: amb_design vs control.frequency_response.

Both sides evaluate the same systems: at each speed, from the balanced closed loop of the seed
design, the 4x4 output sensitivity d_sensor_* -> sensor_* (its diagonal holds the ISO 14839-3
sensitivities of the four channels, its largest singular value is the MIMO sensitivity) and the
4x4 input sensitivity d_amp_* -> amp_in_* (loops broken at the amplifier inputs).
python-control (no slycot here, so its fallback solves (jw I - A) X = B per frequency) gets
its StateSpace objects prebuilt outside the timing. Accuracy is checked against a direct solve
of (jw I - A) X = B (dense LU, balanced matrices), relative to each SISO response's peak.

    python benchmarks/bench_frequency.py            # peer timed on 20 of the 200 speeds
    python benchmarks/bench_frequency.py --full     # peer timed on all 200 speeds

The last line is ``speedup vs control.frequency_response: <x>x`` (per-speed time ratio).
"""

from __future__ import annotations

import argparse
import time

import control as ct
import numpy as np

import amb_design as amb
from amb_design.analysis import direct_response, frequency_responses, speed_family
from amb_design.analysis._core import AMP_IN, AMP_OUT, SENSOR_IN, SENSOR_OUT, default_omega

SYSTEMS = ((SENSOR_IN, SENSOR_OUT), (AMP_IN, AMP_OUT))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--full", action="store_true", help="time the peer at all speeds")
    ap.add_argument("--speeds", type=int, default=200)
    ap.add_argument("--freqs", type=int, default=2000)
    args = ap.parse_args()

    d = amb.load_design("seed_table1")
    speeds = np.linspace(0.0, 6000.0, args.speeds) * amb.RPM
    w = default_omega(d, args.freqs)
    print(
        f"seed design, {speeds.size} speeds 0-6000 rpm x {w.size} frequencies "
        f"{w[0] / 2 / np.pi:.3g}-{w[-1] / 2 / np.pi:.3g} Hz, two 4x4 systems per speed (S, input S)"
    )

    # amb_design: everything included (family build, balancing, factorization, evaluation)
    t0 = time.perf_counter()
    H = [frequency_responses(d, speeds, w, i, o) for i, o in SYSTEMS]
    t_ours = time.perf_counter() - t0
    print(
        f"amb_design.analysis.frequency_responses: {t_ours:.3f} s total, "
        f"{1e3 * t_ours / speeds.size:.2f} ms per speed"
    )

    # the same balanced systems for the peer and for the direct solve
    fam = speed_family(d, speed_ref=speeds.max())
    idx = np.arange(speeds.size) if args.full else np.linspace(0, speeds.size - 1, 20).astype(int)
    cases = []  # (speed index, system index, balanced matrices)
    for k in idx:
        A, B, C, D = fam.at(speeds[k])
        for s, (i, o) in enumerate(SYSTEMS):
            ii, oo = fam.idx_in(i), fam.idx_out(o)
            cases.append((k, s, (A, B[:, ii], C[oo], D[np.ix_(oo, ii)])))
    peers = [ct.ss(*m) for _, _, m in cases]
    t0 = time.perf_counter()
    ref = [ct.frequency_response(p, w) for p in peers]
    t_peer = time.perf_counter() - t0
    per_peer = t_peer / idx.size
    print(
        f"control.frequency_response (python-control {ct.__version__}, per speed, "
        f"timed on {idx.size} speeds): {1e3 * per_peer:.2f} ms per speed, "
        f"{per_peer * speeds.size:.2f} s for {speeds.size} speeds"
    )

    # accuracy vs direct solve, relative to each SISO response's peak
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
    speedup = per_peer / (t_ours / speeds.size)
    print(f"speedup vs control.frequency_response: {speedup:.1f}x")


if __name__ == "__main__":
    main()
