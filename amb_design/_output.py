"""Deterministic, all-or-nothing output for the report and the gates."""

from __future__ import annotations

import base64
import io
import json
import math
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

__all__ = [
    "atomic_dir",
    "canonical_json",
    "decimate_lines",
    "figure_bytes",
    "public_mode",
    "write_atomic",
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


def canonical_json(obj: Any, digits: int = 10) -> str:
    """JSON with sorted keys, floats rounded to ``digits`` significant digits, NaN/inf -> null."""
    return json.dumps(_clean(obj, digits), sort_keys=True, indent=2) + "\n"


def write_atomic(path: str | os.PathLike, data: bytes | str) -> Path:
    """Write a file through a temporary name in the same folder, then rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        os.chmod(tmp, public_mode())
        with os.fdopen(fd, "wb") as fh:
            fh.write(data.encode() if isinstance(data, str) else data)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


class atomic_dir:
    """Build a folder under a temporary name; move it into place only if the block succeeds.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> root = pathlib.Path(tempfile.mkdtemp())
    >>> with atomic_dir(root / "out") as tmp:
    ...     _ = (tmp / "a.txt").write_text("hello")
    >>> sorted(p.name for p in (root / "out").iterdir())
    ['a.txt']
    """

    def __init__(self, target: str | os.PathLike):
        self.target = Path(target)

    def __enter__(self) -> Path:
        self.target.parent.mkdir(parents=True, exist_ok=True)
        self.tmp = Path(tempfile.mkdtemp(prefix=f".{self.target.name}.", dir=self.target.parent))
        os.chmod(self.tmp, public_mode(directory=True))
        return self.tmp

    def __exit__(self, exc_type, exc, tb) -> bool:
        if exc_type is not None:
            shutil.rmtree(self.tmp, ignore_errors=True)
            return False
        old = None
        if self.target.exists():
            old = self.target.with_name(f".{self.target.name}.old-{os.getpid()}")
            os.replace(self.target, old)
        os.replace(self.tmp, self.target)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
        return False
