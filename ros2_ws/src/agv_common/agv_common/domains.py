"""DDS domains leased through lock files, so graphs on one machine never share one.

Two graphs on one ROS_DOMAIN_ID hear each other. A holder of domain N keeps an exclusive
``flock`` on ``<lock dir>/N.lock``; the kernel drops it when the holder exits, however it exits,
so a crashed or killed process never keeps its domain. Sweeps lease 101-232 (Fast DDS's ports
limit domains to 232) for a run each (agv_eval.domains); test processes lease one of 1-100 for
their life (agv_common.testing). No ROS.
"""

from __future__ import annotations

import fcntl
import os
import tempfile
from pathlib import Path

__all__ = ['TEST_DOMAINS', 'DomainsLeasedError', 'lease', 'lock_dir']

TEST_DOMAINS = range(1, 101)


def lock_dir() -> Path:
    """This machine's lock directory (AGV_DOMAIN_LOCK_DIR, or one in the temp directory)."""
    default = Path(tempfile.gettempdir()) / 'agv-ros-domains'
    path = Path(os.environ.get('AGV_DOMAIN_LOCK_DIR') or default)
    path.mkdir(parents=True, exist_ok=True)
    return path


class DomainsLeasedError(RuntimeError):
    """Every domain of the range asked for is held by another process."""


def lease(domains: range) -> tuple[int, int]:
    """(domain, descriptor holding its lock) for the first of ``domains`` nobody holds; closing
    the descriptor lets the domain go. DomainsLeasedError, naming the lock directory, if none is
    free."""
    where = lock_dir()
    for domain in domains:
        fd = os.open(where / f'{domain}.lock', os.O_RDWR | os.O_CREAT, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            continue
        return domain, fd
    msg = f'every DDS domain {domains.start}-{domains.stop - 1} is leased (locks in {where})'
    raise DomainsLeasedError(msg)
