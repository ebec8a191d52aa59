"""The driver's pure state: conversion, sequence checks, staleness, link and backoff."""

from __future__ import annotations

import dataclasses
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from agv_common.backoff import Backoff
from agv_common.errors import ConfigError
from agv_sonar.driver import (
    Level,
    Link,
    SequenceTracker,
    SonarDriver,
    SonarDriverConfig,
    speed_of_sound,
)
from agv_sonar.protocol import Kind, encode_all, encode_single

CFG = SonarDriverConfig()


def _driver(**changes):
    return SonarDriver(dataclasses.replace(CFG, **changes))


def test_distance_frames_become_metres_on_the_named_transducer():
    drv = _driver()
    out = drv.on_bytes(encode_single(4, 0, Kind.DISTANCE, 2345), now_s=10.0)
    assert len(out) == 1
    assert out[0].name == 'right_front'
    assert out[0].range_m == pytest.approx(2.345)
    assert out[0].stamp_s == 10.0


def test_time_of_flight_uses_the_temperature_compensated_speed_of_sound():
    assert speed_of_sound(0.0) == pytest.approx(331.3)
    assert speed_of_sound(30.0) == pytest.approx(349.48)
    tof_us = 11_000  # round trip
    for temp in (-10.0, 20.0, 35.0):
        drv = _driver(temperature_c=temp)
        (m,) = drv.on_bytes(encode_single(0, 0, Kind.TIME_OF_FLIGHT, tof_us), 0.0)
        assert m.range_m == pytest.approx(0.5 * (331.3 + 0.606 * temp) * tof_us * 1e-6)


def test_no_echo_and_too_close_are_the_rep117_infinities():
    drv = _driver()
    out = drv.on_bytes(encode_single(0, 0, Kind.NO_ECHO) + encode_single(1, 1, Kind.TOO_CLOSE), 0.0)
    assert [m.range_m for m in out] == [math.inf, -math.inf]


def test_out_of_range_values_are_counted_and_dropped():
    drv = _driver()
    data = (
        encode_single(0, 0, Kind.DISTANCE, 100)  # below 0.15 m
        + encode_single(0, 1, Kind.DISTANCE, 12000)  # beyond 10.7 m
        + encode_single(0, 2, Kind.DISTANCE, 10700)  # the limit itself is fine
    )
    out = drv.on_bytes(data, 0.0)
    assert [m.range_m for m in out] == [pytest.approx(10.7)]
    assert drv.errors()['out_of_range'] == 2


def test_an_all_six_frame_gives_six_measurements():
    drv = _driver()
    readings = [(Kind.DISTANCE, 1000 * (i + 1)) for i in range(6)]
    out = drv.on_bytes(encode_all(7, readings), 0.0)
    assert [m.name for m in out] == list(CFG.names)
    assert [m.range_m for m in out] == pytest.approx([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])


def test_unconfigured_ids_are_counted():
    drv = _driver(names=['a', 'b'], ids=[0, 1])
    assert drv.on_bytes(encode_single(5, 0, Kind.DISTANCE, 1000), 0.0) == []
    assert drv.errors()['unknown_id'] == 1


def test_repeated_and_out_of_order_frames_are_dropped():
    drv = _driver()
    seqs = [10, 11, 11, 9, 12, 15]
    data = b''.join(encode_single(0, s, Kind.DISTANCE, 1000 + s) for s in seqs)
    out = drv.on_bytes(data, 0.0)
    assert [m.seq for m in out] == [10, 11, 12, 15]
    errs = drv.errors()
    assert errs['repeated'] == 1
    assert errs['out_of_order'] == 1
    assert errs['seq_gaps'] == 2


def test_sequence_wraps_and_resyncs_after_a_device_restart():
    seq = SequenceTracker(resync_after=3)
    assert [seq.accept(s) for s in (254, 255, 0, 1)] == [True] * 4
    assert [seq.accept(s) for s in (200, 201, 202, 203)] == [False, False, True, True]
    assert seq.counters['resyncs'] == 1
    seq.reset()
    assert seq.accept(17)


def test_garbage_between_frames_still_gives_every_measurement():
    drv = _driver()
    data = b'\xff\x00$$\r\n' + encode_single(0, 0, Kind.DISTANCE, 500) + b'$1' + b'junk\n'
    data += encode_single(1, 1, Kind.DISTANCE, 600)
    out = drv.on_bytes(data, 0.0)
    assert [m.range_m for m in out] == pytest.approx([0.5, 0.6])
    errs = drv.errors()
    assert errs['truncated'] == 1  # the first '$' of '$$'
    assert errs['malformed'] == 2  # '$\r\n' and '$1junk\n'
    assert errs['garbage_bytes'] == 2


def test_staleness_and_diagnostics_follow_the_clock_passed_in():
    drv = _driver(stale_after_s=0.5)
    link = Link(drv.cfg)
    link.opened(0.0)
    assert drv.diagnostics(100.0, link, 0.0)[0][1] == Level.WARN  # open, nothing heard yet
    drv.on_bytes(encode_single(2, 0, Kind.DISTANCE, 3000), now_s=100.0)
    link.received(0.05, 15, frames_ok=True)
    assert drv.age_s('center_left', 100.2) == pytest.approx(0.2)
    assert drv.age_s('left_corner', 100.2) == math.inf
    diag = {name: (level, values) for name, level, _, values in drv.diagnostics(100.2, link, 0.1)}
    assert diag['sonar center_left'][0] == Level.OK
    assert diag['sonar center_left'][1]['range_m'] == '3.000'
    assert diag['sonar left_corner'][0] == Level.STALE
    assert diag['connection'][0] == Level.OK
    later = {name: level for name, level, _, _ in drv.diagnostics(100.6, link, 0.1)}
    assert later['sonar center_left'] == Level.STALE
    drv.on_bytes(b'garbage', 100.7)
    frames = {name: level for name, level, _, _ in drv.diagnostics(100.7, link, 0.1)}
    assert frames['frames'] == Level.WARN


def test_backoff_doubles_up_to_its_cap_and_resets():
    b = Backoff(0.1, 1.0, 2.0)
    assert [b.next_delay() for _ in range(6)] == pytest.approx([0.1, 0.2, 0.4, 0.8, 1.0, 1.0])
    b.reset()
    assert b.next_delay() == pytest.approx(0.1)


def test_link_reports_a_stall_and_schedules_reconnects():
    link = Link(dataclasses.replace(CFG, stall_timeout_s=1.0, backoff_initial_s=0.5))
    assert link.due(0.0)
    link.opened(0.0)
    assert not link.due(0.0)
    link.received(0.5, 15, frames_ok=True)
    assert not link.stalled(1.4)
    assert link.stalled(1.6)
    assert link.failed(1.6, 'stalled') == pytest.approx(0.5)
    assert not link.due(2.0)
    assert link.due(2.1)
    link.opened(2.1)
    assert link.failed(2.2, 'closed') == pytest.approx(1.0)  # no frame in between: longer wait
    link.opened(3.2)
    link.received(3.3, 15, frames_ok=True)
    assert link.failed(3.4, 'closed') == pytest.approx(0.5)
    assert link.counters['connects'] == 3
    assert link.counters['failures'] == 3


@pytest.mark.parametrize(
    ('changes', 'match'),
    [
        ({'ids': [0, 1, 2]}, 'ids has 3 entries'),
        ({'ids': [0, 1, 2, 3, 4, 4]}, 'unique'),
        ({'names': ['a', 'b', 'c', 'd', 'e', 'Bad-Name']}, 'lower-case ROS name'),
        ({'min_range_m': 11.0}, 'min_range_m'),
        ({'backoff_initial_s': 10.0, 'backoff_max_s': 1.0}, 'backoff'),
    ],
)
def test_inconsistent_configs_are_refused(changes, match):
    with pytest.raises(ConfigError, match=match):
        dataclasses.replace(CFG, **changes)


@settings(max_examples=100, deadline=None)
@given(st.lists(st.binary(max_size=64), max_size=20))
def test_the_driver_never_raises_on_what_a_wire_can_carry(chunks):
    drv = _driver()
    for i, chunk in enumerate(chunks):
        for m in drv.on_bytes(chunk, float(i)):
            assert not math.isnan(m.range_m)
    drv.diagnostics(float(len(chunks)), Link(drv.cfg), 0.0)
