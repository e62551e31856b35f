"""studies/tuning.ipynb: runs headless (nbclient) without errors, draws its figures, and is in
sync with its jupytext source studies/tuning.py."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

STUDIES = Path(__file__).resolve().parent.parent / "studies"
NOTEBOOK = STUDIES / "tuning.ipynb"
SOURCE = STUDIES / "tuning.py"


def _code_and_markdown(nb) -> list[tuple[str, str]]:
    return [
        (c.cell_type, c.source.strip()) for c in nb.cells if c.cell_type in ("code", "markdown")
    ]


def test_notebook_in_sync_with_its_source():
    jupytext = pytest.importorskip("jupytext")
    from_py = jupytext.read(SOURCE)
    from_ipynb = jupytext.read(NOTEBOOK)
    assert _code_and_markdown(from_py) == _code_and_markdown(from_ipynb), (
        "studies/tuning.ipynb is out of date: run `jupytext --to ipynb studies/tuning.py`"
    )


@pytest.fixture(scope="module")
def executed():
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    pytest.importorskip("ipykernel")
    pytest.importorskip("ipywidgets")
    nb = nbformat.read(NOTEBOOK, as_version=4)
    env_backend = os.environ.pop("MPLBACKEND", None)  # let the kernel use its inline backend
    try:
        client = nbclient.NotebookClient(
            nb,
            timeout=120,
            kernel_name="python3",
            resources={"metadata": {"path": str(STUDIES)}},
        )
        # No front end for widgets: nbclient otherwise mimics one for Output widgets by sending
        # comm messages on the kernel's shell socket while it awaits the cell's execute_reply on
        # that same socket, and can miss the reply until the cell timeout (it idled ~120 s in 3
        # of 4 runs). The app draws into an Image widget now; this keeps any Output widget from
        # bringing the race back.
        client.widget_registry = {}
        client.execute()
    finally:
        if env_backend is not None:
            os.environ["MPLBACKEND"] = env_backend
    return nb


@pytest.mark.xdist_group("notebook")  # the executed notebook once
def test_notebook_runs_without_errors(executed):
    errors = [
        o
        for c in executed.cells
        if c.cell_type == "code"
        for o in c.get("outputs", [])
        if o.output_type == "error"
    ]
    assert not errors, errors[0]["ename"] + ": " + errors[0]["evalue"] if errors else ""


@pytest.mark.xdist_group("notebook")  # the executed notebook once
def test_notebook_draws_its_figures_and_shows_results(executed):
    data = [
        o.get("data", {})
        for c in executed.cells
        if c.cell_type == "code"
        for o in c.get("outputs", [])
    ]
    pngs = [d for d in data if "image/png" in d]
    assert len(pngs) >= 2  # the seed dashboard and the tuned one
    # the tuned dashboard shows the tuned result, not the seed's again (kD 0.02 -> 0.03 moves
    # every curve, so the two images differ)
    assert pngs[0]["image/png"] != pngs[-1]["image/png"]
    assert any("text/html" in d and "Tuning" in d["text/html"] for d in data)
    assert any("application/vnd.jupyter.widget-view+json" in d for d in data)  # the app
    text = "".join(
        o.get("text", "")
        for c in executed.cells
        if c.cell_type == "code"
        for o in c.get("outputs", [])
        if o.output_type == "stream"
    )
    assert "loads back equal" in text
    assert "gates exit status: 0" in text or "gates exit status: 1" in text
