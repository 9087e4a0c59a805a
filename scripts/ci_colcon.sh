#!/usr/bin/env bash
# CI step (called by scripts/test.sh): the package as a ROS 2 user builds, runs and tests it.
#
#   scripts/ci_colcon.sh [--keep]     (--keep: leave the temporary workspace, print its path)
#
# colcon-core, colcon-ros and colcon-test-result come from PyPI (requirements-colcon.txt,
# pinned in constraints.txt) into their own virtual environment, .venv-colcon
# (COLLIDABILITY_COLCON_VENV), rebuilt only when those files change. Its Python also sees the
# package's dependencies from .venv (scripts/setup_env.sh), as a ROS machine's system Python
# has colcon beside what rosdep installed; it never sees this checkout.
# Then, in a temporary workspace holding a copy of the package (the files git knows of):
#   1. `colcon build` and `colcon build --symlink-install` (two install bases), and the layout
#      of each: ament index marker, share/collidability_ros/{package.xml,config,urdf}, every
#      console script and run_nodes.sh in lib/collidability_ros/;
#   2. with the install sourced, every executable found the way `ros2 run` finds it (the first
#      prefix on AMENT_PREFIX_PATH with the package's marker, then lib/<package>/<exe>); the
#      argparse ones answer --help;
#   3. a short lockstep run of the three nodes from the install with --record, through the
#      installed run_nodes.sh and the installed share config; the recording is checked;
#   4. `colcon test` of a subset (COLCON_TESTS below: the layer and package checks, and a node
#      test that starts the installed executables through run_nodes.sh in real time and finds
#      them from a default participant; the whole suite already ran under scripts/test.sh, and
#      step 3 ran and recorded the nodes from the install), failing the step on any test failure.
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
package=collidability_ros
keep=''
[ "${1:-}" = --keep ] && keep=1

# shellcheck source=scripts/setup_env.sh
source "$repo/scripts/setup_env.sh"
deps_site="$(python -c 'import sysconfig; print(sysconfig.get_path("purelib"))')"

venv="${COLLIDABILITY_COLCON_VENV:-$repo/.venv-colcon}"
want="$(cat "$repo/constraints.txt" "$repo/requirements-colcon.txt" <(echo "$deps_site") |
  sha256sum | cut -d' ' -f1)"
stamp="$venv/.collidability_colcon_stamp"
if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$want" ]; then
  echo "[ci_colcon ${SECONDS}s] creating $venv (colcon from PyPI, pinned in constraints.txt)"
  rm -rf "$venv"
  python3 -m venv "$venv"
  # Installed by the pip of .venv (recent: it resolves several times faster than the one a new
  # venv bundles) into the new venv (--python).
  python -m pip --python "$venv/bin/python" install -q --no-compile --disable-pip-version-check \
    -c "$repo/constraints.txt" -r "$repo/requirements-colcon.txt"
  # The package's dependencies, as a site directory (its .pth files run: pin's cmeel prefix).
  own_site="$("$venv/bin/python" -c 'import sysconfig; print(sysconfig.get_path("purelib"))')"
  echo "import site; site.addsitedir('$deps_site')" > "$own_site/zz_collidability_deps.pth"
  echo "$want" > "$stamp"
fi
colcon="$venv/bin/colcon"

ws="$(mktemp -d -t collidability_colcon.XXXXXX)"
if [ -n "$keep" ]; then
  echo "[ci_colcon ${SECONDS}s] workspace kept in $ws"
else
  trap 'rm -rf "$ws"' EXIT
fi
mkdir -p "$ws/src/$package"
# A copy of the package as a clone has it (tracked and new files, nothing ignored).
(cd "$repo" && git ls-files -z --cached --others --exclude-standard |
  while IFS= read -r -d '' f; do [ -f "$f" ] && printf '%s\0' "$f"; done |
  tar --null -T - -cf -) | tar -C "$ws/src/$package" -xf -

mapfile -t scripts < <(sed -n "s/^ *'\([a-z_]*\) = $package\..*/\1/p" "$repo/setup.py")
[ "${#scripts[@]}" -ge 7 ] || { echo "[ci_colcon ${SECONDS}s] no console scripts found in setup.py" >&2; exit 1; }
export PYTHONWARNINGS='ignore:::setuptools.command.install,ignore:::setuptools.command.develop'
cd "$ws"
for variant in install install-symlink; do
  flags=()
  [ "$variant" = install-symlink ] && flags=(--symlink-install)
  echo "[ci_colcon ${SECONDS}s] colcon build ${flags[*]:-} -> $variant"
  "$colcon" build "${flags[@]}" --base-paths src --build-base "build-$variant" \
    --install-base "$variant" > "$ws/$variant.log" 2>&1 ||
    { cat "$ws/$variant.log" >&2; exit 1; }
  prefix="$ws/$variant/$package"
  for path in "share/ament_index/resource_index/packages/$package" "share/$package/package.xml" \
    "share/$package/config/paper_kinematic.yaml" "share/$package/config/paper_dynamic.yaml" \
    "share/$package/urdf/paper_arm.urdf"; do
    [ -e "$prefix/$path" ] || { echo "[ci_colcon ${SECONDS}s] $variant: missing $path" >&2; exit 1; }
  done
  for exe in "${scripts[@]}" run_nodes.sh; do
    [ -x "$prefix/lib/$package/$exe" ] ||
      { echo "[ci_colcon ${SECONDS}s] $variant: lib/$package/$exe missing or not executable" >&2; exit 1; }
  done
done
echo "[ci_colcon ${SECONDS}s] layout of both installs: marker, share/, ${#scripts[@]} executables + run_nodes.sh"

# From here on as a user of the (plain) install: sourced, nothing of the checkout.
set +u  # colcon's setup scripts read unset variables
# shellcheck disable=SC1091
source "$ws/install/setup.sh"  # colcon-core writes sh scripts (setup.bash: colcon-bash)
set -u
ros2_run_path() {  # ros2_run_path PACKAGE EXE: what `ros2 run PACKAGE EXE` would start
  local prefix IFS=:
  for prefix in ${AMENT_PREFIX_PATH:-}; do
    if [ -e "$prefix/share/ament_index/resource_index/packages/$1" ]; then
      [ -x "$prefix/lib/$1/$2" ] && { echo "$prefix/lib/$1/$2"; return 0; }
      return 1
    fi
  done
  return 1
}
for exe in "${scripts[@]}"; do
  path="$(ros2_run_path "$package" "$exe")" ||
    { echo "[ci_colcon ${SECONDS}s] ros2 run would not find $exe" >&2; exit 1; }
  [ "$path" = "$ws/install/$package/lib/$package/$exe" ] ||
    { echo "[ci_colcon ${SECONDS}s] $exe resolves to $path, not to the install" >&2; exit 1; }
  case "$exe" in
    collidability_system) ;;  # a node executable (--ros-args), as the other nodes
    replay|collidability_*)
      (cd "$ws" && "$path" --help | head -n 1 | grep -q '^usage: ') ||
        { echo "[ci_colcon ${SECONDS}s] $exe --help failed" >&2; exit 1; } ;;
  esac
done
echo "[ci_colcon ${SECONDS}s] every executable found as ros2 run finds it; --help of the argparse ones"

share="$ws/install/$package/share/$package"
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( ($$ * 3) % 190 + 30 ))}"
run_log="$ws/run_nodes.log"
python_exe="$(sed -n '1s/^#!//p' "$(ros2_run_path "$package" simulated_plant)")"
# The install is a fresh copy: fill its kernel cache once, in parallel, before three nodes
# would each compile the same kernels. Numba keys a cache entry on its module's content (a
# hash; older Numba on modification time and size), not on its path: the checkout's cache
# (scripts/test.sh filled it) is copied in, and only what it lacks or what no longer matches
# its module is compiled. The runs below use the paper files, whose safety filter is off: its
# kernels are left to a first use.
installed="$(cd "$ws" && $python_exe -c 'import collidability_ros, os
print(os.path.dirname(os.path.dirname(collidability_ros.__file__)))')"
(cd "$repo" && find "$package" -path '*/__pycache__/*.nb[ic]' -print0 | tar --null -T - -cf -) |
  tar -C "$installed" -xf -
(cd "$ws" && $python_exe -c "from collidability_ros.core import _compiled
_compiled.compile_all(jobs=$(nproc), skip=('laws._safety_kernels',))")
"$(ros2_run_path "$package" run_nodes.sh)" "$share/config/paper_kinematic.yaml" \
  --mode lockstep --duration 0.3 --record "$ws/run.mcap" > "$run_log" 2>&1 ||
  { cat "$run_log" >&2; echo "[ci_colcon ${SECONDS}s] run_nodes.sh from the install failed" >&2; exit 1; }
grep -q 'finished: 301 ticks' "$run_log" || { cat "$run_log" >&2; exit 1; }
(cd "$ws" && $python_exe - "$ws/run.mcap" <<'PY'
import sys
import collidability_ros
from collidability_ros.recording import inspect_recording
assert '/install/' in collidability_ros.__file__, collidability_ros.__file__
counts = {c.topic: c.message_count for c in inspect_recording(sys.argv[1]).channels}
# 301 ticks: every state (re-published ones too); the commands but perhaps the first few,
# sent before the recorder had discovered the controller.
assert counts.get('/joint_states', 0) >= 301 and counts.get('/joint_command', 0) >= 280, counts
print('[ci_colcon] lockstep run from the install recorded', counts)
PY
)

# What colcon test runs: the layer and packaging checks, and a node-run test in real time (the
# lockstep run from the install is step 3 above; the whole suite, the rest of test_run_nodes.py
# included, ran in scripts/test.sh before this).
COLCON_TESTS=(
  test/test_layers.py
  test/test_packaging.py ' -m' 'not packaging'  # colcon: a leading space keeps '-m' an argument
  test/nodes/test_run_nodes.py::test_default_run_is_seen_by_a_default_ros2_participant
)
echo "[ci_colcon ${SECONDS}s] colcon test: ${COLCON_TESTS[*]}"
"$colcon" test --base-paths src --build-base build-install --install-base install \
  --return-code-on-test-failure --pytest-args "${COLCON_TESTS[@]}" > "$ws/test.log" 2>&1 ||
  { cat "$ws/test.log" >&2; "$colcon" test-result --test-result-base build-install --verbose >&2 || true
    echo "[ci_colcon ${SECONDS}s] colcon test failed" >&2; exit 1; }
"$colcon" test-result --test-result-base build-install --all | tail -n 1
echo "[ci_colcon ${SECONDS}s] ok"
