"""``python -m amb_design.tune --design D --out tuned.toml``: tune the shared gains and write
the tuned design (what the report and the gates read).

Exit status: 0 written and certified, 1 written but not certified (the best reached, with
the certificate's failing point in the file's header), 2 bad input (one line on stderr).
``--out`` never replaces a file amb_design did not write (its first line must be the
``# written by amb_design`` header); the file is written to a temporary name and renamed.
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys
from pathlib import Path

from ..design import _dumps, load_design
from ..errors import DesignError, InputError

HEADER = "# written by amb_design"


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2
        print(f"amb_design.tune: error: {message}", file=sys.stderr)
        raise SystemExit(2)


def _check_out(out: str) -> Path:
    p = Path(out)
    if any(ord(ch) < 32 or ord(ch) == 127 or ch in "\u2028\u2029" for ch in out):
        raise InputError("out", f"expected a file name without control characters; got {out!r}")
    if p.suffix != ".toml":
        raise InputError("out", f"expected a .toml file; got {out!r}")
    if os.path.lexists(p):
        if p.is_symlink() or not p.is_file():
            raise InputError("out", f"{out!r} exists and is not a regular file; not replaced")
        with open(p, encoding="utf-8", errors="replace") as fh:
            first = fh.readline()
        if not first.startswith(HEADER):
            raise InputError(
                "out",
                f"{out!r} exists and amb_design did not write it (no {HEADER!r} header); "
                "not replaced: remove it or choose another --out",
            )
    if not p.parent.resolve().is_dir():
        raise InputError("out", f"no folder {str(p.parent)!r} to write {p.name!r} in")
    return p


def _physics_notes(d) -> list[str]:
    """Gates no controller can meet: the maneuver's gyroscopic torque at the top speed needs a
    steady current (torque balance) above the coils' linear range."""
    import numpy as np

    from ..maneuver import maneuver_A, maneuver_B

    b = d.bearings
    lin = min(b.bias_current, b.max_current - b.bias_current)
    out = []
    for prof in (maneuver_A(), maneuver_B()):
        rate = float(np.max(np.abs(prof.rates)))
        need = d.rotor.Jp * d.speed.max * rate / (float(np.mean(b.Ki)) * (b.l_mu + b.l_md))
        if need > lin:
            out.append(
                f"# maneuver {prof.name[0]} current gate: no controller meets it at "
                f"{d.speed.max_rpm:.0f} rpm: the gyroscopic torque Jp W rate alone needs "
                f"{need:.4f} A (torque balance) > the {lin:.3f} A linear range"
            )
    return out


def tuned_range(d) -> str:
    return f"{d.speed.min_rpm:.0f}-{d.speed.max_rpm:.0f} rpm"


def maneuver_speeds(tuned, speeds_rpm):
    """The tuned design with ``[gates] maneuver_speeds_rpm`` set when asked
    (``--maneuver-speed-rpm``); when the top speed is physically infeasible for the maneuvers
    (torque balance, :func:`_physics_notes`) and nothing was asked, a note suggests it: the
    tuner never changes a gate by itself. Returns (design, notes)."""
    if speeds_rpm:
        out = tuned.updated({"gates.maneuver_speeds_rpm": [float(v) for v in speeds_rpm]})
        return out, [
            "# maneuvers A/B gated at "
            + ", ".join(f"{v:g}" for v in speeds_rpm)
            + " rpm (--maneuver-speed-rpm: gates.maneuver_speeds_rpm); the maneuver envelope "
            "(amb_design.maneuver_envelope) gives the rates allowed at the other speeds"
        ]
    if tuned.gates.maneuver_speeds is None and _physics_notes(tuned):
        return tuned, [
            "# the maneuver current gates at the top speed fail for any controller (above): "
            "--maneuver-speed-rpm names the speeds the maneuvers are flown at"
        ]
    return tuned, []


def restore_gates(tuned):
    """The tuned design with the start's loosened margin limits back at their defaults where
    the library's gates show the tuned loop meets them; where it does not, the start's limit
    stays and a note says what the structure reached. Returns (design, notes)."""
    from ..design import zone_margins
    from ..gates import evaluate_gates

    defs = zone_margins(tuned.limits.sensitivity_zones[0])
    raw = tuned.to_dict().get("gates", {})
    ch, old = {}, {}
    for path, tbl in (("gates", raw), ("gates.box", raw.get("box", {}))):
        for k, v in tbl.items():
            if k.startswith("min_") and isinstance(v, int | float) and v < defs.get(k, -1e300):
                ch[f"{path}.{k}"] = defs[k]
                old[f"{path}.{k}"] = v
    if not ch:
        return tuned, []
    box_old = {k: getattr(tuned.gates.box, k) for k in defs if hasattr(tuned.gates.box, k)}
    trial = tuned.updated(ch)
    res = {r.name: r for r in evaluate_gates(trial).gates}
    notes, back = [], {}
    for key in ch:
        k = key.rsplit(".", 1)[1]
        box = key.startswith("gates.box.")
        r = res.get(k + ("_box" if box else ""))
        if r is not None and not r.passed:
            back[key] = old[key]
            notes.append(
                f"# {r.name}: {r.measured:.4g} at {r.where}; the default "
                f"{defs[k]:.4g} is not met: the start's {old[key]:g} kept"
            )
        if not box:  # the box limit of the same name followed the nominal one
            r = res.get(k + "_box")
            bkey = f"gates.box.{k}"
            if r is not None and not r.passed and bkey not in ch:
                back[bkey] = box_old[k]
                notes.append(
                    f"# {r.name}: {r.measured:.4g} at {r.where}; the default "
                    f"{defs[k]:.4g} is not met: the start's {box_old[k]:g} kept"
                )
    return tuned.updated({**ch, **back}), notes


def render(result, command: str, notes=()) -> str:
    """The tuned design file: a header (command, certificate, before/after) and the design."""
    c = result.certificate
    g = ", ".join(f"{k} {v:.6g}" for k, v in result.gains.items())
    g0 = ", ".join(f"{k} {v:.6g}" for k, v in result.start_gains.items())
    lines = [
        f"{HEADER}.tune from {result.start.source or result.start.name}",
        f"# command: {command}",
        f"# gains: {g} (start: {g0})",
        f"# certificate ({'holds' if c.certified else 'NOT met: the best reached'}): worst exact "
        f"|S| {c.worst_peak_s:.4f} at {c.worst_where} (limit {c.zone_limit:g}); nominal "
        f"{c.nominal_peak_s:.4f}; {c.n_points} box points x speeds",
    ]
    if c.stable_to_rpm is not None:
        lines.append(
            f"# asked stable to {c.stable_to_rpm:.0f} rpm: "
            + (
                "proved (speed certificate)"
                if c.first_unstable_rpm is None
                else f"unstable from {c.first_unstable_rpm:.0f} rpm"
            )
        )
    lines += _physics_notes(result.design)
    lines += list(notes)
    lines.append(
        f"# {len(result.history)} convex-concave steps, {result.rounds} certificate rounds"
    )
    # one comment line each, whatever the arguments held (a newline would start TOML)
    lines = [ln.encode("unicode_escape").decode("ascii") for ln in lines]
    return "\n".join(lines) + "\n" + _dumps(result.design.to_dict())


EPILOG = """exit status: 0 written and certified, 1 written but not certified (the best reached;
the certificate's failing point is in the file's header), 2 bad input (one line on stderr),
130/143 interrupted (nothing written).

--out replaces only a file whose first line is the '# written by amb_design' header, never the
--design file itself; the file is written under a temporary name and renamed."""


def main(argv: list[str] | None = None) -> int:
    ap = _Parser(
        prog="python -m amb_design.tune",
        description="Tune a design's shared controller gains by convex-concave steps over the "
        "speed range and the [uncertainty] box, certify the result with the library's exact "
        "checks, and write the tuned design file (what the report and the gates read).",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    ap.add_argument(
        "--design", default="seed_table1", help="preset name or TOML file (default: seed_table1)"
    )
    ap.add_argument("--out", required=True, help="tuned design file to write (.toml)")
    ap.add_argument(
        "--structure",
        default="pid",
        choices=["pid", "pid+cross"],
        help="gains to tune: kP, kI, kD, and with +cross the [controller.cross] kP, kD "
        "(default: pid)",
    )
    ap.add_argument(
        "--speed-rpm",
        nargs=2,
        type=float,
        metavar=("MIN", "MAX"),
        help="speed range of the tuned design (default: the design's)",
    )
    ap.add_argument(
        "--max-sensitivity",
        type=float,
        help="|S| the result is certified to (> 1, at most the zone A/B boundary; default: "
        "that boundary, aiming 3%% inside it)",
    )
    ap.add_argument(
        "--max-gain-ratio", type=float, help="largest gain as a multiple of the start's (>= 1)"
    )
    ap.add_argument("--max-rounds", type=int, default=6, help="certificate rounds (default 6)")
    ap.add_argument(
        "--maneuver-speed-rpm",
        nargs="+",
        type=float,
        metavar="RPM",
        help="speeds the maneuver gates fly maneuvers A/B at in the tuned file "
        "([gates] maneuver_speeds_rpm; default: the nominal and the top speed)",
    )
    ap.add_argument("--name", help="name of the tuned design (default: <start>_tuned)")
    ap.add_argument("--quiet", action="store_true", help="no progress lines")
    args = ap.parse_args(argv)
    argv = sys.argv[1:] if argv is None else argv
    from .._output import Interrupted, interrupts_raise, write_owned

    try:
        with interrupts_raise():
            return _run(args, argv, write_owned)
    except (InputError, DesignError) as exc:
        print(f"amb_design.tune: error: {exc}", file=sys.stderr)
        return 2
    except (Interrupted, KeyboardInterrupt) as exc:
        print("amb_design.tune: interrupted; nothing written", file=sys.stderr)
        return int(getattr(exc, "exit_code", 130))


def _run(args, argv, write_owned) -> int:
    import dataclasses

    from .._output import same_entry

    out = _check_out(args.out)
    d = load_design(args.design)
    src = Path(args.design)
    if src.suffix == ".toml" and src.exists() and same_entry(src, out):
        raise InputError("out", f"{args.out!r} is the --design file itself; not replaced")
    name = args.name or f"{d.name}_tuned"
    from . import TuneGoals, tune

    goals = TuneGoals(
        max_sensitivity=args.max_sensitivity,
        speed_rpm=tuple(args.speed_rpm) if args.speed_rpm else None,
        structure=args.structure,
        max_gain_ratio=args.max_gain_ratio,
        max_rounds=args.max_rounds,
    )
    # what is written is checked before the tuning: the name, the maneuver speeds
    probe = d.updated({"name": name})
    if args.speed_rpm:
        probe = probe.updated(
            {"speed.min_rpm": args.speed_rpm[0], "speed.max_rpm": args.speed_rpm[1]}
        )
    if args.maneuver_speed_rpm:
        try:
            probe.updated({"gates.maneuver_speeds_rpm": list(args.maneuver_speed_rpm)})
        except DesignError as exc:
            raise InputError("maneuver-speed-rpm", str(exc).split(": ", 1)[-1]) from None
    r = tune(d, goals, progress=None if args.quiet else True)
    ch = {"name": name}
    if r.certificate.certified and r.design.uncertainty:
        # the box now stays in the nominal zone: a looser [gates.box] zone of the start is
        # no longer needed (the tuner never loosens a gate)
        ch["gates.box.max_zone"] = r.design.gates.max_zone
    ch["description"] = (
        f"{d.name} tuned by amb_design.tune ({args.structure.replace('+', ' + ')}), "
        f"{tuned_range(r.design)}"
    )
    tuned = r.design.updated(ch)
    notes = []
    if r.certificate.certified:
        tuned, notes = restore_gates(tuned)
    tuned, fly = maneuver_speeds(tuned, args.maneuver_speed_rpm)
    notes += fly
    r = dataclasses.replace(r, design=tuned)
    cmd = "python -m amb_design.tune " + " ".join(shlex.quote(a) for a in argv)

    def ours(content: bytes) -> bool:
        return content.startswith(HEADER.encode())

    write_owned(out, render(r, cmd, notes), "out", ours)
    back = load_design(out)
    if back.controller != tuned.controller:  # pragma: no cover - the dump round-trips
        print("amb_design.tune: error: the written file does not load back", file=sys.stderr)
        return 2
    print(
        f"wrote {out}: {'certified' if r.certificate.certified else 'NOT certified'}; "
        + ", ".join(f"{k} {v:.6g}" for k, v in r.gains.items())
        + f" ({r.cpu_s:.1f} s CPU)"
    )
    return 0 if r.certificate.certified else 1


if __name__ == "__main__":
    raise SystemExit(main())
