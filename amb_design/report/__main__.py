"""``python -m amb_design.report``: turn a design file into a report a reviewer can sign."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..errors import DesignError, InputError, SolverFailure

EPILOG = """\
outputs (in --out, written all-or-nothing):
  index.html     self-contained report (figures embedded), printable
  metrics.json   the numbers, validated against amb_design/report/metrics.schema.json
  *.png, *.svg   every figure (PNG only with --quick)

exit status: 0 report written; 2 the report could not be made (bad design, solver failure).
"""


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m amb_design.report",
        description="Make the design report of a magnetically suspended flywheel design.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    ap.add_argument(
        "--design",
        default="seed_table1",
        metavar="NAME_OR_PATH",
        help="built-in preset name or path to a design TOML file (default: seed_table1)",
    )
    ap.add_argument(
        "--out",
        type=Path,
        default=None,
        metavar="DIR",
        help="output folder (default: reports/<design name>)",
    )
    ap.add_argument(
        "--speeds",
        type=float,
        nargs="+",
        default=None,
        metavar="RPM",
        help="rotor speeds of the speed sweeps, rpm (default: a grid over the design's range)",
    )
    ap.add_argument(
        "--quick",
        action="store_true",
        help="a fast look (< 5 s): coarser grids, fewer mismatch scenarios, no worst case, "
        "envelope or paper reproduction, key figures only, PNG",
    )
    ap.add_argument("--no-progress", action="store_true", help="do not print progress")
    args = ap.parse_args(argv)

    import matplotlib

    matplotlib.use("Agg")  # the command line draws off screen; the library leaves the backend

    from .build import make_report

    try:
        rep = make_report(
            args.design,
            out=args.out,
            speeds_rpm=args.speeds,
            quick=args.quick,
            progress=not args.no_progress,
        )
    except (DesignError, SolverFailure, InputError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        print("error: no report was written", file=sys.stderr)
        return 2
    except Exception as exc:  # any failure: exit 2, nothing written
        import traceback

        traceback.print_exc()
        print(f"error: internal error ({type(exc).__name__}: {exc})", file=sys.stderr)
        print("error: no report was written", file=sys.stderr)
        return 2
    print(rep.summary)
    print(f"report written to {rep.out_dir}/index.html in {rep.seconds:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
