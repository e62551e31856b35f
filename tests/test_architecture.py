"""The layering of the package, read from its source with ast: the model layer imports no layer
above it, nobody imports another package's private names, there are no import cycles, no module
is hidden by a function of the same name, and the repository cites only its own files."""

from __future__ import annotations

import ast
import importlib
import pkgutil
import subprocess
import sys
from pathlib import Path

import pytest

import amb_design

ROOT = Path(__file__).resolve().parent.parent
PKG = ROOT / "amb_design"
HIGHER = ("analysis", "maneuver", "feedforward", "tuning", "gates", "report")


def _module_name(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _is_package(name: str) -> bool:
    return (ROOT / Path(*name.split(".")) / "__init__.py").is_file()


def _exists(name: str) -> bool:
    p = ROOT / Path(*name.split("."))
    return p.with_suffix(".py").is_file() or (p / "__init__.py").is_file()


def _imports(path: Path):
    """(target module, imported names) of every import statement in ``path``, at any depth
    (lazy imports inside functions count), with relative imports resolved."""
    me = _module_name(path)
    package = me if path.name == "__init__.py" else me.rsplit(".", 1)[0]
    tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield a.name, ()
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            yield mod, tuple(a.name for a in node.names)


def _sources(folder: Path):
    return sorted(p for p in folder.rglob("*.py") if "egg-info" not in str(p))


def _graph():
    """Module -> set of amb_design modules it imports (a ``from P import m`` of a submodule m
    is an edge to P.m; of a name, an edge to P)."""
    g: dict[str, set[str]] = {}
    for path in _sources(PKG):
        me = _module_name(path)
        edges = g.setdefault(me, set())
        for mod, names in _imports(path):
            if not mod.startswith("amb_design"):
                continue
            targets = [f"{mod}.{n}" for n in names if _exists(f"{mod}.{n}")]
            if len(targets) < len(names) or not names:
                targets.append(mod)
            edges.update(t for t in targets if t != me)
    return g


GRAPH = _graph()


def _private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def test_the_graph_sees_the_package():
    assert "amb_design.model.engine" in GRAPH
    assert "amb_design.model.family" in GRAPH["amb_design.analysis.loopmetrics"] or any(
        t.startswith("amb_design.model") for t in GRAPH["amb_design.analysis.loopmetrics"]
    )


def test_model_imports_no_higher_layer():
    bad = [
        (m, t)
        for m, ts in GRAPH.items()
        if m.startswith("amb_design.model")
        for t in ts
        if any(t.startswith(f"amb_design.{h}") for h in HIGHER)
    ]
    assert not bad, bad


def test_no_private_name_of_another_package():
    """``P._x`` (a private module or name of package or module P) may be imported only from
    inside the package that owns it."""
    bad = []
    for path in _sources(PKG):
        me = _module_name(path)
        for mod, names in _imports(path):
            if not mod.startswith("amb_design"):
                continue
            parts = mod.split(".")
            for k, part in enumerate(parts):
                if _private(part):
                    owner = ".".join(parts[:k])
                    if not me.startswith(owner + ".") and me != owner:
                        bad.append((me, mod))
                    break
            else:
                owner_mod = mod if _is_package(mod) else mod.rsplit(".", 1)[0]
                for n in names:
                    if _private(n) and not (me == owner_mod or me.startswith(owner_mod + ".")):
                        bad.append((me, f"{mod}.{n}"))
    assert not bad, bad


@pytest.mark.parametrize("folder", ["studies", "benchmarks"])
def test_studies_and_benchmarks_import_no_private_names(folder):
    bad = []
    for path in _sources(ROOT / folder):
        for mod, names in _imports(path):
            if mod.startswith("amb_design") and (
                any(_private(p) for p in mod.split(".")) or any(_private(n) for n in names)
            ):
                bad.append((path.name, mod, names))
    assert not bad, bad


def test_no_import_cycles():
    """Depth-first search over every import statement (lazy ones included)."""
    state: dict[str, int] = {}
    cycles = []

    def visit(m, stack):
        state[m] = 1
        stack.append(m)
        for t in sorted(GRAPH.get(m, ())):
            if state.get(t) == 1:
                cycles.append([*stack[stack.index(t) :], t])
            elif t not in state:
                visit(t, stack)
        stack.pop()
        state[m] = 2

    for m in sorted(GRAPH):
        if m not in state:
            visit(m, [])
    # the package's __init__ importing its own submodules is not a cycle of modules
    real = [c for c in cycles if not all(x == c[0] or x.startswith(c[0] + ".") for x in c)]
    real = [c for c in real if not _init_chain(c)]
    assert not real, real


def _init_chain(cycle) -> bool:
    """A cycle only through a package and its own __init__ re-exports (P -> P.m -> P)."""
    pkgs = [x for x in cycle if _is_package(x)]
    return bool(pkgs) and all(any(x == p or x.startswith(p + ".") for p in pkgs) for x in cycle)


def test_no_module_hidden_by_a_name_in_its_package():
    """``import amb_design.P.m`` must give the module m, not a function P re-exports as m."""
    hidden = []
    for info in pkgutil.walk_packages(amb_design.__path__, "amb_design."):
        mod = importlib.import_module(info.name)
        parent, _, base = info.name.rpartition(".")
        if base == "__main__":
            continue
        if getattr(sys.modules[parent], base) is not mod:
            hidden.append(info.name)
    assert not hidden, hidden


def test_repository_cites_only_its_own_files():
    """Nothing a user is sent to read lives outside the repository (the project's shared
    notes are not shipped)."""
    try:
        files = subprocess.run(
            ["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True
        ).stdout.split()
    except (OSError, subprocess.CalledProcessError):  # pragma: no cover - not a checkout
        files = [str(p.relative_to(ROOT)) for p in ROOT.rglob("*") if p.is_file()]
    needle = "shared/" + "design"
    bad = []
    for f in files:
        p = ROOT / f
        if not p.is_file() or ".git" in p.parts:
            continue
        try:
            text = p.read_text(encoding="utf-8")
        except (UnicodeDecodeError, OSError):
            continue
        if needle in text:
            bad.append(f)
    assert not bad, bad
