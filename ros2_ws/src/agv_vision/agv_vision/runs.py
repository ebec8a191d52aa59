"""Row runs of a window's line pixels, grouped into blobs: the tracker's inner loop, compiled.

A window's line pixels (its top-hat over the threshold) are read row by row as runs. A run as wide
as the line at its column (``expected`` px, within ``lo``..``hi`` times) is a candidate; glare or a
streak touching the line makes a run too wide and the row says nothing. A row takes the candidate
nearest the predicted column, or, without a prediction, only a candidate it has alone. Rows whose
runs continue each other (at most two rows apart, centres within half a run width or 3 px) form a
blob. Per pixel this is a few comparisons; as NumPy array operations on 160 x 40 windows it cost
0.35 ms of Python per window, so it is compiled with numba (``cache=True``), like the simulator's
coverage kernel; the same function runs uncompiled where numba is missing.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from agv_common.kernels import Kernel

__all__ = ['BLOB_FIELDS', 'blobs', 'compile_kernel']

# Columns of the array ``blobs`` returns, one row per blob.
BLOB_FIELDS = ('u', 'v', 'area', 'rows', 'touches_left', 'touches_right')


def _blobs_py(
    hat: Any, t: float, expected: Any, lo: float, hi: float, pred: float, out: Any
) -> int:
    """Fill ``out`` (h, 6) with the blobs of ``hat`` (h, w) above ``t``; return their count.
    ``pred`` is the predicted column in the window, NaN for none."""
    h, w = hat.shape
    has_pred = not math.isnan(pred)
    n = 0
    prev_r = -10
    prev_c = 0.0
    for r in range(h):
        best_s = -1
        best_e = -1
        best_d = 1e30
        count = 0
        c = 0
        while c < w:
            if hat[r, c] <= t:
                c += 1
                continue
            s = c
            while c < w and hat[r, c] > t:
                c += 1
            run = c - s
            mid = 0.5 * (s + c - 1)
            ew = expected[int(mid)]
            if lo * ew <= run <= hi * ew:
                count += 1
                d = abs(mid - pred) if has_pred else 0.0
                if d < best_d:
                    best_d = d
                    best_s = s
                    best_e = c
        if best_s < 0 or (not has_pred and count != 1):
            continue
        run = best_e - best_s
        mid = 0.5 * (best_s + best_e - 1)
        if n == 0 or r - prev_r > 2 or abs(mid - prev_c) > max(3.0, 0.5 * run):
            k = n
            n += 1
            for j in range(6):
                out[k, j] = 0.0
        k = n - 1
        out[k, 0] += mid * run
        out[k, 1] += r * run
        out[k, 2] += run
        out[k, 3] += 1.0
        if best_s == 0:
            out[k, 4] = 1.0
        if best_e == w:
            out[k, 5] = 1.0
        prev_r = r
        prev_c = mid
    for k in range(n):
        out[k, 0] /= out[k, 2]
        out[k, 1] /= out[k, 2]
    return n


_BLOBS = Kernel(
    _blobs_py, np.zeros((2, 2), np.uint8), 1.0, np.ones(2), 0.5, 2.0, math.nan, np.zeros((2, 6))
)


def compile_kernel() -> None:
    """Compile (or load from numba's cache) the kernel, so no frame waits for it."""
    _BLOBS.compile()


def blobs(
    hat: NDArray[np.uint8],
    t: float,
    expected: NDArray[np.float64],
    lo: float,
    hi: float,
    pred: float | None,
) -> NDArray[np.float64]:
    """Blobs (N, 6) of a window's top-hat above ``t``, columns ``BLOB_FIELDS``, in the window's
    coordinates; ``expected`` is the line's width [px] at each of its columns."""
    out = np.empty((hat.shape[0], 6))
    n = _BLOBS(hat, float(t), expected, lo, hi, math.nan if pred is None else pred, out)
    return out[:n]
