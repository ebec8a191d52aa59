"""The ``stanley`` node: the Stanley core (agv_baselines.stanley) in the follower shell."""

from __future__ import annotations

import sys
from typing import Any

from agv_baselines.stanley import Stanley, StanleyConfig
from agv_common.ros import node_main
from agv_follower.node import FollowerNode

__all__ = ['StanleyNode', 'main']


class StanleyNode(FollowerNode[StanleyConfig]):
    """Line pose and sonar ranges in, ``cmd_vel`` out, at ``rate_hz`` on the node clock."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('stanley', StanleyConfig, Stanley, **kwargs)


def main(args: list[str] | None = None) -> None:
    sys.exit(node_main(StanleyNode, args))


if __name__ == '__main__':
    main()
