#!/usr/bin/env bash
# Set up the environment, then run lint, the whole test suite and the colcon CI step.
#   scripts/test.sh [PYTEST ARGS]   (with arguments: only pytest, with them, and no colcon step)
# COLLIDABILITY_SKIP_COLCON=1 skips scripts/ci_colcon.sh (colcon build, install run, colcon test).
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$repo"
# shellcheck source=scripts/setup_env.sh
source "$repo/scripts/setup_env.sh"
echo "[test] ruff check + format check"
ruff check .
ruff format --check .
echo "[test] pytest"
python -m pytest -q "$@"
if [ $# -eq 0 ] && [ -z "${COLLIDABILITY_SKIP_COLCON:-}" ]; then
  echo "[test] colcon build, run from the install, colcon test (scripts/ci_colcon.sh)"
  bash "$repo/scripts/ci_colcon.sh"
fi
