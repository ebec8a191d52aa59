"""Exact anti-aliased polygon coverage: the fraction of each pixel's area inside a set of polygons.

OpenCV's ``fillPoly(..., LINE_AA)`` draws an anti-aliased outline around the fill, so a polygon
comes out about a pixel wider and half a pixel off-centre (a 10 x 10 px square covers 128 px² with
its centroid 0.28 px high): for a line tracker that measures centroids, a bias. This is the signed
area accumulation of font-rs (R. Levien, 2016): every edge adds, to the cells it crosses, the
area between it and the cell's right border, signed by direction; a running sum along each row
then gives the winding coverage of every pixel, exact for straight edges. Cost grows with the
outline's length, not with the area filled. Pixel (u, v) is centred on integer (u, v), as in the
camera model. Compiled with numba.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ['Coverage']

_kernels: Any = None


def _edge_py(
    acc: Any, span: Any, w: int, h: int, x0: float, y0: float, x1: float, y1: float
) -> None:
    """Accumulate one edge into ``acc`` (h, w + 2), widening each row's ``span`` (h, 2) of
    touched cells; coordinates with pixel j over [j, j + 1)."""
    if y0 == y1:
        return
    d = 1.0
    if y0 > y1:
        d = -1.0
        x0, y0, x1, y1 = x1, y1, x0, y0
    dxdy = (x1 - x0) / (y1 - y0)
    x = x0
    if y0 < 0.0:
        x -= y0 * dxdy
        y0 = 0.0
    y1 = min(y1, float(h))
    if y0 >= y1:
        return
    for yi in range(math.floor(y0), math.ceil(y1)):
        dy = min(yi + 1.0, y1) - max(float(yi), y0)
        xnext = x + dxdy * dy
        dd = dy * d
        # Left of the image is left of every pixel; right of it, right of every pixel.
        xa = min(max(min(x, xnext), 0.0), w + 0.5)
        xb = min(max(max(x, xnext), 0.0), w + 0.5)
        ia = math.floor(xa)
        ib = math.ceil(xb)
        row = acc[yi]
        span[yi, 0] = min(span[yi, 0], ia)
        span[yi, 1] = max(span[yi, 1], ib)
        if ib <= ia + 1:
            xm = 0.5 * (xa + xb) - ia
            row[ia] += dd - dd * xm
            row[ia + 1] += dd * xm
        else:
            s = 1.0 / (xb - xa)
            xaf = xa - ia
            a0 = 0.5 * s * (1.0 - xaf) ** 2
            xbf = xb - ib + 1.0
            am = 0.5 * s * xbf * xbf
            row[ia] += dd * a0
            if ib == ia + 2:
                row[ia + 1] += dd * (1.0 - a0 - am)
            else:
                a1 = s * (1.5 - xaf)
                row[ia + 1] += dd * (a1 - a0)
                for xi in range(ia + 2, ib - 1):
                    row[xi] += dd * s
                a2 = a1 + (ib - ia - 3) * s
                row[ib - 1] += dd * (1.0 - a2 - am)
            row[ib] += dd * am
        x = xnext


def _fill_py(acc: Any, span: Any, pts: Any, starts: Any, gain: Any, out: Any) -> None:
    """Polygons (``pts`` (N, 2) pixel coordinates, polygon k from starts[k] to starts[k + 1])
    into ``out = gain * coverage`` where they touch; ``acc`` and ``span`` are left reset."""
    h, w = out.shape
    for k in range(starts.size - 1):
        a, b = starts[k], starts[k + 1]
        for i in range(a, b):
            j = i + 1 if i + 1 < b else a
            _edge(
                acc,
                span,
                w,
                h,
                pts[i, 0] + 0.5,
                pts[i, 1] + 0.5,
                pts[j, 0] + 0.5,
                pts[j, 1] + 0.5,
            )
    for y in range(h):
        x0, x1 = span[y, 0], span[y, 1]
        if x1 < x0:
            continue
        run = 0.0
        row = acc[y]
        for x in range(x0, x1 + 1):
            run += row[x]
            row[x] = 0.0
            if x < w:
                c = abs(run)
                out[y, x] = gain[y, x] * (c if c < 1.0 else 1.0)
        span[y, 0] = w + 2
        span[y, 1] = -1


def _compiled() -> Any:
    global _kernels, _edge
    if _kernels is None:
        import numba

        jit = numba.njit(cache=True, nogil=True, fastmath=True, boundscheck=False)
        _edge = jit(_edge_py)
        fill = jit(_fill_py)
        # Compiled (or loaded from numba's cache) now, not on the first frame.
        span = np.array([[3, -1]], np.int64)
        tri = np.array([[0.0, 0.0], [0.5, 0.0], [0.0, 0.5]])
        fill(
            np.zeros((1, 3)),
            span,
            tri,
            np.array([0, 3]),
            np.ones((1, 1), np.float32),
            np.zeros((1, 1), np.float32),
        )
        _kernels = fill
    return _kernels


_edge: Any = _edge_py


class Coverage:
    """Coverage of polygons in an image of ``shape`` (height, width)."""

    def __init__(self, shape: tuple[int, int]) -> None:
        h, w = shape
        self._acc = np.zeros((h, w + 2), np.float64)
        self._span = np.empty((h, 2), np.int64)
        self._span[:, 0], self._span[:, 1] = w + 2, -1
        self._fill = _compiled()

    def fill(
        self,
        polygons: list[NDArray[np.float64]],
        gain: NDArray[np.float32],
        out: NDArray[np.float32],
    ) -> tuple[slice, slice]:
        """``out = gain * coverage`` where the polygons reach; returns the (rows, columns)
        bounding that region: ``out`` must be zero outside it for the whole image to be right."""
        h, w = out.shape
        if not polygons:
            return slice(0, 0), slice(0, 0)
        pts = np.ascontiguousarray(np.concatenate(polygons), dtype=np.float64)
        starts = np.cumsum([0] + [len(p) for p in polygons]).astype(np.int64)
        self._fill(self._acc, self._span, pts, starts, gain, out)
        lo = np.clip(np.floor(pts.min(axis=0) + 0.5), 0, [w, h]).astype(int)
        hi = np.clip(np.ceil(pts.max(axis=0) + 0.5) + 1, lo, [w, h]).astype(int)
        return slice(lo[1], hi[1]), slice(lo[0], hi[0])
