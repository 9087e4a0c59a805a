#!/usr/bin/env bash
# Regenerate the committed figures in docs/figures/ (the README's picture and those of
# docs/paper.md) from the demo's in-process runs of the paper's Section 4: the first step of
# scripts/demo.sh, `collidability_sim config/paper_<law>.yaml --measure collidability
# --measure conventional`, both laws. Deterministic runs; the PNG bytes depend on matplotlib.
# Usage: scripts/docs_figures.sh [DEMO_OUT]
#   DEMO_OUT: the output folder of a scripts/demo.sh run to take the figures from (e.g.
#   out/demo); without it the two runs are made afresh into out/docs_figures (about a minute).
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$repo"
# shellcheck source=scripts/setup_env.sh
source "$repo/scripts/setup_env.sh"
if [ $# -ge 1 ]; then
  out="$1"
else
  out="$repo/out/docs_figures"
  for law in kinematic dynamic; do
    echo "[docs_figures] paper_$law: collidability vs conventional measure (in process)"
    collidability_sim "config/paper_$law.yaml" --measure collidability --measure conventional \
      --out "$out/$law" --no-record --quiet > /dev/null
  done
fi
figures="$repo/docs/figures"
take() {  # take SOURCE (under $out) NAME (under docs/figures)
  if [ ! -f "$out/$1" ]; then
    echo "[docs_figures] missing $out/$1 (run scripts/demo.sh, or this script alone)" >&2
    exit 1
  fi
  cp "$out/$1" "$figures/$2"
  echo "[docs_figures] docs/figures/$2 <- $1"
}
for measure in collidability conventional; do
  take "kinematic/$measure/snapshots.png" "kinematic_${measure}_snapshots.png"
  take "kinematic/$measure/joint_velocities.png" "kinematic_${measure}_joint_velocities.png"
  take "dynamic/$measure/snapshots.png" "dynamic_${measure}_snapshots.png"
  take "dynamic/$measure/joint_torques.png" "dynamic_${measure}_joint_torques.png"
done
take kinematic/compare_joint_velocity_norm.png kinematic_compare_joint_velocity_norm.png
take kinematic/compare_nullspace_velocity_norm.png kinematic_compare_nullspace_velocity_norm.png
take dynamic/compare_torque_norm.png dynamic_compare_torque_norm.png
take kinematic/collidability/animation.gif kinematic_collidability.gif
