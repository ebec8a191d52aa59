"""Sensor noise for the simulated camera: Gaussian per pixel, added and quantised in one pass.

A NumPy ``standard_normal`` of a 640x480 frame costs about 2.9 ms here, more than the rest of a
frame together. This draws the same distribution by inverse-CDF sampling: each pixel takes 16 bits
of a seeded random stream (four pixels per 64-bit word) and looks up the quantile
``Phi^-1((k + 0.5) / 65536)`` in a table, so the normal is exact at 65,536 levels and cut at
4.33 sigma (a probability of 1.5e-5 per pixel). Sum, noise, rounding and saturation to uint8 run in
one compiled loop (numba) instead of four NumPy temporaries.

The stream is NumPy's SFC64 (``np.random.SFC64(seed).random_raw``, word for word: a test checks
it), stepped inside that loop from its four-word state. Drawn through NumPy instead, one
function-pointer call a word, the 76,800 words of a frame took 0.31 ms, as much as the loop.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.special import ndtri

from agv_common.kernels import Kernel

__all__ = ['GaussianNoise', 'sfc64_state']

_LEVELS = 1 << 16
_MASK = np.uint64(_LEVELS - 1)
_HALF, _ZERO, _TOP = np.float32(0.5), np.float32(0.0), np.float32(255.0)
_ONE, _R11, _L3, _L24, _R40 = (np.uint64(k) for k in (1, 11, 3, 24, 40))


def _compose_py(
    a: NDArray[np.float32],
    b: NDArray[np.float32],
    state: NDArray[np.uint64],
    table: NDArray[np.float32],
    out: NDArray[np.uint8],
) -> None:
    """out = saturate_u8(floor(a + b + table[16-bit draw] + 0.5)), pixel by pixel (flat);
    ``state`` (SFC64's four words) is advanced by one step per four pixels. Without numba,
    run it under ``np.errstate(over='ignore')``: the generator wraps its sums by design."""
    n = a.size
    full = n // 4
    s0, s1, s2, s3 = state[0], state[1], state[2], state[3]
    for k in range(full + (n % 4 > 0)):
        word = s0 + s1 + s3  # SFC64, as numpy/random/src/sfc64/sfc64.h steps it
        s3 += _ONE
        s0 = s1 ^ (s1 >> _R11)
        s1 = s2 + (s2 << _L3)
        s2 = ((s2 << _L24) | (s2 >> _R40)) + word
        i = 4 * k
        if k == full:  # the last, partial word
            for j in range(n - i):
                x = a[i + j] + b[i + j] + table[(word >> np.uint64(16 * j)) & _MASK] + _HALF
                out[i + j] = np.uint8(min(max(x, _ZERO), _TOP))
            break
        for j in range(4):  # a fixed count: compiled unrolled
            x = a[i + j] + b[i + j] + table[(word >> np.uint64(16 * j)) & _MASK] + _HALF
            out[i + j] = np.uint8(min(max(x, _ZERO), _TOP))
    state[0], state[1], state[2], state[3] = s0, s1, s2, s3


_ONE_PX = np.zeros(1, np.float32)
_COMPOSE = Kernel(
    _compose_py,
    _ONE_PX,
    _ONE_PX,
    np.ones(4, np.uint64),
    np.zeros(_LEVELS, np.float32),
    np.zeros(1, np.uint8),
)


def sfc64_state(seed: int) -> NDArray[np.uint64]:
    """The four state words NumPy's ``SFC64(seed)`` starts from (a copy the kernel advances)."""
    return np.array(np.random.SFC64(seed).state['state']['state'], np.uint64)


class GaussianNoise:
    """Seeded per-pixel noise of standard deviation ``std`` [grey levels]."""

    def __init__(self, std: float, seed: int) -> None:
        self.std = float(std)
        self._state = sfc64_state(seed)
        q = (np.arange(_LEVELS, dtype=np.float64) + 0.5) / _LEVELS
        self._table = (self.std * ndtri(q)).astype(np.float32)
        _COMPOSE.compile()  # now, not at the first frame

    def compose(
        self, a: NDArray[np.float32], b: NDArray[np.float32] | None = None
    ) -> NDArray[np.uint8]:
        """``a + b`` plus noise, rounded and saturated to uint8; one draw per pixel."""
        a = np.ascontiguousarray(a, dtype=np.float32)
        b = np.zeros_like(a) if b is None else np.ascontiguousarray(b, dtype=np.float32)
        out = np.empty(a.shape, np.uint8)
        with np.errstate(over='ignore'):  # the Python loop (no numba): SFC64 wraps by design
            _COMPOSE(a.reshape(-1), b.reshape(-1), self._state, self._table, out.reshape(-1))
        return out
