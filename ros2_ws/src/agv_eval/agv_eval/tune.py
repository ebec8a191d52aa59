"""``scripts/tune``: the paper's learning. CMA-ES searches the fuzzy controller's design (its
rule bases' membership functions and consequent tables, the supervisor's class memberships and
the look-ahead: ``agv_fuzzy.design``) for the lowest cost over course runs, every candidate's
runs executed as Ray tasks by the sweep engine (``agv_eval.sweep.run_specs``).

The cost of a run (lower is better; failures weigh most):

    100 x failed + 30 x RMS cross-track [m] + 10 x max cross-track [m]
    + 0.5 x completion time per metre of line [s/m] + 50 x max(0, 0.3 - min body clearance) [m]
    + 0.05 x RMS yaw acceleration of the command [rad/s^2]

and a candidate's cost is the mean over its training runs (courses x seeds). After every
generation the optimizer's state is pickled (``state.pkl``), so ``--resume`` goes on from the last
finished generation; ``history.json`` holds every candidate and cost, ``cost.png`` the best and
median cost per generation, and ``best/`` the best design as rule files. At the end the best, the
shipped and (if another) the starting design are run on the validation courses and seeds (none of
them trained on), into ``validation.md`` and ``validation.json``.
"""

from __future__ import annotations

import argparse
import json
import math
import pickle
import statistics
import sys
from pathlib import Path
from typing import Any

from agv_eval.course import find_course, load_course
from agv_eval.errors import EvalError
from agv_eval.jsonio import write_atomic
from agv_eval.sweep import FILES_DIR, RunSetup, RunSpec, _start_ray, run_specs

__all__ = ['TRAIN', 'VALIDATE', 'design_setup', 'main', 'run_cost']

TRAIN = ['hairpin', 's_curve', 'obstacle_curve', 'chicane', 'extreme', 'angular']
VALIDATE = ['curved', 'dashed', 'hill', 'straight']


def run_cost(doc: dict[str, Any]) -> float:
    """The cost of one run's metrics.json document (module docstring); 1000 for an error."""
    if 'metrics' not in doc:
        return 1000.0
    m = doc['metrics']

    def num(key: str, default: float) -> float:
        v = m.get(key)
        return float(v) if isinstance(v, int | float) and math.isfinite(v) else default

    length = max(1.0, num('line_length_m', 1.0))
    time_s = num('completion_time_s', num('duration_s', 60.0))
    clearance = num('min_clearance_m', math.inf)
    return (
        100.0 * (not m.get('success'))
        + 30.0 * num('rms_cross_track_m', 1.0)
        + 10.0 * num('max_cross_track_m', 1.0)
        + 0.5 * time_s / length
        + 50.0 * max(0.0, 0.3 - clearance)
        + 0.05 * num('cmd_yaw_accel_rms_rps2', 0.0)
    )


def design_setup(design: Any) -> RunSetup:
    """What a fuzzy run of ``design`` (an ``agv_fuzzy.design.Design``) takes: the node
    overrides (``RunSpec.overrides``: its parameters, and its rule files as ``rules_dir``) and
    the rule files (``RunSpec.files``)."""
    from agv_fuzzy.design import rulebase_texts

    over = json.dumps({'fuzzy_controller': {'rules_dir': FILES_DIR, **design.node_params()}})
    return over, tuple(sorted(rulebase_texts(design).items()))


def _specs(design: Any, courses: list[Any], seeds: list[int], label: str) -> list[RunSpec]:
    over, files = design_setup(design)
    return [
        RunSpec(c.name, str(c.path), 'fuzzy', s, c.duration_s, label, over, files)
        for c in courses
        for s in seeds
    ]


def _plot(history: list[dict[str, Any]], path: Path) -> None:
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    gens = [h['generation'] for h in history]
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(gens, [min(h['costs']) for h in history], 'o-', label='best of generation')
    ax.plot(gens, [statistics.median(h['costs']) for h in history], 's--', label='median')
    ax.set_xlabel('generation')
    ax.set_ylabel('mean cost over the training runs')
    ax.set_yscale('log')
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _evaluate(
    designs: dict[str, Any], courses: list[Any], seeds: list[int], out: Path, jobs: int | None
) -> dict[str, list[dict[str, Any]]]:
    specs = {k: _specs(d, courses, seeds, k) for k, d in designs.items()}
    flat = [s for v in specs.values() for s in v]
    rows = run_specs(flat, out, jobs=jobs, desc='tune')
    out_rows: dict[str, list[dict[str, Any]]] = {}
    i = 0
    for k, v in specs.items():
        out_rows[k] = rows[i : i + len(v)]
        i += len(v)
    return out_rows


def _table(rows: dict[str, list[dict[str, Any]]]) -> str:
    lines = [
        '| design | course | seed | success | RMS xtrack [m] | max xtrack [m] | min clearance '
        '[m] | mean speed [m/s] | cost |',
        '|---|---|---|---|---|---|---|---|---|',
    ]
    for name, docs in rows.items():
        for d in docs:
            m = d.get('metrics', {})

            def f(k: str, m: dict[str, Any] = m) -> str:
                v = m.get(k)
                return f'{v:.3f}' if isinstance(v, int | float) and math.isfinite(v) else '–'

            lines.append(
                f'| {name} | {d["course"]} | {d["seed"]} | {m.get("success", "error")} | '
                f'{f("rms_cross_track_m")} | {f("max_cross_track_m")} | {f("min_clearance_m")} | '
                f'{f("mean_speed_mps")} | {run_cost(d):.2f} |'
            )
        lines.append(
            f'| **{name}** | mean | | | | | | | '
            f'**{statistics.fmean(run_cost(d) for d in docs):.2f}** |'
        )
    return '\n'.join(lines) + '\n'


def main(argv: list[str] | None = None) -> int:
    from agv_fuzzy.design import BOUNDS, Design, load_design, write_design

    ap = argparse.ArgumentParser(prog='scripts/tune', description=__doc__.split('\n\n')[0])
    ap.add_argument('--train', default=','.join(TRAIN), help='training courses (comma list)')
    ap.add_argument('--seeds', default='0', help='training seeds (comma list)')
    ap.add_argument('--validate', default=','.join(VALIDATE), help='validation courses')
    ap.add_argument('--validation-seeds', default='7,8', help='validation seeds (comma list)')
    ap.add_argument('--start', default='', help='design file to start from (default: shipped)')
    ap.add_argument(
        '--params',
        default='',
        help='tune only these design parameters (comma list; default: all); '
        "the others keep the starting design's values",
    )
    ap.add_argument('--generations', type=int, default=8)
    ap.add_argument('--popsize', type=int, default=8)
    ap.add_argument('--sigma', type=float, default=0.08, help='initial step, in units of range')
    ap.add_argument('--jobs', type=int, default=None, help='runs at once (default: every CPU)')
    ap.add_argument('--ray-address', default=None, help='join this Ray cluster')
    ap.add_argument('--seed', type=int, default=1, help="the optimizer's own seed")
    ap.add_argument('--resume', action='store_true', help='go on from out/state.pkl')
    ap.add_argument('--out', default='out/tune', help='output directory')
    a = ap.parse_args(argv)
    try:
        import cma

        train = [load_course(find_course(c)) for c in a.train.split(',') if c]
        val = [load_course(find_course(c)) for c in a.validate.split(',') if c]
        seeds = [int(s) for s in a.seeds.split(',') if s]
        vseeds = [int(s) for s in a.validation_seeds.split(',') if s]
        if set(seeds) & set(vseeds) and {c.name for c in train} & {c.name for c in val}:
            msg = 'validation must use courses or seeds the tuner never trains on'
            raise EvalError(msg)
        out = Path(a.out)
        out.mkdir(parents=True, exist_ok=True)
        from agv_fuzzy.controller import default_rules_dir

        shipped = load_design(default_rules_dir() / 'fuzzy_design.yaml')
        start = load_design(a.start) if a.start else shipped
        keys = list(dict.fromkeys(k for k in a.params.split(',') if k)) or list(BOUNDS)
        unknown = sorted(set(keys) - set(BOUNDS))
        if unknown:
            msg = f'--params: unknown design parameters {unknown} (known: {sorted(BOUNDS)})'
            raise EvalError(msg)
    except (EvalError, ValueError, OSError) as err:
        print(f'tune: {err}', file=sys.stderr)
        return 2
    except ImportError as err:
        print(f'tune: {err} (scripts/tune installs it)', file=sys.stderr)
        return 2
    lo = [BOUNDS[k][1] for k in keys]
    hi = [BOUNDS[k][2] for k in keys]

    def design(x: Any) -> Design:  # what --params leaves out keeps the start's values
        tuned = {k: lo[i] + float(x[i]) * (hi[i] - lo[i]) for i, k in enumerate(keys)}
        return Design({**start.values, **tuned})

    state = out / 'state.pkl'
    hist_file = out / 'history.json'
    if a.resume and state.is_file():
        es = pickle.loads(state.read_bytes())
        history = json.loads(hist_file.read_text())[: es.countiter] if hist_file.is_file() else []
        if len(history) != es.countiter:
            print(
                f'tune: {hist_file} has {len(history)} generations, {state} '
                f'{es.countiter}: start a new run (another --out) instead of --resume',
                file=sys.stderr,
            )
            return 2
        searched = history[0].get('params', list(BOUNDS)) if history else keys
        if len(keys) != es.N or list(searched) != keys:  # in order: CMA's coordinates
            print(
                f'tune: {state} searched {es.N} design parameters, this run asks for '
                f'{len(keys)} ({",".join(keys)}): give the --params it was started with, or '
                'start a new run (another --out) instead of --resume',
                file=sys.stderr,
            )
            return 2
        if history and 'start' in history[0]:  # the run's own start, whatever --start says now
            start = Design(history[0]['start'])
        print(f'tune: resuming after generation {len(history)}', file=sys.stderr)
    else:
        x0 = [(start[k] - lo[i]) / (hi[i] - lo[i]) for i, k in enumerate(keys)]
        es = cma.CMAEvolutionStrategy(
            x0, a.sigma, {'bounds': [0.0, 1.0], 'popsize': a.popsize, 'seed': a.seed, 'verbose': -9}
        )
        es.inject([x0], force=True)  # the starting design is one of the first generation
        history = []
    ray, started = _start_ray(a.jobs, a.ray_address)
    try:
        while len(history) < a.generations:
            g = len(history)
            xs = es.ask()
            designs = {f'gen{g:02d}/cand{i:02d}': design(x) for i, x in enumerate(xs)}
            rows = _evaluate(designs, train, seeds, out / 'runs', a.jobs)
            costs = [statistics.fmean(run_cost(d) for d in rows[k]) for k in designs]
            es.tell(xs, costs)
            history.append(
                {
                    'generation': g,
                    'params': keys,
                    'start': start.values,
                    'costs': costs,
                    'designs': [d.values for d in designs.values()],
                }
            )
            best = min(range(len(costs)), key=costs.__getitem__)
            print(
                f'tune: generation {g}: best {costs[best]:.3f}, median '
                f'{statistics.median(costs):.3f}',
                file=sys.stderr,
            )
            # History first: a run stopped between the two writes resumes from the state,
            # which cuts the history back to the generations it has told.
            write_atomic(hist_file, (json.dumps(history, indent=1) + '\n').encode())
            write_atomic(state, pickle.dumps(es))
            _plot(history, out / 'cost.png')
        flat = [(c, h['designs'][i]) for h in history for i, c in enumerate(h['costs'])]
        best_cost, best_values = min(flat, key=lambda t: t[0])
        best_design = Design(best_values)
        write_design(
            best_design,
            out / 'best',
            f'Tuned by scripts/tune: training cost {best_cost:.3f} ({a.train}, seeds {a.seeds}).',
        )
        # The tuned design ships only if it beats the shipped one here, whatever it started from.
        rivals = {'shipped': shipped}
        if start.values != shipped.values:
            rivals['start'] = start
        rows = _evaluate({**rivals, 'tuned': best_design}, val, vseeds, out / 'validation', a.jobs)
        (out / 'validation.json').write_text(
            json.dumps(
                {
                    k: [
                        {
                            'course': d['course'],
                            'seed': d['seed'],
                            'cost': run_cost(d),
                            'metrics': d.get('metrics'),
                        }
                        for d in v
                    ]
                    for k, v in rows.items()
                },
                indent=1,
            )
            + '\n'
        )
        text = (
            f'# Tuning: validation\n\nTrained on {a.train} (seeds {a.seeds}), '
            f'{len(history)} generations of {a.popsize}: best training cost {best_cost:.3f}.'
            f'\nValidated on {a.validate} (seeds {a.validation_seeds}).\n\n' + _table(rows)
        )
        (out / 'validation.md').write_text(text)
        print(text)
    except KeyboardInterrupt:
        print('tune: interrupted; --resume goes on from the last generation', file=sys.stderr)
        return 130
    finally:
        if started:
            ray.shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
