"""scripts/report and scripts/run_scenario refuse bad input in one line, before any run starts."""

from __future__ import annotations

import pytest

from agv_eval.cli import main


@pytest.mark.parametrize(
    ('args', 'text'),
    [
        (['run', 'curved', '--mode', 'in-process', '--out', '/proc/agv'], 'cannot write /proc/agv'),
        (['report', '--courses', 'curved', '--out', '/proc/agv'], 'cannot write /proc/agv'),
        (['run', '/nonexistent.yaml'], "no course '/nonexistent.yaml'"),
        (['report', '--design', '/nonexistent.yaml'], 'cannot read the design'),
        (['report', '--design', 'x.yaml', '--controllers', 'pid'], 'without fuzzy'),
    ],
)
def test_bad_input_is_one_line_and_status_2(
    args: list[str], text: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith('agv_eval: ') and text in err[0]
