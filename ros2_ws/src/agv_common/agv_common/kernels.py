"""Plain Python loops compiled to machine code with numba, the one way every package does it.

A kernel is written as an ordinary function of arrays and numbers (readable, testable without
numba) and compiled once per process: cached on disk by numba, warmed with a first call so the
compile or the cache load happens while a node starts, not on its first frame or control step.
Where numba is missing the plain function runs instead (slowly, with the same results).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

__all__ = ['compiled']


def compiled(fn: Callable[..., Any], *warm_args: Any, fastmath: bool = False) -> Callable[..., Any]:
    """``fn`` compiled (numba ``njit``: cached, ``nogil``, no bounds checks; ``fastmath`` only
    where rounding may differ from Python's), called once with ``warm_args``; ``fn`` itself
    without numba."""
    try:
        import numba
    except ImportError:  # pragma: no cover - numba is a dependency
        return fn
    kernel = numba.njit(cache=True, nogil=True, boundscheck=False, fastmath=fastmath)(fn)
    kernel(*warm_args)
    return kernel
