"""One BLAS thread while the engine runs, restored on exit; nothing changes at import.

The products of the engine are small (20-40 states, 4-8 channels, <= 2000 frequencies); OpenBLAS
still splits some of them over threads, and on a loaded machine (the CI box runs several jobs on
2 cores) its spinning threads make them several times slower than one thread (measured:
``analyze()`` 4.3 s -> 1.8 s, ``worst_case()`` 11.5 s -> 3.1 s). Public entry points therefore
run under :func:`single_blas_thread`. Set ``LIMIT_BLAS_THREADS = False`` to opt out.

Cost of the limiter itself. ``threadpoolctl.ThreadpoolController()`` resolves the real path of
every loaded shared library (about 180 with cvxpy loaded): 0.1-0.4 s on the first call. Here the
OpenBLAS libraries numpy and scipy ship are found in their wheels' ``.libs`` folders (a directory
listing; ``/proc/self/maps`` otherwise), opened only if already loaded, and limited through their
own ``openblas_set_num_threads`` entry points (the plain, ``scipy_`` and ``64_`` spellings the
scipy-openblas wheels use): about a millisecond on the first call, 0.05 ms after. Nothing is
done at all when the process may use one core only or ``OPENBLAS_NUM_THREADS``/``OMP_NUM_THREADS``
is 1. Anywhere else (another BLAS,
another OS) the limiter falls back to threadpoolctl, constructed on first need.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import os
import threading

__all__ = ["LIMIT_BLAS_THREADS", "blas1", "single_blas_thread"]

LIMIT_BLAS_THREADS = True

_state = threading.local()
_handles: list | None = None  # [(get, set)] of the loaded OpenBLAS libraries
_fallback = None  # threadpoolctl controller, only where the handles are not found


def _single_core() -> bool:
    if os.environ.get("OPENBLAS_NUM_THREADS") == "1":
        return True
    if os.environ.get("OMP_NUM_THREADS") == "1" and "OPENBLAS_NUM_THREADS" not in os.environ:
        return True
    try:
        return len(os.sched_getaffinity(0)) <= 1
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        return (os.cpu_count() or 1) <= 1


def _candidate_paths() -> list[str]:
    """OpenBLAS libraries numpy and scipy ship (their ``*.libs`` folders, as the wheels lay
    them out), else every OpenBLAS mapped into the process (``/proc/self/maps``)."""
    import numpy
    import scipy

    paths = []
    for mod in (numpy, scipy):
        root = os.path.dirname(mod.__file__)
        folder = root + ".libs"
        if os.path.isdir(folder):
            paths += [
                os.path.join(folder, f) for f in sorted(os.listdir(folder)) if "openblas" in f
            ]
    if paths:
        return paths
    try:  # pragma: no cover - a system or conda BLAS
        with open("/proc/self/maps", encoding="utf-8", errors="replace") as f:
            for line in f:
                p = line.rsplit(" ", 1)[-1].strip()
                if "openblas" in os.path.basename(p).lower() and p not in paths:
                    paths.append(p)
    except OSError:  # pragma: no cover - not Linux
        pass
    return paths


def _openblas_handles() -> list:
    """(get, set) thread-count functions of the OpenBLAS libraries loaded in this process."""
    out = []
    for p in _candidate_paths():
        try:  # RTLD_NOLOAD: only a library already loaded (no new library is ever loaded here)
            lib = ctypes.CDLL(p, mode=os.RTLD_NOLOAD | os.RTLD_LAZY)
        except (OSError, AttributeError):
            continue
        for pre in ("", "scipy_"):
            for suf in ("", "64_"):
                get = getattr(lib, f"{pre}openblas_get_num_threads{suf}", None)
                put = getattr(lib, f"{pre}openblas_set_num_threads{suf}", None)
                if get is not None and put is not None:
                    get.restype = ctypes.c_int
                    put.argtypes = [ctypes.c_int]
                    out.append((get, put))
                    break
            else:
                continue
            break
    return out


@contextlib.contextmanager
def _limited():
    global _handles, _fallback
    if _handles is None:
        _handles = _openblas_handles()
    if _handles:
        before = [get() for get, _ in _handles]
        for (_, put), n in zip(_handles, before, strict=True):
            if n != 1:
                put(1)
        try:
            yield
        finally:
            for (_, put), n in zip(_handles, before, strict=True):
                if n != 1:
                    put(n)
        return
    if _fallback is None:  # pragma: no cover - another BLAS or OS
        from threadpoolctl import ThreadpoolController

        _fallback = ThreadpoolController()
    with _fallback.limit(limits=1, user_api="blas"):  # pragma: no cover
        yield


@contextlib.contextmanager
def single_blas_thread():
    """Run the enclosed code with one BLAS thread, restoring the count after (re-entrant).

    Examples
    --------
    >>> from amb_design.model.blas import single_blas_thread
    >>> with single_blas_thread():
    ...     pass
    """
    depth = getattr(_state, "depth", 0)
    if depth or not LIMIT_BLAS_THREADS or _single_core():
        _state.depth = depth + 1
        try:
            yield
        finally:
            _state.depth = depth
        return
    _state.depth = 1
    try:
        with _limited():
            yield
    finally:
        _state.depth = 0


def blas1(func):
    """Decorator: run ``func`` under :func:`single_blas_thread`."""

    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        with single_blas_thread():
            return func(*args, **kwargs)

    return wrapper
