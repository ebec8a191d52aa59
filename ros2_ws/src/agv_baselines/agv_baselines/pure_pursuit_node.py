"""The ``pure_pursuit`` node: the PurePursuit core in the follower shell."""

from __future__ import annotations

import sys
from typing import Any

from agv_baselines.pure_pursuit import PurePursuit, PurePursuitConfig
from agv_common.ros import node_main
from agv_follower.node import FollowerNode

__all__ = ['PurePursuitNode', 'main']


class PurePursuitNode(FollowerNode[PurePursuitConfig]):
    """Line pose and sonar ranges in, ``cmd_vel`` out, at ``rate_hz`` on the node clock."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('pure_pursuit', PurePursuitConfig, PurePursuit, **kwargs)


def main(args: list[str] | None = None) -> None:
    sys.exit(node_main(PurePursuitNode, args))


if __name__ == '__main__':
    main()
