"""ROS_DOMAIN_IDs for the suite: one per test, disjoint between pytest-xdist workers.

Each test that starts DDS participants takes a fresh domain, so that no two tests running at
the same time (on the two workers of ``scripts/test.sh``) see each other's nodes. The worker's
share of the range is walked by one counter for the whole worker process; the start is mixed
with the process id, so that a second run of the suite on the same machine starts elsewhere.
A domain some process on this machine already uses (a node another run left behind, a user's
own nodes) is skipped: its participants hold their unicast discovery ports, which the RTPS
port mapping derives from the domain (DDSI-RTPS 2.x, 9.6.1.1, Cyclone DDS's defaults: port base
7400, domain gain 250, participant gain 2, unicast discovery offset 10; seen with ``ss -uanp``:
a participant of domain 50 with index 0 binds 0.0.0.0:19910).
"""

import itertools
import os
import socket

__all__ = ['in_use', 'new_domain']

#: Domain ids used [first, last]: inside Cyclone DDS's port mapping (7400 + 250 d + offsets).
_FIRST, _LAST = 20, 229
_counter = itertools.count()


#: Participant indices checked: the suite's Cyclone configuration's MaxAutoParticipantIndex.
_PARTICIPANTS = 32


def in_use(domain: int) -> bool:
    """Whether a DDS participant on this machine holds a unicast discovery port of ``domain``."""
    for index in range(_PARTICIPANTS):
        port = 7400 + 250 * domain + 10 + 2 * index
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
            try:
                probe.bind(('127.0.0.1', port))
            except OSError:
                return True
    return False


def new_domain() -> int:
    """A ROS_DOMAIN_ID no other test of this run, and no other process here, is using now.

    Raises:
        RuntimeError: every domain of this worker's share is in use.
    """
    workers = int(os.environ.get('PYTEST_XDIST_WORKER_COUNT', '1'))
    worker = int(os.environ.get('PYTEST_XDIST_WORKER', 'gw0').removeprefix('gw'))
    width = (_LAST - _FIRST + 1) // workers
    start = (os.getpid() * 7) % width
    for _ in range(width):
        domain = _FIRST + worker * width + (start + next(_counter)) % width
        if not in_use(domain):
            return domain
    raise RuntimeError(f'every ROS_DOMAIN_ID of worker {worker} ({width} of them) is in use')
