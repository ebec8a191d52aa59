"""The Galil DMC command language, as spoken by the driver: framing, formatting and a pipelined
client that never blocks.

Commands are ASCII lines ending in ``\\r``. The controller answers each in order: ``:`` when it
accepted a command, ``<data>\\r\\n:`` for a query, ``?`` when it rejected one (``TC1`` then tells
``<code> <text>``). The client writes commands without waiting and matches replies to commands in
order as they arrive, so a ROS timer can poll it; a reply that does not come within the timeout, or
one that is not what its command should answer, marks the link for a reconnect.
"""

from __future__ import annotations

import math
import re
from collections import deque
from collections.abc import Callable, Sequence
from typing import NamedTuple, Protocol

import serial

from agv_common.serial_port import close_port, open_port
from agv_motion.errors import DmcProtocolError, TransportError

__all__ = [
    'DmcClient',
    'Reply',
    'ReplyParser',
    'SerialUrlTransport',
    'Transport',
    'format_command',
    'parse_numbers',
]

_NUMBER = re.compile(r'^[+-]?(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?$')


class Reply(NamedTuple):
    ok: bool
    text: str  # data before the terminator, stripped; '' for a bare ':' or '?'


class ReplyParser:
    """Splits the controller's byte stream into replies, however the reads are cut.

    A terminator is ``:`` or ``?`` at the start of a reply or right after a line end; a ``:`` inside
    data (for example in a message) does not end the reply. Non-ASCII bytes are kept as U+FFFD so
    they surface as a parse error of the reply they landed in instead of being dropped silently.
    """

    def __init__(self, max_reply_bytes: int = 4096) -> None:
        self._buf = bytearray()
        self._max = max_reply_bytes
        self.overflows = 0

    def feed(self, data: bytes) -> list[Reply]:
        out: list[Reply] = []
        for b in data:
            if b in (0x3A, 0x3F) and (not self._buf or self._buf[-1] == 0x0A):  # ':' '?'
                text = self._buf.decode('ascii', errors='replace').strip()
                out.append(Reply(b == 0x3A, text))
                self._buf.clear()
            else:
                self._buf.append(b)
                if len(self._buf) > self._max:
                    self.overflows += 1
                    self._buf.clear()
        return out

    def clear(self) -> None:
        self._buf.clear()


def _fmt(value: float) -> str:
    if not math.isfinite(value):
        msg = f'refusing to send a non-finite value {value!r}'
        raise ValueError(msg)
    if float(value).is_integer():
        return str(int(value))
    return f'{value:.4f}'.rstrip('0').rstrip('.')


def format_command(cmd: str, values: Sequence[float | None] = ()) -> str:
    """``format_command('JG', [1000, -50])`` -> ``'JG 1000,-50'``; None leaves an axis unchanged."""
    if not values:
        return cmd
    return f'{cmd} ' + ','.join('' if v is None else _fmt(v) for v in values)


def parse_numbers(text: str, count: int) -> list[float]:
    """The comma-separated numbers of a query reply (``' 1234, -56'``); raise on anything else."""
    parts = [p.strip() for p in text.split(',')]
    if len(parts) != count or not all(_NUMBER.match(p) for p in parts):
        msg = f'expected {count} numbers, got {text!r}'
        raise DmcProtocolError(msg)
    return [float(p) for p in parts]


class Transport(Protocol):
    """A byte link to the controller; reads never block."""

    def write(self, data: bytes) -> None: ...
    def read_available(self) -> bytes: ...
    def close(self) -> None: ...


class SerialUrlTransport:
    """pyserial's ``serial_for_url`` (through ``agv_common.serial_port``): ``socket://host:port``
    for Ethernet controllers (TCP), ``/dev/ttyS0`` or ``/dev/ttyUSB0`` for RS-232, ``loop://`` for
    tests. One path serves all."""

    def __init__(self, url: str, baudrate: int = 115200, write_timeout_s: float = 0.5) -> None:
        try:
            self._port = open_port(url, baudrate=baudrate, timeout=0, write_timeout=write_timeout_s)
        except (serial.SerialException, OSError, ValueError) as err:
            msg = f'cannot open {url}: {err}'
            raise TransportError(msg) from None

    def write(self, data: bytes) -> None:
        try:
            self._port.write(data)
        except (serial.SerialException, OSError) as err:
            msg = f'write failed: {err}'
            raise TransportError(msg) from None

    def read_available(self) -> bytes:
        try:
            return bytes(self._port.read(4096))
        except (serial.SerialException, OSError) as err:
            msg = f'read failed: {err}'
            raise TransportError(msg) from None

    def close(self) -> None:
        close_port(self._port)


ReplyHandler = Callable[[Reply], None]


class _Pending(NamedTuple):
    command: str
    sent_s: float
    handler: ReplyHandler | None


class DmcClient:
    """Pipelined DMC commands over a Transport; replies are matched in order by ``poll``.

    A rejected command (``?``) is followed by ``TC1`` automatically; ``on_error(command, tc1)`` then
    hears which command failed and why. Counters are plain attributes for diagnostics.
    """

    def __init__(
        self,
        transport: Transport,
        on_error: Callable[[str, str], None] | None = None,
    ) -> None:
        self.transport = transport
        self.on_error = on_error
        self._parser = ReplyParser()
        self._pending: deque[_Pending] = deque()
        self.sent = 0
        self.replies = 0
        self.rejected = 0

    def send(self, command: str, now_s: float, handler: ReplyHandler | None = None) -> None:
        if '\r' in command or '\n' in command:
            msg = f'one command per send, got {command!r}'
            raise ValueError(msg)
        self.transport.write(command.encode('ascii') + b'\r')
        self._pending.append(_Pending(command, now_s, handler))
        self.sent += 1

    def download(self, program: Sequence[str], now_s: float) -> None:
        """``DL``: the program's lines, then the ``\\`` that ends it; one reply answers it all."""
        if any('\r' in line or '\n' in line or '\\' in line for line in program):
            msg = 'a program line holds a line end or a backslash'
            raise ValueError(msg)
        text = '\r'.join(['DL', *program, '\\'])
        self.transport.write(text.encode('ascii') + b'\r')
        self._pending.append(_Pending('DL', now_s, None))
        self.sent += 1

    def poll(self, now_s: float) -> None:
        """Read what has arrived and dispatch the replies; raise DmcProtocolError on an orphan."""
        replies: list[Reply] = []
        for _ in range(256):  # bounded: a babbling link cannot hold the executor forever
            data = self.transport.read_available()
            if not data:
                break
            replies += self._parser.feed(data)
        for reply in replies:
            if not self._pending:
                msg = f'reply {reply!r} with no command outstanding'
                raise DmcProtocolError(msg)
            pending = self._pending.popleft()
            self.replies += 1
            if not reply.ok:
                self.rejected += 1
                if pending.command != 'TC1':
                    self.send('TC1', now_s, self._error_text(pending.command))
            if pending.handler is not None:
                pending.handler(reply)

    def _error_text(self, command: str) -> ReplyHandler:
        def handle(reply: Reply) -> None:
            if self.on_error is not None:
                self.on_error(command, reply.text if reply.ok else '(TC1 rejected)')

        return handle

    @property
    def outstanding(self) -> int:
        return len(self._pending)

    def oldest_age(self, now_s: float) -> float:
        """Seconds the oldest unanswered command has waited (0 when none)."""
        return now_s - self._pending[0].sent_s if self._pending else 0.0

    def reset(self) -> None:
        """Forget outstanding commands and partial input (after a reconnect or a framing error)."""
        self._pending.clear()
        self._parser.clear()
