"""Rule files: every shipped one loads and round-trips; every mistake is named with its line."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from agv_fuzzy.engine import Engine
from agv_fuzzy.errors import FisError, RuleBaseError
from agv_fuzzy.fis import dumps_fis, loads_fis
from agv_fuzzy.rulebase import dump_rulebase, format_rule, load_rulebase, loads_rulebase, parse_rule

CONFIG = Path(__file__).resolve().parents[1] / 'config'
SHIPPED = sorted(CONFIG.glob('*.rules.yaml'))

GOOD = """\
name: tiny
inputs:
  e:
    universe: [-1.0, 1.0, 21]
    sets:
      N: [trimf, -2.0, -1.0, 0.0]
      P: [trimf, 0.0, 1.0, 2.0]
outputs:
  u:
    universe: [-1.0, 1.0, 21]
    fallback: 0.0
    sets:
      N: [trimf, -2.0, -1.0, 0.0]
      P: [trimf, 0.0, 1.0, 2.0]
rules:
  - if e is N then u is P
  - if e is P then u is N
"""

TIPPER = """[System]
Name='tipper'
Type='mamdani'
Version=2.0
NumInputs=1
NumOutputs=1
NumRules=2
AndMethod='min'
OrMethod='max'
ImpMethod='min'
AggMethod='max'
DefuzzMethod='centroid'

[Input1]
Name='service'
Range=[0 10]
NumMFs=2
MF1='poor':'gaussmf',[1.5 0]
MF2='good':'gaussmf',[1.5 10]

[Output1]
Name='tip'
Range=[0 30]
NumMFs=2
MF1='cheap':'trimf',[0 5 10]
MF2='generous':'trimf',[20 25 30]

[Rules]
1, 1 (1) : 1
-1, 2 (0.5) : 2
"""


def test_the_package_ships_three_rule_bases() -> None:
    assert [p.name for p in SHIPPED] == [
        'line_following.rules.yaml',
        'obstacle_avoidance.rules.yaml',
        'sharp_curve.rules.yaml',
    ]


@pytest.mark.parametrize('path', SHIPPED, ids=lambda p: p.name)
def test_every_shipped_rule_base_round_trips_through_yaml_and_fis(path: Path) -> None:
    rb = load_rulebase(path)
    assert loads_rulebase(dump_rulebase(rb)) == rb
    back = loads_fis(dumps_fis(rb))
    assert back == dataclasses.replace(rb, description='')  # .fis has no description
    x = np.random.default_rng(0).uniform(
        [v.lo for v in rb.inputs], [v.hi for v in rb.inputs], size=(200, len(rb.inputs))
    )
    assert np.array_equal(
        Engine(rb).evaluate_batch(x).outputs, Engine(back).evaluate_batch(x).outputs
    )


def test_fis_file_on_disk_loads_by_suffix(tmp_path: Path) -> None:
    rb = load_rulebase(CONFIG / 'obstacle_avoidance.rules.yaml')
    p = tmp_path / 'obstacle.fis'
    p.write_text(dumps_fis(rb))
    assert load_rulebase(p).rules == rb.rules


def test_a_toolbox_style_fis_without_our_extra_keys_reads_with_default_points() -> None:
    text = TIPPER
    rb = loads_fis(text, 'tipper.fis', default_points=101)
    assert rb.inputs[0].points == 101
    assert rb.rules[1].antecedent[0].negated
    assert rb.rules[1].weight == 0.5
    assert rb.rules[1].connective == 'or'


def test_rule_text_round_trips() -> None:
    text = 'if a is not X or b is Y then u is Z, v is W with 0.25'
    assert format_rule(parse_rule(text)) == text


def _broken(old: str, new: str) -> str:
    assert old in GOOD
    return GOOD.replace(old, new)


@pytest.mark.parametrize(
    ('text', 'pattern'),
    [
        (
            _broken('if e is N then u is P', 'if x is N then u is P'),
            r'tiny.yaml:16: unknown input .*x',
        ),
        (
            _broken('if e is N then u is P', 'if e is Z then u is P'),
            r':16: input .e. has no set .Z.',
        ),
        (_broken('then u is N', 'then w is N'), r':17: unknown output variable .w.'),
        (_broken('then u is N', 'then u is Q'), r':17: output .u. has no set .Q.'),
        (
            _broken('universe: [-1.0, 1.0, 21]\n    sets', 'universe: [1.0, -1.0, 21]\n    sets'),
            r':4: .* empty or inverted',
        ),
        (
            _broken(
                'universe: [-1.0, 1.0, 21]\n    fallback', 'universe: [1.0, 1.0, 21]\n    fallback'
            ),
            r':10: .* empty or inverted',
        ),
        (_broken('[trimf, -2.0, -1.0, 0.0]', '[trimf, 0.0, -1.0, 0.0]'), r':6: .*non-decreasing'),
        (
            _broken('[trimf, 0.0, 1.0, 2.0]', '[spline, 0.0, 1.0, 2.0]'),
            r':7: .*unknown membership function',
        ),
        (
            _broken('if e is P then u is N', 'if e is P and e is N or e is P then u is N'),
            r':17: mixing',
        ),
        (
            _broken('  - if e is P then u is N', '  - e is P so u is N'),
            r':17: expected "if ... then',
        ),
        (_broken('name: tiny', 'name: tiny\nbogus: 1'), r':1: unknown top-level key .bogus.'),
    ],
)
def test_bad_rule_files_raise_naming_the_line(text: str, pattern: str) -> None:
    with pytest.raises(RuleBaseError, match=pattern):
        loads_rulebase(text, 'tiny.yaml')


def test_the_good_sample_loads() -> None:
    assert len(loads_rulebase(GOOD).rules) == 2


@pytest.mark.parametrize(
    ('old', 'new', 'pattern'),
    [
        ("Type='mamdani'", "Type='sugeno'", r'x.fis:3: only Mamdani'),
        ('NumRules=2', 'NumRules=3', r'NumRules=3 but 2 rule lines'),
        (
            "MF2='good':'gaussmf',[1.5 10]",
            "MF2='good':gaussmf,[1.5 10]",
            r'x.fis:19: expected MF2=',
        ),
        ('1, 1 (1) : 1', '1, 3 (1) : 1', r'x.fis:\d+: output .tip. has no set number 3'),
        ('1, 1 (1) : 1', '1 1 1 : 1', r'x.fis:\d+: expected "in'),
        ('Range=[0 10]', 'Range=[10 0]', r'empty or inverted'),
    ],
)
def test_malformed_fis_raises_naming_the_line(old: str, new: str, pattern: str) -> None:
    assert old in TIPPER
    with pytest.raises(FisError, match=pattern):
        loads_fis(TIPPER.replace(old, new), 'x.fis')


def test_missing_file_is_a_clear_error(tmp_path: Path) -> None:
    with pytest.raises(RuleBaseError, match='cannot read rule base'):
        load_rulebase(tmp_path / 'nope.yaml')
