"""``python -m amb_design.gates``: say no in CI when a design change costs margin.

Exit status: 0 every gate passed; 1 a gate failed; 2 the gates could not be evaluated
(bad option or design file, solver failure, internal error: one line on stderr says why, and
``--junit`` still gets a file with one error test case). Never 0 by accident: any exception
is 2. SIGINT/SIGTERM exit 130/143.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

EPILOG = """\
limits come from the design file's [gates] table (each optional; see amb_design.design.Gates):
  stable, max_zone, min_gain_margin_down_db, min_gain_margin_up_db (min_gain_margin_db sets
  both), min_phase_margin_deg, min_disk_margin, min_multiloop_disk_margin, min_damping_ratio,
  max_displacement_fraction, max_current_fraction, maneuvers, maneuver_speeds_rpm,
  max_ff_worst_tilt_deg, max_ff_envelope_tilt_deg, max_sync_displacement_fraction,
  max_sync_current_fraction, max_maneuver_sync_current_fraction, and [gates.box] for the
  uncertainty box (stable, max_zone and the margins)
  (set a numeric limit to false to disable that gate)

each line says what it rests on: stability over the speed range is PROVED by the speed
certificate (continuous designs); peaks and margins are exact over frequency and searched
over speed and over the box (a FAIL is a counterexample, a PASS is not proved between the
points evaluated)

--json and --junit replace an existing file only when an earlier run of the gates wrote it
(its "generator": "amb_design ..." key, its <property name="generator"> element); any other
file, a link or a folder is never replaced (exit 2, before anything is computed). Missing
folders are made; each file is written to a hidden name beside it and renamed into place.

exit status: 0 all gates pass, 1 a gate fails, 2 cannot evaluate (one line on stderr says why;
--junit gets one error test case), 130/143 interrupted.
"""

_OPTIONS = {"design": "--design", "junit": "--junit", "json": "--json"}


def main(argv: list[str] | None = None) -> int:
    from .._cli import Parser

    ap = Parser(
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
        help="built-in preset name or path to a design TOML file (default: seed_table1)",
    )
    ap.add_argument("--junit", type=Path, metavar="FILE", help="write a JUnit XML report")
    ap.add_argument("--json", type=Path, metavar="FILE", help="write the results as JSON")
    ap.add_argument("--debug", action="store_true", help="print the traceback of an error")
    args = ap.parse_args(argv)

    from .._cli import report_error
    from .._output import Interrupted, interrupts_raise, same_entry, vet_owned_file, write_owned
    from .core import is_gates_json, is_gates_junit, junit_error_xml

    t0 = time.perf_counter()
    label = str(args.design)
    junit_ok = False  # --junit vetted: the error file may go there

    def fail(exc: BaseException, tail: str = "cannot evaluate the gates") -> int:
        line = report_error(exc, args.debug, _OPTIONS, tail)
        if args.junit and junit_ok:
            doc = junit_error_xml(label, line.removeprefix("error: "), time.perf_counter() - t0)
            try:
                with interrupts_raise():  # a signal here removes the temporary file too
                    write_owned(args.junit, doc, "junit", is_gates_junit)
            except Interrupted as sig:
                print(f"error: {sig}; --junit not written", file=sys.stderr)
                return sig.exit_code
            except Exception as err:
                report_error(err, False, _OPTIONS, "")
        return 2

    try:
        with interrupts_raise():
            # the outputs first: a file amb_design did not write is never replaced, and
            # nothing is computed for a run that could not write its results
            if args.junit:
                vet_owned_file(args.junit, "junit", is_gates_junit)
                junit_ok = True
            if args.json:
                vet_owned_file(args.json, "json", is_gates_json)
            if args.junit and args.json and same_entry(args.junit, args.json):
                from ..errors import InputError

                junit_ok = False
                raise InputError(
                    "json",
                    f"{str(args.json)!r} is also the --junit file ({str(args.junit)!r}): "
                    "give the two outputs different names",
                )
            from ..design import load_design
            from .core import evaluate_gates

            design = load_design(args.design)
            label = design.name
            rep = evaluate_gates(design)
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
            print(
                f"summary: {verdict} ({rep.seconds:.1f} s wall, "
                f"{rep.cpu_seconds:.1f} s CPU computing)"
            )
            if args.json:
                doc = json.dumps(rep.to_dict(), indent=2, default=str) + "\n"
                write_owned(args.json, doc, "json", is_gates_json)
            if args.junit:
                write_owned(args.junit, rep.junit_xml(), "junit", is_gates_junit)
    except (Interrupted, KeyboardInterrupt) as exc:
        code = exc.exit_code if isinstance(exc, Interrupted) else 130
        print(
            f"\nerror: {str(exc) or 'interrupted by SIGINT'}; the gates were not evaluated",
            file=sys.stderr,
        )
        return code
    except Exception as exc:
        if getattr(exc, "field", None) == "junit":
            junit_ok = False  # the JUnit file itself cannot be written: no error file either
        return fail(exc)
    return 0 if rep.passed else 1


if __name__ == "__main__":
    sys.exit(main())
