"""The design report: ``python -m amb_design.report``.

Also the output helpers the report writes with, for scripts that write their own tables and
figures (the studies): ``write_atomic`` (temporary file, then rename; never a half-written
file) and ``figure_bytes`` (a figure rendered to PNG or SVG bytes, reproducibly).

>>> from amb_design.report import make_report   # doctest: +SKIP
>>> rep = make_report("seed_table1", out="reports/seed_table1")   # doctest: +SKIP
"""

from .._output import figure_bytes, write_atomic
from .build import SCHEMA_VERSION, Report, ReportOptions, load_schema, make_report
from .sections import report_analysis

__all__ = [
    "SCHEMA_VERSION",
    "Report",
    "ReportOptions",
    "figure_bytes",
    "load_schema",
    "make_report",
    "report_analysis",
    "write_atomic",
]
