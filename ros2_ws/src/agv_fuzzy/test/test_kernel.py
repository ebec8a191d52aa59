"""The compiled batch evaluator against the NumPy one, for every option it takes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from agv_fuzzy import kernel
from agv_fuzzy.engine import Engine
from agv_fuzzy.rulebase import load_rulebase, loads_rulebase

CONFIG = Path(__file__).resolve().parents[1] / 'config'
pytestmark = pytest.mark.skipif(not kernel.available(), reason='numba is not installed')

# Gaussian and trapezoid sets off the sample grid, a NOT clause and an OR rule, weights.
ODD = """
name: odd
options: {and: %(and)s, or: %(or)s, implication: %(imp)s, aggregation: %(agg)s}
inputs:
  a:
    universe: [-1.0, 1.0, 41]
    sets:
      low: [trapmf, -1.3, -1.0, -0.37, 0.05]
      mid: [gaussmf, 0.03, 0.21]
      high: [trimf, -0.11, 0.73, 1.0]
  b:
    universe: [0.0, 3.0, 31]
    sets:
      near: [trimf, -0.5, 0.0, 1.27]
      far: [trapmf, 0.9, 1.9, 3.0, 3.5]
outputs:
  u:
    universe: [-2.0, 2.0, 57]
    fallback: 0.25
    sets:
      neg: [trimf, -2.0, -1.13, 0.07]
      zero: [gaussmf, 0.3, 0.3]
      pos: [trapmf, -0.21, 0.6, 1.41, 2.0]
rules:
  - if a is low and b is near then u is neg
  - if a is mid or b is far then u is zero with 0.7
  - if a is high and b is not near then u is pos
  - if a is not low and b is far then u is pos with 0.5
"""


@pytest.mark.parametrize('name', sorted(p.name for p in CONFIG.glob('*.rules.yaml')))
def test_shipped_rule_bases_compiled_equal_numpy(name: str) -> None:
    rb = load_rulebase(CONFIG / name)
    fast, ref = Engine(rb), Engine(rb, compiled=False)
    assert fast._compiled is not None
    rng = np.random.default_rng(7)
    n = len(fast.input_names)
    lo = np.array([v.lo for v in rb.inputs])
    hi = np.array([v.hi for v in rb.inputs])
    x = rng.uniform(lo - 0.3 * (hi - lo), hi + 0.3 * (hi - lo), size=(3000, n))
    x[:50] = np.round(x[:50] * 50) / 50  # on and between samples, exactly
    a, b = fast.evaluate_batch(x), ref.evaluate_batch(x)
    np.testing.assert_allclose(a.outputs, b.outputs, rtol=0, atol=1e-12)
    assert (a.fired == b.fired).all()
    two = fast.evaluate_batch(np.tile(x, (4, 1)), workers=2)
    np.testing.assert_allclose(two.outputs, np.tile(b.outputs, (4, 1)), rtol=0, atol=1e-12)


@pytest.mark.parametrize(
    'options',
    [
        {'and': 'min', 'or': 'max', 'imp': 'min', 'agg': 'max'},
        {'and': 'prod', 'or': 'probor', 'imp': 'min', 'agg': 'max'},
        {'and': 'min', 'or': 'max', 'imp': 'prod', 'agg': 'sum'},
        {'and': 'prod', 'or': 'max', 'imp': 'min', 'agg': 'sum'},
    ],
)
def test_every_option_combination_agrees_including_no_fire(options: dict[str, str]) -> None:
    rb = loads_rulebase(ODD % options)
    fast, ref = Engine(rb), Engine(rb, compiled=False)
    x = np.random.default_rng(3).uniform([-1.2, -0.2], [1.2, 3.2], size=(400, 2))
    a = fast.evaluate_batch(x)
    # Row by row the engine does what scikit-fuzzy does: the reference for the kernel. (The
    # vectorised NumPy path can call an area of 1e-40 empty where a Gaussian tail leaves one.)
    # Rows whose strongest rule fires below 1e-9 (Gaussian tails) have a centroid of nothing,
    # 1e-21 against 1e-21 in any order of summation: left out.
    clear = ref._firing(x).max(axis=1) >= 1e-9
    one = [ref.evaluate({'a': r[0], 'b': r[1]}) for r in x[clear]]
    assert clear.sum() > 300
    np.testing.assert_allclose(
        a.outputs[clear, 0], [e.outputs['u'] for e in one], rtol=0, atol=1e-12
    )
    assert list(a.fired[clear, 0]) == [e.fired['u'] for e in one]


def test_a_row_where_no_rule_fires_returns_the_fallback() -> None:
    rb = loads_rulebase(
        ODD.replace('gaussmf, 0.03, 0.21', 'trimf, -0.2, 0.0, 0.2')
        % {'and': 'min', 'or': 'max', 'imp': 'min', 'agg': 'max'}
    )
    out = Engine(rb).evaluate_batch(np.array([[0.9, 0.0]]))  # high and near: nothing fires
    assert not out.fired[0, 0]
    assert out.outputs[0, 0] == 0.25
