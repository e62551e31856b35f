"""Eigen sweep over 1000 speeds with mode tracking: amb_design vs per-speed peers.

amb_design: ``campbell(design, 1000 speeds)`` - closed-loop eigenvalues with the full
controller/amplifier dynamics, whirl tags from the eigenvectors, Hungarian tracking.

Peers, side by side:

* python-control: ``amb.closed_loop(design, speed).poles()`` per speed (no tracking, no
  eigenvectors) - what a user would write with the model alone.
* ROSS ``Rotor.run_campbell`` (optional, ``--ross-python PATH`` to a Python with
  ross-rotordynamics 2.3.0, installed in its own virtual environment as peers.md describes):
  an equivalent rigid rotor - a massless, stiff shaft with one disk (m, Jd, Jp of the seed) and
  ``BearingElement``s at +-l_m with the PID frozen to a stiffness and damping
  (k = ks Kad Kw Ki kP - Kh, c = ks Kad Kw Ki kD; collocated sensors, no amplifier lag, no
  integrator), the assumptions ROSS makes. Its mode count and physics differ from ours (it
  has no controller states); the ratio compares the cost of a 1000-speed Campbell sweep.

    python benchmarks/bench_eigen.py [--ross-python /tmp/rossvenv/bin/python]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import time

import numpy as np

import amb_design as amb
from amb_design.analysis import campbell

ROSS_SCRIPT = r"""
import json, sys, time, warnings
warnings.filterwarnings("ignore")
import numpy as np
import ross as rs
p = json.loads(sys.argv[1])
steel = rs.Material(name="stiff_massless", rho=1.0, E=2.1e11, G_s=8.1e10)
L = p["l_m"]
shaft = [rs.ShaftElement(L=L, idl=0.0, odl=0.06, material=steel, n=i) for i in range(4)]
disk = rs.DiskElement(n=2, m=p["m"], Id=p["Jd"], Ip=p["Jp"])
brg = [rs.BearingElement(n=n, kxx=p["k"], cxx=p["c"]) for n in (1, 3)]
rotor = rs.Rotor(shaft, [disk], brg)
speeds = np.linspace(0.0, p["w_max"], p["n"])
t0 = time.perf_counter()
camp = rotor.run_campbell(speeds, frequencies=6)
t = time.perf_counter() - t0
wd = np.asarray(camp.wd)
print(json.dumps({"t": t, "wd_last_hz": (wd[-1] / 2 / np.pi).tolist()}))
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--speeds", type=int, default=1000)
    ap.add_argument("--ross-python", default=None, help="Python with ross-rotordynamics 2.3.0")
    ap.add_argument("--peer-speeds", type=int, default=100, help="speeds timed for python-control")
    ap.add_argument("--repeat", type=int, default=3, help="warm runs (median)")
    args = ap.parse_args()

    d = amb.load_design("seed_table1")
    speeds = np.linspace(0.0, 6000.0, args.speeds) * amb.RPM
    t0 = time.perf_counter()
    r = campbell(d, speeds)  # cold: the first call builds the design's family
    t_cold = time.perf_counter() - t0
    warm = []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        r = campbell(d, speeds)
        warm.append(time.perf_counter() - t0)
    t_ours = float(np.median(warm))
    print(f"seed design, {speeds.size} speeds 0-6000 rpm, {r.all_eigenvalues.shape[1]} states")
    print(
        f"amb_design.analysis.campbell (eigen + whirl + tracking): cold {t_cold:.3f} s, warm "
        f"{t_ours:.3f} s (median of {args.repeat}; {1e3 * t_ours / speeds.size:.3f} ms per "
        f"speed); modes {r.labels}"
    )
    print(f"  at 6000 rpm: {np.round(r.freq_hz[-1], 2).tolist()} Hz, whirl {list(r.whirl[-1])}")
    print(f"  1000-speed sweep under 1 s (warm): {'yes' if t_ours < 1.0 else 'NO'}")

    sub = np.linspace(0, speeds.size - 1, args.peer_speeds).astype(int)

    def peer():
        t0 = time.perf_counter()
        for k in sub:
            amb.closed_loop(d, speeds[k]).poles()
        return (time.perf_counter() - t0) / sub.size * speeds.size

    t_ct_cold = peer()
    t_ct = float(np.median([peer() for _ in range(max(1, args.repeat // 2))]))
    print(
        f"python-control closed_loop(...).poles() per speed (no tracking), timed on "
        f"{sub.size} speeds, for {speeds.size}: cold {t_ct_cold:.3f} s, warm {t_ct:.3f} s"
    )

    if args.ross_python:
        s, b = d.sensors, d.bearings
        kgain = s.ks * s.adc_gain * d.amplifier.gain * b.Ki[0]
        g = d.controller.channels[0]
        p = {
            "m": d.rotor.mass,
            "Jd": d.rotor.Jd,
            "Jp": d.rotor.Jp,
            "l_m": b.l_mu,
            "k": kgain * g.kP - b.Kh[0],
            "c": kgain * g.kD,
            "w_max": float(speeds[-1]),
            "n": int(speeds.size),
        }
        try:
            out = subprocess.run(
                [args.ross_python, "-c", ROSS_SCRIPT, json.dumps(p)],
                capture_output=True,
                text=True,
                timeout=1800,
                check=True,
            )
            res = json.loads(out.stdout.strip().splitlines()[-1])
            print(
                f"ROSS 2.3.0 run_campbell, equivalent rigid rotor (frozen k, c): {res['t']:.3f} s "
                f"for {speeds.size} speeds; at 6000 rpm wd = "
                f"{np.round(res['wd_last_hz'], 2).tolist()} Hz"
            )
            print(
                "speedup vs ROSS run_campbell (its one run in a fresh process vs ours warm): "
                f"{res['t'] / t_ours:.1f}x"
            )
        except (subprocess.SubprocessError, OSError, ValueError, KeyError) as e:
            print(f"ROSS run failed: {type(e).__name__}: {str(e)[:300]}")
    print(
        f"speedup vs python-control poles per speed: cold {t_ct_cold / t_cold:.1f}x, "
        f"warm {t_ct / t_ours:.1f}x"
    )


if __name__ == "__main__":
    main()
