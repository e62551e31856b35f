"""Import a heavy dependency on first use (:class:`importlib.util.LazyLoader`).

python-control alone takes longer to import (it pulls in matplotlib.pyplot and scipy.signal)
than the seed's whole speed certificate takes to run, and the gates never hand a
python-control system to the user. Modules therefore bind ``ct = lazy_module("control")``: the
name behaves as the module, and the real import happens the first time an attribute is read.
A module already imported is returned as it is.

Examples
--------
>>> from amb_design._lazy import lazy_module
>>> ct = lazy_module("control")
>>> ct.tf([1], [1, 1]).poles().tolist()
[(-1+0j)]
"""

from __future__ import annotations

import importlib.util
import sys
import types

__all__ = ["lazy_module"]


def lazy_module(name: str) -> types.ModuleType:
    """The module ``name``, executed on first attribute access (see the module docstring)."""
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.find_spec(name)
    if spec is None or spec.loader is None:  # pragma: no cover - a declared dependency
        raise ModuleNotFoundError(f"No module named {name!r}", name=name)
    loader = importlib.util.LazyLoader(spec.loader)
    spec.loader = loader
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    loader.exec_module(module)
    return module
