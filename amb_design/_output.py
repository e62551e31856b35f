"""Deterministic, all-or-nothing output for the report and the gates.

Report folders (:class:`report_dir`)
------------------------------------
A report folder is never merged into and never replaces what amb_design did not write:

* The report writes a marker file of its own, ``.amb_design-report`` (JSON: tool, kind,
  version, design name and the list of files it wrote). An existing folder is replaced only
  when it holds that marker and nothing the marker does not list; otherwise the run stops
  with an :class:`~amb_design.errors.InputError` on ``out`` before anything is computed.
* A regular file, a symbolic link (dangling or not), a mount point, ``.``, ``..`` or any
  folder that holds the current working folder is never replaced.
* The new report is built in a hidden sibling folder of the target (same filesystem,
  ``.<name>.amb_design-<host>-<pid>-<random>``) and moved into place by ``rename``. On Linux
  an existing report is swapped with the new one by one ``renameat2(RENAME_EXCHANGE)`` call,
  so at every instant the target path holds a complete report (the old one, then the new
  one); a new target is created by ``renameat2(RENAME_NOREPLACE)``, which fails instead of
  replacing anything that appeared meanwhile. Where ``renameat2`` is missing (not Linux, old
  kernel or C library, a filesystem that refuses the flags) the fallback is two ``rename``
  calls (old report to a hidden name, new report to the target, old deleted), with a window
  of microseconds in which the target path is absent, and a plain ``rename`` for a new
  target; both fallbacks restore the old report if the second step fails.
* An error, SIGINT or SIGTERM removes the hidden folder (signals are deferred, never lost,
  while a rename or the cleanup runs). A run killed by SIGKILL cannot clean up: its hidden
  folder is recognised by the next run writing into the same parent folder (its name
  pattern, this host, a process id that no longer runs, and our marker inside or an empty
  folder) and removed.
"""

from __future__ import annotations

import base64
import contextlib
import ctypes
import errno
import hashlib
import io
import json
import math
import os
import re
import signal
import socket
import stat
import sys
import tempfile
import threading
import unicodedata
from pathlib import Path
from typing import Any

from .errors import InputError

__all__ = [
    "MARKER",
    "METRICS_DIGITS",
    "SNAP_REL",
    "Interrupted",
    "canonical_json",
    "decimate_lines",
    "deferred_signals",
    "figure_bytes",
    "generator_tag",
    "interrupts_raise",
    "is_generator_tag",
    "is_owned_json",
    "public_mode",
    "report_dir",
    "safe_name",
    "same_entry",
    "snap_data",
    "vet_owned_file",
    "write_atomic",
    "write_owned",
]


def public_mode(directory: bool = False) -> int:
    """The mode a plain ``open``/``mkdir`` would give under the current umask.

    ``tempfile`` creates private files (0600) and folders (0700); outputs that CI collectors,
    web servers or colleagues read get the ordinary permissions instead.
    """
    mask = os.umask(0)
    os.umask(mask)
    return (0o777 if directory else 0o666) & ~mask


# Fixed metadata so the same figure gives the same bytes run after run.
_META = {
    "png": {"Software": None},
    "svg": {"Date": None, "Creator": None},
}


#: Data of a report figure are snapped to this fraction of their axes' span before drawing.
SNAP_REL = 1e-5


def _snap(v, lim, log: bool, rel: float = SNAP_REL):
    """``v`` on a grid whose step is a power of ten near ``rel`` of the span ``lim``
    (of log10 on a log axis): values that differ in their last bits land on the same grid point,
    and a step that is a power of ten is the same number on every machine."""
    import numpy as np

    v = np.array(v, dtype=float)  # a copy
    lo, hi = (float(x) for x in lim)
    if log:
        if lo <= 0 or hi <= 0:
            return v
        lo, hi = np.log10(lo), np.log10(hi)
    span = abs(hi - lo)
    if not np.isfinite(span) or span == 0:
        return v
    # the power of ten at or below 1.37 * rel * span: the step changes where the span passes
    # 0.73 x 10^k, never at a round span (1, 2, 5 x 10^k) a plot may well have
    q = 10.0 ** np.floor(np.log10(span * rel) + 0.137)
    if log:
        ok = v > 0
        v[ok] = 10.0 ** (np.round(np.log10(v[ok]) / q) * q)
        return v
    return np.round(v / q) * q


def snap_data(fig) -> int:
    """Snap the data of every line, scatter, filled area, bar, span and text of ``fig`` placed
    in data coordinates to a grid of :data:`SNAP_REL` (1e-5) of its axes' span, in place;
    returns how many artists were snapped.

    Why: the figures of a report should be the same bytes on every machine. Last-bit
    differences between CPUs and BLAS builds (1e-12 relative) would otherwise move a vertex
    across matplotlib's path simplification threshold or an antialiasing boundary now and
    then. After snapping, such differences change a vertex only when they straddle a grid
    boundary (a chance of about 1e-7 per value); the grid, 0.005 pixel of an 880-pixel figure,
    is invisible. Call it when the figure is complete (its limits set).
    """
    return sum(_snap_axes(ax) for ax in fig.axes)


def _snap_axes(ax) -> int:
    import numpy as np

    if ax.get_xscale() not in ("linear", "log") or ax.get_yscale() not in ("linear", "log"):
        return 0
    n = 0
    xlog, ylog = ax.get_xscale() == "log", ax.get_yscale() == "log"
    # the view limits first (autoscaled from the data, they carry its last bits; the tick
    # positions follow from them), on a grid ten times finer than the data's
    xl, yl = ax.get_xlim(), ax.get_ylim()
    xl = tuple(_snap(xl, xl, xlog, SNAP_REL / 10))
    yl = tuple(_snap(yl, yl, ylog, SNAP_REL / 10))
    ax.set_xlim(xl)
    ax.set_ylim(yl)

    def sx(v):
        return _snap(v, xl, xlog)

    def sy(v):
        return _snap(v, yl, ylog)

    def data_xy(tr):
        """Which coordinates of an artist are data: both (transData), x only (the x axis
        transform: x data, y axes) or y only (the y axis transform)."""
        # the blended ones first: a blended transform can compare equal to transData
        if tr == ax.get_xaxis_transform():
            return True, False
        if tr == ax.get_yaxis_transform():
            return False, True
        if tr == ax.transData:
            return True, True
        return False, False

    for line in ax.get_lines():  # also axvline / axhline (x or y in data coordinates)
        dx, dy = data_xy(line.get_transform())
        if not (dx or dy):
            continue
        x, y = line.get_xdata(orig=True), line.get_ydata(orig=True)
        try:
            line.set_data(sx(x) if dx else x, sy(y) if dy else y)
        except (TypeError, ValueError):  # not numbers (units, dates): left alone
            continue
        n += 1
    for t in ax.texts:  # annotations and labels placed in data coordinates
        if getattr(t, "xycoords", None) == "data":
            t.xy = (float(sx([t.xy[0]])[0]), float(sy([t.xy[1]])[0]))
        dx, dy = data_xy(t.get_transform())
        if dx or dy:
            x, y = t.get_position()
            t.set_position((float(sx([x])[0]) if dx else x, float(sy([y])[0]) if dy else y))
    for p in ax.patches:  # histogram bars and spans: rectangles in (partly) data coordinates
        dx, dy = data_xy(p.get_data_transform())  # (get_transform adds the patch own)
        if not (dx or dy) or not hasattr(p, "set_bounds"):
            continue
        x0, y0 = p.get_x(), p.get_y()
        x1, y1 = x0 + p.get_width(), y0 + p.get_height()
        if dx:
            x0, x1 = (float(v) for v in sx([x0, x1]))
        if dy:
            y0, y1 = (float(v) for v in sy([y0, y1]))
        p.set_bounds(x0, y0, x1 - x0, y1 - y0)
        n += 1
    for coll in ax.collections:
        if coll.get_offset_transform() == ax.transData and len(coll.get_offsets()):
            off = coll.get_offsets()
            coll.set_offsets(np.column_stack([sx(off[:, 0]), sy(off[:, 1])]))
            n += 1
        elif coll.get_transform() == ax.transData:
            for path in coll.get_paths():
                vtx = path.vertices
                if vtx.flags.writeable:
                    vtx[:, 0] = sx(vtx[:, 0])
                    vtx[:, 1] = sy(vtx[:, 1])
            n += 1
    return n


def decimate_lines(fig, max_points: int = 4000) -> int:
    """Thin every long line of ``fig`` to per-bucket min and max, in place.

    Lines whose x data are monotonic and longer than ``max_points`` keep, in each of
    ``max_points / 2`` equal buckets of samples, the sample with the smallest and the one with
    the largest y, in time order: every peak and trough stays on the curve, and rendering a
    22 s, 10 kHz time series costs what 4000 points cost. Returns the number of lines thinned.
    """
    import numpy as np

    n_done = 0
    for ax in fig.axes:
        for line in ax.get_lines():
            x = np.asarray(line.get_xdata(orig=True), float)
            y = np.asarray(line.get_ydata(orig=True), float)
            if x.ndim != 1 or x.size <= max_points or x.size != y.size:
                continue
            dx = np.diff(x)
            if not (np.all(dx >= 0) or np.all(dx <= 0)):
                continue
            nb = max_points // 2
            L = -(-x.size // nb)  # samples per bucket (ceil)
            pad = nb * L - x.size
            yy = np.concatenate([y, np.full(pad, np.nan)]).reshape(nb, L)
            lo = np.where(np.isnan(yy), np.inf, yy).argmin(axis=1)
            hi = np.where(np.isnan(yy), -np.inf, yy).argmax(axis=1)
            base = np.arange(nb) * L
            keep = np.concatenate([[0], base + lo, base + hi, [x.size - 1]])
            keep = np.unique(keep[keep < x.size])
            line.set_data(x[keep], y[keep])
            n_done += 1
    return n_done


def figure_bytes(fig, fmt: str, dpi: int = 110) -> bytes:
    """Render a matplotlib figure to PNG or SVG bytes, with no timestamps in the file."""
    import matplotlib as mpl

    buf = io.BytesIO()
    with mpl.rc_context({"svg.hashsalt": "amb_design", "svg.fonttype": "none"}):
        fig.savefig(buf, format=fmt, metadata=_META[fmt], dpi=dpi)
    if fmt == "png":
        # keep the layout just computed for the next format instead of computing it again
        fig.set_layout_engine("none")
    return buf.getvalue()


def png_data_uri(png: bytes) -> str:
    """A ``data:`` URI for embedding a PNG in HTML."""
    return "data:image/png;base64," + base64.b64encode(png).decode("ascii")


def _clean(obj: Any, digits: int) -> Any:
    if isinstance(obj, dict):
        return {str(k): _clean(v, digits) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_clean(v, digits) for v in obj]
    if isinstance(obj, bool) or obj is None or isinstance(obj, str):
        return obj
    if isinstance(obj, int):
        return obj
    try:
        x = float(obj)
    except (TypeError, ValueError):
        return str(obj)
    if not math.isfinite(x):
        return None
    return float(f"{x:.{digits}g}")


#: Significant digits of every float in ``metrics.json``: the last-bit differences between
#: machines (BLAS kernels, CPUs; searches converge to a tolerance, not a bit pattern) do not
#: reach the 6th digit, so the file is the same on every machine.
METRICS_DIGITS = 6


def canonical_json(obj: Any, digits: int = METRICS_DIGITS) -> str:
    """JSON with sorted keys, floats rounded to ``digits`` significant digits (default
    :data:`METRICS_DIGITS`), NaN/inf -> null.

    Examples
    --------
    >>> print(canonical_json({"b": 0.1 + 0.2, "a": [1, float("inf")]}), end="")
    {
      "a": [
        1,
        null
      ],
      "b": 0.3
    }
    """
    return json.dumps(_clean(obj, digits), sort_keys=True, indent=2) + "\n"


def write_atomic(path: str | os.PathLike, data: bytes | str) -> Path:
    """Write a file through a temporary name in the same folder, then rename.

    An existing regular file is replaced (the caller named it); a symbolic link, a folder or
    any other kind of entry at ``path`` is not, and raises ``IsADirectoryError`` or
    ``FileExistsError``.
    """
    path = Path(path)
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        pass
    else:
        if stat.S_ISDIR(st.st_mode):
            raise IsADirectoryError(errno.EISDIR, "is a folder, not a file", str(path))
        if not stat.S_ISREG(st.st_mode):
            kind = "a symbolic link" if stat.S_ISLNK(st.st_mode) else "not a regular file"
            raise FileExistsError(errno.EEXIST, f"is {kind}; not replaced", str(path))
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name[:40]}.", dir=path.parent)
    try:
        os.chmod(tmp, public_mode())
        with os.fdopen(fd, "wb") as fh:
            fh.write(data.encode() if isinstance(data, str) else data)
        with deferred_signals():
            os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


# --------------------------------------------------------------------------------------------
# single files amb_design owns (the gates' --json and --junit)
# --------------------------------------------------------------------------------------------
#: Largest existing file read to look for our generator mark (a gates file is a few kB).
_OWNED_MAX_BYTES = 16 << 20


def generator_tag() -> str:
    """``"amb_design <version>"``: the mark a file amb_design writes carries inside it (the
    ``generator`` key of the gates' JSON, a ``generator`` property of their JUnit XML)."""
    from . import __version__

    return f"{_TMP_TAG} {__version__}"


def is_generator_tag(value: object) -> bool:
    """Whether ``value`` is a :func:`generator_tag` (of any version).

    Examples
    --------
    >>> is_generator_tag(generator_tag()), is_generator_tag("amb_design"), is_generator_tag("x")
    (True, True, False)
    """
    return isinstance(value, str) and (value == _TMP_TAG or value.startswith(_TMP_TAG + " "))


def is_owned_json(content: bytes) -> bool:
    """Whether ``content`` is a JSON object carrying our ``generator`` key (a file an
    amb_design command wrote with ``--json``, which a later run may replace).

    Examples
    --------
    >>> is_owned_json(b'{"generator": "amb_design 0.1.0"}'), is_owned_json(b'{"a": 1}')
    (True, False)
    """
    try:
        data = json.loads(content)
    except (ValueError, RecursionError):
        return False
    return isinstance(data, dict) and is_generator_tag(data.get("generator"))


def same_entry(a: str | os.PathLike, b: str | os.PathLike) -> bool:
    """True when two paths name one file: the same absolute path once ``..`` and links of the
    folders are resolved, or (both existing) the same inode (a hard link)."""
    if os.path.realpath(a) == os.path.realpath(b):
        return True
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False


def vet_owned_file(path: str | os.PathLike, option: str, owned) -> Path:
    """Check that ``path`` may receive a file amb_design writes; returns it as given.

    A missing entry may be written (missing parent folders are made, as for a report's
    ``--out``); an existing regular file only when ``owned(content: bytes)`` recognizes our
    mark in it. A symbolic link (dangling or not), a folder or any other kind of entry is never
    replaced. Raises ``InputError(option, ...)`` saying why.
    """
    path = Path(path)
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return path
    except NotADirectoryError:
        raise InputError(
            option, f"{str(path)!r} cannot be made: a part of its folder path is a file"
        ) from None
    except OSError as exc:
        raise InputError(option, f"{str(path)!r} cannot be examined ({exc.strerror})") from None
    if stat.S_ISLNK(st.st_mode):
        dangling = "dangling " if not os.path.exists(path) else ""
        raise InputError(
            option,
            f"{str(path)!r} is a {dangling}symbolic link (to {os.readlink(path)!r}); "
            "amb_design never replaces a link: give the file itself or another name",
        )
    if stat.S_ISDIR(st.st_mode):
        raise InputError(option, f"{str(path)!r} is a folder, not a file; not replaced")
    if not stat.S_ISREG(st.st_mode):
        raise InputError(option, f"{str(path)!r} is not a regular file; not replaced")
    try:
        with open(path, "rb") as fh:
            head = fh.read(_OWNED_MAX_BYTES + 1)
    except OSError as exc:
        raise InputError(option, f"{str(path)!r} cannot be read ({exc.strerror})") from None
    mine = False
    if len(head) <= _OWNED_MAX_BYTES:
        try:
            mine = bool(owned(head))
        except Exception:  # anything unreadable is not ours
            mine = False
    if not mine:
        raise InputError(
            option,
            f"{str(path)!r} exists and was not written by amb_design (no {_TMP_TAG!r} "
            "generator mark in it); it is replaced only when an earlier run wrote it: remove "
            "it or choose another file",
        )
    return path


def write_owned(path: str | os.PathLike, data: bytes | str, option: str, owned) -> Path:
    r"""Write ``data`` to ``path`` all-or-nothing, replacing only a file amb_design wrote.

    ``path`` is vetted by :func:`vet_owned_file` (``owned`` recognizes our mark in an existing
    file's bytes; ``data`` must carry that mark, so the next run may replace it). Missing
    parent folders are made, and removed again when the write fails. The content goes to a
    hidden temporary file beside the target (``.<name>.amb_design-<random>``), which is renamed
    into place: a new target by ``renameat2(RENAME_NOREPLACE)`` on Linux (an entry that appears
    meanwhile is left alone), an earlier file of ours by ``rename`` after vetting it again. An
    error, SIGINT or SIGTERM (under :func:`interrupts_raise`) removes the temporary file.
    Raises ``InputError(option, ...)``.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> root = pathlib.Path(tempfile.mkdtemp())
    >>> mine = lambda b: b.startswith(b"amb_design")
    >>> _ = write_owned(root / "a" / "x.txt", "amb_design 1\n", "out", mine)
    >>> _ = write_owned(root / "a" / "x.txt", "amb_design 2\n", "out", mine)
    >>> (root / "a" / "x.txt").read_text()
    'amb_design 2\n'
    >>> _ = (root / "y.txt").write_text("someone else's")
    >>> try:
    ...     write_owned(root / "y.txt", "amb_design 1\n", "out", mine)
    ... except InputError as exc:
    ...     print(exc.field, "|", str(exc).split("' ", 1)[1][:34])
    out | exists and was not written by amb_
    >>> (root / "y.txt").read_text()
    "someone else's"
    """
    path = vet_owned_file(path, option, owned)
    blob = data.encode() if isinstance(data, str) else bytes(data)
    created: list[Path] = []

    def remove_created() -> None:
        for q in reversed(created):
            with contextlib.suppress(OSError):
                q.rmdir()  # only if still empty

    p = path.parent
    missing = []
    while not os.path.lexists(p):
        missing.append(p)
        p = p.parent
    try:
        for q in reversed(missing):
            q.mkdir()
            created.append(q)
    except OSError as exc:
        remove_created()
        raise InputError(
            option, f"{str(path)!r}: folder {str(q)!r} cannot be made ({exc.strerror})"
        ) from None
    tmp: str | None = None
    ok = False
    try:
        with deferred_signals():  # no signal between making the temporary file and noting it
            fd, tmp = tempfile.mkstemp(prefix=f".{path.name[:40]}.{_TMP_TAG}-", dir=path.parent)
        with os.fdopen(fd, "wb") as fh:
            os.fchmod(fh.fileno(), public_mode())
            fh.write(blob)
        _test_delay()
        with deferred_signals():
            existed = os.path.lexists(path)
            if existed:
                vet_owned_file(path, option, owned)  # it may have changed meanwhile
                os.replace(tmp, path)
            else:
                try:
                    done = _renameat2(Path(tmp), path, _RENAME_NOREPLACE)
                except FileExistsError:
                    done = None
                if done is None or (not done and os.path.lexists(path)):
                    raise InputError(
                        option, f"{str(path)!r} appeared while it was written; left alone"
                    )
                if not done:
                    os.rename(tmp, path)
            tmp, ok = None, True
    except OSError as exc:
        raise InputError(option, f"cannot write {str(path)!r}: {exc.strerror}") from None
    finally:
        if not ok:
            with deferred_signals():
                if tmp is not None:
                    Path(tmp).unlink(missing_ok=True)
                remove_created()
    return path


# --------------------------------------------------------------------------------------------
# signals
# --------------------------------------------------------------------------------------------
_SIGNALS = tuple(getattr(signal, n) for n in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, n))


class Interrupted(BaseException):  # like KeyboardInterrupt: not an error
    """SIGTERM or SIGHUP (or SIGINT) arrived while :func:`interrupts_raise` was in force.

    A ``BaseException``, like ``KeyboardInterrupt``, so ``except Exception`` does not swallow
    it; ``exit_code`` is the conventional 128 + signal number (130 SIGINT, 143 SIGTERM).
    """

    def __init__(self, signum: int):
        self.signum = int(signum)
        self.exit_code = 128 + self.signum
        super().__init__(f"interrupted by {signal.Signals(self.signum).name}")


_state = threading.local()


def _deferring(signum, frame):
    _state.pending = getattr(_state, "pending", None) or signum


@contextlib.contextmanager
def deferred_signals():
    """Hold SIGINT, SIGTERM and SIGHUP while the block runs, then act on the first one.

    For the short steps that must not stop half-way (a rename, the removal of a hidden folder).
    In the main thread the handlers are swapped for one that only records the signal; on exit
    the previous handlers come back and a recorded signal is delivered to them
    (``signal.raise_signal``), so nothing is lost. Elsewhere (signals can only be handled in the
    main thread) the block runs as is. Nested blocks defer to the outermost.
    """
    if threading.current_thread() is not threading.main_thread() or getattr(_state, "depth", 0):
        _state.depth = getattr(_state, "depth", 0) + 1
        try:
            yield
        finally:
            _state.depth -= 1
        return
    old = {sig: signal.signal(sig, _deferring) for sig in _SIGNALS}
    _state.depth, _state.pending = 1, None
    try:
        yield
    finally:
        _state.depth = 0
        for sig, h in old.items():
            signal.signal(sig, h)
        pending, _state.pending = _state.pending, None
        if pending is not None:
            signal.raise_signal(pending)


@contextlib.contextmanager
def interrupts_raise():
    """While the block runs, SIGTERM, SIGHUP and SIGINT raise :class:`Interrupted` (once).

    For command-line entry points: the exception unwinds through every ``with`` block, so
    temporary output is removed the same way as after an error. Later signals during that
    cleanup are ignored (the first one already decided the exit status). Main thread only.
    """
    raised = False

    def handler(signum, frame):
        nonlocal raised
        if raised:
            return
        raised = True
        raise Interrupted(signum)

    old = {sig: signal.signal(sig, handler) for sig in _SIGNALS}
    try:
        yield
    finally:
        for sig, h in old.items():
            signal.signal(sig, h)


# --------------------------------------------------------------------------------------------
# report folders
# --------------------------------------------------------------------------------------------
#: Name of the marker file a report writes into its folder.
MARKER = ".amb_design-report"
_MARKER_MAX_BYTES = 1 << 20
_TMP_TAG = "amb_design"
_TMP_RE = re.compile(
    r"^\.(?P<stem>.*)\.amb_design-(?P<host>[0-9a-f]{8})-(?P<pid>[0-9]+)-(?P<rand>[a-z0-9_]+)$",
    re.DOTALL,
)
#: Longest default folder name made from a design name.
SAFE_NAME_MAX = 64


def safe_name(name: str, default: str = "design") -> str:
    r"""A folder name made from a design name: one path component, never hidden or special.

    Letters, digits, ``-``, ``_`` and ``.`` of the NFKC-normalized ASCII name are kept; every
    other run of characters (path separators, spaces, control characters, non-ASCII) becomes
    one ``_``; leading ``.``, ``-``, ``_`` and trailing ``.``, ``_`` are stripped; the result is
    cut to 64 characters; what is left empty becomes ``default``.

    Examples
    --------
    >>> [safe_name(n) for n in ["seed_table1", "/abs/path", ".", "..", "a/../../b", "\x00\n"]]
    ['seed_table1', 'abs_path', 'design', 'design', 'a_.._.._b', 'design']
    >>> safe_name("Schwungrad München v2")
    'Schwungrad_Munchen_v2'
    """
    s = unicodedata.normalize("NFKD", str(name)).encode("ascii", "ignore").decode("ascii")
    s = re.sub(r"[^A-Za-z0-9._-]+", "_", s)
    s = s.lstrip(".-_").rstrip("._")[:SAFE_NAME_MAX].rstrip("._")
    return s or default


def _host_tag() -> str:
    return hashlib.sha256(socket.gethostname().encode("utf-8", "replace")).hexdigest()[:8]


def _pid_alive(pid: int) -> bool:
    if pid <= 0:
        return True  # not a process id we wrote: leave the folder alone
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    except OSError:  # pragma: no cover - unusual platform
        return True
    return True


def _read_marker(folder: Path) -> dict | None:
    """Our marker in ``folder`` (a regular file holding JSON with tool amb_design), or None."""
    m = folder / MARKER
    try:
        st = os.lstat(m)
        if not stat.S_ISREG(st.st_mode) or st.st_size > _MARKER_MAX_BYTES:
            return None
        data = json.loads(m.read_text(encoding="utf-8"))
    except (OSError, ValueError, RecursionError):
        return None
    if not isinstance(data, dict) or data.get("tool") != _TMP_TAG:
        return None
    return data


def _listing(folder: Path) -> list[os.DirEntry]:
    with os.scandir(folder) as it:
        return list(it)


def _foreign_entries(folder: Path, marker: dict) -> list[str]:
    """Entries of a marked report folder that its marker does not list as written by it."""
    files = marker.get("files")
    listed = set(files) if isinstance(files, list) else set()
    out = []
    for e in _listing(folder):
        if e.name == MARKER:
            continue
        if e.name not in listed or not e.is_file(follow_symlinks=False):
            out.append(e.name)
    return sorted(out)


def _remove_report(folder: Path, marker: dict | None) -> bool:
    """Remove a report folder amb_design wrote: the files its marker lists (or, for a folder
    still being built, its regular files), then the marker, then the folder. Anything else
    (a sub-folder, a link, a file not listed) stays, and so does the folder; returns whether
    the folder is gone."""
    building = marker is None or marker.get("kind") != "report"
    listed = set(marker.get("files", [])) if marker and not building else set()
    with deferred_signals():
        for e in _listing(folder):
            if e.name == MARKER:
                continue
            if e.is_file(follow_symlinks=False) and (building or e.name in listed):
                with contextlib.suppress(FileNotFoundError):
                    os.unlink(e.path)
        with contextlib.suppress(FileNotFoundError):
            os.unlink(folder / MARKER)
        try:
            os.rmdir(folder)
        except FileNotFoundError:
            return True
        except OSError:
            return False
    return True


def clear_stale(parent: Path) -> list[Path]:
    """Remove hidden folders that a killed report run left in ``parent``; returns them.

    A folder is one of ours when its name has the pattern of :class:`report_dir`'s temporary
    folders, it was made on this host (the name holds a hash of the host name) by a process
    that no longer runs, and it holds our marker (or nothing at all: killed right after it
    was made). Anything else is left alone.
    """
    removed = []
    host = _host_tag()
    try:
        entries = _listing(parent)
    except OSError:
        return removed
    for e in entries:
        m = _TMP_RE.match(e.name)
        if not m or m["host"] != host or not e.is_dir(follow_symlinks=False):
            continue
        pid = int(m["pid"])
        if pid == os.getpid() or _pid_alive(pid):
            continue
        folder = Path(e.path)
        marker = _read_marker(folder)
        try:
            empty = not _listing(folder)
        except OSError:
            continue
        if (marker is not None or empty) and _remove_report(folder, marker):
            removed.append(folder)
    return removed


_AT_FDCWD = -100
_RENAME_NOREPLACE = 1
_RENAME_EXCHANGE = 2
_libc = None


def _renameat2(src: Path, dst: Path, flags: int) -> bool:
    """``renameat2(src, dst, flags)``; False where the call or the flag is not supported
    (the caller falls back to ``rename``), OSError for a real failure."""
    global _libc
    if not sys.platform.startswith("linux"):
        return False
    try:
        if _libc is None:
            _libc = ctypes.CDLL(None, use_errno=True)
        fn = _libc.renameat2
    except (OSError, AttributeError):
        return False
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    fn.restype = ctypes.c_int
    if fn(_AT_FDCWD, os.fsencode(src), _AT_FDCWD, os.fsencode(dst), flags) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.ENOSYS, errno.EINVAL, errno.EOPNOTSUPP, errno.ENOTSUP):
        return False
    raise OSError(err, os.strerror(err), str(src), None, str(dst))


def _refuse(target: Path, why: str) -> InputError:
    return InputError("out", f"{str(target)!r} {why}")


def _vet_target(target: str | os.PathLike) -> tuple[Path, dict | None]:
    """The absolute target and the marker of the report it holds (None when absent).

    Raises InputError("out") for everything a report must not replace.
    """
    raw = Path(target)
    # ".", "..", "/", "a/..": the folder they name; else the last component itself (not the
    # target of a link there) in its resolved parent
    full = raw.resolve() if raw.name in ("", ".", "..") else raw.parent.resolve() / raw.name
    try:
        st = os.lstat(full)
    except FileNotFoundError:
        return full, None
    except OSError as exc:
        raise _refuse(full, f"cannot be examined ({exc.strerror})") from None
    if stat.S_ISLNK(st.st_mode):
        dest = os.readlink(full)
        dangling = "dangling " if not os.path.exists(full) else ""
        raise _refuse(
            full, f"is a {dangling}symbolic link (to {dest!r}); a report never replaces a link"
        )
    if not stat.S_ISDIR(st.st_mode):
        raise _refuse(full, "is a file, not a folder; a report never replaces a file")
    try:
        cwd = Path.cwd().resolve()
    except OSError:  # the working folder was removed: nothing to protect there
        cwd = None
    if cwd is not None and (full == cwd or full in cwd.parents):
        raise _refuse(full, "holds the current working folder; give a folder beside or below it")
    if os.path.ismount(full):
        raise _refuse(full, "is a mount point, which rename cannot replace; give a folder in it")
    marker = _read_marker(full)
    if marker is None or marker.get("kind") != "report":
        raise _refuse(
            full,
            f"exists and holds no amb_design report (no valid {MARKER} marker); a report "
            "replaces only a folder an earlier report wrote: remove it or choose another --out",
        )
    foreign = _foreign_entries(full, marker)
    if foreign:
        more = f" and {len(foreign) - 3} more" if len(foreign) > 3 else ""
        raise _refuse(
            full,
            f"holds {len(foreign)} {'entry' if len(foreign) == 1 else 'entries'} the earlier "
            "report did not write "
            f"({', '.join(repr(x) for x in foreign[:3])}{more}); move them out or choose "
            "another --out",
        )
    return full, marker


def _test_write_delay() -> float:
    """TEST-ONLY hook: seconds to sleep between files (env AMB_DESIGN_TEST_WRITE_DELAY), so a
    test can signal a real process while it writes. Not for users; 0 when unset or invalid."""
    try:
        v = float(os.environ.get("AMB_DESIGN_TEST_WRITE_DELAY", "0"))
    except ValueError:
        return 0.0
    return v if 0.0 < v <= 60.0 else 0.0


def _test_delay() -> None:
    d = _test_write_delay()
    if d:
        import time

        time.sleep(d)


class report_dir:  # lower case: a context manager used like a function
    """Build a report folder under a hidden name; put it in place only if the block succeeds.

    Parameters
    ----------
    target : path
        The report folder. Vetted on entry (see the module docstring): an existing folder must
        hold an earlier report and nothing else, and is replaced atomically; anything else
        raises ``InputError("out", ...)`` before the block runs.
    design : str
        Design name, recorded in the marker.
    version : str
        Tool version, recorded in the marker.
    guard : callable, optional
        ``guard(old_marker)`` raises (``InputError``) when the earlier report in the target
        must not be replaced by this one; called when the target is vetted and again just
        before the swap (another run may have written the folder meanwhile).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> root = pathlib.Path(tempfile.mkdtemp())
    >>> with report_dir(root / "out", design="demo", version="0") as tmp:
    ...     _ = (tmp / "a.txt").write_text("hello")
    >>> sorted(p.name for p in (root / "out").iterdir())
    ['.amb_design-report', 'a.txt']
    >>> _ = (root / "x.txt").write_text("mine")
    >>> try:
    ...     with report_dir(root / "x.txt", design="demo", version="0") as tmp:
    ...         pass
    ... except InputError as exc:
    ...     print(exc.field, "|", str(exc).split("' ", 1)[1])
    out | is a file, not a folder; a report never replaces a file
    """

    def __init__(
        self,
        target: str | os.PathLike,
        design: str = "",
        version: str = "",
        guard=None,
        extra: dict | None = None,
    ):
        self.requested = Path(target)
        self.guard = guard
        self.design = str(design)
        self.version = str(version)
        self.extra = dict(extra or {})  # more keys for the marker (JSON values)
        self.tmp: Path | None = None
        self.created: list[Path] = []
        self.replaced = False

    # -- entry ------------------------------------------------------------------------------
    def vet(self) -> Path:
        """Check the target now (raises ``InputError("out")``); returns the absolute target.
        Entering the block checks it again."""
        self.target, self.old_marker = _vet_target(self.requested)
        if self.guard is not None and self.old_marker is not None:
            self.guard(self.old_marker)
        return self.target

    def __enter__(self) -> Path:
        self.vet()
        parent = self.target.parent
        missing = []
        p = parent
        while not p.exists():
            missing.append(p)
            p = p.parent
        try:
            for q in reversed(missing):
                q.mkdir()
                self.created.append(q)
        except OSError as exc:
            self._remove_created()
            raise _refuse(self.target, f"cannot be made ({exc.strerror}: {q})") from None
        stem = self.target.name[:40]
        try:
            clear_stale(parent)
            with deferred_signals():  # a signal here is acted on once the marker is written
                self.tmp = Path(
                    tempfile.mkdtemp(
                        prefix=f".{stem}.{_TMP_TAG}-{_host_tag()}-{os.getpid()}-", dir=parent
                    )
                )
                (self.tmp / MARKER).write_text(
                    json.dumps({"tool": _TMP_TAG, "kind": "report-in-progress", "pid": os.getpid()})
                )
        except BaseException as exc:  # __exit__ does not run when __enter__ raises
            self._cleanup()
            if isinstance(exc, OSError):
                raise _refuse(self.target, f"cannot be written ({exc.strerror})") from None
            raise
        os.chmod(self.tmp, public_mode(directory=True))
        return self.tmp

    def pause(self) -> None:
        """Between two files: the test-only delay hook (see ``_test_write_delay``)."""
        _test_delay()

    # -- exit -------------------------------------------------------------------------------
    def __exit__(self, exc_type, exc, tb) -> bool:
        if exc_type is not None:
            self._cleanup()
            return False
        try:
            self._finish()
        except BaseException:
            self._cleanup()
            raise
        return False

    def _remove_created(self) -> None:
        for q in reversed(self.created):
            with contextlib.suppress(OSError):
                q.rmdir()  # only if still empty
        self.created = []

    def _cleanup(self) -> None:
        with deferred_signals():
            if self.tmp is not None and self.tmp.exists():
                _remove_report(self.tmp, None)
            self.tmp = None
            if not self.replaced:
                self._remove_created()

    def _finish(self) -> None:
        tmp = self.tmp
        files = sorted(e.name for e in _listing(tmp) if e.name != MARKER)
        marker = {
            "tool": _TMP_TAG,
            "kind": "report",
            "version": self.version,
            "design": self.design,
            "files": files,
            **self.extra,
        }
        (tmp / MARKER).write_text(json.dumps(marker, indent=2, sort_keys=True) + "\n")
        with deferred_signals():
            if self.old_marker is None:
                try:
                    done = _renameat2(tmp, self.target, _RENAME_NOREPLACE)
                except FileExistsError:
                    raise _refuse(
                        self.target, "appeared while the report was written; it was left alone"
                    ) from None
                if not done:
                    if os.path.lexists(self.target):
                        raise _refuse(
                            self.target,
                            "appeared while the report was written; it was left alone",
                        )
                    os.rename(tmp, self.target)
                self.tmp, self.replaced = None, True
                return
            # replace an earlier report: vet it again (it may have changed meanwhile)
            _, old_marker = _vet_target(self.target)
            if self.guard is not None and old_marker is not None:
                self.guard(old_marker)
            if _renameat2(tmp, self.target, _RENAME_EXCHANGE):
                old = tmp  # the hidden name now holds the earlier report
            else:
                old = tmp.with_name(tmp.name + "_old")
                os.rename(self.target, old)
                try:
                    os.rename(tmp, self.target)
                except BaseException:
                    os.rename(old, self.target)
                    raise
            self.tmp, self.replaced = None, True
            if not _remove_report(old, old_marker):
                print(
                    f"warning: the earlier report, moved to {str(old)!r}, holds entries it "
                    "did not write; left there",
                    file=sys.stderr,
                )
