"""The suite's size both ways: test instances and distinct test functions (issue 21, item 6).

``python scripts/count_tests.py [PYTEST ARGS]`` collects the suite (``pytest --collect-only``,
nothing runs) and prints one line::

    1617 test instances from 612 distinct test functions (...)

then the functions with the most instances (parametrizations), so that a count quoted
anywhere can say how much of it is one function repeated. A test function is its node id
without the parameter brackets (``file::Class::name``).
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path
import subprocess
import sys

__all__ = ['count', 'main']

REPO = Path(__file__).resolve().parents[1]


def count(node_ids: list[str]) -> Counter:
    """Instances per test function, from pytest node ids."""
    return Counter(node_id.split('[', 1)[0] for node_id in node_ids)


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    out = subprocess.run(
        [sys.executable, '-m', 'pytest', '--collect-only', '-q', '-p', 'no:xdist', *args],
        cwd=REPO,
        capture_output=True,
        text=True,
    )
    ids = [line for line in out.stdout.splitlines() if '::' in line and not line.startswith(' ')]
    if out.returncode != 0 or not ids:
        print(out.stdout[-2000:], out.stderr[-2000:], file=sys.stderr)
        return out.returncode or 1
    per_function = count(ids)
    repeated = sum(1 for n in per_function.values() if n > 1)
    print(
        f'{len(ids)} test instances from {len(per_function)} distinct test functions '
        f'({repeated} of them parametrized)'
    )
    for name, n in per_function.most_common(5):
        print(f'  {n:4d} x {name}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
