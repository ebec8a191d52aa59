"""Sweeps on Ray: every (course, controller, seed) run is a Ray task.

A local Ray uses every core of this machine (``jobs`` limits it); ``ray_address`` joins a cluster
started with ``ray start``. Each run executes in a Ray worker process, one run at a time, in
process with lockstep, on a DDS domain leased for it from this machine's lock directory
(``domains``), so runs on one machine never hear each other. At most ``jobs`` runs are in flight
(Ray's pattern for limiting pending tasks with ``ray.wait``), so a run's wall time is measured from
when it started. A run that fails (an error, a crashed worker, or no result within its timeout,
after which its worker is killed) is submitted once more, then reported as failed: it never holds
the sweep. Ctrl-C cancels every run, killing their workers, and stops the local Ray.

Workers return the run's files (metrics.json, plots, run log) as bytes and the driver writes them,
so a cluster's machines need the same workspace, not a shared disk.
"""

from __future__ import annotations

import json
import logging
import os
import socket
import sys
import tempfile
import time
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from agv_eval.course import Course
from agv_eval.errors import EvalError
from agv_eval.report import run_dir

__all__ = ['FILES_DIR', 'RunSetup', 'RunSpec', 'run_files', 'run_specs', 'sweep']

_ENV = {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}


FILES_DIR = '{files}'  # in an override value: the directory the spec's ``files`` are put in
# A controller's RunSpec overrides (JSON) and files: what a run of it takes besides its course.
RunSetup = tuple[str, tuple[tuple[str, str], ...]]


@dataclass(frozen=True)
class RunSpec:
    course: str  # course name (the output directory)
    course_file: str  # its YAML file, at the same path on every machine
    controller: str
    seed: int
    duration_s: float  # the course's sim time [s]
    label: str = ''  # a subdirectory of the output root for this run (a tuning candidate)
    overrides: str = ''  # JSON {node name: {parameter: value}} on top of the params files
    files: tuple[tuple[str, str], ...] = ()  # (name, text) written for the run ({files})

    def extra(self, files_dir: str) -> dict[str, dict[str, Any]]:
        over = json.loads(self.overrides) if self.overrides else {}
        return {
            node: {
                k: (v.replace(FILES_DIR, files_dir) if isinstance(v, str) else v)
                for k, v in params.items()
            }
            for node, params in over.items()
        }


def run_files(spec: RunSpec) -> dict[str, bytes]:
    """One run in this process on a leased DDS domain: its output files by name."""
    from agv_eval.course import load_course
    from agv_eval.domains import lease_domain
    from agv_eval.report import write_run
    from agv_eval.runner import run_in_process

    for k, v in _ENV.items():
        os.environ.setdefault(k, v)
    course = load_course(spec.course_file)
    with tempfile.TemporaryDirectory(prefix='agv_run_') as tmp:
        inputs = Path(tmp) / 'inputs'
        inputs.mkdir()
        for name, text in spec.files:
            (inputs / name).write_text(text)
        with lease_domain() as domain:
            result = run_in_process(
                course, spec.controller, spec.seed, domain_id=domain, extra=spec.extra(str(inputs))
            )
        out = Path(tmp) / 'out'
        write_run(result, course, out)
        return {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}


def _ray() -> Any:
    try:
        import ray
    except ImportError:
        msg = 'sweeps run on Ray: pip install ray (scripts/report installs it)'
        raise EvalError(msg) from None
    return ray


def _start_ray(jobs: int | None, address: str | None) -> tuple[Any, bool]:
    """Ray, connected; whether this call started it (and so stops it)."""
    ray = _ray()
    if ray.is_initialized():
        return ray, False
    kwargs: dict[str, Any] = {
        'include_dashboard': False,
        'log_to_driver': False,  # node logs stay in the workers' log files
        'logging_level': logging.WARNING,
        'runtime_env': {'env_vars': dict(_ENV)},
    }
    if address:
        _check_reachable(address)
    try:
        if address:
            ray.init(address=address, **kwargs)
        else:
            # 'local': a Ray of this sweep's own, even where `ray start` runs one here.
            ray.init(
                address='local',
                num_cpus=jobs or os.cpu_count() or 1,
                object_store_memory=256 << 20,
                **kwargs,
            )
    except Exception as err:  # Ray raises ConnectionError, RuntimeError, ValueError ...
        where = f'the Ray cluster at {address}' if address else 'a local Ray'
        msg = f'could not start {where}: {err}'
        raise EvalError(msg) from None
    return ray, True


def _check_reachable(address: str, timeout_s: float = 10.0) -> None:
    """EvalError unless something listens at HOST:PORT: ``ray.init`` waits for an absent
    cluster's GCS without end. ``auto`` and ``ray://`` addresses are left to Ray."""
    host, sep, port = address.rpartition(':')
    if not sep or '://' in address or not port.isdigit():
        return
    try:
        socket.create_connection((host, int(port)), timeout=timeout_s).close()
    except OSError as err:
        msg = f'no Ray cluster answers at {address} ({err}); start one with `ray start --head`'
        raise EvalError(msg) from None


def _timeout_s(spec: RunSpec, run_timeout_s: float | None) -> float:
    """Wall time a run may take before it counts as hung: generous, the run's own stall check
    (no sim time for 60 s) usually answers first."""
    return run_timeout_s if run_timeout_s else 120.0 + 4.0 * spec.duration_s


def _write(out: Path, files: dict[str, bytes]) -> dict[str, Any]:
    out.mkdir(parents=True, exist_ok=True)
    for name, data in files.items():
        (out / name).write_bytes(data)
    return json.loads(files['metrics.json'])


def sweep(
    courses: list[Course],
    controllers: list[str],
    seeds: Iterable[int],
    out_root: Path,
    *,
    jobs: int | None = None,
    ray_address: str | None = None,
    reuse: bool = False,
    run_timeout_s: float | None = None,
    progress: bool = True,
    setups: Mapping[str, RunSetup] | None = None,
) -> list[dict[str, Any]]:
    """Every course x controller x seed on Ray; rows are the runs' metrics.json documents, or
    ``{course, controller, seed, error}`` for a run that failed twice. Unavailable controllers
    are skipped with their reason. ``setups``: per controller, the ``RunSpec`` overrides and
    files its runs take (a fuzzy design: ``agv_eval.tune.design_setup``); the others run with
    their params files. ``jobs``: runs at once (default: every CPU of the cluster).
    Where this process has initialised Ray already, that Ray is used (and ``ray_address`` is
    not); otherwise a local one is started, or ``ray_address`` joined, and left at the end."""
    from agv_eval.registry import available

    seeds = list(seeds)
    skipped = {c: why for c in controllers if (why := available(c))}
    for c, why in skipped.items():
        print(f'sweep: skipping controller {c}: {why}', file=sys.stderr)
    setups = setups or {}
    specs = [
        RunSpec(co.name, str(co.path), c, s, co.duration_s, '', *setups.get(c, ('', ())))
        for co in courses
        for c in controllers
        if c not in skipped
        for s in seeds
    ]
    return run_specs(
        specs,
        out_root,
        jobs=jobs,
        ray_address=ray_address,
        reuse=reuse,
        run_timeout_s=run_timeout_s,
        progress=progress,
    )


def run_specs(
    specs: list[RunSpec],
    out_root: Path,
    *,
    jobs: int | None = None,
    ray_address: str | None = None,
    reuse: bool = False,
    run_timeout_s: float | None = None,
    progress: bool = True,
    desc: str = 'sweep',
) -> list[dict[str, Any]]:
    """The runs ``specs`` on Ray, as ``sweep`` runs its own (the tuner's candidates come here
    with their overrides and rule files); rows in the order of ``specs``."""
    from tqdm import tqdm

    log = sys.stderr
    rows: dict[RunSpec, dict[str, Any]] = {}
    todo = []
    for spec in specs:
        mfile = _run_dir(out_root, spec) / 'metrics.json'
        if reuse and mfile.is_file():
            rows[spec] = json.loads(mfile.read_text())
        else:
            todo.append(spec)
    if todo:
        ray, started = _start_ray(jobs, ray_address)
        try:
            width = jobs or max(1, int(ray.cluster_resources().get('CPU', 1)))
            bar = tqdm(total=len(todo), unit='run', desc=desc, file=log, disable=not progress)
            with bar:
                _drive(ray, todo, width, out_root, run_timeout_s, rows, bar)
        finally:
            if started:
                ray.shutdown()
    return [rows[s] for s in specs]


def _run_dir(out_root: Path, spec: RunSpec) -> Path:
    return run_dir(
        out_root / spec.label if spec.label else out_root, spec.course, spec.controller, spec.seed
    )


def _drive(
    ray: Any,
    todo: list[RunSpec],
    width: int,
    out_root: Path,
    run_timeout_s: float | None,
    rows: dict[RunSpec, dict[str, Any]],
    bar: Any,
) -> None:
    task = ray.remote(num_cpus=1, max_retries=0)(run_files)
    queue = [(s, 1) for s in todo]
    queue.reverse()  # pop() from the end keeps the sweep's order
    pending: dict[Any, tuple[RunSpec, int, float]] = {}

    def name(spec: RunSpec) -> str:
        return f'sweep: {spec.course} / {spec.controller} / seed {spec.seed}'

    def failed(spec: RunSpec, attempt: int, why: str) -> None:
        if attempt < 2:
            bar.write(f'{name(spec)}: {why}; again', file=sys.stderr)
            queue.append((spec, attempt + 1))
            return
        bar.write(f'{name(spec)}: FAILED: {why}', file=sys.stderr)
        rows[spec] = {
            'course': spec.course,
            'controller': spec.controller,
            'seed': spec.seed,
            'error': why,
        }
        bar.update()

    try:
        while queue or pending:
            while queue and len(pending) < width:
                spec, attempt = queue.pop()
                pending[task.remote(spec)] = (spec, attempt, time.monotonic())
            ready, _ = ray.wait(list(pending), num_returns=1, timeout=1.0)
            for ref in ready:
                spec, attempt, _ = pending.pop(ref)
                try:
                    files = ray.get(ref)
                except ray.exceptions.RayTaskError as err:
                    cause = err.cause if err.cause is not None else err
                    failed(spec, attempt, f'{type(cause).__name__}: {cause}'.splitlines()[0])
                    continue
                except ray.exceptions.RayError as err:  # the worker died
                    failed(spec, attempt, type(err).__name__)
                    continue
                doc = _write(_run_dir(out_root, spec), files)
                rows[spec] = doc
                m = doc['metrics']
                bar.set_postfix_str(
                    f'{spec.course}/{spec.controller}/{spec.seed} '
                    f'{"ok" if m["success"] else "FAIL"} RTF {doc["real_time_factor"]:.1f}'
                )
                bar.update()
            now = time.monotonic()
            for ref, (spec, attempt, t0) in list(pending.items()):
                limit = _timeout_s(spec, run_timeout_s)
                if now - t0 > limit:
                    ray.cancel(ref, force=True)  # kills the worker: a hung graph stops here
                    del pending[ref]
                    failed(spec, attempt, f'no result within {limit:.0f} s of wall time')
    except BaseException:
        for ref in pending:
            ray.cancel(ref, force=True)
        raise
