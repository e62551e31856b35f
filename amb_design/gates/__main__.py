"""``python -m amb_design.gates``: say no in CI when a design change costs margin.

Exit status: 0 every gate passed; 1 a gate failed; 2 the gates could not be evaluated
(bad design file, solver failure, internal error). Never 0 by accident: any exception is 2.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

EPILOG = """\
limits come from the design file's [gates] table (each optional; see amb_design.design.Gates):
  stable, max_zone, min_gain_margin_db, min_phase_margin_deg, min_disk_margin,
  min_damping_ratio, max_displacement_fraction, max_current_fraction, maneuvers,
  max_ff_worst_tilt_deg   (set a numeric limit to false to disable that gate)

exit status: 0 all gates pass, 1 a gate fails, 2 cannot evaluate.
"""


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m amb_design.gates",
        description="Check a design's stability, ISO 14839-3 zone, margins, damping and "
        "maneuver limits against the gates in its [gates] table.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    ap.add_argument(
        "--design",
        default="seed_table1",
        metavar="NAME_OR_PATH",
        help="built-in preset name or path to a design TOML file",
    )
    ap.add_argument("--junit", type=Path, metavar="FILE", help="write a JUnit XML report")
    ap.add_argument("--json", type=Path, metavar="FILE", help="write the results as JSON")
    args = ap.parse_args(argv)
    try:
        from .._output import write_atomic
        from ..design import load_design
        from .core import evaluate_gates

        design = load_design(args.design)
        rep = evaluate_gates(design)
    except Exception as exc:
        print(f"error: cannot evaluate the gates: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 2
    print(f"gates for design {rep.design} ({design.source})")
    for g in rep.gates:
        print(g.line())
    for n in rep.notes:
        print(f"note: {n}")
    verdict = (
        f"all {len(rep.gates)} gates pass"
        if rep.passed
        else f"{len(rep.failed)} of {len(rep.gates)} gates FAIL"
    )
    print(f"summary: {verdict} ({rep.seconds:.1f} s)")
    try:
        if args.junit:
            write_atomic(args.junit, rep.junit_xml())
        if args.json:
            write_atomic(args.json, json.dumps(rep.to_dict(), indent=2, default=str) + "\n")
    except OSError as exc:
        print(f"error: cannot write output: {exc}", file=sys.stderr)
        return 2
    return 0 if rep.passed else 1


if __name__ == "__main__":
    sys.exit(main())
