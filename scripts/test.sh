#!/usr/bin/env bash
# Set up the environment, then run lint and the whole test suite.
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
