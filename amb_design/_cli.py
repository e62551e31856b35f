"""What the command-line entry points share: one-line errors, exit status 2, signals.

Every user error (a bad option, a bad design file, an output that must not be replaced)
prints one line ``error: <option or field>: <what was wrong>`` to stderr and exits 2; an
unexpected exception does the same, naming its type. ``--debug`` adds the traceback. SIGINT,
SIGTERM and SIGHUP unwind like an error (temporary output is removed) and exit with the
conventional 128 + signal number (130, 143, 129).
"""

from __future__ import annotations

import argparse
import re
import sys
import traceback

from .errors import DesignError, InputError, LimitError, SolverFailure

__all__ = ["USER_ERRORS", "Parser", "one_line", "report_error"]

#: Errors that are the user's input, not a fault of the program: named by their field.
USER_ERRORS = (DesignError, InputError, LimitError)

_MAX_LINE = 600


class Parser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors are one line (``prog: error: ...``), exit 2."""

    def error(self, message: str):  # argparse's hook; never returns
        self.exit(2, f"{self.prog}: error: {one_line(message)} (see --help)\n")


def one_line(text: str, limit: int = _MAX_LINE) -> str:
    """``text`` on one line: line breaks and other control characters become visible
    escapes (``\\n``), runs of spaces one space; cut to ``limit`` characters."""
    s = re.sub(r"[\x00-\x08\x0b-\x1f\x7f-\x9f]", lambda m: repr(m.group())[1:-1], str(text))
    s = re.sub(r"\s*[\r\n\t]+\s*", " / ", s)
    s = re.sub(r" {2,}", " ", s).strip()
    return s if len(s) <= limit else s[: limit - 3] + "..."


def report_error(exc: BaseException, debug: bool, options: dict[str, str], tail: str) -> str:
    """Print the one-line error for ``exc`` (and the traceback with ``debug``); return it.

    ``options`` maps an error's field to the command-line option that set it (``"out"`` to
    ``"--out"``), so the line names what the user typed.
    """
    if debug:
        traceback.print_exception(exc)
    if isinstance(exc, USER_ERRORS):
        field = getattr(exc, "field", "") or ""
        text = str(exc)
        if field and field in options:
            text = options[field] + text[len(field) :]
        msg = f"error: {one_line(text)}"
    elif isinstance(exc, SolverFailure):
        msg = f"error: SolverFailure: {one_line(str(exc))}"
    else:
        msg = (
            f"error: internal error ({type(exc).__name__}: {one_line(str(exc), 300)}); "
            "rerun with --debug for the traceback"
        )
    line = f"{msg}; {tail}" if tail else msg
    print(line, file=sys.stderr)
    return line
