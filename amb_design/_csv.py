"""Read a numeric CSV file with a header row: the part every CSV input of the toolkit shares.

UTF-8 with or without a byte-order mark (as spreadsheet programs write it); ``#`` comment
lines and blank lines skipped; every error names the file, the true line number in the file
(comments and blank lines counted) and, for a cell, its column; bounded before anything large
is allocated (file size, number of rows, and an optional per-row check such as a largest
time). Errors are :class:`~amb_design.errors.InputError`.
"""

from __future__ import annotations

import csv
import math
import os
import re
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .errors import InputError

__all__ = ["MAX_BYTES", "MAX_ROWS", "NumericCSV", "read_numeric_csv"]

#: Largest file read (bytes): 64 MiB, some 2 million rows of three numbers.
MAX_BYTES = 64 << 20
#: Most data rows read.
MAX_ROWS = 1_000_000

_LINE_BREAK = re.compile(r"\r\n|\r|\n")


@dataclass(frozen=True)
class NumericCSV:
    """A numeric CSV file as read by :func:`read_numeric_csv`.

    Attributes
    ----------
    path : str
    header : tuple of str
        The header cells, stripped of surrounding spaces.
    header_line : int
        Line number (1-based, in the file) of the header.
    data : (N, K) ndarray
        The finite numbers of the data rows.
    lines : (N,) ndarray of int
        Line number (1-based, in the file) of each data row, for error messages.
    """

    path: str
    header: tuple[str, ...]
    header_line: int
    data: np.ndarray
    lines: np.ndarray

    def where(self, row: int, column: int | None = None) -> str:
        """``"<path>: line <n>[, column '<name>']"`` of a data row (0-based) for an error."""
        s = f"{self.path}: line {int(self.lines[row])}"
        return s if column is None else f"{s}, column {self.header[column]!r}"


def _short(text: str, limit: int = 40) -> str:
    return repr(text) if len(text) <= limit else repr(text[:limit]) + "..."


def read_numeric_csv(
    path: str | os.PathLike,
    n_columns: int | None = None,
    *,
    on_header: Callable[[list[str], str], None] | None = None,
    max_rows: int = MAX_ROWS,
    max_bytes: int = MAX_BYTES,
    check_row: Callable[[list[float], str], None] | None = None,
) -> NumericCSV:
    """Read a CSV file of a header row and rows of finite numbers.

    Parameters
    ----------
    path : path-like
    n_columns : int, optional
        Cells per row, header included; default: as many as the header has.
    on_header : callable, optional
        ``on_header(cells, where)`` checks the header cells (``where`` is
        ``"<path>: line <n>"``) before any data row is read, and raises ``InputError`` to
        refuse them (it may keep what it parsed).
    max_rows : int
        Most data rows; a file with more is refused as soon as the row after the last is met.
    max_bytes : int
        Largest file size read (bytes).
    check_row : callable, optional
        ``check_row(values, where)`` is called on each data row as it is read (``where`` is
        ``"<path>: line <n>"``) and raises ``InputError`` to refuse it, e.g. a time beyond a
        bound, so a file is refused before its rows are stored.

    Returns
    -------
    NumericCSV

    Raises
    ------
    InputError
        The file cannot be read, is larger than ``max_bytes``, is not UTF-8 (naming the line
        and byte), has no header, a row with the wrong number of cells, a cell that is not a
        finite number, or more than ``max_rows`` rows; each naming the line in the file.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> f = pathlib.Path(tempfile.mkdtemp()) / "t.csv"
    >>> text = "# made by a spreadsheet\\ntime_s,v\\n\\n0,1\\n# note\\n2,3\\n"
    >>> _ = f.write_bytes(text.encode("utf-8-sig"))  # with a byte-order mark
    >>> c = read_numeric_csv(f)
    >>> c.header, c.data.tolist(), c.lines.tolist()
    (('time_s', 'v'), [[0.0, 1.0], [2.0, 3.0]], [4, 6])
    """
    path = os.fspath(path)
    try:
        with open(path, "rb") as fh:
            raw = fh.read(max_bytes + 1)
    except OSError as exc:
        raise InputError("path", f"cannot read {path!r}: {exc.strerror}") from None
    if len(raw) > max_bytes:
        raise InputError(path, f"larger than {max_bytes} bytes; not read")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = len(_LINE_BREAK.findall(raw[: exc.start].decode("utf-8", "replace"))) + 1
        raise InputError(
            f"{path}: line {line}",
            f"not UTF-8 (byte 0x{raw[exc.start]:02x} at offset {exc.start}); save the file "
            "as UTF-8 (with or without BOM)",
        ) from None
    text = text.removeprefix("\ufeff")
    header: tuple[str, ...] | None = None
    header_line = 0
    rows: list[list[float]] = []
    lines: list[int] = []
    for number, line in enumerate(_LINE_BREAK.split(text), start=1):
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):
            continue
        cells = next(csv.reader([line]))
        where = f"{path}: line {number}"
        if header is None:
            if on_header is not None:
                on_header(cells, where)
            if n_columns is not None and len(cells) != n_columns:
                raise InputError(
                    where,
                    f"expected {n_columns} header names separated by commas; got "
                    f"{len(cells)}: {_short(line, 80)}",
                )
            header, header_line = tuple(c.strip() for c in cells), number
            n_columns = len(cells)
            continue
        if len(cells) != n_columns:
            raise InputError(
                where,
                f"expected {n_columns} values separated by commas; got {len(cells)}: "
                f"{_short(line, 80)}",
            )
        if len(rows) >= max_rows:
            raise InputError(where, f"more than {max_rows} data rows; not read further")
        vals = []
        for j, cell in enumerate(cells):
            try:
                v = float(cell)
            except ValueError:
                raise InputError(
                    f"{where}, column {header[j]!r}", f"expected a number; got {_short(cell)}"
                ) from None
            if not math.isfinite(v):
                raise InputError(
                    f"{where}, column {header[j]!r}",
                    f"expected a finite number; got {_short(cell)}",
                )
            vals.append(v)
        if check_row is not None:
            check_row(vals, where)
        rows.append(vals)
        lines.append(number)
    if header is None:
        raise InputError(path, "file is empty (no header row)")
    data = np.array(rows, float).reshape(-1, len(header))
    return NumericCSV(path, header, header_line, data, np.array(lines, int))
