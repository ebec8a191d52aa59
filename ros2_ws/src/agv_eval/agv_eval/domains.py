"""DDS domains for concurrent runs on one machine: leased through lock files.

Two graphs on one ROS_DOMAIN_ID hear each other. A run leases a domain by holding an exclusive
``flock`` on ``<lock dir>/<id>.lock`` for as long as it runs; the kernel drops the lock when the
holder exits, however it exits, so a crashed or killed run never keeps its domain. Sweeps lease
from 101-232 (Fast DDS's ports limit domains to 232); tests and the scripts pick 1-100.
"""

from __future__ import annotations

import fcntl
import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from agv_eval.errors import RunError

__all__ = ['DOMAINS', 'lease_domain', 'lock_dir']

DOMAINS = range(101, 233)


def lock_dir() -> Path:
    """This machine's lock directory (AGV_DOMAIN_LOCK_DIR, or one in the temp directory)."""
    default = Path(tempfile.gettempdir()) / 'agv-ros-domains'
    path = Path(os.environ.get('AGV_DOMAIN_LOCK_DIR') or default)
    path.mkdir(parents=True, exist_ok=True)
    return path


@contextmanager
def lease_domain(domains: range = DOMAINS) -> Iterator[int]:
    """The first free domain of ``domains``, held until the block ends."""
    where = lock_dir()
    for domain in domains:
        fd = os.open(where / f'{domain}.lock', os.O_RDWR | os.O_CREAT, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            continue
        try:
            yield domain
        finally:
            os.close(fd)  # closing the descriptor releases the lock
        return
    msg = f'every DDS domain {domains.start}-{domains.stop - 1} is leased (locks in {where})'
    raise RunError(msg)
