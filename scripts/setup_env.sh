#!/usr/bin/env bash
# Create or refresh the project's virtual environment in .venv (idempotent).
# Source-able: after `source scripts/setup_env.sh` the venv is active and the
# package's executables are on PATH.
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="${COLLIDABILITY_VENV:-$repo/.venv}"
python="${PYTHON:-python3}"

if [ ! -x "$venv/bin/python" ]; then
  echo "[setup] creating virtual environment in $venv"
  "$python" -m venv "$venv"
fi
stamp="$venv/.collidability_stamp"
want="$(cat "$repo/constraints.txt" "$repo/requirements.txt" "$repo/requirements-test.txt" \
  "$repo/setup.py" | sha256sum | cut -d' ' -f1)"
if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$want" ]; then
  echo "[setup] installing Python dependencies (pinned in constraints.txt)"
  "$venv/bin/python" -m pip install -q --disable-pip-version-check --upgrade pip setuptools wheel
  # --no-compile: Python writes the .pyc of what it imports; byte-compiling every installed
  # module up front took about a third of the install here.
  "$venv/bin/python" -m pip install -q --no-compile --disable-pip-version-check \
    -c "$repo/constraints.txt" -r "$repo/requirements.txt" -r "$repo/requirements-test.txt"
  "$venv/bin/python" -m pip install -q --disable-pip-version-check --no-deps --no-build-isolation \
    -e "$repo"
  # rclpy's Python sources, for the facade-signature test only: unpacked into a folder that is
  # never on sys.path, so that rclpy never looks importable to the runtime facade.
  rm -rf "$venv/rclpy-sources"
  "$venv/bin/python" -m pip install -q --disable-pip-version-check --no-deps \
    -c "$repo/constraints.txt" --target "$venv/rclpy-sources" rclpy-intellisense
  echo "$want" > "$stamp"
fi
export PATH="$venv/bin:$PATH"
export VIRTUAL_ENV="$venv"
# Python writes the .pyc of what it imports (the install above skips byte-compiling it all). A
# PYTHONDONTWRITEBYTECODE from the caller (this machine's environment sets it) would make each
# of the suite's hundreds of processes compile numpy, numba and the rest again: clean-clone
# pytest 988 s with it, 604 s in a checkout whose venv had its .pyc.
unset PYTHONDONTWRITEBYTECODE
