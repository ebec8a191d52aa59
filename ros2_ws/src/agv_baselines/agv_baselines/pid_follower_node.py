"""The ``pid_follower`` node: the PidFollower core in the follower shell."""

from __future__ import annotations

import sys
from typing import Any

from agv_baselines.pid_follower import PidFollower, PidFollowerConfig
from agv_common.ros import node_main
from agv_follower.node import FollowerNode

__all__ = ['PidFollowerNode', 'main']


class PidFollowerNode(FollowerNode[PidFollowerConfig]):
    """Line pose and sonar ranges in, ``cmd_vel`` out, at ``rate_hz`` on the node clock."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('pid_follower', PidFollowerConfig, PidFollower, **kwargs)


def main(args: list[str] | None = None) -> None:
    sys.exit(node_main(PidFollowerNode, args))


if __name__ == '__main__':
    main()
