"""The recorder in process: what it stores is what rosbag2 on Jazzy would store."""

from __future__ import annotations

from pathlib import Path

import yaml
from geometry_msgs.msg import Twist
from mcap.reader import make_reader
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile

from agv_bag.bagfile import bag_info, read_bag
from agv_bag.recorder_node import RecorderNode
from agv_common.testing import ros_graph


def test_names_offered_qos_distro_type_hash_and_custom_data_are_rosbag2s(tmp_path: Path) -> None:
    bag = tmp_path / 'bag'
    with ros_graph() as g:
        probe = g.node('probe')
        offered = QoSProfile(depth=7, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        pub = probe.create_publisher(Twist, 'cmd_vel', offered)
        rec = g.add(
            RecorderNode(
                context=g.context,
                parameter_overrides=[
                    Parameter('output', value=str(bag)),
                    Parameter('topics', value=['cmd_vel']),
                    Parameter('custom_data', value=['agv.run={"course": "curved"}']),
                ],
            )
        )
        assert g.spin_until(lambda: rec._subs['cmd_vel'].get_publisher_count() > 0, 10.0)
        for i in range(50):
            t = Twist()
            t.linear.x = float(i)
            pub.publish(t)
            g.spin_until(lambda: False, 0.002)
        assert g.spin_until(lambda: rec.received['cmd_vel'] == 50, 10.0)
        rec.close()
        assert rec._collect()[0][3]['dropped'] == 0
    info = bag_info(bag)
    (topic,) = info.topics
    assert topic.name == '/cmd_vel' and topic.count == 50
    qos = topic.qos[0]
    # The publisher's, as discovery shows it (DDS does not carry history or depth: rosbag2 stores
    # the same); the recorder itself subscribes volatile.
    assert qos.durability.name == 'TRANSIENT_LOCAL' and qos.reliability.name == 'RELIABLE'
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['ros_distro'] == 'jazzy'
    assert meta['custom_data'] == {'agv.run': '{"course": "curved"}'}
    with open(next(bag.glob('*.mcap')), 'rb') as f:
        (channel,) = make_reader(f).get_summary().channels.values()
    assert channel.topic == '/cmd_vel'
    assert channel.metadata['topic_type_hash'].startswith('RIHS01_')
    assert [r.t_ns for r in read_bag(bag)] == sorted(r.t_ns for r in read_bag(bag))
