"""Two cores for one report: work run in a forked child process, its result sent back.

The report's sections are independent of one another except through the analysis they share,
and each section's figures need only that section's results. On a machine with two free cores
the report runs the feedforward and the paper's reproduction (the longest sections, with
their figures) in a child process while the parent computes and draws the rest, and splits the
parent's figures between itself and a second child (:func:`amb_design.report.build.make_report`,
``workers=2``). A child is a ``fork`` of the parent (Linux): it starts with the parent's
imports and data, never touches the output folder, and sends back pickled results (HTML,
metrics, figure bytes). The numbers do not depend on which process computed them.

Signals: a child ignores SIGINT (Ctrl-C reaches the whole process group; the parent decides)
and dies on SIGTERM, which the parent sends to every child it started when it stops for any
reason (error, interrupt). Children are daemons: they never outlive a parent that exits.
"""

from __future__ import annotations

import os
import signal
import sys
import traceback

__all__ = ["Forked", "available_cores", "can_fork"]


def can_fork() -> bool:
    """True where a ``fork`` child is safe and cheap (Linux)."""
    return sys.platform.startswith("linux") and hasattr(os, "fork")


def available_cores() -> int:
    """Cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def _child(conn, fn, args):
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    for sig in (signal.SIGTERM, getattr(signal, "SIGHUP", None)):
        if sig is not None:
            signal.signal(sig, signal.SIG_DFL)
    try:
        out = ("ok", fn(*args))
    except BaseException as exc:  # sent back and raised in the parent
        out = ("error", exc, traceback.format_exc())
    try:
        conn.send(out)
    except Exception as exc:  # the result or the error does not pickle
        conn.send(("error", RuntimeError(f"{type(exc).__name__}: {exc}"), traceback.format_exc()))
    finally:
        conn.close()


class Forked:
    """``fn(*args)`` running in a forked child; :meth:`result` waits for it.

    Use as a context manager (or call :meth:`stop`) so that the child is terminated when the
    parent leaves early.
    """

    def __init__(self, fn, *args):
        import multiprocessing as mp

        ctx = mp.get_context("fork")
        self._recv, send = ctx.Pipe(duplex=False)
        self._proc = ctx.Process(target=_child, args=(send, fn, args), daemon=True)
        self._proc.start()
        send.close()
        self._done = False

    @property
    def pid(self) -> int | None:
        return self._proc.pid

    def result(self):
        """The child's return value; its exception is raised here."""
        try:
            msg = self._recv.recv()
        except EOFError:
            self._proc.join()
            raise RuntimeError(
                f"report worker process {self._proc.pid} ended without a result "
                f"(exit code {self._proc.exitcode})"
            ) from None
        finally:
            self._done = True
        self._proc.join()
        if msg[0] == "ok":
            return msg[1]
        exc = msg[1]
        exc.worker_traceback = msg[2]
        raise exc

    def stop(self) -> None:
        """Terminate the child if it still runs (idempotent)."""
        p = self._proc
        if p.is_alive():
            p.terminate()
            p.join(5)
            if p.is_alive():  # pragma: no cover - ignored SIGTERM
                p.kill()
                p.join()
        self._recv.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop()
        return False
