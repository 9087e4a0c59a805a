#!/usr/bin/env bash
# MoveIt Servo style demo on the Panda, in realtime: goals from target_sequencer on the
# controller's ~/pose_target_cmds, the Panda file's sphere crossing the path, everything
# recorded to MCAP, the report at the end. The commands stay sensor_msgs/JointState on
# joint_command (command_out.type joint_state), the form collidability_report pairs with the
# states; test/nodes/test_servo_system.py runs the same system with the plant as a ros2_control
# forward velocity controller (float64_multi_array).
#
#   scripts/servo_demo.sh [--isolated] [OUT_DIR]      (default: a new temporary directory)
#
# Discovery as the environment says (nothing set: what a default ROS 2 shell on this machine
# uses, so `ros2 node list`, `ros2 param set` and `ros2 topic echo` there see the demo);
# --isolated keeps it on the loopback interface (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and,
# unless CYCLONEDDS_URI is set, a Cyclone URI on lo).
#
# Setup: config/panda_kinematic.yaml (collision-fitted ellipsoids, URDF limits, keep-out plane,
# self-collision) with timing.mode realtime and the outer loop at 250 Hz (the rate suggested for
# a real arm's ros2_control in front of it; see README "Steering it live").
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
repo="$(cd "$here/.." && pwd)"
[ -x "$repo/.venv/bin/python" ] && export PATH="$repo/.venv/bin:$PATH"
config="$repo/config/panda_kinematic.yaml"
isolated=''
if [ "${1:-}" = --isolated ]; then
  isolated=1
  shift
fi
out="${1:-$(mktemp -d -t servo_demo.XXXXXX)}"
mkdir -p "$out"
if [ -n "$isolated" ]; then
  export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
  unset ROS_LOCALHOST_ONLY
  if [ -z "${CYCLONEDDS_URI:-}" ]; then
    CYCLONEDDS_URI="$(python -c 'from collidability_ros.runtime.dds.discovery import LOOPBACK_CONFIG as c; print(c)')"
    export CYCLONEDDS_URI
  fi
fi

# Goals relative to where the hand starts [m]: towards the sphere's side, down, across.
python - "$config" "$out/targets.yaml" <<'PY'
import sys

import pinocchio as pin
import yaml

from collidability_ros.core.config.scenario import load_scenario

plant = load_scenario(sys.argv[1]).plant
data = plant.robot.create_data()
pin.framesForwardKinematics(plant.robot.model, data, plant.q0)
start = data.oMf[plant.robot.ee_frame_id].translation
offsets = {'side': [0.0, 0.12, 0.0], 'down': [0.05, 0.12, -0.08], 'across': [0.0, -0.1, -0.05]}
targets = {'names': list(offsets)}
for name, off in offsets.items():
    targets[name] = {'position_m': [float(a + b) for a, b in zip(start, off)]}
params = {
    'robot': {'urdf': 'panda', 'ellipsoids': {'fit': 'joints'}},
    'targets': targets,
    'tolerance_m': 0.01,
    'exit_when_done': True,
}
yaml.safe_dump({'target_sequencer': {'ros__parameters': params}}, open(sys.argv[2], 'w'))
PY

controller_args=(-p timing.mode:=realtime -p control_rate_hz:=250.0 -p command_in.type:=pose)
plant_args=(-p timing.mode:=realtime -p joint_state_rate_hz:=250.0 -p duration_s:=0.0)
overrides="['redundancy_controller.timing.mode:=realtime','redundancy_controller.control_rate_hz:=250.0','redundancy_controller.command_in.type:=pose','simulated_plant.timing.mode:=realtime','simulated_plant.joint_state_rate_hz:=250.0','simulated_plant.duration_s:=0.0']"

declare -A pids=()
start() {  # start NAME ARGS...
  local name="$1"
  shift
  "$name" --ros-args "$@" >"$out/$name.log" 2>&1 &
  pids[$name]=$!
  echo "[servo_demo] started $name (pid ${pids[$name]})"
}
stop() {  # stop NAME: SIGINT, wait
  local pid="${pids[$1]:-}"
  [ -n "$pid" ] || return 0
  kill -INT "$pid" 2>/dev/null || true
  wait "$pid" 2>/dev/null || true
  unset "pids[$1]"
}
cleanup() {
  trap - EXIT INT TERM
  for name in target_sequencer obstacle_tracker simulated_plant redundancy_controller recorder; do
    stop "$name"
  done
}
trap cleanup EXIT INT TERM
wait_for() {  # wait_for FILE PATTERN TIMEOUT_S
  local i
  for ((i = 0; i < $3 * 10; i++)); do
    grep -q "$2" "$1" 2>/dev/null && return 0
    sleep 0.1
  done
  echo "[servo_demo] no '$2' in $1 within $3 s" >&2
  return 1
}

start recorder -p "output_path:=$out/servo_demo.mcap" -p "scenario_file:=$config" \
  -p "scenario_overrides:=$overrides"
start simulated_plant --params-file "$config" "${plant_args[@]}"
start redundancy_controller --params-file "$config" "${controller_args[@]}"
wait_for "$out/redundancy_controller.log" 'law,' 300
start target_sequencer --params-file "$out/targets.yaml"
wait_for "$out/target_sequencer.log" 'target side' 120
start obstacle_tracker --params-file "$config"   # last: the sphere crosses while the arm moves
status=0
wait "${pids[target_sequencer]}" || status=$?
unset "pids[target_sequencer]"
grep -E 'target |reached' "$out/target_sequencer.log" | sed 's/^/[servo_demo] /'
cleanup
[ "$status" -eq 0 ] || { echo "[servo_demo] the sequencer failed ($status)" >&2; exit 1; }
collidability_report "$out/servo_demo.mcap" --out "$out/report" --no-animation
echo "[servo_demo] recording $out/servo_demo.mcap, report in $out/report"
