"""Command line of the evaluation: ``run`` one scenario, or ``report`` a sweep.

``scripts/run_scenario`` and ``scripts/report`` call this after sourcing the environment.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from agv_common.errors import ConfigError
from agv_eval.course import find_course, load_course, shipped_courses
from agv_eval.errors import EvalError
from agv_eval.registry import CONTROLLERS

__all__ = ['main']


def _run(args: argparse.Namespace) -> int:
    from agv_eval.jsonio import dumps_json
    from agv_eval.report import run_dir, write_run
    from agv_eval.runner import run_in_process, run_processes

    course = load_course(find_course(args.course))
    out = run_dir(Path(args.out), course.name, args.controller, args.seed)
    out.mkdir(parents=True, exist_ok=True)  # before the run, not after it
    if args.mode == 'processes':
        result = run_processes(
            course,
            args.controller,
            args.seed,
            out_dir=out / 'nodes',
            lockstep=not args.no_lockstep,
            launcher=args.launcher,
            duration_s=args.duration,
            bag=args.bag,
            storage=args.storage,
        )
    else:
        if args.bag:
            print('--bag records separate processes only', file=sys.stderr)
            return 2
        result = run_in_process(
            course,
            args.controller,
            args.seed,
            lockstep=not args.no_lockstep,
            duration_s=args.duration,
        )
    mfile = write_run(result, course, out, keep_log=args.record)
    m = result.metrics
    print(
        dumps_json(
            {
                k: m[k]
                for k in (
                    'success',
                    'completed',
                    'starting_time_s',
                    'settling_angle_deg',
                    'settling_time_s',
                    'rms_cross_track_m',
                    'max_cross_track_m',
                )
            }
        )
    )
    print(
        f'run_scenario: {course.name} / {args.controller} / seed {args.seed}: '
        f'{"success" if m["success"] else "FAILED"}; RTF {result.real_time_factor:.2f}; '
        f'metrics {mfile}; plots {out}/{{path,errors,wheels}}.png',
        file=sys.stderr,
    )
    return 0 if m['success'] else 1


def _report(args: argparse.Namespace) -> int:
    from agv_eval.report import write_report
    from agv_eval.sweep import RunSetup, sweep

    paths = [find_course(c) for c in args.courses] if args.courses else shipped_courses()
    courses = [load_course(p) for p in paths]
    setups: dict[str, RunSetup] = {}
    notes: list[str] = []
    if args.design:
        from agv_eval.tune import design_setup
        from agv_fuzzy.design import load_design

        if args.existing or 'fuzzy' not in args.controllers:
            msg = '--design sets the fuzzy controller of the runs: with --existing, or without '
            raise ConfigError(msg + 'fuzzy in --controllers, it would change nothing')
        setups['fuzzy'] = design_setup(load_design(args.design))
        notes.append(
            f'The fuzzy controller ran the design `{args.design}` (its rule bases and parameters; '
            'scripts/tune writes such files), not the shipped one.'
        )
    Path(args.out).mkdir(parents=True, exist_ok=True)  # before the runs, not after them
    if args.existing:
        names = {c.name for c in courses}
        rows = [
            json.loads(f.read_text())
            for f in sorted(Path(args.out).glob('*/*/seed*/metrics.json'))
            if f.parts[-4] in names
        ]
        path = write_report(rows, Path(args.out), courses)
        print(path)
        return 0
    rows = sweep(
        courses,
        args.controllers,
        range(args.seeds),
        Path(args.out),
        jobs=args.jobs,
        ray_address=args.ray_address,
        reuse=args.reuse,
        run_timeout_s=args.run_timeout,
        setups=setups,
    )
    path = write_report(rows, Path(args.out), courses, notes)
    print(f'report: {path}', file=sys.stderr)
    print(path)
    return 0


def _positive(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1:
        msg = f'expected a whole number of at least 1, got {text!r}'
        raise argparse.ArgumentTypeError(msg)
    return n


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog='agv_eval', description=__doc__)
    sub = ap.add_subparsers(dest='cmd', required=True)
    r = sub.add_parser('run', help='one course, one controller, one seed')
    r.add_argument('course', help='shipped course name (e.g. curved) or course file')
    r.add_argument('--controller', default='fuzzy', choices=sorted(CONTROLLERS))
    r.add_argument('--seed', type=int, default=0)
    r.add_argument('--mode', choices=['processes', 'in-process'], default='processes')
    r.add_argument(
        '--launcher',
        choices=['ros2', 'python'],
        default='ros2',
        help='processes: ros2 run (built workspace) or python -c (source tree)',
    )
    r.add_argument('--no-lockstep', action='store_true', help='free-running simulator')
    r.add_argument('--duration', type=float, default=0.0, help="sim seconds; 0: the course's")
    r.add_argument('--record', action='store_true', help='also keep runlog.json')
    r.add_argument('--bag', default='', help='processes: also record a rosbag2 bag into this dir')
    r.add_argument(
        '--storage', choices=['mcap', 'sqlite3'], default='', help='the bag storage (mcap)'
    )
    r.add_argument('--out', default='out')
    p = sub.add_parser('report', help='sweep courses x controllers x seeds, write report.md')
    p.add_argument('--courses', nargs='*', default=[])
    p.add_argument('--controllers', nargs='*', default=sorted(CONTROLLERS))
    p.add_argument('--seeds', type=int, default=3, help='seeds 0..N-1')
    p.add_argument(
        '--jobs', type=_positive, default=None, help='runs at once (default: every CPU of Ray)'
    )
    p.add_argument(
        '--ray-address',
        default=None,
        help='join this Ray cluster (e.g. 10.0.0.5:6379, or auto) instead of a local Ray',
    )
    p.add_argument(
        '--run-timeout',
        type=float,
        default=None,
        help='wall seconds before a run counts as hung (default: 120 + 4 x its sim time)',
    )
    p.add_argument(
        '--design',
        default='',
        help="the fuzzy controller runs this design file ('design:' parameter: value; "
        'scripts/tune writes one) instead of the shipped rule bases',
    )
    p.add_argument('--reuse', action='store_true', help='keep runs whose metrics.json exists')
    p.add_argument(
        '--existing',
        action='store_true',
        help='run nothing: tabulate every metrics.json already under --out',
    )
    p.add_argument('--out', default='out')
    args = ap.parse_args(argv)
    try:
        return _run(args) if args.cmd == 'run' else _report(args)
    except (EvalError, ConfigError) as err:
        print(f'agv_eval: {err}', file=sys.stderr)
        return 2
    except OSError as err:  # an --out that cannot be made or written
        print(f'agv_eval: cannot write {err.filename or args.out}: {err.strerror}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print('agv_eval: interrupted; every run was cancelled', file=sys.stderr)
        return 130


if __name__ == '__main__':
    sys.exit(main())
