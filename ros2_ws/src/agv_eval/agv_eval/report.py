"""Each run's files, and the Table-1-style markdown report of a sweep (``agv_eval.sweep``).

Each run's results live in ``<out>/<course>/<controller>/seed<N>/`` (metrics.json, plots, and the
run log); the report aggregates whatever metrics.json files the sweep produced, so it can be
rewritten without re-running (``reuse``).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from agv_eval.course import Course
from agv_eval.jsonio import dumps_json

__all__ = ['run_dir', 'summarise', 'write_report', 'write_run']


def run_dir(out_root: Path, course: str, controller: str, seed: int) -> Path:
    return out_root / course / controller / f'seed{seed}'


def write_run(result: Any, course: Course, out: Path, keep_log: bool = True) -> Path:
    """metrics.json (metrics plus run facts), the three plots, and optionally runlog.json."""
    from agv_eval.plots import write_plots

    out.mkdir(parents=True, exist_ok=True)
    doc = {
        **result.log.meta,
        'real_time_factor': round(result.real_time_factor, 3),
        'wall_s': round(result.wall_s, 3),
        'peak_rss_mb': {k: round(v, 1) for k, v in result.peak_rss_mb.items()},
        'metrics': result.metrics,
    }
    (out / 'metrics.json').write_text(dumps_json(doc, indent=2) + '\n')
    write_plots(result.log, course, out)
    if keep_log:
        result.log.save(out / 'runlog.json')
    return out / 'metrics.json'


_COLUMNS = [
    ('starting_time_s', 'start [s]', '{:.1f}'),
    ('settling_angle_deg', 'settle angle [deg]', '{:.1f}'),
    ('settling_time_s', 'settle time [s]', '{:.1f}'),
    ('rms_cross_track_m', 'RMS xtrack [m]', '{:.3f}'),
    ('max_cross_track_m', 'max xtrack [m]', '{:.3f}'),
    ('rms_heading_error_deg', 'RMS heading [deg]', '{:.1f}'),
    ('overshoot_m', 'overshoot [m]', '{:.3f}'),
    ('lane_departures', 'departures', '{:.1f}'),
    ('collisions', 'collisions', '{:.1f}'),
    ('min_clearance_m', 'min clearance [m]', '{:.2f}'),
    ('mean_speed_mps', 'mean speed [m/s]', '{:.2f}'),
    ('cmd_yaw_accel_rms_rps2', 'yaw-rate jerk [rad/s²]', '{:.2f}'),
]


def _mean(vals: list[Any]) -> float:
    v = [float(x) for x in vals if x is not None and math.isfinite(float(x))]
    return sum(v) / len(v) if v else math.nan


def summarise(rows: list[dict[str, Any]]) -> dict[tuple[str, str], dict[str, Any]]:
    """Per (course, controller): runs, successes, completions and the mean of every metric."""
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r['course'], r['controller']), []).append(r)
    out = {}
    for key, rs in groups.items():
        ms = [r['metrics'] for r in rs if 'metrics' in r]
        agg: dict[str, Any] = {
            'runs': len(rs),
            'errors': len(rs) - len(ms),
            'successes': sum(bool(m['success']) for m in ms),
            'completions': sum(bool(m['completed']) for m in ms),
            'seeds': sorted(r['seed'] for r in rs),
        }
        for k, _, _ in _COLUMNS:
            agg[k] = _mean([m.get(k) for m in ms])
        out[key] = agg
    return out


def _cell(v: float, fmt: str) -> str:
    return fmt.format(v) if math.isfinite(v) else '–'


def _beats(course: str, name: str, b: dict[str, Any], fz: dict[str, Any]) -> list[str]:
    """Lines saying where baseline ``b`` beats the fuzzy controller (success rate, tracking)."""
    rate_b, rate_f = b['successes'] / b['runs'], fz['successes'] / fz['runs']
    if rate_b > rate_f:
        return [
            f'- {course}: {name} succeeds more often ({b["successes"]}/{b["runs"]} vs '
            f'{fz["successes"]}/{fz["runs"]}).'
        ]
    if rate_b >= rate_f and b['rms_cross_track_m'] < fz['rms_cross_track_m']:
        return [
            f'- {course}: {name} tracks closer (RMS cross-track '
            f'{b["rms_cross_track_m"]:.3f} m vs {fz["rms_cross_track_m"]:.3f} m) at the same or '
            f'a better success rate.'
        ]
    return []


def write_report(
    rows: list[dict[str, Any]], out_root: Path, courses: list[Course], notes: Iterable[str] = ()
) -> Path:
    """``out_root/report.md``: one Table-1-style table per course, and where baselines win;
    ``notes`` (e.g. which design the fuzzy controller ran) as paragraphs after the intro."""
    summ = summarise(rows)
    ctrls = sorted({c for _, c in summ}, key=lambda c: (c != 'fuzzy', c))
    lines = [
        '# Closed-loop comparison',
        '',
        'Every controller drives the same courses with the same noise seeds, in lockstep (sweeps '
        'run the graph in process, scripts/run_scenario as separate processes; docs/metrics.md '
        'defines each column; values are means over the seeds; "–": no value, e.g. a settling '
        'time when the run never settled).',
        '',
    ]
    for note in notes:
        lines += [note, '']
    wins: list[str] = []
    for course in courses:
        here = [c for c in ctrls if (course.name, c) in summ]
        if not here:
            continue
        title = f'## {course.name}' + (
            f' (paper: {course.paper_case})' if course.paper_case else ''
        )
        lines += [title, '', course.description, '']
        head = ['controller', 'success', 'completed'] + [h for _, h, _ in _COLUMNS] + ['plots']
        lines += ['| ' + ' | '.join(head) + ' |', '|' + '---|' * len(head)]
        for c in here:
            a = summ[(course.name, c)]
            seed = a['seeds'][0]
            rel = f'{course.name}/{c}/seed{seed}'
            plots = f'[path]({rel}/path.png) [errors]({rel}/errors.png) [wheels]({rel}/wheels.png)'
            cells = [c, f'{a["successes"]}/{a["runs"]}', f'{a["completions"]}/{a["runs"]}']
            cells += [_cell(a[k], f) for k, _, f in _COLUMNS] + [plots]
            lines.append('| ' + ' | '.join(cells) + ' |')
        lines.append('')
        fz = summ.get((course.name, 'fuzzy'))
        for c in here:
            if c == 'fuzzy' or fz is None:
                continue
            wins += _beats(course.name, c, summ[(course.name, c)], fz)
    lines += ['## Where a baseline beats the fuzzy controller', '']
    lines += wins or ['- nowhere in this sweep (or no baseline was run).']
    errs = [r for r in rows if 'error' in r]
    if errs:
        lines += ['', '## Runs that did not complete', '']
        lines += [
            f'- {r["course"]} / {r["controller"]} / seed {r["seed"]}: {r["error"]}' for r in errs
        ]
    out_root.mkdir(parents=True, exist_ok=True)
    path = out_root / 'report.md'
    path.write_text('\n'.join(lines) + '\n')
    return path
