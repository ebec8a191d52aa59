"""The frame format and the incremental parser, without ROS."""

from __future__ import annotations

import random

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from agv_sonar.errors import ChecksumError, FrameError
from agv_sonar.protocol import (
    MAX_FRAME_BYTES,
    Frame,
    FrameParser,
    Kind,
    Reading,
    checksum,
    decode_frame,
    encode_all,
    encode_single,
)


def test_single_frame_has_the_documented_bytes():
    frame = encode_single(2, 0x1F, Kind.DISTANCE, 2500)
    body = b'21FD02500'
    assert frame == b'$' + body + b'*' + f'{checksum(body):02X}'.encode() + b'\r\n'
    assert len(frame) == 15


def test_all_six_frame_is_45_bytes_and_round_trips():
    readings = [
        (Kind.DISTANCE, 1234),
        (Kind.NO_ECHO, 0),
        (Kind.TOO_CLOSE, 0),
        (Kind.TIME_OF_FLIGHT, 5830),
        (Kind.DISTANCE, 10700),
        (Kind.DISTANCE, 150),
    ]
    frame = encode_all(200, readings)
    assert len(frame) == MAX_FRAME_BYTES == 45
    decoded = decode_frame(frame)
    assert decoded.seq == 200
    assert [(r.kind, r.value) for r in decoded.readings] == readings
    assert [r.transducer_id for r in decoded.readings] == list(range(6))


def test_decode_round_trips_every_kind():
    for kind, value in [
        (Kind.DISTANCE, 0),
        (Kind.DISTANCE, 99999),
        (Kind.TIME_OF_FLIGHT, 62400),
        (Kind.NO_ECHO, 0),
        (Kind.TOO_CLOSE, 0),
    ]:
        frame = decode_frame(encode_single(5, 255, kind, value))
        assert frame == Frame(255, (Reading(5, kind, value),))


def test_sequence_is_taken_modulo_256():
    assert decode_frame(encode_single(0, 257, Kind.NO_ECHO)).seq == 1


def test_decode_rejects_a_flipped_checksum():
    frame = bytearray(encode_single(1, 3, Kind.DISTANCE, 4321))
    frame[5] = ord('5')  # a digit of the value
    with pytest.raises(ChecksumError, match='checksum'):
        decode_frame(bytes(frame))


@pytest.mark.parametrize(
    'line',
    [
        b'$61FD02500*00\r\n',  # id 6 does not exist
        b'$21FX02500*00\r\n',  # unknown kind
        b'$21FD0250*00\r\n',  # four digits
        b'$21fD02500*00\r\n',  # lower-case hex
        b'$21FD02500*00\n',  # no carriage return
        b'$A00D00001*00\r\n',  # an all-six frame with one reading
    ],
)
def test_decode_rejects_malformed_lines(line):
    with pytest.raises(FrameError, match=r'malformed|unknown'):
        decode_frame(line)


def test_decode_rejects_a_value_on_no_echo():
    body = b'00AN00007'
    line = b'$' + body + f'*{checksum(body):02X}\r\n'.encode()
    with pytest.raises(FrameError, match='non-zero'):
        decode_frame(line)


def test_encoder_refuses_what_the_wire_cannot_carry():
    with pytest.raises(FrameError, match='outside'):
        encode_single(0, 0, Kind.DISTANCE, 100000)
    with pytest.raises(FrameError, match='transducer id'):
        encode_single(6, 0, Kind.DISTANCE, 1)
    with pytest.raises(FrameError, match='six'):
        encode_all(0, [(Kind.NO_ECHO, 0)] * 5)


def test_parser_joins_frames_split_across_chunks():
    stream = b''.join(encode_single(i % 6, i, Kind.DISTANCE, 1000 + i) for i in range(20))
    parser = FrameParser()
    frames = []
    for i in range(0, len(stream), 4):
        frames += parser.feed(stream[i : i + 4])
    assert [f.seq for f in frames] == list(range(20))
    assert parser.counters['frames'] == 20
    assert parser.pending == 0


def test_parser_counts_garbage_truncation_and_checksum_and_keeps_neighbours():
    good1 = encode_single(0, 1, Kind.DISTANCE, 1111)
    good2 = encode_single(1, 2, Kind.DISTANCE, 2222)
    good3 = encode_single(2, 3, Kind.NO_ECHO)
    bad = bytearray(encode_single(3, 4, Kind.DISTANCE, 3333))
    bad[6] ^= 0x01  # '3' -> '2': still digits, wrong checksum
    stream = b'xyz' + good1 + good2[:7] + good3 + bytes(bad) + b'\x00\xff' + good2
    parser = FrameParser()
    frames = parser.feed(stream)
    assert [f.readings[0].value for f in frames] == [1111, 0, 2222]
    assert parser.counters['garbage_bytes'] == 5
    assert parser.counters['truncated'] == 1
    assert parser.counters['bad_checksum'] == 1


def test_parser_gives_up_on_a_start_without_end():
    parser = FrameParser()
    assert parser.feed(b'$' + b'0' * (2 * MAX_FRAME_BYTES)) == []
    assert parser.counters['truncated'] == 1
    assert parser.pending < MAX_FRAME_BYTES
    good = encode_single(4, 9, Kind.DISTANCE, 777)
    assert parser.feed(good)[0].readings[0].value == 777


def test_parser_reset_forgets_a_partial_frame():
    parser = FrameParser()
    parser.feed(encode_single(0, 0, Kind.DISTANCE, 5)[:8])
    parser.reset()
    frames = parser.feed(encode_single(0, 1, Kind.DISTANCE, 6))
    assert [f.seq for f in frames] == [1]
    assert parser.counters['truncated'] == 0


_kinds = st.sampled_from([Kind.DISTANCE, Kind.TIME_OF_FLIGHT, Kind.NO_ECHO, Kind.TOO_CLOSE])


@st.composite
def _frames(draw):
    kind = draw(_kinds)
    value = draw(st.integers(0, 99999)) if kind in (Kind.DISTANCE, Kind.TIME_OF_FLIGHT) else 0
    return encode_single(draw(st.integers(0, 5)), draw(st.integers(0, 255)), kind, value)


# Arbitrary filler, start bytes and line ends included: a frame is only lost when noise lands
# inside it, never when noise sits between frames (a '$' in the noise is cut off by the next '$').
_noise = st.binary(max_size=40)


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.tuples(_noise, _frames()), max_size=30), _noise, st.integers(1, 64), st.randoms()
)
def test_valid_frames_between_random_bytes_are_all_recovered(pairs, tail, chunk, rnd):
    stream = b''.join(n + f for n, f in pairs) + tail
    parser = FrameParser()
    got = []
    i = 0
    while i < len(stream):
        step = rnd.randint(1, chunk)
        got += parser.feed(stream[i : i + step])
        i += step
    assert got == [decode_frame(f) for _, f in pairs]
    assert parser.counters['frames'] == len(pairs)


@settings(max_examples=150, deadline=None)
@given(st.binary(max_size=400), st.integers(1, 50))
def test_parser_never_raises_on_arbitrary_bytes(data, chunk):
    parser = FrameParser()
    for i in range(0, len(data), chunk):
        for frame in parser.feed(data[i : i + chunk]):
            assert 0 <= frame.seq <= 255
    assert parser.pending <= MAX_FRAME_BYTES


@settings(max_examples=100, deadline=None)
@given(st.lists(_frames(), min_size=2, max_size=20), st.binary(max_size=60), st.integers(0, 10**6))
def test_noise_inside_a_frame_costs_only_that_frame(frames, noise, seed):
    rnd = random.Random(seed)
    hit = rnd.randrange(len(frames))
    at = rnd.randrange(1, len(frames[hit]))
    damaged = frames[hit][:at] + noise + frames[hit][at:]
    stream = b''.join(frames[:hit]) + damaged + b''.join(frames[hit + 1 :])
    got = FrameParser().feed(stream)
    want = [decode_frame(f) for f in frames]
    assert got[:hit] == want[:hit]
    tail = want[hit + 1 :]
    assert got[len(got) - len(tail) :] == tail
