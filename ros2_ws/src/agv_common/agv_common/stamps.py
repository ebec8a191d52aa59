"""Message stamps (builtin_interfaces/Time) as integer nanoseconds and as seconds.

Integer nanoseconds compare exactly: a stamp and a clock reading of the same instant are equal,
which ``sec + nanosec * 1e-9`` against ``nanoseconds * 1e-9`` is not (they differ in the last
place at about two instants in five). Seconds are the nanoseconds scaled, as a node clock's are.
"""

from __future__ import annotations

from typing import Any

__all__ = ['stamp_ns', 'stamp_s']


def stamp_ns(stamp: Any) -> int:
    """A builtin_interfaces/Time as integer nanoseconds."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def stamp_s(stamp: Any) -> float:
    """A builtin_interfaces/Time in seconds, scaled from its nanoseconds like a clock reading."""
    return stamp_ns(stamp) * 1e-9
