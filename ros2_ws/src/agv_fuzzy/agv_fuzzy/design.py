"""The fuzzy controller's three rule bases, generated from a short vector of design parameters.

The shipped rule files (config/*.rules.yaml) are data an expert edits; this module is how they
are *made*, so that the paper's proposal (learn from the runs where the controller fails) can
tune them: ``scripts/tune`` searches the ``Design`` vector (membership-function positions, the
consequent tables, the supervisor's class memberships, the look-ahead and how it changes on
tight curves, up to which curvature the error is on the windows' circle, how the law plans a
pass) and writes the rule files it finds best. Every parameter has its bounds here.

- **line_following**: ``error`` (line distance + lookahead x angle, shifted by the obstacle
  engine's ``shift``) and the line's ``curvature`` to a ``path_curvature`` and a ``speed``
  fraction. Seven error sets x five curvature sets; the consequent of set pair (i, j) is output
  set ``round(error_mix * i + curvature_mix * j)`` of nine, so the table stays monotone while
  the mixes tune it; the speed consequent falls with |i|.
- **sharp_curve**: the same on ``error`` and the line ``angle``, with its own sets, mixes and
  speeds; the supervisor's curve membership blends it with line_following.
- **obstacle_avoidance**: an obstacle face's ``side`` (its lateral position from the line [m],
  + left; the fuzzy law places obstacles from their echoes) and ``ahead`` (its gap ahead of the
  body front [m]) to a ``shift`` of the followed line [m] and a ``speed`` fraction. A side set
  at n asks for the shift that keeps ``clearance_m`` between the body side and the face, away
  from the line's nearer side (a face on the line: left); the outermost sets, beyond, ask for
  nothing.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path
from typing import Any

import yaml

from agv_description.cart import default_description
from agv_fuzzy.rulebase import RuleBase, loads_rulebase

__all__ = [
    'BOUNDS',
    'Design',
    'load_design',
    'main',
    'rulebase_texts',
    'rulebases',
    'with_params',
    'write_design',
]

# name: (default, low, high)
BOUNDS: dict[str, tuple[float, float, float]] = {
    'lookahead_m': (1.5, 0.5, 3.0),
    'lookahead_tight_m': (1.5, 0.5, 3.0),  # the look-ahead on tight curves
    'lookahead_kappa_low': (0.15, 0.0, 0.4),  # |curvature| where it starts to change [1/m]
    'lookahead_kappa_width': (0.15, 0.02, 0.5),  # ... and where it is lookahead_tight_m: + this
    'arc_kappa_low': (0.3, 0.0, 1.0),  # the error on the windows' circle up to this [1/m]
    'arc_kappa_width': (0.15, 0.02, 1.0),  # ... on the chord alone from low + this
    # line_following
    'error_1': (0.15, 0.03, 0.5),  # error set peaks: e1, e1+e2, e1+e2+e3 [m]
    'error_2': (0.15, 0.03, 0.5),
    'error_3': (0.3, 0.05, 1.0),
    'curv_1': (0.08, 0.01, 0.3),  # curvature set peaks: c1, c1+c2 [1/m]
    'curv_2': (0.12, 0.01, 0.4),
    'out_step': (0.135, 0.02, 0.4),  # output curvature set spacing [1/m]
    'out_growth': (1.0, 0.7, 1.6),  # each next output set's spacing x this
    'error_mix': (1.0, 0.3, 2.0),
    'curvature_mix': (0.0, -0.5, 2.0),
    'speed_0': (1.0, 0.6, 1.1),  # speed fraction for |error set| 0..3 (above 1: 1)
    'speed_1': (1.0, 0.4, 1.1),
    'speed_2': (0.75, 0.2, 1.0),
    'speed_3': (0.5, 0.1, 1.0),
    # sharp_curve
    'c_error_scale': (1.0, 0.5, 2.0),  # its error peaks = line_following's x this
    'angle_1': (0.3, 0.05, 0.8),  # angle set peaks: a1, a1+a2 [rad]
    'angle_2': (0.4, 0.05, 1.0),
    'c_error_mix': (1.0, 0.3, 2.0),
    'c_angle_mix': (0.0, -0.5, 2.0),
    'c_speed_0': (0.9, 0.2, 1.0),
    'c_speed_1': (0.8, 0.2, 1.0),
    'c_speed_2': (0.6, 0.1, 1.0),
    'c_speed_3': (0.4, 0.1, 1.0),
    # obstacle_avoidance
    'clearance_m': (0.4, 0.3, 0.8),
    'side_1': (0.3, 0.05, 0.6),  # side set peaks: s1, s1+s2, s1+s2+s3 [m]
    'side_2': (0.3, 0.05, 0.6),
    'side_3': (0.35, 0.05, 0.8),
    'ahead_mid_m': (2.0, 0.5, 4.0),  # the 'mid' ahead set's peak [m]
    'ahead_far_m': (4.0, 1.0, 6.0),  # beyond this (mid + it) nothing is asked [m]
    'mid_shift': (0.8, 0.0, 1.0),  # the shift asked at mid range, as a fraction of the full one
    'o_speed_near': (0.4, 0.1, 1.0),
    'o_speed_mid': (0.7, 0.2, 1.0),
    # the pass the law plans from the obstacle engine's shifts (fuzzy_controller parameters)
    'shift_ramp_m': (3.0, 1.0, 6.0),
    'shift_margin_m': (0.2, 0.0, 0.8),
    'shift_latch_m': (3.5, 0.5, 5.0),
    # supervisor memberships (agv_follower parameters)
    'curve_angle_low_rad': (0.5, 0.05, 0.8),
    'curve_angle_width_rad': (0.2, 0.02, 0.8),  # high = low + this
    'obstacle_near_m': (1.0, 0.3, 3.0),
    'obstacle_width_m': (2.0, 0.2, 5.0),  # far = near + this
}

HALF_WIDTH_M = default_description().body_half_width_m  # the cart body, as the URDF has it
_FAR_SIDE_M = 0.5  # the outermost side sets (no shift) lie this far beyond the last
_E = ['NB', 'NM', 'NS', 'ZE', 'PS', 'PM', 'PB']
_C = ['NB', 'NS', 'ZE', 'PS', 'PB']
_OUT = ['N4', 'N3', 'N2', 'N1', 'Z', 'P1', 'P2', 'P3', 'P4']
_SPEED = ['V0', 'V1', 'V2', 'V3']
_OPTIONS = {
    'and': 'min',
    'or': 'max',
    'implication': 'min',
    'aggregation': 'max',
    'defuzzification': 'centroid',
}


@dataclasses.dataclass(frozen=True)
class Design:
    values: dict[str, float] = dataclasses.field(
        default_factory=lambda: {k: v[0] for k, v in BOUNDS.items()}
    )

    def __post_init__(self) -> None:
        unknown = sorted(set(self.values) - set(BOUNDS))
        if unknown:
            msg = f'unknown design parameters {unknown} (known: {sorted(BOUNDS)})'
            raise ValueError(msg)
        full = {k: v[0] for k, v in BOUNDS.items()} | dict(self.values)
        for k, (_, lo, hi) in BOUNDS.items():
            full[k] = min(hi, max(lo, float(full[k])))
        object.__setattr__(self, 'values', full)

    def __getitem__(self, name: str) -> float:
        return self.values[name]

    def node_params(self) -> dict[str, float]:
        """The fuzzy_controller parameters this design sets besides its rule files."""
        v = self.values
        same = ['lookahead_m', 'lookahead_tight_m', 'curve_angle_low_rad', 'obstacle_near_m']
        same += ['shift_ramp_m', 'shift_margin_m', 'shift_latch_m']  # how the law plans a pass
        return {
            **{k: round(v[k], 4) for k in same},
            'curve_angle_high_rad': round(v['curve_angle_low_rad'] + v['curve_angle_width_rad'], 4),
            'obstacle_far_m': round(v['obstacle_near_m'] + v['obstacle_width_m'], 4),
            'lookahead_kappa_low_1pm': round(v['lookahead_kappa_low'], 4),
            'lookahead_kappa_high_1pm': round(
                v['lookahead_kappa_low'] + v['lookahead_kappa_width'], 4
            ),
            'arc_kappa_low_1pm': round(v['arc_kappa_low'], 4),
            'arc_kappa_high_1pm': round(v['arc_kappa_low'] + v['arc_kappa_width'], 4),
        }


def _peaks(steps: list[float]) -> list[float]:
    """Symmetric peaks -..., 0, ... from positive increments."""
    out, acc = [], 0.0
    for s in steps:
        acc += s
        out.append(acc)
    return [-p for p in reversed(out)] + [0.0] + out


def _tri_sets(names: list[str], peaks: list[float]) -> dict[str, list[Any]]:
    """Triangles from each peak to its neighbours; the end ones as wide again outward."""
    sets = {}
    for k, (n, p) in enumerate(zip(names, peaks, strict=True)):
        lo = peaks[k - 1] if k > 0 else p - (peaks[1] - peaks[0])
        hi = peaks[k + 1] if k + 1 < len(peaks) else p + (peaks[-1] - peaks[-2])
        sets[n] = ['trimf', _r(lo), _r(p), _r(hi)]
    return sets


def _r(x: float) -> float:
    return round(float(x), 5)


def _input(peaks: list[float], names: list[str], unit: str) -> dict[str, Any]:
    return {
        'universe': [_r(peaks[0]), _r(peaks[-1]), 101],
        'unit': unit,
        'sets': _tri_sets(names, peaks),
    }


def _curvature_output(v: dict[str, float]) -> dict[str, Any]:
    steps, s = [], v['out_step']
    for _ in range(4):
        steps.append(s)
        s *= v['out_growth']
    peaks = _peaks(steps)
    edge = peaks[-1] + (peaks[-1] - peaks[-2])
    return {
        'universe': [_r(-edge), _r(edge), 201],
        'unit': '1/m',
        'fallback': 0.0,
        'sets': _tri_sets(_OUT, peaks),
    }


def _speed_output(speeds: list[float]) -> dict[str, Any]:
    sets = {
        n: ['trimf', _r(s - 0.25), _r(s), _r(s + 0.25)] for n, s in zip(_SPEED, speeds, strict=True)
    }
    return {
        'universe': [-0.25, 1.25, 151],
        'unit': 'fraction of top speed',
        'fallback': 0.0,
        'sets': sets,
    }


def _table(second: str, names2: list[str], mix1: float, mix2: float) -> list[str]:
    rules = []
    for i, e in enumerate(_E):
        for j, c in enumerate(names2):
            k = round(mix1 * (i - 3) + mix2 * (j - len(names2) // 2))
            k = max(-4, min(4, k))
            rules.append(
                f'if error is {e} and {second} is {c} then path_curvature is {_OUT[k + 4]}, '
                f'speed is {_SPEED[abs(i - 3)]}'
            )
    return rules


def _steering(v: dict[str, float], curve: bool) -> dict[str, Any]:
    """line_following (error x curvature) or sharp_curve (error x angle, prefix ``c_``)."""
    pre, scale = ('c_', v['c_error_scale']) if curve else ('', 1.0)
    second, unit = ('angle', 'rad') if curve else ('curvature', '1/m')
    e = _peaks([v['error_1'] * scale, v['error_2'] * scale, v['error_3'] * scale])
    b = _peaks([v['angle_1'], v['angle_2']] if curve else [v['curv_1'], v['curv_2']])
    mix2 = v['c_angle_mix'] if curve else v['curvature_mix']
    return {
        'name': 'sharp_curve' if curve else 'line_following',
        'description': f'Line error and {second} to path curvature and speed (agv_fuzzy.design).',
        'options': _OPTIONS,
        'inputs': {'error': _input(e, _E, 'm'), second: _input(b, _C, unit)},
        'outputs': {
            'path_curvature': _curvature_output(v),
            'speed': _speed_output([v[f'{pre}speed_{k}'] for k in range(4)]),
        },
        'rules': _table(second, _C, v[f'{pre}error_mix'], mix2),
    }


def _obstacle(v: dict[str, float]) -> dict[str, Any]:
    side = _peaks([v['side_1'], v['side_2'], v['side_3']])
    need = HALF_WIDTH_M + v['clearance_m']
    outer = [side[0] - _FAR_SIDE_M, *side, side[-1] + _FAR_SIDE_M]
    mid, far = v['ahead_mid_m'], v['ahead_mid_m'] + v['ahead_far_m']
    ahead = {
        'near': ['trapmf', -1.0, 0.0, _r(0.5 * mid), _r(mid)],
        'mid': ['trimf', _r(0.5 * mid), _r(mid), _r(far)],
        'far': ['trapmf', _r(mid), _r(far), _r(far + 5.0), _r(far + 6.0)],
    }
    shift_sets: dict[str, list[Any]] = {'Z': ['trimf', -0.15, 0.0, 0.15]}
    # Beyond the outer sets, an echo is clear of the body wherever it is ahead: no shift, no
    # slowing (a barrel 2 m beside the line must not move the cart).
    rules = [f'if side is {n} then shift is Z, speed is FAR' for n in ('NF', 'PF')]
    for k, (name, n) in enumerate(zip(_E, side, strict=True)):
        # An echo right of the line (n <= 0) is passed on the left: shift so the body's right
        # side clears it; an echo left of it, on the right. A shift of zero needs no set.
        full = max(0.0, n + need) if k <= 3 else min(0.0, n - need)
        for a, frac, sp in (('near', 1.0, 'near'), ('mid', v['mid_shift'], 'mid')):
            s = full * frac
            term = f'S_{name}_{a}'
            shift_sets[term] = ['trimf', _r(s - 0.15), _r(s), _r(s + 0.15)]
            rules.append(
                f'if side is {name} and ahead is {a} then shift is {term}, speed is {sp.upper()}'
            )
        rules.append(f'if side is {name} and ahead is far then shift is Z, speed is FAR')
    speed_sets = {
        'NEAR': [
            'trimf',
            _r(v['o_speed_near'] - 0.25),
            _r(v['o_speed_near']),
            _r(v['o_speed_near'] + 0.25),
        ],
        'MID': [
            'trimf',
            _r(v['o_speed_mid'] - 0.25),
            _r(v['o_speed_mid']),
            _r(v['o_speed_mid'] + 0.25),
        ],
        'FAR': ['trimf', 0.75, 1.0, 1.25],
    }
    return {
        'name': 'obstacle_avoidance',
        'description': "An echo's side of the line and gap ahead to a shift of the followed "
        'line and a speed (agv_fuzzy.design).',
        'options': _OPTIONS,
        'inputs': {
            'side': _input(outer, ['NF', *_E, 'PF'], 'm'),
            'ahead': {'universe': [0.0, _r(far + 1.0), 101], 'unit': 'm', 'sets': ahead},
        },
        'outputs': {
            'shift': {
                'universe': [-1.5, 1.5, 301],
                'unit': 'm',
                'fallback': 0.0,
                'sets': shift_sets,
            },
            'speed': {
                'universe': [-0.25, 1.25, 151],
                'unit': 'fraction of top speed',
                'fallback': 0.0,
                'sets': speed_sets,
            },
        },
        'rules': rules,
    }


def rulebase_texts(design: Design) -> dict[str, str]:
    """File name -> YAML text of the three rule bases."""
    v = design.values
    head = '# Generated by agv_fuzzy.design from the parameters in fuzzy_design.yaml.\n'
    out = {}
    for fname, build in (
        ('line_following.rules.yaml', lambda v: _steering(v, curve=False)),
        ('sharp_curve.rules.yaml', lambda v: _steering(v, curve=True)),
        ('obstacle_avoidance.rules.yaml', _obstacle),
    ):
        out[fname] = head + yaml.safe_dump(
            build(v), sort_keys=False, width=100, default_flow_style=None
        )
    return out


def rulebases(design: Design) -> dict[str, RuleBase]:
    return {k: loads_rulebase(t, k) for k, t in rulebase_texts(design).items()}


def load_design(path: str | Path) -> Design:
    """A design file (``design:`` mapping of parameter -> value; missing ones default)."""
    from agv_common.errors import ConfigError

    try:
        data = yaml.safe_load(Path(path).read_text())
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as err:
        msg = f'{path}: cannot read the design: {err}'
        raise ConfigError(msg) from None
    if not isinstance(data, dict) or not isinstance(data.get('design'), dict):
        msg = f"{path}: expected a mapping with a 'design' mapping of parameter: value"
        raise ConfigError(msg)
    values = data['design']
    bad = [k for k, v in values.items() if isinstance(v, bool) or not isinstance(v, int | float)]
    if bad:
        msg = f'{path}: design values must be numbers: {bad}'
        raise ConfigError(msg)
    try:
        return Design(dict(values))
    except ValueError as err:
        raise ConfigError(f'{path}: {err}') from None


def write_design(design: Design, out_dir: str | Path, note: str = '') -> list[Path]:
    """Write the design (fuzzy_design.yaml) and its three rule files into ``out_dir``; the node
    parameters it sets are ``design.node_params()`` (``with_params`` puts them in a params
    file's text)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name, text in rulebase_texts(design).items():
        (out / name).write_text(text)
        written.append(out / name)
    head = f'# {note}\n' if note else ''
    doc = {'design': {k: round(v, 5) for k, v in design.values.items()}}
    (out / 'fuzzy_design.yaml').write_text(head + yaml.safe_dump(doc, sort_keys=False))
    return [*written, out / 'fuzzy_design.yaml']


def with_params(text: str, params: dict[str, float], name: str = 'params file') -> str:
    """``text`` (a params file) with these ``key: value`` lines rewritten, its comments kept; a
    key the file does not have is an error (the file lists every parameter)."""
    import re

    lines = text.splitlines(keepends=True)
    for key, value in params.items():
        pat = re.compile(rf'^(\s+{re.escape(key)}:\s*)([^#\n]*?)(\s*(#.*)?)$')
        hits = [i for i, line in enumerate(lines) if pat.match(line.rstrip('\n'))]
        if len(hits) != 1:
            msg = f'{name}: expected one line for {key!r}, found {len(hits)}'
            raise ValueError(msg)
        i = hits[0]
        m = pat.match(lines[i].rstrip('\n'))
        assert m is not None
        lines[i] = f'{m.group(1)}{value}{m.group(3)}\n'
    return ''.join(lines)


def main(argv: list[str] | None = None) -> int:
    """``python -m agv_fuzzy.design DESIGN.yaml OUT_DIR``: the rule files of a design, and its
    node parameters into OUT_DIR/fuzzy_controller.yaml where that file is (the package's config
    directory: shipping a design is this one command). A params file that lacks one of the
    design's parameters is refused before anything is written."""
    from agv_common.errors import ConfigError

    ap = argparse.ArgumentParser(prog='python -m agv_fuzzy.design', description=main.__doc__)
    ap.add_argument('design', help="a design file ('design:' parameter: value)")
    ap.add_argument('out_dir')
    a = ap.parse_args(argv)
    try:
        design = load_design(a.design)
        params = Path(a.out_dir) / 'fuzzy_controller.yaml'
        # Checked before anything is written: a design ships whole or not at all.
        text = None
        if params.is_file():
            text = with_params(params.read_text(), design.node_params(), str(params))
        for p in write_design(design, a.out_dir):
            print(p)
        if text is not None:
            params.write_text(text)
            print(params)
    except (ConfigError, OSError, ValueError) as err:
        print(f'design: {err}', file=sys.stderr)
        return 2
    return 0


if __name__ == '__main__':
    sys.exit(main())
