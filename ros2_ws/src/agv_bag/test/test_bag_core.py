"""Bag cores without rclpy.init: writing, reading (rosbags, mcap), repair, playback timing."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from geometry_msgs.msg import PoseStamped, Twist
from mcap.reader import make_reader
from rosbags.interfaces import QosLiveliness
from rosbags.rosbag2 import Reader

from agv_bag.bagfile import BagWriter, Record, bag_info, make_qos, read_bag
from agv_bag.errors import BagError, CorruptRecordError, RepairError, UnknownTypeError
from agv_bag.playback import (
    Lockstep,
    Playback,
    PlayerConfig,
    clock_record_ns,
    parse_lockstep,
    parse_remaps,
)
from agv_bag.recorder import RecorderConfig, resolve_types
from agv_bag.repair import repair
from agv_bag.serde import decode, encode

BEST_EFFORT = make_qos(reliable=False, depth=5)


def _twist(v: float) -> bytes:
    t = Twist()
    t.linear.x = float(v)
    return encode(t)


def _write(path: Path, n: int = 10, storage: str = 'mcap', dt_ns: int = 100_000_000) -> None:
    w = BagWriter(path, storage)
    w.add_topic('cmd_vel', 'geometry_msgs/Twist')
    w.add_topic('line/pose', 'geometry_msgs/msg/PoseStamped', [BEST_EFFORT])
    for i in range(n):
        w.write('cmd_vel', 1_000_000_000 + i * dt_ns, _twist(0.1 * i))
        w.write('line/pose', 1_000_000_000 + i * dt_ns + 1, encode(PoseStamped()))
    w.close()
    w.close()  # idempotent


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_written_bag_reads_back_in_order_with_qos_and_version_9(
    tmp_path: Path, storage: str
) -> None:
    _write(tmp_path / 'b', storage=storage)
    info = bag_info(tmp_path / 'b')
    assert info.count == 20
    topics = {t.name: t for t in info.topics}
    assert topics['line/pose'].qos == [BEST_EFFORT]
    assert 'version: 9' in (tmp_path / 'b' / 'metadata.yaml').read_text()
    recs = list(read_bag(tmp_path / 'b', ['cmd_vel']))
    assert [decode(r.data, r.msgtype).linear.x for r in recs] == [0.1 * i for i in range(10)]
    assert [r.t_ns for r in recs] == sorted(r.t_ns for r in recs)
    assert 'ros_distro: jazzy' in (tmp_path / 'b' / 'metadata.yaml').read_text()
    if storage == 'sqlite3':  # rosbag2's own tables say which distro wrote the bag
        import sqlite3

        db = sqlite3.connect(tmp_path / 'b' / 'b.db3')
        try:
            assert db.execute('SELECT ros_distro FROM schema').fetchone() == ('jazzy',)
            (meta,) = db.execute('SELECT metadata FROM metadata').fetchone()
            assert 'ros_distro: jazzy' in meta
        finally:
            db.close()


def test_mcap_reader_reads_the_bag_and_decodes_schemas(tmp_path: Path) -> None:
    _write(tmp_path / 'b', n=3)
    with (tmp_path / 'b' / 'b.mcap').open('rb') as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None
        assert {c.topic for c in summary.channels.values()} == {'cmd_vel', 'line/pose'}
        assert {s.name for s in summary.schemas.values()} == {
            'geometry_msgs/msg/Twist',
            'geometry_msgs/msg/PoseStamped',
        }
        assert all(s.encoding == 'ros2msg' and s.data for s in summary.schemas.values())
        msgs = list(reader.iter_messages(topics=['cmd_vel']))
    assert [decode(m.data, 'geometry_msgs/msg/Twist').linear.x for _, _, m in msgs] == [
        0.0,
        0.1,
        0.2,
    ]


def test_rosbags_reader_opens_the_bag_directory(tmp_path: Path) -> None:
    _write(tmp_path / 'b', n=4)
    with Reader(tmp_path / 'b') as r:
        assert r.message_count == 8
        assert {c.msgtype for c in r.connections} == {
            'geometry_msgs/msg/Twist',
            'geometry_msgs/msg/PoseStamped',
        }


def test_writer_refuses_bad_storage_unknown_types_and_unadded_topics(tmp_path: Path) -> None:
    with pytest.raises(BagError, match='storage'):
        BagWriter(tmp_path / 'x', 'parquet')
    w = BagWriter(tmp_path / 'y')
    with pytest.raises(UnknownTypeError, match='not in the ROS 2 Jazzy'):
        w.add_topic('a', 'nope_msgs/msg/Nope')
    with pytest.raises(UnknownTypeError, match='pkg/msg/Name'):
        w.add_topic('a', 'Twist')
    with pytest.raises(BagError, match='not added'):
        w.write('a', 0, b'')
    w.close()
    with pytest.raises(BagError, match='exists'):
        BagWriter(tmp_path / 'y')


def test_decode_reports_a_corrupt_record() -> None:
    with pytest.raises(CorruptRecordError, match='does not deserialise as'):
        decode(b'\x00\x01\x00\x00garbage', 'geometry_msgs/msg/Twist')


def test_flushed_chunks_survive_a_cut_file_and_repair_rebuilds_them(tmp_path: Path) -> None:
    w = BagWriter(tmp_path / 'k')
    w.add_topic('cmd_vel', 'geometry_msgs/msg/Twist')
    for i in range(5):
        w.write('cmd_vel', i, _twist(i))
    w.flush()
    for i in range(5, 8):
        w.write('cmd_vel', i, _twist(i))  # pending chunk: what a hard kill loses
    mcap = tmp_path / 'k' / 'k.mcap'
    cut = mcap.read_bytes()  # the file as a kill would leave it, flushed chunks only
    w.close()
    killed = tmp_path / 'killed'
    killed.mkdir()
    (killed / 'killed.mcap').write_bytes(cut + b'\x05\x40\x00')  # plus a torn record
    with pytest.raises(BagError, match='cannot open'):
        bag_info(killed)
    report = repair(killed)
    assert report.messages == 5 and report.stopped_at
    recs = list(read_bag(report.output))
    assert [decode(r.data, r.msgtype).linear.x for r in recs] == [0.0, 1.0, 2.0, 3.0, 4.0]
    with pytest.raises(RepairError, match=r'no \.mcap or \.db3'):
        repair(tmp_path / 'nothing')


def test_recorder_types_come_from_params_then_graph_then_table() -> None:
    cfg = RecorderConfig(topics=['cmd_vel', 'x/y', 'camera/image_raw'], types=['', '', ''])
    graph = [('/cmd_vel', ['geometry_msgs/msg/TwistStamped']), ('/x/y', ['std_msgs/msg/String'])]
    assert resolve_types(cfg, graph) == {
        'cmd_vel': 'geometry_msgs/msg/TwistStamped',
        'x/y': 'std_msgs/msg/String',
        'camera/image_raw': 'sensor_msgs/msg/Image',
    }
    assert resolve_types(cfg)['x/y'] is None
    with pytest.raises(BagError, match='storage'):
        RecorderConfig(storage='csv').check()
    with pytest.raises(BagError, match="'types' has 1 entries"):
        RecorderConfig(topics=['a', 'b'], types=['std_msgs/msg/String']).check()


def _playback(tmp_path: Path, **kw: object) -> Playback:
    _write(tmp_path / 'p', n=10)  # cmd_vel at 1.0, 1.1, ... 1.9 s
    cfg = PlayerConfig(bag=str(tmp_path / 'p'), topics=['cmd_vel'], **kw)  # type: ignore[arg-type]
    return Playback(cfg, bag_info(tmp_path / 'p').start_ns)


def test_playback_keeps_recorded_spacing_scaled_by_rate(tmp_path: Path) -> None:
    pb = _playback(tmp_path, rate=2.0)
    t0 = 5_000_000_000
    assert len(pb.due(t0)) == 1
    assert pb.due(t0 + 49_000_000) == []
    assert len(pb.due(t0 + 50_000_000)) == 1  # 0.1 s of bag in 0.05 s
    assert len(pb.due(t0 + 10**9)) == 8
    assert pb.finished
    assert pb.bag_time(t0 + 250_000_000) == 1_500_000_000


def test_playback_start_offset_loop_and_remap(tmp_path: Path) -> None:
    pb = _playback(tmp_path, start_offset_s=0.5, loop=True, remap=['cmd_vel:=replay/cmd_vel'])
    first = pb.due(0)
    assert [r.t_ns for r in first] == [1_500_000_000]
    assert len(pb.due(400_000_000)) == 4  # 1.6 .. 1.9 s
    again = pb.due(400_000_000 + 2_000_000)  # one poll period later: the next pass
    assert [r.t_ns for r in again] == [1_500_000_000] and pb.passes == 2
    assert pb.topic_out('cmd_vel') == 'replay/cmd_vel'
    with pytest.raises(BagError, match="'from:=to'"):
        parse_remaps(['cmd_vel'])


def _clock_record(t_ns: int) -> Record:
    from rosgraph_msgs.msg import Clock

    c = Clock()
    c.clock.sec, c.clock.nanosec = divmod(t_ns, 10**9)
    return Record(t_ns, '/clock', 'rosgraph_msgs/msg/Clock', encode(c))


def test_lockstep_holds_the_clock_at_each_unanswered_tick() -> None:
    assert parse_lockstep(['', 'cmd_vel geometry_msgs/msg/Twist 0.05']) == {
        '/cmd_vel': ('geometry_msgs/msg/Twist', 50_000_000)
    }
    with pytest.raises(BagError, match='PERIOD_S'):
        parse_lockstep(['cmd_vel geometry_msgs/msg/Twist'])
    gate = Lockstep({'/cmd_vel': 50_000_000}, timeout_ns=10**9, start_clock_ns=0)
    assert gate.limit(40_000_000, 0) == 50_000_000  # the first tick: 0.05 s
    assert gate.limit(60_000_000, 0) == 50_000_000 and gate.waits == 1  # there: waiting
    gate.heard('/cmd_vel', 60_000_000)  # answered at the 0.06 s sim step
    assert gate.limit(60_000_000, 1) == 100_000_000 and gate.waits == 1
    gate.heard('/cmd_vel', 100_000_000)
    assert gate.limit(100_000_000, 1) == 150_000_000
    # Silent for the timeout at one tick: left out until it answers again.
    assert gate.limit(160_000_000, 2) == 150_000_000
    assert gate.limit(160_000_000, 2 + 10**9) is None
    assert gate.timeouts == {'/cmd_vel': 1}
    gate.heard('/cmd_vel', 170_000_000)
    assert gate.limit(170_000_000, 3 + 10**9) == 200_000_000


def test_playback_holds_and_stops_at_a_recorded_clock_tick(tmp_path: Path) -> None:
    pb = _playback(tmp_path)  # cmd_vel at 1.0, 1.1, ... 1.9 s
    pb.start(0)
    pb.hold(500_000_000, 1_200_000_000)  # 0.5 s of wall asks for bag 1.5 s: held at 1.2 s
    assert pb.bag_time(500_000_000) == 1_200_000_000
    assert [r.t_ns for r in pb.due(500_000_000)] == [1_000_000_000, 1_100_000_000, 1_200_000_000]
    assert pb.bag_time(600_000_000) == 1_300_000_000  # resumes with the recorded spacing

    recs = [_clock_record(t) for t in (0, 20_000_000, 40_000_000, 60_000_000, 80_000_000)]
    assert clock_record_ns(recs[3].data) == 60_000_000
    cfg = PlayerConfig(bag='unused', publish_clock=False)
    pb = Playback(cfg, 0, lambda _s: iter(recs))
    pb.start(0)
    # The tick at 0.05 s: the 0.06 s clock is the last one played, and bag time holds there.
    assert [r.t_ns for r, _ in pb.due_clocked(10**9, 50_000_000)] == [r.t_ns for r in recs[:4]]
    assert pb.bag_time(10**9) == 60_000_000
    assert [r.t_ns for r, _ in pb.due_clocked(10**9 + 20_000_000)] == [80_000_000]


def test_playback_ends_a_pass_at_damaged_storage(tmp_path: Path) -> None:
    def broken(_start: int):  # type: ignore[no-untyped-def]
        yield from read_bag(tmp_path / 'p', ['cmd_vel'])
        raise BagError('storage damaged')

    _write(tmp_path / 'p', n=3)
    pb = Playback(PlayerConfig(bag=str(tmp_path / 'p')), 1_000_000_000, broken)
    assert len(pb.due(0)) + len(pb.due(10**10)) == 3
    assert pb.finished and pb.storage_errors == ['storage damaged']
    assert math.isfinite(pb.bag_time(0))


def test_a_killed_sqlite3_bag_keeps_its_committed_messages_and_repairs(tmp_path: Path) -> None:
    w = BagWriter(tmp_path / 's', 'sqlite3')
    w.add_topic('cmd_vel', 'geometry_msgs/msg/Twist', [BEST_EFFORT])
    for i in range(4):
        w.write('cmd_vel', i, _twist(i))
    w.flush()  # commit, as the recorder's timer does
    w.write('cmd_vel', 9, _twist(9))  # uncommitted: lost with the process
    killed = tmp_path / 'killed'
    killed.mkdir()
    (killed / 'killed.db3').write_bytes((tmp_path / 's' / 's.db3').read_bytes())
    w.close()
    with pytest.raises(BagError, match='cannot open'):
        bag_info(killed)
    report = repair(killed)
    assert report.messages == 4
    recs = list(read_bag(report.output))
    assert [decode(r.data, r.msgtype).linear.x for r in recs] == [0.0, 1.0, 2.0, 3.0]
    assert bag_info(report.output).topics[0].qos == [BEST_EFFORT]


def test_qos_survives_the_trip_through_bag_metadata() -> None:
    from rclpy.qos import ReliabilityPolicy, qos_profile_sensor_data

    from agv_bag.serde import qos_from_rclpy, qos_to_rclpy

    stored = qos_from_rclpy(qos_profile_sensor_data)
    assert stored._replace(liveliness=QosLiveliness.AUTOMATIC) == make_qos(reliable=False, depth=5)
    back = qos_to_rclpy(stored)
    assert back.reliability == ReliabilityPolicy.BEST_EFFORT and back.depth == 5
    assert qos_to_rclpy(make_qos(depth=0)).depth == 10
    assert qos_to_rclpy(None).reliability == ReliabilityPolicy.RELIABLE


def test_loop_passes_carry_the_clock_on_instead_of_back(tmp_path: Path) -> None:
    pb = _playback(tmp_path, loop=True)
    seen = []
    now = 0
    while pb.passes < 4:
        for _, clock_ns in pb.due_clocked(now):
            seen.append(clock_ns)
        seen.append(pb.clock_ns(pb.bag_time(now)))
        now += 10_000_000
    assert seen == sorted(seen)
    assert seen[-1] > 3 * 900_000_000  # three passes of 0.9 s are behind it


def test_the_writer_thread_counts_what_a_full_queue_drops_and_loses_nothing_else(
    tmp_path: Path,
) -> None:
    import threading

    from agv_bag.recorder import QueuedWriter

    w = BagWriter(tmp_path / 'q')
    gate = threading.Event()
    write = w.write

    def slow(topic: str, t_ns: int, data: bytes) -> None:
        gate.wait(10.0)  # a disk that stalls
        write(topic, t_ns, data)

    w.write = slow  # type: ignore[method-assign]
    q = QueuedWriter(lambda: w, maxsize=5)
    q.add_topic('/cmd_vel', 'geometry_msgs/msg/Twist', [])
    accepted = sum(q.put('/cmd_vel', i, _twist(i)) for i in range(20))
    gate.set()
    q.close()
    # five wait in the queue, one or two more are taken or written meanwhile
    assert q.dropped['/cmd_vel'] == 20 - accepted and 4 <= accepted <= 7
    assert [decode(r.data, r.msgtype).linear.x for r in read_bag(tmp_path / 'q')] == [
        float(i) for i in range(accepted)
    ]
