#!/usr/bin/env bash
# Set up what is needed on a fresh machine, then reproduce Section 4 of the paper:
# both laws x both measures in process (figures, animations, recordings, metrics), then the
# kinematic scenario once more as three ROS 2 nodes over DDS in lockstep, reported from its
# recording next to the in-process run; then the Franka Panda setup (example-robot-data, real
# limits, keep-out plane, self-collision), both laws, with 'none' beside both measures.
# Usage: scripts/demo.sh [OUTPUT_DIR]   (default: out/demo)
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$repo"
# shellcheck source=scripts/setup_env.sh
source "$repo/scripts/setup_env.sh"
out="${1:-$repo/out/demo}"
mkdir -p "$out"

for law in kinematic dynamic; do
  echo "[demo] paper_$law: collidability vs conventional measure (in process)"
  collidability_sim "config/paper_$law.yaml" --measure collidability --measure conventional \
    --out "$out/$law" --quiet > "$out/$law.table.md"
  echo "## paper_$law" && cat "$out/$law.table.md" && echo
done

echo "[demo] paper_kinematic as three nodes over DDS (lockstep), recorded"
rm -f "$out/nodes_kinematic.mcap"
bash "$repo/scripts/run_nodes.sh" config/paper_kinematic.yaml --mode lockstep \
  --duration 2.5 --record "$out/nodes_kinematic.mcap"
echo "[demo] node run (left) against the in-process run (right), both from their recordings"
collidability_report "$out/nodes_kinematic.mcap" \
  --compare "$out/kinematic/collidability/run.mcap" --out "$out/nodes_kinematic_report"

for law in kinematic dynamic; do
  echo "[demo] panda_$law: none vs collidability vs conventional measure (in process)"
  collidability_sim "config/panda_$law.yaml" --measure none --measure collidability \
    --measure conventional --out "$out/panda_$law" --quiet > "$out/panda_$law.table.md"
  echo "## panda_$law" && cat "$out/panda_$law.table.md" && echo
done
echo "[demo] outputs in $out"
