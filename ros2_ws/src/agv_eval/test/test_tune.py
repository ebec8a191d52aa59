"""scripts/tune: the cost, candidates as sweep runs with their own rule files, and a real (tiny)
CMA-ES run on Ray that checkpoints, resumes and validates on courses it never trained on."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
import yaml

from agv_eval.sweep import FILES_DIR, RunSpec
from agv_eval.tune import main, run_cost
from agv_fuzzy.design import load_design, rulebase_texts

SHIPPED = Path(__file__).resolve().parents[2] / 'agv_fuzzy/config/fuzzy_design.yaml'
SHORT = {
    'start': {'x': 0.0, 'y': 0.0, 'yaw_deg': 0.0},
    'line': {'segments': [{'straight': 2.0}, {'arc': {'radius': 6.0, 'angle_deg': 25}}]},
    'speed_limit_mps': 1.5,
    'duration_s': 6.0,
    'success': {'end_tolerance_m': 1.0},
}


def _doc(**m: object) -> dict:
    base = {
        'success': True,
        'rms_cross_track_m': 0.1,
        'max_cross_track_m': 0.2,
        'completion_time_s': 10.0,
        'line_length_m': 10.0,
        'min_clearance_m': math.nan,
        'cmd_yaw_accel_rms_rps2': 0.0,
    }
    return {'metrics': {**base, **m}}


def test_the_cost_weighs_failure_most_then_error_time_clearance_and_jerk() -> None:
    ok = run_cost(_doc())
    assert ok == pytest.approx(30 * 0.1 + 10 * 0.2 + 0.5 * 1.0)
    assert run_cost(_doc(success=False)) == pytest.approx(ok + 100.0)
    assert run_cost(_doc(min_clearance_m=0.1)) == pytest.approx(ok + 50.0 * 0.2)
    assert run_cost(_doc(min_clearance_m=0.5)) == pytest.approx(ok)
    assert run_cost(_doc(cmd_yaw_accel_rms_rps2=2.0)) == pytest.approx(ok + 0.1)
    assert run_cost({'course': 'x', 'error': 'crashed'}) == 1000.0


def test_a_runs_overrides_point_at_its_own_files() -> None:
    over = json.dumps({'fuzzy_controller': {'rules_dir': FILES_DIR, 'lookahead_m': 1.2}})
    spec = RunSpec('c', '/c.yaml', 'fuzzy', 0, 5.0, 'gen00/cand00', over, (('a.yaml', 'x'),))
    assert spec.extra('/tmp/in') == {
        'fuzzy_controller': {'rules_dir': '/tmp/in', 'lookahead_m': 1.2}
    }
    assert RunSpec('c', '/c.yaml', 'fuzzy', 0, 5.0).extra('/x') == {}
    hash(spec)  # specs key the sweep's results


def test_a_checkpoint_of_another_design_vector_is_refused(tmp_path: Path, capsys) -> None:
    import pickle

    import cma

    es = cma.CMAEvolutionStrategy([0.5] * 36, 0.1, {'verbose': -9})  # before the pass planning
    (tmp_path / 'state.pkl').write_bytes(pickle.dumps(es))
    (tmp_path / 'history.json').write_text('[]')
    assert main(['--resume', '--out', str(tmp_path)]) == 2
    assert 'searched 36 design parameters' in capsys.readouterr().err


@pytest.mark.slow
def test_a_tiny_tuning_run_checkpoints_resumes_and_validates(tmp_path: Path) -> None:
    train = tmp_path / 'train_bend.yaml'
    train.write_text(yaml.safe_dump({**SHORT, 'name': 'train_bend'}))
    val = tmp_path / 'val_bend.yaml'
    val.write_text(
        yaml.safe_dump(
            {
                **SHORT,
                'name': 'val_bend',
                'line': {
                    'segments': [{'straight': 2.0}, {'arc': {'radius': 6.0, 'angle_deg': -25}}]
                },
            }
        )
    )
    out = tmp_path / 'tune'
    args = [
        '--train',
        str(train),
        '--seeds',
        '0',
        '--validate',
        str(val),
        '--validation-seeds',
        '1',
        '--popsize',
        '2',
        '--jobs',
        '2',
        '--out',
        str(out),
    ]
    tuned = ['lookahead_m', 'error_1']
    assert main([*args, '--generations', '1', '--params', ','.join(tuned)]) == 0
    history = json.loads((out / 'history.json').read_text())
    assert len(history) == 1 and len(history[0]['costs']) == 2
    assert all(c < 100.0 for c in history[0]['costs'])  # both candidates complete the bend
    # The starting (shipped) design is one of the first generation's candidates, and the
    # others differ from it only in the parameters asked for.
    shipped = load_design(SHIPPED).values
    assert any(
        all(math.isclose(d[k], v, abs_tol=1e-6) for k, v in shipped.items())
        for d in history[0]['designs']
    )
    assert any(d['lookahead_m'] != shipped['lookahead_m'] for d in history[0]['designs'])
    for d in history[0]['designs']:
        assert {k for k, v in shipped.items() if not math.isclose(d[k], v)} <= set(tuned)
    best = load_design(out / 'best' / 'fuzzy_design.yaml')
    for name, text in rulebase_texts(best).items():
        assert (out / 'best' / name).read_text() == text
    assert (out / 'cost.png').read_bytes()[:4] == b'\x89PNG'
    assert (out / 'state.pkl').is_file()
    assert '| tuned | val_bend | 1 |' in (out / 'validation.md').read_text()
    val_doc = json.loads((out / 'validation.json').read_text())
    assert set(val_doc) == {'shipped', 'tuned'}  # it started from the shipped design
    # Each candidate's runs used its own rule files (under runs/genGG/candCC/).
    assert len(list((out / 'runs').glob('gen00/cand*/train_bend/fuzzy/seed0/metrics.json'))) == 2
    assert main([*args, '--generations', '2', '--resume']) == 2  # not the same --params
    history_text = (out / 'history.json').read_text()
    (out / 'history.json').write_text('[]')  # a history behind its optimizer state
    assert main([*args, '--generations', '2', '--resume', '--params', ','.join(tuned)]) == 2
    (out / 'history.json').write_text(history_text)
    assert main([*args, '--generations', '2', '--resume', '--params', 'error_1,lookahead_m']) == 2
    assert main([*args, '--generations', '2', '--resume', '--params', ','.join(tuned)]) == 0
    history = json.loads((out / 'history.json').read_text())
    assert len(history) == 2
    for d in history[1]['designs']:
        assert {k for k, v in shipped.items() if not math.isclose(d[k], v)} <= set(tuned)


def test_an_unknown_parameter_to_tune_is_refused(tmp_path: Path, capsys) -> None:
    assert main(['--params', 'lookahead_m,nope', '--out', str(tmp_path)]) == 2
    assert "unknown design parameters ['nope']" in capsys.readouterr().err


def test_validation_must_not_reuse_a_training_course_and_seed(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    c = tmp_path / 'same.yaml'
    c.write_text(yaml.safe_dump({**SHORT, 'name': 'same'}))
    args = ['--train', str(c), '--validate', str(c), '--seeds', '0', '--validation-seeds', '0']
    assert main([*args, '--out', str(tmp_path / 'o')]) == 2
    assert 'never trains on' in capsys.readouterr().err
