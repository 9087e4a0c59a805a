#!/usr/bin/env bash
# Set up what is needed on a fresh machine, then reproduce Section 4 of the paper:
# both laws x both measures in process (figures, animations, metrics), then the kinematic
# scenario once more as three ROS 2 nodes over DDS in lockstep, and a comparison table.
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$repo"
# shellcheck source=scripts/setup_env.sh
source "$repo/scripts/setup_env.sh"
out="${1:-$repo/out/demo}"
mkdir -p "$out"

for law in kinematic dynamic; do
  echo "[demo] paper_$law: collidability vs conventional measure"
  collidability_sim "config/paper_$law.yaml" --measure collidability --measure conventional \
    --out "$out/$law" --quiet > "$out/$law.table.md"
  echo "## paper_$law" && cat "$out/$law.table.md" && echo
done

if [ -x "$repo/scripts/run_nodes.sh" ]; then
  echo "[demo] paper_kinematic as three nodes over DDS (lockstep)"
  bash "$repo/scripts/run_nodes.sh" config/paper_kinematic.yaml --mode lockstep \
    --duration 2.5 --record "$out/nodes_kinematic.mcap"
  if command -v collidability_report >/dev/null 2>&1; then
    collidability_report "$out/nodes_kinematic.mcap" --out "$out/nodes_kinematic_report"
  fi
fi
echo "[demo] outputs in $out"
