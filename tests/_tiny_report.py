"""A report whose sections are tiny: the real command line, the real writer, no analysis.

Used by tests/test_output_safety.py in-process (``install()``) and as a script for real
subprocesses (``python tests/_tiny_report.py ARGS...`` = ``python -m amb_design.report ARGS``
with the tiny sections), so signal tests take a second, not a full report's minutes.
"""

from __future__ import annotations

import sys

N_FIGURES = 3


def _tiny_section(ctx):
    from amb_design.report.page import Figure, Section

    def make(k):
        def fig():
            import matplotlib.pyplot as plt

            f, ax = plt.subplots(figsize=(2, 1.5))
            ax.plot([0, 1], [0, k])
            return f

        return fig

    figs = [Figure(f"tiny_{k}", f"figure {k}", make(k)) for k in range(N_FIGURES)]
    return Section("tiny", "Tiny", "<p>tiny</p>", figs)


def install() -> None:
    """Make ``make_report`` run only the tiny section (the writer and CLI stay real)."""
    import amb_design.report.build as build

    build.SECTIONS[:] = [("tiny", _tiny_section)]
    build._register_optional_sections = lambda: None
    build.load_schema = dict  # tiny metrics: no analysis keys to validate
    build.QUICK_FIGURES = tuple(f"tiny_{k}" for k in range(N_FIGURES))


if __name__ == "__main__":
    import matplotlib

    matplotlib.use("Agg")
    install()
    from amb_design.report.__main__ import main

    sys.exit(main(sys.argv[1:]))
