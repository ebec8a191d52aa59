"""The compiled engine against scikit-fuzzy's ControlSystemSimulation, and its own guarantees."""

from __future__ import annotations

import dataclasses
import math
import threading
from pathlib import Path

import numpy as np
import pytest
from skfuzzy import control as ctrl

from agv_fuzzy.engine import MIN_FIRING, Engine
from agv_fuzzy.errors import InputError
from agv_fuzzy.reference import reference_compute, reference_system
from agv_fuzzy.rulebase import (
    Clause,
    MembershipFunction,
    Options,
    Rule,
    RuleBase,
    Variable,
    load_rulebase,
)

CONFIG = Path(__file__).resolve().parents[1] / 'config'
TOL = 1e-6
pytestmark = pytest.mark.filterwarnings('ignore::DeprecationWarning')  # inside skfuzzy


def _random_inputs(rb: RuleBase, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    lo = np.array([v.lo for v in rb.inputs])
    hi = np.array([v.hi for v in rb.inputs])
    span = hi - lo
    return rng.uniform(lo - 0.1 * span, hi + 0.1 * span, size=(n, len(lo)))  # some clipped


def _compare(rb: RuleBase, n: int, seed: int) -> None:
    eng = Engine(rb)
    sim = ctrl.ControlSystemSimulation(reference_system(rb))
    x = _random_inputs(rb, n, seed)
    batch = eng.evaluate_batch(x)
    for row, got in zip(x, batch.outputs, strict=True):
        inputs = dict(zip(eng.input_names, row, strict=True))
        ref = reference_compute(sim, inputs)
        single = eng.evaluate(inputs)
        for k, name in enumerate(eng.output_names):
            assert name in ref, f'reference left {name} missing for {inputs}'
            assert got[k] == pytest.approx(ref[name], abs=TOL)
            assert single.outputs[name] == pytest.approx(ref[name], abs=TOL)


def _small(defuzz: str, **opts: str) -> RuleBase:
    names = ['N', 'Z', 'P']

    def part(name: str, lo: float, hi: float, pts: int) -> Variable:
        c = np.linspace(lo, hi, 3)
        h = c[1] - c[0]
        sets = {
            n: MembershipFunction('trimf', (c[i] - h, c[i], c[i] + h)) for i, n in enumerate(names)
        }
        return Variable(name, lo, hi, pts, sets)

    a, b = part('a', -1.0, 1.0, 37), part('b', 0.0, 2.0, 23)
    out = Variable(
        'u',
        -2.0,
        2.0,
        53,
        {
            'N': MembershipFunction('gaussmf', (0.5, -1.2)),
            'Z': MembershipFunction('trapmf', (-0.7, -0.2, 0.3, 0.9)),
            'P': MembershipFunction('gbellmf', (0.6, 2.0, 1.1)),
        },
    )
    rules = (
        Rule((Clause('a', 'N'), Clause('b', 'N')), (('u', 'P'),)),
        Rule((Clause('a', 'Z'),), (('u', 'Z'),), weight=0.7),
        Rule((Clause('a', 'P'), Clause('b', 'P')), (('u', 'N'),), connective='or'),
        Rule((Clause('b', 'Z', negated=True),), (('u', 'Z'),), weight=0.4),
    )
    return RuleBase('small', (a, b), (out,), rules, Options(defuzzification=defuzz, **opts))


def test_engine_matches_skfuzzy_on_the_shipped_line_following_rule_base() -> None:
    _compare(load_rulebase(CONFIG / 'line_following.rules.yaml'), 80, seed=1)


def test_engine_matches_skfuzzy_on_the_shipped_obstacle_and_curve_rule_bases() -> None:
    _compare(load_rulebase(CONFIG / 'obstacle_avoidance.rules.yaml'), 40, seed=2)
    _compare(load_rulebase(CONFIG / 'sharp_curve.rules.yaml'), 40, seed=3)


@pytest.mark.parametrize('defuzz', ['centroid', 'bisector', 'mom', 'som', 'lom'])
def test_every_defuzzification_matches_skfuzzy_with_not_or_and_weights(defuzz: str) -> None:
    _compare(_small(defuzz), 25, seed=4)


@pytest.mark.parametrize(
    ('and_m', 'or_m'), [('prod', 'max'), ('min', 'probor'), ('prod', 'probor')]
)
def test_product_and_and_probabilistic_or_match_skfuzzy(and_m: str, or_m: str) -> None:
    _compare(_small('centroid', and_method=and_m, or_method=or_m), 25, seed=5)


def _brute_force(rb: RuleBase, row: np.ndarray) -> float:
    """Independent sum/product evaluation on a very fine grid (quadrature, not cut points)."""
    mus = {}
    for v, x in zip(rb.inputs, row, strict=True):
        x = min(max(x, v.lo), v.hi)
        for t, mf in v.sets.items():
            mus[(v.name, t)] = float(np.interp(x, v.universe, mf.sample(v.universe)))
    out = rb.outputs[0]
    fine = np.linspace(out.lo, out.hi, 200001)
    agg = np.zeros_like(fine)
    for r in rb.rules:
        vals = [
            1 - mus[(c.variable, c.term)] if c.negated else mus[(c.variable, c.term)]
            for c in r.antecedent
        ]
        w = (min(vals) if r.connective == 'and' else max(vals)) * r.weight
        mf = np.interp(fine, out.universe, out.sets[r.consequent[0][1]].sample(out.universe))
        imp = np.minimum(w, mf) if rb.options.implication == 'min' else w * mf
        agg = agg + imp if rb.options.aggregation == 'sum' else np.maximum(agg, imp)
    return float(np.trapezoid(agg * fine, fine) / np.trapezoid(agg, fine))


@pytest.mark.parametrize(('imp', 'agg'), [('prod', 'max'), ('prod', 'sum'), ('min', 'sum')])
def test_product_implication_and_sum_aggregation_match_fine_quadrature(imp: str, agg: str) -> None:
    rb = _small('centroid', implication=imp, aggregation=agg)
    eng = Engine(rb)
    x = _random_inputs(rb, 12, seed=6)
    got = eng.evaluate_batch(x).outputs[:, 0]
    for row, g in zip(x, got, strict=True):
        # prod+max differs from the fine-grid max only between samples where sets cross
        tol = 1e-2 if (imp, agg) == ('prod', 'max') else 1e-6
        assert g == pytest.approx(_brute_force(rb, row), abs=tol)


@pytest.mark.parametrize('compiled', [True, False])
def test_nan_and_inf_inputs_are_rejected_not_turned_into_numbers(compiled: bool) -> None:
    eng = Engine(_small('centroid'), compiled=compiled)
    with pytest.raises(InputError, match="input 'a' is nan"):
        eng.evaluate({'a': float('nan'), 'b': 1.0})
    with pytest.raises(InputError, match="input 'b' is inf"):
        eng.evaluate({'a': 0.0, 'b': math.inf})
    with pytest.raises(InputError, match="input 'a' is -inf"):
        eng.evaluate({'a': -math.inf, 'b': 1.0})
    with pytest.raises(InputError, match='2 input rows contain NaN or inf'):
        eng.evaluate_batch(np.array([[0.0, 1.0], [np.nan, 1.0], [np.inf, 0.0]]))
    with pytest.raises(InputError, match="missing input 'b'"):
        eng.evaluate({'a': 0.0})
    with pytest.raises(InputError, match='unknown inputs'):
        eng.evaluate({'a': 0.0, 'b': 0.0, 'c': 1.0})


@pytest.mark.parametrize('compiled', [True, False])
def test_a_firing_below_min_firing_is_no_fire_not_a_centroid_of_nothing(compiled: bool) -> None:
    base = _small('centroid')
    only = (Rule((Clause('a', 'N'), Clause('b', 'N')), (('u', 'P'),)),)
    out = dataclasses.replace(base.outputs[0], fallback=-0.5)
    eng = Engine(dataclasses.replace(base, rules=only, outputs=(out,)), compiled=compiled)
    # a's N set is (-2, -1, 0): at a = -1e-12 it fires 1e-12, below MIN_FIRING (1e-9).
    faint = eng.evaluate({'a': -1e-12, 'b': 0.0})
    assert faint.fired == {'u': False} and faint.outputs['u'] == -0.5
    assert MIN_FIRING == 1e-9
    clear = eng.evaluate({'a': -0.5, 'b': 0.0})
    assert clear.fired == {'u': True} and clear.outputs['u'] > 0.5
    batch = eng.evaluate_batch(np.array([[-1e-12, 0.0], [-0.5, 0.0]]))
    assert batch.fired[:, 0].tolist() == [False, True]


def test_no_fire_returns_the_declared_fallback_every_time_and_says_so() -> None:
    base = _small('centroid')
    only = (Rule((Clause('a', 'N'), Clause('b', 'N')), (('u', 'P'),)),)
    out = dataclasses.replace(base.outputs[0], fallback=-0.5)
    rb = dataclasses.replace(base, rules=only, outputs=(out,))
    eng = Engine(rb)
    fired = eng.evaluate({'a': -1.0, 'b': 0.0})
    assert fired.fired == {'u': True}
    for _ in range(2):  # no cached previous output after a no-fire
        ev = eng.evaluate({'a': 1.0, 'b': 2.0})
        assert ev.outputs == {'u': -0.5}
        assert ev.fired == {'u': False}
    batch = eng.evaluate_batch(np.array([[1.0, 2.0], [-1.0, 0.0]]))
    assert batch.fired[:, 0].tolist() == [False, True]
    assert batch.outputs[0, 0] == -0.5
    assert batch.outputs[1, 0] == pytest.approx(fired.outputs['u'])


def test_engine_is_safe_to_share_between_threads() -> None:
    eng = Engine(load_rulebase(CONFIG / 'line_following.rules.yaml'))
    x = _random_inputs(eng.rulebase, 300, seed=7)
    expected = [eng.evaluate(dict(zip(eng.input_names, r, strict=True))).outputs for r in x]
    results: dict[int, list[dict[str, float]]] = {}

    def work(k: int) -> None:
        rows = x if k % 2 == 0 else x[::-1]
        results[k] = [
            eng.evaluate(dict(zip(eng.input_names, r, strict=True))).outputs for r in rows
        ]

    threads = [threading.Thread(target=work, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for k, got in results.items():
        assert got == (expected if k % 2 == 0 else expected[::-1])


def test_batch_of_many_rows_equals_row_by_row() -> None:
    eng = Engine(load_rulebase(CONFIG / 'line_following.rules.yaml'))
    x = _random_inputs(eng.rulebase, 9000, seed=8)  # more than one chunk
    batch = eng.evaluate_batch(x).outputs
    assert np.array_equal(eng.evaluate_batch(x, workers=2).outputs, batch)
    for i in range(0, 9000, 997):
        ev = eng.evaluate(dict(zip(eng.input_names, x[i], strict=True)))
        assert batch[i].tolist() == pytest.approx(list(ev.outputs.values()), abs=1e-12)


def test_both_centroid_paths_are_exercised_by_these_tests() -> None:
    # Tabulated path: at most two sets overlap (the shipped path-curvature partition); dense
    # path: the shipped speed sets, which the tuner may move over each other, and gaussians.
    line = Engine(load_rulebase(CONFIG / 'line_following.rules.yaml'))
    by_name = {o.var.name: o for o in line._outputs}
    assert by_name['path_curvature'].grid_sets is not None
    assert by_name['speed'].grid_sets is None
    assert Engine(_small('centroid'))._outputs[0].grid_sets is None
