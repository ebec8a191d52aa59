"""The one transport serves serial ports and TCP: both against the simulated controller."""

from __future__ import annotations

import os
import select
import threading
import time

import pytest

from agv_motion.dmc import DmcClient, Reply, SerialUrlTransport
from agv_motion.errors import TransportError
from agv_sim.dmc_server import DmcServer
from agv_sim.galil_sim import GalilController


def _wait_replies(client: DmcClient, got: list[Reply], n: int, poll=None) -> None:
    deadline = time.monotonic() + 5.0
    while len(got) < n:
        if poll is not None:
            poll()
        client.poll(time.monotonic())
        assert time.monotonic() < deadline, 'no reply'


def test_serial_port_path_talks_dmc_through_a_pty() -> None:
    controller = GalilController()
    master, slave = os.openpty()
    stop = threading.Event()

    def device() -> None:  # the controller's RS-232 side
        buf = b''
        while not stop.is_set():
            r, _, _ = select.select([master], [], [], 0.05)
            if r:
                buf += os.read(master, 1024)
                while b'\r' in buf:
                    line, _, buf = buf.partition(b'\r')
                    os.write(master, controller.execute(line.decode()))

    th = threading.Thread(target=device, daemon=True)
    th.start()
    try:
        client = DmcClient(SerialUrlTransport(os.ttyname(slave), baudrate=19200))
        got: list[Reply] = []
        client.send('KP 12', 0.0, got.append)
        client.send('KP ?', 0.0, got.append)
        _wait_replies(client, got, 2)
        assert got == [Reply(True, ''), Reply(True, '12')]
        client.transport.close()
    finally:
        stop.set()
        th.join()
        os.close(master)
        os.close(slave)


def test_socket_url_talks_dmc_to_the_simulated_ethernet_port() -> None:
    server = DmcServer(GalilController())
    try:
        client = DmcClient(SerialUrlTransport(f'socket://127.0.0.1:{server.port}'))
        got: list[Reply] = []
        client.send('SH AB', 0.0, got.append)
        client.send('TP AB', 0.0, got.append)
        _wait_replies(client, got, 2, poll=server.poll)
        assert got == [Reply(True, ''), Reply(True, '0, 0')]
        server.drop_clients()

        def read_until_closed() -> None:
            deadline = time.monotonic() + 5.0
            while time.monotonic() < deadline:
                client.transport.read_available()

        with pytest.raises(TransportError, match='read failed'):
            read_until_closed()
    finally:
        server.close()


def test_an_unreachable_controller_is_a_transport_error() -> None:
    server = DmcServer(GalilController())
    port = server.port
    server.close()
    with pytest.raises(TransportError, match='cannot open'):
        SerialUrlTransport(f'socket://127.0.0.1:{port}')
    with pytest.raises(TransportError, match='cannot open'):
        SerialUrlTransport('/dev/no-such-tty')
