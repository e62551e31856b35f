"""``python -m amb_design.feedforward identify``: the compensation gains from flight logs.

::

    python -m amb_design.feedforward identify --design D --telemetry log.csv
        [--lambda-applied L] [--signal current|displacement] [--basis lambda|rate,accel]
        [--speed-rpm RPM] [--displacement-at sensor|bearing] [--model-error]
        [--json out.json]

Reads each log (:func:`~amb_design.feedforward.telemetry_from_csv`, format in
:mod:`amb_design.feedforward.flightlog`), estimates the gains that would have cancelled the
base motion (:func:`~amb_design.feedforward.identify_lambda`: least squares on the exact
model, confidence interval) and, for several logs flown one after another, runs the update
across them (:func:`~amb_design.feedforward.update_lambda`). Prints the estimate, its interval
and the gains to fly next; ``--json`` writes the estimates (written whole, through a temporary
file).

Exit status: 0 done; 2 a user error (bad option, design file, log, a regression the log does
not excite: one line on stderr naming the option or field); 130/143 on SIGINT/SIGTERM.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

_OPTIONS = {
    "design": "--design",
    "json": "--json",
    "lam": "--lambda-applied",
    "basis": "--basis",
    "signal": "--signal",
    "speed": "--speed-rpm",
    "path": "--telemetry",
}


def _parser():
    from .._cli import Parser

    ap = Parser(
        prog="python -m amb_design.feedforward",
        description="Feedforward tools. identify: the compensation gains from flight logs.",
    )
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")
    p = sub.add_parser(
        "identify",
        help="estimate lambda (or the channel gains) from logged maneuvers",
        description=(
            "Estimate the feedforward gains that would have cancelled the base motion of "
            "logged maneuvers (least squares on the exact model, with a confidence interval); "
            "several logs, flown one after another, run the update across maneuvers."
        ),
    )
    p.error = ap.error  # one-line errors, exit 2
    p.add_argument(
        "--design",
        default="seed_table1",
        metavar="NAME_OR_PATH",
        help="the believed design whose compensator flew (preset name or TOML path)",
    )
    p.add_argument(
        "--telemetry",
        required=True,
        action="append",
        type=Path,
        metavar="CSV",
        help="a logged maneuver (CSV with units in the header); repeat for several",
    )
    p.add_argument(
        "--lambda-applied",
        type=float,
        action="append",
        metavar="L",
        help="lambda flown (one per log, or one for all); default: the design's",
    )
    p.add_argument(
        "--signal",
        choices=("current", "displacement"),
        default="current",
        help="fit the feedback current (default) or the displacements",
    )
    p.add_argument(
        "--basis",
        default="lambda",
        metavar="lambda|CHANNELS",
        help="'lambda' (default) or channels to estimate apart, e.g. rate,accel",
    )
    p.add_argument(
        "--speed-rpm",
        type=float,
        metavar="RPM",
        help="rotor speed, when the logs have no speed column",
    )
    p.add_argument(
        "--displacement-at",
        choices=("sensor", "bearing"),
        default="sensor",
        help="where the disp_* columns were measured",
    )
    p.add_argument(
        "--model-error",
        action="store_true",
        help="bound the bias a model error in the design's mismatch box may cause",
    )
    p.add_argument(
        "--json",
        type=Path,
        metavar="FILE",
        help="write the estimates as JSON (an existing file only if an earlier run wrote it)",
    )
    p.add_argument("--debug", action="store_true", help="print the traceback of an error")
    return ap


def _identify(args) -> dict:
    from ..design import RPM, load_design
    from ..errors import InputError
    from .flightlog import telemetry_from_csv
    from .identify import update_lambda

    design = load_design(args.design)
    logs = list(args.telemetry)
    lams = args.lambda_applied or [design.feedforward.lam]
    if len(lams) not in (1, len(logs)):
        raise InputError(
            "lam", f"give one value for all logs or one per log ({len(logs)}); got {len(lams)}"
        )
    lams = lams * len(logs) if len(lams) == 1 else lams
    basis = "lambda" if args.basis == "lambda" else tuple(args.basis.split(","))
    if basis != "lambda" and not all(basis):
        raise InputError(
            "basis", f"expected 'lambda' or channels like rate,accel; got {args.basis!r}"
        )
    speed = None if args.speed_rpm is None else args.speed_rpm * RPM
    tels = []
    for path, lam in zip(logs, lams, strict=True):
        if basis == "lambda":
            tels.append(
                telemetry_from_csv(path, lam=lam, speed=speed, displacement_at=args.displacement_at)
            )
        else:  # the flown gains: lambda times the design's channel gains
            f = design.feedforward
            g = {"rate": lam * f.rate_gain, "accel": lam * f.accel_gain}
            tels.append(
                telemetry_from_csv(path, gains=g, speed=speed, displacement_at=args.displacement_at)
            )
    kw = {"model_error": "design"} if args.model_error else {}
    hist = update_lambda(design, tels, basis=basis, signal=args.signal, **kw)
    print(f"identify: design {design.name}, {len(tels)} log(s), signal {args.signal}")
    for k, (tel, est) in enumerate(zip(tels, hist.estimates, strict=True), start=1):
        print(f"log {k}: {tel!r}")
        print(f"  {est!r}")
    nxt = ", ".join(f"{p} = {v:.6g}" for p, v in zip(hist.parameters, hist.value, strict=True))
    print(f"next to fly: {nxt}" + ("" if len(tels) == 1 else f" (converged: {hist.converged})"))
    return {
        "design": design.name,
        "logs": [str(p) for p in logs],
        "parameters": list(hist.parameters),
        "recommended": [float(v) for v in hist.value],
        "converged": bool(hist.converged),
        "estimates": [e.summary() for e in hist.estimates],
    }


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)

    from .._cli import report_error
    from .._output import (
        Interrupted,
        generator_tag,
        interrupts_raise,
        is_owned_json,
        vet_owned_file,
        write_owned,
    )

    try:
        with interrupts_raise():
            if args.json:  # before anything is computed: never over a file we did not write
                vet_owned_file(args.json, "json", is_owned_json)
            out = _identify(args)
            if args.json:
                doc = {"generator": generator_tag(), **out}
                write_owned(
                    args.json, json.dumps(doc, indent=2, default=str) + "\n", "json", is_owned_json
                )
    except (Interrupted, KeyboardInterrupt) as exc:
        code = exc.exit_code if isinstance(exc, Interrupted) else 130
        print(f"\nerror: {str(exc) or 'interrupted by SIGINT'}; nothing written", file=sys.stderr)
        return code
    except Exception as exc:
        tail = "" if getattr(exc, "field", None) == "json" else "nothing identified"
        report_error(exc, args.debug, _OPTIONS, tail)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
