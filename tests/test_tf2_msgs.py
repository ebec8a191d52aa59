"""tf2_msgs from the workspace (ros2_ws/src/tf2_msgs) or a ROS install, used through rclpy.

scripts/_env.sh builds the interface package and sources its install, so the import below finds it;
where a ROS install provides tf2_msgs the workspace skips its copy and the install's is imported.
"""

from __future__ import annotations

from geometry_msgs.msg import TransformStamped
from rclpy.qos import DurabilityPolicy, QoSProfile
from rosbags.typesys import Stores, get_typestore
from tf2_msgs.action import LookupTransform
from tf2_msgs.msg import TF2Error, TFMessage
from tf2_msgs.srv import FrameGraph

from agv_common.testing import ros_graph


def _transform(parent: str, child: str, x: float) -> TransformStamped:
    t = TransformStamped()
    t.header.frame_id = parent
    t.child_frame_id = child
    t.transform.translation.x = x
    t.transform.rotation.w = 1.0
    return t


def test_the_interfaces_have_the_upstream_fields() -> None:
    assert TFMessage.get_fields_and_field_types() == {
        'transforms': 'sequence<geometry_msgs/TransformStamped>'
    }
    assert TF2Error.TRANSFORM_ERROR == 6
    assert FrameGraph.Response().frame_yaml == ''
    goal = LookupTransform.Goal(target_frame='odom', source_frame='base_link')
    assert not goal.advanced
    assert isinstance(LookupTransform.Result().error, TF2Error)


def test_a_tf_message_goes_from_a_publisher_to_a_subscriber() -> None:
    sent = TFMessage(
        transforms=[_transform('odom', 'base_link', 1.5), _transform('base_link', 'sonar', 0.2)]
    )
    with ros_graph() as g:
        node = g.node('tf_probe')
        got: list[TFMessage] = []
        node.create_subscription(TFMessage, 'tf', got.append, 10)
        pub = node.create_publisher(TFMessage, 'tf', 10)
        node.create_timer(0.05, lambda: pub.publish(sent))
        assert g.spin_until(lambda: bool(got), timeout_s=20.0), 'no TFMessage arrived'
        [info] = node.get_publishers_info_by_topic('tf')
        wire_hash = info.topic_type_hash
    assert got[0] == sent
    assert [t.child_frame_id for t in got[0].transforms] == ['base_link', 'sonar']
    assert got[0].transforms[0].transform.translation.x == 1.5
    # The type hash on the wire is that of Jazzy's tf2_msgs/msg/TFMessage (as rosbags computes it
    # from the upstream definition), so nodes of a ROS install match these publishers.
    jazzy = get_typestore(Stores.ROS2_JAZZY)
    assert str(wire_hash) == jazzy.hash_rihs01('tf2_msgs/msg/TFMessage')


def test_tf_static_reaches_a_late_subscriber() -> None:
    latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    with ros_graph() as g:
        node = g.node('tf_static_probe')
        pub = node.create_publisher(TFMessage, 'tf_static', latched)
        pub.publish(TFMessage(transforms=[_transform('base_link', 'camera', 0.3)]))
        got: list[TFMessage] = []
        node.create_subscription(TFMessage, 'tf_static', got.append, latched)
        assert g.spin_until(lambda: bool(got), timeout_s=20.0), 'tf_static was not latched'
    assert got[0].transforms[0].child_frame_id == 'camera'
