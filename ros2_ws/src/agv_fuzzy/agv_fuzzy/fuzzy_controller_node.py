"""The ``fuzzy_controller`` node: the fuzzy steering law in the agv_follower shell."""

from __future__ import annotations

import sys
from typing import Any

from agv_common.errors import ConfigError
from agv_common.ros import node_main
from agv_follower.node import FollowerNode
from agv_fuzzy.controller import ControllerConfig, FuzzyLaw, load_engines
from agv_fuzzy.errors import RuleBaseError

__all__ = ['FuzzyControllerNode', 'main']


def make_law(cfg: ControllerConfig) -> FuzzyLaw:
    try:
        engines = load_engines(cfg)
    except RuleBaseError as err:
        raise ConfigError(str(err)) from None
    return FuzzyLaw(cfg, *engines)


class FuzzyControllerNode(FollowerNode[ControllerConfig]):
    """Line and sonar ranges in, ``cmd_vel`` out, at ``rate_hz`` on the node clock."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('fuzzy_controller', ControllerConfig, make_law, **kwargs)


def main(args: list[str] | None = None) -> None:
    sys.exit(node_main(FuzzyControllerNode, args))


if __name__ == '__main__':
    main()
