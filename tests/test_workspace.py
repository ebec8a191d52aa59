"""The workspace as a user of ROS 2 tools meets it: colcon build, `ros2 run`, separate processes."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
from rclpy.parameter import Parameter

from agv_common.testing import ros_graph

ROOT = Path(__file__).resolve().parents[1]
VENV_BIN = Path(sys.executable).parent
RUNNER = ROOT / 'tools' / 'bin'
EXPECTED = {
    'agv_description': {'description_publisher'},
    'agv_motion': {'galil_servo'},
    'agv_sim': {
        'cart_sim',
        'camera_sim',
        'sonar_sim',
        'step_response',
        'calibration_rig',
        'drive_monitor',
    },
    'agv_vision': {'line_tracker', 'calibrate'},
    'agv_sonar': {'sonar_driver'},
    'agv_fuzzy': {'fuzzy_controller', 'fuzzy_tool'},
    'agv_baselines': {'pure_pursuit', 'stanley', 'pid_follower'},
    'agv_follower': set(),
    'agv_bag': {'recorder', 'player', 'bag_repair'},
    'agv_eval': {'evaluate', 'run_logger', 'tune'},
    'agv_view': {'foxglove_view'},
    'tf2_msgs': set(),  # ament_cmake: the interfaces only
}
# Packages that scripts/_env.sh leaves to a ROS install that provides them (tf2_msgs where
# /opt/ros/jazzy is sourced); the fresh build here skips them too.
SKIP = os.environ.get('AGV_WS_SKIP', '').split()
# The fresh build takes tf2_msgs from the workspace's own install (scripts/_env.sh built it, and
# its setup.bash is sourced), as it would from a ROS install: compiling the interfaces a second
# time would add a minute and a half of C to every test run.
FRESH_SKIP = sorted({*SKIP, 'tf2_msgs'})


@pytest.fixture(scope='module')
def install(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A fresh colcon build of ros2_ws/src into a temporary build and install base."""
    base = tmp_path_factory.mktemp('ws')
    colcon = shutil.which('colcon', path=str(VENV_BIN)) or 'colcon'
    # As scripts/_env.sh does: the venv's ament index holds the rosidl typesupports for tf2_msgs.
    prefixes = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    env = dict(os.environ, AMENT_PREFIX_PATH=os.pathsep.join([*prefixes, str(VENV_BIN.parent)]))
    proc = subprocess.run(
        [
            colcon,
            '--log-base',
            str(base / 'log'),
            'build',
            '--base-paths',
            str(ROOT / 'ros2_ws' / 'src'),
            '--build-base',
            str(base / 'build'),
            '--install-base',
            str(base / 'install'),
            '--event-handlers',
            'console_cohesion-',
            'summary-',
            '--packages-skip',
            *FRESH_SKIP,
        ],
        cwd=base,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return base / 'install'


def _shell(install: Path, command: str, **kwargs: object) -> subprocess.Popen[str]:
    """Run ``command`` in bash after sourcing the install's setup.bash, with the runner on PATH."""
    env = dict(os.environ, PATH=f'{VENV_BIN}:{RUNNER}:{os.environ["PATH"]}')
    script = f'set +u; source {install}/setup.bash; exec {command}'
    return subprocess.Popen(['bash', '-c', script], env=env, text=True, **kwargs)  # type: ignore[call-overload]


def _run(install: Path, command: str, timeout: float = 60.0) -> subprocess.CompletedProcess[str]:
    p = _shell(install, command, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    out, err = p.communicate(timeout=timeout)
    return subprocess.CompletedProcess(command, p.returncode, out, err)


def test_colcon_installs_every_executable_under_lib_pkg(install: Path) -> None:
    for pkg, exes in EXPECTED.items():
        if pkg in FRESH_SKIP:
            assert not (install / pkg).exists()
            continue
        lib = install / pkg / 'lib' / pkg
        found = {p.name for p in lib.iterdir() if os.access(p, os.X_OK)} if lib.is_dir() else set()
        assert exes <= found, f'{pkg}: missing {exes - found}'
        assert (install / pkg / 'share' / pkg / 'package.xml').is_file()
        marker = install / pkg / 'share' / 'ament_index' / 'resource_index' / 'packages' / pkg
        assert marker.is_file()


def test_the_tf2_msgs_interfaces_are_generated_for_python_and_the_typesupports() -> None:
    if 'tf2_msgs' in SKIP:
        pytest.skip('tf2_msgs comes from the ROS install')
    prefix = ROOT / 'ros2_ws' / 'install' / 'tf2_msgs'
    site = prefix / 'lib' / f'python{sys.version_info.major}.{sys.version_info.minor}'
    py = site / 'site-packages' / 'tf2_msgs'
    for module in ('msg/_tf_message.py', 'msg/_tf2_error.py', 'srv/_frame_graph.py'):
        assert (py / module).is_file(), module
    assert (py / 'action' / '_lookup_transform.py').is_file()
    for ts in ('c', 'fastrtps_c', 'introspection_c'):
        assert (prefix / 'lib' / f'libtf2_msgs__rosidl_typesupport_{ts}.so').is_file(), ts
    assert (prefix / 'share' / 'tf2_msgs' / 'msg' / 'TFMessage.msg').read_text() == (
        'geometry_msgs/TransformStamped[] transforms\n'
    )


def test_the_runner_resolves_pairs_through_the_ament_index(install: Path) -> None:
    listed = _run(install, f'{RUNNER}/ros2 pkg executables agv_sim')
    assert 'agv_sim cart_sim' in listed.stdout.splitlines()
    missing = _run(install, f'{RUNNER}/ros2 run agv_sim no_such_node')
    assert missing.returncode == 1
    assert "No executable found: 'no_such_node'" in missing.stderr
    unknown = _run(install, f'{RUNNER}/ros2 run no_such_pkg x')
    assert unknown.returncode == 1
    assert "Package 'no_such_pkg' not found" in unknown.stderr
    step = _run(install, f'{RUNNER}/ros2 run agv_sim step_response --duration 2', timeout=120)
    assert step.returncode == 0, step.stderr
    assert 'right motor' in step.stdout and 'left motor' in step.stdout


def test_a_broken_params_file_stops_a_node_with_one_line(install: Path, tmp_path: Path) -> None:
    bad = tmp_path / 'bad.yaml'
    bad.write_text('galil_servo:\n  ros__parameters:\n    servo:\n      kp: 99999.0\n')
    r = _run(install, f'{RUNNER}/ros2 run agv_motion galil_servo --ros-args --params-file {bad}')
    assert r.returncode == 2
    assert "[FATAL] parameter 'servo.kp'" in r.stderr


def test_nodes_started_with_ros2_run_drive_the_cart_across_processes(
    install: Path, tmp_path: Path
) -> None:
    port_file = tmp_path / 'port'
    share = install / 'agv_sim' / 'share'
    procs = [
        _shell(
            install,
            f'{RUNNER}/ros2 run agv_sim cart_sim --ros-args --params-file '
            f'{share}/agv_sim/config/cart_sim.yaml -p real_time_factor:=2.0 '
            f'-p port_file:={port_file}',
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
        ),
    ]
    try:
        deadline = time.monotonic() + 30
        while not (port_file.exists() and port_file.read_text().strip()):
            assert time.monotonic() < deadline, 'cart_sim did not report its port'
            time.sleep(0.05)
        port = int(port_file.read_text())
        cfg = install / 'agv_motion' / 'share' / 'agv_motion' / 'config' / 'galil_servo.yaml'
        procs.append(
            _shell(
                install,
                f'{RUNNER}/ros2 run agv_motion galil_servo --ros-args --params-file {cfg} '
                f'-p use_sim_time:=true -p servo.url:=socket://127.0.0.1:{port}',
                stdout=subprocess.DEVNULL,
                stderr=subprocess.PIPE,
            )
        )
        with ros_graph() as g:
            probe = g.node('probe', parameter_overrides=[Parameter('use_sim_time', value=True)])
            pub = probe.create_publisher(TwistStamped, 'cmd_vel', 10)  # galil_servo.yaml's type
            odom: list[Odometry] = []
            truth: list[Odometry] = []
            probe.create_subscription(Odometry, 'odom', odom.append, 10)
            probe.create_subscription(Odometry, 'sim/ground_truth', truth.append, 10)
            cmd = TwistStamped()
            cmd.header.frame_id = 'base_link'
            cmd.twist.linear.x = 0.8
            probe.create_timer(0.1, lambda: pub.publish(cmd))
            assert g.spin_until(
                lambda: bool(truth) and truth[-1].pose.pose.position.x > 1.0, timeout_s=60.0
            ), 'the cart did not move'
            # The probe's odom subscription can match after the cart has passed 1 m.
            assert g.spin_until(
                lambda: bool(odom) and odom[-1].pose.pose.position.x > 0.5, timeout_s=30.0
            ), 'no odometry from the galil_servo process'
    finally:
        for p in procs:
            p.send_signal(signal.SIGINT)
        codes = [p.wait(timeout=15) for p in procs]
    assert codes == [0] * len(procs), [p.stderr.read() if p.stderr else '' for p in procs]


def test_colcon_test_runs_a_packages_own_tests(install: Path) -> None:
    """Each package's tests live in its test/ directory, where `colcon test` finds them."""
    for pkg in EXPECTED:
        if (ROOT / 'ros2_ws' / 'src' / pkg / 'setup.py').is_file():  # tf2_msgs: interfaces only
            assert list((ROOT / 'ros2_ws' / 'src' / pkg / 'test').glob('test_*.py')), pkg
    base = install.parent
    colcon = shutil.which('colcon', path=str(VENV_BIN)) or 'colcon'
    r = _run(
        install,
        f'{colcon} --log-base {base}/log test --base-paths {ROOT}/ros2_ws/src '
        f'--build-base {base}/build --install-base {install} --packages-select agv_follower '
        '--event-handlers console_cohesion- summary-',
        timeout=300,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    result = _run(
        install, f'{colcon} --log-base {base}/log test-result --test-result-base {base}/build'
    )
    summary = result.stdout.split('Summary: ')[-1]
    assert int(summary.split(' tests')[0]) >= 10, result.stdout
    assert ' 0 errors, 0 failures' in summary, result.stdout
