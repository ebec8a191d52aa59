"""``description_publisher``: the cart's URDF on ``/robot_description`` and its fixed joints on
``/tf_static`` (both transient local, as robot_state_publisher offers them, so a late subscriber
such as RViz or Foxglove gets them), and the wheel joints from ``joint_states`` on ``/tf``.

On a real ROS 2 install ``robot_state_publisher`` does the same from this URDF; this node keeps
the stack whole where only the PyPI wheels are installed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from geometry_msgs.msg import TransformStamped
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from tf2_msgs.msg import TFMessage

from agv_common.config import param
from agv_common.errors import ConfigError
from agv_common.ros import declare_config, node_main
from agv_common.transforms import quaternion_multiply
from agv_description.cart import Joint, default_urdf_path, load_description

__all__ = ['DescriptionPublisherConfig', 'DescriptionPublisherNode', 'main', 'transform']

LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)


@dataclass(frozen=True)
class DescriptionPublisherConfig:
    description_file: str = param('', "the cart's URDF; empty: agv_description's agv_cart.urdf")


def transform(joint: Joint, stamp: Any, angle_rad: float = 0.0) -> TransformStamped:
    """The joint's parent -> child transform; a moving joint turned by ``angle_rad`` about its
    axis (in the joint frame, after the origin's rotation, as URDF defines it)."""
    t = TransformStamped()
    t.header.stamp = stamp
    t.header.frame_id = joint.parent
    t.child_frame_id = joint.child
    t.transform.translation.x, t.transform.translation.y, t.transform.translation.z = joint.xyz
    q = joint.quaternion
    if angle_rad:
        ax, ay, az = joint.axis  # unit length
        s = math.sin(angle_rad / 2.0)
        q = quaternion_multiply(q, (ax * s, ay * s, az * s, math.cos(angle_rad / 2.0)))
    r = t.transform.rotation
    r.x, r.y, r.z, r.w = q
    return t


class DescriptionPublisherNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__('description_publisher', **kwargs)
        self.cfg = declare_config(self, DescriptionPublisherConfig)
        path = self.cfg.description_file or str(default_urdf_path())
        self.description = load_description(path)  # ConfigError: one line, exit status 2
        if not self.description.fixed_joints:
            msg = f'{path}: no fixed joints to publish'
            raise ConfigError(msg)
        self._wheels = {j.name: j for j in self.description.wheel_joints}
        self.create_publisher(String, '/robot_description', LATCHED).publish(
            String(data=self.description.urdf)
        )
        stamp = self.get_clock().now().to_msg()
        static = TFMessage(transforms=[transform(j, stamp) for j in self.description.fixed_joints])
        self._static = self.create_publisher(TFMessage, '/tf_static', LATCHED)
        self._static.publish(static)
        self._tf = self.create_publisher(TFMessage, '/tf', 100)
        self.create_subscription(JointState, 'joint_states', self._on_joints, 10)
        self.get_logger().info(
            f'{path}: {len(static.transforms)} fixed frames on /tf_static, '
            f'wheels {sorted(self._wheels)} from joint_states'
        )

    def _on_joints(self, msg: JointState) -> None:
        out = [
            transform(self._wheels[name], msg.header.stamp, pos)
            for name, pos in zip(msg.name, msg.position, strict=False)
            if name in self._wheels and math.isfinite(pos)
        ]
        if out:
            self._tf.publish(TFMessage(transforms=out))


def main(args: list[str] | None = None) -> int:
    return node_main(lambda: DescriptionPublisherNode(), args)
