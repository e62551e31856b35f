"""``python -m amb_design.report``: turn a design file into a report a reviewer can sign."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

EPILOG = """\
outputs (in --out, written all-or-nothing):
  index.html           self-contained report (figures embedded), printable
  metrics.json         the numbers, validated against amb_design/report/metrics.schema.json
  *.png, *.svg         every figure (PNG only with --quick)
  .amb_design-report   marker: this folder is a report (tool version, design, files written)

--out is replaced only when it is a folder an earlier report wrote (it holds the marker and
nothing else); a file, a link, a mount point, an unmarked folder or the current folder is
never replaced. The new report is built in a hidden folder beside it and renamed into place.

exit status: 0 report written; 2 the report could not be made (bad option or design, an --out
that must not be replaced, solver failure, internal error; one line on stderr says why);
130/143 interrupted by SIGINT/SIGTERM (nothing half-written is left behind).
"""


def main(argv: list[str] | None = None) -> int:
    from .._cli import Parser

    ap = Parser(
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
        help="output folder (default: reports/<design name made safe as a folder name>, "
        "with -quick appended for --quick)",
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
        help="a fast look (about a third of the full report's time): coarser grids, fewer "
        "mismatch scenarios, no envelope or paper reproduction, key figures only, PNG (the "
        "gates, box included, still run)",
    )
    ap.add_argument(
        "--jobs",
        type=int,
        choices=(1, 2),
        default=None,
        help="processes: 2 runs the feedforward and the paper's reproduction beside the other "
        "sections and draws the figures in two processes (Linux); default 2 when two cores "
        "are free, else 1",
    )
    ap.add_argument("--no-progress", action="store_true", help="do not print progress")
    ap.add_argument("--debug", action="store_true", help="print the traceback of an error")
    args = ap.parse_args(argv)

    from .._cli import report_error
    from .._output import Interrupted, interrupts_raise

    tail = "no report was written"
    try:
        with interrupts_raise():
            import matplotlib

            matplotlib.use("Agg")  # the command line draws off screen; the library does not
            from .build import make_report

            rep = make_report(
                args.design,
                out=args.out,
                speeds_rpm=args.speeds,
                quick=args.quick,
                progress=not args.no_progress,
                workers=args.jobs,
            )
    except (Interrupted, KeyboardInterrupt) as exc:
        code = exc.exit_code if isinstance(exc, Interrupted) else 130
        print(f"\nerror: {str(exc) or 'interrupted by SIGINT'}; {tail}", file=sys.stderr)
        return code
    except Exception as exc:  # any failure: one line, exit 2, nothing written
        report_error(
            exc, args.debug, {"out": "--out", "speeds": "--speeds", "design": "--design"}, tail
        )
        return 2
    print(rep.summary)
    print(f"report written to {rep.out_dir}/index.html in {rep.seconds:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
