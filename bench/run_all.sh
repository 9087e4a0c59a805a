#!/usr/bin/env bash
# Set up .venv-bench (our package + the NEO peer, see setup_bench_env.sh) and run the benchmarks.
#
# Usage: bash bench/run_all.sh [extra arguments for bench_controller.py]
#   e.g. bash bench/run_all.sh --baseline c9e428e --repeats 5000
# Results: bench/results_controller.json (and the table on stdout).
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
python="$(bash "$repo/bench/setup_bench_env.sh" | tail -n 1)"
cd "$repo"
echo "[bench] controller step (pinned to one core; NEO peer in the same run)" >&2
"$python" bench/bench_controller.py "$@"
