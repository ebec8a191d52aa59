"""The batch evaluator compiled to machine code with numba: the same inference as
``Engine._defuzz_one`` (scikit-fuzzy's way, cut points merged into the output universe), one row
at a time, for centroid defuzzification with any AND, OR, implication and aggregation.

NumPy spends most of a batch call on temporaries: about 6 us per row here, 160k rows per second.
Row by row in compiled code the same arithmetic takes well under a microsecond. The kernel
reads the arrays ``Engine`` already precomputed (input tables, clause columns, rule groups,
output samples and slopes); the result agrees with the NumPy path to rounding (tested).
"""

from __future__ import annotations

from collections.abc import Callable
from types import ModuleType
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from agv_fuzzy.engine import Engine

MIN_FIRING = 1e-9  # a rule firing below this counts as not firing, here and in Engine


def _numba() -> ModuleType | None:
    """numba, imported on first use: it costs about 50 MB, which a node that never runs a batch
    should not pay."""
    try:
        import numba
    except ImportError:  # the NumPy path stays available
        return None
    return numba


__all__ = ['CompiledBatch', 'available']

_TINY = float(np.nextafter(0.0, 1.0))
_EPS = float(np.finfo(float).eps)


def available() -> bool:
    import importlib.util

    return importlib.util.find_spec('numba') is not None


def _pad(arrays: list[np.ndarray], fill: float | int, dtype: type) -> np.ndarray:
    shape = [len(arrays)] + [max(a.shape[k] for a in arrays) for k in range(arrays[0].ndim)]
    out: np.ndarray = np.full(shape, fill, dtype=dtype)
    for i, a in enumerate(arrays):
        where: tuple[int | slice, ...] = (i, *tuple(slice(0, n) for n in a.shape))
        out[where] = a
    return out


class CompiledBatch:
    """Flat arrays of an Engine for the kernel; call with rows of inputs."""

    def __init__(self, engine: Engine) -> None:
        global _batch
        if _batch is None:
            numba = _numba()
            if numba is None:
                msg = 'numba is not installed'
                raise RuntimeError(msg)
            _batch = numba.njit(cache=True, nogil=True, fastmath=True, boundscheck=False)(_batch_py)
        self._kernel: Callable[..., None] = _batch
        e = engine
        self.in_x = _pad([t[0] for t in e._in_tables], np.inf, np.float64)  # (I, N)
        self.in_n = np.array([len(t[0]) for t in e._in_tables], dtype=np.int64)
        self.in_tab = _pad([t[1] for t in e._in_tables], 0.0, np.float64)  # (I, N, S)
        self.in_slope = _pad([t[2] for t in e._in_tables], 0.0, np.float64)  # (I, N-1, S)
        self.in_col = np.cumsum([0] + [t[1].shape[1] for t in e._in_tables[:-1]]).astype(np.int64)
        self.in_s = np.array([t[1].shape[1] for t in e._in_tables], dtype=np.int64)
        self.ncols = int(e._ncols)
        self.lo, self.hi = e._lo.astype(np.float64), e._hi.astype(np.float64)
        self.clauses = e._clauses.astype(np.int64)
        self.is_and = e._is_and.astype(np.bool_)
        self.weight = e._weight.astype(np.float64)
        self.flags = np.array([e._and_prod, e._or_probor, e._imp_min, e._agg_max], dtype=np.bool_)
        outs = e._outputs
        self.o_x = _pad([o.x for o in outs], np.inf, np.float64)  # (O, N)
        self.o_n = np.array([len(o.x) for o in outs], dtype=np.int64)
        self.o_fs = _pad([o.fs for o in outs], 0.0, np.float64)  # (O, J, N)
        self.o_slope = _pad([o.slope for o in outs], 0.0, np.float64)  # (O, J, N-1)
        self.o_nsets = np.array([len(o.fs) for o in outs], dtype=np.int64)
        self.o_segsets = _pad([o.seg_sets for o in outs], -1, np.int64)  # (O, N-1, P)
        # How many of each interval's entries are real sets (the rest is Engine's padding).
        self.o_segcount = _pad(
            [(o.seg_sets < len(o.fs)).sum(axis=1) for o in outs], 0, np.int64
        )  # (O, N-1)
        jmax = int(self.o_nsets.max())
        self.o_perm = _pad(
            [o.perm if o.has_rules else np.zeros(0, np.intp) for o in outs]
            or [np.zeros(0, np.intp)],
            -1,
            np.int64,
        )
        starts = []
        for o in outs:
            s = np.full(jmax + 1, len(o.perm), dtype=np.int64)
            s[: len(o.starts)] = o.starts
            starts.append(s)
        self.o_starts = np.stack(starts)  # (O, J+1): rule group bounds in perm
        self.o_has = np.array([o.has_rules for o in outs], dtype=np.bool_)
        self.o_support = _pad(
            [np.array(o.support, dtype=np.int64).reshape(-1, 2) for o in outs], 0, np.int64
        )
        self.fallback = e._fallback.astype(np.float64)
        # Monotone runs of each implied set (Engine precomputed them): one cut point per run at
        # most, found by bisection instead of a scan.
        runs = [
            [
                (j, a, a + n - 1, up)
                for j, a, n, up in zip(o.run_set, o.run_first, o.run_len, o.run_rising, strict=True)
            ]
            for o in outs
        ]
        rmax = max(1, max(sum(1 for r in rs if r[0] == j) for rs in runs for j in range(jmax)))
        self.o_runs = np.zeros((len(outs), jmax, rmax, 3), dtype=np.int64)  # first, last, rising
        self.o_nruns = np.zeros((len(outs), jmax), dtype=np.int64)
        for oi, rs in enumerate(runs):
            for j, a, b, up in rs:
                k = self.o_nruns[oi, j]
                self.o_runs[oi, j, k] = (a, b, int(up))
                self.o_nruns[oi, j] = k + 1
        # Cut points at level zero (the supports' edges) do not depend on the input.
        zc = []
        for o in outs:
            per_set = []
            for f in o.fs:
                i = np.flatnonzero(np.diff(f >= _TINY))
                per_set.append(o.x[i] + (0.0 - f[i]) * (o.x[i + 1] - o.x[i]) / (f[i + 1] - f[i]))
            zc.append(per_set)
        zmax = max(1, max(len(c) for per_set in zc for c in per_set))
        self.o_zc = np.full((len(outs), jmax, zmax), np.nan)
        self.o_nzc = np.zeros((len(outs), jmax), dtype=np.int64)
        for oi, per_set in enumerate(zc):
            for j, c in enumerate(per_set):
                self.o_zc[oi, j, : len(c)] = c
                self.o_nzc[oi, j] = len(c)

    def __call__(self, a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        outs = np.empty((len(a), len(self.o_n)))
        fired = np.empty((len(a), len(self.o_n)), dtype=np.bool_)
        self._kernel(
            np.ascontiguousarray(a, dtype=np.float64),
            self.in_x,
            self.in_n,
            self.in_tab,
            self.in_slope,
            self.in_col,
            self.in_s,
            self.ncols,
            self.lo,
            self.hi,
            self.clauses,
            self.is_and,
            self.weight,
            self.flags,
            self.o_x,
            self.o_n,
            self.o_fs,
            self.o_slope,
            self.o_nsets,
            self.o_segsets,
            self.o_segcount,
            self.o_perm,
            self.o_starts,
            self.o_has,
            self.o_support,
            self.o_zc,
            self.o_nzc,
            self.o_runs,
            self.o_nruns,
            self.fallback,
            MIN_FIRING,
            outs,
            fired,
        )
        return outs, fired


def _batch_py(
    a,
    in_x,
    in_n,
    in_tab,
    in_slope,
    in_col,
    in_s,
    ncols,
    lo,
    hi,
    clauses,
    is_and,
    weight,
    flags,
    o_x,
    o_n,
    o_fs,
    o_slope,
    o_nsets,
    o_segsets,
    o_segcount,
    o_perm,
    o_starts,
    o_has,
    o_support,
    o_zc,
    o_nzc,
    o_runs,
    o_nruns,
    fallback,
    min_firing,
    outs,
    fired,
):
    and_prod, or_probor, imp_min, agg_max = flags[0], flags[1], flags[2], flags[3]
    rows, n_in = a.shape
    n_rules, width = clauses.shape
    mu = np.empty(2 * ncols + 2)
    fire = np.empty(n_rules)
    jmax = o_fs.shape[1]
    nmax = o_x.shape[1]
    levels = np.empty(jmax)
    q = np.empty(jmax * (nmax + o_zc.shape[2]))
    for r in range(rows):
        # Input memberships by numpy.interp on each set's samples (skfuzzy clips to bounds).
        for i in range(n_in):
            xi = min(max(a[r, i], lo[i]), hi[i])
            n = in_n[i]
            lo_k = 0  # numpy's searchsorted(side='right') - 1, by hand: no view per row
            hi_k = n
            while lo_k < hi_k:
                mid = (lo_k + hi_k) // 2
                if in_x[i, mid] <= xi:
                    lo_k = mid + 1
                else:
                    hi_k = mid
            k = min(max(lo_k - 1, 0), n - 2)
            d = xi - in_x[i, k]
            for s in range(in_s[i]):
                mu[in_col[i] + s] = in_slope[i, k, s] * d + in_tab[i, k, s]
        for c in range(ncols):
            mu[ncols + c] = 1.0 - mu[c]
        mu[2 * ncols] = 1.0
        mu[2 * ncols + 1] = 0.0
        for ru in range(n_rules):
            if is_and[ru]:
                f = 1.0
                for w in range(width):
                    v = mu[clauses[ru, w]]
                    f = f * v if and_prod else min(f, v)
            else:
                f = 0.0
                for w in range(width):
                    v = mu[clauses[ru, w]]
                    f = f + v - f * v if or_probor else max(f, v)
            f = f * weight[ru]
            fire[ru] = f if f >= min_firing else 0.0  # engine.MIN_FIRING
        for o in range(o_n.shape[0]):
            nj = o_nsets[o]
            n = o_n[o]
            x = o_x[o]
            if not o_has[o]:
                outs[r, o] = fallback[o]
                fired[r, o] = False
                continue
            for j in range(nj):
                acc = 0.0
                for p in range(o_starts[o, j], o_starts[o, j + 1]):
                    v = fire[o_perm[o, p]]
                    acc = max(acc, v) if agg_max else acc + v
                levels[j] = acc
            # Only the supports of the sets that fired can carry membership: walk just that span.
            g0 = n
            g1 = -1
            for j in range(nj):
                if levels[j] > 0.0:
                    g0 = min(g0, o_support[o, j, 0] - 1)
                    g1 = max(g1, o_support[o, j, 1])
            if g1 < 0:
                outs[r, o] = fallback[o]
                fired[r, o] = False
                continue
            g0 = max(g0, 0)
            g1 = min(g1, n - 1)
            # Cut points of every implied set at its level (scikit-fuzzy's upsampling).
            m = 0
            for j in range(nj):
                if not imp_min:
                    break
                if levels[j] > 0.0:
                    thr = levels[j]
                    for ru in range(o_nruns[o, j]):
                        lo_k = o_runs[o, j, ru, 0]
                        hi_k = o_runs[o, j, ru, 1]
                        rising = o_runs[o, j, ru, 2] == 1
                        # First point of the run on the other side of thr (bisection).
                        a_k = lo_k
                        b_k = hi_k + 1
                        while a_k < b_k:
                            mid = (a_k + b_k) // 2
                            if (o_fs[o, j, mid] >= thr) == rising:
                                b_k = mid
                            else:
                                a_k = mid + 1
                        if lo_k < a_k <= hi_k:
                            i = a_k - 1
                            f0 = o_fs[o, j, i]
                            f1 = o_fs[o, j, i + 1]
                            q[m] = x[i] + (thr - f0) * (x[i + 1] - x[i]) / (f1 - f0)
                            m += 1
                else:
                    for z in range(o_nzc[o, j]):
                        c = o_zc[o, j, z]
                        if x[g0] < c < x[g1]:
                            q[m] = c
                            m += 1
            for u in range(1, m):  # insertion sort: a handful of points
                v = q[u]
                w = u - 1
                while w >= 0 and q[w] > v:
                    q[w + 1] = q[w]
                    w -= 1
                q[w + 1] = v
            # Walk the union of samples and cut points in order; trapezoid area and moment.
            area = 0.0
            moment = 0.0
            ysum = 0.0
            px = 0.0
            py = 0.0
            have = False
            gi = g0
            qi = 0
            while gi <= g1 or qi < m:
                if qi < m and (gi > g1 or q[qi] < x[gi]):
                    p = q[qi]
                    qi += 1
                else:
                    p = x[gi]
                    gi += 1
                if have and p == px:
                    continue  # union: each abscissa once
                # A sample x[gi - 1] or a cut point after it: numpy.interp's interval.
                seg = min(max(gi - 1, 0), n - 2)
                y = 0.0
                dp = p - x[seg]
                for t in range(o_segcount[o, seg]):
                    j = o_segsets[o, seg, t]
                    if levels[j] == 0.0:
                        continue  # a set at level zero adds nothing
                    mf = o_slope[o, j, seg] * dp + o_fs[o, j, seg]
                    v = min(levels[j], mf) if imp_min else levels[j] * mf
                    y = max(y, v) if agg_max else y + v
                if have:
                    h = p - px
                    area += h * (py + y)
                    moment += h * (px * (2.0 * py + y) + p * (py + 2.0 * y))
                ysum += y
                px = p
                py = y
                have = True
            if ysum > 0.0:
                area = area / 2.0
                outs[r, o] = (moment / 6.0) / max(area, _EPS)
                fired[r, o] = True
            else:
                outs[r, o] = fallback[o]
                fired[r, o] = False


_batch: Callable[..., None] | None = None  # _batch_py compiled, on first use
