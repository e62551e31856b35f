"""CI gates: each limit of a design's ``[gates]`` table checked against the computed design.

A gate is a named comparison ``measured <op> limit`` with where it was measured (speed, channel,
frequency). :func:`evaluate_gates` computes everything once and returns a :class:`GateReport`.
"""

from __future__ import annotations

import math
import re
import time
import xml.etree.ElementTree as ET
from dataclasses import asdict, dataclass, field

from .._output import generator_tag, is_generator_tag, is_owned_json
from .._repr import short_repr
from ..design import Design
from . import checks
from .results import GateResult

__all__ = [
    "GateReport",
    "GateResult",
    "evaluate_gates",
    "is_gates_json",
    "is_gates_junit",
    "junit_error_xml",
    "xml_text",
]

# characters XML 1.0 does not allow anywhere (ElementTree escapes & < > " but not these)
_XML_INVALID = re.compile("[\x00-\x08\x0b\x0c\x0e-\x1f\ud800-\udfff\ufffe\uffff]")


def xml_text(s: object) -> str:
    """``str(s)`` with every character XML 1.0 forbids shown as a visible escape (``\\x01``),
    so the document stays well formed whatever a design name holds."""
    return _XML_INVALID.sub(lambda m: ascii(m.group())[1:-1], str(s))


def _document(suite: ET.Element) -> str:
    # the mark that lets a later run replace this file (and only a file with it): a
    # <properties> element is the first child of a <testsuite> in the JUnit schema
    props = ET.Element("properties")
    ET.SubElement(props, "property", name="generator", value=generator_tag())
    suite.insert(0, props)
    ET.indent(suite)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(suite, "unicode") + "\n"


def junit_error_xml(design: str, message: str, seconds: float = 0.0) -> str:
    """A JUnit XML document for a run that could not evaluate the gates (exit status 2): one
    test case, ``evaluate``, with an ``<error>`` that says why.

    Examples
    --------
    >>> import xml.etree.ElementTree as ET
    >>> root = ET.fromstring(junit_error_xml("bad\x01name", "rotor.Jd: must be > 0").encode())
    >>> root.get("errors"), root.find("testcase/error").get("message")
    ('1', 'rotor.Jd: must be > 0')
    """
    suite = ET.Element(
        "testsuite",
        name=xml_text(f"amb_design.gates[{design}]"),
        tests="1",
        failures="0",
        errors="1",
        time=f"{seconds:.3f}",
    )
    case = ET.SubElement(suite, "testcase", classname="amb_design.gates", name="evaluate")
    case.set("time", f"{seconds:.3f}")
    err = ET.SubElement(case, "error", message=xml_text(message), type="cannot evaluate")
    err.text = xml_text(message)
    return _document(suite)


def is_gates_junit(content: bytes) -> bool:
    """Whether ``content`` is a JUnit XML file the gates wrote: a ``<testsuite>`` whose
    ``<properties>`` hold ``generator = amb_design ...`` (what ``--junit`` may replace).

    Examples
    --------
    >>> is_gates_junit(junit_error_xml("d", "why").encode())
    True
    >>> is_gates_junit(b'<testsuite name="pytest"><testcase name="t"/></testsuite>')
    False
    """
    try:
        root = ET.fromstring(content)
    except (ET.ParseError, ValueError):
        return False
    return root.tag == "testsuite" and any(
        p.get("name") == "generator" and is_generator_tag(p.get("value"))
        for p in root.findall("properties/property")
    )


def is_gates_json(content: bytes) -> bool:
    """Whether ``content`` is a JSON file the gates wrote: an object whose ``generator`` is
    ``amb_design ...`` (what ``--json`` may replace).

    Examples
    --------
    >>> import json
    >>> is_gates_json(json.dumps(GateReport("d", ()).to_dict()).encode())
    True
    >>> is_gates_json(b'{"design": "d", "gates": []}'), is_gates_json(b"not json")
    (False, False)
    """
    return is_owned_json(content)


@short_repr
@dataclass(frozen=True)
class GateReport:
    """All gates of one design.

    Attributes
    ----------
    design : str
        The design's name.
    gates : tuple of GateResult
    seconds : float
        Wall time of the evaluation (s).
    notes : tuple of str
    analysis : AnalysisResult or None
        The typed results the gates read (speed stability, the worst over speed, the multiloop
        bounds, the worst case over the box): the report shows the same objects.
    cpu_seconds : float
        Process CPU time of the evaluation (s).
    """

    design: str
    gates: tuple[GateResult, ...]
    seconds: float = 0.0
    notes: tuple[str, ...] = field(default_factory=tuple)
    analysis: object = field(default=None, repr=False, compare=False)
    cpu_seconds: float = 0.0

    @property
    def passed(self) -> bool:
        """True when every gate passed."""
        return all(g.passed for g in self.gates)

    @property
    def failed(self) -> tuple[GateResult, ...]:
        """The gates that failed."""
        return tuple(g for g in self.gates if not g.passed)

    def to_dict(self) -> dict:
        """Plain dict (for ``--json``): {generator, design, passed, seconds, cpu_seconds,
        gates: [...], notes}; non-finite numbers as strings ("inf"). ``generator`` is
        ``"amb_design <version>"``: the mark by which ``--json`` recognizes a file it may
        replace."""

        def plain(x):
            if isinstance(x, float) and not math.isfinite(x):
                return "inf" if x > 0 else ("-inf" if x < 0 else "nan")
            return x

        return {
            "generator": generator_tag(),
            "design": self.design,
            "passed": self.passed,
            "seconds": self.seconds,
            "cpu_seconds": self.cpu_seconds,
            "gates": [{k: plain(v) for k, v in asdict(g).items()} for g in self.gates],
            "notes": list(self.notes),
        }

    def junit_xml(self) -> str:
        """A JUnit XML document, one test case per gate."""
        suite = ET.Element(
            "testsuite",
            name=xml_text(f"amb_design.gates[{self.design}]"),
            tests=str(len(self.gates)),
            failures=str(len(self.failed)),
            errors="0",
            time=f"{self.seconds:.3f}",
        )
        for g in self.gates:
            case = ET.SubElement(
                suite, "testcase", classname="amb_design.gates", name=xml_text(g.name)
            )
            case.set("time", "0")
            line = xml_text(g.line())
            if not g.passed:
                fl = ET.SubElement(case, "failure", message=line)
                fl.text = line
            out = ET.SubElement(case, "system-out")
            out.text = line
        return _document(suite)


def evaluate_gates(design: Design, progress=None) -> GateReport:
    """Evaluate every gate of ``design.gates``.

    Parameters
    ----------
    design : Design
    progress : callable, optional
        Called with a short message as each group of gates starts.

    Returns
    -------
    GateReport

    Raises
    ------
    SolverFailure
        When a computation the gates need cannot be completed (the CLI exits 2).
    """
    t0 = time.perf_counter()
    c0 = time.process_time()
    results: list[GateResult] = []
    notes: list[str] = []
    for group, fn in checks.GROUPS:
        if progress:
            progress(group)
        res, nts = fn(design)
        results.extend(res)
        notes.extend(nts)
    return GateReport(
        design.name,
        tuple(results),
        time.perf_counter() - t0,
        tuple(notes),
        checks.gate_analysis(design),
        time.process_time() - c0,
    )
