from __future__ import annotations

import math

import pytest

from agv_motion.dmc import DmcClient, Reply, ReplyParser, format_command, parse_numbers
from agv_motion.errors import DmcProtocolError


def test_parser_splits_ok_data_and_error_replies() -> None:
    p = ReplyParser()
    assert p.feed(b':  1234, -56\r\n:?') == [
        Reply(True, ''),
        Reply(True, '1234, -56'),
        Reply(False, ''),
    ]


def test_parser_handles_replies_split_across_reads_byte_by_byte() -> None:
    p = ReplyParser()
    stream = b' 10, 20\r\n::?3 x\r\n:'
    out = [r for b in stream for r in p.feed(bytes([b]))]
    assert out == [Reply(True, '10, 20'), Reply(True, ''), Reply(False, ''), Reply(True, '3 x')]


def test_parser_does_not_end_a_reply_on_a_colon_inside_data() -> None:
    assert ReplyParser().feed(b'TIME 12:30\r\n:') == [Reply(True, 'TIME 12:30')]


def test_parser_surfaces_garbage_inside_the_reply_it_landed_in() -> None:
    (reply,) = ReplyParser().feed(b'\xff\x00 12, 3\r\n:')
    with pytest.raises(DmcProtocolError, match='expected 2 numbers'):
        parse_numbers(reply.text, 2)


def test_parser_bounds_a_reply_that_never_ends() -> None:
    p = ReplyParser(max_reply_bytes=16)
    assert p.feed(b'x' * 100) == []
    assert p.overflows >= 1
    (reply,) = p.feed(b'\n:')
    assert reply.ok and len(reply.text) <= 16


def test_format_command_and_parse_numbers() -> None:
    assert format_command('JG', [1000, -50.0]) == 'JG 1000,-50'
    assert format_command('KP', [None, 2.25]) == 'KP ,2.25'
    assert format_command('ST') == 'ST'
    with pytest.raises(ValueError, match='non-finite'):
        format_command('JG', [math.nan])
    assert parse_numbers(' 0000001234, -5678', 2) == [1234.0, -5678.0]
    with pytest.raises(DmcProtocolError):
        parse_numbers('12', 2)


class Wire:
    """A transport whose far end is a list of canned bytes, delivered in given chunks."""

    def __init__(self) -> None:
        self.written = bytearray()
        self.inbox: list[bytes] = []

    def write(self, data: bytes) -> None:
        self.written += data

    def read_available(self) -> bytes:
        return self.inbox.pop(0) if self.inbox else b''

    def close(self) -> None:
        pass


def test_client_matches_replies_in_order_and_asks_tc1_after_a_rejection() -> None:
    wire = Wire()
    errors: list[tuple[str, str]] = []
    client = DmcClient(wire, on_error=lambda c, t: errors.append((c, t)))
    got: list[Reply] = []
    client.send('TP AB', 0.0, got.append)
    client.send('BG AB', 0.0, got.append)
    wire.inbox = [b' 5, 6\r', b'\n:?']
    client.poll(0.1)
    assert got == [Reply(True, '5, 6'), Reply(False, '')]
    assert wire.written.endswith(b'TC1\r')
    wire.inbox = [b'22 Begin not valid while running\r\n:']
    client.poll(0.2)
    assert errors == [('BG AB', '22 Begin not valid while running')]
    assert client.outstanding == 0
    assert client.rejected == 1


def test_client_reports_an_orphan_reply_and_the_age_of_the_oldest_command() -> None:
    wire = Wire()
    client = DmcClient(wire)
    client.send('TP AB', 1.0)
    assert client.oldest_age(1.75) == pytest.approx(0.75)
    wire.inbox = [b':', b':']
    with pytest.raises(DmcProtocolError, match='no command outstanding'):
        client.poll(1.8)
