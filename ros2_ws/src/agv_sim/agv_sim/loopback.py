"""The simulated devices' ports: a non-blocking TCP server on 127.0.0.1, polled by the simulation
loop so bytes move at a definite simulated time.

It accepts clients, hands each one's incoming bytes to the caller and sends with a bounded
backlog per client: a client that does not read loses bytes, as on a serial line nobody reads,
and never stalls the simulator. The Galil port (request and reply) and the sonar
microcontroller's stream (broadcast) are both built on it.
"""

from __future__ import annotations

import contextlib
import selectors
import socket
from collections import Counter
from typing import cast

from agv_common.errors import ConfigError

__all__ = ['LoopbackServer']


class LoopbackServer:
    def __init__(self, port: int, name: str, max_backlog: int = 65536) -> None:
        try:
            self._listen = socket.create_server(('127.0.0.1', port))
        except OSError as err:
            msg = f'{name}: cannot bind 127.0.0.1:{port}: {err}'
            raise ConfigError(msg) from None
        self._listen.setblocking(False)
        self._sel = selectors.DefaultSelector()
        self._sel.register(self._listen, selectors.EVENT_READ)
        self._backlog: dict[socket.socket, bytearray] = {}
        self._max_backlog = max_backlog
        self.counters: Counter[str] = Counter()

    @property
    def port(self) -> int:
        return int(self._listen.getsockname()[1])

    @property
    def n_clients(self) -> int:
        return len(self._backlog)

    @property
    def clients(self) -> list[socket.socket]:
        return list(self._backlog)

    def poll(self, read: bool = True) -> list[tuple[socket.socket, bytes]]:
        """Accept new clients and return what the others sent; hung-up clients are dropped.
        ``read=False`` leaves their bytes waiting in the kernel (a frozen device)."""
        got: list[tuple[socket.socket, bytes]] = []
        for key, _ in self._sel.select(timeout=0):
            sock = cast(socket.socket, key.fileobj)  # only sockets are registered
            if sock is self._listen:
                self._accept()
                continue
            if not read:
                continue
            try:
                data = sock.recv(65536)
            except (BlockingIOError, InterruptedError):
                continue
            except OSError:
                data = b''
            if data:
                got.append((sock, data))
            else:
                self.drop(sock)
        for conn, backlog in list(self._backlog.items()):
            if backlog:
                self.send(conn, b'')
        return got

    def _accept(self) -> None:
        try:
            conn, _ = self._listen.accept()
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            self.counters['accept_errors'] += 1
            return
        conn.setblocking(False)
        conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self._sel.register(conn, selectors.EVENT_READ)
        self._backlog[conn] = bytearray()
        self.counters['accepted'] += 1

    def send(self, conn: socket.socket, data: bytes) -> None:
        backlog = self._backlog.get(conn)
        if backlog is None:
            return
        backlog += data
        if not backlog:
            return
        try:
            n = conn.send(backlog)
        except (BlockingIOError, InterruptedError):
            n = 0
        except OSError:
            self.drop(conn)
            return
        del backlog[:n]
        if len(backlog) > self._max_backlog:
            self.counters['backlog_dropped'] += len(backlog)
            backlog.clear()

    def broadcast(self, data: bytes) -> None:
        for conn in list(self._backlog):
            self.send(conn, data)

    def drop(self, conn: socket.socket) -> None:
        if self._backlog.pop(conn, None) is None:
            return
        self.counters['hung_up'] += 1
        with contextlib.suppress(KeyError, ValueError):
            self._sel.unregister(conn)
        with contextlib.suppress(OSError):
            conn.close()

    def drop_clients(self) -> None:
        """Close every client connection, as a cable pulled out would."""
        for conn in list(self._backlog):
            self.drop(conn)

    def close(self) -> None:
        self.drop_clients()
        with contextlib.suppress(KeyError, ValueError):
            self._sel.unregister(self._listen)
        self._listen.close()
        self._sel.close()
