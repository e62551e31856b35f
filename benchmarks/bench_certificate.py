"""Exact speed certificate vs a 2000-speed eigenvalue sweep, on the seed's closed loop.

amb_design: ``amb_design.analysis.speed_stability(design, speed_min=0, speed_max=w_max)``, the
engine's public path the gates and the report take - the certificate
(``amb_design.model.exact.speed_certificate``: every speed in the continuous range where an
eigenvalue reaches the imaginary axis, from two generalized eigenvalue problems affine in speed,
the n x n pencil and the bialternate pencil, then one eigenvalue count per interval between
candidates) on the design's closed-loop family, and the statement of where it is unstable.

Peer, side by side on the same family: ``amb_design.analysis.max_growth`` (the engine's batched
eigenvalues, the largest real part) at 2000 equally spaced speeds over the whole range (what a
sweep does), then the first speed with an eigenvalue in the right half-plane. The sweep only
brackets the first unstable speed (and can miss a window between its points); the certificate
must lie inside the bracket.

Both run with one BLAS thread (``amb_design.model.single_blas_thread``; the faster setting for
20 x 20 eigenproblems on this 2-core machine). Cold = first call in this process; warm = median
of ``--repeat`` calls.

    python benchmarks/bench_certificate.py [--speeds 2000] [--max-rpm 60000] [--repeat 7]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

import amb_design as amb
from amb_design.analysis import max_growth, speed_stability
from amb_design.model import single_blas_thread


def grid_sweep(fam, speeds: np.ndarray):
    """Largest real part at every grid speed (the whole range, as a sweep reports it), and
    the first grid index with an eigenvalue in the right half-plane (None if none)."""
    growth = max_growth(fam, speeds)
    hit = np.flatnonzero(growth > 0)
    return int(hit[0]) if hit.size else None


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--speeds", type=int, default=2000, help="speeds of the eigenvalue sweep")
    ap.add_argument("--max-rpm", type=float, default=60000.0, help="top of the range (rpm)")
    ap.add_argument("--repeat", type=int, default=7, help="warm repetitions (median)")
    args = ap.parse_args()

    d = amb.load_design("seed_table1")
    fam = amb.closed_loop_family(d)
    w_max = args.max_rpm * amb.RPM
    speeds = np.linspace(0.0, w_max, args.speeds)

    def certify():
        return speed_stability(d, speed_min=0.0, speed_max=w_max, family=fam)

    with single_blas_thread():
        t0 = time.perf_counter()
        st = certify()
        t_cert_cold = time.perf_counter() - t0
        t0 = time.perf_counter()
        i_grid = grid_sweep(fam, speeds)
        t_grid_cold = time.perf_counter() - t0
        t_cert, t_grid = [], []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            certify()
            t_cert.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            grid_sweep(fam, speeds)
            t_grid.append(time.perf_counter() - t0)
    t_cert_w, t_grid_w = statistics.median(t_cert), statistics.median(t_grid)
    cert = st.raw

    n = fam.A0.shape[0]
    print(
        f"seed design, {n} states (bialternate {n * (n - 1) // 2}), range 0-{args.max_rpm:.0f} rpm"
    )
    first = st.first_unstable_speed
    print(
        f"certificate: {'stable' if st.stable else 'UNSTABLE'} over the range; first unstable "
        f"speed {first / amb.RPM if first is not None else float('nan'):.4f} rpm; crossings "
        f"{np.round(cert.crossing_speeds / amb.RPM, 4).tolist()} rpm at "
        f"{np.round(cert.crossing_frequencies, 3).tolist()} rad/s; {cert.n_candidates} candidates"
    )
    if i_grid is None:
        print(f"{args.speeds}-speed sweep: no unstable speed")
        agree = first is None
    else:
        lo = speeds[i_grid - 1] if i_grid > 0 else speeds[0]
        hi = speeds[i_grid]
        print(
            f"{args.speeds}-speed sweep: first unstable grid speed {hi / amb.RPM:.4f} rpm, "
            f"bracket [{lo / amb.RPM:.4f}, {hi / amb.RPM:.4f}] rpm"
        )
        agree = first is not None and lo <= first <= hi
    print(
        f"same first unstable speed (certificate inside the sweep's bracket): "
        f"{'yes' if agree else 'NO'}"
    )
    print(f"certificate  cold {1e3 * t_cert_cold:8.2f} ms   warm (median) {1e3 * t_cert_w:8.2f} ms")
    print(f"sweep        cold {1e3 * t_grid_cold:8.2f} ms   warm (median) {1e3 * t_grid_w:8.2f} ms")
    print(f"speedup vs grid: {t_grid_w / t_cert_w:.1f}x")


if __name__ == "__main__":
    main()
