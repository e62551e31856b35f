"""``python -m amb_design``: a one-screen summary of a design's model (modes and stability).

The full design report is ``python -m amb_design.report``.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from . import RPM, closed_loop, load_design
from .errors import DesignError


def _modes(design, rpm: float) -> list[tuple[float, float]]:
    p = closed_loop(design, rpm * RPM).poles()
    if design.controller.sampled:
        p = np.log(p.astype(complex)) / design.controller.Ts
    osc = p[p.imag > 1e-3 * np.abs(p)]
    osc = osc[np.argsort(np.abs(osc))]
    return [(abs(z) / (2 * np.pi), -z.real / abs(z)) for z in osc], float(p.real.max())


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m amb_design",
        description="Summarize a design's closed-loop modes and stability at a few speeds.",
    )
    ap.add_argument("--design", default="seed_table1", help="preset name or TOML path")
    ap.add_argument(
        "--speeds", type=float, nargs="+", default=None, help="speeds (rpm); default: range"
    )
    args = ap.parse_args(argv)
    try:
        d = load_design(args.design)
    except DesignError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    speeds = args.speeds or list(np.linspace(d.speed.min_rpm, d.speed.max_rpm, 4))
    print(f"design {d.name} ({d.source}); base model {d.base.model}")
    print("modes: undamped natural frequency |s|/(2 pi) and damping ratio of the four slowest")
    print(
        f"proportional stiffness per channel: {d.loop_gain_per_m[0]:.4g} N/m "
        f"vs negative stiffness {d.bearings.Kh[0]:.4g} N/m"
    )
    ok = True
    for rpm in speeds:
        modes, maxre = _modes(d, rpm)
        stable = maxre < 0
        ok &= stable
        txt = ", ".join(f"wn {f:.1f} Hz (zeta {z:.3f})" for f, z in modes[:4])
        print(f"{rpm:8.0f} rpm  {'stable  ' if stable else 'UNSTABLE'}  {txt}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
