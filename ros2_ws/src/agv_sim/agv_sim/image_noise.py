"""Sensor noise for the simulated camera: Gaussian per pixel, added and quantised in one pass.

A NumPy ``standard_normal`` of a 640x480 frame costs about 2.9 ms here, more than the rest of a
frame together. This draws the same distribution by inverse-CDF sampling: each pixel takes 16 bits
of a seeded PCG64 stream (``random_raw``, four pixels per 64-bit word) and looks up the quantile
``Phi^-1((k + 0.5) / 65536)`` in a table, so the normal is exact at 65,536 levels and cut at
4.33 sigma (a probability of 1.5e-5 per pixel). Sum, noise, rounding and saturation to uint8 run in
one compiled loop (numba) instead of four NumPy temporaries: about 0.5 ms a frame.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.special import ndtri

__all__ = ['GaussianNoise']

_LEVELS = 1 << 16
_MASK = np.uint64(_LEVELS - 1)
_HALF, _ZERO, _TOP = np.float32(0.5), np.float32(0.0), np.float32(255.0)
_kernel: Any = None


def _compose_py(
    a: NDArray[np.float32],
    b: NDArray[np.float32],
    raw: NDArray[np.uint64],
    table: NDArray[np.float32],
    out: NDArray[np.uint8],
) -> None:
    """out = saturate_u8(floor(a + b + table[16-bit draw] + 0.5)), pixel by pixel (flat)."""
    n = a.size
    full = n // 4
    for k in range(full + (n % 4 > 0)):
        word = raw[k]
        i = 4 * k
        if k == full:  # the last, partial word
            for j in range(n - i):
                x = a[i + j] + b[i + j] + table[(word >> np.uint64(16 * j)) & _MASK] + _HALF
                out[i + j] = np.uint8(min(max(x, _ZERO), _TOP))
            return
        for j in range(4):  # a fixed count: compiled unrolled
            x = a[i + j] + b[i + j] + table[(word >> np.uint64(16 * j)) & _MASK] + _HALF
            out[i + j] = np.uint8(min(max(x, _ZERO), _TOP))


def _compiled() -> Any:
    global _kernel
    if _kernel is None:
        import numba

        kernel = numba.njit(cache=True, nogil=True, fastmath=True, boundscheck=False)(_compose_py)
        # Compiled (or loaded from numba's cache) now, not on the first frame.
        one = np.zeros(1, np.float32)
        kernel(
            one, one, np.zeros(1, np.uint64), np.zeros(_LEVELS, np.float32), np.zeros(1, np.uint8)
        )
        _kernel = kernel
    return _kernel


class GaussianNoise:
    """Seeded per-pixel noise of standard deviation ``std`` [grey levels]."""

    def __init__(self, std: float, seed: int) -> None:
        self.std = float(std)
        self._rng = np.random.default_rng(seed)
        q = (np.arange(_LEVELS, dtype=np.float64) + 0.5) / _LEVELS
        self._table = (self.std * ndtri(q)).astype(np.float32)
        self._kernel = _compiled()

    def compose(
        self, a: NDArray[np.float32], b: NDArray[np.float32] | None = None
    ) -> NDArray[np.uint8]:
        """``a + b`` plus noise, rounded and saturated to uint8; one draw per pixel."""
        a = np.ascontiguousarray(a, dtype=np.float32)
        b = np.zeros_like(a) if b is None else np.ascontiguousarray(b, dtype=np.float32)
        out = np.empty(a.shape, np.uint8)
        raw = self._rng.bit_generator.random_raw((a.size + 3) // 4)
        self._kernel(a.reshape(-1), b.reshape(-1), raw, self._table, out.reshape(-1))
        return out
