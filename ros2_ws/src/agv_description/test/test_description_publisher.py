"""description_publisher in process: a late subscriber gets the URDF and every fixed frame; the
wheels turn on /tf as joint_states says."""

from __future__ import annotations

import math

import pytest
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from tf2_msgs.msg import TFMessage

from agv_common.errors import ConfigError
from agv_common.testing import ros_graph
from agv_common.transforms import yaw_of
from agv_description.cart import default_description
from agv_description.description_publisher_node import DescriptionPublisherNode

LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)


def test_the_urdf_and_the_fixed_frames_reach_a_late_subscriber_and_the_wheels_turn() -> None:
    cart = default_description()
    with ros_graph() as g:
        g.add(DescriptionPublisherNode(context=g.context))
        probe = g.node('probe')  # created after the publisher has sent: transient local
        static: list[TFMessage] = []
        urdf: list[String] = []
        tf: list[TFMessage] = []
        probe.create_subscription(TFMessage, '/tf_static', static.append, LATCHED)
        probe.create_subscription(String, '/robot_description', urdf.append, LATCHED)
        probe.create_subscription(TFMessage, '/tf', tf.append, 10)
        assert g.spin_until(lambda: bool(static) and bool(urdf))
        assert urdf[0].data == cart.urdf
        frames = {(t.header.frame_id, t.child_frame_id): t for t in static[0].transforms}
        for s in cart.sonars:
            t = frames['base_link', s.frame]
            assert (t.transform.translation.x, t.transform.translation.y) == (s.x_m, s.y_m)
            assert yaw_of(t.transform.rotation) == pytest.approx(s.yaw_rad)
        assert ('camera_link', 'camera_optical_link') in frames
        cam = frames['base_link', 'camera_link'].transform.translation
        assert (cam.x, cam.y, cam.z) == cart.camera_xyz_m

        joints = probe.create_publisher(JointState, 'joint_states', 10)
        js = JointState(name=['left_wheel_joint', 'right_wheel_joint'], position=[math.pi, 0.5])
        assert g.spin_until(lambda: joints.get_subscription_count() > 0)
        joints.publish(js)
        assert g.spin_until(lambda: bool(tf))
        wheels = {t.child_frame_id: t.transform for t in tf[0].transforms}
        left = wheels['left_wheel_link']
        assert left.translation.y == pytest.approx(cart.track_m / 2)
        assert abs(left.rotation.y) == pytest.approx(1.0)  # half a turn about y
        assert wheels['right_wheel_link'].rotation.y == pytest.approx(math.sin(0.25))


def test_a_broken_description_file_stops_the_node_at_start(tmp_path) -> None:
    bad = tmp_path / 'cart.urdf'
    bad.write_text('<robot name="x"><joint name="camera_joint"', encoding='utf-8')
    with ros_graph() as g, pytest.raises(ConfigError, match='not XML'):
        DescriptionPublisherNode(
            context=g.context,
            parameter_overrides=[Parameter('description_file', value=str(bad))],
        )
