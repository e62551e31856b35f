"""Synchronous (1X) response over speed: amb_design vs per-speed control.frequency_response.

Both sides evaluate the same systems: at each of ``--speeds`` rotor speeds W (0-6000 rpm), the
balanced closed loop of the seed design (and of the seed with its speed-tracking notch) from the
two unbalance force inputs (force_x, force_y) to 20 outputs (bearing displacements, sensor
signals, currents, bearing forces, rotor coordinates), evaluated at s = jW for that same W and
applied to the rotating force m_u r W^2 (1, -j). amb_design: one batched linear solve per speed
(:func:`amb_design.model.family_synchronous`). Peer: python-control
``frequency_response(sys_k, [W_k])`` per speed on prebuilt StateSpace objects of the same
balanced matrices (docs/peers.md: balance both sides), then the same phasor product.

Cold: the first call in the process after the imports (amb_design then builds the closed-loop
family: two assemblies for the seed, one per speed band with the notch, and the schedule);
warm: the median of ``--repeat`` later calls (the family is kept for the design object).

    python benchmarks/bench_unbalance.py

The last line is ``speedup vs per-speed evaluation: <x>x`` (warm, both loops together).
"""

from __future__ import annotations

import argparse
import time

import control as ct
import numpy as np

import amb_design as amb
from amb_design.analysis.synchronous import notch_design
from amb_design.model import family_synchronous

INPUTS = ["force_x", "force_y"]
OUTPUTS = [
    "x",
    "beta",
    "y",
    "alpha",
    *amb.CHANNELS,
    *(f"sensor_{c}" for c in amb.CHANNELS),
    *(f"i_{c}" for c in amb.CHANNELS),
    *(f"F_{c}" for c in amb.CHANNELS),
]


#: Outputs of one kind (a tilt of a static unbalance at the centre is zero up to rounding, so
#: differences are taken relative to the largest amplitude of the same kind).
GROUPS = (
    ["x", "beta", "y", "alpha", *amb.CHANNELS, *(f"sensor_{c}" for c in amb.CHANNELS)],
    [f"i_{c}" for c in amb.CHANNELS],
    [f"F_{c}" for c in amb.CHANNELS],
)


def _timed(f):
    t0 = time.perf_counter()
    out = f()
    return time.perf_counter() - t0, out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--speeds", type=int, default=1000)
    ap.add_argument("--repeat", type=int, default=7, help="warm runs (median)")
    args = ap.parse_args()

    seed = amb.load_design("seed_table1")
    designs = {"own controller": seed, "with notch": notch_design(seed)}
    speeds = np.linspace(0.0, 6000.0, args.speeds) * amb.RPM
    U = np.stack([np.ones_like(speeds), -1j * np.ones_like(speeds)], axis=1)
    U = U * (seed.unbalance.static * speeds**2)[:, None]
    print(
        f"seed design, {speeds.size} speeds 0-6000 rpm, 1X response from {len(INPUTS)} force "
        f"inputs to {len(OUTPUTS)} outputs; loops: {', '.join(designs)}"
    )

    def ours():
        return {
            k: family_synchronous(amb.closed_loop_family(d), speeds, INPUTS, OUTPUTS, U)
            for k, d in designs.items()
        }

    t_cold, Y = _timed(ours)
    t_warm = float(np.median([_timed(ours)[0] for _ in range(args.repeat)]))
    print(
        f"amb_design.model.family_synchronous: cold {t_cold:.3f} s, warm {t_warm:.4f} s "
        f"(median of {args.repeat}); per speed and loop warm "
        f"{1e6 * t_warm / (speeds.size * len(designs)):.1f} us"
    )

    peers = {}
    for k, d in designs.items():
        fam = amb.closed_loop_family(d)
        peers[k] = [ct.ss(*fam.select(w, INPUTS, OUTPUTS)) for w in speeds]

    def peer():
        out = {}
        for k, sys in peers.items():
            rows = []
            for j, (p, w) in enumerate(zip(sys, speeds, strict=True)):
                H = ct.frequency_response(p, [w]).complex[:, :, 0]
                rows.append(H @ U[j])
            out[k] = np.array(rows)
        return out

    p_cold, ref = _timed(peer)
    p_warm = float(np.median([_timed(peer)[0] for _ in range(max(1, args.repeat // 2))]))
    print(
        f"control.frequency_response per speed (python-control {ct.__version__}): cold "
        f"{p_cold:.3f} s, warm {p_warm:.3f} s (median of {max(1, args.repeat // 2)}); per "
        f"speed and loop warm {1e6 * p_warm / (speeds.size * len(designs)):.1f} us"
    )
    worst = 0.0
    for k in designs:
        for group in GROUPS:
            j = [OUTPUTS.index(o) for o in group]
            scale = np.abs(ref[k][:, j]).max()
            worst = max(worst, float(np.abs(Y[k][:, j] - ref[k][:, j]).max() / scale))
    print(
        f"max difference, relative to the largest amplitude of its kind (displacement, current, "
        f"force) over the speeds: {worst:.2e}"
    )
    i_own = np.abs(Y["own controller"][:, OUTPUTS.index("i_xu")])
    i_n = np.abs(Y["with notch"][:, OUTPUTS.index("i_xu")])
    k3 = int(np.argmin(np.abs(speeds - 3000 * amb.RPM)))
    print(
        f"i_xu at {speeds[k3] / amb.RPM:.0f} rpm: own {i_own[k3]:.4f} A, with notch {i_n[k3]:.2e} A"
    )
    print(f"cold speedup (first calls, amb_design building its families): {p_cold / t_cold:.1f}x")
    print(f"speedup vs per-speed evaluation: {p_warm / t_warm:.1f}x")


if __name__ == "__main__":
    main()
