#!/usr/bin/env bash
# Set up the environment, then run lint, the whole test suite and the colcon CI step.
#   scripts/test.sh [PYTEST ARGS]   (with arguments: only pytest with them, in one process,
#                                    and no colcon step)
# COLLIDABILITY_SKIP_COLCON=1 skips scripts/ci_colcon.sh (colcon build, install run, colcon test).
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$repo"
# shellcheck source=scripts/setup_env.sh
source "$repo/scripts/setup_env.sh"
echo "[test ${SECONDS}s] ruff check + format check"
ruff check .
ruff format --check .
if [ $# -eq 0 ]; then
  # The whole suite on one pytest-xdist worker per core (at most 4), each test file on one worker
  # (its module fixtures run once); test/domain_ids.py keeps the workers' DDS domains apart.
  workers="${COLLIDABILITY_TEST_WORKERS:-$(nproc)}"
  [ "$workers" -le 4 ] || workers=4
  # Compile the Numba kernels into their on-disk cache once, before the workers and the node
  # processes they start would each compile them at the same time (~30 s apiece).
  echo "[test ${SECONDS}s] compiling the kernels (once per checkout; cached)"
  python -c "from collidability_ros.core import _compiled; _compiled.compile_all(jobs=$workers)"
  echo "[test ${SECONDS}s] pytest on $workers workers"
  python -m pytest -q -n "$workers" --dist loadfile --durations=12
  # The suite's size both ways: test instances and distinct test functions.
  python "$repo/scripts/count_tests.py"
else
  echo "[test ${SECONDS}s] pytest"
  python -m pytest -q "$@"
fi
if [ $# -eq 0 ] && [ -z "${COLLIDABILITY_SKIP_COLCON:-}" ]; then
  echo "[test ${SECONDS}s] colcon build, run from the install, colcon test (scripts/ci_colcon.sh)"
  bash "$repo/scripts/ci_colcon.sh"
fi
