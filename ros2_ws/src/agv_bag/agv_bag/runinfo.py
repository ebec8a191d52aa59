"""What a recorded run was, from its bag's ``custom_data``: the nodes a replay starts again.

``agv_eval``'s runner stores ``agv.replay`` (the perception and control nodes with the run's
overrides, the course's speed limit among them) and ``agv.run`` (course, controller, seed). A
replay that starts the controller with its defaults instead drives another run: at 2.2 m/s where
the course allowed 1.8, only 2 of 447 commands matched.

``python -m agv_bag.runinfo BAG`` prints one node a line, ``package executable -p name:=value
...``, for scripts/replay; ``--run`` prints ``agv.run``; ``--lockstep`` prints the controller's
answer as the player's ``lockstep_topics`` entry (``cmd_vel TYPE PERIOD_S``: its rate and
``use_stamped`` from its params file and the run's overrides), as cart_sim held it in the run;
``--has-clock`` prints ``yes`` if the bag recorded ``/clock``.
"""

from __future__ import annotations

import json
import shlex
import sys
from pathlib import Path
from typing import Any

from agv_bag.bagfile import bag_info
from agv_bag.errors import BagError
from agv_common.cmd_vel import TYPE_NAMES
from agv_common.share import share_path

__all__ = ['PERCEPTION', 'controller_answer', 'custom_data', 'main', 'replay_launches']

# The replayed nodes that are not the controller: their outputs are the controller's recorded
# inputs, which the replay feeds it from the bag (scripts/replay).
PERCEPTION = ('line_tracker',)


def custom_data(bag: str | Path) -> dict[str, str]:
    """The ``custom_data`` of a bag's metadata ({} when it has none)."""
    return bag_info(bag).custom


def replay_launches(bag: str | Path) -> list[dict[str, Any]]:
    """``[{'package', 'executable', 'overrides'}, ...]`` of the recorded run; [] if not stored."""
    text = custom_data(bag).get('agv.replay')
    if not text:
        return []
    try:
        launches = json.loads(text)
        return [
            {
                'package': str(n['package']),
                'executable': str(n['executable']),
                'overrides': dict(n.get('overrides') or {}),
            }
            for n in launches
        ]
    except (ValueError, TypeError, KeyError) as err:
        msg = f'{bag}: custom_data agv.replay is malformed: {err}'
        raise BagError(msg) from None


def controller_answer(launch: dict[str, Any], params: dict[str, Any]) -> str:
    """``'cmd_vel TYPE PERIOD_S'`` of a controller ``launch`` (``replay_launches``) whose params
    file holds ``params`` (its ``ros__parameters``): rate_hz 20 and TwistStamped unless set."""
    values = {**params, **launch['overrides']}
    rate = float(values.get('rate_hz', 20.0))
    if not rate > 0.0:
        msg = f'{launch["executable"]}: rate_hz {rate} is not positive'
        raise BagError(msg)
    return f'cmd_vel {TYPE_NAMES[bool(values.get("use_stamped", True))]} {1.0 / rate:.9g}'


def _params(package: str, executable: str) -> dict[str, Any]:
    import yaml

    path = share_path(package, 'config', f'{executable}.yaml')
    doc = yaml.safe_load(path.read_text()) or {}
    return dict((doc.get(executable) or {}).get('ros__parameters') or {})


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if not args or args[0].startswith('-'):
        print('usage: python -m agv_bag.runinfo BAG [--run]', file=sys.stderr)
        return 2
    try:
        if '--run' in args[1:]:
            print(custom_data(args[0]).get('agv.run', '{}'))
            return 0
        if '--has-clock' in args[1:]:
            topics = {t.name for t in bag_info(args[0]).topics}
            print('yes' if '/clock' in topics else 'no')
            return 0
        if '--lockstep' in args[1:]:
            for n in replay_launches(args[0]):
                if n['executable'] not in PERCEPTION:
                    print(controller_answer(n, _params(n['package'], n['executable'])))
            return 0
        for n in replay_launches(args[0]):
            params = [f'{k}:={json.dumps(v)}' for k, v in n['overrides'].items()]
            words = [n['package'], n['executable'], *(x for p in params for x in ('-p', p))]
            print(shlex.join(words))
    except BagError as err:
        print(f'runinfo: {err}', file=sys.stderr)
        return 2
    return 0


if __name__ == '__main__':
    sys.exit(main())
