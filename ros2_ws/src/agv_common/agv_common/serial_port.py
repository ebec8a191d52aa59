"""pyserial ports by URL (``/dev/ttyUSB0``, ``socket://host:port``, ``loop://``) for the drivers.

Two pyserial defaults hurt a driver on a TCP link. Nagle's algorithm stays on, so the second of two
small writes waits for the first one's ACK (a round trip, or 40 ms of delayed ACK). And closing a
``socket://`` port sleeps 0.3 s "in case of quick reconnects", which blocks the node's executor on
every reconnect and at shutdown. ``open_port`` turns Nagle off; ``close_port`` closes without the
sleep (the TCP handshake needs none).
"""

from __future__ import annotations

import contextlib
import socket
from typing import Any

import serial

__all__ = ['close_port', 'open_port']


def open_port(url: str, **kwargs: Any) -> serial.SerialBase:
    """``serial.serial_for_url(url, **kwargs)``, opened, with TCP_NODELAY on a TCP link; raises
    what pyserial raises (SerialException, OSError, ValueError)."""
    port = serial.serial_for_url(url, do_not_open=True, **kwargs)
    port.open()
    sock = getattr(port, '_socket', None)
    if isinstance(sock, socket.socket):
        with contextlib.suppress(OSError):
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    return port


def close_port(port: serial.SerialBase) -> None:
    """Close ``port``; never raises. A TCP link is shut down and closed at once."""
    sock = getattr(port, '_socket', None)
    if isinstance(sock, socket.socket):
        with contextlib.suppress(OSError):
            sock.shutdown(socket.SHUT_RDWR)
        with contextlib.suppress(OSError):
            sock.close()
        port._socket = None  # type: ignore[attr-defined]
        port.is_open = False
        return
    with contextlib.suppress(serial.SerialException, OSError):
        port.close()
