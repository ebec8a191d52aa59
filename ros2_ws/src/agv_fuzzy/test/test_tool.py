"""fuzzy_tool: plots land as PNG files, eval prints outputs, bad input exits 2 with one line."""

from __future__ import annotations

from pathlib import Path

import pytest

from agv_fuzzy.engine import Engine
from agv_fuzzy.rulebase import load_rulebase
from agv_fuzzy.tool import main, surface

CONFIG = Path(__file__).resolve().parents[1] / 'config'
LINE = str(CONFIG / 'line_following.rules.yaml')
PNG = b'\x89PNG'


def test_membership_and_surface_plots_are_png(tmp_path: Path) -> None:
    assert main(['mf', LINE, str(tmp_path / 'mf.png')]) == 0
    args = ['surface', str(CONFIG / 'obstacle_avoidance.rules.yaml'), str(tmp_path / 's.png')]
    assert main([*args, '--inputs', 'side', 'ahead']) == 0
    assert (tmp_path / 'mf.png').read_bytes()[:4] == PNG
    assert (tmp_path / 's.png').read_bytes()[:4] == PNG


def test_surface_is_antisymmetric_in_the_error_for_the_line_rule_base() -> None:
    eng = Engine(load_rulebase(LINE))
    _, _, z = surface(eng, 'path_curvature', ('error', 'curvature'), {}, n=21)
    assert z == pytest.approx(-z[::-1, ::-1], abs=1e-9)  # symmetric sets and rules
    assert z[10, 15] > 0.0  # line to the left: turn left


def test_eval_prints_each_output(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(['eval', LINE, 'error=0.4', 'curvature=0']) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith('path_curvature = 0.')
    assert out[1].startswith('speed = ')


def test_convert_to_fis_and_back(tmp_path: Path) -> None:
    fis = tmp_path / 'line.fis'
    back = tmp_path / 'line.yaml'
    assert main(['convert', LINE, str(fis)]) == 0
    assert main(['convert', str(fis), str(back)]) == 0
    assert load_rulebase(back).rules == load_rulebase(LINE).rules


def test_bad_input_exits_2_with_a_message(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(['eval', LINE, 'error=nan', 'curvature=0']) == 2
    assert "input 'error' is nan (inputs must be finite)" in capsys.readouterr().err
    assert main(['eval', LINE, 'error']) == 2
    assert main(['mf', '/nonexistent.yaml', '/tmp/x.png']) == 2


def test_unreadable_files_and_unwritable_outputs_are_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    binary = tmp_path / 'x.fis'
    binary.write_bytes(b'\xff\xfe\x00garbage\x9c')
    cases = [
        (['convert', str(binary), str(tmp_path / 'o.yaml')], 'not a UTF-8 text file'),
        (['surface', LINE, str(tmp_path / 's.png'), '--output', 'nope'], "no output 'nope'"),
        (['surface', LINE, str(tmp_path / 's.png'), '--inputs', 'error', 'x'], "inputs ['x']"),
        (['mf', LINE, str(tmp_path / 'no' / 'x.png')], 'No such file or directory'),
        (['surface', LINE, str(tmp_path / 'no' / 'x.png')], 'No such file or directory'),
        (['convert', LINE, str(tmp_path / 'no' / 'x.fis')], 'No such file or directory'),
    ]
    for args, text in cases:
        assert main(args) == 2, args
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith('fuzzy_tool: ') and text in err[0], err
