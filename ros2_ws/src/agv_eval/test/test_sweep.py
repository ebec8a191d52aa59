"""Sweeps on Ray: the same numbers at any parallelism, retries, timeouts, Ctrl-C, domain leases."""

from __future__ import annotations

import json
import logging
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import pytest
import yaml

from agv_eval.cli import main
from agv_eval.course import load_course
from agv_eval.domains import lease_domain
from agv_eval.errors import RunError

SHORT = {
    'start': {'x': 0.0, 'y': 0.0, 'yaw_deg': 0.0},
    'line': {'segments': [{'straight': 3.0}, {'arc': {'radius': 8.0, 'angle_deg': 20}}]},
    # Beside the path: its echoes change the commands, the same way in every run.
    'obstacles': [{'type': 'cylinder', 'x': 3.5, 'y': -1.4, 'radius': 0.3}],
    'noise': {'sonar': {'noise_frac': 0.02, 'miss_prob': 0.05}},
    'speed_limit_mps': 1.5,
    'duration_s': 7.0,
    'success': {'end_tolerance_m': 1.0},
}
# Wall-clock facts of a run, the only fields allowed to differ between two sweeps.
WALL_FIELDS = {'wall_s', 'real_time_factor', 'wall_run_s', 'run_real_time_factor', 'peak_rss_mb'}


def _course(tmp: Path, name: str, **over: object) -> Path:
    path = tmp / f'{name}.yaml'
    path.write_text(yaml.safe_dump({**SHORT, 'name': name, **over}))
    return path


def _long(tmp: Path) -> Path:
    """A course that takes far longer than the tests wait: 600 m at 1.5 m/s, 400 s of sim time
    (over 40 s of wall time even at 10x)."""
    return _course(tmp, 'long', line={'segments': [{'straight': 600.0}]}, duration_s=400.0)


@pytest.fixture(scope='module')
def courses(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    tmp = tmp_path_factory.mktemp('courses')
    bend = _course(tmp, 'bend')
    left = _course(
        tmp,
        'left',
        line={'segments': [{'straight': 2.5}, {'arc': {'radius': 7.0, 'angle_deg': -20}}]},
    )
    return [bend, left]


def _metrics(out: Path) -> dict[str, dict]:
    docs = {}
    for f in sorted(out.glob('*/*/seed*/metrics.json')):
        doc = json.loads(f.read_text())
        docs[str(f.relative_to(out))] = {k: v for k, v in doc.items() if k not in WALL_FIELDS}
    return docs


@pytest.mark.slow
def test_a_sweep_gives_identical_metrics_with_one_job_and_with_two(courses, tmp_path) -> None:
    args = ['report', '--courses', *map(str, courses), '--controllers', 'fuzzy', 'pure_pursuit']
    assert main([*args, '--seeds', '1', '--jobs', '1', '--out', str(tmp_path / 'one')]) == 0
    assert main([*args, '--seeds', '1', '--jobs', '2', '--out', str(tmp_path / 'two')]) == 0
    one, two = _metrics(tmp_path / 'one'), _metrics(tmp_path / 'two')
    assert len(one) == 4
    assert all(d['metrics']['progress_m'] > 2.0 for d in one.values())
    assert one == two
    for d in (tmp_path / 'two').glob('*/*/seed0'):
        assert {p.name for p in d.iterdir()} >= {'metrics.json', 'path.png', 'runlog.json'}
    assert (tmp_path / 'two' / 'report.md').is_file()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return int(s.getsockname()[1])


def test_a_cluster_address_where_nothing_listens_is_one_line_not_a_hang(courses, capsys) -> None:
    port = _free_port()
    code = main(['report', '--courses', str(courses[0]), '--ray-address', f'127.0.0.1:{port}'])
    assert code == 2
    assert f'no Ray cluster answers at 127.0.0.1:{port}' in capsys.readouterr().err


@pytest.mark.slow
def test_a_sweep_joins_a_cluster_started_with_ray_start_and_leaves_it_running(
    courses, tmp_path
) -> None:
    port = _free_port()
    ray_cmd = Path(sys.executable).with_name('ray')
    # A short session directory: Ray's socket paths must fit in 107 bytes.
    temp = tempfile.mkdtemp(prefix='agvray', dir='/tmp')
    head = subprocess.Popen(
        [
            str(ray_cmd),
            'start',
            '--head',
            '--block',
            f'--port={port}',
            '--num-cpus=2',
            '--include-dashboard=false',
            f'--temp-dir={temp}',
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        address = f'127.0.0.1:{port}'
        args = ['report', '--courses', str(courses[0]), '--controllers', 'pure_pursuit']
        deadline = time.monotonic() + 60.0
        code = 2
        while code != 0 and time.monotonic() < deadline:  # the head takes seconds to come up
            code = main([*args, '--seeds', '1', '--ray-address', address, '--out', str(tmp_path)])
            time.sleep(0.0 if code == 0 else 1.0)
        assert code == 0
        doc = json.loads(
            (tmp_path / 'bend' / 'pure_pursuit' / 'seed0' / 'metrics.json').read_text()
        )
        assert doc['metrics']['progress_m'] > 2.0
        assert head.poll() is None  # the sweep disconnected; the cluster runs on
    finally:
        head.terminate()  # `ray start --block` stops what it started on SIGTERM
        head.wait(timeout=30)
        shutil.rmtree(temp, ignore_errors=True)


@pytest.fixture(scope='module')
def ray_local():
    ray = pytest.importorskip('ray')
    ray.init(
        address='local',  # not the cluster an earlier test's Ray left in RAY_ADDRESS
        num_cpus=2,
        include_dashboard=False,
        log_to_driver=False,
        logging_level=logging.WARNING,
    )
    yield ray
    ray.shutdown()


@pytest.mark.slow
def test_report_design_drives_the_fuzzy_controller_by_that_design(
    ray_local, courses, tmp_path
) -> None:
    """The shipped design given as a file drives exactly as the shipped rule files do, another
    design differently, and the report names the design that ran."""
    from agv_common.share import share_path

    shipped = share_path('agv_fuzzy', 'config', 'fuzzy_design.yaml')
    doc = yaml.safe_load(shipped.read_text())
    doc['design']['lookahead_m'] = doc['design']['lookahead_tight_m'] = 0.8
    other = tmp_path / 'short_lookahead.yaml'
    other.write_text(yaml.safe_dump(doc))
    args = ['report', '--courses', str(courses[0]), '--controllers', 'fuzzy', '--seeds', '1']
    got = {}
    for name, design in (('plain', []), ('same', ['--design', str(shipped)])):
        assert main([*args, *design, '--out', str(tmp_path / name)]) == 0
        got[name] = _metrics(tmp_path / name)
    assert main([*args, '--design', str(other), '--out', str(tmp_path / 'other')]) == 0
    assert len(got['plain']) == 1
    assert got['same'] == got['plain']
    [(key, plain)] = got['plain'].items()
    changed = _metrics(tmp_path / 'other')[key]['metrics']
    assert changed['rms_cross_track_m'] != plain['metrics']['rms_cross_track_m']
    assert str(other) in (tmp_path / 'other' / 'report.md').read_text()
    assert 'ran the design' not in (tmp_path / 'plain' / 'report.md').read_text()


def _worker_pids() -> list[int]:
    """Ray workers running a run (Ray names a worker's process after its task)."""
    out = subprocess.run(['pgrep', '-f', 'ray::run_files'], capture_output=True, text=True)
    return [int(p) for p in out.stdout.split()]


@pytest.mark.slow
def test_a_run_whose_worker_crashes_is_retried_once_and_then_succeeds(
    ray_local, courses, tmp_path, capsys
) -> None:
    from agv_eval.sweep import sweep

    killed: list[int] = []

    def kill_first_worker() -> None:
        deadline = time.monotonic() + 60.0
        while not killed and time.monotonic() < deadline:
            pids = _worker_pids()
            time.sleep(0.5)  # mid-run
            running = [p for p in pids if p in _worker_pids()]  # not an idle worker
            if running:
                os.kill(running[0], signal.SIGKILL)
                killed.append(running[0])
            time.sleep(0.05)

    killer = threading.Thread(target=kill_first_worker)
    killer.start()
    rows = sweep([load_course(courses[0])], ['fuzzy'], [0], tmp_path, progress=False)
    killer.join()
    assert killed
    assert rows[0]['metrics']['success'], rows
    assert 'again' in capsys.readouterr().err


@pytest.mark.slow
def test_a_run_that_hangs_is_cancelled_twice_and_reported_without_holding_the_sweep(
    ray_local, courses, tmp_path, capsys
) -> None:
    from agv_eval.sweep import sweep

    long = load_course(_long(tmp_path))
    t0 = time.monotonic()
    rows = sweep(
        [long, load_course(courses[0])],
        ['fuzzy'],
        [0],
        tmp_path,
        # The short run beside it takes 7-12 s of wall time on this 2-core machine when both
        # share it (a fresh worker, then 7 s of sim time); the long one needs minutes.
        run_timeout_s=20.0,
        progress=False,
    )
    assert time.monotonic() - t0 < 150.0
    assert rows[0]['error'] == 'no result within 20 s of wall time'
    assert rows[1]['metrics']['success']
    err = capsys.readouterr().err
    assert 'again' in err and 'FAILED' in err
    deadline = time.monotonic() + 15.0  # the hung runs' workers are killed
    while _worker_pids() and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not _worker_pids()


def _descendants(pid: int) -> set[int]:
    kids: dict[int, list[int]] = {}
    for stat in Path('/proc').glob('[0-9]*/stat'):
        try:
            fields = stat.read_text().rsplit(')', 1)[1].split()
        except OSError:
            continue
        kids.setdefault(int(fields[1]), []).append(int(stat.parent.name))
    out, todo = set(), [pid]
    while todo:
        for k in kids.get(todo.pop(), []):
            out.add(k)
            todo.append(k)
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()[0]
    except OSError:
        return False
    return state != 'Z'


def _popen_as_a_foreground_command(argv: list[str], **kw: Any) -> subprocess.Popen[str]:
    """``Popen`` with SIGINT at its default in the child, as an interactive shell starts a
    command that Ctrl-C is to reach. A child inherits an ignored SIGINT (and Python then never
    raises KeyboardInterrupt), and pytest started as a background job of a shell without job
    control (``scripts/test > log &``) has SIGINT ignored. A handled signal is back at its
    default after exec, so pytest handles SIGINT while it starts the child."""
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        return subprocess.Popen(argv, **kw)
    finally:
        signal.signal(signal.SIGINT, old)


@pytest.mark.slow
def test_ctrl_c_cancels_the_sweep_and_leaves_no_process_behind(courses, tmp_path) -> None:
    long = _long(tmp_path)
    argv = [sys.executable, '-m', 'agv_eval.cli', 'report', '--courses', str(long)]
    argv += ['--controllers', 'fuzzy', 'pure_pursuit', '--seeds', '1', '--out', str(tmp_path)]
    env = {**os.environ, 'PYTHONPATH': os.pathsep.join(sys.path)}
    proc = _popen_as_a_foreground_command(argv, env=env, stderr=subprocess.PIPE, text=True)
    seen: set[int] = set()
    deadline = time.monotonic() + 90.0
    while time.monotonic() < deadline:
        seen |= _descendants(proc.pid)
        if any('ray::run_files' in _cmdline(p) for p in seen):
            break
        time.sleep(0.2)
    else:
        proc.kill()
        pytest.fail('no run started')
    time.sleep(1.0)
    seen |= _descendants(proc.pid)
    proc.send_signal(signal.SIGINT)
    try:
        _, err = proc.communicate(timeout=60.0)
    finally:
        # SIGINT unanswered: stop the sweep rather than leave it busy for half an hour (on
        # SIGTERM, Ray's handler exits the driver, which cancels the runs and stops its Ray).
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout=30.0)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
    assert proc.returncode == 130, err
    assert 'interrupted' in err
    deadline = time.monotonic() + 20.0
    while any(_alive(p) for p in seen) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not [p for p in seen if _alive(p)], [_cmdline(p) for p in seen if _alive(p)]


def _cmdline(pid: int) -> str:
    try:
        return Path(f'/proc/{pid}/cmdline').read_bytes().replace(b'\0', b' ').decode()
    except OSError:
        return ''


def test_concurrent_leases_get_different_domains_and_a_released_one_is_reused(
    tmp_path, monkeypatch
) -> None:
    monkeypatch.setenv('AGV_DOMAIN_LOCK_DIR', str(tmp_path))
    with lease_domain(range(101, 103)) as a, lease_domain(range(101, 103)) as b:
        assert (a, b) == (101, 102)
        with pytest.raises(RunError, match='every DDS domain 101-102 is leased'):  # noqa: SIM117
            with lease_domain(range(101, 103)):
                pass
    with lease_domain(range(101, 103)) as c:
        assert c == 101


def test_a_lease_held_by_another_process_is_skipped_and_freed_when_it_dies(
    tmp_path, monkeypatch
) -> None:
    monkeypatch.setenv('AGV_DOMAIN_LOCK_DIR', str(tmp_path))
    code = (
        'import sys, time; from agv_eval.domains import lease_domain\n'
        'with lease_domain() as d:\n    print(d, flush=True); time.sleep(60)\n'
    )
    env = {**os.environ, 'PYTHONPATH': os.pathsep.join(sys.path)}
    holder = subprocess.Popen(
        [sys.executable, '-c', code], stdout=subprocess.PIPE, text=True, env=env
    )
    try:
        held = int(holder.stdout.readline())
        with lease_domain() as mine:
            assert mine != held
    finally:
        holder.kill()
        holder.wait()
    with lease_domain() as again:
        assert again == held
