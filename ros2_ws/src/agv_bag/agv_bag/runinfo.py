"""What a recorded run was, from its bag's ``custom_data``: the nodes a replay starts again.

``agv_eval``'s runner stores ``agv.replay`` (the perception and control nodes with the run's
overrides, the course's speed limit among them) and ``agv.run`` (course, controller, seed). A
replay that starts the controller with its defaults instead drives another run: at 2.2 m/s where
the course allowed 1.8, only 2 of 447 commands matched.

``python -m agv_bag.runinfo BAG`` prints one node a line, ``package executable -p name:=value
...``, for scripts/replay; ``--run`` prints ``agv.run``.
"""

from __future__ import annotations

import json
import shlex
import sys
from pathlib import Path
from typing import Any

from agv_bag.bagfile import bag_info
from agv_bag.errors import BagError

__all__ = ['custom_data', 'main', 'replay_launches']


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


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if not args or args[0].startswith('-'):
        print('usage: python -m agv_bag.runinfo BAG [--run]', file=sys.stderr)
        return 2
    try:
        if '--run' in args[1:]:
            print(custom_data(args[0]).get('agv.run', '{}'))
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
