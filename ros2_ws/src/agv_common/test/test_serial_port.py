"""Driver ports by URL: Nagle off on TCP, and closing without pyserial's 0.3 s sleep."""

from __future__ import annotations

import socket
import time

from agv_common.serial_port import close_port, open_port


def test_a_tcp_port_has_nagle_off_and_closes_at_once() -> None:
    with socket.create_server(('127.0.0.1', 0)) as server:
        port = open_port(f'socket://127.0.0.1:{server.getsockname()[1]}', timeout=0)
        conn, _ = server.accept()
        with conn:
            sock = port._socket  # type: ignore[attr-defined]
            assert sock.getsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY)
            port.write(b'TP AB\r')
            port.write(b'TV AB\r')
            conn.settimeout(2.0)
            got = b''
            deadline = time.monotonic() + 2.0
            while len(got) < 12 and time.monotonic() < deadline:
                got += conn.recv(64)
            assert got == b'TP AB\rTV AB\r'
            t0 = time.monotonic()
            close_port(port)
            assert time.monotonic() - t0 < 0.1  # pyserial's own close sleeps 0.3 s
            assert not port.is_open
            assert conn.recv(64) == b''  # the peer sees the link closed
            close_port(port)  # twice is harmless


def test_a_loop_port_opens_and_closes_the_pyserial_way() -> None:
    port = open_port('loop://', timeout=0)
    port.write(b'abc')
    assert port.read(3) == b'abc'
    close_port(port)
    assert not port.is_open
