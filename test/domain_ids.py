"""ROS_DOMAIN_IDs for the suite: one per test, disjoint between pytest-xdist workers.

Each test that starts DDS participants takes a fresh domain, so that no two tests running at
the same time (on the two workers of ``scripts/test.sh``) see each other's nodes. The worker's
share of the range is walked by one counter for the whole worker process; the start is mixed
with the process id, so that a second run of the suite on the same machine starts elsewhere.
"""

import itertools
import os

__all__ = ['new_domain']

#: Domain ids used [first, last]: inside Cyclone DDS's port mapping (7400 + 250 d + offsets).
_FIRST, _LAST = 20, 229
_counter = itertools.count()


def new_domain() -> int:
    """A ROS_DOMAIN_ID no other test of this run is using now."""
    workers = int(os.environ.get('PYTEST_XDIST_WORKER_COUNT', '1'))
    worker = int(os.environ.get('PYTEST_XDIST_WORKER', 'gw0').removeprefix('gw'))
    width = (_LAST - _FIRST + 1) // workers
    start = (os.getpid() * 7) % width
    return _FIRST + worker * width + (start + next(_counter)) % width
