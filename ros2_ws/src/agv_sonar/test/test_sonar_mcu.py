"""The simulated microcontroller: sequencing, beam-cone ranging, noise, framing, the server."""

from __future__ import annotations

import dataclasses
import itertools
import math
import os
import select
import socket

import numpy as np
import pytest

from agv_common.errors import ConfigError
from agv_common.transforms import Pose2D
from agv_sim.sonar_mcu import SonarMcu, SonarSimConfig, StreamServer, extrapolate
from agv_sim.world import world_from_dict
from agv_sonar.protocol import FrameParser, Kind

CFG = SonarSimConfig()
LINE = {'points': [[0, 0], [10, 0]]}


def _world(*obstacles):
    return world_from_dict({'line': LINE, 'obstacles': list(obstacles)})


def _barrel(x, y):
    return {'type': 'cylinder', 'x': x, 'y': y, 'radius': 0.3}


ORIGIN = Pose2D(0.0, 0.0, 0.0)


def _still(pose=ORIGIN):
    return lambda t: pose


def _run(mcu, t_end_s, pose_at, dt_s=0.005):
    out = bytearray()
    for t in np.arange(0.0, t_end_s, dt_s):
        out += mcu.advance(float(t), pose_at)
    return bytes(out)


def test_sixteen_firings_a_second_in_an_order_without_neighbours():
    mcu = SonarMcu(CFG, None)
    _run(mcu, 3.0, _still())
    fired = list(mcu.log)
    assert mcu.counters['fired'] == pytest.approx(48, abs=1)
    gaps = np.diff([e.t_fire_s for e in fired])
    assert gaps == pytest.approx(1.0 / 16.0)
    order = [e.transducer for e in fired]
    assert all(abs(a - b) > 1 for a, b in itertools.pairwise(order))
    per_sensor = np.diff([e.t_fire_s for e in fired if e.transducer == 2])
    assert per_sensor == pytest.approx(6.0 / 16.0)  # 2.67 Hz per transducer


def test_nearest_obstacle_in_the_cone_not_only_on_the_axis():
    # center_left (index 2) sits at (1.2, 0.12) looking along +x with a 30 degree cone.
    mcu = SonarMcu(CFG, _world(_barrel(5.0, 0.12), _barrel(4.0, 1.0)))
    r = mcu.true_range(Pose2D(0.0, 0.0, 0.0), 2)
    # The off-axis barrel (bearing about 14 degrees from the sensor, inside the 15 degree
    # half-cone) is nearer than the one on the axis.
    near = math.hypot(4.0 - 1.2, 1.0 - 0.12) - 0.3
    assert near < 5.0 - 1.2 - 0.3
    assert r == pytest.approx(near, abs=0.03)
    one_ray = SonarMcu(dataclasses.replace(CFG, rays_per_beam=1), mcu.world)
    assert one_ray.true_range(Pose2D(0.0, 0.0, 0.0), 2) == pytest.approx(3.5)


def test_ranges_follow_the_pose_and_the_mounting_yaw():
    box = {'type': 'box', 'x': 3.0, 'y': 5.0, 'length': 2.0, 'width': 0.5}
    mcu = SonarMcu(CFG, _world(box))
    # Turn the cart left by 90 degrees at the origin: center sensors now look along +y.
    pose = Pose2D(0.0, 0.0, math.pi / 2)
    assert mcu.true_range(pose, 2) == math.inf  # box spans x 2..4, sensor at x = -0.12
    moved = Pose2D(3.0, 0.0, math.pi / 2)
    assert mcu.true_range(moved, 2) == pytest.approx(5.0 - 0.25 - 1.2, abs=1e-6)


def test_noise_is_about_one_percent_and_seeded():
    cfg = dataclasses.replace(CFG, miss_prob=0.0, firing_order=[2, 0, 3, 1, 4, 5])
    world = _world({'type': 'box', 'x': 6.0, 'y': 0.0, 'length': 0.2, 'width': 4.0})
    mcu = SonarMcu(cfg, world)
    _run(mcu, 30.0, _still())
    errs = [e.value / 1000.0 / e.true_range_m - 1.0 for e in mcu.log if e.transducer in (2, 3)]
    assert len(errs) > 100
    assert np.mean(errs) == pytest.approx(0.0, abs=0.003)
    assert np.std(errs) == pytest.approx(0.01, rel=0.2)
    again = SonarMcu(cfg, world)
    _run(again, 30.0, _still())
    assert [e.value for e in again.log] == [e.value for e in mcu.log]


def test_missed_echoes_and_empty_cones_report_no_echo():
    cfg = dataclasses.replace(CFG, miss_prob=0.3)
    mcu = SonarMcu(cfg, _world({'type': 'box', 'x': 4.0, 'y': 0.0, 'length': 0.2, 'width': 4.0}))
    _run(mcu, 20.0, _still())
    center = [e for e in mcu.log if e.transducer in (2, 3)]
    missed = sum(e.kind is Kind.NO_ECHO for e in center)
    assert missed / len(center) == pytest.approx(0.3, abs=0.1)
    corners = [e for e in mcu.log if e.transducer in (0, 5)]
    assert all(e.kind is Kind.NO_ECHO for e in corners)  # the wall is not inside their cones


def test_too_close_and_time_of_flight_reports():
    cfg = dataclasses.replace(CFG, miss_prob=0.0, noise_frac=0.0, report='time_of_flight')
    mcu = SonarMcu(cfg, _world({'type': 'box', 'x': 3.0, 'y': 0.0, 'length': 0.2, 'width': 4.0}))
    _run(mcu, 1.0, _still())
    center = next(e for e in mcu.log if e.transducer == 2)
    assert center.kind is Kind.TIME_OF_FLIGHT
    assert center.value == round(2 * (3.0 - 0.1 - 1.2) / (331.3 + 0.606 * 20.0) * 1e6)
    close = SonarMcu(cfg, _world(_barrel(1.55, 0.12)))
    _run(close, 1.0, _still())
    assert next(e for e in close.log if e.transducer == 2).kind is Kind.TOO_CLOSE


def test_a_frame_leaves_after_its_echo_processing_and_serial_time():
    cfg = dataclasses.replace(CFG, miss_prob=0.0, noise_frac=0.0)
    mcu = SonarMcu(cfg, _world({'type': 'box', 'x': 5.0, 'y': 0.0, 'length': 0.2, 'width': 9.0}))
    _run(mcu, 2.0, _still(), dt_s=0.001)
    c = 331.3 + 0.606 * 20.0
    for e in mcu.log:
        tof = 2 * e.value / 1000.0 / c if e.kind is Kind.DISTANCE else 2 * 10.7 / c
        assert e.t_emit_s - e.t_fire_s == pytest.approx(tof + 0.002 + 150 / 9600, abs=1e-3)


def test_the_byte_stream_parses_with_rising_sequence_numbers():
    mcu = SonarMcu(CFG, _world(_barrel(4.0, 0.0)))
    stream = _run(mcu, 2.0, _still())
    frames = FrameParser().feed(stream)
    assert [f.seq for f in frames] == [e.seq for e in mcu.log] == list(range(len(frames)))
    assert [f.readings[0].transducer_id for f in frames] == [e.transducer for e in mcu.log]


def test_all_six_mode_sends_one_frame_a_cycle():
    mcu = SonarMcu(dataclasses.replace(CFG, frame_mode='all'), _world(_barrel(4.0, 0.0)))
    frames = FrameParser().feed(_run(mcu, 3.1, _still()))  # the last echo returns after 3 s
    assert len(frames) == 8  # 48 firings / 6
    assert all(len(f.readings) == 6 for f in frames)


def test_no_pose_no_firing_and_clock_jumps_do_not_replay():
    mcu = SonarMcu(CFG, None)
    assert mcu.advance(0.0, lambda t: None) == b''
    mcu.advance(0.5, lambda t: None)
    assert mcu.counters['fired'] == 0
    assert mcu.counters['no_pose'] == 9
    mcu.advance(100.0, _still())
    assert mcu.counters['fired'] <= 17
    assert mcu.counters['skipped_slots'] > 1000


def test_extrapolation_follows_the_unicycle_arc():
    p = extrapolate(Pose2D(1.0, 2.0, 0.0), 1.0, 0.0, 2.0)
    assert p == pytest.approx((3.0, 2.0, 0.0))
    quarter = extrapolate(Pose2D(0.0, 0.0, 0.0), math.pi / 2, math.pi / 2, 1.0)  # r = 1
    assert quarter == pytest.approx((1.0, 1.0, math.pi / 2))


@pytest.mark.parametrize(
    ('changes', 'match'),
    [
        ({'firing_order': [0, 1, 2, 3, 4, 4]}, 'firing_order'),
        ({'frame_mode': 'burst'}, 'frame_mode'),
        ({'report': 'feet'}, 'report'),
        ({'mount_y_m': [0.0]}, 'equal lengths'),
    ],
)
def test_bad_sim_configs_are_refused(changes, match):
    with pytest.raises(ConfigError, match=match):
        dataclasses.replace(CFG, **changes)


def test_stream_server_broadcasts_to_tcp_clients_and_the_pty():
    server = StreamServer(0, use_pty=True)
    try:
        assert server.port > 0
        client = socket.create_connection(('127.0.0.1', server.port), timeout=2.0)
        for _ in range(200):
            server.poll()
            if server.n_clients:
                break
        assert server.n_clients == 1
        server.send(b'$hello\r\n')
        assert client.recv(100) == b'$hello\r\n'
        if server.pty_path:
            fd = os.open(server.pty_path, os.O_RDONLY | os.O_NOCTTY)
            try:
                server.send(b'$pty\r\n')
                seen = b''
                while not seen.endswith(b'$pty\r\n') and select.select([fd], [], [], 2.0)[0]:
                    seen += os.read(fd, 100)  # the pty kept '$hello' for its first reader
                assert seen == b'$hello\r\n$pty\r\n'
            finally:
                os.close(fd)
        client.close()
        for _ in range(200):
            server.poll()
            if not server.n_clients:
                break
        assert server.n_clients == 0
    finally:
        server.close()


def test_stream_server_refuses_a_busy_port():
    first = StreamServer(0)
    try:
        with pytest.raises(ConfigError, match='cannot bind'):
            StreamServer(first.port)
    finally:
        first.close()
