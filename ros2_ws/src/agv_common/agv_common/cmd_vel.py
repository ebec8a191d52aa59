"""``cmd_vel`` as Twist or TwistStamped, one choice for every node of a graph.

TwistStamped is the default (Jazzy's ``diff_drive_controller`` takes it; the stamp lets a driver
see how old a command is): the controllers publish it with the stamp and ``base_link``, and every
consumer (``galil_servo``, ``run_logger``, the recorder, ``cart_sim``'s lockstep) subscribes to the
same type, chosen by the same ``use_stamped`` parameter. Twist stays an option for older drivers.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from geometry_msgs.msg import Twist, TwistStamped

from agv_common.stamps import stamp_ns

__all__ = [
    'TYPE_NAMES',
    'cmd_vel_message',
    'cmd_vel_type',
    'stamp_of',
    'subscribe_cmd_vel',
    'twist_of',
]

TYPE_NAMES = {True: 'geometry_msgs/msg/TwistStamped', False: 'geometry_msgs/msg/Twist'}


def cmd_vel_type(stamped: bool) -> type[Twist] | type[TwistStamped]:
    return TwistStamped if stamped else Twist


def twist_of(msg: Twist | TwistStamped) -> Twist:
    return msg.twist if isinstance(msg, TwistStamped) else msg


def cmd_vel_message(
    stamped: bool, speed_mps: float, yaw_rate_rps: float, stamp: Any = None
) -> Twist | TwistStamped:
    """The command as the graph's type: linear.x and angular.z, stamped in ``base_link``."""
    twist = Twist()
    twist.linear.x = float(speed_mps)
    twist.angular.z = float(yaw_rate_rps)
    if not stamped:
        return twist
    out = TwistStamped()
    if stamp is not None:
        out.header.stamp = stamp
    out.header.frame_id = 'base_link'
    out.twist = twist
    return out


def stamp_of(msg: Twist | TwistStamped) -> int | None:
    """A TwistStamped's stamp in nanoseconds; None for a Twist or an unset (zero) stamp."""
    if isinstance(msg, Twist):
        return None
    ns = stamp_ns(msg.header.stamp)
    return ns if ns > 0 else None


def subscribe_cmd_vel(
    node: Any,
    stamped: bool,
    callback: Callable[[Twist, int | None], None],
    qos: Any = 10,
) -> Any:
    """A ``cmd_vel`` subscription of the graph's type whose callback gets the Twist either way,
    with ``stamp_of`` the message."""
    return node.create_subscription(
        cmd_vel_type(stamped), 'cmd_vel', lambda m: callback(twist_of(m), stamp_of(m)), qos
    )
