"""The reconnect delay every driver uses: exponential, capped, reset by a success."""

from __future__ import annotations

__all__ = ['Backoff']


class Backoff:
    """Deterministic exponential delays: initial, initial*factor, ... capped at maximum.

    Deterministic (no jitter): one driver per device, so there is no herd to spread, and tests
    and sim-time runs see the same schedule every time.
    """

    def __init__(self, initial_s: float, maximum_s: float, factor: float = 2.0) -> None:
        self._initial = initial_s
        self._max = maximum_s
        self._factor = factor
        self._next = initial_s

    @property
    def upcoming_s(self) -> float:
        """The delay the next ``next_delay`` returns."""
        return self._next

    def next_delay(self) -> float:
        delay = self._next
        self._next = min(self._max, self._next * self._factor)
        return delay

    def reset(self) -> None:
        self._next = self._initial
