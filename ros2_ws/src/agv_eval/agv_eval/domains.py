"""DDS domains for concurrent runs on one machine: a run leases one of 101-232 through a lock
file (agv_common.domains) for as long as it runs; test processes lease one of 1-100 for their
life (agv_common.testing), and the scripts pick one of 1-100."""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager

from agv_common.domains import DomainsLeasedError, lease
from agv_eval.errors import RunError

__all__ = ['DOMAINS', 'lease_domain']

DOMAINS = range(101, 233)


@contextmanager
def lease_domain(domains: range = DOMAINS) -> Iterator[int]:
    """The first free domain of ``domains``, held until the block ends."""
    try:
        domain, fd = lease(domains)
    except DomainsLeasedError as err:
        raise RunError(str(err)) from err
    try:
        yield domain
    finally:
        os.close(fd)  # closing the descriptor releases the lock
