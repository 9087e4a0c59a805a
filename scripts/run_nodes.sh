#!/usr/bin/env bash
# Start obstacle_tracker, redundancy_controller and simulated_plant as separate processes
# (launch-free), configured by one ROS 2 parameter file.
#
#   scripts/run_nodes.sh CONFIG [--mode lockstep|realtime] [--duration S] [--record FILE.mcap]
#                               [--measure collidability|conventional|none] [--pin] [--busy-wait]
#                               [--composed] [--isolated]
#
# Runs from a checkout (scripts/run_nodes.sh) or from an install (colcon or pip:
# PREFIX/lib/collidability_ros/run_nodes.sh, also `ros2 run collidability_ros run_nodes.sh`).
# The nodes start with `ros2 run collidability_ros <node>` where the ros2 CLI is there, else
# from the ament prefix or PATH (see below). Overrides go to the nodes that own them: --mode -> timing.mode
# (controller, plant; lockstep also sets use_sim_time for tracker, controller and recorder),
# --duration -> simulated_plant.duration_s, --measure -> redundancy_controller.measure,
# --pin -> timing.cpu (controller on the last CPU it may use, plant on the first),
# --busy-wait -> redundancy_controller.timing.busy_wait (it then takes a whole core).
# --record starts the MCAP recorder first and stops it last (SIGINT, so it finishes the file).
# --composed runs the same nodes (recorder included) in one process on one executor
# (collidability_system; each override above is prefixed with its node's name, as rules aimed at
# one node of a multi-node process are); in realtime it also sets
# redundancy_controller.timing.trigger:=joint_states (answer each state on arrival: a control
# timer in the same thread as the plant's would only add up to a period of latency).
# --isolated keeps the run on this machine's loopback interface (ROS_AUTOMATIC_DISCOVERY_RANGE=
# LOCALHOST and, unless CYCLONEDDS_URI is set, a Cyclone URI on lo): for tests and benchmarks
# that must not meet other runs. Without it the nodes discover as rmw_cyclonedds does with the
# environment it is given: with nothing set, SUBNET on the default interface, so a default
# ROS 2 shell on the same machine sees them (`ros2 node list`, `ros2 param`, `ros2 topic`).
# Logs go to a temporary directory printed at start. Every node is stopped on exit, Ctrl-C or
# the failure of any; the exit status is non-zero if any node failed (a node that exits 0, e.g.
# after a signal sent to it alone, ends the run cleanly). With a duration the script returns
# when the plant has finished.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
repo="$(cd "$here/.." && pwd)"  # a source checkout, when run from its scripts/

usage() {
  sed -n '5,7p' "${BASH_SOURCE[0]}" | sed 's/^# *//' >&2
  exit 2
}
[ $# -ge 1 ] || usage
config="$1"
shift
mode='' duration='' record='' measure='' pin='' busy='' composed='' isolated=''
while [ $# -gt 0 ]; do
  case "$1" in
    --mode) mode="${2:?--mode needs lockstep or realtime}"; shift 2 ;;
    --duration) duration="${2:?--duration needs seconds}"; shift 2 ;;
    --record) record="${2:?--record needs a file}"; shift 2 ;;
    --measure) measure="${2:?--measure needs a measure}"; shift 2 ;;
    --pin) pin=1; shift ;;
    --busy-wait) busy=1; shift ;;
    --composed) composed=1; shift ;;
    --isolated) isolated=1; shift ;;
    -h|--help) usage ;;
    *) echo "[run_nodes] unknown argument: $1" >&2; usage ;;
  esac
done
[ -f "$config" ] || { echo "[run_nodes] no such parameter file: $config" >&2; exit 2; }
config="$(cd "$(dirname "$config")" && pwd)/$(basename "$config")"
case "$mode" in ''|lockstep|realtime) ;; *) echo "[run_nodes] --mode: lockstep or realtime" >&2; exit 2 ;; esac
if [ -n "$duration" ]; then
  # ROS parameters are typed: a double needs a decimal point.
  [[ "$duration" =~ ^[0-9]+([.][0-9]*)?$ ]] || { echo "[run_nodes] --duration: seconds" >&2; exit 2; }
  [[ "$duration" == *.* ]] || duration="$duration.0"
fi

# Discovery as ROS 2 does it (both runtimes): ROS_AUTOMATIC_DISCOVERY_RANGE, ROS_STATIC_PEERS,
# ROS_LOCALHOST_ONLY, CYCLONEDDS_URI, as given (nothing set: what a default ROS 2 shell uses).
# --isolated: stay on this machine and on its loopback interface.
if [ -n "$isolated" ]; then
  export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
  unset ROS_LOCALHOST_ONLY
  if [ -z "${CYCLONEDDS_URI:-}" ]; then
    # collidability_ros.runtime.dds.discovery.LOOPBACK_CONFIG: the lo interface (plus what
    # LOCALHOST sets, for DDS programs that do not read the ROS variables)
    export CYCLONEDDS_URI='<CycloneDDS><Domain><General><Interfaces><NetworkInterface address="127.0.0.1"/></Interfaces><AllowMulticast>false</AllowMulticast></General><Discovery><ParticipantIndex>auto</ParticipantIndex><MaxAutoParticipantIndex>32</MaxAutoParticipantIndex><Peers><Peer address="localhost"/></Peers></Discovery></Domain></CycloneDDS>'
  fi
fi

# Where the nodes come from, in this order: `ros2 run` when the ros2 CLI knows the package;
# else PREFIX/lib/collidability_ros/NODE, the file `ros2 run` would start, of the first ament
# prefix holding the package's ament index marker: from AMENT_PREFIX_PATH (a sourced colcon
# install) or the prefix this script is installed in (PREFIX/lib/collidability_ros/); else the
# console scripts of the prefix (pip: PREFIX/bin) or on PATH (the .venv of scripts/setup_env.sh
# in a checkout).
package=collidability_ros
ament_bindir() {
  local prefix IFS=:
  for prefix in ${AMENT_PREFIX_PATH:-} "$(cd "$here/../.." && pwd)"; do
    if [ -n "$prefix" ] && [ -e "$prefix/share/ament_index/resource_index/packages/$package" ] &&
      [ -x "$prefix/lib/$package/simulated_plant" ]; then
      echo "$prefix/lib/$package"
      return 0
    fi
  done
  return 1
}
launcher=()
if command -v ros2 >/dev/null 2>&1 && ros2 pkg prefix "$package" >/dev/null 2>&1; then
  launcher=(ros2 run "$package")
  bindir="$(ros2 pkg prefix "$package")/lib/$package"
elif bindir="$(ament_bindir)"; then
  :
elif [ -x "$here/../../bin/simulated_plant" ]; then  # pip: PREFIX/bin, PATH or not
  bindir="$(cd "$here/../../bin" && pwd)"
else
  [ -x "$repo/.venv/bin/python" ] && export PATH="$repo/.venv/bin:$PATH"
  command -v simulated_plant >/dev/null 2>&1 || {
    echo "[run_nodes] node executables not found: source a colcon install (install/setup.bash)," \
      "install the package (pip), or run 'source scripts/setup_env.sh' in a checkout" >&2
    exit 2
  }
  bindir="$(dirname "$(command -v simulated_plant)")"
fi
if [ -n "$record" ] && [ ! -x "$bindir/recorder" ]; then
  echo "[run_nodes] --record needs the 'recorder' node, which is not in $bindir" >&2
  exit 2
fi
# The Python the nodes run with (their shebang), to read the file's mode below.
node_python="$(sed -n '1s/^#!//p' "$bindir/simulated_plant")"

if [ -z "$mode" ]; then  # the file's own mode decides use_sim_time
  # shellcheck disable=SC2086  # the shebang may be "/usr/bin/env python3"
  mode="$(${node_python:-python3} - "$config" 2>/dev/null <<'PY' || true
import sys
from collidability_ros.core.config.scenario import load_scenario
print(load_scenario(sys.argv[1]).plant.timing_mode)
PY
)"
  mode="${mode:-realtime}"
fi
tracker=() controller=(-p "timing.mode:=$mode") plant=(-p "timing.mode:=$mode") recorder=()
if [ "$mode" = lockstep ]; then
  tracker+=(-p use_sim_time:=true)
  controller+=(-p use_sim_time:=true)
  recorder+=(-p use_sim_time:=true)
fi
[ -n "$duration" ] && plant+=(-p "duration_s:=$duration")
[ -n "$measure" ] && controller+=(-p "measure:=$measure")
[ -n "$busy" ] && controller+=(-p timing.busy_wait:=true)
if [ -n "$pin" ]; then
  read -r first_cpu last_cpu < <("${PYTHON:-python3}" -c \
    'import os; c = sorted(os.sched_getaffinity(0)); print(c[0], c[-1])')
  controller+=(-p "timing.cpu:=$last_cpu")
  plant+=(-p "timing.cpu:=$first_cpu")
fi

logs="$(mktemp -d -t collidability_nodes.XXXXXX)"
echo "[run_nodes] $(basename "$config"), $mode mode; logs in $logs"
detach=''
command -v setsid >/dev/null 2>&1 && detach=setsid
declare -A pids=()
start() {  # start NAME ARGS...: one node, its output in $logs/NAME.log
  local name="$1"
  shift
  # Own session: a Ctrl-C reaches the script only, which then stops each node once.
  local cmd=("$bindir/$name")
  if [ "$name" = collidability_system ] && [ ! -x "$bindir/$name" ]; then
    # a checkout whose venv predates the entry point: the module, with the nodes' Python
    # shellcheck disable=SC2206  # the shebang may be "/usr/bin/env python3"
    cmd=(${node_python:-python3} -m collidability_ros.nodes.system)
  elif [ ${#launcher[@]} -ne 0 ]; then
    cmd=("${launcher[@]}" "$name")
  fi
  $detach "${cmd[@]}" --ros-args --params-file "$config" "$@" \
    >"$logs/$name.log" 2>&1 &
  pids[$name]=$!
  echo "[run_nodes] started $name (pid ${pids[$name]})"
}

failed=0
stop_one() {  # stop_one NAME SIGNAL TIMEOUT_S: signal, wait, SIGKILL if it does not exit
  local name="$1" sig="$2" timeout="$3" pid="${pids[$1]:-}" status=0 i
  [ -n "$pid" ] || return 0
  kill -s "$sig" "$pid" 2>/dev/null || true
  for ((i = 0; i < timeout * 10; i++)); do
    kill -0 "$pid" 2>/dev/null || break
    sleep 0.1
  done
  kill -0 "$pid" 2>/dev/null && { echo "[run_nodes] $name did not stop: SIGKILL" >&2; kill -9 "$pid"; }
  wait "$pid" 2>/dev/null || status=$?
  unset "pids[$name]"
  if [ "$status" -ne 0 ]; then
    echo "[run_nodes] $name exited with status $status (log: $logs/$name.log)" >&2
    failed=1
  fi
}
cleanup() {
  trap - EXIT INT TERM
  local name
  for name in simulated_plant redundancy_controller obstacle_tracker; do
    stop_one "$name" INT 10
  done
  stop_one collidability_system INT 30
  stop_one recorder INT 30
  [ "$failed" -eq 0 ] && echo "[run_nodes] all nodes stopped cleanly" || \
    echo "[run_nodes] some node failed; logs in $logs" >&2
  exit "$failed"
}
trap cleanup EXIT
trap 'echo "[run_nodes] interrupted"; cleanup' INT TERM

recorder=(-p "output_path:=$record" -p "scenario_file:=$config" "${recorder[@]}")
if [ -n "$composed" ]; then
  [ "$mode" = realtime ] && controller+=(-p timing.trigger:=joint_states)
  system=() nodes=(obstacle_tracker redundancy_controller simulated_plant)
  [ -n "$record" ] && nodes=(recorder "${nodes[@]}")
  prefixed() {  # prefixed NODE -p a:=1 -p b:=2 ...: append -p NODE:a:=1 ... to system
    local node="$1"
    shift
    while [ $# -ge 2 ]; do system+=("$1" "$node:$2"); shift 2; done
  }
  prefixed obstacle_tracker "${tracker[@]}"
  prefixed redundancy_controller "${controller[@]}"
  prefixed simulated_plant "${plant[@]}"
  [ -n "$record" ] && prefixed recorder "${recorder[@]}"
  start collidability_system "${system[@]}" -- "${nodes[@]}"
else
  [ -n "$record" ] && start recorder "${recorder[@]}"
  start obstacle_tracker "${tracker[@]}"
  start redundancy_controller "${controller[@]}"
  start simulated_plant "${plant[@]}"
fi

# Wait for the first node to exit: the plant finishing its duration_s is the normal end.
while :; do
  status=0
  wait -n -p exited "${pids[@]}" || status=$?
  [ -n "${exited:-}" ] || continue
  for name in "${!pids[@]}"; do [ "${pids[$name]}" = "$exited" ] && break; done
  unset "pids[$name]"
  if [[ "$name" =~ ^(simulated_plant|collidability_system)$ ]] && [ "$status" -eq 0 ] &&
    grep -q 'finished:' "$logs/$name.log"; then
    echo "[run_nodes] $name finished: $(grep 'finished:' "$logs/$name.log" | tail -n 1)"
  elif [ "$status" -eq 0 ]; then  # stopped by a signal of its own (e.g. kill -INT): no failure
    echo "[run_nodes] $name exited cleanly (status 0); stopping the others"
  else
    echo "[run_nodes] $name exited with status $status (log: $logs/$name.log)" >&2
    tail -n 5 "$logs/$name.log" >&2
    failed=1
  fi
  break
done
