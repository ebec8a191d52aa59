"""Plain Python loops compiled to machine code with numba, the one way every package does it.

A kernel is written as an ordinary function of arrays and numbers (readable, testable without
numba) and wrapped in a ``Kernel``: compiled once per process at the first call or at
``compile()`` (which a node calls while it starts, so no frame or control step waits), cached on
disk by numba, and warmed with a first call so the cache load happens then too. Where numba is
missing the plain function runs instead (slowly, with the same results).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

__all__ = ['Kernel']


class Kernel:
    """``fn`` compiled at first use (numba ``njit``: cached, ``nogil``, no bounds checks;
    ``fastmath`` only where rounding may differ from Python's) and called once with
    ``warm_args``; ``fn`` itself without numba."""

    def __init__(self, fn: Callable[..., Any], *warm_args: Any, fastmath: bool = False) -> None:
        self.fn = fn
        self._warm_args = warm_args
        self._fastmath = fastmath
        self._compiled: Callable[..., Any] | None = None

    def compile(self) -> Callable[..., Any]:
        if self._compiled is None:
            try:
                import numba
            except ImportError:  # pragma: no cover - numba is a dependency
                self._compiled = self.fn
            else:
                jit = numba.njit(cache=True, nogil=True, boundscheck=False, fastmath=self._fastmath)
                kernel = jit(self.fn)
                kernel(*self._warm_args)
                self._compiled = kernel
        return self._compiled

    def __call__(self, *args: Any) -> Any:
        return (self._compiled or self.compile())(*args)
