"""The numeric CSV reader shared by CSV inputs, and the maneuver history built on it: UTF-8
with or without BOM, true line numbers, typed errors for bad bytes, bounded history."""

from __future__ import annotations

import math

import numpy as np
import pytest

from amb_design._csv import read_numeric_csv
from amb_design.errors import InputError
from amb_design.maneuver import profile_from_csv
from amb_design.maneuver.profiles import MAX_CSV_DURATION

HEADER = "time_s,rate_x_deg_s,rate_y_deg_s"


def _file(tmp_path, data: bytes | str, name="m.csv"):
    f = tmp_path / name
    f.write_bytes(data.encode() if isinstance(data, str) else data)
    return f


@pytest.mark.parametrize("bom", [b"", b"\xef\xbb\xbf"], ids=["utf8", "utf8-bom"])
@pytest.mark.parametrize("newline", ["\n", "\r\n"], ids=["lf", "crlf"])
def test_utf8_with_or_without_bom(tmp_path, bom, newline):
    text = newline.join(["# exported", HEADER, "0,0,0", "1,10,-5", "3,0,0", ""])
    p = profile_from_csv(_file(tmp_path, bom + text.encode()))
    np.testing.assert_allclose(p.rate(1.0), [[math.radians(10), math.radians(-5)]])


def test_errors_give_the_true_line_after_comments_and_blank_lines(tmp_path):
    text = "\n".join(["# a", "", HEADER, "# b", "0,0,0", "", "", "1,abc,0"])
    with pytest.raises(InputError, match=r"line 8, column 'rate_x_deg_s'.*expected a number"):
        profile_from_csv(_file(tmp_path, text))
    text = "\n".join(["# a", HEADER, "", "0,0,0", "# c", "2,0,0", "1,0,0"])
    with pytest.raises(InputError, match=r"line 7, column 'time_s'.*increase strictly"):
        profile_from_csv(_file(tmp_path, text))
    with pytest.raises(InputError, match=r"line 3: expected 3 values"):
        profile_from_csv(_file(tmp_path, "\n".join(["#", HEADER, "0,0"])))


@pytest.mark.parametrize(
    ("data", "line"),
    [
        (HEADER.encode() + b"\n0,0,0\n1,\xff,0\n", 3),
        (b"# caf\xe9 (latin-1)\n" + HEADER.encode() + b"\n0,0,0\n", 1),
        (b"\xff\xfe" + HEADER.encode("utf-16-le"), 1),
    ],
    ids=["bad-byte", "latin-1-comment", "utf-16"],
)
def test_bytes_that_are_not_utf8_are_a_typed_error_naming_the_line(tmp_path, data, line):
    with pytest.raises(InputError, match=rf"line {line}: not UTF-8 \(byte 0x[0-9a-f]{{2}}"):
        profile_from_csv(_file(tmp_path, data))


def test_history_length_is_bounded_before_it_is_stored(tmp_path):
    # a 1e9 s time column is refused at its row, naming the bound
    f = _file(tmp_path, f"{HEADER}\n0,0,0\n1e9,0,0\n")
    with pytest.raises(InputError, match=rf"line 3, column 'time_s'.*<= {MAX_CSV_DURATION:g} s"):
        profile_from_csv(f)
    f = _file(tmp_path, "time_ms,rate_x_deg_s,rate_y_deg_s\n0,0,0\n4e6,0,0\n")  # 4000 s in ms
    with pytest.raises(InputError, match="longest history"):
        profile_from_csv(f)
    ok = _file(tmp_path, f"{HEADER}\n0,0,0\n{MAX_CSV_DURATION:g},0,0\n")
    assert profile_from_csv(ok).duration == MAX_CSV_DURATION


def test_row_and_size_bounds(tmp_path):
    f = _file(tmp_path, "a,b\n" + "1,2\n" * 11)
    with pytest.raises(InputError, match=r"line 12: more than 10 data rows"):
        read_numeric_csv(f, max_rows=10)
    with pytest.raises(InputError, match="larger than 20 bytes"):
        read_numeric_csv(f, max_bytes=20)


def test_generic_reader_keeps_line_numbers_and_checks_rows(tmp_path):
    f = _file(tmp_path, "\ufeff# c\nx, y\n\n1,2\n# c\n3,4\n")
    c = read_numeric_csv(f)
    assert c.header == ("x", "y") and c.header_line == 2
    assert c.data.tolist() == [[1.0, 2.0], [3.0, 4.0]] and c.lines.tolist() == [4, 6]
    assert c.where(1, 1) == f"{f}: line 6, column 'y'"

    def no_big(vals, where):
        if vals[0] > 2:
            raise InputError(where, "too big")

    with pytest.raises(InputError, match=r"line 6: too big"):
        read_numeric_csv(f, check_row=no_big)
    with pytest.raises(InputError, match="empty"):
        read_numeric_csv(_file(tmp_path, "# only a comment\n\n"))


def test_a_maneuver_run_is_bounded_in_samples_before_allocating(seed):
    from amb_design.maneuver import maneuver_A, simulate
    from amb_design.maneuver.response import MAX_SAMPLES

    with pytest.raises(InputError, match=rf"needs 220000001 samples, more than the {MAX_SAMPLES}"):
        simulate(seed, maneuver_A(), dt=1e-7)  # 22 s at 0.1 us
    fast = seed.updated({"controller.Ts": 1e-6})
    with pytest.raises(InputError, match=r"\(controller.Ts\) needs 22000001 samples"):
        simulate(fast, maneuver_A())
