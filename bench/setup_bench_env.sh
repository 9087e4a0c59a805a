#!/usr/bin/env bash
# Create or refresh the benchmark's own virtual environment in .venv-bench (idempotent).
#
# .venv-bench holds the peer baseline (Robotics Toolbox for Python's NEO controller: roboticstoolbox,
# spatialgeometry, qpsolvers + quadprog) next to our runtime dependencies and our package (editable,
# no deps), so that ours and the peer are timed in the same process of the same benchmark run.
# Bench-only packages never enter .venv or the runtime requirements; every version is pinned in the
# "bench only" section of constraints.txt. The test requirements (pytest, dask[distributed]) come
# too, so that the tests of the NEO peer (test/evaluation/test_neo.py) and sweeps with the 'neo'
# measure on dask workers run here. Needs only PyPI.
#
# Usage: bash bench/setup_bench_env.sh          (prints the venv's python on its last line)
#        COLLIDABILITY_BENCH_VENV=/path PYTHON=python3.11 bash bench/setup_bench_env.sh
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="${COLLIDABILITY_BENCH_VENV:-$repo/.venv-bench}"
python="${PYTHON:-python3}"

if [ ! -x "$venv/bin/python" ]; then
  echo "[bench-setup] creating virtual environment in $venv" >&2
  "$python" -m venv "$venv"
fi
stamp="$venv/.collidability_bench_stamp"
want="$(cat "$repo/constraints.txt" "$repo/requirements.txt" "$repo/requirements-test.txt" \
  "$repo/bench/requirements.txt" "$repo/setup.py" "$repo/bench/setup_bench_env.sh" \
  | sha256sum | cut -d' ' -f1)"
if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$want" ]; then
  echo "[bench-setup] installing runtime + bench dependencies (pinned in constraints.txt)" >&2
  pip_install=("$venv/bin/python" -m pip install -q --disable-pip-version-check)
  "${pip_install[@]}" --upgrade pip setuptools wheel
  "${pip_install[@]}" -c "$repo/constraints.txt" -r "$repo/requirements.txt" \
    -r "$repo/requirements-test.txt" -r "$repo/bench/requirements.txt"
  "${pip_install[@]}" --no-deps --no-build-isolation -e "$repo"
  # Fail here, not in the middle of a benchmark, if the set does not import together.
  "$venv/bin/python" -c 'import numpy, pinocchio, coal, roboticstoolbox, spatialgeometry, qpsolvers
import collidability_ros
if "quadprog" not in qpsolvers.available_solvers:
    raise SystemExit("qpsolvers does not see quadprog")'
  echo "$want" > "$stamp"
fi
echo "$venv/bin/python"
