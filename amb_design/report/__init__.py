"""The design report: ``python -m amb_design.report``.

>>> from amb_design.report import make_report   # doctest: +SKIP
>>> rep = make_report("seed_table1", out="reports/seed_table1")   # doctest: +SKIP
"""

from .build import SCHEMA_VERSION, Report, ReportOptions, load_schema, make_report

__all__ = ["SCHEMA_VERSION", "Report", "ReportOptions", "load_schema", "make_report"]
