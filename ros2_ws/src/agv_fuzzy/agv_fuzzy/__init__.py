"""Fuzzy steering and speed controller with a supervising expert system."""

from __future__ import annotations

from agv_fuzzy.engine import BatchResult, Engine, Evaluation
from agv_fuzzy.errors import FisError, FuzzyError, InputError, RuleBaseError
from agv_fuzzy.fis import dumps_fis, loads_fis
from agv_fuzzy.rulebase import RuleBase, load_rulebase, loads_rulebase, save_rulebase

__all__ = [
    'BatchResult',
    'Engine',
    'Evaluation',
    'FisError',
    'FuzzyError',
    'InputError',
    'RuleBase',
    'RuleBaseError',
    'dumps_fis',
    'load_rulebase',
    'loads_fis',
    'loads_rulebase',
    'save_rulebase',
]
