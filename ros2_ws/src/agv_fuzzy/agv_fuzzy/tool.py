"""``fuzzy_tool``: look at and exercise a rule base without ROS.

    fuzzy_tool mf RULES OUT.png                 membership functions of every variable
    fuzzy_tool surface RULES OUT.png [--output yaw_rate] [--inputs a b] [--fix c=0.5 ...]
    fuzzy_tool eval RULES name=value ...        one evaluation, outputs printed
    fuzzy_tool convert IN OUT                   YAML <-> .fis by the suffixes

Like the toolbox's membership-function editor and surface viewer; rule files may be YAML or .fis.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from agv_fuzzy.engine import Engine
from agv_fuzzy.errors import FuzzyError
from agv_fuzzy.rulebase import RuleBase, load_rulebase, save_rulebase

__all__ = ['main', 'plot_membership', 'plot_surface', 'surface']


def _pairs(items: list[str]) -> dict[str, float]:
    out = {}
    for item in items:
        name, sep, value = item.partition('=')
        if not sep:
            msg = f'expected name=value, got {item!r}'
            raise FuzzyError(msg)
        try:
            out[name] = float(value)
        except ValueError:
            msg = f'{name}: {value!r} is not a number'
            raise FuzzyError(msg) from None
    return out


def plot_membership(rb: RuleBase, path: Path) -> None:
    """One panel per variable, every set sampled on its universe."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    variables = (*rb.inputs, *rb.outputs)
    fig, axes = plt.subplots(len(variables), 1, figsize=(7, 2.2 * len(variables)), squeeze=False)
    for ax, v in zip(axes[:, 0], variables, strict=True):
        x = v.universe
        for term, mf in v.sets.items():
            ax.plot(x, mf.sample(x), label=term)
        role = 'input' if v in rb.inputs else 'output'
        ax.set_title(f'{role} {v.name}' + (f' [{v.unit}]' if v.unit else ''))
        ax.set_ylim(-0.05, 1.05)
        ax.legend(loc='upper right', fontsize='small', ncol=4)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def surface(
    engine: Engine, output: str, inputs: tuple[str, str], fixed: dict[str, float], n: int = 41
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Grid of ``output`` over two inputs (others fixed, default mid-universe), batch call."""
    rb = engine.rulebase
    va, vb = rb.variable(inputs[0]), rb.variable(inputs[1])
    ga, gb = np.meshgrid(np.linspace(va.lo, va.hi, n), np.linspace(vb.lo, vb.hi, n))
    cols = []
    for v in rb.inputs:
        if v.name == inputs[0]:
            cols.append(ga.ravel())
        elif v.name == inputs[1]:
            cols.append(gb.ravel())
        else:
            cols.append(np.full(ga.size, fixed.get(v.name, (v.lo + v.hi) / 2.0)))
    res = engine.evaluate_batch(np.stack(cols, axis=1))
    z = res.outputs[:, engine.output_names.index(output)].reshape(ga.shape)
    return ga, gb, z


def plot_surface(
    engine: Engine, path: Path, output: str, inputs: tuple[str, str], fixed: dict[str, float]
) -> None:
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    ga, gb, z = surface(engine, output, inputs, fixed)
    fig = plt.figure(figsize=(7, 5))
    ax = fig.add_subplot(projection='3d')
    ax.plot_surface(ga, gb, z, cmap='viridis')
    ax.set_xlabel(inputs[0])
    ax.set_ylabel(inputs[1])
    ax.set_zlabel(output)
    ax.set_title(f'{engine.rulebase.name}: {output}')
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog='fuzzy_tool', description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest='cmd', required=True)
    p = sub.add_parser('mf', help='plot membership functions to PNG')
    p.add_argument('rules')
    p.add_argument('png')
    p = sub.add_parser('surface', help='plot a control surface to PNG')
    p.add_argument('rules')
    p.add_argument('png')
    p.add_argument('--output')
    p.add_argument('--inputs', nargs=2)
    p.add_argument('--fix', nargs='*', default=[], help='name=value for other inputs')
    p = sub.add_parser('eval', help='evaluate once')
    p.add_argument('rules')
    p.add_argument('values', nargs='+', help='name=value')
    p = sub.add_parser('convert', help='YAML <-> .fis')
    p.add_argument('src')
    p.add_argument('dst')
    a = ap.parse_args(argv)
    try:
        rb = load_rulebase(a.rules if a.cmd != 'convert' else a.src)
        if a.cmd == 'mf':
            plot_membership(rb, Path(a.png))
        elif a.cmd == 'surface':
            eng = Engine(rb)
            names: tuple[str, ...] = tuple(a.inputs) if a.inputs else eng.input_names[:2]
            if len(names) != 2:  # --inputs takes two; fewer when the rule base has one input
                msg = 'a surface needs two inputs'
                raise FuzzyError(msg)
            output = a.output or eng.output_names[0]
            unknown = [n for n in names if n not in eng.input_names]
            if output not in eng.output_names or unknown:
                what = f'output {output!r}' if output not in eng.output_names else ''
                what += (' and ' if what and unknown else '') + (
                    f'inputs {unknown}' if unknown else ''
                )
                msg = (
                    f'{rb.name} has no {what} (inputs {list(eng.input_names)}, outputs '
                    f'{list(eng.output_names)})'
                )
                raise FuzzyError(msg)
            plot_surface(eng, Path(a.png), output, names, _pairs(a.fix))
        elif a.cmd == 'eval':
            ev = Engine(rb).evaluate(_pairs(a.values))
            for name, value in ev.outputs.items():
                note = '' if ev.fired[name] else '  (no rule fired: fallback)'
                print(f'{name} = {value:.6g}{note}')
        else:
            save_rulebase(rb, Path(a.dst))
    except FuzzyError as err:
        print(f'fuzzy_tool: {err}', file=sys.stderr)
        return 2
    except OSError as err:  # a PNG into a missing folder, a full disk
        print(f'fuzzy_tool: cannot write {err.filename or a.png}: {err.strerror}', file=sys.stderr)
        return 2
    return 0


if __name__ == '__main__':
    sys.exit(main())
