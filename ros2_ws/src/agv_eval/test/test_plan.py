"""The graph plan, the controller registry, the node commands and the report, without ROS."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import pytest
import yaml

from agv_eval.course import find_course, load_course
from agv_eval.errors import UnknownControllerError
from agv_eval.graph import cli_overrides, controller_values, plan_graph
from agv_eval.registry import CONTROLLERS, available, controller, params_file
from agv_eval.report import summarise, write_report
from agv_eval.runner import launch_argv


def test_the_plan_maps_course_noise_and_seed_onto_the_simulators():
    course = load_course(find_course('extreme'))
    plan = {n.node_name: n for n in plan_graph(course, controller('fuzzy'), seed=7)}
    assert next(iter(plan)) == 'cart_sim'
    assert set(plan) == {
        'cart_sim',
        'camera_sim',
        'sonar_sim',
        'sonar_driver',
        'line_tracker',
        'fuzzy_controller',
        'galil_servo',
        'description_publisher',
    }
    cam, son = plan['camera_sim'].overrides, plan['sonar_sim'].overrides
    assert cam['loss_script'] == course.noise.camera_loss_script
    assert cam['noise_std'] == 12.0 and cam['seed'] == 7
    assert son['miss_prob'] == pytest.approx(0.1) and son['seed'] == 8
    assert plan['fuzzy_controller'].overrides['top_speed_mps'] == course.speed_limit_mps
    assert all(plan[n].overrides['world'] == str(course.path) for n in ('cart_sim', 'camera_sim'))
    lock = plan['cart_sim'].overrides['lockstep_topics']
    assert [e.split()[0] for e in lock] == ['odom', 'cmd_vel', 'camera/image_raw', 'line/points']
    # Every reader the first step waits for is a node of the plan.
    readers = [e.split() for e in plan['cart_sim'].overrides['lockstep_start_inputs']]
    assert {node for _, node in readers} <= set(plan) and len(readers) == 6
    assert ['line/points', 'fuzzy_controller'] in readers  # its params file: line_input chord
    fuzzy = controller('fuzzy')
    pose = plan_graph(
        course, fuzzy, seed=7, controller=controller_values(fuzzy, {'line_input': 'pose'})
    )[0]
    assert 'line/pose fuzzy_controller' in pose.overrides['lockstep_start_inputs']
    # The cmd_vel type and period come from the same values: the params file, then the run's.
    twist = controller_values(fuzzy, {'use_stamped': False, 'rate_hz': 10.0})
    plain = plan_graph(course, fuzzy, seed=7, controller=twist)
    assert 'cmd_vel geometry_msgs/msg/Twist 0.1' in plain[0].overrides['lockstep_topics']
    assert plain[5].overrides['use_stamped'] is False and plain[6].overrides['use_stamped'] is False
    free = plan_graph(course, controller('fuzzy'), seed=0, lockstep=False)
    assert free[0].overrides['lockstep_topics'] == []
    assert free[0].overrides['lockstep_start_inputs'] == []


def test_every_params_file_of_the_plan_has_the_node_section():
    course = load_course(find_course('curved'))
    for launch in plan_graph(course, controller('fuzzy'), seed=0):
        doc = yaml.safe_load(launch.params_file.read_text())
        assert 'ros__parameters' in doc[launch.node_name], launch.node_name


def test_cli_overrides_survive_the_ros_argument_parser_yaml_reading():
    over = {
        'loss_script': 'blank@1-2; glare@3-4',
        'port_file': '',
        'seed': 3,
        'rtf': 0.0,
        'lockstep_topics': ['odom nav_msgs/msg/Odometry 0.02'],
        'use_sim_time': True,
    }
    args = cli_overrides(over)
    assert args[::2] == ['-p'] * len(over)
    parsed = {}
    for a in args[1::2]:
        k, _, v = a.partition(':=')
        parsed[k] = yaml.safe_load(v)
    assert parsed == over


def test_launch_argv_uses_ros2_run_with_the_params_file():
    course = load_course(find_course('curved'))
    launch = plan_graph(course, controller('fuzzy'), seed=0)[5]
    argv = launch_argv(launch, 'ros2', {'use_sim_time': True})
    assert argv[:4] == ['ros2', 'run', 'agv_fuzzy', 'fuzzy_controller']
    assert argv[4:6] == ['--ros-args', '--params-file']
    assert argv[6].endswith('fuzzy_controller.yaml') and argv[7:] == ['-p', 'use_sim_time:=true']
    py = launch_argv(launch, 'python', {})
    assert py[0] == sys.executable and 'agv_fuzzy.fuzzy_controller_node' in py[2]


def test_the_registry_knows_fuzzy_and_the_three_baselines():
    assert set(CONTROLLERS) == {'fuzzy', 'pure_pursuit', 'stanley', 'pid'}
    assert available('fuzzy') is None
    assert params_file('agv_fuzzy', 'fuzzy_controller').is_file()
    with pytest.raises(UnknownControllerError, match='unknown controller'):
        controller('bang_bang')


@pytest.mark.parametrize('name', ['pure_pursuit', 'stanley', 'pid'])
def test_a_baseline_is_available_or_says_why_not(name: str):
    spec = controller(name)
    why = available(name)
    module = spec.node_class.partition(':')[0]
    if importlib.util.find_spec(spec.package) is None or importlib.util.find_spec(module) is None:
        assert why is not None and 'import' in why
    elif why is not None:
        pytest.skip(f'{name}: {why}')


def _row(course, ctrl, seed, success, rms):
    return {
        'course': course,
        'controller': ctrl,
        'seed': seed,
        'metrics': {
            'success': success,
            'completed': success,
            'rms_cross_track_m': rms,
            'settling_time_s': None,
            'starting_time_s': 0.3,
        },
    }


def test_report_table_counts_successes_over_seeds_and_names_a_better_baseline(tmp_path: Path):
    rows = [
        _row('curved', 'fuzzy', 0, True, 0.10),
        _row('curved', 'fuzzy', 1, False, 0.30),
        _row('curved', 'stanley', 0, True, 0.05),
        _row('curved', 'stanley', 1, True, 0.07),
    ]
    summ = summarise(rows)
    assert summ[('curved', 'fuzzy')]['successes'] == 1
    assert summ[('curved', 'fuzzy')]['rms_cross_track_m'] == pytest.approx(0.2)
    path = write_report(rows, tmp_path, [load_course(find_course('curved'))])
    text = path.read_text()
    assert '| fuzzy | 1/2 | 1/2 |' in text and '| stanley | 2/2 | 2/2 |' in text
    assert 'curved: stanley succeeds more often (2/2 vs 1/2)' in text
    assert '[path](curved/fuzzy/seed0/path.png)' in text
    json.dumps(summ[('curved', 'fuzzy')])  # plain data


def test_the_run_logger_params_file_sets_every_field():
    import dataclasses

    from agv_eval.run_logger_node import RunLoggerConfig

    doc = yaml.safe_load(params_file('agv_eval', 'run_logger').read_text())
    params = doc['run_logger']['ros__parameters']
    assert set(params) - {'use_sim_time'} == {f.name for f in dataclasses.fields(RunLoggerConfig)}


def test_report_existing_tabulates_finished_runs_without_running_any(tmp_path: Path, capsys):
    from agv_eval.cli import main

    for ctrl, ok in (('fuzzy', True), ('pid', False)):
        d = tmp_path / 'curved' / ctrl / 'seed0'
        d.mkdir(parents=True)
        (d / 'metrics.json').write_text(json.dumps(_row('curved', ctrl, 0, ok, 0.1)))
    assert main(['report', '--existing', '--courses', 'curved', '--out', str(tmp_path)]) == 0
    text = (tmp_path / 'report.md').read_text()
    assert '| fuzzy | 1/1 |' in text and '| pid | 0/1 |' in text
    assert capsys.readouterr().out.strip().endswith('report.md')


def test_the_course_paint_reaches_the_line_tracker(tmp_path):
    """A dark-line course used to never move: line_tracker was only given use_sim_time."""
    doc = yaml.safe_load(find_course('straight').read_text())
    doc['line'].update({'style': 'dark', 'width_m': 0.1})
    path = tmp_path / 'dark.yaml'
    path.write_text(yaml.safe_dump(doc))
    plan = {n.node_name: n for n in plan_graph(load_course(path), controller('fuzzy'), seed=0)}
    assert plan['line_tracker'].overrides == {
        'use_sim_time': True,
        'style': 'dark',
        'line_width_m': 0.1,
        # in lockstep no frame is lost on the way from the camera (nor sent best effort)
        'qos_overrides./camera/image_raw.subscription.reliability': 'reliable',
    }
    camera = plan['camera_sim'].overrides
    assert camera['qos_overrides./camera/image_raw.publisher.reliability'] == 'reliable'
    bright = {
        n.node_name: n
        for n in plan_graph(load_course(find_course('straight')), controller('fuzzy'), seed=0)
    }
    assert bright['line_tracker'].overrides['style'] == 'bright'
