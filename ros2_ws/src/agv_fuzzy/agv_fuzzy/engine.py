"""Compiled Mamdani inference engine, vectorised over a batch of inputs.

The rule base is compiled once into index arrays (which membership column each rule clause
reads, which rules feed each output set) so that one evaluation is a few dozen NumPy operations
and a batch of a million is the same operations on longer arrays. Membership functions are
sampled on the universes with scikit-fuzzy's own functions and evaluated as ``skfuzzy.control``
does (linear interpolation of the samples, inputs clipped to the universe), so results agree
with ``ControlSystemSimulation`` to rounding.

Defuzzification follows scikit-fuzzy's construction: the aggregated output is the piecewise-linear
function through the universe samples plus the points where each set's activation level cuts its
membership function. For the centroid we never build or sort that merged grid: the integral over
the universe samples is a fixed dot product, and each cut point adds the exact area and moment of
the triangle it raises over its chord (points sorted per row, so a second cut in the same sample
interval is inserted against the first). Other methods merge and sort the points per row.

Unlike the reference there is no state between calls (safe from several threads), NaN, infinite
and missing inputs raise ``InputError`` (an infinite input would otherwise be clipped to the edge
of its universe and drive the output as if it were a measurement), and an output with no firing
rule gets its declared fallback and is reported as not fired instead of going missing. A rule
firing below ``MIN_FIRING`` counts as not firing: the centroid of a set raised by 1e-16 is the
rounding error of nothing, not a decision.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable, Mapping
from concurrent.futures import ThreadPoolExecutor
from typing import NamedTuple

import numpy as np

from agv_fuzzy import kernel
from agv_fuzzy.errors import InputError
from agv_fuzzy.rulebase import RuleBase, Variable, check_rulebase

__all__ = ['MIN_FIRING', 'BatchResult', 'Engine', 'Evaluation']

MIN_FIRING = kernel.MIN_FIRING  # a rule firing below this counts as not firing

_TINY = np.nextafter(0.0, 1.0)  # turns skfuzzy's `mf > 0` zero-level test into `mf >= thr`
_EPS = np.finfo(float).eps
_CHUNK = 4096  # rows per vectorised pass: keeps temporaries in cache
_DENSE_ROWS = 64


class Evaluation(NamedTuple):
    """One evaluation: crisp outputs, and which outputs had at least one rule firing."""

    outputs: dict[str, float]
    fired: dict[str, bool]

    @property
    def all_fired(self) -> bool:
        return all(self.fired.values())


class BatchResult(NamedTuple):
    """Outputs (rows x outputs, in ``Engine.output_names`` order) and the fired mask alike."""

    outputs: np.ndarray
    fired: np.ndarray


class _Output:
    """Everything precomputed for defuzzifying one output variable."""

    def __init__(self, var: Variable, set_terms: list[int], set_rules: list[list[int]]) -> None:
        self.var = var
        self.x = var.universe
        self.mf = np.stack([mf.sample(self.x) for mf in var.sets.values()])  # (terms, N)
        self.set_terms = np.asarray(set_terms, dtype=np.intp)  # implied set -> term row
        self.fs = self.mf[self.set_terms]  # (J, N) membership of each implied set
        nsets = len(self.fs)
        order = [(j, r) for j, rules in enumerate(set_rules) for r in rules]
        self.perm = np.array([r for _, r in order], dtype=np.intp)  # rules grouped by set
        self.starts = np.array(
            [sum(len(r) for r in set_rules[:j]) for j in range(nsets)], dtype=np.intp
        )
        self.has_rules = len(self.perm) > 0
        nz = self.fs > 0.0
        self.support = [
            (int(np.argmax(row)), len(row) - int(np.argmax(row[::-1]))) for row in nz
        ]  # [first, last + 1) of each set's nonzero samples
        dx = np.diff(self.x)
        self.slope = np.diff(self.fs, axis=1) / dx  # (J, N-1), numpy.interp's slope
        # Per sample interval, the sets non-zero at either end (padded with a zero set J).
        live = nz[:, :-1] | nz[:, 1:]  # (J, N-1)
        width = max(1, int(live.sum(axis=0).max()))
        self.seg_sets = np.full((len(dx), width), nsets, dtype=np.intp)
        for i in range(len(dx)):
            js = np.flatnonzero(live[:, i])
            self.seg_sets[i, : len(js)] = js
        self.fs_pad = np.vstack([self.fs, np.zeros(len(self.x))])
        self.slope_pad = np.vstack([self.slope, np.zeros(len(dx))])
        x0, x1 = self.x[:-1], self.x[1:]
        self.w_area = np.zeros_like(self.x)
        self.w_area[:-1] += dx / 2.0
        self.w_area[1:] += dx / 2.0
        self.w_moment = np.zeros_like(self.x)
        self.w_moment[:-1] += dx * (2.0 * x0 + x1) / 6.0
        self.w_moment[1:] += dx * (x0 + 2.0 * x1) / 6.0
        self._runs()
        self._tables()

    def _tables(self) -> None:
        """Area and moment over the samples as sums of 1-D piecewise-linear functions of levels.

        Where at most two sets are non-zero at any sample, max(m_a, m_b) = m_a + m_b -
        min(m_a, m_b) with m = min(level, mf); summed over the samples, each term is piecewise
        linear in one level (or in min of two) with knots at the membership values, so it is
        tabulated once and read with np.interp, exactly. Otherwise ``grid_sets`` stays None.
        """
        nz = self.fs > 0.0
        self.grid_sets: np.ndarray | None = None
        self.solo: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        self.pairs: list[tuple[int, int, np.ndarray, np.ndarray, np.ndarray]] = []
        if nz.sum(axis=0).max() > 2:
            return

        def table(c: np.ndarray, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            knots = np.unique(np.concatenate([[0.0, 1.0], c[mask]]))
            clipped = np.minimum(knots[:, None], np.where(mask, c, 0.0)[None, :])
            return knots, clipped @ self.w_area, clipped @ self.w_moment

        nsets, npts = self.fs.shape
        self.solo = [table(self.fs[j], nz[j]) for j in range(nsets)]
        for a in range(nsets):
            for b in range(a + 1, nsets):
                both = nz[a] & nz[b]
                if both.any():
                    self.pairs.append((a, b, *table(np.minimum(self.fs[a], self.fs[b]), both)))
        gs = np.full((npts, 2), nsets, dtype=np.intp)
        for i in range(npts):
            js = np.flatnonzero(nz[:, i])
            gs[i, : len(js)] = js
        self.grid_sets = gs

    def _runs(self) -> None:
        """Monotone runs of every implied set's samples: each run holds at most one cut point."""
        runs: list[tuple[int, int, int, bool]] = []  # (set, first point, last point, rising)
        for j, f in enumerate(self.fs):
            d = np.diff(f)
            start, sign = 0, 0
            for i, di in enumerate(d):
                s = int(np.sign(di))
                if s and sign and s != sign:
                    runs.append((j, start, i, sign > 0))
                    start = i
                if s:
                    sign = s
            runs.append((j, start, len(f) - 1, sign >= 0))
        self.run_set = np.array([r[0] for r in runs], dtype=np.intp)
        self.run_first = np.array([r[1] for r in runs], dtype=np.intp)
        self.run_len = np.array([r[2] - r[1] + 1 for r in runs], dtype=np.intp)
        self.run_rising = np.array([r[3] for r in runs], dtype=bool)
        # Each run's samples in ascending order, all runs end to end: one comparison counts them.
        vals = [
            self.fs[j, a : b + 1] if up else self.fs[j, a : b + 1][::-1] for j, a, b, up in runs
        ]
        self.run_vals = vals
        self.flat_vals = np.concatenate(vals)
        self.flat_run = np.concatenate([np.full(len(v), r) for r, v in enumerate(vals)])
        self.run_starts = np.cumsum([0] + [len(v) for v in vals[:-1]]).astype(np.intp)


class Engine:
    """A compiled rule base; ``evaluate`` for one input, ``evaluate_batch`` for many."""

    def __init__(self, rulebase: RuleBase, compiled: bool = True) -> None:
        self.rulebase = check_rulebase(rulebase)
        rb = rulebase
        o = rb.options
        self.input_names = tuple(v.name for v in rb.inputs)
        self.output_names = tuple(v.name for v in rb.outputs)
        self._imp_min = o.implication == 'min'
        self._agg_max = o.aggregation == 'max'
        self._defuzz = o.defuzzification
        # Membership columns: every (input, set), then their complements, then 1 and 0.
        self._in_tables: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        col: dict[tuple[str, str], int] = {}
        for v in rb.inputs:
            x = v.universe
            tab = np.stack([mf.sample(x) for mf in v.sets.values()], axis=1)  # (N, sets)
            self._in_tables.append((x, tab, np.diff(tab, axis=0) / np.diff(x)[:, None]))
            for t in v.sets:
                col[(v.name, t)] = len(col)
        n = len(col)
        self._ncols = n
        one, zero = 2 * n, 2 * n + 1
        width = max(len(r.antecedent) for r in rb.rules)
        self._clauses = np.empty((len(rb.rules), width), dtype=np.intp)
        for i, r in enumerate(rb.rules):
            cols = [col[(c.variable, c.term)] + (n if c.negated else 0) for c in r.antecedent]
            pad = one if r.connective == 'and' else zero
            self._clauses[i] = cols + [pad] * (width - len(cols))
        self._is_and = np.array([r.connective == 'and' for r in rb.rules])
        self._weight = np.array([r.weight for r in rb.rules])
        self._and_prod = o.and_method == 'prod'
        self._or_probor = o.or_method == 'probor'
        self._lo = np.array([v.lo for v in rb.inputs])
        self._hi = np.array([v.hi for v in rb.inputs])
        self._fallback = np.array([v.fallback_value for v in rb.outputs])
        self._outputs: list[_Output] = []
        for v in rb.outputs:
            terms = list(v.sets)
            set_terms: list[int] = []
            set_rules: list[list[int]] = []
            for ri, r in enumerate(rb.rules):
                for var, term in r.consequent:
                    if var != v.name:
                        continue
                    k = terms.index(term)
                    if self._agg_max and k in set_terms:
                        set_rules[set_terms.index(k)].append(ri)
                    else:  # sum aggregation: every rule conclusion is its own implied set
                        set_terms.append(k)
                        set_rules.append([ri])
            if not set_terms:  # an output no rule concludes: always the fallback
                set_terms, set_rules = [0], [[]]
            self._outputs.append(_Output(v, set_terms, set_rules))
        # Evaluation runs compiled (numba) for centroid defuzzification, NumPy otherwise: one
        # row through the kernel takes about 9 us, through NumPy's temporaries about 110 us.
        # Built on the first call, so constructing an engine never loads numba.
        self._want_compiled = compiled and self._defuzz == 'centroid' and kernel.available()
        self._compiled_batch: kernel.CompiledBatch | None = None
        self._compile_lock = threading.Lock()

    # ------------------------------------------------------------------ public

    def bounds(self, name: str) -> tuple[float, float]:
        """The universe of input ``name``: (low, high)."""
        i = self.input_names.index(name)
        return float(self._lo[i]), float(self._hi[i])

    def evaluate(self, inputs: Mapping[str, float]) -> Evaluation:
        """Evaluate one input; raises InputError for a missing, unknown, NaN or infinite input."""
        unknown = set(inputs) - set(self.input_names)
        if unknown:
            msg = f'unknown inputs {sorted(unknown)} (expected {list(self.input_names)})'
            raise InputError(msg)
        row = []
        for name in self.input_names:
            if name not in inputs:
                msg = f'missing input {name!r}'
                raise InputError(msg)
            value = float(inputs[name])
            if not math.isfinite(value):
                msg = f'input {name!r} is {value} (inputs must be finite)'
                raise InputError(msg)
            row.append(value)
        a = np.array([row])
        compiled = self._compiled
        if compiled is not None:
            outs, oks = compiled(a)
            names = self.output_names
            return Evaluation(
                {n: float(outs[0, i]) for i, n in enumerate(names)},
                {n: bool(oks[0, i]) for i, n in enumerate(names)},
            )
        fire = self._firing(a)[0]
        outputs: dict[str, float] = {}
        fired: dict[str, bool] = {}
        for i, o in enumerate(self._outputs):
            if o.has_rules:
                red = np.maximum if self._agg_max else np.add
                levels = red.reduceat(fire[o.perm], o.starts)
            else:
                levels = np.zeros(1)
            value, ok = self._defuzz_one(o, levels)
            outputs[o.var.name] = value if ok else float(self._fallback[i])
            fired[o.var.name] = ok
        return Evaluation(outputs, fired)

    @property
    def _compiled(self) -> kernel.CompiledBatch | None:
        if self._want_compiled and self._compiled_batch is None:
            with self._compile_lock:
                if self._compiled_batch is None:
                    self._compiled_batch = kernel.CompiledBatch(self)
        return self._compiled_batch

    def evaluate_batch(self, x: np.ndarray, workers: int = 1) -> BatchResult:
        """Evaluate rows of inputs (columns in ``input_names`` order); NaN or inf raises
        InputError.

        ``workers`` > 1 spreads chunks over threads (NumPy releases the GIL; the engine has no
        state, so this is safe).
        """
        a = np.asarray(x, dtype=float)
        if a.ndim != 2 or a.shape[1] != len(self.input_names):
            msg = f'expected an array of shape (rows, {len(self.input_names)}), got {a.shape}'
            raise InputError(msg)
        bad = ~np.isfinite(a).all(axis=1)
        if bad.any():
            msg = (
                f'{int(bad.sum())} input rows contain NaN or inf (first: row {int(np.argmax(bad))})'
            )
            raise InputError(msg)
        compiled = self._compiled
        if compiled is not None:
            if workers <= 1 or len(a) < 2 * _CHUNK:
                return BatchResult(*compiled(a))
            parts_c = np.array_split(a, workers)
            with ThreadPoolExecutor(max_workers=workers) as pool:  # the kernel drops the GIL
                done = list(pool.map(compiled, parts_c))
            return BatchResult(
                np.concatenate([d[0] for d in done]), np.concatenate([d[1] for d in done])
            )
        if len(a) <= _CHUNK:
            return self._run(a)
        chunks = [a[i : i + _CHUNK] for i in range(0, len(a), _CHUNK)]
        if workers > 1:
            with ThreadPoolExecutor(max_workers=workers) as pool:
                parts = list(pool.map(self._run, chunks))
        else:
            parts = [self._run(c) for c in chunks]
        return BatchResult(
            np.concatenate([p.outputs for p in parts]), np.concatenate([p.fired for p in parts])
        )

    # ------------------------------------------------------------------ inference

    def _firing(self, a: np.ndarray) -> np.ndarray:
        """Rule firing strengths times weights, shape (rows, rules)."""
        rows = len(a)
        a = np.clip(a, self._lo, self._hi)  # skfuzzy clip_to_bounds=True
        mu = np.empty((rows, 2 * self._ncols + 2))
        c = 0
        for i, (x, tab, slope) in enumerate(self._in_tables):
            xi = a[:, i]
            j = np.clip(np.searchsorted(x, xi, side='right') - 1, 0, len(x) - 2)
            mu[:, c : c + tab.shape[1]] = tab[j] + slope[j] * (xi - x[j])[:, None]
            c += tab.shape[1]
        n = self._ncols
        np.subtract(1.0, mu[:, :n], out=mu[:, n : 2 * n])
        mu[:, 2 * n] = 1.0
        mu[:, 2 * n + 1] = 0.0
        cl = self._clauses
        if self._is_and.all() and not self._and_prod:
            fire = mu.take(cl[:, 0], axis=1)
            for k in range(1, cl.shape[1]):
                np.minimum(fire, mu.take(cl[:, k], axis=1), out=fire)
        else:
            g = mu[:, cl]  # (rows, rules, clauses)
            f_and = g.prod(axis=2) if self._and_prod else g.min(axis=2)
            f_or = 1.0 - (1.0 - g).prod(axis=2) if self._or_probor else g.max(axis=2)
            fire = np.where(self._is_and, f_and, f_or)
        fire *= self._weight
        fire[fire < MIN_FIRING] = 0.0
        return fire

    def _run(self, a: np.ndarray) -> BatchResult:
        fire = self._firing(a)
        outs = np.empty((len(a), len(self._outputs)))
        fired = np.empty((len(a), len(self._outputs)), dtype=bool)
        for i, o in enumerate(self._outputs):
            if o.has_rules:
                red = np.maximum if self._agg_max else np.add
                levels = red.reduceat(fire.take(o.perm, axis=1), o.starts, axis=1)
            else:
                levels = np.zeros((len(a), 1))
            value, ok = self._defuzzify(o, levels)
            outs[:, i] = np.where(ok, value, self._fallback[i])
            fired[:, i] = ok
        return BatchResult(outs, fired)

    def _imp(self, levels: np.ndarray, mf: np.ndarray) -> np.ndarray:
        return np.minimum(levels, mf) if self._imp_min else levels * mf

    def _agg(self, v: np.ndarray, axis: int) -> np.ndarray:
        return v.max(axis=axis) if self._agg_max else v.sum(axis=axis)

    def _cuts(
        self, o: _Output, levels: np.ndarray, positive_only: bool = False
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Cut points (rows, runs): position, sample interval index, valid mask.

        A zero level cuts where a set's samples leave zero, which is a sample point (to an ulp);
        ``positive_only`` drops those since they cannot change an area.
        """
        lv = levels[:, o.run_set]  # (rows, runs)
        thr = np.where(lv > 0.0, lv, _TINY)
        if len(lv) <= _DENSE_ROWS:  # few rows: one comparison beats a loop of searches
            below = o.flat_vals < thr[:, o.flat_run]
            m = np.add.reduceat(below, o.run_starts, axis=1, dtype=np.intp)
        else:
            m = np.empty(lv.shape, dtype=np.intp)
            for r, vals in enumerate(o.run_vals):
                m[:, r] = np.searchsorted(vals, thr[:, r], side='left')  # samples below the cut
        length = o.run_len
        valid = (m >= 1) & (m <= length - 1)
        k = np.where(o.run_rising, m, length - m)  # samples left of the crossing
        seg = o.run_first + np.clip(k - 1, 0, np.maximum(length - 2, 0))
        if positive_only:
            valid &= lv > 0.0
        jset = o.run_set
        f0 = o.fs[jset[None, :], seg]
        f1 = o.fs[jset[None, :], seg + 1]
        x0 = o.x[seg]
        with np.errstate(divide='ignore', invalid='ignore'):
            q = x0 + (lv - f0) * (o.x[seg + 1] - x0) / (f1 - f0)
        q = np.where(valid, q, np.inf)
        return q, seg, valid

    def _values_at(
        self, o: _Output, levels: np.ndarray, q: np.ndarray, seg: np.ndarray
    ) -> np.ndarray:
        """Aggregated membership at points ``q`` lying in sample intervals ``seg``."""
        xs = o.x[seg]  # (rows, E)
        idx = o.seg_sets[seg]  # (rows, E, P): only sets alive in that interval
        padded = np.concatenate([levels, np.zeros((len(levels), 1))], axis=1)
        lv = np.take_along_axis(padded, idx.reshape(len(levels), -1), axis=1).reshape(idx.shape)
        s3 = seg[:, :, None]
        dq = np.where(np.isfinite(q), q, xs) - xs
        mf = o.slope_pad[idx, s3] * dq[:, :, None] + o.fs_pad[idx, s3]
        return self._agg(self._imp(lv, mf), axis=2)

    def _defuzz_one(self, o: _Output, levels: np.ndarray) -> tuple[float, bool]:
        """One row the way scikit-fuzzy does it: merge the cut points into the universe."""
        x = o.x
        if self._imp_min:
            thr = np.where(levels > 0.0, levels, _TINY)[:, None]
            js, i = np.nonzero(np.diff(o.fs >= thr, axis=1))
            f0, f1 = o.fs[js, i], o.fs[js, i + 1]
            q = x[i] + (levels[js] - f0) * (x[i + 1] - x[i]) / (f1 - f0)
            xs = np.union1d(x, q)
        else:
            xs = x
        seg = np.clip(np.searchsorted(x, xs, side='right') - 1, 0, len(x) - 2)
        mf = o.slope[:, seg] * (xs - x[seg]) + o.fs[:, seg]  # (J, points)
        ys = self._agg(self._imp(levels[:, None], mf), axis=0)
        if not ys.sum() > 0.0:
            return 0.0, False
        if self._defuzz == 'centroid':
            x1, x2, y1, y2 = xs[:-1], xs[1:], ys[:-1], ys[1:]
            h = x2 - x1
            area = float(np.dot(h, y1 + y2)) / 2.0
            moment = float(np.dot(h, x1 * (2.0 * y1 + y2) + x2 * (y1 + 2.0 * y2))) / 6.0
            return moment / max(area, float(_EPS)), True
        if self._defuzz == 'bisector':
            return float(self._bisector(xs[None, :], ys[None, :])[0]), True
        at_max = xs[ys == ys.max()]
        if self._defuzz == 'mom':
            return float(at_max.mean()), True
        if self._defuzz == 'som':
            return float(at_max.min()), True
        return float(at_max.max()), True

    def _centroid_tables(
        self, o: _Output, levels: np.ndarray, gs: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Max-min centroid without the sampled grid (see ``_Output._tables``)."""
        area = np.zeros(len(levels))
        moment = np.zeros(len(levels))
        for j, (k, ta, tm) in enumerate(o.solo):
            area += np.interp(levels[:, j], k, ta)
            moment += np.interp(levels[:, j], k, tm)
        for a, b, k, ta, tm in o.pairs:
            m = np.minimum(levels[:, a], levels[:, b])
            area -= np.interp(m, k, ta)
            moment -= np.interp(m, k, tm)
        padded = np.concatenate([levels, np.zeros((len(levels), 1))], axis=1)

        def grid_at(idx: np.ndarray) -> np.ndarray:
            sets = gs[idx]  # (rows, E, 2)
            lv = np.take_along_axis(padded, sets.reshape(len(idx), -1), axis=1).reshape(sets.shape)
            return np.minimum(lv, o.fs_pad[sets, idx[:, :, None]]).max(axis=2)

        da, dm = self._cut_corrections(o, levels, grid_at)
        area += da
        moment += dm
        return moment / np.maximum(area, _EPS), area > 0.0

    def _defuzzify(self, o: _Output, levels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        gs = o.grid_sets
        if self._defuzz == 'centroid' and self._agg_max and self._imp_min and gs is not None:
            return self._centroid_tables(o, levels, gs)
        grid = np.zeros((len(levels), len(o.x)))  # aggregated membership on the samples
        for j, (lo, hi) in enumerate(o.support):
            v = self._imp(levels[:, j : j + 1], o.fs[j, lo:hi])
            if self._agg_max:
                np.maximum(grid[:, lo:hi], v, out=grid[:, lo:hi])
            else:
                grid[:, lo:hi] += v
        if self._defuzz == 'centroid':
            area = grid @ o.w_area
            moment = grid @ o.w_moment
            if self._imp_min:
                da, dm = self._cut_corrections(
                    o, levels, lambda idx: np.take_along_axis(grid, idx, axis=1)
                )
                area = area + da
                moment = moment + dm
            ok = area > 0.0
            return moment / np.maximum(area, _EPS), ok
        return self._defuzz_merged(o, levels, grid)

    def _cut_corrections(
        self, o: _Output, levels: np.ndarray, grid_at: Callable[[np.ndarray], np.ndarray]
    ) -> tuple[np.ndarray, np.ndarray]:
        """Area and moment each cut point adds over the chord it splits, inserted left to right.

        ``grid_at(idx)`` gives the aggregated membership at sample indices ``idx`` (rows, E).
        """
        q, seg, valid = self._cuts(o, levels, positive_only=True)
        order = np.argsort(q, axis=1, kind='stable')
        width = int(valid.sum(axis=1).max()) if len(q) else 0
        if width == 0:
            return np.zeros(len(q)), np.zeros(len(q))
        order = order[:, :width]  # valid cuts sort first; the rest add nothing
        q = np.take_along_axis(q, order, axis=1)
        seg = np.take_along_axis(seg, order, axis=1)
        valid = np.take_along_axis(valid, order, axis=1)
        y = self._values_at(o, levels, q, seg)
        ends = grid_at(np.concatenate([seg, seg + 1], axis=1))
        xl, yl = o.x[seg], ends[:, :width]
        xr, yr = o.x[seg + 1], ends[:, width:]
        same = np.zeros_like(valid)
        same[:, 1:] = valid[:, :-1] & (seg[:, 1:] == seg[:, :-1])
        xl = np.where(same, np.roll(q, 1, axis=1), xl)
        yl = np.where(same, np.roll(y, 1, axis=1), yl)
        qq = np.where(valid, q, xl)

        def area(x1: np.ndarray, y1: np.ndarray, x2: np.ndarray, y2: np.ndarray) -> np.ndarray:
            return (x2 - x1) * (y1 + y2) / 2.0

        def moment(x1: np.ndarray, y1: np.ndarray, x2: np.ndarray, y2: np.ndarray) -> np.ndarray:
            return (x2 - x1) * (x1 * (2.0 * y1 + y2) + x2 * (y1 + 2.0 * y2)) / 6.0

        da = area(xl, yl, qq, y) + area(qq, y, xr, yr) - area(xl, yl, xr, yr)
        dm = moment(xl, yl, qq, y) + moment(qq, y, xr, yr) - moment(xl, yl, xr, yr)
        return np.where(valid, da, 0.0).sum(axis=1), np.where(valid, dm, 0.0).sum(axis=1)

    def _defuzz_merged(
        self, o: _Output, levels: np.ndarray, grid: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Bisector and the maximum methods on the merged, sorted, de-duplicated point set."""
        rows = len(levels)
        if self._imp_min:
            q, seg, valid = self._cuts(o, levels)
            yq = np.where(valid, self._values_at(o, levels, q, seg), 0.0)
            xs = np.concatenate([np.broadcast_to(o.x, (rows, len(o.x))), q], axis=1)
            ys = np.concatenate([grid, yq], axis=1)
            order = np.argsort(xs, axis=1, kind='stable')
            xs = np.take_along_axis(xs, order, axis=1)
            ys = np.take_along_axis(ys, order, axis=1)
        else:
            xs = np.broadcast_to(o.x, grid.shape)
            ys = grid
        keep = np.isfinite(xs)
        keep[:, 1:] &= xs[:, 1:] != xs[:, :-1]  # np.union1d drops duplicates
        ys = np.where(keep, ys, 0.0)
        ok = ys.sum(axis=1) > 0.0
        xz = np.where(keep, xs, 0.0)
        if self._defuzz == 'bisector':
            return self._bisector(np.where(keep, xs, np.nan), ys), ok
        top = np.where(keep, ys, -1.0).max(axis=1, keepdims=True)
        at_max = keep & (ys == top)
        if self._defuzz == 'mom':
            return (xz * at_max).sum(axis=1) / np.maximum(at_max.sum(axis=1), 1), ok
        if self._defuzz == 'som':
            return np.where(at_max, xs, np.inf).min(axis=1), ok
        return np.where(at_max, xs, -np.inf).max(axis=1), ok

    @staticmethod
    def _bisector(xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
        """The point splitting the area in half (exact on each linear piece)."""
        # Dropped points (NaN x) are squeezed out by sorting them to the end of each row.
        order = np.argsort(np.where(np.isnan(xs), np.inf, xs), axis=1, kind='stable')
        xs = np.take_along_axis(xs, order, axis=1)
        ys = np.take_along_axis(ys, order, axis=1)
        x1, x2, y1, y2 = xs[:, :-1], xs[:, 1:], ys[:, :-1], ys[:, 1:]
        seg_ok = np.isfinite(x1) & np.isfinite(x2)
        piece = np.where(seg_ok, (x2 - x1) * (y1 + y2) / 2.0, 0.0)
        cum = np.cumsum(piece, axis=1)
        half = cum[:, -1:] / 2.0
        idx = np.argmax(cum >= half, axis=1)[:, None]
        before = np.take_along_axis(cum - piece, idx, axis=1)[:, 0]
        a = half[:, 0] - before
        xa, xb = np.take_along_axis(x1, idx, 1)[:, 0], np.take_along_axis(x2, idx, 1)[:, 0]
        ya, yb = np.take_along_axis(y1, idx, 1)[:, 0], np.take_along_axis(y2, idx, 1)[:, 0]
        h = xb - xa
        with np.errstate(divide='ignore', invalid='ignore'):
            m = (yb - ya) / h
            flat = a / ya + xa
            root = np.sqrt(np.maximum(ya * ya + 2.0 * m * a, 0.0))
            slanted = xa - (ya - root) / m
        return np.where(np.abs(yb - ya) <= 1e-15 * np.maximum(ya, 1.0), flat, slanted)
